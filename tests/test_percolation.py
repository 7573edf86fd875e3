"""Exact r_span and P(r) on analytic fixtures; undefined cases."""

import numpy as np
import pytest

from granperc.errors import GranpercError, UndefinedError
from granperc.analysis.graph import TripletGraph, default_r_grid
from granperc.analysis.percolation import Percolation
from granperc.state import State, Wall


def build(pos, wall, walls, perc_axes, periodic=(False, False, False), cut=1.01, fn=None, dim=2,
          box_lo=None, box_hi=None):
    """State whose contacts are all pairs closer than ``cut`` (minimum image)."""
    pos = np.asarray(pos, dtype=float)
    if pos.shape[1] == 2:
        pos = np.column_stack([pos, np.zeros(len(pos))])
    lo = pos.min(axis=0) - 0.5 if box_lo is None else np.asarray(box_lo, float)
    hi = pos.max(axis=0) + 0.5 if box_hi is None else np.asarray(box_hi, float)
    d = pos[:, None] - pos[None]
    for ax in range(3):
        if periodic[ax]:
            L = hi[ax] - lo[ax]
            d[..., ax] -= L * np.round(d[..., ax] / L)
    i, j = np.nonzero(np.triu(np.linalg.norm(d, axis=2) < cut, 1))
    c = np.column_stack([i, j])
    fn = np.ones(len(c)) if fn is None else fn(c)
    return State.from_arrays(pos, np.full(len(pos), 0.5), c, fn, dim=dim, box_lo=lo, box_hi=hi,
                             periodic=periodic, perc_axes=perc_axes, wall=wall, walls=walls)


def polyline(turns, seg=3):
    """Points of a unit-step path going up (+y) that turns by the given angles (degrees)."""
    pts, ang, p = [np.zeros(2)], 0.0, np.zeros(2)
    for t in list(turns) + [None]:
        for _ in range(seg):
            p = p + [np.sin(ang), np.cos(ang)]
            pts.append(p)
        if t is not None:
            ang += np.deg2rad(t)
    return np.array(pts)


def chain_state(pts, periodic=(False, False, False), box_lo=None, box_hi=None):
    n = len(pts)
    wall = np.full(n, -1)
    wall[0], wall[-1] = 0, 1
    walls = [Wall("y-", 1, -1), Wall("y+", 1, 1)]
    c = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    pts = np.column_stack([pts, np.zeros(n)])
    lo = pts.min(axis=0) - 0.5 if box_lo is None else box_lo
    hi = pts.max(axis=0) + 0.5 if box_hi is None else box_hi
    return State.from_arrays(pts, np.full(n, 0.5), c, np.ones(n - 1), dim=2, box_lo=lo, box_hi=hi,
                             periodic=periodic, perc_axes=(1,), wall=wall, walls=walls)


def square_lattice(L, H):
    pos, wall = [], []
    for i in range(L + 2):
        for j in range(H + 2):
            inside_x, inside_y = 1 <= i <= L, 1 <= j <= H
            if inside_x and inside_y:
                pos.append((i, j)); wall.append(-1)
            elif inside_x:
                pos.append((i, j)); wall.append(0 if j == 0 else 1)
            elif inside_y:
                pos.append((i, j)); wall.append(2 if i == 0 else 3)
    walls = [Wall("y-", 1, -1), Wall("y+", 1, 1), Wall("x-", 0, -1), Wall("x+", 0, 1)]
    return build(pos, wall, walls, perc_axes=(0, 1))


def test_straight_chain_spans_at_one():
    p = Percolation().compute(chain_state(polyline([])))
    assert p.r_span == {1: 1.0} and p.r_span_max == 1.0 and p.notes == {1: ""}
    assert p.percolates.all() and p.percolates.shape == (101,)


@pytest.mark.parametrize("a", [5.0, 30.0, 45.0, 60.0, 72.5, 89.0])
def test_bent_chain_r_span_is_cos(a):
    p = Percolation().compute(chain_state(polyline([a])))
    assert p.r_span[1] == pytest.approx(np.cos(np.deg2rad(a)), abs=1e-12)
    assert np.array_equal(p.percolates, default_r_grid() <= np.cos(np.deg2rad(a)) + 1e-9)


