"""LAMMPS dump reader and writer (granperc.io.lammps)."""

import numpy as np
import pytest

from granperc.errors import StateError
from granperc.io.lammps import parse_axes, parse_wall_spec, read_lammps, write_lammps
from granperc.state import State, Wall

FIELDS = ("ids", "pos", "radius", "mass", "wall", "contacts", "fn", "ft", "cpoint",
          "box_lo", "box_hi", "periodic", "dim", "perc_axes")


def walled_state(dfn=True):
    """A 2D chain between two walls, periodic in x, with non-trivial forces."""
    rng = np.random.default_rng(5)
    # wall particles at y=0 (ids 100,101) and y=4 (ids 200,201); grains ids 7, 3, 9
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 4.0], [1.0, 4.0], [0.1, 1.0], [0.15, 2.0], [0.05, 3.0]])
    ids = np.array([100, 101, 200, 201, 7, 3, 9])
    radius = np.array([0.5, 0.5, 0.5, 0.5, 0.55, 0.52, 0.53])
    wall = np.array([0, 0, 1, 1, -1, -1, -1])
    contacts = np.array([[100, 7], [7, 3], [3, 9], [9, 200]])
    fn = rng.uniform(0.5, 2.0, 4)
    ft = rng.normal(size=(4, 3)) * [1, 1, 0]
    return State.from_arrays(
        pos, radius, contacts, fn, dim=2, ids=ids, wall=wall,
        walls=[Wall("bottom", 1, -1), Wall("top", 1, 1)], ft=ft,
        box_lo=(-0.5, -0.5, 0), box_hi=(1.5, 4.5, 0), periodic=(True, False, False),
        perc_axes=(1,), dfn=rng.uniform(-1, 1, 4) if dfn else None, meta={"scene": "test"})


def test_round_trip_2d(tmp_path):
    st = walled_state()
    wt = write_lammps(st, tmp_path / "a.dump", tmp_path / "c.dump", timestep=1234)
    assert wt == {2: "bottom:y-", 3: "top:y+"}
    back = read_lammps(tmp_path / "a.dump", tmp_path / "c.dump", wall_types=wt, perc_axes="y")
    for f in FIELDS:
        assert np.array_equal(getattr(back, f), getattr(st, f)), f
    assert np.array_equal(back.dfn, st.dfn)
    assert back.walls == st.walls
    assert back.meta["lammps"]["timestep"] == 1234
    assert back.dim == 2  # inferred from the flat z


def test_round_trip_3d_periodic(tmp_path):
    rng = np.random.default_rng(1)
    pos = rng.uniform(0, 3, size=(20, 3))
    # contacts: nearest pairs, minimum image along x and z
    contacts = np.array([[i, (i + 1) % 20] for i in range(20)])
    st = State.from_arrays(pos, np.full(20, 0.4), contacts, rng.uniform(0, 1, 20), dim=3,
                           box_lo=(0, 0, 0), box_hi=(3, 3, 3), periodic=(True, False, True),
                           perc_axes=(1,))
    write_lammps(st, tmp_path / "a", tmp_path / "c")
    back = read_lammps(tmp_path / "a", tmp_path / "c", perc_axes=[1], drop_inactive=False)
    for f in FIELDS:
        assert np.array_equal(getattr(back, f), getattr(st, f)), f
    assert back.dfn is None
    assert list(back.periodic) == [True, False, True]


LAMMPS_ATOMS = """ITEM: TIMESTEP
500
ITEM: NUMBER OF ATOMS
5
ITEM: BOX BOUNDS pp ff pp
0.0 2.0
0.0 3.0
-0.5 0.5
ITEM: ATOMS id type xs ys zs diameter vx
1 2 0.25 0.0 0.5 1.0 0
2 1 0.25 0.3333333333333333 0.5 1.0 0
3 1 0.25 0.6666666666666666 0.5 1.0 0
4 3 0.25 1.0 0.5 1.0 0
5 1 0.75 0.5 0.5 0.8 0
"""
LAMMPS_PAIRS = """ITEM: TIMESTEP
500
ITEM: NUMBER OF ENTRIES
4
ITEM: BOX BOUNDS pp ff pp
0.0 2.0
0.0 3.0
-0.5 0.5
ITEM: ENTRIES c_pl[1] c_pl[2] c_pf[1]
1 2 2.5
2 3 1.5
3 4 0.5
2 5 0.0
"""


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_read_lammps_style_dump_with_column_map(tmp_path):
    a = write(tmp_path, "atoms.dump", LAMMPS_ATOMS)
    c = write(tmp_path, "pairs.dump", LAMMPS_PAIRS)
    st = read_lammps(a, c, wall_types={2: "y-", "3": "top:y+"},
                     columns={"id1": "c_pl[1]", "id2": "c_pl[2]", "fn": 3})
    assert st.dim == 2 and list(st.periodic) == [True, False, False]
    assert st.perc_axes == (1,)  # the only axis walled on both sides
    assert np.allclose(st.pos[:, 1], [0, 1, 2, 3, 1.5]) and np.allclose(st.pos[:, 0], [0.5] * 4 + [1.5])
    assert np.allclose(st.radius, [0.5, 0.5, 0.5, 0.5, 0.4])
    assert np.allclose(st.mass, (2 * st.radius) ** 3)
    assert st.walls == [Wall("y-", 1, -1), Wall("top", 1, 1)]
    assert list(st.wall) == [0, -1, -1, 1, -1]
    # pair 2-5 has zero force and no overlap (distance 1.118 > 0.9): dropped
    assert st.contacts.tolist() == [[1, 2], [2, 3], [3, 4]]
    assert np.allclose(st.fn, [2.5, 1.5, 0.5])
    assert st.meta["lammps"]["dropped_inactive"] == 1


