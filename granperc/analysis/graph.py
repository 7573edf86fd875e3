"""The triplet digraph of a contact network (SPEC section 4, "Contact graph").

Vertices are *directed contacts*: every contact {i, j} gives i->j and j->i.
An edge a -> b joins a = (i->j) to b = (j->k), k != i, with weight the
triplet linearity r_ab = n_a . n_b (unit branch vectors, minimum image);
edges with r_ab < 0 are dropped, wall particles end paths (no edge has a
wall particle as its middle particle j) and wall-wall contacts are not
contacts. This is the graph of Krishnaraj & Nott, Phys. Rev. Lett. 124,
198002 (2020); G(r) keeps the edges with r_ab >= r.

The default build (``build="numba"``) is a compiled two-pass kernel
(``kernels.directed_contacts``, ``kernels.triplet_csr``: count the triplets
of each directed contact, then fill the CSR arrays, dropping r_ab < 0 on the
fly). The reference build (``build="numpy"``) is pure numpy: directed
contacts are sorted by their head particle, and every a = (i->j) is paired
with the out-contacts of j by a vectorised ``np.repeat`` expansion; the
tests check that both give the same edges and weights. Either way the cost
is O(N + C + T) time and memory for N particles, C contacts and
T = sum_j deg(j)^2 candidate triplets (about z C for mean coordination z),
with no Python loop over contacts or triplets. The graph is kept as CSR
arrays for the compiled searches; :meth:`TripletGraph.to_igraph` gives the
same graph as a python-igraph ``Graph`` (built in one call, filtered by a
mask), which the tests and the naive benchmark use as the independent
cross-check.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

# The compute base lives in granperc.analysis._compute (numpy only); these names are
# re-exported here for the imports that predate it (tests, benchmarks).
from ._compute import (R_TOL, Compute, NotComputedError, Result, as_float_grid,  # noqa: F401
                       check_r_grid, default_r_grid, is_integer)
from ..errors import GranpercError
from .kernels import directed_contacts, slot_layout, triplet_csr
from ..state import AXIS_NAMES, State, coerce_state


class TripletGraph(Compute):
    """Triplet digraph of a state's contact network.

    Parameters
    ----------
    weight : {"fn", "dfn"}
        Which force a contact carries. ``"fn"``: the normal force
        ``state.fn``. ``"dfn"``: the point-force variant (SPEC section 4,
        "Point force"): only contacts with ``state.dfn > 0`` are kept and
        their force is ``dfn``.
    contact_mask : (M,) bool array, optional
        Extra selection over ``state.contacts`` (e.g. F_n >= F for force
        percolation). Applied on top of the weight selection.

    Notes
    -----
    Directed contact ``d`` of kept contact ``k = d // 2`` is ``i->j`` for
    ``d = 2k`` and ``j->i`` for ``d = 2k + 1``, so ``d ^ 1`` is its reverse;
    (i, j) is the pair of state row ``contact_rows[k]`` in its stored order.
    Kept contacts are ordered along a Morton (Z-order) curve of their
    midpoints, not in state order, so that contacts close in space are close
    in memory (searches on states with spatially random particle ids run
    about 1.7x faster); :attr:`contact_rows` maps them to state rows.
    The edge list is sorted by source, so it is a CSR structure
    (:attr:`indptr`, :attr:`indices` = ``edges[:, 1]``) without further work.
    """

    state = Result("State: the state the graph was built from.")
    contact_rows = Result("(C,) int: state row of each kept (undirected) contact k.")
    force = Result("(C,) float: force of each kept contact (fn, or dfn for weight='dfn').")
    src = Result("(2C,) int: particle row of the tail i of directed contact d (i->j).")
    dst = Result("(2C,) int: particle row of the head j of directed contact d (i->j).")

    @property
    def contact_of(self) -> np.ndarray:
        """(2C,) int: kept-contact index k = d // 2 of directed contact d."""
        return np.arange(len(self.src), dtype=np.int64) // 2
    unit = Result("(2C, 3) float: unit vector n of each directed contact (minimum image).")
    branch = Result("(2C, 3) float: branch vector x_j - x_i of each directed contact (minimum image).")

    @property
    def edges(self) -> np.ndarray:
        """(E, 2) int: triplet edges a -> b (directed-contact indices) with r_ab >= 0, sorted by a then b."""
        if "edges" not in self._cache:
            ptr, ind = self._csr("edges")[:2]
            a = np.repeat(np.arange(len(ptr) - 1, dtype=np.int64), np.diff(ptr))
            self._cache["edges"] = np.column_stack([a, ind]) if len(ind) else np.zeros((0, 2), dtype=np.int64)
        return self._cache["edges"]

    @property
    def weight(self) -> np.ndarray:
        """(E,) float: triplet linearity r_ab = n_a . n_b of each edge."""
        return self._csr("weight")[2]

    @property
    def indptr(self) -> np.ndarray:
        """(2C + 1,) int: CSR row pointers of the edges by source."""
        return self._csr("indptr")[0]

    @property
    def indices(self) -> np.ndarray:
        """(E,) int: CSR targets, edges[:, 1]."""
        return self._csr("indices")[1]

    @property
    def edges_built(self) -> bool:
        """bool: whether the triplet edge arrays exist yet (they are built on first use)."""
        return "csr" in self._cache

    def __init__(self, weight: str = "fn", contact_mask=None, order: str = "morton",
                 build: str = "numba"):
        if weight not in ("fn", "dfn"):
            raise GranpercError(f"weight: must be 'fn' or 'dfn', got {weight!r}")
        if order not in ("morton", "state"):
            raise GranpercError(f"order: must be 'morton' or 'state', got {order!r}")
        if build not in ("numba", "numpy"):
            raise GranpercError(f"build: must be 'numba' or 'numpy', got {build!r}")
        self.weight_kind = weight
        self.order = order
        self.build = build
        self.contact_mask = contact_mask
        self._cache = {}

    # ------------------------------------------------------------------ build
    def compute(self, state) -> "TripletGraph":
        """Build the graph of ``state`` (a State or a path); return self."""
        st = coerce_state(state)
        self.state = st
        self._cache = {}
        m = st.n_contacts
        ci, rows, force_all = kept_contacts(st, self.weight_kind, self.contact_mask)
        is_wall = st.wall >= 0
        if len(rows) > 1 and self.order == "morton":
            rows = rows[_morton_order(st, ci[rows])]
        self.contact_rows = rows
        self.force = np.asarray(force_all[rows], dtype=np.float64)
        c = len(rows)
        pair = ci if c == m and self.order == "state" else ci[rows]
        src, dst, u, b = directed_contacts(np.ascontiguousarray(pair, dtype=np.int64), st.pos,
                                           st.box_size, np.asarray(st.periodic, dtype=np.bool_), st.dim)
        self.src, self.dst, self.unit, self.branch = src, dst, u, b
        self._is_wall = is_wall
        return self

    def _csr(self, name: str = "edges"):
        """(indptr, indices, weight) of the triplet edges, built on first use.

        ``build="numba"``: :func:`granperc.analysis.kernels.triplet_csr`;
        ``build="numpy"``: the reference :func:`triplet_edges_numpy`. Both
        give the same arrays (edges sorted by source, then target).
        """
        self._get("state", as_=name)  # NotComputedError before compute()
        if "csr" not in self._cache:
            st = self.state
            if self.build == "numba":
                out = triplet_csr(self.src, self.dst, self.unit, self._is_wall, st.n_particles)
            else:
                a, bb, w = triplet_edges_numpy(self.src, self.dst, self.unit, self._is_wall, st.n_particles)
                nd = len(self.src)
                ptr = np.concatenate([[0], np.cumsum(np.bincount(a, minlength=nd))]).astype(np.int64)
                out = (ptr, np.ascontiguousarray(bb, dtype=np.int64), w)
                self._cache["edges"] = np.column_stack([a, bb]) if len(a) else np.zeros((0, 2), dtype=np.int64)
            self._cache["csr"] = out
        return self._cache["csr"]

    def slot_layout(self):
        """Slot layout of the directed contacts (:func:`granperc.analysis.kernels.slot_layout`), cached.

        Returns ``(start, out, shead, srev, uout, wall_rank, n_cand)``, the
        arguments of :func:`granperc.analysis.kernels.widest_span_slots` after the
        two masks. Used by the percolation fast path, which expands triplet
        edges on the fly instead of storing them. O(N + C).
        """
        if "slots" not in self._cache:
            st = self.state
            rank, start, out, _, shead, srev, uout, n_cand = slot_layout(
                self.src, self.dst, self.unit, st.pos, st.dim, st.n_particles)
            wall_rank = np.empty(st.n_particles, dtype=bool)
            wall_rank[rank] = self._is_wall
            self._cache["slots"] = (start, out, shead, srev, uout, wall_rank, n_cand)
        return self._cache["slots"]

    def cached(self, key, make):
        """The value cached on this graph under ``key``, made by ``make()`` on first use.

        For quantities other modules derive from a built graph and reuse
        (:func:`granperc.analysis.percolation.bottleneck_from`,
        :func:`~granperc.analysis.percolation.spanning_threshold`). ``key`` is any
        hashable; the graph itself uses the keys ``"edges"``, ``"csr"``,
        ``"slots"`` and ``("touch", axis, side)``, so callers use others
        (a tuple starting with their own tag). :meth:`compute` empties the
        cache. Raises :class:`NotComputedError` before :meth:`compute`.
        """
        self._get("state", as_="cached")
        try:
            return self._cache[key]
        except KeyError:
            value = self._cache[key] = make()
            return value

    # ---------------------------------------------------------------- derived
    @property
    def n_contacts(self) -> int:
        """Number of kept (undirected) contacts C."""
        return int(len(self.contact_rows))

    @property
    def n_directed(self) -> int:
        """Number of directed contacts (vertices), 2C."""
        return int(len(self.src))

    @property
    def n_edges(self) -> int:
        """Number of triplet edges E (r_ab >= 0)."""
        return int(len(self.weight))

    def touches(self, axis: int, side: int) -> np.ndarray:
        """(2C,) bool: directed contacts touching the boundary on (axis, side).

        With a wall on that side, a directed contact touches it when one of
        its two particles is a particle of that wall. On a wall-less,
        non-periodic side, it touches when one of its particles has its
        centre within ``state.boundary_width`` of ``box_lo`` (side -1) or
        ``box_hi`` (side +1) along ``axis``. A periodic axis has no
        boundary: all False.
        """
        key = ("touch", int(axis), int(side))
        if key in self._cache:
            return self._cache[key]
        st = self.state
        if side not in (-1, 1) or axis not in range(st.dim):
            raise GranpercError(f"touches: need axis < {st.dim} and side -1/+1, got ({axis}, {side})")
        if "pbits" not in self._cache:
            self._cache["pbits"] = boundary_bits(st)
        bit = np.uint8(boundary_bit(axis, side))
        pb = self._cache["pbits"]
        t = ((pb[self.src] | pb[self.dst]) & bit) != 0
        self._cache[key] = t
        return t

    def boundary_name(self, axis: int, side: int) -> str:
        """Human name of a boundary, e.g. ``"wall 'y+'"`` or ``"boundary x-"`` (:func:`boundary_name`)."""
        return boundary_name(self.state, axis, side)

    def to_igraph(self, r: Optional[float] = None):
        """igraph.Graph: directed, vertex = directed contact, edge attribute "weight".

        With ``r``, only the edges of G(r) (weight >= r - R_TOL) are kept.
        Built in one call from the edge array.
        """
        import igraph as ig

        e, w = self.edges, self.weight
        if r is not None:
            keep = w >= float(r) - R_TOL
            e, w = e[keep], w[keep]
        return ig.Graph(n=self.n_directed, edges=e.tolist(), directed=True,
                        edge_attrs={"weight": w.tolist()})


