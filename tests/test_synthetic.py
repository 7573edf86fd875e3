"""Tests of granperc.generators.synthetic: small jammed packings are valid, jammed states."""

import numpy as np
import pytest
from scipy.spatial.distance import pdist, squareform

from granperc.errors import GranpercError
from granperc.state import load_state
from granperc.generators.synthetic import K_N, cached_packing, coordination, jammed_packing


@pytest.fixture(scope="module")
def pack2d():
    return jammed_packing(300, dim=2, seed=3)


@pytest.fixture(scope="module")
def pack3d():
    return jammed_packing(400, dim=3, seed=4)


def _overlaps(st):
    ci = st.contact_index()
    dist = np.linalg.norm(st.branch_vectors(ci)[:, : st.dim], axis=1)
    return st.radius[ci[:, 0]] + st.radius[ci[:, 1]] - dist, ci


def _all_overlapping_pairs(st):
    """Brute force: every pair of rows closer than the sum of radii (minimum image)."""
    p = st.pos[:, : st.dim]
    d = p[:, None, :] - p[None, :, :]
    for ax in range(st.dim):
        if st.periodic[ax]:
            L = st.box_size[ax]
            d[..., ax] -= L * np.round(d[..., ax] / L)
    dist = np.sqrt(np.sum(d**2, axis=-1))
    ov = st.radius[:, None] + st.radius[None, :] - dist
    i, j = np.nonzero(np.triu(ov > 0, 1))
    grain = st.wall < 0
    keep = grain[i] | grain[j]  # wall-wall pairs are not contacts
    return set(zip(i[keep].tolist(), j[keep].tolist()))


@pytest.mark.parametrize("which", ["pack2d", "pack3d"])
def test_valid_state_and_geometry(which, request):
    st = request.getfixturevalue(which)
    st.validate()
    assert st.perc_axes == (1,)
    assert [(w.name, w.axis, w.side) for w in st.walls] == [("y-", 1, -1), ("y+", 1, 1)]
    grains = st.wall < 0
    assert np.count_nonzero(grains) == (300 if st.dim == 2 else 400)
    d = 2 * st.radius[grains]
    assert d.min() >= 0.8 and d.max() <= 1.2
    assert np.allclose(2 * st.radius[~grains], 1.0)
    # wall particles at the two centre lines, grains strictly between them
    wy = st.pos[~grains, 1]
    assert set(np.round(wy, 9)) == {0.0, round(float(wy.max()), 9)}
    assert st.pos[grains, 1].min() > 0.0 and st.pos[grains, 1].max() < wy.max()
    assert st.periodic[0] and not st.periodic[1]
    assert st.periodic[2] == (st.dim == 3)


@pytest.mark.parametrize("which", ["pack2d", "pack3d"])
def test_contacts_are_exactly_the_overlapping_pairs(which, request):
    st = request.getfixturevalue(which)
    ov, ci = _overlaps(st)
    assert np.all(ov > 0)
    assert np.allclose(st.fn, K_N * ov, rtol=1e-9, atol=0)
    listed = set(map(tuple, np.sort(ci, axis=1).tolist()))
    assert listed == _all_overlapping_pairs(st)


@pytest.mark.parametrize("which,zlo,zhi", [("pack2d", 4.0, 4.6), ("pack3d", 6.0, 7.2)])
def test_overlaps_small_and_coordination_near_isostatic(which, zlo, zhi, request):
    st = request.getfixturevalue(which)
    ov, ci = _overlaps(st)
    dmin = 2 * np.minimum(st.radius[ci[:, 0]], st.radius[ci[:, 1]])
    # stated bounds: no overlap above 5% of the smaller diameter, mean below 1% of d_p
    assert np.max(ov / dmin) < 0.05
    assert np.mean(ov) < 0.01
    n = st.n_grains
    z_all, z_nr, n_ratt = coordination(ci, n, st.dim)  # grains are the first n rows
    assert zlo <= z_nr <= zhi
    assert n_ratt < 0.15 * n
    info = st.meta["packing"]
    assert info["z_nonrattler"] == pytest.approx(z_nr)


@pytest.mark.parametrize("which", ["pack2d", "pack3d"])
def test_mechanical_equilibrium_from_stored_forces(which, request):
    """Recompute the net force on every grain from fn and the branch vectors."""
    st = request.getfixturevalue(which)
    ci = st.contact_index()
    b = st.branch_vectors(ci)[:, : st.dim]
    nvec = b / np.linalg.norm(b, axis=1)[:, None]
    f = st.fn[:, None] * nvec  # force on the second particle
    F = np.zeros((st.n_particles, st.dim))
    np.add.at(F, ci[:, 1], f)
    np.add.at(F, ci[:, 0], -f)
    grains = st.wall < 0
    rms = np.sqrt(np.mean(np.sum(F[grains] ** 2, axis=1)))
    tol = st.meta["params"]["ftol"]
    assert rms / np.mean(st.fn) <= tol * 1.01
    assert rms / np.mean(st.fn) == pytest.approx(st.meta["packing"]["residual"], rel=0.05)


