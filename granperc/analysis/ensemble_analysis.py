"""Percolation and cluster curves over an ensemble: :class:`EnsembleAnalysis`, its per-state step :func:`analyze_one`.

Per state, exact percolation (:class:`granperc.analysis.percolation.Percolation`)
and seeded cluster statistics (:class:`granperc.analysis.clusters.SeededClusters`)
on one shared :class:`granperc.analysis.graph.TripletGraph`; over states, the
curves of SPEC section 4 (Krishnaraj & Nott, PRL 124, 198002 (2020)):

* P(r): the fraction of configurations percolating at r (any percolation
  axis), standard error sqrt(P (1 - P) / n) (binomial);
* S(r), Fbar(r), Rg(r), N(r): the mean over configurations of each
  configuration's curve, standard error std / sqrt(n) (sample standard
  deviation, ddof = 1; n = configurations with a finite value at that r,
  so the SE is NaN where n < 2). ``S_pooled`` pools n(s) over
  configurations instead (sum of s^2 over sum of s).

A configuration whose contacts touch both boundaries of a percolation axis
but which has no spanning path even at r = 0 is *defined* and counts in P
as non-percolating (its r_span is NaN with the reason in the note). A
configuration for which percolation is undefined (no contacts, no contact
touching a boundary of any percolation axis: :class:`~granperc.errors.UndefinedError`)
is reported in :attr:`~granperc.analysis.ensemble_base.Ensemble.skipped` and
in the r_span table (``status = "skipped"``) and left out of every average,
as are the unreadable and partial files (:mod:`granperc.analysis.screening`).

For every walled state with an imposed stress (metadata ``params.sigma``)
the analysis computes ``p_contact``: the contact network's Love-Weber
normal stress along the walled axes over sigma
(:func:`granperc.analysis.stress.contact_load_ratio`; about 1 for a packing
that carries the wall stress, below :data:`granperc.analysis.stress.JAM_RATIO`
for walls jammed at a corner).

:class:`EnsembleAnalysis` owns its files: :meth:`EnsembleAnalysis.save`
writes ``rspan.csv``, ``curves.csv``, the figures and ``run.json`` of a
result directory and :meth:`EnsembleAnalysis.load` reads them back
(``granperc fss`` reads its inputs through it). Its settings and their
defaults are :class:`granperc.analysis.settings.AnalysisSettings`.

Cost: one graph build, one percolation and one cluster pass per state
(see those modules).
"""

from __future__ import annotations

import os
from typing import List

import numpy as np

from ..errors import GranpercError, UndefinedError
from ..state import AXIS_NAMES
from ._compute import Result, check_r_grid
from .clusters import SeededClusters
from .ensemble_base import Ensemble, mean_se
from .graph import TripletGraph
from .percolation import Percolation
from .screening import load_checked, meta_size
from .settings import DEFAULTS, AnalysisSettings
from .stress import JAM_RATIO, contact_load_ratio

__all__ = ["EnsembleAnalysis", "analyze_one", "CURVE_NAMES"]

#: Curves averaged over states (each gets a ``_se`` column).
CURVE_NAMES = ("P", "S", "Fbar", "Rg", "N")


def analyze_one(source, r=None, seed_fraction=DEFAULTS.seed_fraction, seed=DEFAULTS.seed,
                clusters=DEFAULTS.clusters, weight=DEFAULTS.weight, spanning_sample=DEFAULTS.spanning_sample,
                threads="auto", strict=True, allow_partial=False) -> dict:
    """Analyse one configuration; return a small, picklable dict of results.

    Keys: ``status`` ("ok", "nonperc" or "skipped"), ``note``, ``r_span``
    {axis: float}, ``notes`` {axis: str}, ``defined`` {axis: bool} (not for
    "skipped"), ``percolates`` (n_r,) bool, ``p_contact``
    (:func:`contact_load_ratio`, or None), and for "ok"/"nonperc" with
    ``clusters``: ``S, S_num, S_den, Fbar, Rg, N`` (n_r,) float,
    ``n_contacts``, ``n_grains``.

    A partial state, and with ``strict=False`` an unreadable file, is
    "skipped" with the reason as its note (:func:`load_checked`).

    Raises
    ------
    StateError
        With ``strict``, if a path is not a readable state or is partial.
    """
    r = check_r_grid(r)
    st, why = load_checked(source, strict=strict, allow_partial=allow_partial)
    if st is None:
        return _skipped(why, len(r))
    return _percolation_and_clusters(st, r, seed_fraction, seed, clusters, weight, spanning_sample, threads)


