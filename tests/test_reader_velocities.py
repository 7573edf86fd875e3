"""Velocities and angular velocities read from LIGGGHTS and LAMMPS atom dumps (issue 32, item 5): the
columns vx vy vz and omegax omegay omegaz become the state's optional ``vel`` and ``angvel``, row for row with
the atoms; velocities follow the length unit (length / time), angular velocities do not (1 / time); a dump
without them gives a state without them."""

import os

import numpy as np
import pytest

from granperc.io.formats import read_state
from granperc.io.lammps import read_lammps
from granperc.io.liggghts import read_liggghts

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "liggghts")
ATOMS, PAIRS = os.path.join(DATA, "atoms.dump"), os.path.join(DATA, "pairs.dump")
WALLS = {2: "bottom:z-", 3: "top:z+"}


def _with_motion(path, out):
    """A copy of the atom dump ``path`` with vx vy vz omegax omegay omegaz columns: v = (id, -2 id, 0.5) / 1000,
    w = (0, 0.1 id, -id) / 100 (values that name their atom)."""
    lines = open(path).read().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
    lines[k] = lines[k].rstrip() + " vx vy vz omegax omegay omegaz"
    for i in range(k + 1, len(lines)):
        a = int(lines[i].split()[0])
        lines[i] = lines[i].rstrip() + f" {a / 1000:.17g} {-2 * a / 1000:.17g} 0.0005 0 {0.1 * a / 100:.17g} {-a / 100:.17g}"
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")
    return str(out)


def _expected(ids):
    v = np.column_stack([ids / 1000.0, -2 * ids / 1000.0, np.full(len(ids), 0.0005)])
    w = np.column_stack([np.zeros(len(ids)), 0.1 * ids / 100.0, -ids / 100.0])
    return v, w


def test_liggghts_and_lammps_dumps_carry_velocities(tmp_path):
    atoms = _with_motion(ATOMS, tmp_path / "atoms.dump")
    st = read_liggghts(atoms, PAIRS, wall_types=WALLS)
    v, w = _expected(st.ids.astype(float))
    np.testing.assert_array_equal(st.vel, v)
    np.testing.assert_array_equal(st.angvel, w)
    plain = read_liggghts(ATOMS, PAIRS, wall_types=WALLS)
    assert plain.vel is None and plain.angvel is None
    np.testing.assert_array_equal(plain.pos, st.pos)           # the new columns change nothing else
    # through read_state (convert, analyze --format): lengths in d_p, so v / d_mean; w unchanged
    scaled = read_state([atoms, PAIRS], "liggghts", wall_types=WALLS)
    L = scaled.meta["units"]["length_unit"]
    assert L == pytest.approx(np.mean(2 * st.radius[st.wall < 0]))
    np.testing.assert_allclose(scaled.vel, v / L, rtol=1e-15)
    np.testing.assert_array_equal(scaled.angvel, w)


def test_saved_state_keeps_read_velocities(tmp_path):
    atoms = _with_motion(ATOMS, tmp_path / "atoms.dump")
    st = read_liggghts(atoms, PAIRS, wall_types=WALLS)
    from granperc.state import load_state
    st.save(str(tmp_path / "s.npz"))
    back = load_state(str(tmp_path / "s.npz"))
    np.testing.assert_array_equal(back.vel, st.vel)
    np.testing.assert_array_equal(back.angvel, st.angvel)


LMP = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "lammps_walls")
LMP_COLUMNS = {"id1": "c_pl[1]", "id2": "c_pl[2]", "fn": "c_pf[1]", "ftx": "c_pf[2]", "fty": "c_pf[3]",
               "ftz": "c_pf[4]"}


def test_lammps_reader_pads_virtual_wall_particles_with_zero_velocity(tmp_path):
    """The LAMMPS wall fixture (fix wall/gran ... contacts) with velocity columns: the atoms' rows as read,
    the virtual wall particles (fixed walls) at rest."""
    atoms = _with_motion(os.path.join(LMP, "atoms.dump"), tmp_path / "atoms.dump")
    st = read_lammps(atoms, os.path.join(LMP, "pairs.dump"), columns=LMP_COLUMNS,
                     wall_fixes={"floor": "floor:z-", "xwalls": "x"}, perc_axes="xz")
    n_atoms = int(st.meta["lammps"]["atoms"])
    assert st.n_particles > n_atoms   # virtual wall particles were appended
    v, w = _expected(st.ids[:n_atoms].astype(float))
    np.testing.assert_array_equal(st.vel[:n_atoms], v)
    np.testing.assert_array_equal(st.angvel[:n_atoms], w)
    assert np.all(st.vel[n_atoms:] == 0) and np.all(st.angvel[n_atoms:] == 0)
