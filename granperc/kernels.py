"""Compiled hot loops (numba ``@njit(cache=True)``) on the CSR triplet graph.

All kernels take the graph as CSR arrays: ``indptr`` (V+1,), ``indices``
(E,) (edge targets, grouped by source) and either float weights (exact
widest-path passes) or integer *edge keys* (grid searches). An edge key
``k`` means the edge belongs to G(r_i) for grid indices ``i < k``; keys come
from ``np.searchsorted(r, w + R_TOL, "right")``.

- :func:`widest_from` : multi-source bottleneck (max-min, "widest path")
  Dijkstra with a binary max-heap, O((V + E) log V).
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

import numpy as np
from numba import njit


@njit(cache=True)
def widest_from(indptr, indices, weight, is_source):
    """Bottleneck value from a set of sources to every vertex.

    best[v] = max over paths s -> ... -> v (s a source) of the minimum edge
    weight on the path; +inf at sources, -inf where unreachable.
    Dijkstra with a lazy binary max-heap: O((V + E) log V).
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
            best[v] = np.inf
            # push (sift-up is trivial: all +inf)
            hv[size] = np.inf
            hn[size] = v
            size += 1
    while size > 0:
        val = hv[0]
        v = hn[0]
        size -= 1
        if size > 0:
            # move last to root and sift down
            xv = hv[size]
            xn = hn[size]
            pos = 0
            while True:
                c = 2 * pos + 1
                if c >= size:
                    break
                if c + 1 < size and hv[c + 1] > hv[c]:
                    c += 1
                if hv[c] <= xv:
                    break
                hv[pos] = hv[c]
                hn[pos] = hn[c]
                pos = c
            hv[pos] = xv
            hn[pos] = xn
        if done[v] or val < best[v]:
            continue
        done[v] = True
        for e in range(indptr[v], indptr[v + 1]):
            u = indices[e]
            if done[u]:
                continue
            cand = weight[e] if weight[e] < val else val
            if cand > best[u]:
                best[u] = cand
                # push with sift-up
                pos = size
                size += 1
                while pos > 0:
                    p = (pos - 1) // 2
                    if hv[p] >= cand:
                        break
                    hv[pos] = hv[p]
                    hn[pos] = hn[p]
                    pos = p
                hv[pos] = cand
                hn[pos] = u
    return best


@njit(cache=True, nogil=True)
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
    acc : (11, n_r) float64 per-level sums, rows:
        0 S_num (sum s^2), 1 S_den (sum s), 2 n_nonspanning,
        3 sum of cluster mean force (non-spanning), 4 sum of grains (non-spanning),
        5 sum of R_g (non-spanning), 6 sum of cluster mean force (spanning, searched),
        7 sum of grains (spanning, searched), 8 n spanning searched,
        9 sum of particles (non-spanning), 10 sum of particles (spanning searched).
    pcl_delta : (n_r, n_theta) float64 orientation counts, to be summed from
        the top level down (value at i = sum over j >= i).

    Complexity O(sum over seeds of (V_s + E_s) + S n_r).
    """
    nv = len(indptr) - 1
    nc = nv // 2
    npart = len(pos)
    ns = len(seeds)
    sizes = np.full((ns, n_r), -1, dtype=np.int32)
    acc = np.zeros((11, n_r))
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
                acc[9, i] += pa
            else:
                acc[6, i] += fs / sz
                acc[7, i] += gr
                acc[8, i] += 1.0
                acc[10, i] += pa
    return sizes, acc, pcl


@njit(cache=True)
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
