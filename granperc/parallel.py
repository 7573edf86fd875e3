"""The Dask plumbing every parallel run of granperc shares: worker environment, malloc tuning, clusters, tasks.

:func:`make_cluster` is the one place a cluster is chosen (a local cluster of
single-threaded worker processes, a running scheduler, or Slurm / PBS batch
jobs through dask-jobqueue); every worker runs with :data:`WORKER_ENV` and
the :class:`WorkerSetup` plugin (:func:`tune_worker_malloc`).
:func:`map_tasks` runs a function over items as Dask tasks, and
:func:`close_client` closes a client and its cluster. The campaign
(:mod:`granperc.campaign.engine`) and the ensembles
(:mod:`granperc.analysis.ensemble`) both use it; it imports neither.

Importing this module imports no Dask: each function imports it when it runs.
"""

from __future__ import annotations

import os
import signal
import sys

from .errors import GranpercError

__all__ = ["WORKER_ENV", "WORKER_CONFIG", "MMAP_THRESHOLD", "TRIM_THRESHOLD", "tune_worker_malloc", "WorkerSetup",
           "make_cluster", "map_tasks", "close_client", "check_cluster_kind"]

#: The environment of every worker process (local and batch): one core per task (OpenMP, numba), and
#: Dask's own per-worker activity kept off the compute thread's GIL: the statistical profiler (a thread
#: sampling every stack each 10 ms) off, the event-loop tick at 1 s instead of 20 ms. With them on, a
#: Python-heavy task (an RGG ensemble chunk) ran 1.4 times slower than in a process pool
#: (benchmarks/campaign_overhead.py, docs/benchmarks.md): each wake-up takes the GIL from the computing thread.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE", "NUMBA_NUM_THREADS": "1",
              "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False",
              "DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL": "1s"}

#: The same as dask configuration (a LocalCluster's nanny hands the driver's configuration to its workers).
WORKER_CONFIG = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s"}

#: glibc malloc thresholds every worker process sets (:func:`tune_worker_malloc`) [bytes]: blocks below
#: MMAP_THRESHOLD come from the heap, and the heap gives memory back to the system only when more than
#: TRIM_THRESHOLD is free at its top. 32 MiB is the most glibc's own dynamic threshold would rise to.
MMAP_THRESHOLD = 32 << 20
TRIM_THRESHOLD = 64 << 20


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def tune_worker_malloc() -> bool:
    """Set glibc's malloc thresholds of this (worker) process: MMAP_THRESHOLD and TRIM_THRESHOLD.

    Dask's nanny starts every worker process with ``MALLOC_TRIM_THRESHOLD_=65536`` (its
    ``distributed.nanny.pre-spawn-environ``, to hand memory back to the system quickly). Setting any
    malloc threshold turns glibc's dynamic mmap threshold off, so every array above 128 KiB is then a
    fresh mmap, page-faulted in and unmapped when freed: an RGG chunk at L = 80 spent 2.6 CPU-s in a
    worker against 1.9 s in a plain process, most of the difference system time (benchmarks/campaign_overhead.py,
    docs/benchmarks.md). With the thresholds fixed at the largest values the dynamic rule reaches, the
    same chunk takes 1.2 s. The variable is also removed from this process's environment, so the YADE
    jobs it starts run with glibc's defaults, as under yade-batch. Returns whether mallopt was applied
    (False off glibc).
    """
    import ctypes

    if os.environ.get("MALLOC_TRIM_THRESHOLD_") == "65536":
        del os.environ["MALLOC_TRIM_THRESHOLD_"]
    try:
        libc = ctypes.CDLL("libc.so.6")
        M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
        return bool(libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD) and libc.mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    except (OSError, AttributeError):
        return False


class WorkerSetup:
    """A Dask worker plugin (``Client.register_worker_plugin``): :func:`tune_worker_malloc` in every worker,
    those joining later included."""

    name = "granperc-worker-setup"

    def setup(self, worker=None):
        tune_worker_malloc()


def _with_worker_setup(client):
    """``client`` with the worker setup plugin registered (every current and future worker runs it)."""
    import contextlib

    with contextlib.suppress(Exception):  # a scheduler refusing plugins still runs the tasks, only slower
        client.register_worker_plugin(WorkerSetup(), name=WorkerSetup.name)
    return client