def kept_contacts(st: State, weight: str = "fn", contact_mask=None):
    """The contacts a :class:`TripletGraph` of ``st`` keeps: ``(ci, rows, force_all)``.

    ``ci`` (M, 2) the contacts as particle rows (:func:`contact_rows_of`),
    ``rows`` the ascending state rows kept (no wall-wall contact; for
    ``weight="dfn"`` only dfn > 0; and ``contact_mask``), ``force_all`` (M,)
    the force field of the weight (fn or dfn). O(M) (plus the id lookup of
    :func:`contact_rows_of`).
    """
    m = st.n_contacts
    ci = contact_rows_of(st)
    is_wall = st.wall >= 0
    keep = ~(is_wall[ci[:, 0]] & is_wall[ci[:, 1]]) if len(st.walls) or is_wall.any() else None
    if weight == "dfn":
        if st.dfn is None:
            raise GranpercError("weight='dfn': the state has no dfn (force change) field; "
                                "it is only written by the point-force scene")
        keep = (st.dfn > 0) if keep is None else (keep & (st.dfn > 0))
        force_all = st.dfn
    else:
        force_all = st.fn
    if contact_mask is not None:
        cm = np.asarray(contact_mask)
        if cm.dtype != bool or cm.shape != (m,):
            raise GranpercError(f"contact_mask: need a bool array of shape ({m},), got "
                                f"{cm.dtype} {cm.shape}")
        keep = cm.copy() if keep is None else (keep & cm)
    rows = np.arange(m, dtype=np.int64) if keep is None else np.flatnonzero(keep)
    return ci, rows, force_all


