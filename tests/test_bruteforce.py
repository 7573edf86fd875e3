"""Fast path against a brute-force checker on random small configurations.

The checker below is written from the SPEC's definitions with plain Python
sets, dicts and BFS; it shares no code with granperc's analysis modules (it
only reads the State and uses the documented numbering of directed
contacts: kept contact q is state row ``contact_rows[q]``, 2q = i->j,
2q+1 = j->i; the checker verifies that those rows are exactly the non
wall-wall contacts, each once).
"""

import math
from collections import deque

import numpy as np
import pytest

from granperc.analysis.clusters import SeededClusters
from granperc.errors import UndefinedError
from granperc.analysis.graph import TripletGraph
from granperc.analysis.percolation import Percolation
from granperc.state import State, Wall

GRID = np.array([0.0, 0.15, 0.4, 0.6, 0.8, 0.95, 1.0])
TOL = 1e-9
N_CONFIGS = 200


# ----------------------------------------------------------------- generator
def random_state(k):
    rng = np.random.default_rng(1000 + k)
    dim = 2 if k % 2 == 0 else 3
    L = 4.5 if dim == 2 else 3.2
    cut = 1.3 if dim == 2 else 1.25
    n = int(rng.integers(14, 30) if dim == 2 else rng.integers(16, 34))
    periodic = [False, False, False]
    if rng.random() < 0.4:
        periodic[0] = True
    if dim == 3 and rng.random() < 0.5:
        periodic[2] = True
    perc = [1]
    if not periodic[0] and rng.random() < 0.5:
        perc.append(0)
    pts = np.zeros((n, 3))
    pts[:, :dim] = rng.uniform(0, L, size=(n, dim))
    wall = np.full(n, -1)
    walls = []
    bw = 0.6
    for ax in perc:
        if rng.random() < 0.7:  # particle walls on this axis; else wall-less sides (boundary_width)
            for side in (-1, 1):
                near = pts[:, ax] < bw if side < 0 else pts[:, ax] > L - bw
                sel = near & (wall < 0)
                if sel.any():
                    wall[sel] = len(walls)
                    walls.append(Wall(f"{'xyz'[ax]}{'-' if side < 0 else '+'}", ax, side))
    box_hi = np.array([L, L, L if dim == 3 else 0.0])
    pairs = []
    for i in range(n):
        for j in range(i + 1, n):
            d = pts[j] - pts[i]
            for ax in range(3):
                if periodic[ax]:
                    d[ax] -= L * round(d[ax] / L)
            if math.sqrt(float(d @ d)) < cut:
                pairs.append((i, j))
    pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    fn = rng.uniform(0.1, 2.0, len(pairs))
    return State.from_arrays(pts, np.full(n, 0.5), pairs, fn, dim=dim, box_lo=[0, 0, 0], box_hi=box_hi,
                             periodic=periodic, perc_axes=tuple(perc), wall=wall, walls=walls,
                             boundary_width=bw)


