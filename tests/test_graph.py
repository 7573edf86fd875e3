"""Triplet digraph: construction, minimum image, walls, reversal symmetry."""

import numpy as np
import pytest

from granperc.errors import GranpercError
from granperc.analysis.graph import TripletGraph, check_r_grid, default_r_grid
from granperc.state import State, Wall

WALLS_Y = [Wall("y-", 1, -1), Wall("y+", 1, 1)]


def chain(points, wall_ends=True, periodic=(False, False, False), box_lo=None, box_hi=None,
          fn=None, **kw):
    """Chain of particles joined in order; first and last are wall particles y- and y+."""
    pts = np.asarray(points, dtype=float)
    n = len(pts)
    wall = np.full(n, -1)
    if wall_ends:
        wall[0], wall[-1] = 0, 1
    c = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    lo = pts.min(axis=0) - 1 if box_lo is None else box_lo
    hi = pts.max(axis=0) + 1 if box_hi is None else box_hi
    lo, hi = np.append(lo, 0)[:3], np.append(hi, 0)[:3]
    return State.from_arrays(pts, np.full(n, 0.5), c, np.ones(n - 1) if fn is None else fn,
                             dim=2, box_lo=lo, box_hi=hi, periodic=periodic, perc_axes=(1,),
                             wall=wall, walls=WALLS_Y if wall_ends else [], **kw)


def test_default_grid():
    r = default_r_grid()
    assert r.shape == (101,) and r[0] == 0.0 and r[-1] == 1.0 and r[37] == 0.37


def test_bad_grids():
    for bad, word in (([0.5, 0.2], "increasing"), ([-0.1, 0.5], "[0, 1]"), ([], "empty"),
                      ([0.1, np.nan], "NaN")):
        with pytest.raises(GranpercError, match=word):
            check_r_grid(bad)


def test_straight_chain_graph():
    st = chain([[0, y] for y in range(6)])
    g = TripletGraph().compute(st)
    assert (g.n_contacts, g.n_directed) == (5, 10)
    # 4 interior grains, each giving one straight triplet per direction
    assert g.n_edges == 8
    assert np.allclose(g.weight, 1.0)
    # directed 2k = i->j of contact k, 2k+1 its reverse
    assert np.array_equal(g.src[0::2], g.dst[1::2]) and np.array_equal(g.contact_of, np.arange(10) // 2)
    assert np.allclose(g.unit[0::2], [0, 1, 0]) and np.allclose(g.unit[1::2], [0, -1, 0])
    # no edge leaves a contact whose head is a wall particle
    assert not np.isin(g.edges[:, 0], np.flatnonzero(st.wall[g.dst] >= 0)).any()
    assert np.array_equal(np.flatnonzero(g.touches(1, -1)), [0, 1])
    assert np.array_equal(np.flatnonzero(g.touches(1, 1)), [8, 9])


def test_bent_chain_weight_and_drop_negative():
    a = np.deg2rad(40)
    pts = [[0, 0], [0, 1], [0, 2], [np.sin(a), 2 + np.cos(a)]]
    g = TripletGraph().compute(chain(pts))
    assert sorted(np.round(g.weight, 12)) == sorted(np.round([1, 1, np.cos(a), np.cos(a)], 12))
    # a kink sharper than 90 degrees gives r < 0: dropped
    pts = [[0, 0], [0, 1], [0, 2], [0.8, 1.4]]
    g = TripletGraph().compute(chain(pts))
    assert g.n_edges == 2 and np.allclose(g.weight, 1)


def test_wall_wall_contacts_dropped_and_wall_particles_end_paths():
    # y- wall of two particles touching each other, a grain on each, wall particle in the middle
    pos = [[0, 0], [1, 0], [0, 1], [1, 1], [0.5, 2]]
    wall = [0, 0, -1, -1, 0]
    c = [[0, 1], [0, 2], [1, 3], [2, 4], [3, 4]]
    st = State.from_arrays(pos, np.full(5, 0.5), c, np.ones(5), dim=2, box_lo=[-1, -1, 0],
                           box_hi=[2, 3, 0], perc_axes=(1,), wall=wall, walls=[Wall("y-", 1, -1)])
    g = TripletGraph().compute(st)
    assert np.array_equal(g.contact_rows, [1, 2, 3, 4]) and g.n_contacts == 4
    # middles: grains 2 and 3 only (particle 4 is a wall particle)
    mids = g.dst[g.edges[:, 0]]
    assert set(mids.tolist()) == {2, 3}
    assert g.n_edges == 4


def test_minimum_image_across_periodic_boundary():
    # chain along y tilted by 45 deg, wrapped in a box periodic in x of length 4
    pts = np.array([[3.0 + k, float(k)] for k in range(5)])
    pts[:, 0] = np.mod(pts[:, 0], 4.0)
    st = chain(pts, periodic=(True, False, False), box_lo=[0, -1], box_hi=[4, 5])
    g = TripletGraph().compute(st)
    assert np.allclose(g.unit[0::2], [np.sqrt(0.5), np.sqrt(0.5), 0])
    assert g.n_edges == 6 and np.allclose(g.weight, 1.0)


def test_reversal_symmetry_random():
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 6, size=(60, 2))
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    i, j = np.nonzero(np.triu(d < 1.3, 1))
    st = State.from_arrays(pts, np.full(60, 0.5), np.column_stack([i, j]), rng.uniform(0, 2, len(i)),
                           dim=2, box_lo=[0, 0, 0], box_hi=[6, 6, 0], perc_axes=(0, 1))
    g = TripletGraph().compute(st)
    assert g.n_edges > 100
    # kept contacts: every row once (Morton order), directed pairs in stored order
    assert np.array_equal(np.sort(g.contact_rows), np.arange(st.n_contacts))
    ci = st.contact_index()[g.contact_rows]
    assert np.array_equal(g.src[0::2], ci[:, 0]) and np.array_equal(g.dst[0::2], ci[:, 1])
    assert np.allclose(g.force, st.fn[g.contact_rows])
    mid = st.pos[ci[:, 0]] + 0.5 * st.branch_vectors(ci)
    assert np.mean(np.linalg.norm(np.diff(mid, axis=0), axis=1)) < 0.8  # neighbours in memory are close (state order: 1.09)
    fwd = {(a, b): w for (a, b), w in zip(g.edges.tolist(), g.weight.tolist())}
    for (a, b), w in fwd.items():
        assert fwd[(b ^ 1, a ^ 1)] == w
    ig = g.to_igraph(0.5)
    assert ig.is_directed() and ig.vcount() == g.n_directed
    assert ig.ecount() == int(np.count_nonzero(g.weight >= 0.5 - 1e-9))
    assert min(ig.es["weight"]) >= 0.5 - 1e-9


