"""Ensembles: one loop over many states, with standard errors.

The pattern (MDAnalysis' ``AnalysisBase``): an :class:`Ensemble` subclass
says what to do *per state* (``_per_state``, a small picklable dict per
state) and how to *conclude* over the states (``_conclude``); the base owns
the rest, the same for every ensemble: resolving each source (a
:class:`~granperc.state.State`, a path, or a callable returning a state),
skipping bad and partial files (:func:`load_checked`), one process pool
(``jobs``), one progress bar, and one mean/standard-error helper
(:func:`mean_se`). Three ensembles use it:

* :class:`EnsembleAnalysis` -- exact percolation
  (:class:`granperc.analysis.percolation.Percolation`) and seeded cluster statistics
  (:class:`granperc.analysis.clusters.SeededClusters`) on one shared
  :class:`granperc.analysis.graph.TripletGraph` per state; over states, the curves
  of SPEC section 4 (Krishnaraj & Nott, PRL 124, 198002 (2020)):

  * P(r): the fraction of configurations percolating at r (any percolation
    axis), standard error sqrt(P (1 - P) / n) (binomial);
  * S(r), Fbar(r), Rg(r), N(r): the mean over configurations of each
    configuration's curve, standard error std / sqrt(n) (sample standard
    deviation, ddof = 1; n = configurations with a finite value at that r,
    so the SE is NaN where n < 2). ``S_pooled`` pools n(s) over
    configurations instead (sum of s^2 over sum of s).

  It owns its files: :meth:`EnsembleAnalysis.save` writes ``rspan.csv``,
  ``curves.csv``, the figures and ``run.json`` of a result directory and
  :meth:`EnsembleAnalysis.load` reads them back (``granperc fss`` reads its
  inputs through it).
* :class:`ForcePercolationEnsemble` -- P_F(F) and r_m(F)
  (:class:`granperc.analysis.forceperc.ForcePercolation`), ``forceperc.csv``.
* :class:`PackingEnsemble` -- solid fraction, coordination without
  rattlers and contact pressure (:class:`granperc.analysis.packing.PackingStats`,
  :class:`granperc.analysis.stress.ContactStress`), ``packing.csv`` and its summary.

A configuration whose contacts touch both boundaries of a percolation axis
but which has no spanning path even at r = 0 is *defined* and counts in P
as non-percolating (its r_span is NaN with the reason in the note). A
configuration for which percolation is undefined (no contacts, no contact
touching a boundary of any percolation axis: :class:`~granperc.errors.UndefinedError`)
is reported in :attr:`Ensemble.skipped` and in the r_span table
(``status = "skipped"``) and left out of every average. So is a partial
state (metadata ``partial``: a check run stopped at ``maxSteps``, not a
result) unless ``allow_partial=True``, and, with ``strict=False`` (the
``granperc`` command's default), a file that cannot be read as a state
(damaged, not a state, invalid: the reason names the problem); with
``strict=True`` (the library's default) such a file, or a partial state,
raises a :class:`~granperc.errors.StateError`. :func:`screen_states` checks
a list of files cheaply before an analysis (unreadable, partial, the same
file twice, the system size of each).

For every walled state with an imposed stress (metadata ``params.sigma``)
the analysis computes ``p_contact``: the contact network's Love-Weber
normal stress along the walled axes over sigma (:func:`contact_load_ratio`;
about 1 for a packing that carries the wall stress, below
:data:`granperc.analysis.stress.JAM_RATIO` for walls jammed at a corner).

Cost: one graph build, one percolation and one cluster pass per state
(see those modules); ``jobs > 1`` spreads states over processes.
"""

from __future__ import annotations

import os
from typing import Iterable, List, Optional, Sequence

import numpy as np

from .clusters import SPANNING_SAMPLE_DEFAULT, SeededClusters
from ..errors import GranpercError, UndefinedError
from ._compute import Compute, Result, check_r_grid
from .graph import TripletGraph
from .percolation import Percolation
from ..progress import progress_bar
from ..state import AXIS_NAMES, State, coerce_state, peek_state
from .stress import JAM_RATIO
from ..errors import StateError

