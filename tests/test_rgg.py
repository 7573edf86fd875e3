"""Random geometric graphs (granperc.generators.rgg)."""

import math

import numpy as np
import pytest

from granperc.errors import GranpercError
from granperc.analysis.graph import TripletGraph
from granperc.generators.rgg import random_geometric_graph, rgg_count, rgg_radius


def test_links_are_exactly_the_pairs_closer_than_R():
    st = random_geometric_graph(8, seed=3)
    R = rgg_radius()
    xy = st.pos[:, :2]
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(d < R, k=1))
    assert sorted(map(tuple, np.sort(st.contacts, axis=1).tolist())) == sorted(zip(i.tolist(), j.tolist()))
    assert np.all(st.fn == 1.0)
    assert np.allclose(st.radius, R / 2)


def test_size_units_and_reproducibility():
    R = rgg_radius()
    assert R == pytest.approx(math.sqrt(6 / (math.pi * 0.6363)))
    st = random_geometric_graph(12, seed=7)
    assert st.n_particles == rgg_count(12) == round(6 * 144 / math.pi)
    assert np.allclose(st.box_hi[:2], 12 * R) and np.allclose(st.box_lo[:2], 0)
    assert st.perc_axes == (0, 1) and not st.walls and not st.periodic.any()
    assert st.boundary_width == pytest.approx(R) and st.meta["L"] == 12
    again = random_geometric_graph(12, seed=7)
    assert np.array_equal(st.pos, again.pos) and np.array_equal(st.contacts, again.contacts)
    assert not np.array_equal(st.pos, random_geometric_graph(12, seed=8).pos)
    n_p = [random_geometric_graph(12, seed=s, poisson=True).n_particles for s in range(5)]
    assert len(set(n_p)) > 1 and all(abs(k - 275) < 5 * math.sqrt(275) for k in n_p)


def test_mean_degree():
    """<k> over 20 graphs at L = 30 against its exact expectation.

    Bulk points have <k> = k_mean (N-1)/N; a point near a side loses the part
    of its disc outside the square, so the mean over all points is
    k_mean (N-1)/N (1 - 8/(3 pi L) + 1/(2 pi L^2)) (the mean area of a disc of
    radius R centred uniformly in a square of side L R). The tolerance is 4
    standard errors of the 20-graph mean (SE from their scatter): a correct
    generator fails this with probability < 1e-4.
    """
    L = 30
    ks, bulk = [], []
    R = rgg_radius()
    for s in range(20):
        st = random_geometric_graph(L, seed=s)
        ks.append(2 * st.n_contacts / st.n_particles)
        deg = np.bincount(st.contacts.reshape(-1), minlength=st.n_particles)
        x, y = st.pos[:, 0], st.pos[:, 1]
        inner = (x > R) & (x < L * R - R) & (y > R) & (y < L * R - R)
        bulk.append(deg[inner].mean())
    n = st.n_particles
    for values, expected in ((ks, 6 * (n - 1) / n * (1 - 8 / (3 * math.pi * L) + 1 / (2 * math.pi * L * L))),
                             (bulk, 6 * (n - 1) / n)):
        values = np.array(values)
        se = values.std(ddof=1) / math.sqrt(len(values))
        assert abs(values.mean() - expected) < 4 * se, (values.mean(), expected, se)
        assert se < 0.03  # the test has power: 4 SE < 2% of <k>


def test_boundary_rule_within_R():
    st = random_geometric_graph(10, seed=1)
    R = rgg_radius()
    g = TripletGraph().compute(st)
    side = 10 * R
    for axis in (0, 1):
        near_lo = st.pos[:, axis] <= R
        near_hi = st.pos[:, axis] >= side - R
        lo = g.touches(axis, -1)
        hi = g.touches(axis, +1)
        assert np.array_equal(lo, near_lo[g.src] | near_lo[g.dst])
        assert np.array_equal(hi, near_hi[g.src] | near_hi[g.dst])
        assert 0 < lo.sum() < len(lo)