def boundary_bit(axis: int, side: int) -> int:
    """The bit of boundary (axis, side) in :func:`boundary_bits`: ``1 << (2 axis + (side > 0))``."""
    return 1 << (2 * int(axis) + (1 if side > 0 else 0))


def boundary_bits(st: State) -> np.ndarray:
    """(N,) uint8: which boundaries each particle is on, one bit per (axis, side) (:func:`boundary_bit`).

    A particle is on the (axis, side) boundary when it is a particle of the
    wall on that side; on a wall-less, non-periodic side, when its centre
    lies within ``state.boundary_width`` of ``box_lo`` (side -1) or
    ``box_hi`` (side +1) along ``axis``. A periodic axis has no boundary. A
    directed contact touches a boundary when one of its two particles is on
    it (:meth:`TripletGraph.touches`). O(N dim).
    """
    bits = np.zeros(st.n_particles, dtype=np.uint8)
    for axis in range(st.dim):
        for side in (-1, 1):
            k = st.wall_of_side(axis, side)
            if k is not None:
                on = st.wall == k
            elif st.periodic[axis]:
                continue
            elif side < 0:
                on = st.pos[:, axis] <= st.box_lo[axis] + st.boundary_width
            else:
                on = st.pos[:, axis] >= st.box_hi[axis] - st.boundary_width
            bits |= on.astype(np.uint8) * np.uint8(boundary_bit(axis, side))
    return bits


