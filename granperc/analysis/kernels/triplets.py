"""The directed contacts of a state and the CSR triplet digraph built from them.

- :func:`directed_contacts` : both directions of every contact with their
  unit branch vectors (minimum image along periodic axes).
- :func:`tail_groups`, :func:`triplet_csr` : the directed contacts grouped
  by tail particle, then the triplet edges a -> b (head of a = tail of b)
  with their linearity weights, counted then filled (reference:
  :func:`granperc.analysis.graph.triplet_edges_numpy`).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from ._numba import CACHE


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
