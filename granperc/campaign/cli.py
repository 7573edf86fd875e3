"""``granperc campaign run | status | report`` (docs/campaign.md).

Wired into the ``granperc`` command by :func:`add_parser` (``add_parser(sub,
_Options)`` in :func:`granperc.cli.build_parser`). Bad input ends in one
line and exit 2 (a :class:`~granperc.errors.GranpercError`, reported by
``granperc.cli.main``) before any job starts.

Exit status of ``run``: 0 when every job is done (or partial), 3 when some
job failed (this run or earlier), 130 when interrupted (the same command
again runs the rest).
"""

from __future__ import annotations

import os
import signal
import sys
import time

from .._argtypes import positive_float as _positive_float, positive_int as _positive_int
from .._argtypes import int_or_all as _int_or_all, seed_fraction as _seed_fraction
from ..errors import GranpercError

__all__ = ["add_parser", "cmd_run", "cmd_status", "cmd_report", "EXIT_FAILED", "add_cluster_arguments",
           "batch_options"]

EXIT_FAILED = 3


def _warn(prog, msg):
    sys.stderr.write(f"{prog}: warning: {msg}\n")


# ------------------------------------------------------------------ run
def _campaign(args):
    from .engine import ANALYSIS_DEFAULTS, Campaign, read_campaign_toml

    cfg = {}
    if len(args.inputs) == 1:
        if not args.inputs[0].endswith(".toml"):
            raise GranpercError(f"give TABLE SCRIPT, or one CAMPAIGN.toml (got {args.inputs[0]!r})")
        cfg = read_campaign_toml(args.inputs[0])
        pairs = cfg["pairs"]
    elif len(args.inputs) == 2:
        table, script = args.inputs
        if table.endswith(".py") and not script.endswith(".py"):
            raise GranpercError(f"the table comes first: granperc campaign run TABLE SCRIPT (got {table} {script})")
        pairs = [(table, script)]
    else:
        raise GranpercError(f"give TABLE SCRIPT, or one CAMPAIGN.toml ({len(args.inputs)} arguments given)")
    out = args.out or cfg.get("outdir")
    if not out:
        raise GranpercError("no campaign directory: give -o DIR (or outdir = \"...\" in the TOML file)")
    analysis = None
    if not args.no_analysis:
        from_cli = {k: getattr(args, k) for k in ("r_step", "seed_fraction", "seed", "spanning_sample", "weight")
                    if getattr(args, k, None) is not None}
        if args.no_clusters:
            from_cli["clusters"] = False
        base = cfg["analysis"] if "analysis" in cfg else dict(ANALYSIS_DEFAULTS)
        analysis = None if base is None and not from_cli else dict(base or ANALYSIS_DEFAULTS, **from_cli)
    retry = args.retry_failed or bool(cfg.get("retry_failed", False))
    c = Campaign(out, pairs, analysis=analysis, retry_failed=retry, executable=args.yade,
                 min_free_mb=args.min_free_mb, progress=False if args.quiet else None)
    cluster = args.cluster or cfg.get("cluster") or "local"
    workers = args.workers or cfg.get("workers")
    return c, cluster, workers


class Terminated(KeyboardInterrupt):
    """SIGTERM (a batch system's walltime or ``scancel``, ``kill``) received by ``campaign run``: the campaign
    stops as it does on Ctrl-C (the running jobs' rows stay 'running', so the same command reruns them, from
    their restart checkpoints where they have one), and the command exits 143."""


def _raise_terminated(signum, frame):
    raise Terminated()


def cmd_run(args):
    from .engine import _main_thread, check_cluster_kind, close_client, make_cluster

    c, cluster, workers = _campaign(args)
    check_cluster_kind(cluster)
    c.prepare()  # every table, script and the directory checked: one line before any job starts
    t0 = time.time()
    old_term = signal.signal(signal.SIGTERM, _raise_terminated) if _main_thread() else None
    try:
        try:
            summary = c.run(lambda: make_cluster(cluster, workers, **_batch_options(args, cluster, c.outdir)))
        except KeyboardInterrupt as exc:
            what = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
            sys.stderr.write(f"{args.prog}: {what}; rerun the same command to run the rest\n")
            return 143 if isinstance(exc, Terminated) else 130
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
        if c.client is not None:
            close_client(c.client)
    n_ok = summary["done"] + summary["partial"]
    print(f"campaign {c.outdir}: {n_ok} of {len(c.jobs)} job(s) done ({summary['run']} run now, "
          f"{summary['skipped']} earlier), {summary['failed']} failed, {time.time() - t0:.1f} s; "
          f"'granperc campaign report {c.outdir} -o DIR' aggregates the analyses")
    for f in c.ledger.failures():
        _warn(args.prog, f"failed {f['job']} ({f['tbl']}:{f['line']}, exit {f['exit_code']}): {f['message']} "
              f"[log {os.path.join(c.outdir, f['log'] or '')}]")
    return EXIT_FAILED if summary["failed"] else 0