def _skipped(why, n_r):
    return {"status": "skipped", "note": why, "r_span": {}, "notes": {}, "percolates": np.zeros(n_r, bool),
            "meta_L": None, "p_contact": None, "perc_axes": []}


def _percolation_and_clusters(st, r, seed_fraction, seed, clusters, weight, spanning_sample, threads):
    """Percolation, clusters and p_contact of one loaded state: the step of :func:`analyze_one` and
    :class:`EnsembleAnalysis` (the same dict)."""
    out = {"status": "ok", "note": "", "r_span": {}, "notes": {}, "n_grains": st.n_grains,
           "n_contacts": st.n_contacts, "percolates": np.zeros(len(r), dtype=bool),
           "meta_L": meta_size(st.meta), "p_contact": contact_load_ratio(st),
           "box": st.box_size.tolist(), "perc_axes": list(st.perc_axes)}
    # P and r_span alone: the on-the-fly search on the state (no edge arrays);
    # with clusters: one Morton-ordered graph shared by both passes
    g = TripletGraph(weight=weight).compute(st) if clusters else st
    try:
        p = Percolation(r=r, weight=weight).compute(g)
    except UndefinedError as exc:  # no contacts, or no axis with both boundaries touched
        out.update(status="skipped", note=str(exc))
        return out
    out["r_span"], out["notes"], out["defined"] = dict(p.r_span), dict(p.notes), dict(p.defined)
    out["percolates"] = np.asarray(p.percolates, dtype=bool)
    if not np.isfinite(p.r_span_max):  # some axis defined (p.defined), none spans at any r >= 0
        out.update(status="nonperc", note="does not percolate at any r >= 0")
    if clusters:
        try:
            c = SeededClusters(r=r, seed_fraction=seed_fraction, seed=seed,
                               spanning_sample=spanning_sample, n_jobs=threads).compute(g)
            for k in ("S", "S_num", "S_den", "Fbar", "Rg", "N"):
                out[k] = np.asarray(getattr(c, k), dtype=np.float64)
        except UndefinedError as exc:
            out["note"] = (out["note"] + "; " if out["note"] else "") + f"clusters undefined: {exc}"
    return out


