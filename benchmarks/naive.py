"""Naive baseline of the linearity-percolation analysis, written independently of granperc.analysis.kernels.

For every r of the grid, G(r) is built with python-igraph in one call from
the triplet edges of weight >= r (:class:`granperc.analysis.graph.TripletGraph` gives
the edges, which :func:`compare_triplets` checks against an independent
plain-Python triplet build, :func:`naive_triplets`; nothing of
``granperc.analysis.kernels``, ``percolation`` or ``clusters`` is used), and then

- exact percolation: one BFS (``subcomponent``) from a virtual source joined
  to every directed contact touching the low boundary of a percolation axis;
  the configuration percolates when it reaches a contact touching the high
  boundary. The exact r_span is found by bisection over the sorted distinct
  edge weights (percolation is monotone in r): O(log E) BFS per axis;
- clusters: one BFS per seed per r (``subcomponent(seed, mode="out")``),
  giving the cluster size (distinct undirected contacts), whether it spans,
  its mean force and its number of grains.

Cost: O(n_r x n_seeds x (C + E)) in the worst case -- the point of the
comparison with the single-search-per-seed kernels of granperc.

Conventions follow SPEC section 4 and granperc's documented choices: edges of
G(r) are those with weight >= r - R_TOL; a cluster spans when it holds
contacts touching both boundaries of one percolation axis; S(r) = sum s^2 /
sum s over non-spanning clusters; Fbar(r) = mean over all seeds of the mean
force of the cluster's contacts, over the mean force of all contacts;
N(r) = mean over seeds of the grains of the cluster over the grain count.
"""

from __future__ import annotations

import time

import igraph as ig
import numpy as np

from granperc.analysis.graph import R_TOL, check_r_grid


def naive_triplets(st):
    """Triplet edges built independently of granperc.analysis.graph, by plain Python loops.

    For every grain j and every ordered pair of its contacts (i, j), (j, k)
    with k != i, the triplet i -> j -> k has linearity n_ij . n_jk (unit
    branch vectors, minimum image, z ignored in 2D); kept when >= 0. Wall
    particles end paths (no triplet has a wall particle in the middle) and
    wall-wall contacts are no contacts. O(sum_j deg(j)^2) Python steps.

    Returns
    -------
    dict
        {(i, j, k): r_ijk} with particle rows i, j, k.
    """
    ci = st.contact_index()
    grain = st.wall < 0
    ci = ci[grain[ci[:, 0]] | grain[ci[:, 1]]]
    b = st.minimum_image(st.pos[ci[:, 1]] - st.pos[ci[:, 0]])
    if st.dim == 2:
        b[:, 2] = 0.0
    u = b / np.linalg.norm(b, axis=1)[:, None]
    nbrs = {}
    for (i, j), uu in zip(ci.tolist(), u):
        nbrs.setdefault(i, []).append((j, uu))  # from i towards j
        nbrs.setdefault(j, []).append((i, -uu))
    out = {}
    for j, lst in nbrs.items():
        if not grain[j]:
            continue
        for i, u_ji in lst:
            for k, u_jk in lst:
                if k == i:
                    continue
                w = float(-u_ji @ u_jk)  # n_ij . n_jk, n_ij = -u_ji
                if w >= 0.0:
                    out[(i, j, k)] = min(w, 1.0)
    return out


def compare_triplets(g):
    """Compare the edges of a built TripletGraph with :func:`naive_triplets` of its state.

    Returns
    -------
    dict
        ``n_fast``, ``n_naive`` edge counts, ``missing`` (naive only),
        ``extra`` (fast only) and ``max_weight_diff`` over the common edges,
        ``time`` of the naive build.
    """
    t = time.perf_counter()
    ref = naive_triplets(g.state)
    elapsed = time.perf_counter() - t
    e = g.edges
    keys = zip(g.src[e[:, 0]].tolist(), g.dst[e[:, 0]].tolist(), g.dst[e[:, 1]].tolist())
    fast = dict(zip(keys, g.weight.tolist()))
    common = fast.keys() & ref.keys()
    diff = max((abs(fast[k] - ref[k]) for k in common), default=0.0)
    # an edge of weight within round-off of 0 may fall on either side of the cut
    edge = 1e-12
    missing = sum(1 for k in ref.keys() - fast.keys() if ref[k] > edge)
    extra = sum(1 for k in fast.keys() - ref.keys() if fast[k] > edge)
    return dict(n_fast=len(fast), n_naive=len(ref), missing=missing, extra=extra,
                max_weight_diff=float(diff), time=elapsed)


def _graph_at(g, r, extra_edges=None, n_extra=0):
    keep = g.weight >= r - R_TOL
    e = g.edges[keep]
    if extra_edges is not None and len(extra_edges):
        e = np.vstack([e, extra_edges])
    return ig.Graph(n=g.n_directed + n_extra, edges=e.tolist(), directed=True)


