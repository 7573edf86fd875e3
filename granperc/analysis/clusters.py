"""Seeded linearity clusters: n(s), S(r), Fbar_n(r), R_g(r), N(r), P_cl(theta, r).

The cluster of a seed (a directed contact) at linearity r is the set of
directed contacts reachable from it in G(r), the seed included; its size s
is the number of distinct undirected contacts in it (SPEC section 4;
Krishnaraj & Nott, PRL 124, 198002 (2020)).

Algorithm. One widest-path (max-min) search from a seed gives its cluster
at every r at once: a directed contact is in the cluster at r_i iff its
bottleneck value from the seed is >= r_i. Edge weights are first turned into
integer grid keys, so the search is a bucket queue over the n_r levels,
O(V_s + E_s + n_r) for the V_s contacts and E_s triplets it reaches
(:func:`granperc.analysis.kernels.seed_clusters`). Whether a cluster spans is known
beforehand without searching: two multi-source widest-path passes per
percolation axis (one from each boundary) and the reversal symmetry give
every directed contact's spanning threshold T (it spans exactly for
r <= T, :func:`granperc.analysis.percolation.spanning_threshold`). Non-spanning
statistics (n(s), S, R_g, P_cl) therefore only need the levels above T, and
the search is pruned there, which keeps it small.

Two searches give the same clusters (``SeededClusters(search=...)``):
``"seed"`` runs one bucket-queue search per seed
(:func:`granperc.analysis.kernels.seed_clusters`, the float sums in the order of
earlier versions, bit for bit); ``"block"`` runs 64 seeds at once, each
directed contact holding the set of seeds whose cluster contains it as the
bits of one word (:func:`granperc.analysis.kernels.block_clusters`): nearby seeds
share most of their clusters, so one edge visit serves many of them. Sizes,
S, N and P_cl are the same either way; Fbar and R_g agree to rounding (the
float sums are added in another order; Fbar exactly when every force is 1,
as in an RGG). ``"auto"`` (default) takes ``"block"`` where that keeps every
result but R_g bit for bit (every contact force 1.0: RGGs) and ``"seed"``
elsewhere.

Fbar_n and N include spanning clusters. Those are large, so they are
searched in full only for a random subsample of the seeds that span at some
grid level (``spanning_sample`` seeds, drawn reproducibly, plus always the
seed with the largest threshold so that every level with spanning clusters
has at least one sampled); at each r the spanning stratum's mean is then
weighted by the exact number of spanning seeds (a stratified estimate).
``spanning_sample="all"`` makes everything exact; the default is 64.
"""

from __future__ import annotations

import os

import numpy as np

from ._compute import R_TOL, Compute, Result, check_r_grid, is_integer
from ..errors import GranpercError, UndefinedError
from .graph import as_graph
from .kernels import block_clusters, first_appearance_order, seed_clusters, seed_clusters_reference
from .percolation import boundary_note, spanning_threshold
from .settings import DEFAULTS

#: Default number of spanning seeds searched in full (SeededClusters,
#: EnsembleAnalysis, the CLI's --spanning-sample). See docs/method.md for
#: its measured error against "all".
SPANNING_SAMPLE_DEFAULT = DEFAULTS.spanning_sample
#: Seeds per block of the cluster search; blocks are fixed so that results do
#: not depend on the number of threads.
SEED_BLOCK = 2048
#: The cluster searches (SeededClusters(search=...)).
SEARCHES = ("auto", "seed", "block")


