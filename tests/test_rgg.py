"""Random geometric graphs (granperc.rgg)."""

import math

import numpy as np
import pytest

from granperc.errors import GranpercError
from granperc.graph import TripletGraph
from granperc.rgg import random_geometric_graph, rgg_count, rgg_radius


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