def boundary_name(st: State, axis: int, side: int) -> str:
    """Human name of a boundary of ``st``, e.g. ``"wall 'y+'"`` or ``"boundary x-"``."""
    k = st.wall_of_side(axis, side)
    tag = AXIS_NAMES[axis] + ("-" if side < 0 else "+")
    return f"wall {st.walls[k].name!r}" if k is not None else f"boundary {tag}"


def contact_rows_of(st: State) -> np.ndarray:
    """(M, 2) int64: the state's contacts as particle rows.

    When the ids are 0..N-1 in order (RGG, most scene output) and every
    contact refers to one of them, the ids are the rows (O(M)); otherwise
    :meth:`State.contact_index` (O((N + M) log N), raises StateError on
    unknown ids).
    """
    n, c = st.n_particles, st.contacts
    if len(c) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    ids = st.ids
    if (n and ids[0] == 0 and ids[-1] == n - 1 and np.array_equal(ids, np.arange(n))
            and c.min() >= 0 and c.max() < n):
        return np.asarray(c, dtype=np.int64)
    return st.contact_index()


def triplet_edges_numpy(src, dst, unit, is_wall, n_particles):
    """Reference (pure numpy) triplet build: (a, b, w) arrays, sorted by a then b.

    Same edges as :func:`granperc.analysis.kernels.triplet_csr`: directed contacts
    are grouped by tail particle (stable argsort), every a = (i->j) with a
    non-wall j is paired with the deg(j) out-contacts of j by a vectorised
    ``np.repeat`` expansion, the reverse of a and pairs with r_ab < 0 are
    dropped. O(N + T) for T = sum_a deg(head(a)) candidate triplets.
    """
    nd = len(src)
    order = np.argsort(src, kind="stable")
    deg = np.bincount(src, minlength=n_particles)
    start = np.concatenate([[0], np.cumsum(deg)])[:-1]
    na = np.where(is_wall[dst], 0, deg[dst])
    total = int(na.sum())
    a = np.repeat(np.arange(nd, dtype=np.int64), na)
    first = np.cumsum(na) - na
    off = np.arange(total, dtype=np.int64) - np.repeat(first, na)
    bb = order[np.repeat(start[dst], na) + off]
    ok = bb != (a ^ 1)  # k != i: drop the reverse of a
    a, bb = a[ok], bb[ok]
    w = np.einsum("ij,ij->i", unit[a], unit[bb])
    np.clip(w, -1.0, 1.0, out=w)
    w[w > 1.0 - 1e-12] = 1.0  # straight triplets are exactly 1 despite round-off
    ok = w >= 0.0
    return a[ok], bb[ok], w[ok]


