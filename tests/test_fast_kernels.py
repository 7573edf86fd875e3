"""The kernels of issue 33 against their references: the same numbers, bit for bit where stated.

* ``rgg_cell_pairs`` (the RGG's cell list) against ``cKDTree.query_pairs`` and a brute-force
  distance matrix: the same points, links and per-link arrays;
* ``widest_flood`` (threshold floods + 4-ary heap) against ``widest_search`` (the binary-heap
  reference), with ties, NaN weights, early stop and full passes;
* ``span_layout`` + ``span_search`` (r_span on a state, no triplet edge) against the stored-graph
  search, the reference search and python-igraph reachability;
* ``seed_clusters`` against ``seed_clusters_reference`` bit for bit, and ``block_clusters`` against
  both (integer results bit for bit, Fbar and R_g to rounding), on the brute-force test's random
  states (2D and 3D, periodic, walls, wall-less sides) and on RGGs.
"""

import numpy as np
import pytest

from granperc.analysis.clusters import SEED_BLOCK, SeededClusters, _periodic_wraps
from granperc.errors import GranpercError
from granperc.analysis.graph import R_TOL, TripletGraph
from granperc.analysis.kernels import (block_clusters, seed_clusters, seed_clusters_reference, widest_flood,
                              widest_search)
from granperc.analysis.percolation import Percolation, SpanLayout, spanning_threshold
from granperc.generators.rgg import _pairs_closer_than, random_geometric_graph, rgg_count, rgg_radius
from test_bruteforce import random_state

STATE_ARRAYS = ("ids", "pos", "radius", "mass", "wall", "fn", "ft", "cpoint", "box_lo", "box_hi", "periodic",
                "gravity")


def same_up_to_contact_order(a, b):
    """Bit-identical states but for the order of the contacts (every per-contact array permuted alike)."""
    oa = np.lexsort((a.contacts[:, 1], a.contacts[:, 0]))
    ob = np.lexsort((b.contacts[:, 1], b.contacts[:, 0]))
    assert a.contacts[oa].tobytes() == b.contacts[ob].tobytes()
    for name in STATE_ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        if name in ("fn", "ft", "cpoint"):
            x, y = x[oa], y[ob]
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), name
    assert a.meta == b.meta and a.boundary_width == b.boundary_width and a.perc_axes == b.perc_axes


# ----------------------------------------------------------------- RGG pairs
@pytest.mark.parametrize("L,seeds", [(2.5, range(8)), (5, range(6)), (12, range(4)), (40, (0, 7)), (160, (3,))])
@pytest.mark.parametrize("poisson", [False, True])
def test_cell_list_gives_the_k_d_tree_graph(L, seeds, poisson):
    for seed in seeds:
        cells = random_geometric_graph(L, seed=seed, poisson=poisson)
        same_up_to_contact_order(cells, random_geometric_graph(L, seed=seed, poisson=poisson, finder="kdtree"))
        assert np.all(cells.contacts[:, 0] < cells.contacts[:, 1])
        cells.validate()


def test_cell_list_other_densities_and_brute_force():
    R = rgg_radius()
    for rho, k in ((1.0, 4.5), (0.2, 9.0), (0.6363, 20.0)):
        same_up_to_contact_order(random_geometric_graph(15, seed=11, rho=rho, k_mean=k),
                                 random_geometric_graph(15, seed=11, rho=rho, k_mean=k, finder="kdtree"))
    st = random_geometric_graph(9, seed=5)
    xy = st.pos[:, :2]
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(d < R, k=1))
    assert sorted(map(tuple, st.contacts.tolist())) == sorted(zip(i.tolist(), j.tolist()))