@pytest.mark.parametrize("L", [2, -5, float("nan"), "big"])
def test_bad_size(L):
    with pytest.raises(GranpercError, match="rgg"):
        random_geometric_graph(L)


# ------------------------------------------------------------------ fast generator against the old construction
def reference_rgg(L, seed=0, rho=0.6363, k_mean=6.0, poisson=False):
    """A copy of ``random_geometric_graph`` as it was before the fast path (git 42f204b).

    cKDTree pairs, the d < R cut with ``np.linalg.norm``, then
    ``State.from_arrays`` with its default contact points and full validation.
    """
    from scipy.spatial import cKDTree
    from granperc.state import State

    rng = np.random.default_rng(seed)
    R = rgg_radius(rho, k_mean)
    side = float(L) * R
    n_mean = rho * side * side
    n = int(rng.poisson(n_mean)) if poisson else int(round(n_mean))
    xy = rng.uniform(0.0, side, size=(n, 2))
    pairs = cKDTree(xy).query_pairs(R, output_type="ndarray").astype(np.int64)
    if len(pairs):
        d = np.linalg.norm(xy[pairs[:, 1]] - xy[pairs[:, 0]], axis=1)
        pairs = pairs[d < R]
    m = len(pairs)
    return State.from_arrays(
        xy, np.full(n, 0.5 * R), pairs, np.ones(m), dim=2,
        box_lo=(0.0, 0.0, 0.0), box_hi=(side, side, 0.0), periodic=(False, False, False),
        perc_axes=(0, 1), boundary_width=R,
        meta={"scene": "rgg", "L": float(L), "R": R, "rho": float(rho), "k_mean": float(k_mean), "seed": seed,
              "N": n, "poisson": bool(poisson)},
    )


STATE_ARRAYS = ("ids", "pos", "radius", "mass", "wall", "contacts", "fn", "ft", "cpoint",
                "box_lo", "box_hi", "periodic", "gravity")


def assert_same_state(a, b):
    """Bit-identical states: every array with equal dtype, shape and bytes; equal scalars and meta."""
    for name in STATE_ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, (name, x.dtype, y.dtype, x.shape, y.shape)
        assert x.tobytes() == y.tobytes(), name
    assert a.dfn is None and b.dfn is None and a.force is None and b.force is None
    assert a.walls == b.walls and a.dim == b.dim and a.perc_axes == b.perc_axes
    assert a.boundary_width == b.boundary_width and type(a.boundary_width) is type(b.boundary_width)
    assert a.meta == b.meta


@pytest.mark.parametrize("L,seeds", [(2.5, range(6)), (5, range(6)), (12, range(4)), (40, (0, 7)), (100, (3,))])
@pytest.mark.parametrize("poisson", [False, True])
def test_fast_generator_is_bit_identical_to_the_old_construction(L, seeds, poisson):
    for seed in seeds:
        new = random_geometric_graph(L, seed=seed, poisson=poisson, finder="kdtree")
        assert_same_state(new, reference_rgg(L, seed=seed, poisson=poisson))
        assert_same_state(new, random_geometric_graph(L, seed=seed, poisson=poisson, validate=True, finder="kdtree"))
        new.validate()  # the fast path's state passes the full check


def test_fast_generator_other_density_and_degree():
    for rho, k in ((1.0, 4.5), (0.2, 9.0)):
        new = random_geometric_graph(15, seed=11, rho=rho, k_mean=k, finder="kdtree")
        assert_same_state(new, reference_rgg(15, seed=11, rho=rho, k_mean=k))