def add_cluster_arguments(q, what="tasks"):
    """``--cluster`` and the batch-system options (``--queue --account --walltime --memory --cores-per-job``):
    the campaign's, and every ensemble command's (analyze, rgg, force-perc), read by :func:`batch_options`."""
    q.add_argument("--cluster", default=None, metavar="local|slurm|pbs|tcp://HOST:PORT",
                   help=f"where the {what} run, on the campaign engine (default local: single-threaded worker "
                   "processes on this machine; docs/cluster.md)")
    q.add_argument("--queue", default=None, help="slurm/pbs: the partition or queue (default: jobqueue.yaml)")
    q.add_argument("--account", default=None, help="slurm/pbs: the account to charge (default: jobqueue.yaml)")
    q.add_argument("--walltime", default=None, metavar="HH:MM:SS",
                   help="slurm/pbs: walltime of each worker's batch job (default: jobqueue.yaml)")
    q.add_argument("--memory", default=None, metavar="SIZE",
                   help="slurm/pbs: memory of each batch job, e.g. 4GB (default: jobqueue.yaml, else 2GB per core)")
    q.add_argument("--cores-per-job", type=_positive_int, default=None, metavar="N",
                   help="slurm/pbs: cores (single-threaded workers) per batch job (default: jobqueue.yaml, else 1)")


def batch_options(args, cluster, log_dir) -> dict:
    """The batch-system options of ``make_cluster`` for --cluster slurm/pbs ({} for the others).

    The workers' batch-job logs go to ``log_dir`` unless jobqueue.yaml names a log directory.
    """
    if cluster not in ("slurm", "pbs"):
        return {}
    import dask

    opts = dict(queue=args.queue, account=args.account, walltime=args.walltime, memory=args.memory,
                cores_per_job=args.cores_per_job)
    if not dask.config.get(f"jobqueue.{cluster}.log-directory", None):
        opts["log_directory"] = log_dir
    return opts


def _batch_options(args, cluster, outdir) -> dict:
    """:func:`batch_options` of a campaign: the batch-job logs in DIR/logs/dask."""
    return batch_options(args, cluster, os.path.join(outdir, "logs", "dask"))


# --------------------------------------------------------------- status
def status_text(outdir) -> str:
    """The ledger's summary: counts, CPU-hours, running jobs, each failure with its first error line."""
    from .ledger import Ledger

    led = Ledger(outdir)
    try:
        c = led.counts()
        total = sum(c.values())
        lines = [f"campaign {os.path.abspath(outdir)}: {total} job(s): {c['done']} done, {c['partial']} partial, "
                 f"{c['failed']} failed, {c['running']} running, {c['pending']} pending; "
                 f"{led.cpu_hours():.3f} CPU-hours"]
        n_an = len(led.analysis())
        lines.append(f"analysed states: {n_an}")
        for r in led.jobs().values():
            if r["status"] == "running":
                lines.append(f"running {r['job']} ({r['tbl']}:{r['line']}) on {r['host']} {r['worker']} "
                             f"since {time.strftime('%H:%M:%S', time.localtime(r['started'] or 0))}")
        for f in led.failures():
            lines.append(f"failed {f['job']} ({f['tbl']}:{f['line']}, exit {f['exit_code']}): {f['message']}")
        return "\n".join(lines)
    finally:
        led.close()


def cmd_status(args):
    print(status_text(args.dir))
    return 0


# --------------------------------------------------------------- report
def collect_results(outdir, compute_missing=True, log=None):
    """(paths, results, settings, n_computed): the campaign's final states and their per-state results.

    Results stored by the campaign's analysis tasks are used when the state
    still has its recorded SHA-1 and was analysed with its place's seed;
    others are computed here (:func:`granperc.campaign.engine.analyze_state`).
    """
    import json

    from ..provenance import sha1_file
    from .engine import ANALYSIS_DEFAULTS, analyze_state, decode_result, final_states
    from .ledger import Ledger

    led = Ledger(outdir)
    try:
        meta = led.meta()
        settings = meta.get("analysis") or dict(ANALYSIS_DEFAULTS)
        states, _ = final_states(led.jobs(), meta.get("pairs", []))
        stored = led.analysis()
    finally:
        led.close()
    if not states:
        raise GranpercError(f"{outdir}: no job has a final state yet ('granperc campaign status {outdir}')")
    paths, results, n_computed = [], [], 0
    for i, (jid, s) in enumerate(states):
        path = os.path.join(outdir, s["path"])
        try:
            intact = sha1_file(path) == s["sha1"]
        except OSError:
            intact = False
        if not intact:
            raise GranpercError(f"{path}: the state of job {jid} changed or went missing since the campaign "
                                "recorded it (run the campaign again to redo that job)")
        seed = settings["seed"] + i
        a = stored.get(s["path"])
        if a and a["state_sha1"] == s["sha1"] and a["seed"] == seed and a["settings"] == settings:
            text = a["result"]
        else:
            text = analyze_state(path, settings, seed)
            n_computed += 1
        paths.append(path)
        results.append(decode_result(json.loads(text)))
    return paths, results, settings, n_computed