def test_cell_list_on_a_lattice_at_distance_R_and_a_buffer_too_small(monkeypatch):
    """Pairs at distance R to rounding (dropped by d < R), points on cell edges, and the retry when the
    expected number of links is too small a buffer (k_mean far below the real degree)."""
    from granperc.generators import rgg as rgg_mod
    from granperc.analysis.kernels import rgg_cell_pairs

    R = rgg_radius()
    k = 40
    g = np.arange(k) * (R / 2)
    xy = np.column_stack([np.repeat(g, k), np.tile(g, k)]).astype(float)
    xy += np.random.default_rng(0).uniform(0, 1e-15, size=xy.shape) * (np.arange(len(xy)) % 3 == 0)[:, None]
    side = k * R / 2 + 1e-9
    ref = _pairs_closer_than(xy, R)
    for k_mean in (6.0, 0.01):  # 0.01: a buffer of 1024 rows for 10^4 links, made again at the right size
        pairs, cpoint, first = rgg_mod._cell_pairs(xy, R, side, 0.0, k_mean)
        o1 = np.lexsort((pairs[:, 1], pairs[:, 0]))
        o2 = np.lexsort((ref[0][:, 1], ref[0][:, 0]))
        assert pairs[o1].tobytes() == ref[0][o2].tobytes() and first == -1
        assert cpoint[o1, 0].tobytes() == (ref[1] + 0.5 * ref[3])[o2].tobytes()
        assert cpoint[o1, 1].tobytes() == (ref[2] + 0.5 * ref[4])[o2].tobytes()
        assert np.all(cpoint[:, 2] == 0.0)
    # the count beyond the capacity is returned, so a caller can size the buffer
    small = np.empty((5, 2), dtype=np.int64), np.empty((5, 3))
    m, _ = rgg_cell_pairs(xy, R, side, 0.0, *small)
    assert m == len(ref[0])


def test_cell_list_reports_the_coincident_pair():
    from granperc.generators import rgg as rgg_mod

    xy = np.random.default_rng(3).uniform(0, 10, size=(200, 2))
    xy[17] = xy[120]
    pairs, _, first = rgg_mod._cell_pairs(xy, 1.0, 10.0, 1e-9, 6.0)
    assert first >= 0 and sorted(pairs[first].tolist()) == [17, 120]
    with pytest.raises(GranpercError, match="finder"):
        random_geometric_graph(10, finder="grid")


# ----------------------------------------------------------------- widest paths
def _random_csr(rng, nv, deg, ties=False, nan=False):
    indptr = np.concatenate([[0], np.cumsum(rng.integers(0, deg + 1, size=nv))]).astype(np.int64)
    ne = int(indptr[-1])
    indices = rng.integers(0, nv, size=ne).astype(np.int64)
    w = rng.integers(0, 5, size=ne) / 4.0 if ties else rng.random(ne)
    if nan:
        w[rng.random(ne) < 0.05] = np.nan
    return indptr, indices, w


def test_flood_search_equals_the_reference_search():
    rng = np.random.default_rng(7)
    for trial in range(60):
        nv = int(rng.integers(2, 300))
        indptr, indices, w = _random_csr(rng, nv, 4, ties=trial % 3 == 0, nan=trial % 5 == 0)
        src = rng.random(nv) < 0.05
        tgt = rng.random(nv) < 0.05 if trial % 4 else np.zeros(nv, dtype=bool)
        best_ref, ans_ref = widest_search(indptr, indices, w, src, tgt)
        best = np.empty(nv)
        ans = widest_flood(indptr, indices, w, src, tgt, best)
        assert np.float64(ans).tobytes() == np.float64(ans_ref).tobytes()
        if not tgt.any():  # full pass: every value, bit for bit
            assert best.tobytes() == best_ref.tobytes()


# ----------------------------------------------------------------- r_span on a state
def test_state_path_r_span_equals_the_stored_graph_and_the_reference_on_random_states():
    for k in range(120):
        st = random_state(k)
        try:
            a = Percolation().compute(st)
        except Exception as exc:  # the same refusal on the graph path
            with pytest.raises(type(exc)):
                Percolation().compute(TripletGraph().compute(st))
            continue
        g = TripletGraph().compute(st)
        g.indptr
        b = Percolation().compute(g)
        gs = TripletGraph(order="state").compute(st)
        c = Percolation().compute(gs)  # built graph, edges not built: the layout of its contacts
        assert not gs.edges_built
        for ax in a.r_span:
            assert np.float64(a.r_span[ax]).tobytes() == np.float64(b.r_span[ax]).tobytes() \
                == np.float64(c.r_span[ax]).tobytes()
            assert a.notes[ax] == b.notes[ax] and a.defined[ax] == b.defined[ax]
            if b.defined[ax] and not b.notes[ax]:
                _, ref = widest_search(g.indptr, g.indices, g.weight, g.touches(ax, -1), g.touches(ax, 1))
                assert a.r_span[ax] == min(ref, 1.0)
        assert a.graph.n_contacts == g.n_contacts and not a.graph.edges_built


