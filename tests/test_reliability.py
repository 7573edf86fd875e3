"""Bad files, interrupted writes and reused output directories.

Every input gets exit 0 or exit 2 with a one-line error naming the file,
never exit 1 (an internal error), never a traceback, never a silent wrong
number; nothing half-written is read as a result.
"""

import glob
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest

from granperc import cli
from granperc.errors import StateError
from granperc.generators.rgg import random_geometric_graph
from granperc.state import State, load_state
from granperc.generators.synthetic import jammed_packing

PY = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_cli(capsys, *argv):
    """granperc in this process: (exit status, stdout, stderr)."""
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def granperc(*args, cwd=None, env=None):
    e = dict(os.environ, OMP_NUM_THREADS="1", MPLBACKEND="Agg")
    e.update(env or {})
    return subprocess.run([PY, "-m", "granperc.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=e, timeout=300)


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    """Two saved states: a walled jammed packing and a random geometric graph."""
    d = tmp_path_factory.mktemp("real")
    return {"packing": jammed_packing(80, seed=3).save(d / "packing.npz"),
            "rgg": random_geometric_graph(8, seed=2).save(d / "rgg.npz"), "dir": d}


def member_offsets(path):
    """name -> (start, length) of each archive member's stored (compressed) bytes."""
    out = {}
    with zipfile.ZipFile(path) as zf:
        raw = open(path, "rb").read()
        for info in zf.infolist():
            h = info.header_offset
            n_name = int.from_bytes(raw[h + 26:h + 28], "little")
            n_extra = int.from_bytes(raw[h + 28:h + 30], "little")
            out[info.filename[:-4]] = (h + 30 + n_name + n_extra, info.compress_size)
    return out


def damaged_copy(src, dst, offset):
    raw = bytearray(open(src, "rb").read())
    raw[offset] ^= 0xFF
    open(dst, "wb").write(bytes(raw))
    return str(dst)


def rewrite(src, dst, **changes):
    """Copy of a state file with some members replaced (np.savez: the writer a user might use)."""
    with np.load(src) as d:
        arrays = {k: d[k] for k in d.files}
    arrays.update(changes)
    np.savez(dst, **arrays)
    return str(dst)


# ---------------------------------------------------------------- damaged and malformed files
def test_every_damaged_member_is_named(real, tmp_path, capsys):
    """A flipped byte in the stored data of EACH archive member: StateError naming the file and the member."""
    src = real["packing"]
    offsets = member_offsets(src)
    assert {"pos", "contacts", "fn", "meta_json", "format", "format_version"} <= set(offsets)
    for name, (start, size) in offsets.items():
        bad = damaged_copy(src, tmp_path / f"bad-{name}.npz", start + size // 2)
        with pytest.raises(StateError) as exc:
            load_state(bad)
        msg = str(exc.value)
        assert msg.startswith(bad + ":") and name in msg, msg
    # the CLI commands that read states: exit 2 with the file named, in one line
    bad = str(tmp_path / "bad-pos.npz")
    for argv in (("analyze", bad, "-o", tmp_path / "a", "--strict"), ("force-perc", bad, "-o", tmp_path / "f"),
                 ("packing", bad), ("info", bad)):
        rc, out, err = run_cli(capsys, *argv)
        assert rc == 2, (argv, err)
        assert "bad-pos.npz" in err and "'pos'" in err and "internal error" not in err, err
        assert len(err.strip().splitlines()) <= 2, err


def test_multi_state_run_skips_and_reports_bad_files(real, tmp_path, capsys):
    """Without --strict a damaged file is skipped and named like an undefined state; with it, exit 2."""
    start, size = member_offsets(real["packing"])["contacts"]
    bad = damaged_copy(real["packing"], tmp_path / "damaged.npz", start + size // 2)
    good = real["packing"]
    rc, out, err = run_cli(capsys, "analyze", good, bad, "-o", tmp_path / "an", "--no-clusters")
    assert rc == 0, err
    assert "skipped" in err and "damaged.npz" in err
    import pandas as pd

    rs = pd.read_csv(tmp_path / "an" / "rspan.csv")
    assert rs.loc[rs["state"] == bad, "status"].tolist() == ["skipped"]
    run = json.load(open(tmp_path / "an" / "run.json"))
    assert run["n_used"] == 1 and run["n_skipped"] == 1 and run["skipped"][0]["state"] == bad
    rc, _, err = run_cli(capsys, "analyze", good, bad, "-o", tmp_path / "an2", "--no-clusters", "--strict")
    assert rc == 2 and "damaged.npz" in err and not (tmp_path / "an2").exists()
    rc, out, err = run_cli(capsys, "force-perc", good, bad, "-o", tmp_path / "fp", "--F-max", 1, "--F-step", 0.5)
    assert rc == 0 and "skipped" in err and "damaged.npz" in err
    rc, out, err = run_cli(capsys, "packing", good, bad)
    assert rc == 0 and "damaged.npz" in err and out.count("packing.npz") == 1


@pytest.mark.parametrize("what,change,expect", [
    ("object array", lambda d: {"pos": np.array([object()] * 3, dtype=object)}, "object array"),
    ("non-integer format_version", lambda d: {"format_version": np.array(1.5)}, "format_version"),
    ("positions stored as strings", lambda d: {"pos": d["pos"].astype(str)}, "expected numbers"),
    ("float ids", lambda d: {"ids": d["ids"] + 0.5}, "must be integers"),
    ("non-integer contact ids", lambda d: {"contacts": d["contacts"] + 0.25}, "must be integers"),
    ("negative normal force", lambda d: {"fn": -d["fn"]}, "fn: normal force magnitudes must be >= 0"),
    ("NaN position", lambda d: {"pos": np.where(np.arange(len(d["pos"]))[:, None] == 3, np.nan, d["pos"])},
     "non-finite"),
    ("self-contact", lambda d: {"contacts": np.where(np.arange(len(d["contacts"]))[:, None] == 0,
                                                     d["contacts"][:, :1], d["contacts"])}, "with itself"),
    ("periodic as text", lambda d: {"periodic": np.array(["no", "no", "no"])}, "expected booleans"),
    ("meta not an object", lambda d: {"meta_json": np.array("[1, 2]")}, "JSON object"),
])
def test_malformed_fields_refused(real, tmp_path, what, change, expect):
    with np.load(real["packing"]) as d:
        ch = change({k: d[k] for k in d.files})
    path = rewrite(real["packing"], tmp_path / "m.npz", **ch)
    with pytest.raises(StateError, match=expect) as exc:
        load_state(path, validate=True)
    assert str(exc.value).startswith(path), what
    p = granperc("info", path)
    assert p.returncode == 2 and path in p.stderr and "Traceback" not in p.stderr, (what, p.stderr)


def test_single_npy_named_npz_is_not_a_state(tmp_path, capsys):
    path = str(tmp_path / "array.npz")
    with open(path, "wb") as fh:
        np.save(fh, np.arange(5))
    rc, _, err = run_cli(capsys, "info", path)
    assert rc == 2 and "array.npz" in err and "not a granperc state" in err


# ---------------------------------------------------------------- half-written and non-result files
def test_save_writes_a_temporary_no_state_glob_matches(tmp_path, monkeypatch):
    """The temporary is X.npz.tmp-PID (not *.npz); it is renamed only when complete."""
    st = random_geometric_graph(6, seed=1)
    seen = []
    real_savez = np.savez_compressed

    def spy(file, **arrays):
        seen.append(file.name)
        assert glob.glob(str(tmp_path / "*.npz")) == []  # during the write, no *.npz exists yet
        real_savez(file, **arrays)

    monkeypatch.setattr(np, "savez_compressed", spy)
    path = st.save(tmp_path / "s.npz")
    assert seen == [path + f".tmp-{os.getpid()}"]
    assert sorted(os.listdir(tmp_path)) == ["s.npz"]


def test_kill_during_save_leaves_no_npz_and_rerun_cleans(tmp_path):
    """SIGKILL while a large state is being written: no *.npz appears, the temporary is removed by the next save."""
    target = str(tmp_path / "big.npz")
    code = (
        "import numpy as np, sys\n"
        "from granperc.state import State\n"
        "rng = np.random.default_rng(0); n = 1_500_000\n"
        "st = State.from_arrays(rng.uniform(0, 1000, (n, 2)), np.full(n, 0.5), np.zeros((0, 2)), [], dim=2,"
        " box_lo=(-1, -1, 0), box_hi=(1001, 1001, 0), perc_axes=(0,), validate=False)\n"
        "print('ready', flush=True)\n"
        f"st.save({target!r})\n"
    )
    proc = subprocess.Popen([PY, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    t0 = time.time()
    while not glob.glob(target + ".tmp-*") and time.time() - t0 < 60 and proc.poll() is None:
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    tmps = glob.glob(target + ".tmp-*")
    assert tmps, "the save finished before it could be killed; make the state larger"
    assert glob.glob(str(tmp_path / "*.npz")) == []
    random_geometric_graph(6, seed=1).save(target)  # a rerun: the dead writer's temporary goes
    assert sorted(os.listdir(tmp_path)) == ["big.npz"]
    assert load_state(target).meta["scene"] == "rgg"


def test_partial_states_skipped_unless_allowed(real, tmp_path, capsys):
    st = load_state(real["packing"])
    st.meta.update(partial=True, L=8)
    part = st.save(tmp_path / "x-partial.npz")
    rc, _, err = run_cli(capsys, "analyze", real["packing"], part, "-o", tmp_path / "a", "--no-clusters")
    assert rc == 0 and "x-partial.npz" in err and "partial state" in err
    assert json.load(open(tmp_path / "a" / "run.json"))["n_used"] == 1
    rc, _, err = run_cli(capsys, "analyze", part, "-o", tmp_path / "b", "--no-clusters")
    assert rc == 2 and "partial" in err
    rc, _, err = run_cli(capsys, "analyze", part, "-o", tmp_path / "c", "--no-clusters", "--allow-partial")
    assert rc == 0 and json.load(open(tmp_path / "c" / "run.json"))["n_used"] == 1
    rc, _, err = run_cli(capsys, "analyze", part, "-o", tmp_path / "d", "--strict")
    assert rc == 2 and "partial" in err


def test_same_file_twice_warned_and_mixed_sizes_refused(tmp_path, capsys):
    a = random_geometric_graph(6, seed=1).save(tmp_path / "a.npz")
    copy = str(tmp_path / "copy.npz")
    shutil.copy(a, copy)
    rc, _, err = run_cli(capsys, "analyze", a, a, copy, "-o", tmp_path / "o1", "--no-clusters")
    assert rc == 0 and "the same state is given 3 times" in err
    b = random_geometric_graph(9, seed=1).save(tmp_path / "b.npz")
    rc, _, err = run_cli(capsys, "analyze", a, b, "-o", tmp_path / "o2", "--no-clusters")
    assert rc == 2 and "2 different system sizes" in err and "--L" in err and not (tmp_path / "o2").exists()
    rc, _, err = run_cli(capsys, "analyze", a, b, "-o", tmp_path / "o3", "--no-clusters", "--L", 7)
    assert rc == 0 and json.load(open(tmp_path / "o3" / "run.json"))["L"] == 7


def test_peek_reads_small_fields_only(real):
    from granperc.state import peek_state

    info = peek_state(real["rgg"])
    assert info["meta"]["L"] == 8 and info["perc_axes"] == (0, 1)
    np.testing.assert_allclose(info["box_size"][:2], load_state(real["rgg"]).box_size[:2])


# ---------------------------------------------------------------- result directories
def test_result_directory_replaced_as_a_whole(real, tmp_path, capsys):
    out = tmp_path / "res"
    rc, _, err = run_cli(capsys, "analyze", real["rgg"], "-o", out, "--seed-fraction", 0.5)
    assert rc == 0 and (out / "S.png").exists() and "replaced" not in err
    rc, _, err = run_cli(capsys, "analyze", real["rgg"], "-o", out, "--no-clusters")
    assert rc == 0 and "replaced the earlier result" in err
    assert sorted(os.listdir(out)) == ["P.png", "curves.csv", "rspan.csv", "run.json"]
    assert sorted(os.listdir(tmp_path)) == ["res"]  # no temporary left beside it
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    rc, _, err = run_cli(capsys, "analyze", real["rgg"], "-o", foreign, "--no-clusters")
    assert rc == 2 and "holds no granperc result" in err and (foreign / "notes.txt").read_text() == "keep me"


def test_kill_during_analyze_keeps_the_old_result(tmp_path):
    """SIGKILL while a new result is being made: the old one stays whole; the next run cleans up."""
    states = [random_geometric_graph(30, seed=s).save(tmp_path / f"s{s}.npz") for s in range(12)]
    out = tmp_path / "res"
    p = granperc("analyze", states[0], "-o", out, "--no-clusters")
    assert p.returncode == 0, p.stderr
    before = {f: open(out / f, "rb").read() for f in os.listdir(out)}
    proc = subprocess.Popen([PY, "-m", "granperc.cli", "analyze", *states, "-o", str(out), "--seed-fraction", "all"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while not glob.glob(str(tmp_path / ".res.tmp-*")) and time.time() - t0 < 60 and proc.poll() is None:
        time.sleep(0.01)
    time.sleep(0.3)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert {f: open(out / f, "rb").read() for f in os.listdir(out)} == before
    p = granperc("analyze", states[1], "-o", out, "--no-clusters")
    assert p.returncode == 0 and not glob.glob(str(tmp_path / ".res.*"))


# ---------------------------------------------------------------- options and messages
@pytest.mark.parametrize("L", ["-5", "nan", "inf", "0"])
def test_bad_L_refused(real, tmp_path, L, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["analyze", real["rgg"], "-o", str(tmp_path / "o"), "--L", L])
    assert exc.value.code == 2 and "--L" in capsys.readouterr().err


def test_convert_wall_type_absent_and_bad_contact_count(tmp_path, capsys):
    from granperc.io.lammps import write_lammps

    st = jammed_packing(60, seed=1)
    types = write_lammps(st, tmp_path / "atoms.dump", tmp_path / "pairs.dump")
    args = ["convert", tmp_path / "atoms.dump", tmp_path / "pairs.dump", "-o", tmp_path / "s.npz"]
    walls = [f"--wall-type={t}={spec.split(':')[-1]}" for t, spec in types.items()]
    rc, _, err = run_cli(capsys, *args, *walls[:1], "--wall-type=9=y+")
    assert rc == 2 and "atom type 9" in err and "atoms.dump" in err
    lines = open(tmp_path / "pairs.dump").read().splitlines()
    head = next(k for k, ln in enumerate(lines) if ln.startswith("ITEM: ENTRIES")) + 1
    for k in (head, head + 1, head + 2):  # three contacts naming the same missing id
        parts = lines[k].split()
        parts[0] = "9999"
        lines[k] = " ".join(parts)
    open(tmp_path / "shifted.dump", "w").write("\n".join(lines) + "\n")
    rc, _, err = run_cli(capsys, "convert", tmp_path / "atoms.dump", tmp_path / "shifted.dump", "-o",
                         tmp_path / "s.npz", *walls)
    assert rc == 2 and "3 contact(s)" in err and "1 distinct id" in err and "shifted.dump" in err


def test_convert_names_the_dump_of_a_nan_position(tmp_path, capsys):
    from granperc.io.lammps import write_lammps

    types = write_lammps(jammed_packing(40, seed=2), tmp_path / "atoms.dump", tmp_path / "pairs.dump")
    lines = open(tmp_path / "atoms.dump").read().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")) + 1
    parts = lines[k].split()
    parts[2] = "nan"
    lines[k] = " ".join(parts)
    open(tmp_path / "nan.dump", "w").write("\n".join(lines) + "\n")
    walls = [f"--wall-type={t}={spec.split(':')[-1]}" for t, spec in types.items()]
    rc, _, err = run_cli(capsys, "convert", tmp_path / "nan.dump", tmp_path / "pairs.dump", "-o",
                         tmp_path / "s.npz", *walls)
    assert rc == 2 and "nan.dump" in err and "non-finite" in err


@pytest.mark.slow
def test_unwritable_home_falls_back_to_no_numba_cache(real, tmp_path):
    """A non-root user, a read-only package directory and no HOME: the kernels compile uncached, one warning."""
    if os.geteuid() != 0 or not shutil.which("setpriv"):
        pytest.skip("needs root and setpriv to run as another user")
    import tempfile

    if os.access(os.path.join(REPO, "granperc"), os.W_OK, effective_ids=False) and os.stat(REPO).st_mode & 0o002:
        pytest.skip("the package directory is world-writable: numba would cache there")
    work = tempfile.mkdtemp(prefix="granperc-nobody-")  # pytest's tmp_path is private to root
    try:
        os.chmod(work, 0o777)
        src = os.path.join(work, "s.npz")
        shutil.copy(real["rgg"], src)
        os.chmod(src, 0o644)
        out = os.path.join(work, "o")
        env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
        env.update(HOME="/nonexistent", MPLCONFIGDIR=os.path.join(work, "mpl"), OMP_NUM_THREADS="1",
                   MPLBACKEND="Agg", PYTHONPATH=REPO)
        p = subprocess.run(["setpriv", "--reuid=nobody", "--regid=nogroup", "--clear-groups", PY, "-m",
                            "granperc.cli", "analyze", src, "-o", out, "--seed-fraction", "0.5"],
                           capture_output=True, text=True, env=env, cwd="/", timeout=300)
        assert p.returncode == 0, p.stderr
        assert p.stderr.count("no writable numba cache directory") == 1
        assert os.path.exists(os.path.join(out, "S.png"))
    finally:
        shutil.rmtree(work, ignore_errors=True)


def test_torn_records_line_skipped_and_not_glued(tmp_path, capsys):
    sys.path.insert(0, os.path.join(REPO, "studies"))
    try:
        import speed_accuracy as sa
    finally:
        sys.path.pop(0)
    path = str(tmp_path / "runs.jsonl")
    rec = {"scene": "iso2d", "point": "ref", "seed": 1, "status": "ok", "params": {"L": 10}}
    sa.append_records([rec], path)
    with open(path, "a") as fh:
        fh.write('{"scene": "iso2d", "point": "ref", "se')  # a kill during the write
    assert len(sa.load_records(path)) == 1
    assert "skipped 1 unreadable line(s) (line 2" in capsys.readouterr().err
    sa.append_records([dict(rec, seed=2)], path)
    assert sorted(r["seed"] for r in sa.load_records(path)) == [1, 2]


# ---------------------------------------------------------------- fuzz
def test_fuzz_damaged_and_truncated_states(real, tmp_path, capsys):
    """Random byte flips and truncations of real states: exit 0, or 2 naming the file; never 1."""
    rng = np.random.default_rng(14)
    t0 = time.time()
    n_exit2 = 0
    for k in range(80):
        src = real["packing"] if k % 2 else real["rgg"]
        raw = bytearray(open(src, "rb").read())
        if k % 3 == 0:
            raw = raw[: int(rng.integers(0, len(raw)))]
        else:
            for pos in rng.integers(0, len(raw), size=int(rng.integers(1, 6))):
                raw[pos] = int(rng.integers(0, 256))
        path = str(tmp_path / f"fuzz{k}.npz")
        open(path, "wb").write(bytes(raw))
        try:
            load_state(path)
        except StateError as exc:
            assert str(exc).startswith(path), str(exc)
        cmd = ("info", path) if k % 4 else ("analyze", path, "-o", tmp_path / f"o{k}", "--no-clusters")
        rc, _, err = run_cli(capsys, *cmd)
        assert rc in (0, 2), (k, err)
        if rc == 2:
            n_exit2 += 1
            assert f"fuzz{k}.npz" in err and "Traceback" not in err, (k, err)
    assert n_exit2 >= 60  # almost every damage is detected (the CRC of each member)
    assert time.time() - t0 < 60
