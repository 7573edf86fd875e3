"""Compiled hot loops (numba ``@njit(cache=CACHE)``) on the CSR triplet graph.

All kernels take the graph as CSR arrays: ``indptr`` (V+1,), ``indices``
(E,) (edge targets, grouped by source) and either float weights (exact
widest-path passes) or integer *edge keys* (grid searches). An edge key
``k`` means the edge belongs to G(r_i) for grid indices ``i < k``; keys come
from ``np.searchsorted(r, w + R_TOL, "right")``.

- :func:`heap_push`, :func:`heap_pop` : the d-ary max-heap (parallel value
  and node arrays) shared by the widest-path searches.
- :func:`widest_search` : multi-source bottleneck (max-min, "widest path")
  Dijkstra with a binary max-heap, O((V + E) log V), optionally stopped at
  the first target; :func:`widest_from` (full pass) and
  :func:`widest_to_target` (best source-to-target value) call it, and
  :func:`widest_span_slots` runs the same search with a 4-ary heap on the
  slot layout, expanding triplet edges on the fly.
- :func:`seed_clusters` (releases the GIL, so seed blocks can run in
  threads) : for every seed, one widest-path search on the
  integer keys with a bucket queue (keys 0..n_r), O(V_s + E_s + n_r) per
  seed for the V_s, E_s vertices and edges it reaches; gives the seed's
  cluster at every grid r at once (a vertex is in the cluster at r_i iff
  its bottleneck key from the seed exceeds i).
- :func:`wall_angles` : the same search at one level from wall seeds,
  accumulating the angles of lines from the wall particle to the particles
  of its cluster (silo / column profiles).
"""

from __future__ import annotations

import os
import sys

import numpy as np
from numba import njit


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
    :func:`widest_search` with no target: O((V + E) log V).
    """
    return widest_search(indptr, indices, weight, is_source,
                         np.zeros(len(indptr) - 1, dtype=np.bool_))[0]


@njit(cache=CACHE, nogil=True)
def seed_clusters(indptr, indices, ekey, n_r, seeds, i_start, i_span,
                  src, dst, branch, pos, is_grain, force, n_theta):
    """Clusters of every seed at every grid level, with their statistics.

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
        numpy reference build :func:`granperc.graph.triplet_edges_numpy`.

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

    The max-heap widest-path search of :func:`widest_from`, stopped at the
    first target taken off the heap (:func:`widest_search`): vertices leave
    the heap in decreasing order of their bottleneck value, so that value is
    the optimum (+inf when a vertex is both source and target, -inf when no
    target is reachable). Cost O((V' + E') log V') for the V' vertices and
    E' edges with a bottleneck above the answer (at worst the whole graph).
    """
    return widest_search(indptr, indices, weight, is_source, is_target)[1]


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