def test_default_names_and_last_frame(tmp_path):
    frame2 = LAMMPS_ATOMS.replace("500", "600").replace("xs ys zs", "xs ys zs")
    a = write(tmp_path, "a", LAMMPS_ATOMS + frame2)
    c = write(tmp_path, "c", LAMMPS_PAIRS.replace("c_pl[1] c_pl[2] c_pf[1]", "patom1 patom2 force")
              + LAMMPS_PAIRS.replace("500", "600").replace("c_pl[1] c_pl[2] c_pf[1]", "patom1 patom2 force")
              .replace("1 2 2.5", "1 2 9.0"))
    st = read_lammps(a, c, wall_types={2: "y-", 3: "y+"})
    assert st.meta["lammps"]["timestep"] == 600 and st.fn[0] == 9.0
    st = read_lammps(a, c, wall_types={2: "y-", 3: "y+"}, timestep=500)
    assert st.fn[0] == 2.5


@pytest.mark.parametrize("atoms, pairs, kwargs, message", [
    (LAMMPS_ATOMS.replace(" diameter", " dia"), LAMMPS_PAIRS, {}, "missing column radius"),
    (LAMMPS_ATOMS.replace("xs ys zs", "xs ys qq"), LAMMPS_PAIRS, {}, "missing position columns"),
    (LAMMPS_ATOMS, LAMMPS_PAIRS, {"columns": None}, "missing column for the first atom id"),
    (LAMMPS_ATOMS, LAMMPS_PAIRS.replace("3 4 0.5", "3 44 0.5"), {}, "atom ids missing from the atom dump"),
    (LAMMPS_ATOMS.rsplit("\n", 3)[0] + "\n", LAMMPS_PAIRS, {}, "truncated"),
    (LAMMPS_ATOMS.replace("1 2 0.25 0.0 0.5 1.0 0", "1 2 0.25 0.0 0.5 1.0"), LAMMPS_PAIRS, {}, "expected 7 columns"),
    (LAMMPS_ATOMS.replace("0.75 0.5", "0.75 abc"), LAMMPS_PAIRS, {}, "non-numeric"),
    (LAMMPS_ATOMS, LAMMPS_PAIRS.replace("500", "501"), {}, "timesteps differ"),
    ("hello world\n", LAMMPS_PAIRS, {}, "expected an 'ITEM:' header"),
    ("", LAMMPS_PAIRS, {}, "no 'ITEM: ATOMS' section"),
    (LAMMPS_PAIRS, LAMMPS_PAIRS, {}, "expected 'NUMBER OF ATOMS'"),
    (LAMMPS_ATOMS, LAMMPS_PAIRS, {"wall_types": {2: "y-", 3: "up"}}, "wall spec 'up'"),
    (LAMMPS_ATOMS, LAMMPS_PAIRS, {"wall_types": {2: "y-"}}, "no axis has walls on both sides"),
    (LAMMPS_ATOMS.replace("pp ff pp", "xy xz yz pp ff pp").replace("0.0 2.0", "0.0 2.0 0.3"), LAMMPS_PAIRS,
     {}, "box bounds need 3 numbers per line"),
], ids=lambda v: v if isinstance(v, str) and len(v) < 45 and "ITEM" not in v else "")
def test_bad_inputs(tmp_path, atoms, pairs, kwargs, message):
    a = write(tmp_path, "a", atoms)
    c = write(tmp_path, "c", pairs)
    kw = {"wall_types": {2: "y-", 3: "y+"}, "columns": {"id1": 1, "id2": 2, "fn": 3}}
    kw.update(kwargs)
    with pytest.raises(StateError, match=message.replace("(", r"\(").replace("[", r"\[")):
        read_lammps(a, c, **kw)


def test_triclinic_with_tilt_is_refused(tmp_path):
    atoms = LAMMPS_ATOMS.replace("pp ff pp", "xy xz yz pp ff pp").replace("0.0 2.0", "0.0 2.0 0.3") \
        .replace("0.0 3.0", "0.0 3.0 0").replace("-0.5 0.5", "-0.5 0.5 0")
    a = write(tmp_path, "a", atoms)
    c = write(tmp_path, "c", LAMMPS_PAIRS)
    with pytest.raises(StateError, match="triclinic"):
        read_lammps(a, c, wall_types={2: "y-", 3: "y+"}, columns={"id1": 1, "id2": 2, "fn": 3})


def test_missing_file_named(tmp_path):
    c = write(tmp_path, "c", LAMMPS_PAIRS)
    with pytest.raises(StateError, match="nope.dump: no such file"):
        read_lammps(tmp_path / "nope.dump", c)


def test_specs():
    assert parse_wall_spec("x+") == Wall("x+", 0, 1)
    assert parse_wall_spec("left:x-") == Wall("left", 0, -1)
    assert parse_wall_spec(("w", 2, -1)) == Wall("w", 2, -1)
    assert parse_axes("x,y") == (0, 1) and parse_axes("z") == (2,) and parse_axes([1]) == (1,)
    with pytest.raises(StateError, match="expected letters"):
        parse_axes("q")
