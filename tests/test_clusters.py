"""Seeded clusters on fixtures whose sizes, S, Fbar, N, R_g and P_cl are known by hand."""

import numpy as np
import pytest

from granperc.analysis.clusters import SeededClusters
from granperc.errors import GranpercError, UndefinedError
from granperc.analysis.graph import TripletGraph
from granperc.state import State, Wall

R = np.array([0.0, 0.5, 1.0])


def lattice(L, H):
    """L x H grains on a unit square lattice, a row of wall particles below (y-) and above (y+)."""
    pos, wall = [], []
    for i in range(1, L + 1):
        for j in range(0, H + 2):
            pos.append((i, j, 0.0))
            wall.append(0 if j == 0 else (1 if j == H + 1 else -1))
    pos = np.array(pos, float)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    i, j = np.nonzero(np.triu(np.abs(d - 1) < 1e-9, 1))
    return State.from_arrays(pos, np.full(len(pos), 0.5), np.column_stack([i, j]), np.ones(len(i)),
                             dim=2, box_lo=[0, -0.5, 0], box_hi=[L + 1, H + 1.5, 0], perc_axes=(1,),
                             wall=np.array(wall), walls=[Wall("y-", 1, -1), Wall("y+", 1, 1)])


def line(n, angle_deg, periodic=False, L=None, fn=None):
    """n grains in a straight line at angle_deg to x, all grains (no walls), unit spacing."""
    a = np.deg2rad(angle_deg)
    k = np.arange(n)
    pos = np.column_stack([k * np.cos(a), k * np.sin(a), np.zeros(n)]) + [0.3, 2.0, 0]
    lo, hi = [0, 0, 0], [L or n + 1, n + 3, 0]
    if periodic:
        pos[:, 0] = np.mod(pos[:, 0], L)
    c = np.column_stack([k[:-1], k[1:]])
    return State.from_arrays(pos, np.full(n, 0.5), c, np.ones(n - 1) if fn is None else fn, dim=2,
                             box_lo=lo, box_hi=hi, periodic=(periodic, False, False), perc_axes=(1,),
                             boundary_width=0.5)


def test_square_lattice_sizes_by_hand():
    L, H = 4, 3
    c = SeededClusters(r=R, seed_fraction="all", spanning_sample="all").compute(lattice(L, H))
    # at r = 0.5 and 1 clusters are straight segments: per column (H + 1 contacts) sizes 1..H twice
    # non-spanning plus 2 spanning (from each wall); per row (L - 1 contacts) sizes 1..L-1 twice
    for i in (1, 2):
        s, n = c.size_distribution(i)
        assert np.array_equal(s, [1, 2, 3]) and np.array_equal(n, [2 * (L + H)] * 3)
        assert c.S[i] == pytest.approx(14 / 6)
        assert c.S_num[i] == 14 * 14 and c.S_den[i] == 14 * 6
        assert c.n_spanning[i] == 2 * L
        assert c.sizes[c.spanning[:, i], i].tolist() == [H + 1] * (2 * L)
    # at r = 0 right-angle turns join everything a directed walk can reach
    assert c.n_spanning[0] > 2 * L
    assert c.Fbar == pytest.approx([1, 1, 1])


def test_chain_statistics_by_hand():
    # 5 grains between wall particles (see test_graph): sizes 1..5 twice non-spanning, 2 spanning
    n = 7
    pos = np.column_stack([np.zeros(n), np.arange(n), np.zeros(n)])
    wall = np.full(n, -1); wall[0], wall[-1] = 0, 1
    fn = np.array([1.0, 2, 3, 4, 5, 6])
    st = State.from_arrays(pos, np.full(n, 0.5), np.column_stack([np.arange(6), np.arange(1, 7)]), fn,
                           dim=2, box_lo=[-1, -0.5, 0], box_hi=[1, 6.5, 0], perc_axes=(1,), wall=wall,
                           walls=[Wall("y-", 1, -1), Wall("y+", 1, 1)])
    c = SeededClusters(r=R, seed_fraction="all", spanning_sample="all").compute(st)
    assert c.mean_force == 3.5 and c.n_grains == 5
    assert c.S == pytest.approx([110 / 30] * 3)
    # the downward cluster of size s from contact q = s-1 holds contacts 0..s-1 (mean force (s+1)/2);
    # the upward one of size s holds contacts 6-s..5 (mean force 6.5 - s/2); spanning ones: 3.5
    mean = (sum((s + 1) / 2 + 6.5 - s / 2 for s in range(1, 6)) + 2 * 3.5) / 12
    assert c.Fbar == pytest.approx([mean / 3.5] * 3)
    assert c.N == pytest.approx([(2 * 15 / 5 + 2) / 12] * 3)
    # R_g of s + 1 collinear unit-spaced particles: sqrt(((s+1)^2 - 1) / 12)
    rg = np.mean([np.sqrt(((s + 1) ** 2 - 1) / 12) for s in range(1, 6)])
    assert c.Rg == pytest.approx([rg] * 3)