__all__ = ["Ensemble", "EnsembleAnalysis", "ForcePercolationEnsemble", "PackingEnsemble", "analyze_one",
           "load_checked", "screen_states", "Screen", "mean_se", "contact_load_ratio", "CURVE_NAMES",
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

    def size_check(self, L_given=None):
        """Whether the states make one system size: (error or None, list of warnings).

        States whose metadata records different sizes are an error unless
        ``L_given`` names the one size to record; box-size estimates that
        differ by more than 10 % are a warning. Duplicates are a warning.
        """
        warnings = [f"the same state is given {len(g)} times (identical files: "
                    f"{', '.join(g[:3])}{', ...' if len(g) > 3 else ''}); each copy counts as a configuration"
                    for g in self.duplicates]
        if L_given is not None:
            return None, warnings
        rec = self.recorded_sizes()
        if len(rec) > 1:
            return (f"the states are of {len(rec)} different system sizes (metadata L = "
                    f"{', '.join(f'{v:g}' for v in rec[:6])}{', ...' if len(rec) > 6 else ''}): analyse each "
                    "size on its own, or give --L to record one size for all"), warnings
        spread = self.box_size_spread()
        if spread and spread[1] > 1.1 * spread[0]:
            warnings.append(f"the box sizes along the percolation axis differ from {spread[0]:.4g} to "
                            f"{spread[1]:.4g} (states without a recorded L): is this one system size? "
                            "(--L records one)")
        return None, warnings


def screen_states(paths, strict=False, allow_partial=False) -> Screen:
    """Check state files before an ensemble analysis, reading only their small fields.

    O(n) cheap reads (:func:`granperc.state.peek_state`: metadata and box)
    plus one SHA-1 of each file's bytes (for duplicates).

    Raises
    ------
    StateError
        With ``strict``, at the first unreadable file or partial state.
    """
    from ..provenance import sha1_file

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
        by_hash.setdefault(sha1_file(p), []).append(p)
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
    return _analyze_state(st, r, seed_fraction, seed, clusters, weight, spanning_sample, threads)


def _skipped(why, n_r):
    return {"status": "skipped", "note": why, "r_span": {}, "notes": {}, "percolates": np.zeros(n_r, bool),
            "meta_L": None, "p_contact": None, "perc_axes": []}


def _analyze_state(st, r, seed_fraction, seed, clusters, weight, spanning_sample, threads):
    """The per-state step of :class:`EnsembleAnalysis` (see :func:`analyze_one`)."""
    out = {"status": "ok", "note": "", "r_span": {}, "notes": {}, "n_grains": st.n_grains,
           "n_contacts": st.n_contacts, "percolates": np.zeros(len(r), dtype=bool),
           "meta_L": _meta_size(st.meta), "p_contact": contact_load_ratio(st),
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


def contact_load_ratio(st: State) -> Optional[float]:
    """p_contact: the network's normal stress along the walled axes over the imposed stress, or None.

    ``mean_a sigma_aa / sigma`` over the axes ``a`` that have walls, with
    sigma_aa the Love-Weber stress of the grains
    (:class:`granperc.analysis.stress.ContactStress`) and sigma the imposed stress
    of the scene (metadata ``params.sigma``; for iso2d, walled along x and
    y, it is the network pressure over sigma, the scene's own ``p_contact``).
    Without walls or an imposed stress: the metadata's ``p_contact`` if
    the producer wrote one, else None; None too where the stress is
    undefined. O(M).
    """
    meta = st.meta if isinstance(st.meta, dict) else {}
    params = meta.get("params")
    sigma = _finite_or_none(params.get("sigma")) if isinstance(params, dict) else None
    if not st.walls or not sigma or sigma <= 0:
        return _finite_or_none(meta.get("p_contact"))
    from .stress import ContactStress

    try:
        t = ContactStress().compute(st).tensor
    except UndefinedError:
        return None
    axes = sorted({w.axis for w in st.walls})
    return _finite_or_none(np.mean([t[a, a] for a in axes]) / sigma)


def _finite_or_none(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if np.isfinite(v) else None


def mean_se(stack):
    """Mean and standard error (ddof=1) over axis 0, ignoring NaN; n per column.

    Parameters
    ----------
    stack : (n_states, k) float
        One row per state; NaN where a state has no value.

    Returns
    -------
    mean, se : (k,) float
        Mean of the finite values, and sample standard deviation / sqrt(n)
        (NaN where fewer than 2 values).
    n : (k,) int
        Finite values per column. O(n_states k).
    """
    stack = np.asarray(stack, dtype=np.float64)
    n = np.count_nonzero(np.isfinite(stack), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        total = np.nansum(stack, axis=0)
        mean = np.where(n > 0, total / np.maximum(n, 1), np.nan)
        dev = np.where(np.isfinite(stack), stack - mean[None, :], 0.0)
        var = np.where(n > 1, np.sum(dev * dev, axis=0) / np.maximum(n - 1, 1), np.nan)
        se = np.sqrt(var) / np.sqrt(np.maximum(n, 1))
    return mean, np.where(n > 1, se, np.nan), n


#: The former private name of :func:`mean_se`.
_mean_se = mean_se


def _task(args):
    """One state in a worker: resolve it (skipping bad/partial files), then the ensemble's step."""
    ens, idx, source = args
    st, why = load_checked(source, strict=ens.strict, allow_partial=ens.allow_partial)
    if st is None:
        return idx, ens._skipped_result(why)
    return idx, ens._per_state(st, idx)


def _chunk_task(args):
    """A chunk of states in one Dask task: [(index, result)] (see :meth:`Ensemble.compute`)."""
    ens, items = args
    return [_task((ens, i, src)) for i, src in items]


def chunk_size(n_tasks: int, workers: int) -> int:
    """States per engine task: about 8 tasks per worker (so the last ones balance), 1 to 64 states each.

    A task costs the engine a few milliseconds (scheduling, pickling, the
    store's transaction); 64 states of the smallest graphs take about 0.1 s.
    """
    return max(1, min(64, -(-n_tasks // (8 * max(1, workers)))))


class Ensemble(Compute):
    """Base of the ensembles: prepare, one step per state, conclude; one loop, pool and progress bar.

    Subclasses set their settings in ``__init__`` (calling this one) and
    implement :meth:`_per_state` (one state -> a small picklable dict with
    at least ``status`` and ``note``; ``status = "skipped"`` leaves it out)
    and :meth:`_conclude` (over :attr:`results`); :meth:`_prepare` is
    optional.

    Parameters
    ----------
    jobs : int
        Workers: 1 runs in this process; > 1 runs the states as Dask tasks
        on the campaign engine's cluster (:func:`granperc.campaign.engine.make_cluster`:
        a LocalCluster of ``jobs`` single-threaded worker processes unless
        ``cluster`` says otherwise), in chunks of :func:`chunk_size` states.
    cluster : str or None
        The engine's cluster: None (local when ``jobs > 1``), ``"local"``,
        ``"slurm"``, ``"pbs"`` or ``"tcp://HOST:PORT"``; ``jobs`` workers.
    cluster_options : dict or None
        Options of ``make_cluster`` (queue, account, walltime, memory,
        cores_per_job for the batch systems).
    progress : bool or None
        Progress on stderr (:func:`granperc.progress.progress_bar`: a tqdm bar
        on a terminal, plain lines elsewhere for loops over 2 s; False: none).
    strict : bool
        Stop at the first file that is not a readable state (raise its
        :class:`~granperc.errors.StateError`; default) instead of skipping
        it and reporting it in :attr:`skipped` (``strict=False``, what the
        ``granperc`` command does unless ``--strict``).
    allow_partial : bool
        Use partial states (metadata ``partial``) instead of skipping them.

    Attributes (after :meth:`compute`)
    ----------------------------------
    results : list of dict
        The per-state results (input order).
    names : list of str
        The states' names (paths, or ``state<i>``).
    skipped : list of (str, str)
        (state name, reason) of the skipped states.
    n_states, n_used : int
        States given, and states that entered the averages.
    """

    results = Result("list of dict: the per-state results (input order).")
    names = Result("list of str: the states' names (paths, or state<i>).")
    skipped = Result("list of (str, str): (state name, reason) of the skipped states.")
    n_states = Result("int: states given.")
    n_used = Result("int: states that entered the averages.")

    #: Label of the progress bar.
    progress_label = "states"

    def __init__(self, jobs=1, progress=None, strict=True, allow_partial=False, cluster=None, cluster_options=None):
        try:
            self.jobs = int(jobs)
        except (TypeError, ValueError):
            raise GranpercError(f"jobs must be an integer, got {jobs!r}") from None
        if self.jobs < 1:
            raise GranpercError(f"jobs: must be >= 1, got {jobs}")
        self.progress = progress
        self.strict, self.allow_partial = bool(strict), bool(allow_partial)
        self.cluster = None if cluster is None else str(cluster)
        self.cluster_options = dict(cluster_options or {})

    # ------------------------------------------------------------ hooks
    def _prepare(self, n_states: int) -> None:
        """Called once before the loop (in this process) with the number of states."""

    def _per_state(self, state: State, index: int) -> dict:
        """The step of one state (runs in a worker process when ``jobs > 1``)."""
        raise NotImplementedError

    def _conclude(self) -> None:
        """Called once after the loop: averages over :attr:`results`."""
        raise NotImplementedError

    def _skipped_result(self, why: str) -> dict:
        """The result of a state skipped before its step (unreadable or partial)."""
        return {"status": "skipped", "note": why}

    # ------------------------------------------------------------- loop
    def compute(self, states: Iterable, names: Optional[Sequence[str]] = None, store=None) -> "Ensemble":
        """Run the step on every state (State, path or callable returning a State), then conclude; return self.

        ``store`` (a :class:`granperc.campaign.ledger.ResultStore`) keeps
        each state's result as it ends and gives back those of an earlier,
        interrupted run with the same settings and names, which are not
        computed again. Results do not depend on ``jobs``, the cluster or
        the store (each state's step depends on its index only).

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
        self._clear_results()
        self._parallel = self.cluster is not None or not (self.jobs == 1 or len(sources) == 1)
        self._prepare(len(sources))
        results: List[Optional[dict]] = [None] * len(sources)
        if store is not None:
            for i, res in store.load(names).items():
                results[i] = res
        todo = [i for i, r in enumerate(results) if r is None]
        bar = progress_bar(len(sources), desc=self.progress_label, enabled=self.progress)
        bar.update(len(sources) - len(todo))
        try:
            if not self._parallel:
                # the store gets the results a chunk at a time (one transaction each, as on the engine);
                # the last, partial chunk is stored even when the loop is interrupted
                pending, per_put = [], chunk_size(len(todo), 1)
                try:
                    for i in todo:
                        _, res = _task((self, i, sources[i]))
                        results[i] = res
                        pending.append((i, names[i], res))
                        if store is not None and len(pending) >= per_put:
                            store.put(pending)
                            pending = []
                        bar.update()
                finally:
                    if store is not None and pending:
                        store.put(pending)
            elif todo:
                self._compute_on_engine(sources, names, todo, results, bar, store)
        finally:
            bar.close()
        return self.conclude_results(results, names)

    def _compute_on_engine(self, sources, names, todo, results, bar, store):
        """The states ``todo`` as chunked Dask tasks on the campaign engine's cluster (see ``jobs``)."""
        from ..campaign.engine import close_client, make_cluster, map_tasks

        chunk = chunk_size(len(todo), self.jobs)
        chunks = [[(i, sources[i]) for i in todo[k:k + chunk]] for k in range(0, len(todo), chunk)]
        client = make_cluster(self.cluster or "local", self.jobs, **self.cluster_options)
        try:
            def done(_, pairs):
                for i, res in pairs:
                    results[i] = res
                if store is not None:
                    store.put([(i, names[i], res) for i, res in pairs])
                bar.update(len(pairs))

            map_tasks(client, _chunk_task, [(self, c) for c in chunks], done, name=self.progress_label)
        finally:
            close_client(client)

    def conclude_results(self, results: Sequence[dict], names: Sequence[str]) -> "Ensemble":
        """Conclude over per-state results computed elsewhere (one per state, input order); return self.

        The one aggregation path: :meth:`compute` ends here, and so does a
        campaign (``granperc campaign report``), whose per-state results are
        the dicts of :meth:`_per_state` (for :class:`EnsembleAnalysis`,
        :func:`analyze_one`) computed as separate tasks. Sets :attr:`results`,
        :attr:`names`, :attr:`skipped`, :attr:`n_states`, :attr:`n_used`, then
        the subclass's conclusions.

        Raises
        ------
        GranpercError
            If names and results differ in number, or none is given.
        UndefinedError
            If no state could be used (every one skipped).
        """
        results, names = list(results), [str(n) for n in names]
        if not results:
            raise GranpercError("ensemble: no states given")
        if len(names) != len(results):
            raise GranpercError(f"ensemble: {len(names)} names for {len(results)} states")
        self.results, self.names = results, names
        self.skipped = [(n, r["note"]) for n, r in zip(names, results) if r["status"] == "skipped"]
        self.n_states = len(results)
        self.n_used = self.n_states - len(self.skipped)
        if not self.n_used:
            why = "; ".join(f"{n}: {w}" for n, w in self.skipped[:3])
            raise UndefinedError(f"no state could be analysed ({why}{'; ...' if len(self.skipped) > 3 else ''})")
        self._conclude()
        return self

    def __getstate__(self):  # a worker needs the settings, not earlier results
        return self._settings_dict()


class EnsembleAnalysis(Ensemble):
    """Percolation and cluster curves averaged over an ensemble of states.

    Parameters
    ----------
    r : array_like, optional
        Linearity grid (default 0, 0.01, ..., 1).
    seed_fraction : float or "all"
        Seed fraction of :class:`~granperc.analysis.clusters.SeededClusters`.
    seed : int
        Base seed; state ``i`` (in input order) uses ``seed + i``, so
        results do not depend on ``jobs``.
    jobs, progress, strict, allow_partial, cluster, cluster_options
        See :class:`Ensemble`.
    clusters : bool
        Compute the cluster curves (False: P and r_span only, much faster).
    spanning_sample : int or "all"
        Passed to :class:`~granperc.analysis.clusters.SeededClusters` (default 64).
    weight : {"fn", "dfn"}
        Contact force (``"dfn"``: point-force variant).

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

    def __init__(self, r=None, seed_fraction=0.1, seed=0, jobs=1, clusters=True,
                 spanning_sample=SPANNING_SAMPLE_DEFAULT, weight="fn", progress=None, strict=True,
                 allow_partial=False, cluster=None, cluster_options=None):
        super().__init__(jobs=jobs, progress=progress, strict=strict, allow_partial=allow_partial, cluster=cluster,
                         cluster_options=cluster_options)
        self.r = check_r_grid(r)
        self.seed_fraction = seed_fraction
        try:
            self.seed = int(seed)
        except (TypeError, ValueError):
            raise GranpercError(f"seed and jobs must be integers, got {seed!r}, {jobs!r}") from None
        self.clusters = bool(clusters)
        self.spanning_sample = spanning_sample
        self.weight = weight
        if clusters:  # validate the cluster settings now, not in a worker
            SeededClusters(r=self.r, seed_fraction=seed_fraction, seed=self.seed, spanning_sample=spanning_sample)

    def _skipped_result(self, why):
        return _skipped(why, len(self.r))

    def _per_state(self, st, index):
        # one process per state: threads inside a single process, never both
        threads = 1 if self._parallel else "auto"
        return _analyze_state(st, self.r, self.seed_fraction, self.seed + index, self.clusters, self.weight,
                              self.spanning_sample, threads)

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


class ForcePercolationEnsemble(Ensemble):
    """Force percolation over an ensemble: P_F(F) and the mean r_m(F) with standard errors.

    Per state :class:`granperc.analysis.forceperc.ForcePercolation` at the force cuts
    ``F``; over states P_F(F) = fraction of states whose subnetwork
    F_n >= F spans (binomial standard error) and r_m(F) = mean over the
    states where it spans (:func:`mean_se`).

    Parameters
    ----------
    F : array_like
        Force cuts in units of the state's mean force.
    weight : {"fn", "dfn"}
        Contact force.
    jobs, progress, strict, allow_partial, cluster, cluster_options
        See :class:`Ensemble`.

    Attributes (after :meth:`compute`)
    ----------------------------------
    table : pandas.DataFrame
        Columns F, P_F, P_F_se, r_m, r_m_se, n_r_m (states with a spanning
        path at F), n (states used).
    """

    progress_label = "states"

    def __init__(self, F, weight="fn", jobs=1, progress=None, strict=True, allow_partial=False, cluster=None,
                 cluster_options=None):
        super().__init__(jobs=jobs, progress=progress, strict=strict, allow_partial=allow_partial, cluster=cluster,
                         cluster_options=cluster_options)
        self.F = np.asarray(F, dtype=np.float64).reshape(-1)
        self.weight = weight

    def _per_state(self, st, index):
        from .forceperc import ForcePercolation

        try:
            fp = ForcePercolation(F=self.F, weight=self.weight).compute(st)
        except UndefinedError as exc:
            return {"status": "skipped", "note": str(exc)}
        return {"status": "ok", "note": "", "percolates": np.asarray(fp.percolates, dtype=bool),
                "r_m": np.asarray(fp.r_m, dtype=np.float64)}

    def _conclude(self):
        import pandas as pd

        used = [r for r in self.results if r["status"] != "skipped"]
        perc = np.array([u["percolates"] for u in used], dtype=np.float64)
        n = len(used)
        P = perc.mean(axis=0)
        rm_mean, rm_se, cnt = mean_se(np.array([u["r_m"] for u in used], dtype=np.float64))
        self.table = pd.DataFrame({"F": self.F, "P_F": P, "P_F_se": np.sqrt(P * (1 - P) / n), "r_m": rm_mean,
                                   "r_m_se": rm_se, "n_r_m": cnt, "n": n})

    def save(self, outdir, inputs=(), **extra) -> list:
        """Write forceperc.csv, force_percolation.png and run.json into ``outdir``; return the figure names."""
        from .. import plot
        from ..provenance import write_run_json

        t = self.table
        t.to_csv(os.path.join(outdir, "forceperc.csv"), index=False)
        ax = plot.plot_force_percolation(t["F"], t["P_F"], t["r_m"], P_F_se=t["P_F_se"], r_m_se=t["r_m_se"])
        plot.savefig(ax, os.path.join(outdir, "force_percolation.png"))
        write_run_json(outdir, inputs, n_states=self.n_states, n_used=self.n_used, weight=self.weight,
                       skipped=[{"state": n, "why": w} for n, w in self.skipped],
                       figures=["force_percolation.png"], **extra)
        return ["force_percolation.png"]


class PackingEnsemble(Ensemble):
    """Packing figures per state and over the ensemble: solid fraction, coordination, contact pressure.

    Per state :class:`granperc.analysis.packing.PackingStats` (rattlers: fewer than
    ``min_contacts`` force-bearing contacts, removed iteratively) and the
    Love-Weber pressure of :class:`granperc.analysis.stress.ContactStress`; over
    states the mean, sample standard deviation and standard error of each
    column.

    Attributes (after :meth:`compute`)
    ----------------------------------
    table : pandas.DataFrame
        One row per used state: state, n_grains, fraction, z, z_all,
        rattler_fraction, pressure.
    summary : pandas.DataFrame
        Index: the numeric columns; columns mean, sd, se.
    """

    COLUMNS = ("state", "n_grains", "fraction", "z", "z_all", "rattler_fraction", "pressure")

    def __init__(self, min_contacts=2, jobs=1, progress=None, strict=True, allow_partial=False, cluster=None,
                 cluster_options=None):
        super().__init__(jobs=jobs, progress=progress, strict=strict, allow_partial=allow_partial, cluster=cluster,
                         cluster_options=cluster_options)
        from .packing import PackingStats

        self.min_contacts = min_contacts
        PackingStats(min_contacts=min_contacts)  # validate now

    def _per_state(self, st, index):
        from .packing import PackingStats
        from .stress import ContactStress

        row = dict(PackingStats(min_contacts=self.min_contacts).compute(st).as_dict())
        row["pressure"] = ContactStress().compute(st).pressure
        return {"status": "ok", "note": "", "row": row}

    def _conclude(self):
        import pandas as pd

        rows = [dict(r["row"], state=n) for n, r in zip(self.names, self.results) if r["status"] != "skipped"]
        self.table = pd.DataFrame(rows, columns=list(self.COLUMNS))
        num = self.table.drop(columns="state")
        self.summary = pd.DataFrame({"mean": num.mean(), "sd": num.std(ddof=1),
                                     "se": num.std(ddof=1) / np.sqrt(len(num))})

    def save(self, outdir, inputs=(), **extra) -> None:
        """Write packing.csv, packing_summary.csv and run.json into ``outdir``."""
        from ..provenance import write_run_json

        self.table.to_csv(os.path.join(outdir, "packing.csv"), index=False)
        self.summary.to_csv(os.path.join(outdir, "packing_summary.csv"), index_label="quantity")
        write_run_json(outdir, inputs, min_contacts=self.min_contacts,
                       skipped=[{"state": n, "why": w} for n, w in self.skipped], **extra)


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