class EnsembleAnalysis(Ensemble):
    """Percolation and cluster curves averaged over an ensemble of states.

    Parameters
    ----------
    r : array_like, optional
        Linearity grid (default: the grid of ``settings.r_step``, 0, 0.01, ..., 1).
    seed_fraction : float or "all"
        Seed fraction of :class:`~granperc.analysis.clusters.SeededClusters`.
    seed : int
        Base seed; state ``i`` (in input order) uses ``seed + i``, so
        results do not depend on the executor.
    executor, jobs, progress, strict, allow_partial, cluster, cluster_options
        See :class:`~granperc.analysis.ensemble_base.Ensemble`.
    clusters : bool
        Compute the cluster curves (False: P and r_span only, much faster).
    spanning_sample : int or "all"
        Passed to :class:`~granperc.analysis.clusters.SeededClusters` (default 64).
    weight : {"fn", "dfn"}
        Contact force (``"dfn"``: point-force variant).

    The defaults are those of :class:`~granperc.analysis.settings.AnalysisSettings`;
    :meth:`from_settings` makes the ensemble of one settings object.

    Attributes (after :meth:`compute` or :meth:`load`)
    --------------------------------------------------
    rspan : pandas.DataFrame
        One row per (state, percolation axis): state, axis (letter),
        r_span (NaN if undefined), note, status ("ok", "nonperc",
        "skipped"; a skipped state has one row with axis "").
    curves : pandas.DataFrame
        Columns r, P, P_se, S, S_se, Fbar, Fbar_se, Rg, Rg_se, N, N_se,
        then S_pooled and n (configurations used, the n of P_se).
    r_span_config : (n_used,) float
        Each used configuration's r_span (largest over axes; NaN if it
        never percolates).
    n_nonperc : int
        Used configurations that percolate at no r >= 0.
    jammed : list of (str, float)
        (state name, p_contact) of the states whose contact network carries
        less than :data:`granperc.analysis.stress.JAM_RATIO` of the imposed stress
        (:func:`contact_load_ratio`; corner-jammed walls; analysed, not
        skipped). After :meth:`compute` only.
    system_size : (float, list of float)
        L of the ensemble (mean over the states of the recorded L, else of
        the box size along the first percolation axis) and the per-state
        values. After :meth:`compute` only.
    """

    rspan = Result("pandas.DataFrame: one row per (state, percolation axis): state, axis, r_span, note, status.")
    curves = Result("pandas.DataFrame: r, P, P_se, S, S_se, Fbar, Fbar_se, Rg, Rg_se, N, N_se, S_pooled, n.")
    r_span_config = Result("(n_used,) float: each used configuration's r_span (NaN if it never percolates).")
    n_nonperc = Result("int: used configurations that percolate at no r >= 0.")
    jammed = Result("list of (str, float): (state name, p_contact) of the corner-jammed states.")
    used_results = Result("list of dict: the per-state results that entered the averages.")

    progress_label = "states"

    def __init__(self, r=None, seed_fraction=DEFAULTS.seed_fraction, seed=DEFAULTS.seed, jobs=1,
                 clusters=DEFAULTS.clusters, spanning_sample=DEFAULTS.spanning_sample, weight=DEFAULTS.weight,
                 progress=None, strict=True, allow_partial=False, cluster=None, cluster_options=None, executor=None):
        super().__init__(jobs=jobs, progress=progress, strict=strict, allow_partial=allow_partial, cluster=cluster,
                         cluster_options=cluster_options, executor=executor)
        self.r = check_r_grid(r)
        self.seed_fraction = seed_fraction
        try:
            self.seed = int(seed)
        except (TypeError, ValueError):
            raise GranpercError(f"seed and jobs must be integers, got {seed!r}, {self.jobs!r}") from None
        self.clusters = bool(clusters)
        self.spanning_sample = spanning_sample
        self.weight = weight
        if clusters:  # validate the cluster settings now, not in a worker
            SeededClusters(r=self.r, seed_fraction=seed_fraction, seed=self.seed, spanning_sample=spanning_sample)

    @classmethod
    def from_settings(cls, settings: AnalysisSettings = DEFAULTS, r=None, r_name="r_step",
                      **kwargs) -> "EnsembleAnalysis":
        """The ensemble of one :class:`~granperc.analysis.settings.AnalysisSettings`.

        ``r``: a grid instead of ``settings.r_grid()`` (whose error names
        ``r_name``, ``--r-step`` on the command line); ``kwargs``: executor,
        jobs, progress, strict, allow_partial, cluster, cluster_options.
        """
        return cls(r=settings.r_grid(r_name) if r is None else r, seed_fraction=settings.seed_fraction,
                   seed=settings.seed, clusters=settings.clusters, spanning_sample=settings.spanning_sample,
                   weight=settings.weight, **kwargs)

    def _skipped_result(self, why):
        return _skipped(why, len(self.r))

    def _per_state(self, st, index):
        # one process per state: threads inside a single process, never both
        threads = 1 if self._parallel else "auto"
        return _percolation_and_clusters(st, self.r, self.seed_fraction, self.seed + index, self.clusters,
                                         self.weight, self.spanning_sample, threads)

    def _conclude(self):
        import pandas as pd

        rows, used = [], []
        for name, res in zip(self.names, self.results):
            if res["status"] == "skipped":
                rows.append({"state": name, "axis": "", "r_span": np.nan, "note": res["note"], "status": "skipped"})
                continue
            used.append(res)
            for ax in res["perc_axes"]:
                rows.append({"state": name, "axis": AXIS_NAMES[ax], "r_span": res["r_span"].get(ax, np.nan),
                             "note": res["notes"].get(ax, ""), "status": res["status"]})
        self.rspan = pd.DataFrame(rows, columns=["state", "axis", "r_span", "note", "status"])
        self.jammed = [(name, res["p_contact"]) for name, res in zip(self.names, self.results)
                       if res.get("p_contact") is not None and res["p_contact"] < JAM_RATIO]
        self.used_results = used
        self.r_span_config = np.array([max([v for v in res["r_span"].values() if np.isfinite(v)], default=np.nan)
                                       for res in used])
        self.n_nonperc = int(sum(res["status"] == "nonperc" for res in used))
        n_r = len(self.r)
        cols = {"r": self.r}
        perc = np.array([res["percolates"] for res in used], dtype=np.float64)
        n = len(used)
        P = perc.mean(axis=0)
        cols["P"], cols["P_se"] = P, np.sqrt(P * (1.0 - P) / n)
        for k in CURVE_NAMES[1:]:
            stack = np.array([res.get(k, np.full(n_r, np.nan)) for res in used], dtype=np.float64)
            cols[k], cols[k + "_se"], _ = mean_se(stack)
        num = np.array([res.get("S_num", np.full(n_r, np.nan)) for res in used])
        den = np.array([res.get("S_den", np.full(n_r, np.nan)) for res in used])
        with np.errstate(invalid="ignore", divide="ignore"):
            dsum = np.nansum(den, axis=0)
            cols["S_pooled"] = np.where(dsum > 0, np.nansum(num, axis=0) / np.where(dsum > 0, dsum, 1), np.nan)
        cols["n"] = np.full(n_r, n, dtype=np.int64)
        self.curves = pd.DataFrame(cols)

    def warnings(self) -> List[str]:
        """One line per skipped state and one for the corner-jammed states (what the commands print)."""
        out = [f"skipped {name}: {why}" for name, why in self.skipped]
        if self.jammed:
            names = ", ".join(f"{os.path.basename(str(n))} ({100 * p:.0f}%)" for n, p in self.jammed[:5])
            out.append(f"{len(self.jammed)} state(s) whose contact network carries less than "
                       f"{100 * JAM_RATIO:.0f}% of the imposed stress (p_contact; walls jammed at a corner, "
                       f"docs/method.md 5c): {names}{', ...' if len(self.jammed) > 5 else ''}")
        return out

    @property
    def system_size(self):
        """(L, per-state values): the states' recorded L, else the box size along their first percolation axis."""
        vals = []
        for res in self.used_results:
            L = res.get("meta_L")
            if L is None:
                L = res["box"][res["perc_axes"][0]]
            vals.append(float(L))
        return float(np.mean(vals)), vals

    # ------------------------------------------------------------- files
    #: The figures :meth:`save` draws: name -> (curve, axis label).
    FIGURES = {"S": ("S", "mean cluster size S"), "Fbar": ("Fbar", r"mean cluster force $\bar F_n$"),
               "Rg": ("Rg", r"radius of gyration $R_g$"), "N": ("N", "fraction of grains in clusters N")}

    def save(self, outdir, L=None, L_source="--L", inputs=(), figures=True, **extra) -> list:
        """Write the result directory: rspan.csv, curves.csv, PNG figures and run.json; return the figure names.

        Parameters
        ----------
        outdir : str
            An existing directory (the ``granperc`` command passes the
            temporary directory of a :class:`granperc.outputs.ResultDir`).
        L : float, optional
            System size recorded for finite-size scaling (default:
            :attr:`system_size`).
        L_source : str
            Where a given ``L`` came from (recorded as ``L_source``).
        inputs : sequence of str
            Input files for the provenance record (with their SHA-1).
        figures : bool
            Draw P.png (and S, Fbar, Rg, N with clusters).
        **extra
            More keys for run.json (settings of the command).
        """
        from ..provenance import write_run_json

        self.rspan.to_csv(os.path.join(outdir, "rspan.csv"), index=False)
        self.curves.to_csv(os.path.join(outdir, "curves.csv"), index=False)
        names = []
        if figures:
            from .. import plot

            plot.savefig(plot.plot_P(self.curves), os.path.join(outdir, "P.png"))
            names.append("P.png")
            if self.clusters:
                for k, (col, label) in self.FIGURES.items():
                    c = self.curves
                    ax = plot.plot_S(c) if k == "S" else plot.plot_curve(c["r"], c[col], c[col + "_se"], ylabel=label)
                    plot.savefig(ax, os.path.join(outdir, f"{k}.png"))
                    names.append(f"{k}.png")
        L_mean, L_values = self.system_size
        source = "meta L / box size along the percolation axis"
        if L is not None:
            L_mean, source = float(L), L_source
        write_run_json(outdir, inputs, L=L_mean, L_source=source, L_values=sorted(set(L_values)),
                       n_states=self.n_states, n_used=self.n_used, n_skipped=len(self.skipped),
                       n_nonperc=self.n_nonperc, seed_fraction=self.seed_fraction, seed=self.seed,
                       clusters=self.clusters, weight=self.weight, figures=names,
                       skipped=[{"state": n, "why": w} for n, w in self.skipped], **extra)
        return names

    @classmethod
    def load(cls, path) -> "EnsembleAnalysis":
        """Read a result directory written by :meth:`save` (``granperc analyze`` / ``rgg``).

        Returns an :class:`EnsembleAnalysis` with :attr:`rspan`,
        :attr:`curves`, :attr:`r` (the grid), :attr:`r_span_config`,
        :attr:`n_nonperc`, ``L`` and ``run`` (the run.json record), ``path``;
        the per-state results are not stored, so :attr:`results` is None.

        Raises
        ------
        GranpercError
            Missing directory, run.json without ``L``, or missing/malformed CSVs.
        """
        import json

        import pandas as pd

        path = os.fspath(path)
        if not os.path.isdir(path):
            raise GranpercError(f"{path}: no such directory (expected an output directory of 'granperc analyze' "
                                "or 'rgg')")
        run = os.path.join(path, "run.json")
        try:
            with open(run) as fh:
                info = json.load(fh)
        except FileNotFoundError:
            raise GranpercError(f"{run}: missing (is {path} an output directory of 'granperc analyze' or "
                                "'rgg'?)") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise GranpercError(f"{run}: not valid JSON ({exc})") from None
        if not isinstance(info, dict):
            raise GranpercError(f"{run}: not a granperc run record")
        L = info.get("L")
        if L is None:
            raise GranpercError(f"{run}: no system size 'L' recorded (rerun 'granperc analyze' with --L)")
        try:
            L = float(L)
        except (TypeError, ValueError):
            raise GranpercError(f"{run}: system size 'L' is not a number ({L!r})") from None
        if not (np.isfinite(L) and L > 0):
            raise GranpercError(f"{run}: system size 'L' must be a finite number > 0, got {L}")
        try:
            rs = pd.read_csv(os.path.join(path, "rspan.csv"))
            cv = pd.read_csv(os.path.join(path, "curves.csv"))
        except FileNotFoundError as exc:
            raise GranpercError(f"{path}: missing {os.path.basename(exc.filename)}") from None
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise GranpercError(f"{path}: cannot read its CSV files ({exc})") from None
        for need, df, name in ((("state", "r_span"), rs, "rspan.csv"), (("r", "P"), cv, "curves.csv")):
            missing = [c for c in need if c not in df.columns]
            if missing:
                raise GranpercError(f"{os.path.join(path, name)}: missing column(s) {', '.join(missing)}")
        try:
            used = rs if "status" not in rs.columns else rs[rs["status"] != "skipped"]
            per_state = used.groupby("state", sort=False)["r_span"].max()
            r_span = per_state.to_numpy(dtype=np.float64)
            r = cv["r"].to_numpy(dtype=np.float64)
            cv["P"].to_numpy(dtype=np.float64)
        except (ValueError, TypeError) as exc:
            raise GranpercError(f"{path}: non-numeric values in its CSV files ({exc})") from None
        ens = cls.__new__(cls)
        ens.results, ens.path, ens.run, ens.L = None, path, info, L
        ens.rspan, ens.curves, ens.r = rs, cv, r
        ens.r_span_config = r_span
        ens.n_nonperc = int(np.count_nonzero(~np.isfinite(r_span)))
        ens.n_used = len(r_span)
        ens.clusters = "S" in cv.columns and bool(np.any(np.isfinite(cv["S"].to_numpy(dtype=np.float64))))
        return ens