def test_rg_unwrapped_across_periodic_boundary():
    # straight line of 6 grains along x, wrapped in a box periodic in x of length 7
    st = line(6, 0.0, periodic=True, L=7.0)
    assert st.pos[:, 0].max() < 7
    c = SeededClusters(r=R, seed_fraction="all").compute(st)
    # no boundary touched: nothing spans; sizes 1..5 twice; R_g of s + 1 points
    assert not c.spanning.any()
    assert c.notes[1] == "no contact touches boundary y- or boundary y+"
    assert np.isfinite(c.Fbar).all() and c.n_spanning.sum() == 0
    rg = np.mean([np.sqrt(((s + 1) ** 2 - 1) / 12) for s in range(1, 6)])
    assert c.Rg == pytest.approx([rg] * 3)


def test_orientation_of_straight_lines():
    c = SeededClusters(r=R, seed_fraction="all", n_theta=4).compute(line(5, 60.0))
    assert np.array_equal(c.theta_edges, [0, 45, 90, 135, 180])
    # vectors from a seed midpoint to other midpoints point at 60 or 240 degrees -> 60 (mod 180)
    assert np.allclose(c.P_cl, [[0, 1, 0, 0]] * 3)
    c = SeededClusters(r=R, seed_fraction="all", n_theta=4).compute(line(5, 170.0))
    assert np.allclose(c.P_cl, [[0, 0, 0, 1]] * 3)


def test_bad_parameters():
    for bad in (0, 0.0, 1.5, -0.1, "half", None):
        with pytest.raises(GranpercError, match="seed_fraction"):
            SeededClusters(seed_fraction=bad)
    with pytest.raises(GranpercError, match="spanning_sample"):
        SeededClusters(spanning_sample=-1)
    with pytest.raises(GranpercError, match="n_theta"):
        SeededClusters(n_theta=0)
    c = SeededClusters(r=R, seed_fraction="all").compute(line(4, 0.0))
    with pytest.raises(GranpercError, match="out of range"):
        c.size_distribution(3)


def test_integer_parameters_reject_bools_and_floats_accept_numpy_ints():
    for name, bad in (("spanning_sample", True), ("spanning_sample", 2.0), ("n_theta", True),
                      ("n_theta", 4.0), ("n_jobs", False), ("n_jobs", 1.0)):
        with pytest.raises(GranpercError, match=f"^{name}: must be "):
            SeededClusters(**{name: bad})
    c = SeededClusters(spanning_sample=np.int32(3), n_theta=np.int64(4), n_jobs=np.int16(2))
    assert (c.spanning_sample, c.n_theta, c.n_jobs) == (3, 4, 2)
    with pytest.raises(GranpercError, match=r"^r grid: cannot convert to a float array \("):
        SeededClusters(r=["a"])


def test_results_before_compute_say_so():
    from granperc.analysis.forceperc import ForcePercolation
    from granperc.analysis.percolation import Percolation

    for obj, name in ((SeededClusters(), "S"), (SeededClusters(), "spanning"), (Percolation(), "r_span"),
                      (TripletGraph(), "edges"), (ForcePercolation(), "r_m")):
        with pytest.raises(GranpercError, match=f"{name}: call compute"):
            getattr(obj, name)
    with pytest.raises(GranpercError, match="call compute"):
        SeededClusters().compute(TripletGraph())


def test_no_contacts():
    st = line(3, 0.0)
    st2 = State.from_arrays(st.pos, st.radius, np.zeros((0, 2)), np.zeros(0), dim=2, box_lo=st.box_lo,
                            box_hi=st.box_hi, perc_axes=(1,))
    with pytest.raises(UndefinedError, match="no contacts"):
        SeededClusters().compute(st2)


def test_threads_give_the_same_result(monkeypatch):
    import granperc.analysis.clusters as gc

    g = TripletGraph().compute(lattice(6, 5))
    a = SeededClusters(r=R, seed_fraction="all", spanning_sample=5, seed=3, n_jobs=1).compute(g)
    b = SeededClusters(r=R, seed_fraction="all", spanning_sample=5, seed=3, n_jobs=3).compute(g)
    assert np.array_equal(a.sizes, b.sizes) and np.array_equal(a.S_num, b.S_num)
    assert np.allclose(a.Fbar, b.Fbar) and np.allclose(a.Rg, b.Rg) and np.allclose(a.N, b.N)
    assert np.allclose(a.P_cl, b.P_cl, equal_nan=True)
    # with many blocks (small SEED_BLOCK) the threaded sums are bit-identical to one thread
    monkeypatch.setattr(gc, "SEED_BLOCK", 7)
    c1 = SeededClusters(r=R, seed_fraction="all", spanning_sample=5, seed=3, n_jobs=1).compute(g)
    c4 = SeededClusters(r=R, seed_fraction="all", spanning_sample=5, seed=3, n_jobs=4).compute(g)
    for name in ("sizes", "S_num", "S_den", "Fbar", "Rg", "N", "P_cl"):
        assert np.array_equal(getattr(c1, name), getattr(c4, name), equal_nan=name != "sizes"), name
    assert np.array_equal(c1.sizes, a.sizes)
    assert SeededClusters().n_jobs == gc.available_cores() >= 1
    with pytest.raises(GranpercError, match="n_jobs"):
        SeededClusters(n_jobs=0)
    with pytest.raises(GranpercError, match="n_jobs"):
        SeededClusters(n_jobs="many")


def test_small_fraction_gives_at_least_one_seed_and_accepts_graph():
    g = TripletGraph().compute(lattice(3, 3))
    c = SeededClusters(r=R, seed_fraction=1e-6, seed=1).compute(g)
    assert len(c.seeds) == 1 and c.graph is g
