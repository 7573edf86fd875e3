"""Exact per-configuration linearity percolation: r_span and P at every r.

A configuration percolates at r along an axis when, in G(r), a directed
contact touching one boundary of the axis reaches one touching the opposite
boundary (SPEC section 4). The largest such r is the spanning linearity
r_span, the bottleneck (max-min) value of the widest wall-to-wall path.
One multi-source widest-path pass from the low boundary gives, for every
directed contact a, B_lo(a) = the best bottleneck of a path from the low
boundary to a; then r_span = max over contacts a touching the high boundary
of B_lo(a). No seeds and no r grid are involved: P(r) = [r <= r_span] for
every r at once. Cost O((C + E) log C) per axis at worst (Dijkstra with a
max-heap, :func:`granperc.analysis.kernels.widest_from` for the full pass used by
the cluster thresholds).

The search is stopped at the first contact of the high boundary finalised
(values are finalised in decreasing order), so it only visits the part of
the graph whose bottleneck from the wall exceeds r_span. Every vertex taken
at value v floods its successors through edges of weight >= v at once (they
get v, which nothing later can beat); only the lower edges go through the
heap (:func:`granperc.analysis.kernels.widest_flood`).

Given a state rather than a built graph, no triplet edge and no
directed-contact array is made: the contacts are laid out by particle in
one compiled pass (:func:`granperc.analysis.kernels.span_layout`: particles ranked
on a grid, 21 bytes per directed contact in 2D) and the search expands the
triplets on the fly (:func:`granperc.analysis.kernels.span_search`), with the
floating-point weights of the stored graph, so r_span is the same to the
bit. :attr:`Percolation.graph` is then built on first access.

Conventions: r_span = 1 when one contact touches both boundaries (a path
with no triplet). r_span = NaN with a note when no contact touches one of
the boundaries (the axis is *undefined*) or, for a defined axis, when no
path joins them even at r = 0 (note "no spanning path at r >= 0": the
configuration does not percolate at any r; this is a result, not an error).
"""

from __future__ import annotations

import numpy as np

from ._compute import R_TOL, Compute, Result, check_r_grid
from ..errors import UndefinedError
from .graph import TripletGraph, as_graph, boundary_bit, boundary_bits, boundary_name, kept_contacts
from .kernels import span_layout, span_search, widest_from, widest_to_target
from ..state import AXIS_NAMES, coerce_state


def bottleneck_from(g: TripletGraph, axis: int, side: int) -> np.ndarray:
    """(2C,) float: widest-path value from the (axis, side) boundary to every directed contact.

    +inf on contacts touching that boundary, -inf where unreachable even at
    r = 0. Cached on the graph. By the reversal symmetry of the graph, the
    best value of a path from directed contact x *to* the boundary is
    ``bottleneck_from(g, axis, side)[x ^ 1]``.
    """
    return g.cached(("B", int(axis), int(side)),
                    lambda: widest_from(g.indptr, g.indices, g.weight, g.touches(axis, side)))


#: Note of an axis whose boundaries are both touched but joined by no path at any r >= 0.
NO_PATH_NOTE = "no spanning path at r >= 0"


def boundary_note(g: TripletGraph, axis: int) -> str:
    """Why ``axis`` is undefined: "no contact touches <boundary>[ or <boundary>]", or '' when defined.

    The one wording of the note used by :class:`Percolation`,
    :class:`granperc.analysis.clusters.SeededClusters` and
    :class:`granperc.analysis.forceperc.ForcePercolation`.
    """
    missing = [g.boundary_name(axis, s) for s in (-1, 1) if not g.touches(axis, s).any()]
    return ("no contact touches " + " or ".join(missing)) if missing else ""


def undefined_everywhere(what: str, notes: dict) -> UndefinedError:
    """The error for no defined percolation axis: "<what> undefined on every percolation axis (...)".

    ``notes`` {axis: reason}; each axis' reason is listed in the message.
    """
    why = "; ".join(f"axis {AXIS_NAMES[a]}: {n}" for a, n in notes.items())
    return UndefinedError(f"{what} undefined on every percolation axis ({why})")