def cmd_report(args):
    from ..outputs import ResultDir
    from .engine import make_ensemble

    t0 = time.perf_counter()
    rd = ResultDir(args.out, args.prog).check()
    paths, results, settings, n_computed = collect_results(args.dir)
    ens = make_ensemble(settings).conclude_results(results, paths)
    with rd:
        figures = ens.save(rd.tmp, L=args.L, inputs=paths, r_step=settings["r_step"], campaign=os.path.abspath(args.dir),
                           wall_time_s=round(time.perf_counter() - t0, 3))
    for w in ens.warnings():
        _warn(args.prog, w)
    if n_computed:
        _warn(args.prog, f"{n_computed} per-state analysis(es) computed here (not stored by the campaign, or "
              "their place in the ensemble changed)")
    print(f"analysed {ens.n_used} of {ens.n_states} state(s) -> {rd.path}/rspan.csv, curves.csv, "
          f"{len(figures)} figure(s)")
    return 0


# --------------------------------------------------------------- parser
def add_parser(sub, options):
    """Add ``campaign`` (run, status, report) to the ``granperc`` subcommands; ``options`` is granperc.cli._Options."""
    p = sub.add_parser("campaign", help="run yade-batch tables as a Dask campaign with a ledger (docs/campaign.md)",
                       description="Run every row of yade-batch tables as a job on Dask workers (local cores, "
                       "a scheduler, a batch system), with a ledger (DIR/campaign.sqlite), resume, and the "
                       "per-state analysis of 'granperc analyze' as tasks on the same workers.")
    csub = p.add_subparsers(dest="campaign_command", metavar="ACTION", parser_class=type(p))
    p.set_defaults(func=lambda a: (p.print_help(sys.stderr), 2)[1])

    q = csub.add_parser("run", help="run (or resume) a campaign",
                        description="granperc campaign run TABLE SCRIPT -o DIR, or granperc campaign run "
                        "CAMPAIGN.toml: each table row is one job, 'yade -n -x -j1 SCRIPT' with the row passed as "
                        "yade-batch passes it. The same command again resumes: done jobs with intact states "
                        "are skipped, interrupted ones run again, failed ones are reported (--retry-failed).")
    q.add_argument("inputs", nargs="+", metavar="TABLE SCRIPT | CAMPAIGN.toml")
    options.out(q, required=False, help="the campaign directory (ledger, states/, logs/, analysis)")
    q.add_argument("--workers", type=_positive_int, default=None,
                   help="worker processes (default: the cores, for local)")
    add_cluster_arguments(q, "jobs")
    q.add_argument("--retry-failed", action="store_true", help="run the jobs that failed earlier again")
    q.add_argument("--no-analysis", action="store_true", help="run the jobs only, no per-state analysis")
    q.add_argument("--r-step", type=float, default=None, help="analysis: step of the linearity grid (default 0.01)")
    q.add_argument("--seed-fraction", type=_seed_fraction, default=None,
                   help="analysis: seed fraction of the cluster statistics, or 'all' (default 0.1)")
    q.add_argument("--seed", type=int, default=None, help="analysis: base seed; state i uses SEED+i (default 0)")
    q.add_argument("--no-clusters", action="store_true",
                   help="analysis: exact percolation only (P, r_span)")
    q.add_argument("--spanning-sample", type=_int_or_all, default=None,
                   help="analysis: spanning clusters searched in full per state (default 64)")
    q.add_argument("--weight", choices=("fn", "dfn"), default=None, help="analysis: contact force (default fn)")
    q.add_argument("--yade", default="yade", help="the YADE command (default yade)")
    q.add_argument("--min-free-mb", type=float, default=100.0,
                   help="refuse a campaign directory with less free space (default 100 MiB)")
    options.quiet(q)
    q.set_defaults(func=cmd_run)

    q = csub.add_parser("status", help="the ledger's summary (also while the campaign runs)",
                        description="Counts of done / partial / failed / running / pending jobs, CPU-hours, "
                        "running jobs and each failure with its first error line.")
    q.add_argument("dir", metavar="DIR", help="the campaign directory")
    q.set_defaults(func=cmd_status)

    q = csub.add_parser("report", help="the files and figures of 'granperc analyze' over the campaign's states",
                        description="Aggregate the per-state analyses of the campaign's final states (in "
                        "campaign order) into DIR/rspan.csv, curves.csv, the figures and run.json, through "
                        "the same code as 'granperc analyze'.")
    q.add_argument("dir", metavar="CAMPAIGN_DIR", help="the campaign directory")
    options.out(q)
    q.add_argument("--L", type=_positive_float, default=None,
                   help="system size recorded for 'granperc fss' (default: the states' meta L)")
    q.set_defaults(func=cmd_report)
    return p