def test_state_path_keeps_the_sign_of_a_zero_bottleneck():
    """A square lattice whose only way across turns by 90 degrees: r_span is exactly +0.0 both ways."""
    from granperc.state import State

    # an L-shaped chain from y- to y+ through a 90 degree bend, and contacts in both stored orders
    pos = np.array([[0, 0, 0], [0, 1, 0], [1, 1, 0], [1, 2, 0], [1, 3, 0]], dtype=float)
    for pairs in ([[0, 1], [1, 2], [2, 3], [3, 4]], [[1, 0], [2, 1], [3, 2], [4, 3]], [[0, 1], [2, 1], [2, 3], [4, 3]]):
        st = State.from_arrays(pos, np.full(5, 0.5), np.array(pairs), np.ones(4), dim=2, box_lo=(-0.5, 0, 0),
                               box_hi=(1.5, 3, 0), perc_axes=(1,), boundary_width=0.1)
        a = Percolation().compute(st).r_span[1]
        g = TripletGraph().compute(st)
        g.indptr
        b = Percolation().compute(g).r_span[1]
        assert np.float64(a).tobytes() == np.float64(b).tobytes() and a == 0.0


def test_state_path_against_igraph_on_rggs():
    import igraph  # noqa: F401 (python-igraph: the independent check)

    for seed in range(3):
        st = random_geometric_graph(20, seed=seed)
        p = Percolation().compute(st)
        g = TripletGraph().compute(st)
        for ax in (0, 1):
            rs = p.r_span[ax]
            lo, hi = np.flatnonzero(g.touches(ax, -1)), np.flatnonzero(g.touches(ax, 1))
            for r, expect in ((rs - 1e-7, True), (rs + 1e-7, False)):
                gi = g.to_igraph(r)
                reach = set(gi.subcomponent(int(lo[0]), mode="out")) if len(lo) == 1 else \
                    set().union(*[gi.subcomponent(int(v), mode="out") for v in lo])
                assert bool(reach & set(hi.tolist())) == expect


def test_span_layout_boundary_bits_match_touches():
    for k in range(40):
        st = random_state(k)
        g = TripletGraph(order="state").compute(st)
        if g.n_contacts == 0:
            continue
        lay = SpanLayout(st)
        for ax in range(st.dim):
            for side in (-1, 1):
                assert lay.touched(ax, side) == bool(g.touches(ax, side).any())


# ----------------------------------------------------------------- cluster searches
def _kernel_inputs(g, r, seeds, i_start, i_span):
    st = g.state
    ekey = np.searchsorted(r, g.weight + R_TOL, side="right").astype(np.int64)
    edge = (g.indices << 16) | ekey
    use_z = st.dim == 3 or bool(np.any(st.pos[:, 2] != 0))
    tail = (g.src, g.dst, g.branch, st.pos, st.wall < 0, g.force, 36)
    return ekey, edge, use_z, tail


def _cases(g, r, rng):
    """(seeds, i_start, i_span) sets: all seeds pruned at their spanning level, all searched in full,
    a random mixture, and levels no seed is searched at."""
    nd = g.n_directed
    seeds = np.arange(nd, dtype=np.int64)
    t = spanning_threshold(g)
    i_span = np.searchsorted(r, t + R_TOL, side="right").astype(np.int64)
    mixed = i_span.copy()
    mixed[rng.random(nd) < 0.3] = 0
    skip = i_span.copy()
    skip[rng.random(nd) < 0.2] = len(r)
    return [(seeds, i_span.copy(), i_span), (seeds, np.zeros(nd, dtype=np.int64), i_span), (seeds, mixed, i_span),
            (seeds, skip, i_span)]