def span_value(g: TripletGraph, axis: int) -> float:
    """Best wall-to-wall bottleneck along ``axis`` (+inf: one contact touches both; -inf: no path).

    Early-stopped widest-path search from the low boundary
    (:func:`granperc.analysis.kernels.widest_to_target`); when the graph's edge
    arrays are not built yet, the edges are expanded on the fly and never
    stored (:class:`SpanLayout` of the graph's contacts,
    :func:`granperc.analysis.kernels.span_search`). Same value either way (the same
    floating-point weights).
    """
    if g.edges_built:
        lo, hi = g.touches(axis, -1), g.touches(axis, 1)
        return float(widest_to_target(g.indptr, g.indices, g.weight, lo, hi))
    lay = g.cached(("span_layout",), lambda: SpanLayout(g.state, rows=g.contact_rows))
    return lay.value(axis)


class SpanLayout:
    """The contacts of a state laid out for the on-the-fly r_span search (no triplet edge stored).

    Parameters
    ----------
    st : State
    weight : {"fn", "dfn"}
        Which contacts are kept (:func:`granperc.analysis.graph.kept_contacts`).
    rows : (C,) int, optional
        The kept state rows (default: those of ``weight``), e.g. a graph's
        :attr:`~granperc.analysis.graph.TripletGraph.contact_rows`.

    Notes
    -----
    One compiled pass, :func:`granperc.analysis.kernels.span_layout` (O(N + C)),
    then one early-stopped search per axis,
    :func:`granperc.analysis.kernels.span_search`, sharing one work array. The
    boundary rule is :func:`granperc.analysis.graph.boundary_bits`, the one of
    :meth:`TripletGraph.touches`.
    """

    def __init__(self, st, weight="fn", rows=None):
        self.state = st
        ci, keep, _ = kept_contacts(st, weight)
        if rows is None:
            rows = keep
        self.n_contacts = len(rows)
        # every contact kept, in state order: the contact array itself (no copy)
        whole = len(rows) == len(ci) and (rows is keep or np.array_equal(rows, keep))
        pair = np.ascontiguousarray(ci if whole else ci[rows], dtype=np.int64)
        self._lay = span_layout(pair, st.pos, st.box_size, np.asarray(st.periodic, dtype=np.bool_), st.dim,
                                boundary_bits(st), st.wall >= 0)
        self.any_bits = int(self._lay[4])
        self._best = None

    def touched(self, axis: int, side: int) -> bool:
        """Whether some kept contact touches boundary (axis, side)."""
        return bool(self.any_bits & boundary_bit(axis, side))

    def value(self, axis: int) -> float:
        """Best wall-to-wall bottleneck along ``axis`` (+inf: one contact touches both; -inf: no path)."""
        start, head, uxy, bits, _ = self._lay
        if self._best is None:
            self._best = np.empty(len(head))
        return float(span_search(start, head, uxy, bits, boundary_bit(axis, -1), boundary_bit(axis, 1),
                                 self._best))


def axis_status(g: TripletGraph, axis: int):
    """(r_span, note) of one axis: r_span float (NaN if undefined or no path), note '' or the reason.

    Notes: "no contacts", "no contact touches <boundary>" (undefined), or
    :data:`NO_PATH_NOTE` (defined, does not percolate at any r).
    """
    if g.n_contacts == 0:
        return np.nan, "no contacts"
    note = boundary_note(g, axis)
    if note:
        return np.nan, note
    best = span_value(g, axis)
    if best == -np.inf:
        return np.nan, NO_PATH_NOTE
    return min(best, 1.0), ""


def _layout_status(lay: SpanLayout, axis: int):
    """:func:`axis_status` on a :class:`SpanLayout` (the same notes and values)."""
    missing = [boundary_name(lay.state, axis, s) for s in (-1, 1) if not lay.touched(axis, s)]
    if missing:
        return np.nan, "no contact touches " + " or ".join(missing)
    best = lay.value(axis)
    if best == -np.inf:
        return np.nan, NO_PATH_NOTE
    return min(best, 1.0), ""


def spanning_threshold(g: TripletGraph) -> np.ndarray:
    """(2C,) float: largest r at which the cluster of each directed contact spans.

    T(x) = max over percolation axes of min(B_to_lo(x), B_to_hi(x)), with
    B_to(x) = bottleneck_from(...)[x ^ 1] (reversal symmetry). The cluster of
    seed x spans at r iff r <= T(x). -inf where it never spans; +inf when x
    touches both boundaries of an axis.
    """
    return g.cached(("T",), lambda: _spanning_threshold(g))


