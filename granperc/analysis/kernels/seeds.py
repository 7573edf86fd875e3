"""Clusters of seeded widest-path searches on integer edge keys, one search per seed.

- :func:`seed_clusters` (releases the GIL, so seed blocks can run in
  threads) : for every seed, one widest-path search on the integer keys
  with a bucket queue (keys 0..n_r), O(V_s + E_s + n_r) per seed for the
  V_s, E_s vertices and edges it reaches; gives the seed's cluster at every
  grid r at once (a vertex is in the cluster at r_i iff its bottleneck key
  from the seed exceeds i). :func:`seed_clusters_reference` is the earlier
  version, the same bits.
- :func:`wall_angles` : the same search at one level from wall seeds,
  accumulating the angles of lines from the wall particle to the particles
  of its cluster (silo / column profiles).
- :func:`first_appearance_order` : the order in which the seeds' clusters
  are first met (:mod:`granperc.analysis.clusters`).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from ._numba import CACHE


@njit(cache=CACHE, nogil=True)
def seed_clusters_reference(indptr, indices, ekey, n_r, seeds, i_start, i_span,
                            src, dst, branch, pos, is_grain, force, n_theta):
    """Clusters of every seed at every grid level, with their statistics (the reference search).

    The straightforward version of :func:`seed_clusters` (which gives the
    same bits faster) and of :func:`~granperc.analysis.kernels.block_clusters`, kept for the tests.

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
