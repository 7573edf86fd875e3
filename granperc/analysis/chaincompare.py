"""Force chains three ways on one contact network: quasilinear spanning clusters, strong network, classical chains.

For one state, ``ChainComparison().compute(state)`` finds three contact sets
and how much they overlap (docs/method.md, "Force chains three ways"):

* ``span``: the contacts of the **spanning clusters of G(r_span)**
  (Krishnaraj & Nott, PRL 124, 198002 (2020)): the cluster of a seed
  (directed contact) is what it reaches in G(r); it spans when it holds
  contacts touching both boundaries of a percolation axis, i.e. when
  r <= T(seed), T the spanning threshold
  (:func:`granperc.analysis.percolation.spanning_threshold`). The set is the union
  of the clusters of all spanning seeds (one multi-source breadth-first
  search in G(r) from every x with T(x) >= r), as undirected contacts.
  ``span_path``: the part of them on a wall-to-wall path of G(r_span)
  (the ``spanning`` column of ``granperc export``), without the dead ends
  a cluster also reaches. ``rc``, ``rc_path``: the same at a given
  r = r_c (e.g. an ensemble's critical linearity; empty when r_c > r_span).
* ``strong``: the **strong network at the force-percolation threshold**:
  the contacts with F_n >= F_c <F_n>, F_c the largest force cut at which
  the subnetwork F_n >= F <F_n> still spans
  (:class:`granperc.analysis.forceperc.ForcePercolation`'s criterion: a wall-to-wall
  path in its triplet graph at r >= 0), found exactly as a widest path
  whose edge a -> b has the value min(F(a), F(b)), rather than on a grid;
  or the contacts with F_n >= ``F`` <F_n> for a given cut ``F``.
* ``chains``: the links of the **classical force chains** of Peters et al.,
  Phys. Rev. E 72, 041307 (2005) (:class:`granperc.analysis.forcechains.ForceChains`).

Overlaps, over the contacts of a *universe* (default ``contacts="grain"``:
the force-bearing grain-grain contacts, the only ones a chain can hold;
``"all"``: every contact of the triplet graph, wall contacts included): for
sets X, Y the fraction of X contained in Y, |X & Y| / |X|, and the Jaccard
index |X & Y| / |X | Y|; the same over grains (the grains of a contact set
are the grains of its contacts). Orientation of each set: the distribution
of the contact (branch vector) angle in the x-y plane modulo 180 degrees,
and its fabric anisotropy a = 2 (l1 - l2) and major angle (eigenvalues and
major eigenvector of <n n> over the set's in-plane unit vectors: the
Rothenburg-Bathurst E(theta) = (1 + a cos 2(theta - theta_a)) / pi).

:func:`compare_one` gives the per-state numbers as one flat dict (for an
ensemble, a campaign, or a CSV row); :class:`ChainComparisonEnsemble`
averages them over states (mean and standard error) and is what
``granperc compare-chains`` runs. Cost per state: the triplet graph, the
spanning thresholds (two widest-path passes per axis, O((C + E) log C)),
one search for F_c, one BFS per r (O(C + E)) and the force chains
(O(N + M log M)); about 6 ms for 10^3 grains and 0.06 s for 10^4 grains in
2D (CPU; docs/method.md, section 5d).
"""

from __future__ import annotations

import math
import os

import numpy as np

from ._compute import R_TOL, Compute, Result, is_integer
from .ensemble import Ensemble, mean_se
from ..errors import GranpercError, UndefinedError
from .forcechains import ANGLE_DEFAULT, MIN_LENGTH_DEFAULT, THRESHOLD_DEFAULT, ForceChains
from .graph import TripletGraph
from .kernels import widest_to_target
from .percolation import Percolation, spanning_threshold
from ..state import coerce_state

__all__ = ["ChainComparison", "ChainComparisonEnsemble", "compare_one", "spanning_cluster_contacts",
           "spanning_path_contacts", "force_threshold", "SET_NAMES"]

#: The contact sets, in table order (``rc`` and ``rc_path`` only when r_c is given).
SET_NAMES = ("span", "span_path", "rc", "rc_path", "strong", "chains")
#: Long names of the sets (figures, docs).
SET_LABELS = {"span": "spanning clusters at r_span", "span_path": "wall-to-wall paths of G(r_span)",
              "rc": "spanning clusters at r_c", "rc_path": "wall-to-wall paths of G(r_c)",
              "strong": "strong network F_n >= F_c <F_n>", "chains": "force chains (Peters et al.)"}