def available_cores() -> int:
    """Number of CPU cores this process may run on (``n_jobs="auto"``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _local_particles(g):
    """(src, dst, pos, is_grain) of ``g`` with the particles numbered along the graph's Morton order
    (:func:`granperc.analysis.kernels.first_appearance_order`): the same clusters and the same sums, with the
    particle arrays of a search close in memory. Cached on the graph. O(V + N)."""
    def make():
        st = g.state
        order, new = first_appearance_order(g.dst, st.n_particles)
        return (new[g.src], new[g.dst], np.ascontiguousarray(st.pos[order]),
                np.ascontiguousarray((st.wall < 0)[order]))
    return g.cached(("clusters", "particles"), make)


def _hub_contact(g) -> int:
    """A directed contact in the bulk of the best wall-to-wall paths: the hub of
    :func:`granperc.analysis.kernels.block_clusters` for the spanning sample (any contact gives the same numbers;
    this one is reached early by the spanning clusters).

    The contact x, touching no boundary of the axis, with the largest
    min(B_lo(x), B_lo(x^1), B_hi(x), B_hi(x^1)) (:func:`granperc.analysis.percolation.bottleneck_from`, cached
    from the spanning thresholds: x lies on good paths between both walls in both directions, so it
    belongs to the giant strongly connected set from a high level on); -1 without a defined axis. O(C).
    """
    from .percolation import bottleneck_from

    best, hub = -np.inf, -1
    rev = np.arange(g.n_directed) ^ 1
    for ax in g.state.perc_axes:
        lo_t, hi_t = g.touches(ax, -1), g.touches(ax, 1)
        if not (lo_t.any() and hi_t.any()):
            continue
        lo, hi = bottleneck_from(g, ax, -1), bottleneck_from(g, ax, 1)
        v = np.minimum(np.minimum(lo, lo[rev]), np.minimum(hi, hi[rev]))
        v[lo_t | hi_t] = -np.inf
        k = int(np.argmax(v))
        if v[k] > best:
            best, hub = v[k], k
    return hub


def _periodic_wraps(g):
    """(wrap, pbox, pax) of :func:`granperc.analysis.kernels.block_clusters`: for each directed contact the whole
    periods between its head and the image of the head its branch vector points to, along each periodic
    axis (x_tail + branch = x_head + wrap box), the periods and the axes. Cached on the graph. O(C)."""
    def make():
        st = g.state
        pax = np.flatnonzero(np.asarray(st.periodic[:st.dim], dtype=bool)).astype(np.int64)
        wrap = np.zeros((g.n_directed if len(pax) else 0, len(pax)), dtype=np.int16)
        box = np.asarray(st.box_size, dtype=np.float64)[pax].copy()
        for j, ax in enumerate(pax):
            wrap[:, j] = np.rint((st.pos[g.src, ax] + g.branch[:, ax] - st.pos[g.dst, ax]) / box[j])
        return wrap, box, pax
    return g.cached(("clusters", "wrap"), make)


class SeededClusters(Compute):
    """Statistics of seeded clusters at every linearity of a grid.

    Parameters
    ----------
    r : array_like, optional
        Linearity grid (strictly increasing, in [0, 1]); default 0..1 step 0.01.
    seed_fraction : float in (0, 1] or "all"
        Fraction of the directed contacts used as seeds (at least one seed).
    seed : int
        Seed of ``numpy.random.default_rng`` for the seed choice and the
        spanning subsample; equal seeds give equal results.
    spanning_sample : int >= 0 or "all"
        How many of the seeds whose cluster spans at some grid level are
        searched in full (for the spanning part of Fbar_n, N and of
        :attr:`sizes`); the seed with the largest spanning threshold is
        always added. "all": every seed, exact. 0: no full search, so
        Fbar and N are NaN wherever some cluster spans. Default
        :data:`SPANNING_SAMPLE_DEFAULT` = 64 (measured error against "all":
        a few 1e-4 in Fbar_n and N, see docs/method.md).
    n_theta : int
        Number of orientation bins over [0, 180) degrees for :attr:`P_cl`.
    weight : {"fn", "dfn"}
        Contact force when ``compute`` is given a state.
    n_jobs : int >= 1 or "auto"
        Threads for the cluster searches (the compiled search releases the
        GIL). "auto" (default): the cores this process may use
        (``os.sched_getaffinity``). The seeds are cut into fixed blocks of
        :data:`SEED_BLOCK` that do not depend on ``n_jobs`` and the block
        sums are added in block order, so the results are bit-identical for
        every ``n_jobs``.
    search : {"auto", "seed", "block"}
        "seed": one search per seed (:func:`granperc.analysis.kernels.seed_clusters`;
        the results of earlier versions bit for bit). "block": 64 seeds at a
        time, bit-parallel (:func:`granperc.analysis.kernels.block_clusters`, the
        seeds searched in full grouped last): the same sizes, S, N and P_cl,
        Fbar and R_g to rounding (relative differences of order 1e-15; a
        cluster that wraps all the way round a periodic axis may keep another
        image). "auto" (default): "block" when every contact force is 1.0
        (RGGs: then Fbar too is the same bit for bit), else "seed".

    Results (properties, after :meth:`compute`) are listed below; ``r``
    (n_r,) float is the grid.
    """

    seeds = Result("(n_seeds,) int: seed directed-contact indices (sorted).")
    threshold = Result("(n_seeds,) float: spanning threshold T of each seed (spans for r <= T; -inf never).")
    sizes = Result("(n_seeds, n_r) int: cluster size s (distinct undirected contacts, seed included); "
                   "-1 where the cluster spans and the seed is not in the spanning sample.")
    S_num = Result("(n_r,) float: sum of s^2 over the non-spanning clusters (pool over states).")
    S_den = Result("(n_r,) float: sum of s over the non-spanning clusters (pool over states).")
    S = Result("(n_r,) float: mean cluster size S_num / S_den; NaN where no non-spanning cluster.")
    Fbar = Result("(n_r,) float: mean over all seeds (spanning included) of the mean force of the cluster's "
                  "contacts, over mean_force.")
    Rg = Result("(n_r,) float: mean radius of gyration of the particles (grains and wall particles) of the "
                "non-spanning clusters, unwrapped across periodic boundaries.")
    N = Result("(n_r,) float: mean over all seeds (spanning included) of the number of grains of the cluster "
               "(grains that are a particle of one of its contacts) over the number of grains of the state.")
    theta_edges = Result("(n_theta + 1,) float: orientation bin edges in degrees over [0, 180).")
    P_cl = Result("(n_r, n_theta) float: distribution (rows sum to 1; NaN when empty) of the x-y angle, modulo "
                  "180 degrees, of the vector from the seed contact's midpoint to every other contact's midpoint "
                  "of its cluster, over the non-spanning clusters.")
    n_spanning = Result("(n_r,) int: number of seeds whose cluster spans at each r.")
    spanning_sampled = Result("(k,) int: seeds searched in full (the spanning subsample).")
    search_used = Result("str: the cluster search that ran, 'seed' or 'block' (``search`` with 'auto' resolved).")
    notes = Result("dict {axis: str}: why no cluster can span on an axis (no contact touches a boundary); '' otherwise.")
    n_grains = Result("int: grains in the state.")
    mean_force = Result("float: mean force of all contacts of the graph.")
    graph = Result("TripletGraph: the graph analysed.")

    def __init__(self, r=None, seed_fraction=0.1, seed=0, spanning_sample=SPANNING_SAMPLE_DEFAULT,
                 n_theta=36, weight="fn", n_jobs="auto", search="auto"):
        self.r = check_r_grid(r)
        if isinstance(seed_fraction, str):
            if seed_fraction != "all":
                raise GranpercError(f"seed_fraction: must be a number in (0, 1] or 'all', got {seed_fraction!r}")
        else:
            try:
                f = float(seed_fraction)
            except (TypeError, ValueError):
                raise GranpercError(f"seed_fraction: must be a number in (0, 1] or 'all', got {seed_fraction!r}") from None
            if not (0.0 < f <= 1.0):
                raise GranpercError(f"seed_fraction: must lie in (0, 1] (or be 'all'), got {seed_fraction!r}")
            seed_fraction = f
        self.seed_fraction = seed_fraction
        if spanning_sample != "all":
            if not is_integer(spanning_sample) or spanning_sample < 0:
                raise GranpercError(f"spanning_sample: must be an integer >= 0 or 'all', got {spanning_sample!r}")
        self.spanning_sample = spanning_sample
        if not is_integer(n_theta) or n_theta < 1:
            raise GranpercError(f"n_theta: must be a positive integer, got {n_theta!r}")
        self.n_theta = int(n_theta)
        try:
            self.seed = int(seed)
        except (TypeError, ValueError):
            raise GranpercError(f"seed: must be an integer, got {seed!r}") from None
        self.weight = weight
        if n_jobs == "auto":
            n_jobs = available_cores()
        elif not is_integer(n_jobs) or n_jobs < 1:
            raise GranpercError(f"n_jobs: must be an integer >= 1 or 'auto', got {n_jobs!r}")
        self.n_jobs = int(n_jobs)
        if search not in SEARCHES:
            raise GranpercError(f"search: must be one of {', '.join(SEARCHES)}, got {search!r}")
        self.search = search

    def compute(self, state_or_graph) -> "SeededClusters":
        """Search the clusters of every seed at every r; return self.

        Raises
        ------
        UndefinedError
            If the state has no (non wall-wall) contacts.
        """
        g = as_graph(state_or_graph, self.weight)
        self.graph = g
        st = g.state
        nd = g.n_directed
        if nd == 0:
            raise UndefinedError("clusters undefined: the state has no contacts "
                                 "(wall-wall contacts do not count)")
        r = self.r
        n_r = len(r)
        rng = np.random.default_rng(self.seed)
        if self.seed_fraction == "all":
            seeds = np.arange(nd, dtype=np.int64)
        else:
            k = max(1, int(round(self.seed_fraction * nd)))
            seeds = np.sort(rng.choice(nd, size=k, replace=False)).astype(np.int64)
        self.seeds = seeds
        self.notes = {ax: boundary_note(g, ax) for ax in st.perc_axes}
        t = spanning_threshold(g)[seeds]
        self.threshold = t
        i_span = np.searchsorted(r, t + R_TOL, side="right").astype(np.int64)
        self._set("i_span", i_span)  # private result (first non-spanning level of each seed)
        ever = np.flatnonzero(i_span > 0)
        if self.spanning_sample == "all":
            sampled = ever
        else:
            kk = min(int(self.spanning_sample), len(ever))
            sampled = rng.choice(ever, size=kk, replace=False) if kk else ever[:0]
            if len(ever) and self.spanning_sample > 0:
                sampled = np.union1d(sampled, [ever[np.argmax(t[ever])]])
        self.spanning_sampled = np.sort(seeds[sampled]) if len(sampled) else seeds[:0]
        i_start = i_span.copy()
        i_start[sampled] = 0
        ekey = np.searchsorted(r, g.weight + R_TOL, side="right").astype(np.int64)
        sizes, acc, pcl = self._search(g, ekey, seeds, i_start, i_span)
        self.sizes = sizes
        self.n_grains = st.n_grains
        self.mean_force = float(np.mean(g.force))
        # seeds spanning at level i: those with i_span > i
        self.n_spanning = np.cumsum(np.bincount(i_span, minlength=n_r + 1)[::-1])[::-1][1:]
        n_seeds = len(seeds)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.S_num = acc[0].copy()
            self.S_den = acc[1].copy()
            self.S = np.where(acc[1] > 0, acc[0] / acc[1], np.nan)
            self.Rg = np.where(acc[2] > 0, acc[5] / acc[2], np.nan)
            span_f = np.where(acc[8] > 0, acc[6] / acc[8], np.nan)
            span_n = np.where(acc[8] > 0, acc[7] / acc[8], np.nan)
            f_sum = acc[3] + np.where(self.n_spanning > 0, self.n_spanning * span_f, 0.0)
            n_sum = acc[4] + np.where(self.n_spanning > 0, self.n_spanning * span_n, 0.0)
            self.Fbar = f_sum / n_seeds / self.mean_force if self.mean_force > 0 \
                else np.full(n_r, np.nan)
            self.N = n_sum / n_seeds / self.n_grains if self.n_grains > 0 else np.full(n_r, np.nan)
            pc = np.cumsum(pcl[::-1], axis=0)[::-1]
            tot = pc.sum(axis=1, keepdims=True)
            self.P_cl = np.where(tot > 0, pc / tot, np.nan)
        self.theta_edges = np.linspace(0.0, 180.0, self.n_theta + 1)
        return self

    def _resolve_search(self, g) -> str:
        """The search ``compute`` runs on graph ``g``: ``search``, with "auto" resolved ("block" when every
        contact force of ``g`` is 1.0, else "seed")."""
        if self.search != "auto":
            return self.search
        return "block" if len(g.force) and bool(np.all(g.force == 1.0)) else "seed"

    def _search(self, g, ekey, seeds, i_start, i_span):
        """(sizes, acc, pcl) of the seeds: work units of :data:`SEED_BLOCK` seeds, searched on
        ``n_jobs`` threads, their sums added in unit order (the same bits for any ``n_jobs``)."""
        st = g.state
        n_r = len(self.r)
        search = self._resolve_search(g)
        use_z = st.dim == 3 or bool(np.any(st.pos[:, 2] != 0)) or bool(np.any(g.branch[:, 2] != 0))
        if n_r + 1 >= 1 << 16:  # keys do not fit the packed edges: the reference search
            kern, args, extra = seed_clusters_reference, (g.indptr, g.indices, ekey, n_r), ()
            tail = (g.src, g.dst, g.branch, st.pos, st.wall < 0, g.force, self.n_theta)
            search = "seed"
        else:
            edge = g.cached(("clusters", "edge", self.r.tobytes()), lambda: (g.indices << 16) | ekey)
            args = (g.indptr, edge, n_r)
            src, dst, pos, is_grain = _local_particles(g)
            if search == "seed":
                kern, extra = seed_clusters, (use_z,)
                tail = (src, dst, g.branch, pos, is_grain, g.force, self.n_theta)
            else:
                kern, extra = block_clusters, (use_z,) + _periodic_wraps(g)
                mid = g.cached(("clusters", "mid"), lambda: np.ascontiguousarray(
                    st.pos[g.dst, :2] - 0.5 * g.branch[:, :2]))
                # each seed's midpoint from its tail, as seed_clusters computes it
                m0 = st.pos[g.src[seeds], :2] + 0.5 * g.branch[seeds, :2]
                tail = (src, dst, mid, m0, pos, is_grain, g.force, self.n_theta)
        self.search_used = search
        groups = [(np.arange(len(seeds)), -1)]
        if search == "block":
            # the seeds searched down to r = 0 come last; those that span somewhere (the spanning sample:
            # whole-network clusters) in units of their own, with a hub whose cluster theirs take in once
            # they reach it (block_clusters; _hub_contact)
            deep = i_start == 0
            span = deep & (i_span > 0)
            hub = _hub_contact(g) if span.any() else -1
            groups = [(np.flatnonzero(~deep), -1), (np.flatnonzero(deep & (i_span == 0)), -1),
                      (np.flatnonzero(span), hub)]
        units = [(idx[b:b + SEED_BLOCK], h) for idx, h in groups for b in range(0, len(idx), SEED_BLOCK)] \
            or [(np.arange(0), -1)]

        def run(unit):
            u, h = unit
            if kern is block_clusters:  # the seeds' midpoints follow the seeds
                return kern(*args, seeds[u], i_start[u], i_span[u], *tail[:3], tail[3][u], *tail[4:], *extra, h)
            return kern(*args, seeds[u], i_start[u], i_span[u], *tail, *extra)

        nj = min(self.n_jobs, len(units))
        if nj <= 1:
            outs = [run(u) for u in units]
        else:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(max_workers=nj) as ex:
                outs = list(ex.map(run, units))
        sizes = np.empty((len(seeds), n_r), dtype=np.int32)
        for (u, _), o in zip(units, outs):
            sizes[u] = o[0]
        acc = np.zeros_like(outs[0][1])
        pcl = np.zeros_like(outs[0][2])
        for _, a, p in outs:
            acc += a
            pcl += p
        return sizes, acc, pcl

    @property
    def spanning(self) -> np.ndarray:
        """(n_seeds, n_r) bool: whether each seed's cluster spans (holds contacts touching both boundaries of a percolation axis) at each r."""
        i_span = self._get("i_span", as_="spanning")
        return i_span[:, None] > np.arange(len(self.r))[None, :]

    def size_distribution(self, i_r: int):
        """(s, n_s): the sizes s and the number n(s) of non-spanning clusters at r index i_r."""
        self.sizes  # raises NotComputedError before compute()
        n_r = len(self.r)
        if not (-n_r <= int(i_r) < n_r):
            raise GranpercError(f"size_distribution: r index {i_r} out of range for {n_r} grid points")
        i_r = int(i_r) % n_r
        mask = self._get("i_span") <= i_r
        s, n = np.unique(self.sizes[mask, i_r], return_counts=True)
        return s.astype(np.int64), n.astype(np.int64)
