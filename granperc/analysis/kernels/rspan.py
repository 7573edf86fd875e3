"""r_span on a state without a triplet graph: triplet edges expanded on the fly during the widest-path search.

- :func:`span_layout`, :func:`span_search` : the directed contacts by tail
  particle in one pass (21 bytes each in 2D), the flood search expanding
  triplets on the fly with the weights of
  :func:`granperc.analysis.kernels.triplets.triplet_csr`.
- :func:`slot_layout`, :func:`widest_span_slots` : the earlier on-the-fly
  search, kept for :meth:`granperc.analysis.graph.TripletGraph.slot_layout`.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from ._numba import CACHE
from .widest import heap_pop, heap_push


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

    The early-stopped max-heap search of :func:`~granperc.analysis.kernels.widest_to_target` (here
    with a 4-ary heap, about 20 % faster than the binary one), run on
    the :func:`slot_layout` of the directed contacts: the out-edges of
    slot q are the slots q' of ``start[h]:start[h + 1]`` (h = ``shead[q]``,
    not a wall particle, ``wall_rank[h]`` False) other than ``srev[q]``
    with weight ``uout[q] . uout[q'] >= 0`` (values within 1e-12 of 1 count
    as 1) -- the same floating-point weights as :func:`~granperc.analysis.kernels.triplet_csr`, so the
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
        operations of :func:`~granperc.analysis.kernels.directed_contacts`: minimum image, z = 0 in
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

    The flood search of :func:`~granperc.analysis.kernels.widest_flood` with the triplet edges expanded
    on the fly: the successors of slot v are the slots u of rank
    ``head[v]`` (none when bit 6 says the head is a wall particle), with
    weight ``w = uxy[v] . uxy[u]`` summed as ``(x x' + y y') + z z'`` (in 2D
    the z term is the signed zero of bit 7, added only when the sum is
    zero), kept when ``w >= 0`` (NaN and the reverse, w = -1, dropped) and
    set to 1 within 1e-12 of 1: the floating-point weights of
    :func:`~granperc.analysis.kernels.triplet_csr`, so the result is identical to the search on the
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