def _percolates(g, r, lo, hi):
    """Whether some contact touching ``lo`` reaches one touching ``hi`` in G(r)."""
    if np.any(lo & hi):
        return True
    src = g.n_directed  # virtual source
    extra = np.column_stack([np.full(np.count_nonzero(lo), src), np.flatnonzero(lo)])
    G = _graph_at(g, r, extra, 1)
    reached = np.asarray(G.subcomponent(src, mode="out"), dtype=np.int64)
    reached = reached[reached < g.n_directed]
    return bool(np.any(hi[reached]))


def naive_percolation(g, r=None):
    """Exact percolation at every grid r and exact r_span, per percolation axis, by BFS.

    Parameters
    ----------
    g : granperc.analysis.graph.TripletGraph
        A built graph.
    r : array_like, optional
        Grid (default 0, 0.01, ..., 1).

    Returns
    -------
    dict
        ``percolates`` {axis: (n_r,) bool}, ``r_span`` {axis: float, NaN if
        undefined}, ``r_span_max`` float, ``time_grid`` and ``time_span``
        (seconds: all grid BFS; the bisection).
    """
    r = check_r_grid(r)
    out = {"percolates": {}, "r_span": {}}
    t0 = time.perf_counter()
    for ax in g.state.perc_axes:
        lo, hi = g.touches(ax, -1), g.touches(ax, 1)
        if not (lo.any() and hi.any()):
            out["percolates"][ax] = np.zeros(len(r), bool)
            continue
        out["percolates"][ax] = np.array([_percolates(g, x, lo, hi) for x in r])
    t1 = time.perf_counter()
    for ax in g.state.perc_axes:
        lo, hi = g.touches(ax, -1), g.touches(ax, 1)
        if not (lo.any() and hi.any()) or not _percolates(g, 0.0, lo, hi):
            out["r_span"][ax] = np.nan
            continue
        levels = np.unique(np.concatenate([g.weight[g.weight > 0], [1.0]]))
        a, b = -1, len(levels) - 1  # percolates at levels[a] (0 when a = -1); find the largest
        if _percolates(g, levels[b], lo, hi):
            out["r_span"][ax] = 1.0
            continue
        while b - a > 1:
            mid = (a + b) // 2
            if _percolates(g, levels[mid], lo, hi):
                a = mid
            else:
                b = mid
        out["r_span"][ax] = float(levels[a]) if a >= 0 else 0.0
    t2 = time.perf_counter()
    vals = [v for v in out["r_span"].values() if np.isfinite(v)]
    out["r_span_max"] = max(vals) if vals else np.nan
    out["time_grid"], out["time_span"] = t1 - t0, t2 - t1
    return out


def naive_clusters(g, seeds, r=None):
    """Seeded clusters by one igraph BFS per seed per r.

    Parameters
    ----------
    g : granperc.analysis.graph.TripletGraph
        A built graph.
    seeds : array_like of int
        Seed directed contacts.
    r : array_like, optional
        Grid (default 0, 0.01, ..., 1).

    Returns
    -------
    dict
        ``sizes`` (n_seeds, n_r) int (distinct undirected contacts),
        ``spanning`` (n_seeds, n_r) bool, ``S`` (n_r,), ``Fbar`` (n_r,),
        ``N`` (n_r,), ``time`` seconds, ``time_r`` (n_r,) seconds per grid value.
    """
    r = check_r_grid(r)
    seeds = np.asarray(seeds, dtype=np.int64)
    st = g.state
    n_s, n_r = len(seeds), len(r)
    sizes = np.zeros((n_s, n_r), dtype=np.int64)
    spanning = np.zeros((n_s, n_r), dtype=bool)
    fmean = np.zeros((n_s, n_r))
    ngr = np.zeros((n_s, n_r))
    touch = [(g.touches(ax, -1), g.touches(ax, 1)) for ax in st.perc_axes]
    grain = st.wall < 0
    t0 = time.perf_counter()
    time_r = np.zeros(n_r)
    for ir, x in enumerate(r):
        tr = time.perf_counter()
        G = _graph_at(g, x)
        for k, s in enumerate(seeds):
            vs = np.asarray(G.subcomponent(int(s), mode="out"), dtype=np.int64)
            cont = np.unique(vs >> 1)
            sizes[k, ir] = len(cont)
            spanning[k, ir] = any(lo[vs].any() and hi[vs].any() for lo, hi in touch)
            fmean[k, ir] = g.force[cont].mean()
            parts = np.unique(np.concatenate([g.src[vs], g.dst[vs]]))
            ngr[k, ir] = np.count_nonzero(grain[parts])
        time_r[ir] = time.perf_counter() - tr
    elapsed = time.perf_counter() - t0
    ns = ~spanning
    s = sizes.astype(np.float64)
    num = np.sum(np.where(ns, s * s, 0.0), axis=0)
    den = np.sum(np.where(ns, s, 0.0), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        S = np.where(den > 0, num / den, np.nan)
    Fbar = fmean.mean(axis=0) / float(np.mean(g.force))
    N = ngr.mean(axis=0) / st.n_grains
    return dict(sizes=sizes, spanning=spanning, S=S, S_num=num, S_den=den, Fbar=Fbar, N=N, time=elapsed,
                time_r=time_r)
