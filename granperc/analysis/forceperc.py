"""Force percolation (SPEC section 4, "Force percolation", for comparison).

The subnetwork of contacts with F_n >= F <F_n> (F in units of the mean
normal force of all contacts, wall-wall contacts excluded); it percolates
when a wall-to-wall path exists in its triplet graph (at r = 0, i.e. with
any triplets of r_ab >= 0), and r_m(F) is the largest r such that a
wall-to-wall path exists whose triplets all have r_ab >= r: the bottleneck
(max-min) value of the widest path, found with a priority-queue
(Dijkstra-type) search stopped at the first far-boundary contact
(:func:`granperc.analysis.kernels.widest_to_target`).

The triplet graph is built once; for each F its edges are filtered to those
joining two contacts that pass the force cut (numpy masks), so the cost is
O(C + E) for the masks plus O((C + E) log C) per percolation axis, per F.
Over an ensemble, P_F(F) is the mean of :attr:`ForcePercolation.percolates`.
"""

from __future__ import annotations

import numpy as np

from ._compute import Compute, Result, as_float_grid
from ..errors import GranpercError, UndefinedError
from .graph import as_graph
from .kernels import widest_to_target
from .percolation import boundary_note, undefined_everywhere


class ForcePercolation(Compute):
    """Force percolation P_F and maximal spanning linearity r_m over a grid of force cuts.

    Parameters
    ----------
    F : array_like, optional
        Force cuts in units of <F_n> (finite, >= 0); default
        ``np.linspace(0, 3, 61)``.
    weight : {"fn", "dfn"}
        Contact force (see :class:`granperc.analysis.graph.TripletGraph`).

    Results (properties, after :meth:`compute`) are listed below; ``F``
    (n_F,) float holds the force cuts in units of <F_n>.
    """

    percolates = Result("(n_F,) bool: whether the subnetwork F_n >= F <F_n> spans along some percolation axis.")
    r_m = Result("(n_F,) float: largest bottleneck linearity of a spanning path in that subnetwork; NaN where none spans.")
    r_m_axis = Result("dict {axis: (n_F,) float}: r_m per percolation axis.")
    mean_force = Result("float: <F_n> over all contacts of the graph.")
    notes = Result("dict {axis: str}: why an axis is undefined even without a force cut ('' if defined).")
    graph = Result("TripletGraph: the graph analysed.")

    def __init__(self, F=None, weight="fn"):
        if F is None:
            F = np.linspace(0.0, 3.0, 61)
        F = as_float_grid(F, "F grid")
        if F.size == 0 or not np.all(np.isfinite(F)) or np.any(F < 0):
            raise GranpercError("F grid: need at least one finite force cut >= 0 (units of <F_n>)")
        self.F = F
        self.weight = weight

    def compute(self, state_or_graph) -> "ForcePercolation":
        """Compute percolates and r_m for every force cut; return self.

        Raises
        ------
        UndefinedError
            No contacts, or no percolation axis has contacts touching both
            of its boundaries (even without a force cut).
        """
        g = as_graph(state_or_graph, self.weight)
        self.graph = g
        if g.n_contacts == 0:
            raise UndefinedError("force percolation undefined: the state has no contacts")
        self.mean_force = float(np.mean(g.force))
        self.notes = {ax: boundary_note(g, ax) for ax in g.state.perc_axes}
        axes = [ax for ax, note in self.notes.items() if not note]
        if not axes:
            raise undefined_everywhere("force percolation", self.notes)
        nd = g.n_directed
        a, b = g.edges[:, 0], g.edges[:, 1]
        self.r_m_axis = {ax: np.full(len(self.F), np.nan) for ax in g.state.perc_axes}
        for i, f in enumerate(self.F):
            cpass = g.force >= f * self.mean_force
            dpass = cpass[g.contact_of]
            em = dpass[a] & dpass[b]
            indptr = np.concatenate([[0], np.cumsum(np.bincount(a[em], minlength=nd))]).astype(np.int64)
            for ax in axes:
                lo = g.touches(ax, -1) & dpass
                hi = g.touches(ax, 1) & dpass
                if not (lo.any() and hi.any()):
                    continue
                v = float(widest_to_target(indptr, b[em].copy(), g.weight[em].copy(), lo, hi))
                if v > -np.inf:
                    self.r_m_axis[ax][i] = min(v, 1.0)
        stack = np.vstack([self.r_m_axis[ax] for ax in g.state.perc_axes])
        self.percolates = np.any(np.isfinite(stack), axis=0)
        with np.errstate(invalid="ignore"):
            self.r_m = np.where(self.percolates, np.nanmax(np.where(np.isfinite(stack), stack, -np.inf), axis=0), np.nan)
        return self
