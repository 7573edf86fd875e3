"""Ensemble averages over many configurations, with standard errors.

For every state: exact percolation (:class:`granperc.percolation.Percolation`)
and seeded cluster statistics (:class:`granperc.clusters.SeededClusters`)
on one shared :class:`granperc.graph.TripletGraph`; then, over states, the
curves of SPEC section 4 (Krishnaraj & Nott, PRL 124, 198002 (2020)):

* P(r): the fraction of configurations percolating at r (any percolation
  axis), standard error sqrt(P (1 - P) / n) (binomial);
* S(r), Fbar(r), Rg(r), N(r): the mean over configurations of each
  configuration's curve, standard error std / sqrt(n) (sample standard
  deviation, ddof = 1; n = configurations with a finite value at that r, so
  the SE is NaN where n < 2). ``S_pooled`` pools n(s) over configurations
  instead (sum of s^2 over sum of s).

A configuration whose contacts touch both boundaries of a percolation axis
but which has no spanning path even at r = 0 is *defined* and counts in P
as non-percolating (its r_span is NaN with the reason in the note). A
configuration for which percolation is undefined (no contacts, no contact
touching a boundary of any percolation axis: :class:`~granperc.errors.UndefinedError`)
is reported in :attr:`EnsembleAnalysis.skipped` and in the r_span table
(``status = "skipped"``) and left out of every average. So is, with
``strict=False`` (the ``granperc`` command's default), a file that cannot be read as a state (damaged, not a
state, invalid: the reason names the problem), and, unless
``allow_partial=True``, a partial state (metadata ``partial``: a check run
stopped at ``maxSteps``, not a result). :func:`screen_states` checks a list
of files cheaply before an analysis (unreadable, partial, the same file
twice, the system size of each).

Cost: one graph build, one percolation and one cluster pass per state
(see those modules); ``jobs > 1`` spreads states over processes.
"""

from __future__ import annotations

import os
from typing import Iterable, List, Optional, Sequence

import numpy as np

from .clusters import SPANNING_SAMPLE_DEFAULT, SeededClusters
from .errors import GranpercError, UndefinedError
from .graph import TripletGraph, check_r_grid
from .percolation import Percolation
from .progress import Progress
from .state import AXIS_NAMES, State, coerce_state, peek_state
from .stress import JAM_RATIO
from .errors import StateError

__all__ = ["EnsembleAnalysis", "analyze_one", "load_checked", "screen_states", "Screen", "CURVE_NAMES",
           "PARTIAL_NOTE"]

#: Why a partial state is skipped (the note of its row in the r_span table).
PARTIAL_NOTE = ("partial state (meta partial: a check run stopped at maxSteps, not a result; "
                "--allow-partial analyses it)")

#: Curves averaged over states (each gets a ``_se`` column).
CURVE_NAMES = ("P", "S", "Fbar", "Rg", "N")


def _resolve(source):
    """A State from a State, a path, or a zero-argument callable returning a State."""
    if isinstance(source, State) or isinstance(source, (str, os.PathLike)):
        return coerce_state(source)
    if callable(source):
        st = source()
        if not isinstance(st, State):
            raise GranpercError(f"ensemble: a state factory returned {type(st).__name__}, not a State")
        return st
    raise GranpercError(f"ensemble: cannot analyse a {type(source).__name__} "
                        "(give States, paths to .npz state files, or callables returning States)")


def _strip_path(msg, source):
    """A StateError message without its leading ``path: `` (the name is shown beside it)."""
    if isinstance(source, (str, os.PathLike)):
        prefix = os.fspath(source) + ": "
        if msg.startswith(prefix):
            return msg[len(prefix):]
    return msg


def load_checked(source, strict=True, allow_partial=False):
    """Resolve one source to a usable state: ``(State, "")`` or ``(None, why)``.

    Parameters
    ----------
    source : State, path or callable
        What :class:`EnsembleAnalysis` accepts.
    strict : bool
        Raise the :class:`~granperc.errors.StateError` of an unreadable or
        invalid file (default) instead of returning it as the reason to skip it.
    allow_partial : bool
        Use partial states (metadata ``partial``) instead of skipping them.
    """
    try:
        st = _resolve(source)
    except StateError as exc:
        if strict:
            raise
        return None, _strip_path(str(exc), source)
    if not allow_partial and isinstance(st.meta, dict) and st.meta.get("partial"):
        if strict:
            raise StateError(f"{_name(source, 0)}: {PARTIAL_NOTE}")
        return None, PARTIAL_NOTE
    return st, ""