def _states():
    out = [random_state(k) for k in range(0, 60, 3)]
    out += [random_geometric_graph(14, seed=s) for s in range(2)]
    return out


def test_seed_clusters_is_the_reference_bit_for_bit():
    rng = np.random.default_rng(1)
    r = np.linspace(0, 1, 21)
    n = 0
    for st in _states():
        g = TripletGraph().compute(st)
        if g.n_contacts == 0:
            continue
        for seeds, i_start, i_span in _cases(g, r, rng):
            ekey, edge, use_z, tail = _kernel_inputs(g, r, seeds, i_start, i_span)
            ref = seed_clusters_reference(g.indptr, g.indices, ekey, len(r), seeds, i_start, i_span, *tail)
            for z in {use_z, True}:  # use_z=True on a 2D state adds the exact zeros the reference adds
                new = seed_clusters(g.indptr, edge, len(r), seeds, i_start, i_span, *tail, z)
                for x, y in zip(ref, new):
                    assert x.dtype == y.dtype and x.tobytes() == y.tobytes()
            n += 1
    assert n > 60


def test_block_clusters_against_the_per_seed_search():
    rng = np.random.default_rng(2)
    r = np.linspace(0, 1, 21)
    worst = 0.0
    for st in _states():
        g = TripletGraph().compute(st)
        if g.n_contacts == 0:
            continue
        unit = bool(np.all(g.force == 1.0))
        for seeds, i_start, i_span in _cases(g, r, rng):
            _, edge, use_z, tail = _kernel_inputs(g, r, seeds, i_start, i_span)
            s_sizes, s_acc, s_pcl = seed_clusters(g.indptr, edge, len(r), seeds, i_start, i_span, *tail, use_z)
            perm = rng.permutation(len(seeds))  # any grouping of the seeds into blocks
            mid = np.ascontiguousarray(st.pos[g.dst, :2] - 0.5 * g.branch[:, :2])
            m0 = st.pos[g.src[seeds[perm]], :2] + 0.5 * g.branch[seeds[perm], :2]
            src, dst, _, pos, is_grain, force, n_theta = tail
            b_sizes, b_acc, b_pcl = block_clusters(g.indptr, edge, len(r), seeds[perm], i_start[perm],
                                                   i_span[perm], src, dst, mid, m0, pos, is_grain, force,
                                                   n_theta, use_z, *_periodic_wraps(g))
            assert np.array_equal(b_sizes, s_sizes[perm])
            for row in (0, 1, 2, 4, 7, 8):  # S_num, S_den, counts, grains: integer sums, exact
                assert np.array_equal(b_acc[row], s_acc[row])
            # a cluster wrapping all the way round a periodic axis may keep another image: P_cl and R_g
            # are then compared to their scale only (these boxes are a few grains wide)
            wraps = bool(np.any(st.periodic))
            if not wraps:
                assert np.array_equal(b_pcl, s_pcl)
            for row in (3, 6) + (() if wraps else (5,)):
                np.testing.assert_allclose(b_acc[row], s_acc[row], rtol=1e-12, atol=1e-12)
                worst = max(worst, float(np.max(np.abs(b_acc[row] - s_acc[row]) / np.maximum(np.abs(s_acc[row]), 1))))
            if unit:
                assert np.array_equal(b_acc[3], s_acc[3]) and np.array_equal(b_acc[6], s_acc[6])
    assert worst < 1e-12


def test_seeded_clusters_searches_agree_and_auto_picks_block_for_unit_forces():
    st = random_geometric_graph(30, seed=4)
    g = TripletGraph().compute(st)
    a = SeededClusters(seed_fraction="all", spanning_sample=16, search="seed", n_jobs=1).compute(g)
    b = SeededClusters(seed_fraction="all", spanning_sample=16, search="block", n_jobs=2).compute(g)
    c = SeededClusters(seed_fraction="all", spanning_sample=16, n_jobs=1).compute(g)
    assert a.search_used == "seed" and b.search_used == "block" and c.search_used == "block"
    for k in ("S", "S_num", "S_den", "Fbar", "N", "P_cl", "sizes", "n_spanning"):
        assert np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True), k
        assert np.array_equal(getattr(b, k), getattr(c, k), equal_nan=True), k
    np.testing.assert_allclose(a.Rg, b.Rg, rtol=1e-12)
    dem = random_state(4)
    assert SeededClusters(seed_fraction="all").compute(dem).search_used == "seed"
    with pytest.raises(GranpercError, match="search"):
        SeededClusters(search="fast")