# ------------------------------------------------------------------- checker
class Brute:
    def __init__(self, st):
        self.st = st
        row = {int(p): r for r, p in enumerate(st.ids)}
        self.isw = [int(w) >= 0 for w in st.wall]
        pairs = [(row[a], row[b]) for a, b in st.contacts.tolist()]
        kept = [q for q, (i, j) in enumerate(pairs) if not (self.isw[i] and self.isw[j])]
        order = TripletGraph().compute(st).contact_rows.tolist()  # numbering only
        assert sorted(order) == kept
        self.D, self.force = [], []
        for q in order:
            i, j = pairs[q]
            self.D += [(i, j), (j, i)]
            self.force.append(float(st.fn[q]))
        self.nd = len(self.D)
        self.vec = [self.branch(i, j) for i, j in self.D]
        out = {}
        for d, (i, j) in enumerate(self.D):
            out.setdefault(i, []).append(d)
        self.adj = {d: [] for d in range(self.nd)}
        for a, (i, j) in enumerate(self.D):
            if self.isw[j]:
                continue  # wall particles end paths
            for b in out.get(j, []):
                if self.D[b][1] == i:
                    continue
                na, nb = self.unit(a), self.unit(b)
                w = sum(x * y for x, y in zip(na, nb))
                if w >= 0:
                    self.adj[a].append((b, w))
        self.weights = sorted({w for lst in self.adj.values() for _, w in lst})

    def branch(self, i, j):
        st = self.st
        d = [float(st.pos[j, ax] - st.pos[i, ax]) for ax in range(3)]
        for ax in range(3):
            if st.periodic[ax]:
                size = float(st.box_hi[ax] - st.box_lo[ax])
                d[ax] -= size * round(d[ax] / size)
        if st.dim == 2:
            d[2] = 0.0
        return d

    def unit(self, d):
        v = self.vec[d]
        n = math.sqrt(sum(x * x for x in v))
        return [x / n for x in v]

    def touch_particle(self, p, ax, side):
        st = self.st
        for k, w in enumerate(st.walls):
            if w.axis == ax and w.side == side:
                return int(st.wall[p]) == k
        if side < 0:
            return st.pos[p, ax] <= st.box_lo[ax] + st.boundary_width
        return st.pos[p, ax] >= st.box_hi[ax] - st.boundary_width

    def touches(self, d, ax, side):
        i, j = self.D[d]
        return self.touch_particle(i, ax, side) or self.touch_particle(j, ax, side)

    def reach(self, starts, r):
        seen = set(starts)
        queue = deque(starts)
        while queue:
            a = queue.popleft()
            for b, w in self.adj[a]:
                if w >= r - TOL and b not in seen:
                    seen.add(b)
                    queue.append(b)
        return seen

    def percolates(self, ax, r):
        lo = [d for d in range(self.nd) if self.touches(d, ax, -1)]
        hi = {d for d in range(self.nd) if self.touches(d, ax, 1)}
        if not lo or not hi:
            return None
        return bool(self.reach(lo, r) & hi)

    def r_span(self, ax):
        if self.percolates(ax, 0.0) is not True:
            return math.nan
        if any(self.touches(d, ax, -1) and self.touches(d, ax, 1) for d in range(self.nd)):
            return 1.0
        lo, hi = 0, len(self.weights) - 1  # percolation is monotone in r: bisect the weights
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if self.percolates(ax, self.weights[mid]):
                lo = mid
            else:
                hi = mid - 1
        return self.weights[lo]

    def spans(self, cluster):
        for ax in self.st.perc_axes:
            if any(self.touches(d, ax, -1) for d in cluster) and any(self.touches(d, ax, 1) for d in cluster):
                return True
        return False


# --------------------------------------------------------------------- tests
CASES = [random_state(k) for k in range(N_CONFIGS)]


def test_generator_covers_the_cases():
    dims = [s.dim for s in CASES]
    assert dims.count(2) == dims.count(3) == N_CONFIGS // 2
    assert sum(bool(s.periodic.any()) for s in CASES) > 50
    assert sum(len(s.walls) == 0 for s in CASES) > 10  # wall-less boundaries
    assert sum(len(s.perc_axes) == 2 for s in CASES) > 30