def test_wallless_boundary_touch_width():
    pts = [[0, 0.5], [0, 1.5], [0, 2.5], [0, 3.5]]
    st = chain(pts, wall_ends=False, box_lo=[-1, 0], box_hi=[1, 4], boundary_width=0.6)
    g = TripletGraph().compute(st)
    assert np.array_equal(np.flatnonzero(g.touches(1, -1)), [0, 1])
    assert np.array_equal(np.flatnonzero(g.touches(1, 1)), [4, 5])
    assert not g.touches(0, -1).any()


def test_dfn_variant_and_masks():
    st = chain([[0, y] for y in range(5)], dfn=np.array([0.2, -0.1, 0.3, 0.0]))
    g = TripletGraph(weight="dfn").compute(st)
    assert np.array_equal(g.contact_rows, [0, 2]) and np.allclose(g.force, [0.2, 0.3])
    with pytest.raises(GranpercError, match="no dfn"):
        TripletGraph(weight="dfn").compute(chain([[0, y] for y in range(5)]))
    with pytest.raises(GranpercError, match="contact_mask"):
        TripletGraph(contact_mask=np.ones(3, bool)).compute(st)
    with pytest.raises(GranpercError, match="weight"):
        TripletGraph(weight="ft")
    g = TripletGraph(contact_mask=np.array([True, True, False, True])).compute(st)
    assert g.n_contacts == 3 and g.n_edges == 2


def test_compute_base_names_are_re_exported_by_graph():
    import granperc
    import granperc.analysis._compute as base
    import granperc.analysis.graph as graph

    for name in ("R_TOL", "NotComputedError", "Result", "Compute", "check_r_grid", "default_r_grid",
                 "is_integer", "as_float_grid"):
        assert getattr(graph, name) is getattr(base, name)
    assert granperc.NotComputedError is base.NotComputedError
    assert issubclass(base.NotComputedError, GranpercError) and issubclass(base.NotComputedError, AttributeError)


def test_compute_base_results():
    from granperc.analysis._compute import Compute, NotComputedError, Result

    class Thing(Compute):
        x = Result("int: x.")
        y = Result("int: y.")

        def compute(self, v):
            self._clear_results()
            self.x = v
            self._set("hidden", v + 1)
            return self

        @property
        def twice(self):
            return 2 * self._get("x", as_="twice")

    t = Thing()
    assert Thing.result_names() == ("x", "y") and Thing.x.__doc__ == "int: x."
    for name in ("x", "twice"):
        with pytest.raises(NotComputedError, match=f"Thing.{name}: call compute"):
            getattr(t, name)
    assert not hasattr(t, "x") and not t.has_result("x")
    assert t.compute(3) is t and (t.x, t.twice, t._get("hidden")) == (3, 6, 4)
    assert t.has_result("x") and not t.has_result("y")
    t.y = 1
    t.setting = "s"
    t.compute(5)
    assert t.x == 5 and not t.has_result("y")  # a new compute starts from nothing
    assert t._settings_dict() == {"setting": "s"}


def test_graph_cache_method():
    st = chain([[0, y] for y in range(6)])
    g = TripletGraph()
    with pytest.raises(GranpercError, match="cached: call compute"):
        g.cached(("mine",), lambda: 1)
    g.compute(st)
    calls = []

    def make():
        calls.append(1)
        return np.arange(3)

    a = g.cached(("mine", 1), make)
    assert g.cached(("mine", 1), make) is a and len(calls) == 1
    g.compute(st)  # a new build empties the cache
    assert g.cached(("mine", 1), make) is not a and len(calls) == 2
    from granperc.analysis.percolation import bottleneck_from, spanning_threshold

    b = bottleneck_from(g, 1, -1)
    assert bottleneck_from(g, 1, -1) is b and g.cached(("B", 1, -1), make) is b
    assert spanning_threshold(g) is spanning_threshold(g)