def test_block_search_threads_and_seed_block_boundaries():
    """Units of SEED_BLOCK seeds, any number of threads: the same bits."""
    st = random_geometric_graph(60, seed=2)
    assert 2 * st.n_contacts > SEED_BLOCK
    g = TripletGraph().compute(st)
    a = SeededClusters(seed_fraction="all", search="block", n_jobs=1).compute(g)
    b = SeededClusters(seed_fraction="all", search="block", n_jobs=3).compute(g)
    for k in ("S", "Fbar", "Rg", "N", "P_cl", "sizes"):
        assert np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True), k
    assert rgg_count(60) == st.n_particles


def test_particles_numbered_along_the_graph_give_the_same_bits():
    """SeededClusters numbers the particles along the graph's Morton order (memory locality): the
    per-seed search on those arrays is still the reference search on the state's, bit for bit."""
    from granperc.analysis.clusters import _local_particles

    rng = np.random.default_rng(3)
    r = np.linspace(0, 1, 21)
    for st in [random_state(k) for k in (1, 4, 9, 16)] + [random_geometric_graph(16, seed=3)]:
        g = TripletGraph().compute(st)
        if g.n_contacts == 0:
            continue
        src, dst, pos, is_grain = _local_particles(g)
        assert np.array_equal(pos[dst], st.pos[g.dst]) and np.array_equal(pos[src], st.pos[g.src])
        for seeds, i_start, i_span in _cases(g, r, rng)[:3]:
            ekey, edge, use_z, tail = _kernel_inputs(g, r, seeds, i_start, i_span)
            ref = seed_clusters_reference(g.indptr, g.indices, ekey, len(r), seeds, i_start, i_span, *tail)
            new = seed_clusters(g.indptr, edge, len(r), seeds, i_start, i_span, src, dst, g.branch, pos,
                                is_grain, g.force, 36, use_z)
            for x, y in zip(ref, new):
                assert x.tobytes() == y.tobytes()


def test_block_clusters_with_a_hub_gives_the_same_counts():
    """The hub shortcut (a seed's counts taken from the hub's cluster once it reaches it) is exact: sizes,
    S, N bit for bit against the per-seed search, with hubs inside and outside the seed list."""
    rng = np.random.default_rng(4)
    r = np.linspace(0, 1, 21)
    n = 0
    for st in _states():
        g = TripletGraph().compute(st)
        if g.n_contacts < 3:
            continue
        unit = bool(np.all(g.force == 1.0))
        for seeds, i_start, i_span in _cases(g, r, rng)[1:3]:
            _, edge, use_z, tail = _kernel_inputs(g, r, seeds, i_start, i_span)
            ref = seed_clusters(g.indptr, edge, len(r), seeds, i_start, i_span, *tail, use_z)
            mid = np.ascontiguousarray(st.pos[g.dst, :2] - 0.5 * g.branch[:, :2])
            m0 = st.pos[g.src[seeds], :2] + 0.5 * g.branch[seeds, :2]
            src, dst, _, pos, is_grain, force, n_theta = tail
            for hub in (int(np.argmax(spanning_threshold(g))), int(rng.integers(g.n_directed))):
                out = block_clusters(g.indptr, edge, len(r), seeds, i_start, i_span, src, dst, mid, m0, pos,
                                     is_grain, force, n_theta, use_z, *_periodic_wraps(g), hub)
                assert np.array_equal(out[0], ref[0])
                for row in (0, 1, 2, 4, 7, 8):
                    assert np.array_equal(out[1][row], ref[1][row])
                np.testing.assert_allclose(out[1][6], ref[1][6], rtol=1e-12, atol=1e-12)
                if unit:
                    assert np.array_equal(out[1][6], ref[1][6])
                n += 1
    assert n > 20