def spanning_cluster_contacts(g: TripletGraph, r: float) -> np.ndarray:
    """(C,) bool over the kept contacts of a built graph: the contacts of the spanning clusters of G(r).

    Sources: every directed contact x with T(x) >= r - R_TOL (its cluster
    spans at r, :func:`granperc.analysis.percolation.spanning_threshold`); one
    breadth-first search in G(r) (edges of weight >= r - R_TOL) from all of
    them at once (a virtual source joined to each), with
    ``scipy.sparse.csgraph.breadth_first_order``; a contact is in the set
    when one of its two directions is reached. O(C + E) after the
    thresholds.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order

    nd = g.n_directed
    out = np.zeros(g.n_contacts, dtype=bool)
    if nd == 0:
        return out
    src = np.flatnonzero(spanning_threshold(g) >= float(r) - R_TOL)
    if not len(src):
        return out
    keep = g.weight >= float(r) - R_TOL
    e = g.edges[keep]
    rows = np.concatenate([e[:, 0], np.full(len(src), nd)])
    cols = np.concatenate([e[:, 1], src])
    adj = csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(nd + 1, nd + 1))
    reached = breadth_first_order(adj, nd, directed=True, return_predecessors=False)
    reached = reached[reached < nd]
    out[reached // 2] = True
    return out


def spanning_path_contacts(g: TripletGraph, r: float) -> np.ndarray:
    """(C,) bool over the kept contacts of a built graph: the contacts on a wall-to-wall path of G(r).

    Directed contact x lies on a path from the low to the high boundary of
    an axis iff B_lo(x) >= r and B_hi(x ^ 1) >= r (B the widest-path values
    from each boundary, :func:`granperc.analysis.percolation.bottleneck_from`, and the
    reversal symmetry); a contact is in the set when one of its two
    directions is, along some percolation axis. This is the ``spanning``
    column of ``granperc export`` (:func:`granperc.export.contact_thresholds`
    >= r; tested equal). It is the part of the spanning clusters that
    carries a wall-to-wall path, without their dead ends. O(C) after the
    widest-path passes (O((C + E) log C) per axis, cached on the graph).
    """
    from .percolation import bottleneck_from

    nd = g.n_directed
    on = np.zeros(nd, dtype=bool)
    rev = np.arange(nd) ^ 1
    for ax in g.state.perc_axes:
        if not (g.touches(ax, -1).any() and g.touches(ax, 1).any()):
            continue
        lo, hi = bottleneck_from(g, ax, -1), bottleneck_from(g, ax, 1)
        on |= np.minimum(lo, hi[rev]) >= float(r) - R_TOL
        on |= np.minimum(hi, lo[rev]) >= float(r) - R_TOL
    return on[0::2] | on[1::2]


def force_threshold(g: TripletGraph) -> float:
    """F_c of a built graph: the largest force cut (units of <F_n>) at which the strong subnetwork spans.

    The subnetwork F_n >= F <F_n> spans along an axis when a path of its
    triplet graph (edges with r_ab >= 0, wall particles ending paths, as in
    :class:`granperc.analysis.forceperc.ForcePercolation`) joins contacts touching
    the two boundaries; a path passes the cut iff its weakest contact does,
    so F_c <F_n> = max over wall-to-wall paths of the min contact force: a
    widest path with edge values min(F(a), F(b)) (:func:`granperc.analysis.kernels.widest_to_target`),
    and the force of a single contact touching both boundaries. Max over
    the percolation axes; NaN when nothing spans even at F = 0.
    O((C + E) log C) per axis.
    """
    if g.n_contacts == 0:
        return float("nan")
    mean = float(np.mean(g.force))
    if not mean > 0:
        return float("nan")
    f = g.force[g.contact_of]
    e = g.edges
    w = np.minimum(f[e[:, 0]], f[e[:, 1]]) if len(e) else np.zeros(0)
    best = -np.inf
    for ax in g.state.perc_axes:
        lo, hi = g.touches(ax, -1), g.touches(ax, 1)
        if not (lo.any() and hi.any()):
            continue
        both = lo & hi
        if both.any():
            best = max(best, float(np.max(f[both])))
        v = float(widest_to_target(g.indptr, g.indices, np.ascontiguousarray(w), lo & ~both, hi & ~both))
        best = max(best, v)
    return best / mean if best > -np.inf else float("nan")


def _orientation(vec: np.ndarray, edges: np.ndarray):
    """(histogram normalised to sum 1 (NaN if empty), anisotropy a, major angle in degrees) of (K, >=2) vectors."""
    xy = np.asarray(vec, dtype=np.float64)[:, :2]
    nrm = np.linalg.norm(xy, axis=1)
    xy = xy[nrm > 0] / nrm[nrm > 0, None]
    n_bins = len(edges) - 1
    if not len(xy):
        return np.full(n_bins, np.nan), float("nan"), float("nan")
    th = np.degrees(np.arctan2(xy[:, 1], xy[:, 0])) % 180.0
    th[th >= 180.0] = 0.0
    h = np.histogram(th, bins=edges)[0].astype(np.float64)
    fab = np.einsum("ki,kj->ij", xy, xy) / len(xy)
    lam, vec2 = np.linalg.eigh(fab)
    ang = float(np.degrees(np.arctan2(vec2[1, 1], vec2[0, 1])) % 180.0)
    return h / h.sum(), float(2.0 * (lam[1] - lam[0])), (0.0 if ang >= 180.0 else ang)


def _ratio(a: int, b: int) -> float:
    return a / b if b > 0 else float("nan")


class ChainComparison(Compute):
    """Spanning quasilinear clusters, the strong network at F_c and classical force chains of one state.

    Parameters
    ----------
    r_c : float in [0, 1], optional
        Also compare the spanning clusters at this linearity (set ``rc``),
        e.g. the ensemble's critical linearity.
    F : float >= 0, optional
        Force cut of the strong network in units of <F_n>; default (None)
        the state's force-percolation threshold F_c (:func:`force_threshold`).
    threshold, angle, min_length, mean_over
        The force-chain criterion (:class:`granperc.analysis.forcechains.ForceChains`;
        defaults 1.0, 45 degrees, 3, "all": Peters et al. 2005).
    contacts : {"grain", "all"}
        Universe of the overlap statistics: force-bearing grain-grain
        contacts (default) or every contact of the triplet graph.
    n_theta : int
        Orientation bins over [0, 180) degrees (default 18).

    Results (properties, after :meth:`compute`) are listed below. Set
    masks are over the state's contacts (state rows), restricted to the
    universe.
    """

    sets = Result("dict {name: (M,) bool}: the contact sets ('span', 'span_path', 'rc' and 'rc_path' if r_c was "
                  "given, 'strong', 'chains'; SET_NAMES).")
    universe = Result("(M,) bool: the contacts the overlap statistics count.")
    r_span = Result("float: the state's r_span (NaN when it does not percolate at any r).")
    F_c = Result("float: the force-percolation threshold in units of <F_n> (NaN when nothing spans).")
    F_cut = Result("float: the force cut of the strong network used (F_c, or the given F).")
    fraction = Result("dict {(X, Y): float}: |X & Y| / |X| over contacts (NaN when X is empty).")
    jaccard = Result("dict {(X, Y): float}: |X & Y| / |X | Y| over contacts, X before Y in set order.")
    grain_fraction = Result("dict {(X, Y): float}: the same fraction over the grains of the sets.")
    grain_jaccard = Result("dict {(X, Y): float}: the Jaccard index over the grains of the sets.")
    theta_edges = Result("(n_theta + 1,) float: orientation bin edges in degrees.")
    orientation = Result("dict {name: (n_theta,) float}: distribution of the contact angle of each set and of "
                         "the universe ('all'); sums to 1 (NaN when empty).")
    anisotropy = Result("dict {name: float}: fabric anisotropy a = 2 (l1 - l2) of each set (and 'all').")
    major_angle = Result("dict {name: float}: angle (degrees, [0, 180)) of the fabric's major direction.")
    notes = Result("list of str: why a set is empty by definition (no spanning path, r_c above r_span).")
    chains = Result("ForceChains: the classical force chains.")
    graph = Result("TripletGraph: the triplet graph analysed.")

    def __init__(self, r_c=None, F=None, threshold=THRESHOLD_DEFAULT, angle=ANGLE_DEFAULT,
                 min_length=MIN_LENGTH_DEFAULT, mean_over="all", contacts="grain", n_theta=18):
        if r_c is not None:
            try:
                r_c = float(r_c)
            except (TypeError, ValueError):
                raise GranpercError(f"r_c: must be a number in [0, 1], got {r_c!r}") from None
            if not (math.isfinite(r_c) and 0.0 <= r_c <= 1.0):
                raise GranpercError(f"r_c: must be a number in [0, 1], got {r_c!r}")
        if F is not None:
            try:
                F = float(F)
            except (TypeError, ValueError):
                raise GranpercError(f"F: must be a force cut >= 0 in units of <F_n>, got {F!r}") from None
            if not (math.isfinite(F) and F >= 0):
                raise GranpercError(f"F: must be a force cut >= 0 in units of <F_n>, got {F!r}")
        if contacts not in ("grain", "all"):
            raise GranpercError(f"contacts: must be 'grain' or 'all', got {contacts!r}")
        if not is_integer(n_theta) or n_theta < 1:
            raise GranpercError(f"n_theta: must be a positive integer, got {n_theta!r}")
        self.r_c, self.F = r_c, F
        self.chain_settings = dict(threshold=threshold, angle=angle, min_length=min_length, mean_over=mean_over)
        ForceChains(**self.chain_settings)  # GranpercError on bad settings now
        self.contacts, self.n_theta = contacts, int(n_theta)

    def compute(self, state) -> "ChainComparison":
        """Find the three sets of ``state`` (State or path) and their overlaps; return self.

        Raises
        ------
        UndefinedError
            No contacts, no percolation axis with contacts touching both
            boundaries, or no compressed grain (force chains undefined).
        """
        self._clear_results()
        st = coerce_state(state)
        g = TripletGraph().compute(st)
        if g.n_contacts == 0:
            raise UndefinedError("chain comparison: the state has no contacts (wall-wall contacts do not count)")
        perc = Percolation().compute(g)  # UndefinedError when no axis is defined
        fc = ForceChains(**self.chain_settings).compute(st)
        m = st.n_contacts
        rows = g.contact_rows
        notes = []
        ci = st.contact_index()
        grain = st.wall < 0
        universe = np.zeros(m, dtype=bool)
        universe[rows] = True
        if self.contacts == "grain":
            universe &= grain[ci[:, 0]] & grain[ci[:, 1]] & (st.fn > 0)

        def on_rows(mask_c):
            out = np.zeros(m, dtype=bool)
            out[rows[mask_c]] = True
            return out & universe

        sets = {}
        r_span = float(perc.r_span_max)
        none = np.zeros(m, dtype=bool)
        if np.isfinite(r_span):
            sets["span"] = on_rows(spanning_cluster_contacts(g, r_span))
            sets["span_path"] = on_rows(spanning_path_contacts(g, r_span))
        else:
            sets["span"], sets["span_path"] = none, none.copy()
            notes.append("span, span_path: the state does not percolate at any r >= 0")
        if self.r_c is not None:
            if np.isfinite(r_span) and self.r_c <= r_span + R_TOL:
                sets["rc"] = on_rows(spanning_cluster_contacts(g, self.r_c))
                sets["rc_path"] = on_rows(spanning_path_contacts(g, self.r_c))
            else:
                sets["rc"], sets["rc_path"] = none.copy(), none.copy()
                notes.append(f"rc, rc_path: no cluster spans at r_c = {self.r_c:g} (r_span = {r_span:.4g})")
        F_c = force_threshold(g)
        cut = F_c if self.F is None else self.F
        mean_f = float(np.mean(g.force))
        if np.isfinite(cut):
            sets["strong"] = on_rows(g.force >= cut * mean_f)
        else:
            sets["strong"] = np.zeros(m, dtype=bool)
            notes.append("strong: no force subnetwork spans, even at F = 0")
        sets["chains"] = fc.contact_mask & universe
        names = list(sets)

        fr, jac, gfr, gjac = {}, {}, {}, {}
        gsets = {}
        for nm, s in sets.items():
            gm = np.zeros(st.n_particles, dtype=bool)
            gm[ci[s, 0]] = True
            gm[ci[s, 1]] = True
            gsets[nm] = gm & grain
        for i, x in enumerate(names):
            for y in names:
                if x == y:
                    continue
                fr[(x, y)] = _ratio(int(np.count_nonzero(sets[x] & sets[y])), int(np.count_nonzero(sets[x])))
                gfr[(x, y)] = _ratio(int(np.count_nonzero(gsets[x] & gsets[y])), int(np.count_nonzero(gsets[x])))
            for y in names[i + 1:]:
                jac[(x, y)] = _ratio(int(np.count_nonzero(sets[x] & sets[y])),
                                     int(np.count_nonzero(sets[x] | sets[y])))
                gjac[(x, y)] = _ratio(int(np.count_nonzero(gsets[x] & gsets[y])),
                                      int(np.count_nonzero(gsets[x] | gsets[y])))
        edges = np.linspace(0.0, 180.0, self.n_theta + 1)
        branch = st.branch_vectors(ci)
        orient, aniso, major = {}, {}, {}
        for nm, s in list(sets.items()) + [("all", universe)]:
            orient[nm], aniso[nm], major[nm] = _orientation(branch[s], edges)

        self.sets, self.universe, self.notes = sets, universe, notes
        self._set("grain_sets", gsets)
        self.r_span, self.F_c, self.F_cut = r_span, F_c, float(cut)
        self.fraction, self.jaccard, self.grain_fraction, self.grain_jaccard = fr, jac, gfr, gjac
        self.theta_edges, self.orientation, self.anisotropy, self.major_angle = edges, orient, aniso, major
        self.chains, self.graph = fc, g
        return self

    def grains_of(self, name: str) -> np.ndarray:
        """(N,) bool: the grains of contact set ``name`` (grains that are a particle of one of its contacts)."""
        gs = self._get("grain_sets", as_="grains_of")
        if name not in gs:
            raise GranpercError(f"grains_of: no set {name!r} (sets: {', '.join(gs)})")
        return gs[name]

    def as_dict(self) -> dict:
        """Flat per-state numbers: counts, r_span, F_c, chain summary, fractions, Jaccard indices, fabric.

        Keys: ``n_grains``, ``n_contacts`` (the universe), ``r_span``,
        ``r_c``, ``F_c``, ``F_cut``, the :meth:`ForceChains.as_dict` keys,
        ``n_contacts_<X>`` and ``n_grains_<X>`` for each set X, ``frac_<X>_in_<Y>``,
        ``jaccard_<X>_<Y>``, ``grain_frac_<X>_in_<Y>``,
        ``grain_jaccard_<X>_<Y>``, ``anisotropy_<X>`` and ``angle_<X>``
        (X also ``all``, the universe).
        """
        sets = self.sets
        st = self.graph.state
        out = {"n_grains": st.n_grains, "n_contacts": int(np.count_nonzero(self.universe)),
               "r_span": self.r_span, "r_c": float("nan") if self.r_c is None else self.r_c,
               "F_c": self.F_c, "F_cut": self.F_cut}
        out.update(self.chains.as_dict())
        gs = self._get("grain_sets")
        for nm, s in sets.items():
            out[f"n_contacts_{nm}"] = int(np.count_nonzero(s))
            out[f"n_grains_{nm}"] = int(np.count_nonzero(gs[nm]))
        for (x, y), v in self.fraction.items():
            out[f"frac_{x}_in_{y}"] = v
        for (x, y), v in self.jaccard.items():
            out[f"jaccard_{x}_{y}"] = v
        for (x, y), v in self.grain_fraction.items():
            out[f"grain_frac_{x}_in_{y}"] = v
        for (x, y), v in self.grain_jaccard.items():
            out[f"grain_jaccard_{x}_{y}"] = v
        for nm in list(sets) + ["all"]:
            out[f"anisotropy_{nm}"] = self.anisotropy[nm]
            out[f"angle_{nm}"] = self.major_angle[nm]
        return out


def compare_one(state_path_or_state, r_c=None, F=None, orientation=False, **settings) -> dict:
    """The per-state numbers of :class:`ChainComparison` as one flat dict (:meth:`ChainComparison.as_dict`).

    For an ensemble or a campaign to call once per state. ``settings`` are
    the other :class:`ChainComparison` parameters (threshold, angle,
    min_length, mean_over, contacts, n_theta). With ``orientation=True`` the
    dict also holds ``"orientation"``: {set: list of n_theta floats} and
    ``"theta_edges"`` (lists, JSON-ready). Cost: one
    :meth:`ChainComparison.compute`.

    Raises
    ------
    UndefinedError
        When the comparison is undefined for this state (no contacts, no
        defined percolation axis, no compressed grain).
    """
    cmp = ChainComparison(r_c=r_c, F=F, **settings).compute(state_path_or_state)
    out = cmp.as_dict()
    if orientation:
        out["orientation"] = {k: [float(v) for v in h] for k, h in cmp.orientation.items()}
        out["theta_edges"] = [float(v) for v in cmp.theta_edges]
    return out


class ChainComparisonEnsemble(Ensemble):
    """:func:`compare_one` over states: one row per state, then mean and standard error of every column.

    Parameters
    ----------
    r_c, F, threshold, angle, min_length, mean_over, contacts, n_theta
        As :class:`ChainComparison`.
    jobs, progress, strict, allow_partial, cluster, cluster_options
        See :class:`granperc.analysis.ensemble.Ensemble`.

    Attributes (after :meth:`compute`)
    ----------------------------------
    table : pandas.DataFrame
        One row per used state: ``state`` then the :func:`compare_one` keys.
    summary : pandas.DataFrame
        Index: the numeric columns; columns ``mean``, ``se`` (standard
        error, ddof 1; NaN values are left out, e.g. a fraction of an
        empty set), ``n`` (states with a value).
    orientation : pandas.DataFrame
        Columns ``theta_lo``, ``theta_hi`` and, per set, the mean over
        states of its orientation distribution and its standard error.
    """

    def __init__(self, r_c=None, F=None, jobs=1, progress=None, strict=True, allow_partial=False, cluster=None,
                 cluster_options=None, executor=None, **settings):
        super().__init__(jobs=jobs, progress=progress, strict=strict, allow_partial=allow_partial, cluster=cluster,
                         cluster_options=cluster_options, executor=executor)
        ChainComparison(r_c=r_c, F=F, **settings)  # GranpercError on bad settings now
        self.r_c, self.F, self.settings = r_c, F, dict(settings)

    def _per_state(self, st, index):
        try:
            row = compare_one(st, r_c=self.r_c, F=self.F, orientation=True, **self.settings)
        except UndefinedError as exc:
            return {"status": "skipped", "note": str(exc)}
        return {"status": "ok", "note": "", "row": row}

    def _conclude(self):
        import pandas as pd

        used = [(n, r["row"]) for n, r in zip(self.names, self.results) if r["status"] != "skipped"]
        rows = []
        for name, row in used:
            flat = {k: v for k, v in row.items() if k not in ("orientation", "theta_edges")}
            rows.append(dict(state=name, **flat))
        self.table = pd.DataFrame(rows)
        num = self.table.drop(columns="state").astype(float)
        mean, se, cnt = mean_se(num.to_numpy())
        self.summary = pd.DataFrame({"mean": mean, "se": se, "n": cnt}, index=num.columns)
        edges = np.asarray(used[0][1]["theta_edges"])
        ot = {"theta_lo": edges[:-1], "theta_hi": edges[1:]}
        for nm in used[0][1]["orientation"]:
            stack = np.array([r["orientation"][nm] for _, r in used], dtype=np.float64)
            mu, s, _ = mean_se(stack)
            ot[nm], ot[f"{nm}_se"] = mu, s
        self.orientation = pd.DataFrame(ot)

    def save(self, outdir, inputs=(), figure_state=None, **extra) -> list:
        """Write compare_chains.csv, compare_chains_summary.csv, orientation.csv, run.json, and the figure
        of ``figure_state`` (a State or path; default the first used state) as compare_chains.png.

        Returns the figure names.
        """
        from .. import plot
        from ..provenance import write_run_json

        self.table.to_csv(os.path.join(outdir, "compare_chains.csv"), index=False)
        self.summary.to_csv(os.path.join(outdir, "compare_chains_summary.csv"), index_label="quantity")
        self.orientation.to_csv(os.path.join(outdir, "orientation.csv"), index=False)
        figures = []
        src = figure_state
        if src is None:
            src = next((s for s, r in zip(self._sources, self.results) if r["status"] != "skipped"), None) \
                if hasattr(self, "_sources") else None
        if src is not None:
            cmp = ChainComparison(r_c=self.r_c, F=self.F, **self.settings).compute(src)
            if cmp.graph.state.dim == 2:
                ax = plot.plot_chain_comparison(cmp)
                plot.savefig(ax, os.path.join(outdir, "compare_chains.png"), dpi=150)
                figures.append("compare_chains.png")
        write_run_json(outdir, inputs, n_states=self.n_states, n_used=self.n_used,
                       r_c=self.r_c, F=self.F, settings=self.settings,
                       skipped=[{"state": n, "why": w} for n, w in self.skipped], figures=figures, **extra)
        return figures

    def compute(self, states, names=None, store=None):
        """As :meth:`granperc.analysis.ensemble.Ensemble.compute`; keeps the sources for the figure of :meth:`save`."""
        self._sources = list(states)
        return super().compute(self._sources, names=names, store=store)

    def __getstate__(self):
        d = super().__getstate__()
        d.pop("_sources", None)
        return d
