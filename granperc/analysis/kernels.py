"""Compiled hot loops (numba ``@njit(cache=CACHE)``): the one compiled layer of granperc.

Most kernels take the graph as CSR arrays: ``indptr`` (V+1,), ``indices``
(E,) (edge targets, grouped by source) and either float weights (exact
widest-path passes) or integer *edge keys* (grid searches). An edge key
``k`` means the edge belongs to G(r_i) for grid indices ``i < k``; keys come
from ``np.searchsorted(r, w + R_TOL, "right")``. Each kernel states its cost;
each fast kernel has a reference it is tested against
(``tests/test_fast_kernels.py``, ``tests/test_bruteforce.py``; the triplet
build's reference is numpy, :func:`granperc.analysis.graph.triplet_edges_numpy`).

- :func:`heap_push`, :func:`heap_pop` : the d-ary max-heap (parallel value
  and node arrays) shared by the widest-path searches.
- :func:`widest_flood` : multi-source bottleneck (max-min, "widest path")
  search with threshold floods (successors reached through edges at least
  as wide as the current value are finalised from a stack; the rest go
  through a 4-ary heap), O((V + E) log V), optionally stopped at the first
  target; :func:`widest_from` (full pass) and :func:`widest_to_target`
  (best source-to-target value) call it. :func:`widest_search`, the
  binary-heap Dijkstra, is its reference.
- :func:`span_layout`, :func:`span_search` : r_span on a state without a
  triplet graph: the directed contacts by tail particle in one pass (21
  bytes each in 2D), the flood search expanding triplets on the fly with
  the weights of :func:`triplet_csr`. (:func:`slot_layout` and
  :func:`widest_span_slots`, the earlier on-the-fly search, are kept for
  :meth:`granperc.analysis.graph.TripletGraph.slot_layout`.)
- :func:`rgg_cell_pairs` : the links of a random geometric graph by a cell
  list, O(N + M).
- :func:`seed_clusters` (releases the GIL, so seed blocks can run in
  threads) : for every seed, one widest-path search on the
  integer keys with a bucket queue (keys 0..n_r), O(V_s + E_s + n_r) per
  seed for the V_s, E_s vertices and edges it reaches; gives the seed's
  cluster at every grid r at once (a vertex is in the cluster at r_i iff
  its bottleneck key from the seed exceeds i). :func:`seed_clusters_reference`
  is the earlier version, the same bits.
- :func:`block_clusters` (releases the GIL) : the same clusters for 64
  seeds at a time, the seeds holding a contact as the bits of a word.
- :func:`wall_angles` : the same search at one level from wall seeds,
  accumulating the angles of lines from the wall particle to the particles
  of its cluster (silo / column profiles).
"""

from __future__ import annotations

import os
import sys

import numpy as np
from numba import njit
from numba.cpython.unsafe.numbers import trailing_zeros