def make_cluster(kind="local", workers=None, **opts):
    """A Dask client for ``kind``: the one place a cluster is chosen.

    * ``"local"``: a :class:`distributed.LocalCluster` of ``workers`` (default:
      the cores) single-threaded worker processes, OMP_NUM_THREADS=1 and
      OMP_WAIT_POLICY=PASSIVE (one core per job);
    * ``"tcp://HOST:PORT"``: a running scheduler (``Client(address)``);
    * ``"slurm"``, ``"pbs"``: batch systems through dask-jobqueue's
      SLURMCluster / PBSCluster (docs/cluster.md): ``workers`` single-threaded
      workers in batch jobs of ``cores_per_job`` cores each; ``queue``,
      ``account``, ``walltime``, ``memory`` (per batch job) default to
      jobqueue.yaml.

    ``opts`` go to the cluster class. Raises GranpercError for an unknown
    kind or a scheduler that cannot be reached.
    """
    import logging

    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise GranpercError("the campaign engine needs dask.distributed (apt-get install python3-distributed; "
                            "bash install.sh)") from None
    kind = str(kind or "local")
    if kind == "local":
        n = int(workers or os.cpu_count() or 1)
        if n < 1:
            raise GranpercError(f"--workers must be >= 1, got {n}")
        env = dict(WORKER_ENV)
        os.environ.update(env)  # the worker processes inherit it
        import dask

        dask.config.set(WORKER_CONFIG)  # the nanny hands its config to the worker processes
        opts.setdefault("silence_logs", logging.ERROR)
        # the worker processes (and the YADE jobs they start) ignore SIGINT and SIGTERM: a Ctrl-C, a
        # `kill -TERM -- -PGID` or a batch system's walltime signal reaches the whole process group, and
        # the driver stops them cleanly (the nanny's stop, then SIGKILL; a job dies with its worker,
        # PR_SET_PDEATHSIG) instead of each worker printing a KeyboardInterrupt or teardown traceback, and
        # before a job killed by the signal could be recorded as failed
        held = (signal.SIGINT, signal.SIGTERM)
        old = {s: signal.signal(s, signal.SIG_IGN) for s in held} if _main_thread() else None
        # no dashboard; the scheduler's HTTP routes (health, metrics) on a free port: the default 8787 is
        # taken by a second campaign on the same machine, which then warned "Port 8787 is already in use"
        opts["scheduler_kwargs"] = dict({"dashboard_address": ":0"}, **opts.get("scheduler_kwargs") or {})
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   memory_limit=0, env=env, **opts)
        finally:
            for s, h in (old or {}).items():
                signal.signal(s, h)
        return _with_worker_setup(Client(cluster))
    if kind.startswith("tcp://"):
        try:
            return _with_worker_setup(Client(kind, timeout=opts.pop("timeout", 30), **opts))
        except (OSError, TimeoutError) as exc:
            raise GranpercError(f"cannot reach the Dask scheduler at {kind}: {exc}") from None
    if kind in ("slurm", "pbs"):
        # dask-jobqueue: the scheduler runs here (login node), each worker is a batch job of
        # cores_per_job cores holding that many single-threaded worker processes (one core per
        # YADE job, like "local"); `workers` in all, so ceil(workers / cores_per_job) batch jobs.
        # queue, account, walltime, memory (per batch job) left None fall back to jobqueue.yaml
        # (dask config jobqueue.slurm / jobqueue.pbs); memory then to 2 GB per core. Any other
        # opts (interface, python, job_extra_directives, local_directory, ...) go to the cluster.
        try:
            import dask
            import dask_jobqueue
        except ImportError:
            raise GranpercError(f"--cluster {kind} needs dask-jobqueue (bash install.sh; docs/cluster.md)") from None
        n = int(workers or 1)
        if n < 1:
            raise GranpercError(f"--workers must be >= 1, got {n}")
        cores = opts.pop("cores_per_job", None) or dask.config.get(f"jobqueue.{kind}.cores", None) or 1
        cores = int(cores)
        if cores < 1:
            raise GranpercError(f"--cores-per-job must be >= 1, got {cores}")
        for key in ("queue", "account", "walltime", "memory"):
            if opts.get(key) is None:
                opts.pop(key, None)
        if "memory" not in opts and not dask.config.get(f"jobqueue.{kind}.memory", None):
            opts["memory"] = f"{2 * cores}GB"
        if not dask.config.get(f"jobqueue.{kind}.processes", None):
            opts.setdefault("processes", cores)  # one single-threaded worker per core
        if not dask.config.get(f"jobqueue.{kind}.python", None):
            opts.setdefault("python", sys.executable)
        prologue = list(opts.pop("job_script_prologue", None)
                        or dask.config.get(f"jobqueue.{kind}.job-script-prologue", None) or [])
        opts["job_script_prologue"] = prologue + [f"export {k}={v}" for k, v in WORKER_ENV.items()]
        cls = dask_jobqueue.SLURMCluster if kind == "slurm" else dask_jobqueue.PBSCluster
        try:
            cluster = cls(cores=cores, **opts)
        except (ValueError, TypeError) as exc:
            raise GranpercError(f"--cluster {kind}: {exc}") from None
        cluster.scale(n)
        return _with_worker_setup(Client(cluster))
    raise GranpercError(f"--cluster must be local, slurm, pbs or tcp://HOST:PORT, got {kind!r}")


def map_tasks(client, fn, items, on_done, name="task") -> None:
    """Run ``fn(item)`` for every item as Dask tasks on ``client``; ``on_done(i, result)`` as each ends.

    The loop for work that is not a YADE job (the chunks of an
    ensemble: :meth:`granperc.analysis.ensemble.Ensemble.compute`): Dask places the
    tasks and runs a lost worker's task again; results arrive in completion
    order. An exception of a task, or KeyboardInterrupt, cancels the rest
    and is raised.
    """
    from distributed import as_completed

    tag = os.urandom(4).hex()
    futs = {}
    for i, item in enumerate(items):
        futs[client.submit(fn, item, key=f"{name}-{tag}-{i}", pure=False)] = i
    try:
        for fut in as_completed(list(futs)):
            on_done(futs[fut], fut.result())
    except BaseException:
        client.cancel(list(futs))
        raise


def close_client(client) -> None:
    """Close a client of :func:`make_cluster` and the cluster it started (quietly)."""
    import contextlib

    cluster = getattr(client, "cluster", None)
    with contextlib.suppress(Exception):
        client.close(timeout=10)
    if cluster is not None:
        with contextlib.suppress(Exception):
            cluster.close(timeout=10)


def check_cluster_kind(kind) -> str:
    """Refuse an unknown ``--cluster`` (or a batch system without dask-jobqueue) in one line, before any job starts."""
    kind = str(kind or "local")
    if kind in ("slurm", "pbs"):
        try:
            import dask_jobqueue  # noqa: F401 (only whether it imports)
        except ImportError:
            raise GranpercError(f"--cluster {kind} needs dask-jobqueue (bash install.sh; see docs/cluster.md)") from None
    elif kind != "local" and not kind.startswith("tcp://"):
        raise GranpercError(f"--cluster must be local, slurm, pbs or tcp://HOST:PORT, got {kind!r}")
    return kind
