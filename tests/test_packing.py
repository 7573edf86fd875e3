"""Packing statistics (granperc.analysis.packing) against hand-computed fixtures, and the `packing` command."""

import os
import subprocess
import sys

import numpy as np
import pytest

from granperc import GranpercError, State, UndefinedError, Wall
from granperc.analysis.packing import PackingStats


def square_lattice(n=4, m=3, fn=1.0):
    """n x m grains (d = 1, touching) periodic in x, rows of wall particles below and above."""
    gx, gy = np.meshgrid(np.arange(n, dtype=float), np.arange(m, dtype=float), indexing="ij")
    pos = [np.column_stack([gx.ravel(), gy.ravel()])]
    wall = [np.full(n * m, -1)]
    pos.append(np.column_stack([np.arange(n, dtype=float), np.full(n, -1.0)]))
    wall.append(np.zeros(n, int))
    pos.append(np.column_stack([np.arange(n, dtype=float), np.full(n, float(m))]))
    wall.append(np.ones(n, int))
    pos = np.vstack(pos)
    wall = np.concatenate(wall)
    idx = lambda i, j: (i % n) * m + j  # noqa: E731
    pairs = []
    for i in range(n):
        for j in range(m):
            pairs.append((idx(i, j), idx(i + 1, j)))          # horizontal, periodic
            if j + 1 < m:
                pairs.append((idx(i, j), idx(i, j + 1)))      # vertical
        pairs.append((n * m + i, idx(i, 0)))                  # bottom wall
        pairs.append((n * m + n + i, idx(i, m - 1)))          # top wall
        if i + 1 < n:
            pairs.append((n * m + i, n * m + i + 1))          # wall-wall: never a contact
    return State.from_arrays(pos, np.full(len(pos), 0.5), pairs, np.full(len(pairs), fn), dim=2,
                             box_lo=[-0.5, -2, -1], box_hi=[n - 0.5, m + 1, 1], periodic=[True, False, False],
                             perc_axes=[1], wall=wall, walls=[Wall("y-", 1, -1), Wall("y+", 1, 1)])


def test_square_lattice_fraction_and_coordination():
    ps = PackingStats().compute(square_lattice(4, 3))
    # domain: the period 4 along x, wall faces -0.5 .. 2.5 along y: 12 unit cells of one disk each
    np.testing.assert_allclose(ps.domain, [[-0.5, 3.5], [-0.5, 2.5]])
    assert ps.fraction == pytest.approx(np.pi / 4, rel=1e-12)
    assert ps.z == pytest.approx(4.0) and ps.z_all == pytest.approx(4.0)
    assert ps.rattler_fraction == 0.0


def test_rattlers_are_removed_iteratively():
    # wall particle - g1 - g2 - g3 in a line: g3 has one contact, then g2, then g1 (only the wall left)
    pos = [[0, 0], [1, 0], [2, 0], [3, 0], [0.5, 5]]
    wall = [0, -1, -1, -1, -1]
    pairs = [[0, 1], [1, 2], [2, 3]]
    st = State.from_arrays(pos, [0.5] * 5, pairs, [1, 1, 1], dim=2, box_lo=[-0.5, -1, -1], box_hi=[10, 10, 1],
                           perc_axes=[0], wall=wall, walls=[Wall("x-", 0, -1)])
    ps = PackingStats().compute(st)
    assert ps.rattler.tolist() == [False, True, True, True, True]
    assert np.isnan(ps.z)
    assert ps.z_all == pytest.approx(5 / 4)  # ends on grains 2 + 2 + 1 + 0 over 4 grains
    # with min_contacts=1 only the isolated grain rattles
    ps1 = PackingStats(min_contacts=1).compute(st)
    assert ps1.rattler.tolist() == [False, False, False, False, True]
    assert ps1.z == pytest.approx(5 / 3)


def test_zero_force_contacts_do_not_bear_load():
    st = square_lattice(4, 3, fn=0.0)
    ps = PackingStats().compute(st)
    assert ps.z_all == 0.0 and ps.rattler_fraction == 1.0 and np.isnan(ps.z)


def test_bad_input():
    with pytest.raises(GranpercError, match="min_contacts"):
        PackingStats(min_contacts=0)
    with pytest.raises(GranpercError, match="min_contacts"):
        PackingStats(min_contacts=True)
    st = square_lattice(3, 2)
    ng = st.n_grains
    only_walls = State.from_arrays(st.pos[ng:], st.radius[ng:], np.zeros((0, 2), int), [], dim=2,
                                   box_lo=st.box_lo, box_hi=st.box_hi, periodic=st.periodic, perc_axes=[1],
                                   wall=st.wall[ng:], walls=st.walls)
    with pytest.raises(UndefinedError, match="no grains"):
        PackingStats().compute(only_walls)
    with pytest.raises(Exception, match="call compute"):
        PackingStats().z


def test_packing_command(tmp_path):
    a = square_lattice(4, 3).save(tmp_path / "a.npz")
    b = square_lattice(5, 2).save(tmp_path / "b.npz")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "granperc.cli", "packing", a, b, "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    import pandas as pd

    df = pd.read_csv(out / "packing.csv")
    assert list(df.columns) == ["state", "n_grains", "fraction", "z", "z_all", "rattler_fraction", "pressure"]
    np.testing.assert_allclose(df["fraction"], np.pi / 4)
    # Love-Weber: every contact (length 1, or 1/2 to a wall) carries fn = 1 over one unit area per grain
    np.testing.assert_allclose(df["pressure"], 1.0)
    np.testing.assert_allclose(df["z"], 4.0)
    assert df["n_grains"].tolist() == [12, 10]
    summ = pd.read_csv(out / "packing_summary.csv", index_col=0)
    assert summ.loc["n_grains", "mean"] == pytest.approx(11.0)
    assert summ.loc["n_grains", "sd"] == pytest.approx(np.std([12, 10], ddof=1))
    assert os.path.exists(out / "run.json")
    bad = subprocess.run([sys.executable, "-m", "granperc.cli", "packing", str(tmp_path / "missing.npz")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "no such file" in bad.stderr and "Traceback" not in bad.stderr


def test_results_before_compute_and_recompute():
    from granperc.analysis._compute import NotComputedError

    ps = PackingStats()
    for name in ("fraction", "domain", "z", "z_all", "rattler", "rattler_fraction", "n_grains"):
        with pytest.raises(NotComputedError, match=f"PackingStats.{name}: call compute"):
            getattr(ps, name)
    a = ps.compute(square_lattice(4, 3)).as_dict()
    b = ps.compute(square_lattice(5, 3)).as_dict()
    assert a["n_grains"] == 12 and b["n_grains"] == 15 and ps.rattler.shape == (15 + 10,)


def test_coordination_of_is_the_packing_definition():
    from granperc.analysis.packing import coordination_of

    st = square_lattice(4, 3)
    st.fn[:3] = 0.0  # a few contacts carry nothing: rattlers appear
    ps = PackingStats(min_contacts=3).compute(st)
    ci = st.contact_index()
    grain = st.wall < 0
    keep = (st.fn > 0) & (grain[ci[:, 0]] | grain[ci[:, 1]])
    z, z_all, rattler = coordination_of(ci[keep, 0], ci[keep, 1], grain, 3)
    assert (z, z_all) == (ps.z, ps.z_all) and np.array_equal(rattler, ps.rattler)