def test_reproducible_from_seed(pack2d):
    again = jammed_packing(300, dim=2, seed=3)
    assert np.array_equal(again.pos, pack2d.pos)
    assert np.array_equal(again.contacts, pack2d.contacts)
    other = jammed_packing(300, dim=2, seed=5)
    assert not np.allclose(other.radius[:300], pack2d.radius[:300])


def test_without_walls_and_not_periodic():
    st = jammed_packing(200, dim=2, seed=1, walls=False, periodic_x=False)
    assert st.walls == [] and not st.periodic.any()
    assert st.n_particles == 200
    lo, hi = st.box_lo, st.box_hi
    # flat boundaries hold the grains (overlap with a flat side below 5% of d)
    for ax in (0, 1):
        assert np.all(st.pos[:, ax] - st.radius > lo[ax] - 0.05)
        assert np.all(st.pos[:, ax] + st.radius < hi[ax] + 0.05)
    _, z_nr, _ = coordination(st.contact_index(), 200, 2)
    assert 3.8 <= z_nr <= 4.8


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(n=1), "at least 2 grains"),
        (dict(n=50, dim=4), "dim must be 2 or 3"),
        (dict(n=50, phi=1.2), "phi must be in"),
        (dict(n=50, d_min=1.3, d_max=1.2), "d_min <= d_max"),
        (dict(n=100, phi=0.5), "below jamming"),
        (dict(n=300, max_iter=10), "did not converge in 10 steps"),
    ],
)
def test_bad_input_raises_clear_error(kwargs, match):
    with pytest.raises(GranpercError, match=match):
        jammed_packing(**kwargs)


def test_cached_packing_reuses_and_rebuilds(tmp_path):
    path = str(tmp_path / "p.npz")
    a = cached_packing(path, n=100, dim=2, seed=2)
    b = cached_packing(path, n=100, dim=2, seed=2)
    assert np.array_equal(a.pos, b.pos)
    assert load_state(path).meta["params"]["seed"] == 2
    c = cached_packing(path, n=100, dim=2, seed=7)  # stale cache: rebuilt, not reused
    assert c.meta["params"]["seed"] == 7
    assert not np.allclose(c.pos, a.pos)


def test_fast_analysis_equals_naive_baseline_on_a_packing(pack2d):
    """A's fast path and benchmarks/naive.py (independent igraph BFS) agree on a jammed packing."""
    import os
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))
    from naive import compare_triplets, naive_clusters, naive_percolation

    from granperc.analysis.clusters import SeededClusters
    from granperc.analysis.graph import TripletGraph
    from granperc.analysis.percolation import Percolation

    g = TripletGraph().compute(pack2d)
    tri = compare_triplets(g)
    assert tri["n_fast"] == tri["n_naive"] > 1000
    assert tri["missing"] == tri["extra"] == 0 and tri["max_weight_diff"] < 1e-12
    p = Percolation().compute(g)
    c = SeededClusters(seed_fraction=0.05, seed=1, spanning_sample="all").compute(g)
    npc = naive_percolation(g)
    assert 0.3 < p.r_span_max < 1.0
    assert p.r_span_max == pytest.approx(npc["r_span_max"], abs=1e-12)
    assert np.array_equal(p.percolates, npc["percolates"][1])
    nc = naive_clusters(g, c.seeds)
    assert np.array_equal(c.sizes, nc["sizes"])
    assert np.array_equal(c.spanning, nc["spanning"])
    assert np.allclose(c.S, nc["S"], equal_nan=True)
    assert np.allclose(c.Fbar, nc["Fbar"], rtol=1e-12, equal_nan=True)


@pytest.mark.parametrize("which", ["pack2d", "pack3d"])
def test_coordination_is_packing_stats_frictionless(which, request):
    """One rattler definition: coordination() and the packing's meta are PackingStats(min_contacts=dim + 1)."""
    from granperc.analysis.packing import PackingStats

    st = request.getfixturevalue(which)
    ps = PackingStats(min_contacts=st.dim + 1).compute(st)
    z_all, z_nr, n_ratt = coordination(st.contact_index(), st.n_grains, st.dim)
    assert (z_all, z_nr, n_ratt) == (ps.z_all, ps.z, int(ps.rattler.sum()))
    info = st.meta["packing"]
    assert (info["z_mean"], info["z_nonrattler"], info["n_rattlers"]) == (z_all, z_nr, n_ratt)


def test_coordination_rattlers_cascade():
    """A grain left with too few contacts once its rattling neighbours go is a rattler too."""
    # grain 0: 3 contacts (1, 2, 3); grains 1, 2: one contact each (rattlers in 2D); then 0 has one left;
    # grains 3-6: a tetrahedron of contacts, 4-6 also touching wall particle 7
    pairs = [(0, 1), (0, 2), (0, 3), (3, 4), (3, 5), (3, 6), (4, 5), (4, 6), (5, 6), (4, 7), (5, 7), (6, 7)]
    z_all, z_nr, n_ratt = coordination(pairs, 7, 2)  # row 7 is a wall particle
    assert n_ratt == 3
    assert z_all == pytest.approx(21 / 7) and z_nr == pytest.approx(15 / 4)  # walls count as partners
    assert coordination(np.zeros((0, 2), int), 3, 2) == (0.0, 0.0, 3)
