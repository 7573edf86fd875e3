"""3D plane shear (scenarios/shear3d.py) and the 3D sheared column (scenarios/column3d.py).

Each scene runs once per module, for real (``yade -n -x``), at a tiny size.
The checks are physical: the imposed wall velocity is what the wall particles
did between two states (displacement over time, modulo the period), the
strain reached is the target and follows 2 Vw t / h, the volume is constant at
the requested volume fraction, the Savage number is the SPEC formula of the
reported stress, and the column's stationary wall carries vertical forces
(the wall shear stress) that the profile CSV sums bin by bin.
"""

import math
import os

import numpy as np
import pytest

from conftest import run_scene
from granperc.state import load_state

SHEAR = dict(Lx=4.0, Ly=4.0, Lz=4.0, Vw=0.5, strainSteady=0.5, strainEvery=0.5, strainEnd=1.0,
             reportDt=50.0, seed=4)
COLUMN = dict(width=4.0, length=4.0, height=6.0, pourHeight=0.6, pourFraction=0.15, keSettle=1e-4,
              Vw=0.5, strainSteady=0.25, strainEvery=0.25, strainEnd=0.5, reportDt=50.0, seed=5)


def _states(res, out, prefix):
    assert res.returncode == 0, res.stdout[-3000:]
    files = sorted(f for f in os.listdir(out) if f.startswith(prefix) and f.endswith(".npz"))
    return [load_state(os.path.join(out, f)) for f in files], [os.path.join(out, f) for f in files]


@pytest.fixture(scope="module")
def shear(tmp_path_factory):
    out = tmp_path_factory.mktemp("shear3d")
    res = run_scene("shear3d", SHEAR, out, timeout=300)
    return _states(res, out, "shear3d-")


@pytest.fixture(scope="module")
def column(tmp_path_factory):
    out = tmp_path_factory.mktemp("column3d")
    res = run_scene("column3d", COLUMN, out, timeout=300)
    return _states(res, out, "column3d-")


def _wall_dx(a, b, k, period):
    """x displacement of wall k's particles from state a to b, modulo the period, in (-period/2, period/2]."""
    ia = np.argsort(a.ids[a.wall == k])
    ib = np.argsort(b.ids[b.wall == k])
    dx = b.pos[b.wall == k, 0][ib] - a.pos[a.wall == k, 0][ia]
    return dx - period * np.round(dx / period)


@pytest.mark.yade
def test_shear3d_states_geometry_and_constant_volume(shear):
    states, _ = shear
    assert len(states) == 2  # strain 0.5 and 1.0
    for st in states:
        assert st.dim == 3 and st.periodic.tolist() == [True, False, True] and st.perc_axes == (1,)
        assert [w.name for w in st.walls] == ["y-", "y+"]
        g = st.is_grain
        yb = st.pos[st.wall == 0, 1].mean()
        yt = st.pos[st.wall == 1, 1].mean()
        h = yt - yb - 1.0  # between the inner faces
        assert h == pytest.approx(st.meta["gap"], abs=1e-9)
        vol = (math.pi / 6 * (2 * st.radius[g]) ** 3).sum()
        Lx, Lz = st.box_size[0], st.box_size[2]
        assert vol / (Lx * Lz * h) == pytest.approx(0.595, abs=1e-6)  # constant volume at phi
        assert np.all((st.pos[g, 1] > yb) & (st.pos[g, 1] < yt))
    assert states[0].meta["gap"] == pytest.approx(states[1].meta["gap"], abs=1e-12)


@pytest.mark.yade
def test_shear3d_imposed_wall_velocity_and_strain(shear):
    states, _ = shear
    a, b = states
    vw = SHEAR["Vw"]
    assert a.meta["top_wall_velocity"] == pytest.approx([vw, 0, 0])
    assert a.meta["bottom_wall_velocity"] == pytest.approx([-vw, 0, 0])
    dt = b.meta["time"] - a.meta["time"]
    L = a.box_size[0]
    for k, sign in ((1, +1), (0, -1)):
        dx = _wall_dx(a, b, k, L)
        expect = sign * vw * dt
        expect -= L * np.round(expect / L)
        assert np.allclose(dx, expect, atol=1e-6)  # every wall particle moved at the imposed velocity
    # strain reached, and strain = 2 Vw t / h
    assert b.meta["strain"] >= SHEAR["strainEnd"] - 1e-9
    assert b.meta["strain"] - a.meta["strain"] == pytest.approx(2 * vw * dt / a.meta["gap"], rel=1e-6)
    assert b.meta["strain"] < SHEAR["strainEnd"] + 2 * vw * 0.05 / a.meta["gap"] + 1e-9  # within one check