def _writable_dir(path):
    """True when ``path`` is (or can be made) a directory this process may write."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def cache_possible() -> bool:
    """Whether numba can cache the compiled kernels for this process.

    numba writes its cache next to this file (``__pycache__``), else under
    ``NUMBA_CACHE_DIR``, else in the user's cache directory
    (``~/.cache/numba``); a non-root user of a system-wide install with an
    unwritable HOME has none of them, and ``@njit(cache=CACHE)`` would then
    fail at import. O(1).
    """
    here = os.path.dirname(os.path.abspath(__file__))
    if _writable_dir(os.path.join(here, "__pycache__")):
        return True
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return _writable_dir(env)
    try:
        from numba.misc.appdirs import AppDirs

        user_cache = AppDirs(appname="numba", appauthor=False).user_cache_dir
    except Exception:  # pragma: no cover - numba's layout changed
        user_cache = os.path.join(os.path.expanduser("~"), ".cache", "numba")
    return _writable_dir(user_cache)


#: Cache the compiled kernels on disk (False, with one warning, where no cache
#: directory is writable: the kernels are then compiled in every process).
CACHE = cache_possible()
if not CACHE:
    sys.stderr.write("granperc: warning: no writable numba cache directory (the package directory, "
                     "NUMBA_CACHE_DIR and ~/.cache/numba are not writable): compiling the kernels without a "
                     "cache, about 10-20 s per process; set NUMBA_CACHE_DIR to a writable directory to keep them\n")


@njit(cache=CACHE)
def heap_push(hv, hn, size, val, node, arity):
    """Insert (val, node) into the ``arity``-ary max-heap ``hv[:size], hn[:size]``; return the new size.

    ``hv`` holds the values, ``hn`` the nodes (same capacity, > size).
    Sift-up: the new entry rises past parents of smaller value (ties stay
    below). O(log size / log arity).
    """
    pos = size
    while pos > 0:
        p = (pos - 1) // arity
        if hv[p] >= val:
            break
        hv[pos] = hv[p]
        hn[pos] = hn[p]
        pos = p
    hv[pos] = val
    hn[pos] = node
    return size + 1


@njit(cache=CACHE)
def heap_pop(hv, hn, size, arity):
    """Remove the root of the ``arity``-ary max-heap ``hv[:size], hn[:size]`` (size >= 1).

    Returns (value, node, new size). The last entry moves to the root and
    sinks below its largest child while that child is larger (the first of
    equal children wins). O(arity log size / log arity).
    """
    val = hv[0]
    node = hn[0]
    size -= 1
    if size > 0:
        xv = hv[size]
        xn = hn[size]
        pos = 0
        while True:
            c = arity * pos + 1
            if c >= size:
                break
            m = c
            if arity == 2:  # the same choice, written out (constant-folded; about 10 % faster)
                if c + 1 < size and hv[c + 1] > hv[c]:
                    m = c + 1
                mv = hv[m]
            else:
                mv = hv[c]
                e = c + arity if c + arity <= size else size
                for k in range(c + 1, e):
                    if hv[k] > mv:
                        mv = hv[k]
                        m = k
            if mv <= xv:
                break
            hv[pos] = mv
            hn[pos] = hn[m]
            pos = m
        hv[pos] = xv
        hn[pos] = xn
    return val, node, size


@njit(cache=CACHE)
def widest_search(indptr, indices, weight, is_source, is_target):
    """Multi-source widest-path (max-min) search, stopped at the first target.

    Dijkstra with a lazy binary max-heap (:func:`heap_push`,
    :func:`heap_pop`). Returns ``(best, answer)``: ``best`` (V,) the
    bottleneck value from the sources of every vertex finalised or reached
    so far (+inf at sources, -inf where unreached), and ``answer`` the value
    of the first target taken off the heap -- the best source-to-target
    bottleneck, since values leave a max-heap in decreasing order (+inf when
    a vertex is both source and target, -inf when no target is reachable;
    with no target the search runs to the end and ``best`` is complete).
    O((V + E) log V) at worst.
    """
    nv = len(indptr) - 1
    best = np.full(nv, -np.inf)
    done = np.zeros(nv, dtype=np.bool_)
    cap = len(indices) + nv + 1
    hv = np.empty(cap)              # heap values
    hn = np.empty(cap, dtype=np.int64)  # heap nodes
    size = 0
    for v in range(nv):
        if is_source[v]:
            if is_target[v]:
                return best, np.inf
            best[v] = np.inf
            size = heap_push(hv, hn, size, np.inf, v, 2)
    while size > 0:
        val, v, size = heap_pop(hv, hn, size, 2)
        if done[v] or val < best[v]:
            continue
        if is_target[v]:
            return best, val
        done[v] = True
        for e in range(indptr[v], indptr[v + 1]):
            u = indices[e]
            if done[u]:
                continue
            cand = weight[e] if weight[e] < val else val
            if cand > best[u]:
                best[u] = cand
                size = heap_push(hv, hn, size, cand, u, 2)
    return best, -np.inf


@njit(cache=CACHE)
def widest_from(indptr, indices, weight, is_source):
    """Bottleneck value from a set of sources to every vertex.

    best[v] = max over paths s -> ... -> v (s a source) of the minimum edge
    weight on the path; +inf at sources, -inf where unreachable.
    :func:`widest_flood` with no target (the values of the reference
    :func:`widest_search`): O((V + E) log V).
    """
    best = np.empty(len(indptr) - 1)
    widest_flood(indptr, indices, weight, is_source, np.zeros(len(indptr) - 1, dtype=np.bool_), best)
    return best


@njit(cache=CACHE, nogil=True)
def seed_clusters_reference(indptr, indices, ekey, n_r, seeds, i_start, i_span,
                            src, dst, branch, pos, is_grain, force, n_theta):
    """Clusters of every seed at every grid level, with their statistics (the reference search).

    The straightforward version of :func:`seed_clusters` (which gives the
    same bits faster) and of :func:`block_clusters`, kept for the tests.

    Parameters
    ----------
    indptr, indices, ekey : CSR graph with integer edge keys.
    n_r : number of grid levels.
    seeds : (S,) directed-contact indices.
    i_start : (S,) first level searched (levels below are skipped; the
        search only follows edges with key > i_start). ``n_r`` skips the seed.
    i_span : (S,) first non-spanning level (levels i < i_span span).
    src, dst : (V,) particle rows; branch : (V, 3) branch vectors;
    pos : (N, 3); is_grain : (N,) bool; force : (V // 2,) contact forces.
    n_theta : number of orientation bins over [0, 180) degrees.

    Returns
    -------
    sizes : (S, n_r) int32, -1 at levels not searched.
    acc : (9, n_r) float64 per-level sums, rows:
        0 S_num (sum s^2), 1 S_den (sum s), 2 n_nonspanning,
        3 sum of cluster mean force (non-spanning), 4 sum of grains (non-spanning),
        5 sum of R_g (non-spanning), 6 sum of cluster mean force (spanning, searched),
        7 sum of grains (spanning, searched), 8 n spanning searched.
    pcl_delta : (n_r, n_theta) float64 orientation counts, to be summed from
        the top level down (value at i = sum over j >= i).

    Complexity O(sum over seeds of (V_s + E_s) + S n_r).
    """
    nv = len(indptr) - 1
    nc = nv // 2
    npart = len(pos)
    ns = len(seeds)
    sizes = np.full((ns, n_r), -1, dtype=np.int32)
    acc = np.zeros((9, n_r))
    pcl = np.zeros((n_r, n_theta))
    # keyt[v] = tag * kb + (bucket key of v) for the current seed's tag; older
    # tags are smaller, and key kb - 1 marks a finalised vertex (one array
    # instead of three: fewer random memory accesses)
    kb = n_r + 2
    keyt = np.zeros(nv, dtype=np.int64)
    cstamp = np.zeros(nc, dtype=np.int64)
    pstamp = np.zeros(npart, dtype=np.int64)
    upos = np.zeros((nv, 3))                # unwrapped position of dst(v)
    cap = len(indices) + 2
    pool_node = np.empty(cap, dtype=np.int64)
    pool_next = np.empty(cap, dtype=np.int64)
    head = np.full(n_r + 1, -1, dtype=np.int64)
    d_size = np.zeros(n_r)
    d_force = np.zeros(n_r)
    d_grain = np.zeros(n_r)
    d_part = np.zeros(n_r)
    d_sx = np.zeros((n_r, 3))
    d_sxx = np.zeros(n_r)
    cos_edge = np.cos(np.arange(n_theta) * (np.pi / n_theta))  # cos of the lower bin edges
    q_edge = cos_edge * np.abs(cos_edge)
    n_lut = 4096
    half_lut = (n_lut - 1) / 2.0
    lut = np.zeros(n_lut, dtype=np.int64)
    for m in range(n_lut):
        qm = m / half_lut - 1.0
        t = 0
        while t < n_theta - 1 and qm <= q_edge[t + 1]:
            t += 1
        lut[m] = t
    for s in range(ns):
        i0 = i_start[s]
        if i0 >= n_r:
            continue
        isp = i_span[s]
        tag = s + 1
        base = tag * kb
        seed = seeds[s]
        for i in range(i0, n_r):  # levels below i0 are never touched
            d_size[i] = 0.0
            d_force[i] = 0.0
            d_grain[i] = 0.0
            d_part[i] = 0.0
            d_sx[i, 0] = 0.0
            d_sx[i, 1] = 0.0
            d_sx[i, 2] = 0.0
            d_sxx[i] = 0.0
        for i in range(i0, n_r + 1):
            head[i] = -1
        npool = 0
        # seed particle (tail of the seed): present at every level
        p0 = src[seed]
        pstamp[p0] = tag
        x0 = pos[p0]
        d_part[n_r - 1] += 1.0
        if is_grain[p0]:
            d_grain[n_r - 1] += 1.0
        for c in range(3):
            d_sx[n_r - 1, c] += x0[c]
            d_sxx[n_r - 1] += x0[c] * x0[c]
        # seed contact midpoint (reference for orientation)
        m0 = np.empty(3)
        for c in range(3):
            upos[seed, c] = x0[c] + branch[seed, c]
            m0[c] = x0[c] + 0.5 * branch[seed, c]
        keyt[seed] = base + n_r
        pool_node[npool] = seed
        pool_next[npool] = head[n_r]
        head[n_r] = npool
        npool += 1
        k = n_r
        while k > i0:
            h = head[k]
            if h < 0:
                k -= 1
                continue
            head[k] = pool_next[h]
            v = pool_node[h]
            if keyt[v] != base + k:
                continue
            keyt[v] = base + kb - 1
            lev = k - 1 if k <= n_r else n_r - 1
            # undirected contact
            cc = v >> 1
            if cstamp[cc] != tag:
                cstamp[cc] = tag
                d_size[lev] += 1.0
                d_force[lev] += force[cc]
                if lev >= isp and v != seed and (v ^ 1) != seed:
                    vx = upos[v, 0] - 0.5 * branch[v, 0] - m0[0]
                    vy = upos[v, 1] - 0.5 * branch[v, 1] - m0[1]
                    if vy < 0.0 or (vy == 0.0 and vx < 0.0):
                        vx = -vx
                        vy = -vy
                    nrm2 = vx * vx + vy * vy
                    if nrm2 > 0.0:
                        # angle in [0, 180) decreases with q = signed cos^2 = vx |vx| / |v|^2;
                        # a lookup table on q gives the bin, corrected against the exact
                        # edges (no trigonometric call, no square root)
                        q = vx * abs(vx) / nrm2
                        t = lut[int((q + 1.0) * half_lut)]
                        while t > 0 and q > q_edge[t]:
                            t -= 1
                        while t < n_theta - 1 and q <= q_edge[t + 1]:
                            t += 1
                        pcl[lev, t] += 1.0
                        if isp >= 1:
                            pcl[isp - 1, t] -= 1.0
            # head particle of v
            p = dst[v]
            if pstamp[p] != tag:
                pstamp[p] = tag
                d_part[lev] += 1.0
                if is_grain[p]:
                    d_grain[lev] += 1.0
                for c in range(3):
                    d_sx[lev, c] += upos[v, c]
                    d_sxx[lev] += upos[v, c] * upos[v, c]
            # relax out-edges
            for e in range(indptr[v], indptr[v + 1]):
                cand = ekey[e]
                if cand > k:
                    cand = k
                if cand <= i0:
                    continue
                u = indices[e]
                if keyt[u] >= base + cand:
                    continue
                keyt[u] = base + cand
                for c in range(3):
                    upos[u, c] = upos[v, c] + branch[u, c]
                pool_node[npool] = u
                pool_next[npool] = head[cand]
                head[cand] = npool
                npool += 1
        # cumulate from the top level down and record
        sz = 0.0
        fs = 0.0
        gr = 0.0
        pa = 0.0
        sx0 = 0.0
        sx1 = 0.0
        sx2 = 0.0
        sxx = 0.0
        for i in range(n_r - 1, i0 - 1, -1):
            sz += d_size[i]
            fs += d_force[i]
            gr += d_grain[i]
            pa += d_part[i]
            sx0 += d_sx[i, 0]
            sx1 += d_sx[i, 1]
            sx2 += d_sx[i, 2]
            sxx += d_sxx[i]
            sizes[s, i] = int(sz)
            if i >= isp:
                acc[0, i] += sz * sz
                acc[1, i] += sz
                acc[2, i] += 1.0
                acc[3, i] += fs / sz
                acc[4, i] += gr
                mx = sx0 / pa
                my = sx1 / pa
                mz = sx2 / pa
                rg2 = sxx / pa - (mx * mx + my * my + mz * mz)
                if rg2 < 0.0:
                    rg2 = 0.0
                acc[5, i] += np.sqrt(rg2)
            else:
                acc[6, i] += fs / sz
                acc[7, i] += gr
                acc[8, i] += 1.0
    return sizes, acc, pcl


@njit(cache=CACHE)
def wall_angles(indptr, indices, ekey, kmin, seeds, src, dst, branch, pos, up):
    """Mean-angle sums of the clusters of wall seeds at one level.

    For each seed (a directed contact leaving a wall particle w), search the
    graph restricted to edges with key >= kmin (G(r) for one r) and sum, over
    the distinct particles p != w of the cluster, the angle in degrees of the
    line w -> p to the plane normal to ``up`` (positive when p is above w).

    Returns (sum_angle (S,), count (S,)). O(V_s + E_s) per seed (BFS).
    """
    nv = len(indptr) - 1
    npart = len(pos)
    ns = len(seeds)
    out_sum = np.zeros(ns)
    out_cnt = np.zeros(ns, dtype=np.int64)
    vstamp = np.zeros(nv, dtype=np.int64)
    pstamp = np.zeros(npart, dtype=np.int64)
    upos = np.zeros((nv, 3))
    queue = np.empty(nv, dtype=np.int64)
    for s in range(ns):
        tag = s + 1
        seed = seeds[s]
        w = src[seed]
        pstamp[w] = tag
        xw = pos[w]
        for c in range(3):
            upos[seed, c] = xw[c] + branch[seed, c]
        vstamp[seed] = tag
        qh = 0
        qt = 0
        queue[qt] = seed
        qt += 1
        while qh < qt:
            v = queue[qh]
            qh += 1
            p = dst[v]
            if pstamp[p] != tag:
                pstamp[p] = tag
                dz = 0.0
                for c in range(3):
                    dz += (upos[v, c] - xw[c]) * up[c]
                h2 = 0.0
                for c in range(3):
                    hc = upos[v, c] - xw[c] - dz * up[c]
                    h2 += hc * hc
                out_sum[s] += np.degrees(np.arctan2(dz, np.sqrt(h2)))
                out_cnt[s] += 1
            for e in range(indptr[v], indptr[v + 1]):
                if ekey[e] < kmin:
                    continue
                u = indices[e]
                if vstamp[u] == tag:
                    continue
                vstamp[u] = tag
                for c in range(3):
                    upos[u, c] = upos[v, c] + branch[u, c]
                queue[qt] = u
                qt += 1
    return out_sum, out_cnt


@njit(cache=CACHE)
def triplet_csr(src, dst, unit, is_wall, n_particles):
    """Triplet edges of the directed contacts as CSR arrays, in compiled passes.

    Parameters
    ----------
    src, dst : (V,) int64 particle rows of the tail i and head j of each
        directed contact (V = 2C, ``d ^ 1`` is the reverse of ``d``, and
        ``unit[d ^ 1] == -unit[d]``).
    unit : (V, 3) float64 unit vectors of the directed contacts.
    is_wall : (N,) bool; a wall particle is never the middle of a triplet.
    n_particles : N.

    Returns
    -------
    indptr : (V + 1,) int64, indices : (E,) int64, weight : (E,) float64
        Edge a -> b for every a = (i->j), b = (j->k), k != i, with j not a
        wall particle and r_ab = n_a . n_b >= 0 (values within 1e-12 of 1
        set to 1). Within a row, targets ascend: the same arrays as the
        numpy reference build :func:`granperc.analysis.graph.triplet_edges_numpy`.

    Notes
    -----
    :func:`tail_groups` sorts the directed contacts by tail particle
    (counting sort, O(N + V)). Then, per middle particle j, every
    in-contact a = reverse of an out-contact of j is paired with the
    out-contacts of j (their unit vectors contiguous in memory), pruning
    r_ab < 0 on the fly: a counting pass sizes the rows, a fill pass writes
    them, so no buffer of all candidate triplets is needed. Time
    O(N + T) for T = sum_j deg(j)^2 candidate triplets, memory O(N + V + E).
    """
    nv = len(src)
    start, out, uo = tail_groups(src, unit, n_particles)
    indptr = np.zeros(nv + 1, dtype=np.int64)
    for j in range(n_particles):
        if is_wall[j]:
            continue
        s0 = start[j]
        s1 = start[j + 1]
        for qa in range(s0, s1):
            ax = -uo[qa, 0]
            ay = -uo[qa, 1]
            az = -uo[qa, 2]
            c = 0
            for q in range(s0, s1):
                if q != qa and ax * uo[q, 0] + ay * uo[q, 1] + az * uo[q, 2] >= 0.0:
                    c += 1
            indptr[(out[qa] ^ 1) + 1] = c
    for a in range(nv):
        indptr[a + 1] += indptr[a]
    ne = indptr[nv]
    ind = np.empty(ne, dtype=np.int64)
    wt = np.empty(ne)
    for j in range(n_particles):
        if is_wall[j]:
            continue
        s0 = start[j]
        s1 = start[j + 1]
        for qa in range(s0, s1):
            ax = -uo[qa, 0]
            ay = -uo[qa, 1]
            az = -uo[qa, 2]
            e = indptr[out[qa] ^ 1]
            for q in range(s0, s1):
                if q == qa:
                    continue
                w = ax * uo[q, 0] + ay * uo[q, 1] + az * uo[q, 2]
                if w >= 0.0:
                    if w > 1.0 - 1e-12:
                        w = 1.0
                    ind[e] = out[q]
                    wt[e] = w
                    e += 1
    return indptr, ind, wt


@njit(cache=CACHE)
def widest_to_target(indptr, indices, weight, is_source, is_target):
    """Best bottleneck value of a path from any source to any target.

    The widest-path search of :func:`widest_from`, stopped at the first
    target finalised (:func:`widest_flood`; values are finalised in
    decreasing order, so that value is the optimum, the value of the
    reference :func:`widest_search`): +inf when a vertex is both source and
    target, -inf when no target is reachable. Cost O((V' + E') log V') for
    the V' vertices and E' edges with a bottleneck above the answer (at
    worst the whole graph).
    """
    return widest_flood(indptr, indices, weight, is_source, is_target, np.empty(len(indptr) - 1))


@njit(cache=CACHE)
def tail_groups(src, unit, n_particles):
    """Directed contacts grouped by tail particle, with their unit vectors.

    Returns ``start`` (N + 1,), ``out`` (V,) and ``uout`` (V, 3):
    ``out[start[p]:start[p + 1]]`` are the directed contacts leaving p in
    ascending order, ``uout[q] = unit[out[q]]`` (contiguous for the triplet
    loops). Counting sort, O(N + V).
    """
    nv = len(src)
    start = np.zeros(n_particles + 1, dtype=np.int64)
    for d in range(nv):
        start[src[d] + 1] += 1
    for p in range(n_particles):
        start[p + 1] += start[p]
    fill = start[:-1].copy()
    out = np.empty(nv, dtype=np.int64)
    for d in range(nv):
        p = src[d]
        out[fill[p]] = d
        fill[p] += 1
    uout = np.empty((nv, 3))
    for q in range(nv):
        b = out[q]
        uout[q, 0] = unit[b, 0]
        uout[q, 1] = unit[b, 1]
        uout[q, 2] = unit[b, 2]
    return start, out, uout


@njit(cache=CACHE)
def directed_contacts(pair, pos, box_size, periodic, dim):
    """Directed-contact arrays of C contacts in one pass.

    ``pair`` (C, 2) particle rows (i, j). Returns ``src, dst`` (2C,) int64
    and ``unit, branch`` (2C, 3): directed contact 2k = i->j, 2k + 1 = j->i,
    branch vector x_j - x_i under the minimum-image convention on periodic
    axes (z set to 0 in 2D), unit = branch / |branch| (reverse = exact
    negation). O(C).
    """
    c = len(pair)
    src = np.empty(2 * c, dtype=np.int64)
    dst = np.empty(2 * c, dtype=np.int64)
    unit = np.empty((2 * c, 3))
    branch = np.empty((2 * c, 3))
    d = np.empty(3)
    for k in range(c):
        i = pair[k, 0]
        j = pair[k, 1]
        for ax in range(3):
            x = pos[j, ax] - pos[i, ax]
            if periodic[ax]:
                x -= box_size[ax] * np.rint(x / box_size[ax])
            d[ax] = x
        if dim == 2:
            d[2] = 0.0
        ln = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        src[2 * k] = i
        dst[2 * k] = j
        src[2 * k + 1] = j
        dst[2 * k + 1] = i
        for ax in range(3):
            branch[2 * k, ax] = d[ax]
            branch[2 * k + 1, ax] = -d[ax]
            u = d[ax] / ln
            unit[2 * k, ax] = u
            unit[2 * k + 1, ax] = -u
    return src, dst, unit, branch


@njit(cache=CACHE)
def slot_layout(src, dst, unit, pos, dim, n_particles):
    """Cache-friendly layout of the directed contacts for on-the-fly triplet searches.

    Particles are ranked along a row-major grid of about N cells over
    their bounding box (counting sort, O(N)); directed contacts are then
    grouped by the rank of their tail particle (counting sort, stable in d)
    into *slots*: slot q holds directed contact ``out[q]`` and
    ``slot_of[out[q]] = q``. In slot space the out-contacts of the head of
    slot q are the contiguous slots ``start[h]:start[h + 1]`` with
    ``h = shead[q]``, so a search touches memory almost sequentially.

    Returns ``rank`` (N,), ``start`` (N + 1,), ``out`` (V,), ``slot_of``
    (V,), ``shead`` (V,) rank of the head particle, ``srev`` (V,) slot of
    the reverse contact, ``uout`` (V, 3) unit vectors by slot, and
    ``n_cand`` = sum over slots of the out-degree of the head (the
    candidate triplets). O(N + V).
    """
    nv = len(src)
    rank = np.empty(n_particles, dtype=np.int64)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for p in range(n_particles):
        for ax in range(dim):
            x = pos[p, ax]
            if x < lo[ax]:
                lo[ax] = x
            if x > hi[ax]:
                hi[ax] = x
    m = int(n_particles ** (1.0 / dim)) + 1
    ncell = m ** dim
    cell = np.empty(n_particles, dtype=np.int64)
    cnt = np.zeros(ncell + 1, dtype=np.int64)
    for p in range(n_particles):
        cid = 0
        mult = 1
        for ax in range(dim):
            span = hi[ax] - lo[ax]
            k = int((pos[p, ax] - lo[ax]) / span * m) if span > 0 else 0
            if k >= m:
                k = m - 1
            if k < 0:
                k = 0
            cid += k * mult
            mult *= m
        cell[p] = cid
        cnt[cid + 1] += 1
    for k in range(ncell):
        cnt[k + 1] += cnt[k]
    for p in range(n_particles):
        rank[p] = cnt[cell[p]]
        cnt[cell[p]] += 1
    start = np.zeros(n_particles + 1, dtype=np.int64)
    for d in range(nv):
        start[rank[src[d]] + 1] += 1
    for p in range(n_particles):
        start[p + 1] += start[p]
    fill = start[:-1].copy()
    out = np.empty(nv, dtype=np.int64)
    slot_of = np.empty(nv, dtype=np.int64)
    for d in range(nv):
        r = rank[src[d]]
        out[fill[r]] = d
        slot_of[d] = fill[r]
        fill[r] += 1
    shead = np.empty(nv, dtype=np.int64)
    srev = np.empty(nv, dtype=np.int64)
    uout = np.empty((nv, 3))
    n_cand = 0
    for q in range(nv):
        d = out[q]
        h = rank[dst[d]]
        shead[q] = h
        srev[q] = slot_of[d ^ 1]
        n_cand += start[h + 1] - start[h]
        uout[q, 0] = unit[d, 0]
        uout[q, 1] = unit[d, 1]
        uout[q, 2] = unit[d, 2]
    return rank, start, out, slot_of, shead, srev, uout, n_cand


@njit(cache=CACHE)
def widest_span_slots(start, out, shead, srev, uout, wall_rank, n_cand, is_source, is_target):
    """Best source-to-target bottleneck on the slot layout, triplet edges on the fly.

    The early-stopped max-heap search of :func:`widest_to_target` (here
    with a 4-ary heap, about 20 % faster than the binary one), run on
    the :func:`slot_layout` of the directed contacts: the out-edges of
    slot q are the slots q' of ``start[h]:start[h + 1]`` (h = ``shead[q]``,
    not a wall particle, ``wall_rank[h]`` False) other than ``srev[q]``
    with weight ``uout[q] . uout[q'] >= 0`` (values within 1e-12 of 1 count
    as 1) -- the same floating-point weights as :func:`triplet_csr`, so the
    result is identical to the search on the stored graph. ``is_source``
    and ``is_target`` are (V,) masks over directed contacts (not slots).

    Cost O((V' + E') log V') for the part searched before the answer, plus
    O(V) set-up; no edge array. Returns +inf when a contact is both source
    and target, -inf when no target is reachable.
    """
    nv = len(out)
    best = np.full(nv, -np.inf)
    done = np.zeros(nv, dtype=np.bool_)
    cap = n_cand + nv + 1
    hv = np.empty(cap)
    hn = np.empty(cap, dtype=np.int64)
    tgt = np.empty(nv, dtype=np.bool_)
    size = 0
    for q in range(nv):
        d = out[q]
        tgt[q] = is_target[d]
        if is_source[d]:
            if is_target[d]:
                return np.inf
            best[q] = np.inf
            size = heap_push(hv, hn, size, np.inf, q, 4)
    while size > 0:
        val, v, size = heap_pop(hv, hn, size, 4)  # 4-ary heap: half the depth of a binary one
        if done[v] or val < best[v]:
            continue
        if tgt[v]:
            return val
        done[v] = True
        h = shead[v]
        if wall_rank[h]:
            continue
        rv = srev[v]
        ax = uout[v, 0]
        ay = uout[v, 1]
        az = uout[v, 2]
        for u in range(start[h], start[h + 1]):
            if u == rv or done[u]:
                continue
            w = ax * uout[u, 0] + ay * uout[u, 1] + az * uout[u, 2]
            if not w >= 0.0:  # also drops NaN (coincident particles), as triplet_csr does
                continue
            if w > 1.0 - 1e-12:
                w = 1.0
            cand = w if w < val else val
            if cand > best[u]:
                best[u] = cand
                size = heap_push(hv, hn, size, cand, u, 4)
    return -np.inf


# --------------------------------------------------------------------------- widest paths, flood + heap
@njit(cache=CACHE)
def widest_flood(indptr, indices, weight, is_source, is_target, best):
    """Multi-source widest-path (max-min) search with threshold floods; stopped at the first target.

    The same values as :func:`widest_search` (the reference), found with
    less queue work: when a vertex is taken at value ``val`` (the largest
    left), every successor reached through an edge of weight >= ``val``
    (or NaN, which :func:`widest_search` treats as no bottleneck) gets
    ``val`` too, which no later value can beat, so it is finalised at once
    from a stack (a flood at level ``val``) instead of going through the
    heap; only edges below ``val`` push (weight, vertex) entries on a 4-ary
    max-heap (:func:`heap_push`, :func:`heap_pop`). A target reached in a
    flood ends the search at ``val``; ``tbest``, the best value a target
    has been reached with through the heap, ends it as soon as the heap's
    largest entry is no larger. Returns the answer (+inf when a vertex is
    both source and target, -inf when no target is reachable) and fills
    ``best`` (V,) (+inf at sources, -inf unreached; complete when there is
    no target). Time O((V' + E') log V') for the V' vertices and E' edges
    searched (with no target, the whole graph), memory O(V + E) (the heap
    can hold one entry per edge).
    """
    nv = len(indptr) - 1
    done = np.zeros(nv, dtype=np.bool_)
    for v in range(nv):
        best[v] = -np.inf
    cap = len(indices) + nv + 1
    hv = np.empty(cap)
    hn = np.empty(cap, dtype=np.int64)
    stack = np.empty(nv + 1, dtype=np.int64)
    size = 0
    for v in range(nv):
        if is_source[v]:
            if is_target[v]:
                return np.inf
            best[v] = np.inf
            size = heap_push(hv, hn, size, np.inf, v, 4)
    tbest = -np.inf
    while size > 0:
        val, v0, size = heap_pop(hv, hn, size, 4)
        if val <= tbest:
            return tbest
        if done[v0] or val < best[v0]:
            continue
        ns = 1
        stack[0] = v0
        while ns > 0:
            ns -= 1
            v = stack[ns]
            if done[v]:
                continue
            if is_target[v]:
                return val
            done[v] = True
            for e in range(indptr[v], indptr[v + 1]):
                u = indices[e]
                if done[u]:
                    continue
                w = weight[e]
                if w < val:
                    if w > best[u]:
                        best[u] = w
                        if is_target[u] and w > tbest:
                            tbest = w
                        size = heap_push(hv, hn, size, w, u, 4)
                elif val > best[u]:
                    best[u] = val
                    stack[ns] = u
                    ns += 1
    return tbest


# --------------------------------------------------------------------------- RGG pairs
@njit(cache=CACHE)
def _cell_pair_block(a0, a1, b0, b1, same, ps, xs, ys, R, tiny, pairs, cpoint, k, first_tiny):
    """Pairs between the points a0:a1 and b0:b1 of the cell-sorted arrays (i < j, d < R); see
    :func:`rgg_cell_pairs`. Branch-free: every candidate is written at the next slot, which only a
    pair closer than R keeps (writes past the capacity go to its last row)."""
    last = len(pairs) - 1
    for a in range(a0, a1):
        ia = ps[a]
        xa = xs[a]
        ya = ys[a]
        bs = a + 1 if same else b0
        for b in range(bs, b1):
            ib = ps[b]
            lt = ia < ib
            sg = 1.0 if lt else -1.0
            # x_j - x_i and y_j - y_i for i = min, j = max (a - b = -(b - a) exactly)
            dx = (xs[b] - xa) * sg
            dy = (ys[b] - ya) * sg
            xi = xa if lt else xs[b]
            yi = ya if lt else ys[b]
            d = np.sqrt(dx * dx + dy * dy)
            w = k if k < last else last
            pairs[w, 0] = ia if lt else ib
            pairs[w, 1] = ib if lt else ia
            cpoint[w, 0] = xi + 0.5 * dx
            cpoint[w, 1] = yi + 0.5 * dy
            cpoint[w, 2] = 0.0
            if d < R:
                if d <= tiny and first_tiny < 0:
                    first_tiny = k
                k += 1
    return k, first_tiny


@njit(cache=CACHE)
def _rgg_cell(x, y, cw, m):
    """Row-major cell of the point (x, y) on the m x m grid of side cw (clamped to the grid)."""
    kx = min(max(int(x / cw), 0), m - 1)
    ky = min(max(int(y / cw), 0), m - 1)
    return ky * m + kx


@njit(cache=CACHE)
def rgg_cell_pairs(xy, R, side, tiny, pairs, cpoint):
    """Pairs of points closer than ``R`` in the square [0, side)^2, by a cell list.

    Parameters
    ----------
    xy : (N, 2) float64 points. R : connection distance. side : side of the square.
    tiny : distance at or below which a linked pair counts as coincident.
    pairs : (cap, 2) int64, cpoint : (cap, 3) float64, filled with the first ``cap`` pairs.

    Returns
    -------
    (M, first_tiny) : the number of pairs (the first M rows are valid when
    M < cap; otherwise call again with cap > M: every candidate is written
    at row min(M, cap - 1) before the d < R test decides whether to keep
    it), and the index of the first pair with d <= tiny (-1 if none).

    Notes
    -----
    Cells of side ``side / m >= R (1 + 1e-9)`` (m per axis; the margin keeps
    every pair closer than R, after rounding, in neighbouring cells); points
    are counting-sorted by cell (stable, so ids ascend within a cell), then
    each cell is paired with itself and its half stencil (+1, 0), (-1, +1),
    (0, +1), (+1, +1), cells in row-major order. Each pair is (i, j), i < j,
    with d = sqrt(dx^2 + dy^2), dx = x_j - x_i, dy = y_j - y_i, kept when
    d < R (the operations of :func:`granperc.generators.rgg._pairs_closer_than`, hence
    the same pairs and bits), and the contact point (x_i + dx/2, y_i + dy/2, 0).
    Time O(N + M) (about 8.6 candidates per point at the RGG's mean degree
    6), memory O(N + cap).
    """
    n = len(xy)
    m = int(side / (R * (1.0 + 1e-9)))
    if m < 1:
        m = 1
    cw = side / m
    cnt = np.zeros(m * m + 2, dtype=np.int64)
    for p in range(n):
        cnt[_rgg_cell(xy[p, 0], xy[p, 1], cw, m) + 2] += 1
    for c in range(1, m * m + 1):
        cnt[c + 1] += cnt[c]
    # counting sort (stable): cnt[c + 1] is the next free position of cell c, and ends as its end
    ps = np.empty(n, dtype=np.int32)
    xs = np.empty(n)
    ys = np.empty(n)
    for p in range(n):
        c = _rgg_cell(xy[p, 0], xy[p, 1], cw, m)
        q = cnt[c + 1]
        cnt[c + 1] += 1
        ps[q] = p
        xs[q] = xy[p, 0]
        ys[q] = xy[p, 1]
    cnt[m * m + 1] = cnt[m * m]
    k = 0
    first_tiny = -1
    for cy in range(m):
        for cx in range(m):
            c = cy * m + cx
            a0 = cnt[c]
            a1 = cnt[c + 1]
            if a0 == a1:
                continue
            k, first_tiny = _cell_pair_block(a0, a1, a0, a1, True, ps, xs, ys, R, tiny, pairs, cpoint, k,
                                             first_tiny)
            if cx + 1 < m:
                k, first_tiny = _cell_pair_block(a0, a1, cnt[c + 1], cnt[c + 2], False, ps, xs, ys, R, tiny,
                                                 pairs, cpoint, k, first_tiny)
            if cy + 1 < m:
                c2 = c + m
                lo = c2 - 1 if cx > 0 else c2
                hi = c2 + 2 if cx + 1 < m else c2 + 1
                k, first_tiny = _cell_pair_block(a0, a1, cnt[lo], cnt[hi], False, ps, xs, ys, R, tiny,
                                                 pairs, cpoint, k, first_tiny)
    return k, first_tiny


# --------------------------------------------------------------------------- r_span on a state
@njit(cache=CACHE)
def _grid_cell(pos, p, lo, hi, m, dim):
    """Row-major cell of particle p on the m^dim grid over the bounding box [lo, hi] (clamped)."""
    cid = 0
    mult = 1
    for ax in range(dim):
        span = hi[ax] - lo[ax]
        k = int((pos[p, ax] - lo[ax]) / span * m) if span > 0 else 0
        if k >= m:
            k = m - 1
        if k < 0:
            k = 0
        cid += k * mult
        mult *= m
    return cid


@njit(cache=CACHE)
def span_layout(pair, pos, box_size, periodic, dim, pbits, is_wall):
    """The directed contacts of a state in the slot layout of :func:`span_search`, in one pass.

    Parameters
    ----------
    pair : (C, 2) int64 particle rows (i, j) of the kept contacts.
    pos : (N, 3); box_size : (3,); periodic : (3,) bool; dim : 2 or 3.
    pbits : (N,) uint8 boundary bits of the particles (bit ``2 axis + (side > 0)``:
        :func:`granperc.analysis.graph.boundary_bits`).
    is_wall : (N,) bool; a wall particle ends paths.

    Returns
    -------
    start : (N + 1,) int64; head : (2C,) int32; uxy : (2C, dim) float64;
    bits : (2C,) uint8; any_bits : int
        Particles are ranked along a row-major grid of about N cells over
        their bounding box (counting sort, as :func:`slot_layout`), and the
        directed contacts leaving the particle of rank h are the slots
        ``start[h]:start[h + 1]`` (contact k in state order gives i->j and
        j->i in the slots of ranks of i and j). Slot q holds the rank
        ``head[q]`` of its head particle, its unit vector ``uxy[q]`` (the
        operations of :func:`directed_contacts`: minimum image, z = 0 in
        2D, the reverse exactly negated), and ``bits[q]``: the boundary bits
        of its two particles (bits 0-5), bit 6 when its head is a wall
        particle (no successors), bit 7 for the direction i->j of the stored
        pair (whose z component is +0.0 in 2D, -0.0 for j->i; only the sign
        of a zero triplet weight depends on it). ``any_bits`` is the OR of
        all bits 0-5 (which boundaries some contact touches).

    Notes
    -----
    No triplet edge and no reverse index is stored: the successors of slot
    q are the slots of rank ``head[q]``, and the reverse of q among them has
    weight -1 (< 0: dropped like every negative triplet). Time O(N + C),
    memory 21 bytes per directed contact in 2D (29 in 3D) plus O(N).
    """
    n = len(pos)
    c = len(pair)
    nv = 2 * c
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for p in range(n):
        for ax in range(dim):
            x = pos[p, ax]
            if x < lo[ax]:
                lo[ax] = x
            if x > hi[ax]:
                hi[ax] = x
    m = int(n ** (1.0 / dim)) + 1
    ncell = m ** dim
    cnt = np.zeros(ncell + 1, dtype=np.int64)
    for p in range(n):
        cnt[_grid_cell(pos, p, lo, hi, m, dim) + 1] += 1
    for k in range(ncell):
        cnt[k + 1] += cnt[k]
    rank = np.empty(n, dtype=np.int32)
    for p in range(n):
        cid = _grid_cell(pos, p, lo, hi, m, dim)
        rank[p] = cnt[cid]
        cnt[cid] += 1
    # fill[h] = start[h + 1] while filling: the next free slot of rank h; the counts are shifted by one
    fill = np.zeros(n + 1, dtype=np.int64)
    for k in range(c):
        fill[rank[pair[k, 0]] + 1] += 1
        fill[rank[pair[k, 1]] + 1] += 1
    for p in range(n):
        fill[p + 1] += fill[p]
    head = np.empty(nv, dtype=np.int32)
    uxy = np.empty((nv, dim))
    bits = np.empty(nv, dtype=np.uint8)
    wall_r = np.zeros(n, dtype=np.bool_)
    for p in range(n):
        if is_wall[p]:
            wall_r[rank[p]] = True
    d = np.empty(3)
    any_bits = 0
    for k in range(c):
        i = pair[k, 0]
        j = pair[k, 1]
        for ax in range(3):
            x = pos[j, ax] - pos[i, ax]
            if periodic[ax]:
                x -= box_size[ax] * np.rint(x / box_size[ax])
            d[ax] = x
        if dim == 2:
            d[2] = 0.0
        ln = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        ri = rank[i]
        rj = rank[j]
        qi = fill[ri]
        fill[ri] += 1
        qj = fill[rj]
        fill[rj] += 1
        head[qi] = rj
        head[qj] = ri
        for ax in range(dim):
            u = d[ax] / ln
            uxy[qi, ax] = u
            uxy[qj, ax] = -u
        b = np.int64(pbits[i] | pbits[j])
        any_bits |= b
        bits[qi] = b | 128 | (64 if wall_r[rj] else 0)
        bits[qj] = b | (64 if wall_r[ri] else 0)
    # fill[h] is now the end of rank h's slots: shift by one to get the starts
    for h in range(n, 0, -1):
        fill[h] = fill[h - 1]
    fill[0] = 0
    return fill, head, uxy, bits, any_bits


@njit(cache=CACHE)
def span_search(start, head, uxy, bits, lo_bit, hi_bit, best):
    """Best bottleneck of a path from the ``lo_bit`` boundary to the ``hi_bit`` one, on :func:`span_layout`.

    The flood search of :func:`widest_flood` with the triplet edges expanded
    on the fly: the successors of slot v are the slots u of rank
    ``head[v]`` (none when bit 6 says the head is a wall particle), with
    weight ``w = uxy[v] . uxy[u]`` summed as ``(x x' + y y') + z z'`` (in 2D
    the z term is the signed zero of bit 7, added only when the sum is
    zero), kept when ``w >= 0`` (NaN and the reverse, w = -1, dropped) and
    set to 1 within 1e-12 of 1: the floating-point weights of
    :func:`triplet_csr`, so the result is identical to the search on the
    stored graph. Finished vertices are marked by ``best = 2`` (above every
    weight), so no separate flag array is read. ``best`` (2C,) is a work
    array. Returns +inf when a contact touches both boundaries, -inf when no
    path joins them. Time O((V' + E') log V') for the part searched before
    the answer (all of it only when the answer is the last value reached),
    plus O(V) set-up.
    """
    nv = len(head)
    dim = uxy.shape[1]
    done_v = 2.0
    cap = 1
    for h in range(len(start) - 1):
        dg = start[h + 1] - start[h]
        cap += dg * dg
    hv = np.empty(cap + nv)
    hn = np.empty(cap + nv, dtype=np.int32)
    stack = np.empty(nv + 1, dtype=np.int32)
    size = 0
    lob = np.uint8(lo_bit)
    hib = np.uint8(hi_bit)
    for q in range(nv):
        best[q] = -np.inf
    for q in range(nv):
        bq = bits[q]
        if bq & lob:
            if bq & hib:
                return np.inf
            best[q] = np.inf
            size = heap_push(hv, hn, size, np.inf, q, 4)
    tbest = -np.inf
    while size > 0:
        val, v0, size = heap_pop(hv, hn, size, 4)
        if val <= tbest:
            return tbest
        if val < best[v0] or best[v0] == done_v:
            continue
        ns = 1
        stack[0] = v0
        while ns > 0:
            ns -= 1
            v = stack[ns]
            bv = bits[v]
            if bv & hib:
                return val
            best[v] = done_v
            if bv & 64:
                continue
            h = head[v]
            ax = uxy[v, 0]
            ay = uxy[v, 1]
            az = uxy[v, 2] if dim == 3 else 0.0
            fwd = (bv & 128) != 0
            for u in range(start[h], start[h + 1]):
                bu = best[u]
                if bu == done_v:
                    continue
                w = ax * uxy[u, 0] + ay * uxy[u, 1]
                if dim == 3:
                    w = w + az * uxy[u, 2]
                elif w == 0.0:
                    # the z term of the 3-component dot product: +0.0 or -0.0
                    zz = 0.0 if fwd == ((bits[u] & 128) != 0) else -0.0
                    w = w + zz
                if not w >= 0.0:
                    continue
                if w > 1.0 - 1e-12:
                    w = 1.0
                if w < val:
                    if w > bu:
                        best[u] = w
                        if bits[u] & hib and w > tbest:
                            tbest = w
                        size = heap_push(hv, hn, size, w, u, 4)
                elif val > bu:
                    best[u] = val
                    stack[ns] = u
                    ns += 1
    return tbest


# --------------------------------------------------------------------------- cluster searches
@njit(cache=CACHE)
def _orientation_lut(n_theta):
    """(q_edge, lut, half_lut): the exact bin edges on q = signed cos^2 and a 4096-entry first guess."""
    cos_edge = np.cos(np.arange(n_theta) * (np.pi / n_theta))  # cos of the lower bin edges
    q_edge = cos_edge * np.abs(cos_edge)
    n_lut = 4096
    half_lut = (n_lut - 1) / 2.0
    lut = np.zeros(n_lut, dtype=np.int16)
    for m in range(n_lut):
        qm = m / half_lut - 1.0
        t = 0
        while t < n_theta - 1 and qm <= q_edge[t + 1]:
            t += 1
        lut[m] = t
    return q_edge, lut, half_lut


@njit(cache=CACHE, nogil=True)
def seed_clusters(indptr, edge, n_r, seeds, i_start, i_span,
                  src, dst, branch, pos, is_grain, force, n_theta, use_z):
    """Clusters of every seed at every grid level, with their statistics (one search per seed).

    The search, its order and every floating-point operation of
    :func:`seed_clusters_reference`, hence bit for bit its results, with
    less work around it: edges packed as ``edge[e] = (target << 16) | key``
    (one load), 32-bit work arrays, the statistics of the level being
    searched kept in registers and folded into the cumulative sums when its
    bucket empties (the levels leave the bucket queue from the top down, in
    the order of the reference's final loop, and adding 0.0 changes no sum),
    the derived values (mean force, R_g) computed only where a level holds
    something, the orientation counts as integers with one subtraction per
    seed instead of one per contact, and no position work at the spanning
    levels (below ``i_span``, where only size, force and grains are used).

    Parameters
    ----------
    indptr : (V + 1,) CSR row pointers; edge : (E,) int64 packed targets and keys (key < 65536).
    n_r, seeds, i_start, i_span, src, dst, branch, pos, is_grain, force, n_theta :
        as :func:`seed_clusters_reference`.
    use_z : bool; False when every position and branch vector has z = 0
        (the z terms then add exact zeros and are skipped).

    Returns
    -------
    sizes, acc, pcl : as :func:`seed_clusters_reference`.

    Complexity O(sum over seeds of (V_s + E_s) + S n_r) time for the V_s
    contacts and E_s edges each seed reaches, O(V + E + N) memory.
    """
    nv = len(indptr) - 1
    nc = nv // 2
    npart = len(pos)
    ns = len(seeds)
    sizes = np.full((ns, n_r), -1, dtype=np.int32)
    acc = np.zeros((9, n_r))
    pcnt = np.zeros((n_r, n_theta), dtype=np.int64)
    ptot = np.zeros(n_theta, dtype=np.int64)
    kb = n_r + 2
    keyt = np.zeros(nv, dtype=np.int64)
    cstamp = np.zeros(nc, dtype=np.int32)
    pstamp = np.zeros(npart, dtype=np.int32)
    upos = np.empty((nv, 3))
    pool = np.empty((len(edge) + 2, 2), dtype=np.int32)   # (node, next) of the bucket lists
    head = np.full(n_r + 1, -1, dtype=np.int32)
    q_edge, lut, half_lut = _orientation_lut(n_theta)
    for s in range(ns):
        i0 = i_start[s]
        if i0 >= n_r:
            continue
        isp = i_span[s]
        tag = s + 1
        base = tag * kb
        done_key = base + kb - 1
        seed = seeds[s]
        p0 = src[seed]
        pstamp[p0] = tag
        # sums of the level being searched (c_*), cumulative sums of the levels above (sz, ...);
        # the seed particle counts at the top level, in the reference's order of additions
        c_size = 0.0
        c_force = 0.0
        c_grain = 1.0 if is_grain[p0] else 0.0
        c_part = 1.0
        c_sx0 = 0.0 + pos[p0, 0]
        c_sxx = 0.0 + pos[p0, 0] * pos[p0, 0]
        c_sx1 = 0.0 + pos[p0, 1]
        c_sxx += pos[p0, 1] * pos[p0, 1]
        c_sx2 = 0.0 + pos[p0, 2]
        c_sxx += pos[p0, 2] * pos[p0, 2]
        sz = 0.0
        fs = 0.0
        gr = 0.0
        pa = 0.0
        sx0 = 0.0
        sx1 = 0.0
        sx2 = 0.0
        sxx = 0.0
        mf = 0.0
        rg = 0.0
        any_lev = True
        for c in range(3):
            upos[seed, c] = pos[p0, c] + branch[seed, c]
        m0x = pos[p0, 0] + 0.5 * branch[seed, 0]
        m0y = pos[p0, 1] + 0.5 * branch[seed, 1]
        keyt[seed] = base + n_r
        pool[0, 0] = seed
        pool[0, 1] = -1
        head[n_r] = 0
        npool = 1
        k = n_r
        lev = n_r - 1
        full = lev >= isp
        for t in range(n_theta):
            ptot[t] = 0
        while True:
            h = head[k]
            if h < 0:
                # bucket k is empty: level lev = k - 1 is complete
                if any_lev:
                    sz += c_size
                    fs += c_force
                    gr += c_grain
                    mf = fs / sz
                    if full:
                        pa += c_part
                        sx0 += c_sx0
                        sx1 += c_sx1
                        sx2 += c_sx2
                        sxx += c_sxx
                        mx = sx0 / pa
                        my = sx1 / pa
                        mz = sx2 / pa
                        rg2 = sxx / pa - (mx * mx + my * my + mz * mz)
                        if rg2 < 0.0:
                            rg2 = 0.0
                        rg = np.sqrt(rg2)
                    c_size = 0.0
                    c_force = 0.0
                    c_grain = 0.0
                    c_part = 0.0
                    c_sx0 = 0.0
                    c_sx1 = 0.0
                    c_sx2 = 0.0
                    c_sxx = 0.0
                    any_lev = False
                sizes[s, lev] = np.int32(sz)
                if full:
                    acc[0, lev] += sz * sz
                    acc[1, lev] += sz
                    acc[2, lev] += 1.0
                    acc[3, lev] += mf
                    acc[4, lev] += gr
                    acc[5, lev] += rg
                else:
                    acc[6, lev] += mf
                    acc[7, lev] += gr
                    acc[8, lev] += 1.0
                k -= 1
                lev -= 1
                if lev < i0:
                    break
                full = lev >= isp
                continue
            head[k] = pool[h, 1]
            v = pool[h, 0]
            if keyt[v] != base + k:
                continue
            keyt[v] = done_key
            any_lev = True
            cc = v >> 1
            if cstamp[cc] != tag:
                cstamp[cc] = tag
                c_size += 1.0
                c_force += force[cc]
                if full and v != seed and (v ^ 1) != seed:
                    vx = upos[v, 0] - 0.5 * branch[v, 0] - m0x
                    vy = upos[v, 1] - 0.5 * branch[v, 1] - m0y
                    flip = (vy < 0.0) | ((vy == 0.0) & (vx < 0.0))
                    vx = -vx if flip else vx     # only vx and vy^2 are used below
                    nrm2 = vx * vx + vy * vy
                    if nrm2 > 0.0:
                        # angle in [0, 180) decreases with q = signed cos^2 = vx |vx| / |v|^2;
                        # the lookup table on q gives the bin, corrected against the exact edges
                        q = vx * abs(vx) / nrm2
                        t = np.int64(lut[int((q + 1.0) * half_lut)])
                        while t > 0 and q > q_edge[t]:
                            t -= 1
                        while t < n_theta - 1 and q <= q_edge[t + 1]:
                            t += 1
                        pcnt[lev, t] += 1
                        ptot[t] += 1
            p = dst[v]
            if pstamp[p] != tag:
                pstamp[p] = tag
                if is_grain[p]:
                    c_grain += 1.0
                if full:
                    c_part += 1.0
                    x = upos[v, 0]
                    y = upos[v, 1]
                    c_sx0 += x
                    c_sxx += x * x
                    c_sx1 += y
                    c_sxx += y * y
                    if use_z:
                        z = upos[v, 2]
                        c_sx2 += z
                        c_sxx += z * z
            for e in range(indptr[v], indptr[v + 1]):
                pe = edge[e]
                cand = pe & 0xFFFF
                if cand > k:
                    cand = k
                if cand <= i0:
                    continue
                u = pe >> 16
                if keyt[u] >= base + cand:
                    continue
                keyt[u] = base + cand
                if cand > isp:  # u's position is used only at the non-spanning levels
                    upos[u, 0] = upos[v, 0] + branch[u, 0]
                    upos[u, 1] = upos[v, 1] + branch[u, 1]
                    if use_z:
                        upos[u, 2] = upos[v, 2] + branch[u, 2]
                pool[npool, 0] = u
                pool[npool, 1] = head[cand]
                head[cand] = npool
                npool += 1
        if isp >= 1:
            for t in range(n_theta):
                pcnt[isp - 1, t] -= ptot[t]
    pcl = np.empty((n_r, n_theta))
    for i in range(n_r):
        for t in range(n_theta):
            pcl[i, t] = pcnt[i, t]
    return sizes, acc, pcl


@njit(cache=CACHE, nogil=True)
def block_clusters(indptr, edge, n_r, seeds, i_start, i_span,
                   src, dst, mid, m0s, pos, is_grain, force, n_theta, use_z, wrap, pbox, pax, hub=-1):
    """Clusters of every seed at every grid level, 64 seeds at a time (bit-parallel reachability).

    The same quantities as :func:`seed_clusters`, for seeds taken in blocks
    of 64 (the order given). Each directed contact v holds the bit set
    R[v] of the block's seeds whose cluster contains it; the levels are
    visited from the top (r = 1) down, and at level i the bits spread along
    the edges present there (key > i) with a worklist: a vertex is queued
    with the bits it gained (``PD``), and an edge carries exactly the bits
    its target lacks. An edge of key <= i at the time its source is first
    reached is put on the activation list of level key - 1, where it carries
    all the bits its source has then. Seed a takes part at levels >= its
    ``i_start`` (its bit is masked out below). A bit set at v at level i
    means that v is in that seed's cluster from level i down, i.e. its
    bottleneck key is i + 1, exactly what :func:`seed_clusters` finds; the
    first bit of a contact (either direction) and of a particle give the
    per-seed, per-level counts. Nearby seeds share most of their clusters,
    so one edge visit serves many seeds.

    Differences from :func:`seed_clusters`, whose integer results (sizes,
    S_num, S_den, the counts of non-spanning clusters and grains, P_cl) it
    reproduces: positions are the stored ones, shifted by whole periods
    along periodic axes (``wrap``: the period crossed by each directed
    contact, accumulated per seed; not the sum of branch vectors along the
    search path), and the float sums (forces, positions) are added in
    another order, so Fbar and R_g agree to rounding (exactly when all
    forces are 1, as in an RGG, for Fbar), P_cl where no direction lies
    within rounding of a bin edge, and a cluster that wraps all the way
    round a periodic axis may keep another image (R_g, P_cl).

    Parameters
    ----------
    indptr, edge, n_r, seeds, i_start, i_span, src, dst, pos, is_grain, force, n_theta, use_z :
        as :func:`seed_clusters`.
    mid : (V, 2) float64 x, y of each directed contact's midpoint as seen from its head,
        ``pos[dst] - branch / 2`` (the orientation's operations of :func:`seed_clusters`).
    m0s : (S, 2) float64 x, y of each seed's midpoint from its tail, ``pos[src] + branch / 2``.
    hub : int
        A directed contact whose cluster the seeds' clusters contain once they reach it, or -1. With a
        hub, lanes 0 and 1 of every block search from ``hub`` and from its reverse (not recorded; 62
        seeds per block), before the other lanes at each level: a seed whose bit reaches a contact u
        whose reverse holds lane 1's bit (u reaches the hub: reversal symmetry) has, from that level
        down, the hub's cluster inside its own; where that level is a spanning one for the seed (only
        sizes, forces and grains counted), its bit no longer enters the hub's cluster, and its counts
        are the hub's plus those of its own contacts (particles) outside it. For the spanning sample,
        whose clusters join one giant cluster at different levels, this avoids spreading each seed's
        bit through the whole network. Exact: the counts are integers (and force sums, to rounding).
    wrap : (V, P) int16 periods crossed by each directed contact along the P periodic axes
        (x_tail + branch = x_head + wrap box, so a seed's unwrapped head position is the stored one
        plus the box times the wraps summed along its path); pbox : (P,) their lengths; pax : (P,)
        their indices.

    Complexity O(sum over blocks of (V_b + E_b) d_b + sum over seeds of V_s) for the V_b
    directed contacts and E_b edges of the union of a block's clusters, each
    revisited d_b times (once per level and group of bits that reach it
    together), plus O(64 n_r) per block; memory O(V + E + N + 64 V P).
    """
    nv = len(indptr) - 1
    nc = nv // 2
    npart = len(pos)
    ns = len(seeds)
    npa = len(pax)
    per = npa > 0
    W = 64
    zero = np.uint64(0)
    one = np.uint64(1)
    sizes = np.full((ns, n_r), -1, dtype=np.int32)
    acc = np.zeros((9, n_r))
    pcnt = np.zeros((n_r, n_theta), dtype=np.int64)
    RP = np.zeros((nv, 2), dtype=np.uint64)   # per directed contact: bits held (R), bits to pass on (PD)
    C = np.zeros(nc, dtype=np.uint64)
    P = np.zeros(npart, dtype=np.uint64)
    sh = np.zeros((nv if per else 1, W, npa), dtype=np.int16)
    stack = np.empty(nv + 1, dtype=np.int32)
    tv = np.empty(nv + 1, dtype=np.int32)
    tc = np.empty(nc + 1, dtype=np.int32)
    tp = np.empty(npart + 1, dtype=np.int32)
    ne = len(edge)
    al_v = np.empty(ne + 1, dtype=np.int32)
    al_e = np.empty(ne + 1, dtype=np.int32)
    al_next = np.empty(ne + 1, dtype=np.int32)
    al_head = np.full(n_r, -1, dtype=np.int32)
    d_size = np.zeros((W, n_r))
    d_force = np.zeros((W, n_r))
    d_grain = np.zeros((W, n_r))
    d_part = np.zeros((W, n_r))
    d_sx = np.zeros((W, n_r, 3))
    d_sxx = np.zeros((W, n_r))
    d_bsize = np.zeros((W, n_r))    # with a hub: the seed's own contacts (particles) inside the hub's cluster
    d_bforce = np.zeros((W, n_r))
    d_bgrain = np.zeros((W, n_r))
    ptot = np.zeros((W, n_theta), dtype=np.int64)
    m0 = np.zeros((W, 2))
    isp_b = np.zeros(W, dtype=np.int64)
    seedc = np.zeros(W, dtype=np.int64)
    lane_seed = np.zeros(W, dtype=np.int64)
    lane_out = np.zeros(W, dtype=np.int64)
    lane_i0 = np.zeros(W, dtype=np.int64)
    dom = np.full(W, -1, dtype=np.int64)   # level from which a lane holds the hub's cluster (-1: none)
    act = np.zeros(n_r, dtype=np.uint64)
    lightm = np.zeros(n_r, dtype=np.uint64)
    hcum = np.zeros((3, n_r))
    hubon = hub >= 0
    hubbit = one if hubon else zero
    helpbit = (one << np.uint64(1)) if hubon else zero
    first = 2 if hubon else 0
    per_block = W - first
    xs = np.zeros(3)
    q_edge, lut, half_lut = _orientation_lut(n_theta)
    top = n_r - 1
    for b0 in range(0, ns, per_block):
        nb = first + min(per_block, ns - b0)
        mn = n_r
        for i in range(n_r):
            act[i] = zero
            lightm[i] = zero
            al_head[i] = -1
        for a in range(nb):
            if a < first:  # the hub and its reverse: every level, counts only
                lane_seed[a] = hub if a == 0 else hub ^ 1
                lane_out[a] = -1
                lane_i0[a] = 0
                isp_b[a] = n_r + 1
            else:
                lane_seed[a] = seeds[b0 + a - first]
                lane_out[a] = b0 + a - first
                lane_i0[a] = i_start[b0 + a - first]
                isp_b[a] = i_span[b0 + a - first]
            dom[a] = -1
            seedc[a] = lane_seed[a] >> 1
            i0 = lane_i0[a]
            if i0 < mn:
                mn = i0
            bit = one << np.uint64(a)
            for i in range(i0, n_r):
                act[i] |= bit
                if i < isp_b[a]:
                    lightm[i] |= bit
        if mn >= n_r or nb == first:
            continue
        ntv = 0
        ntc = 0
        ntp = 0
        nal = 0
        nst = 0
        domm = zero
        # the seeds: the tail particle (top level), then the seed contact as a vertex gaining its bit
        for a in range(nb):
            if lane_i0[a] >= n_r or a == 1 and hubon:
                continue
            s = lane_seed[a]
            p0 = src[s]
            bit = one << np.uint64(a)
            if P[p0] == zero:
                tp[ntp] = p0
                ntp += 1
            if a >= first and P[p0] & hubbit and is_grain[p0]:
                d_bgrain[a, top] += 1.0
            P[p0] |= bit
            d_part[a, top] += 1.0
            if is_grain[p0]:
                d_grain[a, top] += 1.0
            for c in range(3):
                d_sx[a, top, c] += pos[p0, c]
                d_sxx[a, top] += pos[p0, c] * pos[p0, c]
            if a >= first:
                m0[a, 0] = m0s[lane_out[a], 0]
                m0[a, 1] = m0s[lane_out[a], 1]
            if per:
                for j in range(npa):
                    sh[s, a, j] = wrap[s, j]
        for i in range(top, mn - 1, -1):
            for ps in range(2 if hubon else 1):
                # with a hub, its two lanes first: the others then see this level's hub clusters whole
                pm = (hubbit | helpbit) if hubon and ps == 0 else ~(hubbit | helpbit)
                am = act[i] & pm
                if am == zero:
                    continue
                qa = al_head[i]
                sq = 0
                while True:
                    # next source of bits: a seed (top level), a queued vertex, an activated edge
                    if i == top and sq < nb:
                        a = sq
                        sq += 1
                        if lane_i0[a] >= n_r or ((one << np.uint64(a)) & pm) == zero:
                            continue
                        v = -1
                        x = one << np.uint64(a)
                        e0 = 0
                        e1 = 1
                        mode = 2
                    elif nst > 0:
                        nst -= 1
                        v = stack[nst]
                        x = RP[v, 1]
                        RP[v, 1] = zero
                        e0 = indptr[v]
                        e1 = indptr[v + 1]
                        mode = 0
                    elif qa >= 0:
                        v = al_v[qa]
                        x = RP[v, 0] & am
                        e0 = al_e[qa]
                        e1 = e0 + 1
                        qa = al_next[qa]
                        mode = 1
                        if x == zero:
                            continue
                    else:
                        break
                    for e in range(e0, e1):
                        if mode == 0:
                            pe = edge[e]
                            if (pe & 0xFFFF) <= i:
                                continue
                            u = pe >> 16
                        elif mode == 1:
                            u = edge[e] >> 16
                        else:
                            u = lane_seed[a]
                        ru = RP[u, 0]
                        y = x & ~ru
                        if y == zero:
                            continue
                        if hubon and ps == 1:
                            if RP[u ^ 1, 0] & helpbit:
                                # u reaches the hub: so do these seeds, from this level down
                                nd = y & lightm[i] & ~domm
                                if nd != zero:
                                    domm |= nd
                                    while nd != zero:
                                        a2 = trailing_zeros(nd)
                                        nd &= nd - one
                                        dom[a2] = i
                            if ru & hubbit:
                                y &= ~domm   # inside the hub's cluster: counted through the hub
                                if y == zero:
                                    continue
                        if ru == zero:
                            # first reached in this block: remember it, and the edges that join later
                            tv[ntv] = u
                            ntv += 1
                            for e2 in range(indptr[u], indptr[u + 1]):
                                k2 = edge[e2] & 0xFFFF
                                if k2 <= i and k2 - 1 >= mn:
                                    al_v[nal] = u
                                    al_e[nal] = e2
                                    al_next[nal] = al_head[k2 - 1]
                                    al_head[k2 - 1] = nal
                                    nal += 1
                        RP[u, 0] = ru | y
                        pu = RP[u, 1]
                        if pu == zero:
                            stack[nst] = u
                            nst += 1
                        RP[u, 1] = pu | y
                        if per and mode != 2:
                            yy = y
                            while yy != zero:
                                a2 = trailing_zeros(yy)
                                yy &= yy - one
                                for j in range(npa):
                                    sh[u, a2, j] = sh[v, a2, j] + wrap[u, j]
                        cc = u >> 1
                        p = dst[u]
                        ncb = y & ~C[cc] & ~helpbit
                        if ncb != zero:
                            cb = C[cc]
                            if cb == zero:
                                tc[ntc] = cc
                                ntc += 1
                            C[cc] = cb | ncb
                            f = force[cc]
                            if hubon:
                                # contacts counted both as a seed's own and as the hub's
                                bb = (cb & ~hubbit) if ncb & hubbit else ((ncb & ~hubbit) if cb & hubbit else zero)
                                while bb != zero:
                                    a2 = trailing_zeros(bb)
                                    bb &= bb - one
                                    d_bsize[a2, i] += 1.0
                                    d_bforce[a2, i] += f
                            hx = mid[u, 0]
                            hy = mid[u, 1]
                            while ncb != zero:
                                a2 = trailing_zeros(ncb)
                                ncb &= ncb - one
                                d_size[a2, i] += 1.0
                                d_force[a2, i] += f
                                if i >= isp_b[a2] and cc != seedc[a2]:
                                    vx = hx - m0[a2, 0]
                                    vy = hy - m0[a2, 1]
                                    if per:
                                        for j in range(npa):
                                            if pax[j] == 0:
                                                vx += pbox[j] * sh[u, a2, j]
                                            elif pax[j] == 1:
                                                vy += pbox[j] * sh[u, a2, j]
                                    flip = (vy < 0.0) | ((vy == 0.0) & (vx < 0.0))
                                    vx = -vx if flip else vx
                                    nrm2 = vx * vx + vy * vy
                                    if nrm2 > 0.0:
                                        q = vx * abs(vx) / nrm2
                                        t = np.int64(lut[int((q + 1.0) * half_lut)])
                                        while t > 0 and q > q_edge[t]:
                                            t -= 1
                                        while t < n_theta - 1 and q <= q_edge[t + 1]:
                                            t += 1
                                        pcnt[i, t] += 1
                                        ptot[a2, t] += 1
                        npb = y & ~P[p] & ~helpbit
                        if npb != zero:
                            pb = P[p]
                            if pb == zero:
                                tp[ntp] = p
                                ntp += 1
                            P[p] = pb | npb
                            g = 1.0 if is_grain[p] else 0.0
                            if hubon and is_grain[p]:
                                bb = (pb & ~hubbit) if npb & hubbit else ((npb & ~hubbit) if pb & hubbit else zero)
                                while bb != zero:
                                    a2 = trailing_zeros(bb)
                                    bb &= bb - one
                                    d_bgrain[a2, i] += 1.0
                            while npb != zero:
                                a2 = trailing_zeros(npb)
                                npb &= npb - one
                                d_grain[a2, i] += g
                                if i >= isp_b[a2]:
                                    d_part[a2, i] += 1.0
                                    xs[0] = pos[p, 0]
                                    xs[1] = pos[p, 1]
                                    xs[2] = pos[p, 2]
                                    if per:
                                        for j in range(npa):
                                            xs[pax[j]] += pbox[j] * sh[u, a2, j]
                                    d_sx[a2, i, 0] += xs[0]
                                    d_sxx[a2, i] += xs[0] * xs[0]
                                    d_sx[a2, i, 1] += xs[1]
                                    d_sxx[a2, i] += xs[1] * xs[1]
                                    if use_z:
                                        d_sx[a2, i, 2] += xs[2]
                                        d_sxx[a2, i] += xs[2] * xs[2]
        # per seed: cumulate from the top level down and record (the reference's final loop)
        if hubon:
            h0 = 0.0
            h1 = 0.0
            h2 = 0.0
            for i in range(n_r - 1, -1, -1):
                h0 += d_size[0, i]
                h1 += d_force[0, i]
                h2 += d_grain[0, i]
                hcum[0, i] = h0
                hcum[1, i] = h1
                hcum[2, i] = h2
        for a in range(nb):
            if a < first:
                for i in range(n_r):
                    d_size[a, i] = 0.0
                    d_force[a, i] = 0.0
                    d_grain[a, i] = 0.0
                    d_part[a, i] = 0.0
                    d_sx[a, i, 0] = 0.0
                    d_sx[a, i, 1] = 0.0
                    d_sx[a, i, 2] = 0.0
                    d_sxx[a, i] = 0.0
                continue
            s = lane_out[a]
            i0 = i_start[s]
            if i0 >= n_r:
                if hubon:
                    for i in range(n_r):
                        d_bsize[a, i] = 0.0
                        d_bforce[a, i] = 0.0
                        d_bgrain[a, i] = 0.0
                continue
            isp = i_span[s]
            ez = 0.0
            ef = 0.0
            eg = 0.0
            bz = 0.0
            bf = 0.0
            bg = 0.0
            sz = 0.0
            fs = 0.0
            gr = 0.0
            pa = 0.0
            sx0 = 0.0
            sx1 = 0.0
            sx2 = 0.0
            sxx = 0.0
            for i in range(n_r - 1, i0 - 1, -1):
                ez += d_size[a, i]
                ef += d_force[a, i]
                eg += d_grain[a, i]
                if hubon:
                    bz += d_bsize[a, i]
                    bf += d_bforce[a, i]
                    bg += d_bgrain[a, i]
                if hubon and i <= dom[a]:
                    sz = hcum[0, i] + (ez - bz)
                    fs = hcum[1, i] + (ef - bf)
                    gr = hcum[2, i] + (eg - bg)
                else:
                    sz = ez
                    fs = ef
                    gr = eg
                pa += d_part[a, i]
                sx0 += d_sx[a, i, 0]
                sx1 += d_sx[a, i, 1]
                sx2 += d_sx[a, i, 2]
                sxx += d_sxx[a, i]
                d_size[a, i] = 0.0
                d_force[a, i] = 0.0
                d_grain[a, i] = 0.0
                d_part[a, i] = 0.0
                d_sx[a, i, 0] = 0.0
                d_sx[a, i, 1] = 0.0
                d_sx[a, i, 2] = 0.0
                d_sxx[a, i] = 0.0
                sizes[s, i] = np.int32(sz)
                if i >= isp:
                    acc[0, i] += sz * sz
                    acc[1, i] += sz
                    acc[2, i] += 1.0
                    acc[3, i] += fs / sz
                    acc[4, i] += gr
                    mx = sx0 / pa
                    my = sx1 / pa
                    mz = sx2 / pa
                    rg2 = sxx / pa - (mx * mx + my * my + mz * mz)
                    if rg2 < 0.0:
                        rg2 = 0.0
                    acc[5, i] += np.sqrt(rg2)
                else:
                    acc[6, i] += fs / sz
                    acc[7, i] += gr
                    acc[8, i] += 1.0
            for t in range(n_theta):
                if isp >= 1:
                    pcnt[isp - 1, t] -= ptot[a, t]
                ptot[a, t] = 0
            if hubon:  # the hub can reach a seed's contacts below its last level too
                for i in range(n_r):
                    d_bsize[a, i] = 0.0
                    d_bforce[a, i] = 0.0
                    d_bgrain[a, i] = 0.0
        for q in range(ntv):
            RP[tv[q], 0] = zero
        for q in range(ntc):
            C[tc[q]] = zero
        for q in range(ntp):
            P[tp[q]] = zero
    pcl = np.empty((n_r, n_theta))
    for i in range(n_r):
        for t in range(n_theta):
            pcl[i, t] = pcnt[i, t]
    return sizes, acc, pcl


@njit(cache=CACHE)
def first_appearance_order(dst, n):
    """Particles in the order they first appear in ``dst``, then those that never do: ``(order, new)``.

    ``order[k]`` is the particle given number k, ``new[p]`` the number of
    particle p. On the Morton-ordered directed contacts of a
    :class:`~granperc.analysis.graph.TripletGraph` this numbers the particles
    along the same curve, so the particle arrays a cluster search reads are
    close in memory (the ids of a state, e.g. an RGG's, are in no spatial
    order). O(V + N).
    """
    new = np.full(n, -1, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    k = 0
    for d in range(len(dst)):
        p = dst[d]
        if new[p] < 0:
            new[p] = k
            order[k] = p
            k += 1
    for p in range(n):
        if new[p] < 0:
            new[p] = k
            order[k] = p
            k += 1
    return order, new