def _spread_bits(v: np.ndarray, dim: int) -> np.ndarray:
    """Insert dim-1 zero bits between the low bits of v (uint64) for a Morton key."""
    v = v.astype(np.uint64)
    if dim == 2:  # 32 bits -> even positions
        v &= np.uint64(0xFFFFFFFF)
        for shift, mask in ((16, 0x0000FFFF0000FFFF), (8, 0x00FF00FF00FF00FF),
                            (4, 0x0F0F0F0F0F0F0F0F), (2, 0x3333333333333333), (1, 0x5555555555555555)):
            v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    else:  # 21 bits -> every third position
        v &= np.uint64(0x1FFFFF)
        for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                            (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):
            v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


def _morton_order(st: State, pair: np.ndarray) -> np.ndarray:
    """Permutation sorting contacts by the Morton key of their midpoint (cells of one mean diameter).

    O(C log C).
    """
    dim = st.dim
    mid = st.pos[pair[:, 0], :dim] + 0.5 * st.branch_vectors(pair)[:, :dim]
    cell = max(2.0 * float(np.mean(st.radius)), 1e-12)
    lo = mid.min(axis=0)
    c = np.floor((mid - lo) / cell)
    cap = 2 ** (32 if dim == 2 else 21) - 1
    c = np.clip(c, 0, cap).astype(np.uint64)
    key = np.zeros(len(pair), dtype=np.uint64)
    for ax in range(dim):
        key |= _spread_bits(c[:, ax], dim) << np.uint64(ax)
    return np.argsort(key, kind="stable")


def as_graph(obj, weight: str = "fn") -> TripletGraph:
    """Return ``obj`` if it is a built :class:`TripletGraph`, else build one from a state/path."""
    if isinstance(obj, TripletGraph):
        obj.state  # raises NotComputedError before compute()
        return obj
    return TripletGraph(weight=weight).compute(obj)
