"""The links of a random geometric graph by a cell list (:func:`rgg_cell_pairs`), O(N + M)."""

from __future__ import annotations

import numpy as np
from numba import njit
from ._numba import CACHE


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