def test_r_span_and_P_match_brute_force():
    n_defined = n_checked = n_nopath = 0
    for st in CASES:
        bf = Brute(st)
        want = {ax: bf.r_span(ax) for ax in st.perc_axes}
        asked = {ax: bf.percolates(ax, 0.0) is not None for ax in st.perc_axes}
        if not any(asked.values()):
            with pytest.raises(UndefinedError):
                Percolation(r=GRID).compute(st)
            continue
        p = Percolation(r=GRID).compute(st)  # state: on-the-fly search, no edge arrays
        assert p.defined == asked and not p.graph.edges_built
        pg = Percolation(r=GRID).compute(TripletGraph().compute(st))  # stored CSR, Morton order
        assert pg.defined == asked
        assert all(p.r_span[a] == pg.r_span[a] or (np.isnan(p.r_span[a]) and np.isnan(pg.r_span[a]))
                   for a in st.perc_axes)
        n_defined += 1
        if all(math.isnan(v) for v in want.values()):
            n_nopath += 1
            assert np.isnan(p.r_span_max) and not p.percolates.any()
        for ax, v in want.items():
            if math.isnan(v):
                assert np.isnan(p.r_span[ax]) and p.notes[ax]
                assert (p.notes[ax] == "no spanning path at r >= 0") == asked[ax]
            else:
                assert p.r_span[ax] == pytest.approx(v, abs=1e-12)
            for i, r in enumerate(GRID):
                assert p.percolates_axis[ax][i] == bool(bf.percolates(ax, r))
                n_checked += 1
        assert np.array_equal(p.percolates, np.any([p.percolates_axis[a] for a in st.perc_axes], axis=0))
    assert n_defined >= 100 and n_checked >= 700 and n_nopath >= 1