def _spanning_threshold(g: TripletGraph) -> np.ndarray:
    """:func:`spanning_threshold` without the cache."""
    nd = g.n_directed
    t = np.full(nd, -np.inf)
    rev = np.arange(nd) ^ 1
    for ax in g.state.perc_axes:
        if not (g.touches(ax, -1).any() and g.touches(ax, 1).any()):
            continue
        lo = bottleneck_from(g, ax, -1)[rev]
        hi = bottleneck_from(g, ax, 1)[rev]
        t = np.maximum(t, np.minimum(lo, hi))
    return t


class Percolation(Compute):
    """Exact linearity percolation of one configuration at every r.

    Parameters
    ----------
    r : array_like, optional
        Linearity grid (strictly increasing, in [0, 1]); default
        :func:`granperc.analysis.graph.default_r_grid` (0, 0.01, ..., 1).
    weight : {"fn", "dfn"}
        Contact force used when ``compute`` is given a state (see
        :class:`granperc.analysis.graph.TripletGraph`).

    Notes
    -----
    Given a state, no graph is built (:class:`SpanLayout`: one compiled
    layout pass, then one early-stopped widest-path search per axis with
    the triplet edges expanded on the fly; :attr:`graph` is built in state
    order if it is asked for). Given a built
    :class:`~granperc.analysis.graph.TripletGraph`, its CSR arrays are searched.
    Both give identical r_span.

    An axis is *defined* when contacts touch both of its boundaries. A
    defined axis joined by no path even at r = 0 has r_span = NaN, note
    :data:`NO_PATH_NOTE`, and does not percolate at any r; it is not an
    error. Results (properties, after :meth:`compute`) are listed below.
    """

    r_span = Result("dict {axis: float}: spanning linearity per percolation axis; NaN where undefined "
                    "or where no path spans at any r >= 0.")
    notes = Result("dict {axis: str}: why an axis has no r_span ('' when it has one).")
    defined = Result("dict {axis: bool}: whether the question was defined (contacts touch both boundaries).")
    r_span_max = Result("float: largest r_span over the percolation axes (the configuration's r_span); "
                        "NaN if no defined axis spans at any r.")
    percolates = Result("(n_r,) bool: r <= r_span_max (the configuration percolates along some axis).")
    percolates_axis = Result("dict {axis: (n_r,) bool}: r <= r_span[axis].")

    @property
    def graph(self) -> TripletGraph:
        """TripletGraph: the graph analysed (given a state, built on first access, in state order)."""
        g = self._get("graph")
        if not isinstance(g, TripletGraph):
            g = TripletGraph(weight=self.weight, order="state").compute(g)
            self._set("graph", g)
        return g

    def __init__(self, r=None, weight: str = "fn"):
        self.r = check_r_grid(r)
        self.weight = weight

    def compute(self, state_or_graph) -> "Percolation":
        """Compute r_span for every percolation axis; return self.

        Raises
        ------
        UndefinedError
            If the state has no (non wall-wall) contacts, or no percolation
            axis is defined (some boundary of every axis is touched by no
            contact; the message lists each axis' reason).
        """
        if isinstance(state_or_graph, TripletGraph):
            g = as_graph(state_or_graph, self.weight)
            self._set("graph", g)
            st, status = g.state, (lambda ax: axis_status(g, ax))
            n_contacts = g.n_contacts
        else:
            st = coerce_state(state_or_graph)
            self._set("graph", st)
            lay = SpanLayout(st, self.weight)
            n_contacts = lay.n_contacts
            status = (lambda ax: _layout_status(lay, ax))
        if n_contacts == 0:
            raise UndefinedError("percolation undefined: the state has no contacts "
                                 "(wall-wall contacts do not count)")
        self.r_span, self.notes, self.percolates_axis, self.defined = {}, {}, {}, {}
        n_r = len(self.r)
        for ax in st.perc_axes:
            val, note = status(ax)
            self.r_span[ax] = val
            self.notes[ax] = note
            self.defined[ax] = np.isfinite(val) or note == NO_PATH_NOTE
            self.percolates_axis[ax] = (self.r <= val + R_TOL) if np.isfinite(val) \
                else np.zeros(n_r, dtype=bool)
        if not any(self.defined.values()):
            raise undefined_everywhere("percolation", self.notes)
        vals = [v for v in self.r_span.values() if np.isfinite(v)]
        self.r_span_max = float(max(vals)) if vals else np.nan
        self.percolates = (self.r <= self.r_span_max + R_TOL) if vals else np.zeros(n_r, dtype=bool)
        return self