@pytest.mark.yade
def test_shear3d_stresses_and_savage_number(shear):
    states, _ = shear
    for st in states:
        syy = st.meta["sigma_yy"]
        assert syy > 0
        gd = 2 * SHEAR["Vw"] / st.meta["gap"]
        assert st.meta["gammadot"] == pytest.approx(gd)
        sa = (6 / math.pi) * gd ** 2 / syy
        assert st.meta["savage"] == pytest.approx(sa)
        assert st.meta["inertial"] == pytest.approx(math.sqrt(sa))
        # sigma_yy is the contact force of the grains on the two walls over the wall area
        area = st.box_size[0] * st.box_size[2]
        fy = 0.5 * (st.force[st.wall == 1, 1].sum() - st.force[st.wall == 0, 1].sum()) / area
        assert fy == pytest.approx(syy, rel=1e-9)
        # the grains resist the shear: the top wall (moving +x) is pulled back
        assert st.force[st.wall == 1, 0].sum() < 0


@pytest.mark.yade
def test_column3d_states_and_wall_motion(column):
    states, _ = column
    assert len(states) == 2  # strain 0.25 and 0.5
    a, b = states
    L = COLUMN["length"]
    assert [w.name for w in a.walls] == ["y-", "y+", "z-"]
    assert a.meta["stationary_wall"] == "y-" and a.meta["moving_wall"] == "y+"
    assert a.meta["moving_wall_velocity"] == pytest.approx([COLUMN["Vw"], 0, 0])
    assert a.meta["stationary_wall_velocity"] == pytest.approx([0, 0, 0])
    dt = b.meta["time"] - a.meta["time"]
    expect = COLUMN["Vw"] * dt
    expect -= L * np.round(expect / L)
    assert np.allclose(_wall_dx(a, b, 1, L), expect, atol=1e-6)
    assert np.allclose(_wall_dx(a, b, 0, L), 0.0, atol=1e-12)
    assert b.meta["strain"] >= COLUMN["strainEnd"] - 1e-9
    assert b.meta["strain"] - a.meta["strain"] == pytest.approx(COLUMN["Vw"] * dt / COLUMN["width"], rel=1e-6)
    for st in states:
        assert st.perc_axes == (2,) and st.periodic.tolist() == [True, False, False]
        assert st.box_hi[2] == pytest.approx(st.meta["free_surface"])
        assert st.meta["settled_fill_height"] >= COLUMN["height"] - 0.5


@pytest.mark.yade
def test_column3d_wall_shear_stress_recorded(column):
    states, paths = column
    bw = 2.0  # default binWidth
    L = COLUMN["length"]
    for st, path in zip(states, paths):
        on = st.wall == 0  # the stationary wall
        fz = st.force[on, 2]
        assert np.count_nonzero(fz) > 0 and np.abs(fz).sum() > 1e-3  # vertical forces on its particles
        prof = np.loadtxt(path.replace(".npz", "-profile.csv"), delimiter=",", skiprows=1).reshape(-1, 4)
        assert np.allclose(prof, np.column_stack([st.meta["profile_height"], st.meta["profile_stress"]]))
        k = np.floor((st.pos[on, 2] - st.meta["floor"]) / bw).astype(int)
        for j in range(len(prof)):
            f = st.force[on][k == j].sum(axis=0) / (bw * L)
            assert prof[j, 1:] == pytest.approx(f, abs=1e-9)
        assert np.abs(prof[:, 3]).sum() > 0  # sigma_yz profile is not all zero


@pytest.mark.yade
def test_shear3d_bad_parameters_fail_fast(tmp_path):
    res = run_scene("shear3d", dict(Ly=1.0), tmp_path, timeout=120)
    assert res.returncode == 2 and "Ly" in res.stdout and "two grain diameters" in res.stdout
    res = run_scene("column3d", dict(Vw=-1.0), tmp_path, timeout=120)
    assert res.returncode == 2 and "Vw" in res.stdout


def read_table_line(name, line=0):
    """Parameters of data line ``line`` of scenarios/NAME.table (values as Python literals)."""
    import ast
    from conftest import REPO
    rows = []
    with open(os.path.join(REPO, "scenarios", name + ".table")) as f:
        for raw in f:
            cols = raw.split("#")[0].split()
            if cols:
                rows.append(cols)
    head, vals = rows[0], rows[1 + line]
    return {h: ast.literal_eval(v) for h, v in zip(head, vals) if h != "description"}


def paper_check_run(name, tmp_path, max_steps, **expect):
    """Run line 0 of scenarios/NAME.table as a check run of ``max_steps`` steps; return its stdout.

    The table must hold the published contact model (kn, dtDiv) and the
    values ``expect``; the run must exit 0 after a check-run stop.
    """
    params = read_table_line(name)
    assert params["kn"] == 1.336e5 and params["dtDiv"] == 50.0
    for k, v in expect.items():
        assert params[k] == v, k
    params.update(outdir=str(tmp_path), maxSteps=max_steps)
    res = run_scene(name, params, tmp_path, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:]
    assert "check run: stopped at step" in res.stdout
    return res.stdout


@pytest.mark.yade
@pytest.mark.slow   # 25-30 s each: `make test-slow`
@pytest.mark.parametrize("name", ["shear3d", "column3d"])
def test_paper_table_starts(name, tmp_path):
    """The paper-scale table builds its scene and runs 3000 steps (check run, not to the end)."""
    paper_check_run(name, tmp_path, 3000)