def test_clusters_match_brute_force():
    n_seeds = 0
    for k, st in enumerate(CASES):
        bf = Brute(st)
        if bf.nd == 0:
            continue
        frac = "all" if k % 3 else 0.4
        c = SeededClusters(r=GRID, seed_fraction=frac, seed=k, spanning_sample="all").compute(st)
        if frac == "all":
            assert np.array_equal(c.seeds, np.arange(bf.nd))
        mean_f = sum(bf.force) / len(bf.force)
        grains = sum(not w for w in bf.isw)
        s_num = np.zeros(len(GRID)); s_den = np.zeros(len(GRID)); fsum = np.zeros(len(GRID))
        nsum = np.zeros(len(GRID))
        nonspan = [[] for _ in GRID]
        for si, seed in enumerate(c.seeds.tolist()):
            for i, r in enumerate(GRID):
                cl = bf.reach([seed], r)
                contacts = {d // 2 for d in cl}
                s = len(contacts)
                span = bf.spans(cl)
                assert c.sizes[si, i] == s
                assert c.spanning[si, i] == span
                fsum[i] += sum(bf.force[q] for q in contacts) / s
                parts = {p for d in cl for p in bf.D[d]}
                nsum[i] += sum(1 for p in parts if not bf.isw[p])
                if not span:
                    s_num[i] += s * s
                    s_den[i] += s
                    nonspan[i].append(s)
            n_seeds += 1
        ns = len(c.seeds)
        assert np.array_equal(c.n_spanning, c.spanning.sum(axis=0))
        assert np.allclose(c.S_num, s_num) and np.allclose(c.S_den, s_den)
        want_S = np.where(s_den > 0, s_num / np.where(s_den > 0, s_den, 1), np.nan)
        assert np.allclose(c.S, want_S, equal_nan=True)
        assert np.allclose(c.Fbar, fsum / ns / mean_f)
        assert np.allclose(c.N, nsum / ns / grains)
        for i in range(len(GRID)):
            s, n = c.size_distribution(i)
            vals, cnts = np.unique(nonspan[i], return_counts=True)
            assert np.array_equal(s, vals) and np.array_equal(n, cnts)
    assert n_seeds > 3000


def test_rg_and_orientation_match_brute_force():
    """R_g and P_cl on the non-periodic cases (no unwrapping ambiguity)."""
    checked = 0
    for k, st in enumerate(CASES[:80]):
        if st.periodic.any():
            continue
        bf = Brute(st)
        if bf.nd == 0:
            continue
        c = SeededClusters(r=GRID, seed_fraction="all", spanning_sample=0, n_theta=12).compute(st)
        rg_sum = np.zeros(len(GRID)); rg_n = np.zeros(len(GRID))
        hist = np.zeros((len(GRID), 12))
        for seed in range(bf.nd):
            i0, j0 = bf.D[seed]
            mid0 = (st.pos[i0] + st.pos[j0]) / 2
            for i, r in enumerate(GRID):
                cl = bf.reach([seed], r)
                if bf.spans(cl):
                    continue
                parts = sorted({p for d in cl for p in bf.D[d]})
                x = st.pos[parts]
                rg_sum[i] += math.sqrt(((x - x.mean(axis=0)) ** 2).sum(axis=1).mean())
                rg_n[i] += 1
                for q in {d // 2 for d in cl} - {seed // 2}:
                    a, b = bf.D[2 * q]
                    v = (st.pos[a] + st.pos[b]) / 2 - mid0
                    th = math.degrees(math.atan2(v[1], v[0])) % 180.0
                    hist[i, min(int(th // 15), 11)] += 1
        assert np.allclose(c.Rg, np.where(rg_n > 0, rg_sum / np.maximum(rg_n, 1), np.nan), equal_nan=True)
        tot = hist.sum(axis=1, keepdims=True)
        assert np.allclose(c.P_cl, np.where(tot > 0, hist / np.maximum(tot, 1), np.nan), equal_nan=True)
        checked += 1
    assert checked >= 20


def test_seed_reproducibility_and_sampling():
    st = max(CASES, key=lambda s: s.n_contacts)
    a = SeededClusters(r=GRID, seed_fraction=0.3, seed=7).compute(st)
    b = SeededClusters(r=GRID, seed_fraction=0.3, seed=7).compute(st)
    c = SeededClusters(r=GRID, seed_fraction=0.3, seed=8).compute(st)
    assert np.array_equal(a.seeds, b.seeds) and np.array_equal(a.sizes, b.sizes)
    assert not np.array_equal(a.seeds, c.seeds)
    assert len(a.seeds) == round(0.3 * 2 * a.graph.n_contacts)
    # non-spanning statistics do not depend on the spanning subsample
    full = SeededClusters(r=GRID, seed_fraction="all", spanning_sample="all").compute(st)
    part = SeededClusters(r=GRID, seed_fraction="all", spanning_sample=1).compute(st)
    assert np.array_equal(full.S_num, part.S_num) and np.allclose(full.Rg, part.Rg, equal_nan=True)
    # sizes are exact wherever computed, -1 only for unsampled spanning clusters
    known = part.sizes >= 0
    assert np.array_equal(part.sizes[known], full.sizes[known])
    assert np.all(part.spanning[~known])


def _edge_set(g):
    """{(tail, middle, head particle rows) -> weight}: a graph's triplets in particle terms."""
    e = g.edges
    return {(int(g.src[a]), int(g.dst[a]), int(g.dst[b])): float(w)
            for (a, b), w in zip(e.tolist(), g.weight.tolist())}


def test_numba_build_equals_numpy_reference():
    from granperc.generators.rgg import random_geometric_graph

    states = CASES[:120] + [random_geometric_graph(8, seed=s) for s in range(3)]
    n_edges = 0
    for st in states:
        ref = TripletGraph(build="numpy").compute(st)
        fast = TripletGraph(build="numba").compute(st)
        # same contact order: identical arrays up to round-off of the dot products
        assert np.array_equal(ref.edges, fast.edges) and np.array_equal(ref.indptr, fast.indptr)
        assert np.allclose(ref.weight, fast.weight, rtol=0, atol=1e-14)
        # another contact order (no Morton sort): the same triplets as a set, same weights
        other = TripletGraph(order="state").compute(st)
        a, b = _edge_set(ref), _edge_set(other)
        assert a.keys() == b.keys()
        assert all(abs(a[k] - b[k]) <= 1e-14 for k in a)
        assert all(w >= 0 for w in a.values())
        n_edges += len(a)
    assert n_edges > 5000