def test_zigzag_bottleneck_is_worst_bend():
    p = Percolation().compute(chain_state(polyline([20, -50, 35])))
    assert p.r_span[1] == pytest.approx(np.cos(np.deg2rad(50)), abs=1e-12)


def test_best_of_two_paths():
    # two chains from the same bottom wall to the same top wall: bends 25 and 55 degrees
    a, b = polyline([25]), polyline([-55])
    a[:, 0] += 0.0
    b[:, 0] += 20.0
    top = max(a[:, 1].max(), b[:, 1].max())
    pos = np.vstack([a, b])
    n = len(a)
    wall = np.full(2 * n, -1)
    wall[[0, n]] = 0
    wall[[n - 1, 2 * n - 1]] = 1
    c = np.vstack([np.column_stack([np.arange(n - 1), np.arange(1, n)]),
                   np.column_stack([np.arange(n, 2 * n - 1), np.arange(n + 1, 2 * n)])])
    st = State.from_arrays(np.column_stack([pos, np.zeros(2 * n)]), np.full(2 * n, 0.5), c,
                           np.ones(len(c)), dim=2, box_lo=[-10, -1, 0], box_hi=[30, top + 1, 0],
                           perc_axes=(1,), wall=wall, walls=[Wall("y-", 1, -1), Wall("y+", 1, 1)])
    p = Percolation().compute(st)
    assert p.r_span[1] == pytest.approx(np.cos(np.deg2rad(25)), abs=1e-12)


def test_square_lattice_both_axes():
    st = square_lattice(4, 3)
    g = TripletGraph().compute(st)
    # 4x3 grains: 3*3 + 4*2 grain-grain contacts, 2*4 + 2*3 grain-wall ones; wall-wall dropped
    assert g.n_contacts == 17 + 14
    assert set(np.round(g.weight, 12).tolist()) <= {0.0, 1.0}
    p = Percolation().compute(g)
    assert p.r_span == {0: 1.0, 1: 1.0}
    assert p.percolates_axis[0].all() and p.percolates_axis[1].all()


def test_triangular_lattice():
    h = np.sqrt(3) / 2
    L, H = 6, 5
    pos, wall = [], []
    for j in range(H + 2):
        for i in range(L):
            pos.append((i + 0.5 * (j % 2), j * h))
            wall.append(0 if j == 0 else (1 if j == H + 1 else -1))
    st = build(pos, wall, [Wall("y-", 1, -1), Wall("y+", 1, 1)], perc_axes=(1,))
    g = TripletGraph().compute(st)
    assert set(np.round(g.weight, 9).tolist()) == {0.5, 1.0}
    p = Percolation().compute(g)
    assert p.r_span[1] == 1.0
    # without the straight 60-degree lines (remove r = 1 triplets) the best is 0.5
    w = g.weight
    w[w > 0.99] = 0.5  # edit the built graph in place
    assert Percolation().compute(g).r_span[1] == pytest.approx(0.5)


def test_chain_across_periodic_boundary():
    # a straight chain at 30 degrees from the vertical, wrapped into a box periodic in x
    k = np.arange(7)
    pts = np.column_stack([np.mod(2.5 + 0.5 * k, 3.0), np.cos(np.deg2rad(30)) * k])
    st = chain_state(pts, periodic=(True, False, False), box_lo=[0, -1, 0], box_hi=[3, 7, 0])
    assert Percolation().compute(st).r_span[1] == 1.0
    # the same points read without minimum image: the wrapped jump is a kink beyond 90 degrees
    bad = chain_state(pts, box_lo=[-1, -1, 0], box_hi=[4, 7, 0])
    p = Percolation().compute(bad)  # both walls touched, no path: defined, does not percolate
    assert np.isnan(p.r_span[1]) and p.notes[1] == "no spanning path at r >= 0"
    assert p.defined[1] and np.isnan(p.r_span_max) and not p.percolates.any()


