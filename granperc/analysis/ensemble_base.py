"""The loop of every ensemble: prepare, one step per state, conclude; where the steps run; mean and standard error.

The pattern (MDAnalysis' ``AnalysisBase``): an :class:`Ensemble` subclass
says what to do *per state* (``_per_state``, a small picklable dict per
state) and how to *conclude* over the states (``_conclude``); the base owns
the rest, the same for every ensemble: resolving each source and skipping
bad and partial files (:func:`granperc.analysis.screening.load_checked`),
one loop over the states on one :class:`Executor` (in this process, or as
chunked Dask tasks on a cluster of :func:`granperc.parallel.make_cluster`),
an optional result store that an interrupted run continues from, one
progress bar, and one mean/standard-error helper (:func:`mean_se`).
"""

from __future__ import annotations

from typing import Iterable, List, Optional, Sequence

import numpy as np

from ..errors import GranpercError, UndefinedError
from ..progress import progress_bar
from ..state import State
from ._compute import Compute, Result
from .screening import load_checked, source_name

__all__ = ["Ensemble", "Executor", "mean_se", "chunk_size"]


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


def chunk_size(n_tasks: int, workers: int) -> int:
    """States per engine task: about 8 tasks per worker (so the last ones balance), 1 to 64 states each.

    A task costs the engine a few milliseconds (scheduling, pickling, the
    store's transaction); 64 states of the smallest graphs take about 0.1 s.
    """
    return max(1, min(64, -(-n_tasks // (8 * max(1, workers)))))


class Executor:
    """Where the states of an ensemble run: in this process, or as Dask tasks on a cluster.

    Plain settings (picklable); the cluster is started by :meth:`map` and
    closed when it returns.

    Parameters
    ----------
    workers : int
        1 runs the states in this process; more runs them as Dask tasks on
        a cluster of :func:`granperc.parallel.make_cluster` (a LocalCluster
        of ``workers`` single-threaded worker processes unless ``cluster``
        says otherwise).
    cluster : str or None
        None (local when ``workers > 1``), ``"local"``, ``"slurm"``,
        ``"pbs"`` or ``"tcp://HOST:PORT"``: with a cluster the states always
        run as Dask tasks.
    options : dict or None
        Options of ``make_cluster`` (queue, account, walltime, memory,
        cores_per_job for the batch systems).
    name : str
        The name of ``workers`` in the one-line errors (``jobs`` for the
        ensembles' and the command line's ``--jobs``).

    Raises
    ------
    GranpercError
        ``workers`` not an integer >= 1.
    """

    def __init__(self, workers=1, cluster=None, options=None, name="workers"):
        try:
            self.workers = int(workers)
        except (TypeError, ValueError):
            raise GranpercError(f"{name} must be an integer, got {workers!r}") from None
        if self.workers < 1:
            raise GranpercError(f"{name}: must be >= 1, got {workers}")
        self.cluster = None if cluster is None else str(cluster)
        self.options = dict(options or {})

    def __repr__(self):
        return f"Executor(workers={self.workers}, cluster={self.cluster!r})"

    def check(self) -> "Executor":
        """Refuse an unknown cluster kind (or a batch system without dask-jobqueue) now, in one line; return self."""
        if self.cluster is not None:
            from ..parallel import check_cluster_kind

            check_cluster_kind(self.cluster)
        return self

    def parallel(self, n_items: int) -> bool:
        """Whether ``n_items`` run as Dask tasks (a cluster is named, or several workers for several items)."""
        return self.cluster is not None or not (self.workers == 1 or n_items == 1)

    def chunk(self, n_items: int) -> int:
        """Items per task (:func:`chunk_size`) of ``n_items`` run on this executor."""
        return chunk_size(n_items, self.workers if self.parallel(n_items) else 1)

    def map(self, fn, items: Sequence, on_done, name: str = "task", parallel: Optional[bool] = None) -> None:
        """``fn(item)`` for every item; ``on_done(i, result)`` as each ends.

        In this process in order, or (``parallel``, default
        :meth:`parallel` of the items) as Dask tasks on a cluster started
        here and closed on return (:func:`granperc.parallel.map_tasks`:
        results in completion order; an exception or KeyboardInterrupt
        cancels the rest and is raised).
        """
        if not (self.parallel(len(items)) if parallel is None else parallel):
            for i, item in enumerate(items):
                on_done(i, fn(item))
            return
        from ..parallel import close_client, make_cluster, map_tasks

        client = make_cluster(self.cluster or "local", self.workers, **self.options)
        try:
            map_tasks(client, fn, items, on_done, name=name)
        finally:
            close_client(client)


#: The executor of ``executor=None``: the states in this process.
SERIAL = Executor()


def _task(args):
    """One state in a worker: resolve it (skipping bad/partial files), then the ensemble's step."""
    ens, idx, source = args
    st, why = load_checked(source, strict=ens.strict, allow_partial=ens.allow_partial)
    if st is None:
        return idx, ens._skipped_result(why)
    return idx, ens._per_state(st, idx)


def _chunk_task(args):
    """A chunk of states in one task: [(index, result)] (see :meth:`Ensemble.compute`)."""
    ens, items = args
    return [_task((ens, i, src)) for i, src in items]


class Ensemble(Compute):
    """Base of the ensembles: prepare, one step per state, conclude; one loop, executor and progress bar.

    Subclasses set their settings in ``__init__`` (calling this one) and
    implement :meth:`_per_state` (one state -> a small picklable dict with
    at least ``status`` and ``note``; ``status = "skipped"`` leaves it out)
    and :meth:`_conclude` (over :attr:`results`); :meth:`_prepare` is
    optional.

    Parameters
    ----------
    executor : Executor or None
        Where the states run (None: in this process, unless ``jobs`` or
        ``cluster`` say otherwise).
    jobs, cluster, cluster_options
        The executor as three settings (:class:`Executor`'s ``workers``,
        ``cluster`` and ``options``), for a call without ``executor``:
        ``jobs > 1`` or a cluster runs the states as Dask tasks in chunks of
        :func:`chunk_size` states.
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

    def __init__(self, jobs=1, progress=None, strict=True, allow_partial=False, cluster=None, cluster_options=None,
                 executor=None):
        if executor is None:
            executor = Executor(jobs, cluster, cluster_options, name="jobs")
        elif not isinstance(executor, Executor):
            raise GranpercError(f"executor must be a granperc Executor, got {type(executor).__name__}")
        self.executor = executor
        self.progress = progress
        self.strict, self.allow_partial = bool(strict), bool(allow_partial)

    @property
    def jobs(self) -> int:
        """Workers of the executor."""
        return self.executor.workers

    @property
    def cluster(self):
        """Cluster kind of the executor (None: local when ``jobs > 1``)."""
        return self.executor.cluster

    @property
    def cluster_options(self) -> dict:
        """Options of the executor's cluster."""
        return self.executor.options

    # ------------------------------------------------------------ hooks
    def _prepare(self, n_states: int) -> None:
        """Called once before the loop (in this process) with the number of states."""

    def _per_state(self, state: State, index: int) -> dict:
        """The step of one state (runs in a worker process when the executor is parallel)."""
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
        computed again. Results do not depend on the executor or the store
        (each state's step depends on its index only).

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
            names = [source_name(s, i) for i, s in enumerate(sources)]
        names = [str(n) for n in names]
        if len(names) != len(sources):
            raise GranpercError(f"ensemble: {len(names)} names for {len(sources)} states")
        self._clear_results()
        self._parallel = self.executor.parallel(len(sources))
        self._prepare(len(sources))
        results: List[Optional[dict]] = [None] * len(sources)
        if store is not None:
            for i, res in store.load(names).items():
                results[i] = res
        todo = [i for i, r in enumerate(results) if r is None]
        bar = progress_bar(len(sources), desc=self.progress_label, enabled=self.progress)
        bar.update(len(sources) - len(todo))
        # one loop: chunks of states as tasks (one state each in this process, so that the bar moves per
        # state); the store gets the results a chunk at a time (one transaction each), and the last, partial
        # chunk is stored even when the loop is interrupted
        per_task = chunk_size(len(todo), self.jobs) if self._parallel else 1
        per_put = chunk_size(len(todo), self.jobs if self._parallel else 1)
        tasks = [(self, [(i, sources[i]) for i in todo[k:k + per_task]]) for k in range(0, len(todo), per_task)]
        pending = []

        def done(_, pairs):
            for i, res in pairs:
                results[i] = res
                pending.append((i, names[i], res))
            if store is not None and len(pending) >= per_put:
                store.put(pending)
                pending.clear()
            bar.update(len(pairs))

        try:
            try:
                if tasks:
                    self.executor.map(_chunk_task, tasks, done, name=self.progress_label, parallel=self._parallel)
            finally:
                if store is not None and pending:
                    store.put(pending)
        finally:
            bar.close()
        return self.conclude_results(results, names)

    def conclude_results(self, results: Sequence[dict], names: Sequence[str]) -> "Ensemble":
        """Conclude over per-state results computed elsewhere (one per state, input order); return self.

        The one aggregation path: :meth:`compute` ends here, and so does a
        campaign (``granperc campaign report``), whose per-state results are
        the dicts of :meth:`_per_state` (for
        :class:`~granperc.analysis.ensemble_analysis.EnsembleAnalysis`,
        :func:`~granperc.analysis.ensemble_analysis.analyze_one`) computed as
        separate tasks. Sets :attr:`results`, :attr:`names`, :attr:`skipped`,
        :attr:`n_states`, :attr:`n_used`, then the subclass's conclusions.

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