def test_link_rule_brute_force_with_pairs_at_distance_R():
    """d < R, not d <= R: points on a lattice of spacing R (many pairs at distance R to rounding)."""
    from granperc.generators.rgg import _pairs_closer_than
    R = rgg_radius()
    g = np.arange(12) * R
    xy = np.column_stack([np.repeat(g, 12), np.tile(g, 12)])
    xy = xy + np.random.default_rng(0).normal(scale=1e-16 * R, size=xy.shape) * (np.arange(len(xy)) % 2)[:, None]
    pairs, *_ = _pairs_closer_than(xy, R)
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(d < R, k=1))
    assert sorted(map(tuple, pairs.tolist())) == sorted(zip(i.tolist(), j.tolist()))
    assert np.all(pairs[:, 0] < pairs[:, 1])
    # and on a random graph: every pair, checked by brute force, with the order of query_pairs
    st = random_geometric_graph(9, seed=5)
    xy = st.pos[:, :2]
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(d < R, k=1))
    assert sorted(map(tuple, st.contacts.tolist())) == sorted(zip(i.tolist(), j.tolist()))
    assert np.allclose(st.cpoint[:, :2], 0.5 * (xy[st.contacts[:, 0]] + xy[st.contacts[:, 1]]))


def test_fast_generator_same_analysis():
    from granperc.analysis.percolation import Percolation
    for seed in (1, 2):
        a = Percolation().compute(random_geometric_graph(30, seed=seed))
        b = Percolation().compute(reference_rgg(30, seed=seed))
        assert a.r_span == b.r_span or all(np.isnan(a.r_span[k]) and np.isnan(b.r_span[k]) for k in a.r_span)


@pytest.mark.parametrize("kw,match", [
    (dict(L=2), "size L"), (dict(L=float("inf")), "size L"), (dict(L=None), "numbers"),
    (dict(L=10, rho=0), "rho and k_mean"), (dict(L=10, rho=-1), "rho and k_mean"),
    (dict(L=10, k_mean=float("nan")), "rho and k_mean"), (dict(L=10, k_mean="x"), "numbers"),
    (dict(L=2.01, k_mean=0.1), "only 0 point"),
])
def test_bad_parameters_still_raise(kw, match):
    for validate in (False, True):
        with pytest.raises(GranpercError, match=match):
            random_geometric_graph(validate=validate, **kw)


def test_coincident_linked_points_are_refused(monkeypatch):
    """The one State.validate check a generated graph can fail is kept on the fast path."""
    from granperc.errors import StateError

    real = np.random.default_rng

    class SamePoint:  # the generator's draws, with point 3 moved onto point 1
        def __init__(self, seed):
            self.rng = real(seed)

        def uniform(self, low, high, size):
            xy = self.rng.uniform(low, high, size=size)
            xy[3] = xy[1]
            return xy

    monkeypatch.setattr(np.random, "default_rng", SamePoint)
    for validate in (False, True):
        with pytest.raises(StateError, match="coincident particles: ids 1 and 3"):
            random_geometric_graph(6, seed=0, validate=validate)


def test_bit_identical_when_the_cut_drops_pairs(monkeypatch):
    """Points on a lattice of step R/2: query_pairs returns pairs at distance R (to rounding) that d < R drops."""
    from granperc.generators.rgg import _pairs_closer_than
    real = np.random.default_rng
    R = rgg_radius()

    class Lattice:
        def __init__(self, seed):
            self.rng = real(seed)

        def uniform(self, low, high, size):
            n = size[0]
            k = int(np.ceil(np.sqrt(n)))
            g = np.arange(k) * (R / 2)
            xy = np.column_stack([np.repeat(g, k), np.tile(g, k)])[:n]
            return xy + self.rng.uniform(0, 1e-15, size=xy.shape) * (np.arange(n) % 3 == 0)[:, None]

        def poisson(self, lam):
            return self.rng.poisson(lam)

    monkeypatch.setattr(np.random, "default_rng", Lattice)
    xy = Lattice(0).uniform(0, 1, (rgg_count(6), 2))
    from scipy.spatial import cKDTree
    assert len(cKDTree(xy).query_pairs(R, output_type="ndarray")) > len(_pairs_closer_than(xy, R)[0])
    for seed in range(3):
        assert_same_state(random_geometric_graph(6, seed=seed, finder="kdtree"), reference_rgg(6, seed=seed))