def test_wall_particle_ends_paths():
    pts = polyline([], seg=6)
    st = chain_state(pts)
    wall = st.wall.copy()
    wall[3] = 2  # a particle of a third wall in the middle of the chain
    st2 = State.from_arrays(st.pos, st.radius, st.contacts, st.fn, dim=2, box_lo=st.box_lo,
                            box_hi=st.box_hi, perc_axes=(1,), wall=wall,
                            walls=st.walls + [Wall("x-", 0, -1)])
    p = Percolation().compute(st2)
    assert p.defined == {1: True} and np.isnan(p.r_span[1]) and p.notes[1] == "no spanning path at r >= 0"
    assert not p.percolates.any() and not p.percolates_axis[1].any()


def test_single_contact_touching_both_walls():
    st = chain_state(np.array([[0.0, 0.0], [0.0, 1.0], [0, 2.0]]))
    p = Percolation().compute(st)
    assert p.r_span[1] == 1.0


def test_no_contacts_and_wall_wall_only():
    st = chain_state(np.array([[0.0, 0.0], [0.0, 1.0]]))  # the only contact is wall-wall
    with pytest.raises(UndefinedError, match="no contacts"):
        Percolation().compute(st)


def test_one_axis_undefined_gives_nan_and_note():
    st = square_lattice(3, 3)
    keep = ~(st.wall[st.contact_index()] == 3).any(axis=1)  # drop contacts with wall x+
    st2 = State.from_arrays(st.pos, st.radius, st.contacts[keep], st.fn[keep], dim=2,
                            box_lo=st.box_lo, box_hi=st.box_hi, perc_axes=(0, 1), wall=st.wall,
                            walls=st.walls)
    p = Percolation().compute(st2)
    assert np.isnan(p.r_span[0]) and "no contact touches wall 'x+'" in p.notes[0]
    assert p.r_span[1] == 1.0 and p.r_span_max == 1.0
    assert not p.percolates_axis[0].any()


def test_all_axes_undefined_raises():
    pts = polyline([])
    n = len(pts)
    c = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    st = State.from_arrays(np.column_stack([pts, np.zeros(n)]), np.full(n, 0.5), c[1:-1],
                           np.ones(n - 3), dim=2, box_lo=[-1, -1, 0], box_hi=[1, n, 0],
                           perc_axes=(1,), wall=np.r_[0, np.full(n - 2, -1), 1],
                           walls=[Wall("bottom", 1, -1), Wall("top", 1, 1)])
    with pytest.raises(UndefinedError, match=r"^percolation undefined on every percolation axis "
                       r"\(axis y: no contact touches wall 'bottom' or wall 'top'\)$"):
        Percolation().compute(st)


def test_bad_grid_raises():
    with pytest.raises(GranpercError, match="r grid"):
        Percolation(r=[0.2, 1.5])


