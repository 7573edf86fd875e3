"""LIGGGHTS reader (granperc.io.liggghts) on output made by LIGGGHTS itself (tests/data/liggghts)."""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from granperc.errors import StateError
from granperc.io.formats import guess_format, read_state
from granperc.io.lammps import read_dump, read_lammps, write_lammps
from granperc.io.liggghts import DEFAULT_KEYWORDS, contact_columns, read_liggghts
from granperc.analysis.percolation import Percolation

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "liggghts")
ATOMS, PAIRS = os.path.join(DATA, "atoms.dump"), os.path.join(DATA, "pairs.dump")
WALLS = {2: "bottom:z-", 3: "top:z+"}
FIELDS = ("ids", "pos", "radius", "mass", "wall", "contacts", "fn", "ft", "cpoint", "box_lo", "box_hi",
          "periodic", "dim", "perc_axes")


def lammps_pairs_from_raw(pairs, out):
    """The LAMMPS-format contact dump of the same numbers: patom1 patom2 fn=|force_normal| ft contact point."""
    fr = read_dump(pairs, "ENTRIES")[-1]
    c = fr.data
    rows = np.column_stack([c[:, 6], c[:, 7], np.linalg.norm(c[:, 12:15], axis=1), c[:, 15:18], c[:, 18:21]])
    box = "\n".join(f"{lo!r} {hi!r}" for lo, hi in fr.bounds.tolist())
    with open(out, "w") as fh:
        fh.write(f"ITEM: TIMESTEP\n{fr.timestep}\nITEM: NUMBER OF ENTRIES\n{len(rows)}\n"
                 f"ITEM: BOX BOUNDS {' '.join(fr.flags)}\n{box}\nITEM: ENTRIES patom1 patom2 fn ftx fty ftz cx cy cz\n")
        for r in rows.tolist():
            fh.write(f"{int(r[0])} {int(r[1])} " + " ".join(repr(v) for v in r[2:]) + "\n")
    return out


def check_against_lammps(atoms, pairs, tmp_path):
    st = read_liggghts(atoms, pairs, wall_types=WALLS)
    lm = read_lammps(atoms, lammps_pairs_from_raw(pairs, tmp_path / "pairs-lammps.dump"), wall_types=WALLS)
    for f in FIELDS:
        assert np.array_equal(getattr(st, f), getattr(lm, f)), f
    r1, r2 = Percolation().compute(st).r_span_max, Percolation().compute(lm).r_span_max
    assert np.isfinite(r1) and abs(r1 - r2) <= 1e-12, (r1, r2)
    return st, r1


def test_fixture_made_by_liggghts():
    log = open(os.path.join(DATA, "log.liggghts")).read()
    assert "LIGGGHTS-PUBLIC 3.8.0" in log and "compute         cpgl all pair/gran/local pos id force" in log
    st = read_liggghts(ATOMS, PAIRS, wall_types=WALLS)
    assert st.dim == 3 and list(st.periodic) == [True, True, False] and st.perc_axes == (2,)
    assert st.n_particles == 222 and st.n_grains == 150
    assert [w.name for w in st.walls] == ["bottom", "top"]
    ci = st.contact_index()
    touches = [np.any(st.wall[ci] == k) for k in range(2)]
    assert all(touches)  # both walls carry load: percolation is defined
    # every pair touches (pair/gran/local lists only overlapping pairs), once
    d = np.linalg.norm(st.branch_vectors(ci), axis=1)
    assert np.all(d < st.radius[ci[:, 0]] + st.radius[ci[:, 1]])
    assert len({tuple(sorted(c)) for c in st.contacts.tolist()}) == st.n_contacts
    info = st.meta["liggghts"]
    assert info["keywords"] == list(DEFAULT_KEYWORDS) and info["periodic_pairs"] > 0
    # force_normal is along the line of centres: fn is its magnitude, ft has no normal part
    n = st.branch_vectors(ci) / d[:, None]
    assert np.max(np.abs(np.sum(st.ft * n, axis=1))) < 1e-9 * max(np.max(st.fn), 1)


def test_rspan_equals_lammps_format_path(tmp_path):
    st, r = check_against_lammps(ATOMS, PAIRS, tmp_path)
    # and through granperc's own LAMMPS writer of the state the reader made
    wt = write_lammps(st, tmp_path / "a.dump", tmp_path / "c.dump")
    back = read_lammps(tmp_path / "a.dump", tmp_path / "c.dump", wall_types=wt, perc_axes=st.perc_axes)
    assert abs(Percolation().compute(back).r_span_max - r) <= 1e-12


@pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts not installed (bash install.sh)")
def test_rerun_liggghts(tmp_path):
    """Rerun the committed deck (about 2 s) and read what it writes."""
    p = subprocess.run(["sh", os.path.join(DATA, "make_fixture.sh"), str(tmp_path)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    st, _ = check_against_lammps(tmp_path / "atoms.dump", tmp_path / "pairs.dump", tmp_path)
    assert st.n_particles == 222 and st.n_contacts > 300


def test_keyword_layout():
    lay = contact_columns()
    assert lay == {"pos": (0, 6), "id": (6, 3), "force": (9, 3), "force_normal": (12, 3),
                   "force_tangential": (15, 3), "contactPoint": (18, 3)}
    lay = contact_columns(["contactPoint", "history", "id", "delta"], history=3)
    assert lay == {"id": (0, 3), "history": (3, 3), "delta": (6, 1), "contactPoint": (7, 3)}
    with pytest.raises(StateError, match="needs the number of history values"):
        contact_columns(["id", "history"])
    with pytest.raises(StateError, match="unknown compute pair/gran/local keyword"):
        contact_columns(["id", "forces"])


def test_attractive_policies_and_subsets(tmp_path):
    keep = read_liggghts(ATOMS, PAIRS, wall_types=WALLS)
    n_att = keep.meta["liggghts"]["attractive"]
    assert n_att >= 1  # the fixture has a damping-dominated contact
    drop = read_liggghts(ATOMS, PAIRS, wall_types=WALLS, attractive="drop")
    assert drop.n_contacts == keep.n_contacts - n_att
    with pytest.raises(StateError, match="attractive normal force"):
        read_liggghts(ATOMS, PAIRS, wall_types=WALLS, attractive="refuse")
    # a dump of id + force only: fn from the projection of force, the same numbers
    c = read_dump(PAIRS, "ENTRIES")[-1]
    sub = np.column_stack([c.data[:, 6:9], c.data[:, 9:12]])
    text = open(PAIRS).read().split("ITEM: ENTRIES")[0]
    p = tmp_path / "pairs-idforce.dump"
    p.write_text(text + "ITEM: ENTRIES " + " ".join(f"c_x[{k}]" for k in range(1, 7)) + "\n"
                 + "".join(" ".join(repr(v) for v in row) + "\n" for row in sub.tolist()))
    st = read_liggghts(ATOMS, p, keywords=["force", "id"], wall_types=WALLS)
    assert np.allclose(st.fn, keep.fn, rtol=1e-12, atol=1e-12) and np.allclose(st.ft, keep.ft, atol=1e-12)


@pytest.mark.parametrize("kwargs, message", [
    ({"keywords": ["id", "force"]}, "keywords id force give 6"),
    ({"keywords": ["pos", "force"]}, "'id' is required"),
    ({"wall_types": {7: "z-"}}, "no atom has that type"),
    ({"wall_types": {2: "z-"}}, "no axis has walls on both sides"),
    ({"attractive": "maybe"}, "attractive: expected"),
])
def test_bad_options(kwargs, message):
    kw = {"wall_types": WALLS}
    kw.update(kwargs)
    with pytest.raises(StateError, match=message):
        read_liggghts(ATOMS, PAIRS, **kw)


def test_bad_files(tmp_path):
    bad = tmp_path / "bad.dump"
    bad.write_text(open(PAIRS).read().replace(" 1 ", " 999999 ", 1))
    lines = open(PAIRS).read().splitlines()
    trunc = tmp_path / "trunc.dump"
    trunc.write_text("\n".join(lines[:-3]) + "\n")
    for pairs, message in ((tmp_path / "missing.dump", "no such file"), (trunc, "truncated"),
                           (ATOMS, "expected .NUMBER OF ENTRIES")):
        with pytest.raises(StateError, match=message) as exc:
            read_liggghts(ATOMS, pairs, wall_types=WALLS)
        assert str(pairs) in str(exc.value) and "\n" not in str(exc.value)


def test_formats_registry_and_cli(tmp_path):
    assert guess_format([ATOMS, PAIRS]) == "liggghts"  # recognised from its columns (issue 32 item 4)
    assert guess_format(["liggghts-atoms.dump", "liggghts-pairs.dump"]) == "liggghts"
    st = read_state([ATOMS, PAIRS], "liggghts", wall_types=WALLS, dim=None)
    assert st.n_contacts == read_liggghts(ATOMS, PAIRS, wall_types=WALLS).n_contacts
    with pytest.raises(StateError, match="option.*periodic not taken"):
        read_state([ATOMS, PAIRS], "liggghts", periodic="x")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = tmp_path / "s.npz"
    p = subprocess.run([sys.executable, "-m", "granperc.cli", "convert", ATOMS, PAIRS, "-o", str(out),
                        "--format", "liggghts", "--wall-type", "2=bottom:z-", "--wall-type", "3=top:z+"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    from granperc.state import load_state
    back = load_state(out)
    assert back.meta["input_format"] == "liggghts" and back.n_contacts == st.n_contacts
    p = subprocess.run([sys.executable, "-m", "granperc.cli", "convert", ATOMS, PAIRS, "-o", str(out),
                        "--format", "liggghts", "--keywords", "id,force", "--wall-type", "2=z-", "--wall-type", "3=z+"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "give 6" in p.stderr
