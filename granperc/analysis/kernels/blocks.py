"""Bit-parallel seeded clusters: :func:`block_clusters`, 64 seeds at a time.

The clusters of :func:`granperc.analysis.kernels.seeds.seed_clusters`, the
seeds holding a contact as the bits of a word (releases the GIL).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.cpython.unsafe.numbers import trailing_zeros

from ._numba import CACHE
from .seeds import _orientation_lut


@njit(cache=CACHE, nogil=True)
def block_clusters(indptr, edge, n_r, seeds, i_start, i_span,
                   src, dst, mid, m0s, pos, is_grain, force, n_theta, use_z, wrap, pbox, pax, hub=-1):
    """Clusters of every seed at every grid level, 64 seeds at a time (bit-parallel reachability).

    The same quantities as :func:`~granperc.analysis.kernels.seed_clusters`, for seeds taken in blocks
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
    bottleneck key is i + 1, exactly what :func:`~granperc.analysis.kernels.seed_clusters` finds; the
    first bit of a contact (either direction) and of a particle give the
    per-seed, per-level counts. Nearby seeds share most of their clusters,
    so one edge visit serves many seeds.

    Differences from :func:`~granperc.analysis.kernels.seed_clusters`, whose integer results (sizes,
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
        as :func:`~granperc.analysis.kernels.seed_clusters`.
    mid : (V, 2) float64 x, y of each directed contact's midpoint as seen from its head,
        ``pos[dst] - branch / 2`` (the orientation's operations of :func:`~granperc.analysis.kernels.seed_clusters`).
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