class Screen:
    """What :func:`screen_states` found in a list of state files.

    Attributes
    ----------
    usable : list of str
        Files that read as complete states (in input order).
    skipped : list of (str, str)
        (file, reason): unreadable or invalid files, and partial states.
    duplicates : list of list of str
        Groups of inputs with identical content (the same file named twice,
        or a copy of it).
    sizes : dict
        file -> (L, source): the system size recorded in the metadata
        ("meta", see :func:`_meta_size`) or the box size along the first
        percolation axis ("box").
    """

    def __init__(self):
        self.usable, self.skipped, self.duplicates, self.sizes = [], [], [], {}

    def recorded_sizes(self):
        """Distinct recorded (metadata) system sizes of the usable states, sorted."""
        return sorted({L for L, src in self.sizes.values() if src == "meta"})

    def box_size_spread(self):
        """(min, max) of the box-size estimates of L of the usable states without a recorded L, or None."""
        vals = [L for L, src in self.sizes.values() if src == "box"]
        return (min(vals), max(vals)) if vals else None


def screen_states(paths, strict=False, allow_partial=False) -> Screen:
    """Check state files before an ensemble analysis, reading only their small fields.

    O(n) cheap reads (:func:`granperc.state.peek_state`: metadata and box)
    plus one SHA-1 of each file's bytes (for duplicates).

    Raises
    ------
    StateError
        With ``strict``, at the first unreadable file or partial state.
    """
    import hashlib

    out = Screen()
    by_hash = {}
    for p in paths:
        p = os.fspath(p)
        try:
            info = peek_state(p)
        except StateError as exc:
            if strict:
                raise
            out.skipped.append((p, _strip_path(str(exc), p)))
            continue
        if info["meta"].get("partial") and not allow_partial:
            if strict:
                raise StateError(f"{p}: {PARTIAL_NOTE}")
            out.skipped.append((p, PARTIAL_NOTE))
            continue
        h = hashlib.sha1()
        with open(p, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        by_hash.setdefault(h.hexdigest(), []).append(p)
        out.usable.append(p)
        L = _meta_size(info["meta"])
        if L is not None:
            out.sizes[p] = (L, "meta")
        elif info["perc_axes"]:
            out.sizes[p] = (float(info["box_size"][info["perc_axes"][0]]), "box")
    out.duplicates = [g for g in by_hash.values() if len(g) > 1]
    return out


def analyze_one(source, r=None, seed_fraction=0.1, seed=0, clusters=True, weight="fn",
                spanning_sample=SPANNING_SAMPLE_DEFAULT, threads="auto", strict=True,
                allow_partial=False) -> dict:
    """Analyse one configuration; return a small, picklable dict of results.

    Keys: ``status`` ("ok", "nonperc" or "skipped"), ``note``, ``r_span``
    {axis: float}, ``notes`` {axis: str}, ``defined`` {axis: bool} (not for
    "skipped"), ``percolates`` (n_r,) bool, and
    for "ok"/"nonperc" with ``clusters``: ``S, S_num, S_den, Fbar, Rg, N``
    (n_r,) float, ``n_contacts``, ``n_grains``.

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
        return {"status": "skipped", "note": why, "r_span": {}, "notes": {}, "percolates": np.zeros(len(r), bool),
                "meta_L": None, "p_contact": None, "perc_axes": []}
    out = {"status": "ok", "note": "", "r_span": {}, "notes": {}, "n_grains": st.n_grains,
           "n_contacts": st.n_contacts, "percolates": np.zeros(len(r), dtype=bool),
           "meta_L": _meta_size(st.meta), "p_contact": _finite_or_none(st.meta.get("p_contact")),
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


def _finite_or_none(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if np.isfinite(v) else None


def _task(args):
    idx, source, kw = args
    return idx, analyze_one(source, **kw)


def _mean_se(stack):
    """Mean and standard error (ddof=1) over axis 0, ignoring NaN; n per column."""
    n = np.count_nonzero(np.isfinite(stack), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        total = np.nansum(stack, axis=0)
        mean = np.where(n > 0, total / np.maximum(n, 1), np.nan)
        dev = np.where(np.isfinite(stack), stack - mean[None, :], 0.0)
        var = np.where(n > 1, np.sum(dev * dev, axis=0) / np.maximum(n - 1, 1), np.nan)
        se = np.sqrt(var) / np.sqrt(np.maximum(n, 1))
    return mean, np.where(n > 1, se, np.nan), n


class EnsembleAnalysis:
    """Percolation and cluster curves averaged over an ensemble of states.

    Parameters
    ----------
    r : array_like, optional
        Linearity grid (default 0, 0.01, ..., 1).
    seed_fraction : float or "all"
        Seed fraction of :class:`~granperc.clusters.SeededClusters`.
    seed : int
        Base seed; state ``i`` (in input order) uses ``seed + i``, so
        results do not depend on ``jobs``.
    jobs : int
        Worker processes (``concurrent.futures.ProcessPoolExecutor``); 1
        runs in this process.
    clusters : bool
        Compute the cluster curves (False: P and r_span only, much faster).
    spanning_sample : int or "all"
        Passed to :class:`~granperc.clusters.SeededClusters` (default 64).
    weight : {"fn", "dfn"}
        Contact force (``"dfn"``: point-force variant).
    progress : bool or None
        Progress bar on stderr (None: only when stderr is a terminal).
    strict : bool
        Stop at the first file that is not a readable state (raise its
        :class:`~granperc.errors.StateError`; default) instead of skipping
        it and reporting it in :attr:`skipped` (``strict=False``, what the
        ``granperc`` command does unless ``--strict``).
    allow_partial : bool
        Analyse partial states (metadata ``partial``) instead of skipping them.

    Attributes (after :meth:`compute`)
    ----------------------------------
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
    skipped : list of (str, str)
        (state name, reason) of the skipped states.
    jammed : list of (str, float)
        (state name, p_contact) of the states whose metadata says their
        contact network carries less than :data:`granperc.stress.JAM_RATIO`
        of the imposed stress (corner-jammed walls; they are analysed, not
        skipped).
    n_states, n_used : int
        States given, and states that entered the averages.
    results : list of dict
        The per-state results of :func:`analyze_one` (input order).
    """

    def __init__(self, r=None, seed_fraction=0.1, seed=0, jobs=1, clusters=True,
                 spanning_sample=SPANNING_SAMPLE_DEFAULT, weight="fn", progress=None, strict=True,
                 allow_partial=False):
        self.r = check_r_grid(r)
        self.strict, self.allow_partial = bool(strict), bool(allow_partial)
        self.seed_fraction = seed_fraction
        try:
            self.seed = int(seed)
            self.jobs = int(jobs)
        except (TypeError, ValueError):
            raise GranpercError(f"seed and jobs must be integers, got {seed!r}, {jobs!r}") from None
        if self.jobs < 1:
            raise GranpercError(f"jobs: must be >= 1, got {jobs}")
        self.clusters = bool(clusters)
        self.spanning_sample = spanning_sample
        self.weight = weight
        self.progress = progress
        if clusters:  # validate the cluster settings now, not in a worker
            SeededClusters(r=self.r, seed_fraction=seed_fraction, seed=self.seed, spanning_sample=spanning_sample)

    def compute(self, states: Iterable, names: Optional[Sequence[str]] = None) -> "EnsembleAnalysis":
        """Analyse every state (State, path or callable returning a State); return self.

        Raises
        ------
        StateError
            With ``strict``, if a path is missing or not a valid state file
            (else the file is skipped with the reason).
        UndefinedError
            If no state could be used (every one skipped).
        """
        sources = list(states)
        if not sources:
            raise GranpercError("ensemble: no states given")
        if names is None:
            names = [_name(s, i) for i, s in enumerate(sources)]
        names = [str(n) for n in names]
        if len(names) != len(sources):
            raise GranpercError(f"ensemble: {len(names)} names for {len(sources)} states")
        kw = dict(r=self.r, seed_fraction=self.seed_fraction, clusters=self.clusters,
                  weight=self.weight, spanning_sample=self.spanning_sample, strict=self.strict,
                  allow_partial=self.allow_partial)
        # one process per state: threads inside a single process, never both
        kw["threads"] = "auto" if self.jobs == 1 or len(sources) == 1 else 1
        tasks = [(i, s, dict(kw, seed=self.seed + i)) for i, s in enumerate(sources)]
        results: List[Optional[dict]] = [None] * len(tasks)
        bar = Progress(len(tasks), desc="states", enabled=self.progress)
        try:
            if self.jobs == 1 or len(tasks) == 1:
                for t in tasks:
                    i, res = _task(t)
                    results[i] = res
                    bar.update()
            else:
                from concurrent.futures import ProcessPoolExecutor, as_completed

                with ProcessPoolExecutor(max_workers=min(self.jobs, len(tasks))) as ex:
                    futures = [ex.submit(_task, t) for t in tasks]
                    try:
                        for fut in as_completed(futures):
                            i, res = fut.result()
                            results[i] = res
                            bar.update()
                    except BaseException:
                        for fut in futures:
                            fut.cancel()
                        raise
        finally:
            bar.close()
        self.results, self.names = results, names
        self._summarise()
        return self

    def _summarise(self):
        import pandas as pd

        rows, self.skipped = [], []
        used = []
        for name, res in zip(self.names, self.results):
            if res["status"] == "skipped":
                self.skipped.append((name, res["note"]))
                rows.append({"state": name, "axis": "", "r_span": np.nan, "note": res["note"], "status": "skipped"})
                continue
            used.append(res)
            for ax in res["perc_axes"]:
                rows.append({"state": name, "axis": AXIS_NAMES[ax], "r_span": res["r_span"].get(ax, np.nan),
                             "note": res["notes"].get(ax, ""), "status": res["status"]})
        self.rspan = pd.DataFrame(rows, columns=["state", "axis", "r_span", "note", "status"])
        self.jammed = [(name, res["p_contact"]) for name, res in zip(self.names, self.results)
                       if res.get("p_contact") is not None and res["p_contact"] < JAM_RATIO]
        self.n_states, self.n_used = len(self.results), len(used)
        if not used:
            why = "; ".join(f"{n}: {w}" for n, w in self.skipped[:3])
            raise UndefinedError(f"no state could be analysed ({why}{'; ...' if len(self.skipped) > 3 else ''})")
        self.used_results = used
        self.r_span_config = np.array([max([v for v in res["r_span"].values() if np.isfinite(v)], default=np.nan)
                                       for res in used])
        n_r = len(self.r)
        cols = {"r": self.r}
        perc = np.array([res["percolates"] for res in used], dtype=np.float64)
        n = len(used)
        P = perc.mean(axis=0)
        cols["P"], cols["P_se"] = P, np.sqrt(P * (1.0 - P) / n)
        for k in CURVE_NAMES[1:]:
            stack = np.array([res.get(k, np.full(n_r, np.nan)) for res in used], dtype=np.float64)
            cols[k], cols[k + "_se"], _ = _mean_se(stack)
        num = np.array([res.get("S_num", np.full(n_r, np.nan)) for res in used])
        den = np.array([res.get("S_den", np.full(n_r, np.nan)) for res in used])
        with np.errstate(invalid="ignore", divide="ignore"):
            dsum = np.nansum(den, axis=0)
            cols["S_pooled"] = np.where(dsum > 0, np.nansum(num, axis=0) / np.where(dsum > 0, dsum, 1), np.nan)
        cols["n"] = np.full(n_r, n, dtype=np.int64)
        self.curves = pd.DataFrame(cols)

    @property
    def n_nonperc(self) -> int:
        """Used configurations that percolate at no r >= 0."""
        return int(sum(res["status"] == "nonperc" for res in self.used_results))


def _meta_size(meta):
    """System size recorded by the producer: meta "L", else meta["params"]["L"] (YADE scenes), else None."""
    if not isinstance(meta, dict):
        return None
    for v in (meta.get("L"), (meta.get("params") or {}).get("L") if isinstance(meta.get("params"), dict) else None):
        try:
            if v is not None and np.isfinite(float(v)):
                return float(v)
        except (TypeError, ValueError):
            pass
    return None


def _name(source, i):
    if isinstance(source, (str, os.PathLike)):
        return os.fspath(source)
    if isinstance(source, State):
        nm = source.meta.get("name") if isinstance(source.meta, dict) else None
        return str(nm) if nm else f"state{i}"
    return f"state{i}"
