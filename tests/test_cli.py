"""The granperc command (granperc.cli), run as a real subprocess."""

import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from granperc.analysis.forceperc import ForcePercolation
from granperc.io.lammps import write_lammps
from granperc.analysis.percolation import Percolation
from granperc.generators.rgg import random_geometric_graph
from granperc.state import State, load_state
from granperc.generators.synthetic import jammed_packing

PY = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
COMMANDS = ("analyze", "rgg", "fss", "force-perc", "convert", "info", "demo")


def granperc(*args, cwd=None):
    env = dict(os.environ, OMP_NUM_THREADS="1", MPLBACKEND="Agg")
    return subprocess.run([PY, "-m", "granperc.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    a = jammed_packing(120, seed=1)
    b = jammed_packing(120, seed=2)
    paths = {"a": a.save(d / "a.npz"), "b": b.save(d / "b.npz"), "dir": d}
    State.from_arrays([[0, 0], [3, 0]], [0.5, 0.5], np.zeros((0, 2)), [], dim=2, box_lo=(-1, -1, 0),
                      box_hi=(4, 1, 0), perc_axes=(0,)).save(d / "nocontact.npz")
    ci = a.contact_index()
    keep = (a.wall[ci[:, 0]] < 0) & (a.wall[ci[:, 1]] < 0)
    State.from_arrays(a.pos, a.radius, a.contacts[keep], a.fn[keep], dim=2, ids=a.ids, wall=a.wall,
                      walls=a.walls, box_lo=a.box_lo, box_hi=a.box_hi, periodic=a.periodic,
                      perc_axes=a.perc_axes).save(d / "nowall.npz")
    (d / "garbage.npz").write_text("this is not a state\n")
    (d / "empty.npz").write_bytes(b"")
    paths.update(states={"a": a, "b": b})
    return paths


def sha1(path):
    return hashlib.sha1(open(path, "rb").read()).hexdigest()


def test_help_on_every_command():
    for cmd in COMMANDS:
        p = granperc(cmd, "--help")
        assert p.returncode == 0 and "usage: granperc " + cmd in p.stdout, cmd
    assert granperc("--version").stdout.strip().startswith("granperc ")


def test_spanning_sample_default_is_64_everywhere():
    import inspect

    from granperc import cli

    from granperc.analysis import clusters, ensemble
    from granperc.analysis.settings import AnalysisSettings

    assert AnalysisSettings().spanning_sample == cli.SPANNING_SAMPLE_DEFAULT == clusters.SPANNING_SAMPLE_DEFAULT == 64
    for fn in (clusters.SeededClusters.__init__, ensemble.EnsembleAnalysis.__init__, ensemble.analyze_one):
        assert inspect.signature(fn).parameters["spanning_sample"].default == 64, fn
    for cmd in ("analyze", "rgg"):
        args = cli.build_parser().parse_args([cmd, "-o", "x"] + (["s.npz"] if cmd == "analyze" else ["--size", "6", "--count", "2"]))
        assert args.spanning_sample == 64
    text = " ".join(granperc("analyze", "--help").stdout.split())
    assert "default 64" in text and "error" in text


def test_analyze(files, tmp_path):
    out = tmp_path / "an"
    p = granperc("analyze", files["a"], files["b"], "-o", out, "--seed-fraction", "0.2", "--jobs", "2")
    assert p.returncode == 0, p.stderr
    rs = pd.read_csv(out / "rspan.csv")
    assert list(rs.columns[:4]) == ["state", "axis", "r_span", "note"]
    for key in ("a", "b"):
        expected = Percolation().compute(files["states"][key]).r_span[1]
        got = rs[rs["state"] == str(files[key])]
        assert list(got["axis"]) == ["y"] and got["r_span"].iloc[0] == pytest.approx(expected, abs=1e-12)
    cv = pd.read_csv(out / "curves.csv")
    names = ["r"] + [c for k in ("P", "S", "Fbar", "Rg", "N") for c in (k, k + "_se")]
    assert list(cv.columns[:11]) == names and len(cv) == 101
    r_spans = sorted(rs["r_span"])
    assert cv["P"][cv["r"] <= r_spans[0]].eq(1).all() and cv["P"][cv["r"] > r_spans[1]].eq(0).all()
    for fig in ("P", "S", "Fbar", "Rg", "N"):
        assert (out / f"{fig}.png").stat().st_size > 1000
    run = json.loads((out / "run.json").read_text())
    assert run["granperc_version"] and run["date"] and "analyze" in run["command"]
    assert [i["sha1"] for i in run["inputs"]] == [sha1(files["a"]), sha1(files["b"])]
    assert run["L"] == pytest.approx(files["states"]["a"].box_size[1], rel=0.05)


def test_analyze_warns_on_jammed_states(files, tmp_path):
    # a state whose metadata says its network carries half the wall stress (iso2d's p_contact) is
    # analysed and named in one warning; the others are not
    st = files["states"]["a"]
    jam = State.from_arrays(st.pos, st.radius, st.contacts, st.fn, dim=2, ids=st.ids, wall=st.wall,
                            walls=st.walls, box_lo=st.box_lo, box_hi=st.box_hi, periodic=st.periodic,
                            perc_axes=st.perc_axes, meta=dict(st.meta, p_contact=0.5)).save(tmp_path / "jam.npz")
    p = granperc("analyze", files["a"], jam, "-o", tmp_path / "an", "--seed-fraction", "0.2")
    assert p.returncode == 0, p.stderr
    assert "warning: 1 state(s)" in p.stderr and "jam.npz (50%)" in p.stderr and "a.npz" not in p.stderr
    p = granperc("analyze", files["a"], "-o", tmp_path / "an2", "--seed-fraction", "0.2")
    assert p.returncode == 0 and "warning" not in p.stderr


def test_rgg(tmp_path):
    d = tmp_path / "L6"
    p = granperc("rgg", "--size", 6, "--count", 12, "--seed", 3, "-o", d, "--r-step", 0.02)
    assert p.returncode == 0, p.stderr
    rs = pd.read_csv(d / "rspan.csv")
    assert len(rs) == 24 and set(rs["axis"]) == {"x", "y"}
    first = rs[rs["state"] == "rgg_L6_s4"].set_index("axis")["r_span"]
    pr = Percolation().compute(random_geometric_graph(6, seed=4))
    assert first["x"] == pytest.approx(pr.r_span[0]) and first["y"] == pytest.approx(pr.r_span[1])
    run = json.loads((d / "run.json").read_text())
    assert run["L"] == 6 and run["n_states"] == 12 and run["n_points"] == 69
    cv = pd.read_csv(d / "curves.csv")
    assert len(cv) == 51 and cv["S"].notna().all() and (cv["P"].diff().dropna() <= 0).all()


def synthetic_dir(path, L, seed, n=300, r_c=0.6, nu=4 / 3, g_nu=1.75):
    """An analyze-style output directory with r_span ~ Normal(r_c - 0.5 L^-1/nu, L^-1/nu)."""
    rng = np.random.default_rng(seed)
    x = L ** (-1 / nu)
    spans = rng.normal(r_c - 0.5 * x, x, n)
    r = np.round(np.arange(0, 1.0001, 0.01), 2)
    path.mkdir()
    (path / "run.json").write_text(json.dumps({"L": L}))
    pd.DataFrame({"state": [f"s{i}" for i in range(n)], "axis": "y", "r_span": spans, "note": ""}) \
        .to_csv(path / "rspan.csv", index=False)
    P = (spans[None, :] >= r[:, None]).mean(axis=1)
    S = L ** g_nu * np.exp(-((r - r_c) * L ** (1 / nu)) ** 2)
    pd.DataFrame({"r": r, "P": P, "P_se": 0.0, "S": S, "S_se": 0.0}).to_csv(path / "curves.csv", index=False)
    return spans


def test_fss_on_synthetic_directories(tmp_path):
    dirs, means = [], []
    for k, L in enumerate((20, 40, 80, 160)):
        d = tmp_path / f"L{L}"
        means.append(synthetic_dir(d, L, seed=k).mean())
        dirs.append(d)
    out = tmp_path / "fss"
    p = granperc("fss", *dirs[::-1], "-o", out, "--n-boot", 100)
    assert p.returncode == 0, p.stderr
    res = json.loads((out / "fss.json").read_text())
    for k in ("r_c", "r_c_ci", "nu", "nu_ci", "gamma_over_nu", "gamma_over_nu_ci", "per_L"):
        assert k in res, k
    assert [row["L"] for row in res["per_L"]] == [20, 40, 80, 160]
    assert [row["r_c_eff"] for row in res["per_L"]] == pytest.approx(means)
    assert res["r_c_ci"][0] < 0.6 < res["r_c_ci"][1] and res["nu_ci"][0] < 4 / 3 < res["nu_ci"][1]
    assert res["gamma_over_nu"] == pytest.approx(1.75, abs=0.05)
    assert (out / "collapse_P.png").exists() and (out / "collapse_S.png").exists()
    assert len(json.loads((out / "run.json").read_text())["inputs"]) == 8
    p = granperc("fss", dirs[0], dirs[0], "-o", out)
    assert p.returncode == 2 and "same system size" in p.stderr


def test_rgg_save_states(tmp_path):
    p = granperc("rgg", "--size", 5, "--count", 3, "--seed", 1, "-o", tmp_path / "r", "--save-states",
                 "--no-clusters")
    assert p.returncode == 0, p.stderr
    saved = sorted(os.listdir(tmp_path / "r" / "states"))
    assert saved == ["rgg_L5_s1.npz", "rgg_L5_s2.npz", "rgg_L5_s3.npz"]
    st = load_state(tmp_path / "r" / "states" / "rgg_L5_s2.npz")
    assert np.array_equal(st.pos, random_geometric_graph(5, seed=2).pos)


def test_force_perc(files, tmp_path):
    p = granperc("force-perc", files["a"], "-o", tmp_path / "fp", "--F-max", 2, "--F-step", 0.5)
    assert p.returncode == 0, p.stderr
    t = pd.read_csv(tmp_path / "fp" / "forceperc.csv")
    assert list(t.columns[:5]) == ["F", "P_F", "P_F_se", "r_m", "r_m_se"] and list(t["F"]) == [0, 0.5, 1, 1.5, 2]
    # no force cut: r_m is the state's spanning linearity
    assert t["P_F"][0] == 1 and t["r_m"][0] == pytest.approx(Percolation().compute(files["states"]["a"]).r_span_max)
    assert t["P_F"].iloc[-1] <= t["P_F"][0]
    assert (tmp_path / "fp" / "force_percolation.png").exists() and (tmp_path / "fp" / "run.json").exists()


def test_force_perc_point_force_weight(files, tmp_path):
    # dfn = fn on the contacts above half the median force, < 0 elsewhere: --weight dfn analyses the
    # dfn > 0 subnetwork only, with cuts in units of its mean dfn
    a = files["states"]["a"]
    dfn = np.where(a.fn > 0.5 * np.median(a.fn), a.fn, -a.fn)
    st = State.from_arrays(a.pos, a.radius, a.contacts, a.fn, dim=2, ids=a.ids, wall=a.wall, walls=a.walls,
                           box_lo=a.box_lo, box_hi=a.box_hi, periodic=a.periodic, perc_axes=a.perc_axes, dfn=dfn)
    path = st.save(tmp_path / "pf.npz")
    p = granperc("force-perc", path, "-o", tmp_path / "fpd", "--weight", "dfn", "--F-max", 1, "--F-step", 0.5)
    assert p.returncode == 0, p.stderr
    fp = ForcePercolation(F=[0.0, 0.5, 1.0], weight="dfn").compute(st)
    t = pd.read_csv(tmp_path / "fpd" / "forceperc.csv")
    np.testing.assert_array_equal(t["P_F"].to_numpy(), fp.percolates.astype(float))
    np.testing.assert_allclose(t["r_m"].to_numpy(), fp.r_m)
    assert t["P_F"][0] == 1
    # the dfn > 0 subnetwork is a part of the whole network: its best spanning path is no straighter
    assert t["r_m"][0] <= Percolation().compute(a).r_span_max
    assert json.load(open(tmp_path / "fpd" / "run.json"))["weight"] == "dfn"
    assert granperc("force-perc", path, "-o", tmp_path / "x", "--weight", "bogus").returncode == 2


def test_convert_and_info(files, tmp_path):
    st = files["states"]["a"]
    write_lammps(st, tmp_path / "atoms.dump", tmp_path / "pairs.dump")
    out = tmp_path / "conv.npz"
    p = granperc("convert", tmp_path / "atoms.dump", tmp_path / "pairs.dump", "-o", out,
                 "--wall-type", "2=y-", "--wall-type", "3=y+", "--perc-axes", "y", "--length-unit", "input")
    assert p.returncode == 0, p.stderr
    back = load_state(out)
    for f in ("ids", "pos", "radius", "wall", "contacts", "fn", "periodic"):
        assert np.array_equal(getattr(back, f), getattr(st, f)), f
    assert back.walls == st.walls
    assert back.meta["provenance"]["inputs"][0]["sha1"] == sha1(tmp_path / "atoms.dump")
    p = granperc("info", out)
    assert p.returncode == 0
    assert f"particles  {st.n_particles} ({st.n_grains} grains" in p.stdout and "perc axes  y" in p.stdout
    # a dump without the normal force column
    (tmp_path / "bad.dump").write_text((tmp_path / "pairs.dump").read_text().replace(" fn ", " qq "))
    p = granperc("convert", tmp_path / "atoms.dump", tmp_path / "bad.dump", "-o", out, "--wall-type", "2=y-",
                 "--wall-type", "3=y+")
    assert p.returncode == 2 and "missing column for the normal force" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_demo(tmp_path):
    p = granperc("demo", "-o", tmp_path / "demo", "--sizes", 5, 7, "--count", 6)
    assert p.returncode == 0, p.stderr
    for L in (5, 7):
        run = json.loads((tmp_path / "demo" / f"rgg_L{L}" / "run.json").read_text())
        assert run["L"] == L and run["n_states"] == 6
        assert len(pd.read_csv(tmp_path / "demo" / f"rgg_L{L}" / "rspan.csv")) == 12
    # fss of two tiny sizes: either a result or a one-line explanation, never a crash
    assert (tmp_path / "demo" / "fss" / "fss.json").exists() or "warning: fss" in p.stderr


@pytest.mark.parametrize("name, message", [
    ("missing.npz", "missing.npz: no such state file"),
    ("empty.npz", "empty.npz: not a granperc state file"),
    ("garbage.npz", "garbage.npz: not a granperc state file"),
    ("nocontact.npz", "the state has no contacts"),
    ("nowall.npz", "no contact touches wall 'y-' or wall 'y+'"),
])
def test_bad_states_exit_2_with_one_line(files, tmp_path, name, message):
    for cmd in ("analyze", "force-perc"):
        p = granperc(cmd, files["dir"] / name, "-o", tmp_path / "o")
        assert p.returncode == 2, (cmd, p.stderr)
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"granperc {cmd}: error:") and message in lines[0], lines
        assert not (tmp_path / "o").exists()  # nothing written on failure


def test_bad_options_exit_2(files, tmp_path):
    cases = [
        (("analyze", files["a"], "-o", tmp_path / "o", "--seed-fraction", "1.5"), "--seed-fraction"),
        (("analyze", files["a"]), "required: -o/--out"),
        (("analyze", files["a"], "-o", tmp_path / "o", "--r-step", "0"), "--r-step"),
        (("rgg", "--size", "1", "--count", "2", "-o", tmp_path / "o"), "--size"),
        (("fss", tmp_path / "nodir", "-o", tmp_path / "o"), "no such directory"),
        (("info", files["dir"] / "missing.npz"), "no such file"),
        (("convert", files["a"], files["a"], "-o", tmp_path / "c.npz"), "LAMMPS text dump"),
        (("frobnicate",), "invalid choice"),
    ]
    for args, message in cases:
        p = granperc(*args)
        lines = p.stderr.strip().splitlines()
        assert p.returncode == 2 and len(lines) == 1 and message in lines[0], (args, p.stderr)


def test_closed_stdout_is_not_an_error(files):
    """Output piped into a reader that stops early (`granperc info S | head -1`): no error line, the exit
    status of a process ended by SIGPIPE (141), no 'Exception ignored' at exit."""
    p = subprocess.Popen([PY, "-m", "granperc.cli", "info", str(files["a"])], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.close()   # the reader is gone before the first line is written
    err = p.stderr.read().decode()
    assert p.wait() == 141, err
    assert err == ""