def test_against_igraph_on_a_larger_network():
    """r_span, P(r) and seeded sizes against python-igraph reachability on a 900-grain network."""
    from scipy.spatial import cKDTree

    from granperc.analysis.clusters import SeededClusters

    rng = np.random.default_rng(5)
    h = np.sqrt(3) / 2
    pos = np.array([(i + 0.5 * (j % 2), j * h, 0.0) for j in range(32) for i in range(30)])
    pos[:, :2] += rng.normal(0, 0.1, (len(pos), 2))
    wall = np.where(pos[:, 1] < 0.3, 0, np.where(pos[:, 1] > 31 * h - 0.3, 1, -1))
    pairs = cKDTree(pos).query_pairs(1.3, output_type="ndarray")
    pairs = pairs[rng.random(len(pairs)) < 0.7]
    st = State.from_arrays(pos, np.full(len(pos), 0.5), pairs, rng.exponential(1, len(pairs)), dim=2,
                           box_lo=pos.min(0) - 0.5, box_hi=pos.max(0) + 0.5, perc_axes=(1,), wall=wall,
                           walls=[Wall("y-", 1, -1), Wall("y+", 1, 1)])
    g = TripletGraph().compute(st)
    grid = np.linspace(0, 1, 21)
    p = Percolation(r=grid).compute(g)
    lo, hi = np.flatnonzero(g.touches(1, -1)), np.flatnonzero(g.touches(1, 1))
    c = SeededClusters(r=grid, seed_fraction=0.03, seed=2, spanning_sample="all").compute(g)
    for i, r in enumerate(grid):
        ig = g.to_igraph(r)
        src = ig.vcount()
        ig.add_vertices(1)
        ig.add_edges([(src, int(v)) for v in lo])
        reach = np.array(ig.subcomponent(src, mode="out"))
        assert p.percolates[i] == bool(np.isin(hi, reach).any())
        for k, s in enumerate(c.seeds[:40]):
            cl = np.array(ig.subcomponent(int(s), mode="out"))
            assert c.sizes[k, i] == len(np.unique(cl // 2))
    assert 0.2 < p.r_span_max < 0.95
    assert p.percolates.sum() == np.count_nonzero(grid <= p.r_span_max)
    # r_span is a weight of the graph (the bottleneck triplet)
    assert np.min(np.abs(g.weight - p.r_span_max)) < 1e-12


def test_point_force_variant_and_path_input(tmp_path):
    st = chain_state(polyline([35], seg=3))
    m = st.n_contacts
    st.dfn = np.full(m, 0.3)
    path = st.save(tmp_path / "chain.npz")
    p = Percolation(weight="dfn").compute(path)
    assert p.r_span[1] == pytest.approx(np.cos(np.deg2rad(35)), abs=1e-12)
    # a contact whose force did not grow breaks the only path
    st.dfn[2] = -0.1
    p = Percolation(weight="dfn").compute(st)
    assert p.defined[1] and np.isnan(p.r_span[1]) and "no spanning path" in p.notes[1]
    assert Percolation(weight="fn").compute(st).r_span[1] == pytest.approx(np.cos(np.deg2rad(35)))


def test_fast_path_equals_stored_graph_and_full_search_on_rggs():
    from granperc.analysis.kernels import widest_from
    from granperc.generators.rgg import random_geometric_graph

    for seed in range(4):
        st = random_geometric_graph(24, seed=seed)
        p = Percolation().compute(st)  # on-the-fly, early-stopped
        assert not p.graph.edges_built and all(p.defined.values())
        g = TripletGraph().compute(st)
        pg = Percolation().compute(g)  # stored CSR, early-stopped
        for ax in (0, 1):
            full = widest_from(g.indptr, g.indices, g.weight, g.touches(ax, -1))[g.touches(ax, 1)].max()
            assert p.r_span[ax] == pg.r_span[ax] == min(full, 1.0)
            assert 0.3 < p.r_span[ax] < 0.9
        assert p.r_span_max == max(p.r_span.values())
        assert np.array_equal(p.percolates, p.r <= p.r_span_max + 1e-9)


def test_heap_helpers_pop_in_decreasing_order_binary_and_4ary():
    from granperc.analysis.kernels import heap_pop, heap_push

    vals = np.random.default_rng(5).integers(0, 40, size=300).astype(float)  # many ties
    for arity in (2, 4):
        hv, hn = np.empty(len(vals) + 1), np.empty(len(vals) + 1, dtype=np.int64)
        size, got = 0, []
        for i, v in enumerate(vals[:200]):
            size = heap_push(hv, hn, size, v, i, arity)
        for _ in range(50):  # interleave pops and pushes
            val, node, size = heap_pop(hv, hn, size, arity)
            got.append((val, node))
        for i, v in enumerate(vals[200:], start=200):
            size = heap_push(hv, hn, size, v, i, arity)
        while size:
            val, node, size = heap_pop(hv, hn, size, arity)
            got.append((val, node))
        assert len(got) == 300 and sorted(n for _, n in got) == list(range(300))
        assert all(vals[n] == v for v, n in got)  # each node keeps its value
        first = [v for v, _ in got[:50]]
        assert first == sorted(vals[:200], reverse=True)[:50]
        rest = [v for v, _ in got[50:]]
        assert rest == sorted(rest, reverse=True)
