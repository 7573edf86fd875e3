"""Widest-path (max-min, bottleneck) searches on CSR graphs with float weights, and their d-ary max-heap.

- :func:`heap_push`, :func:`heap_pop` : the d-ary max-heap (parallel value
  and node arrays) shared by the widest-path searches (here and
  :mod:`granperc.analysis.kernels.rspan`).
- :func:`widest_flood` : multi-source bottleneck search with threshold
  floods and a 4-ary heap, O((V + E) log V), optionally stopped at the
  first target; :func:`widest_from` (full pass) and
  :func:`widest_to_target` (best source-to-target value) call it.
  :func:`widest_search`, the binary-heap Dijkstra, is its reference.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from ._numba import CACHE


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
