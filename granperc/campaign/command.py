"""``granperc campaign run | status | report | checkpoints`` (docs/campaign.md).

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

__all__ = ["add_parser", "cmd_run", "cmd_status", "cmd_report", "cmd_checkpoints", "stop_on_sigterm",
           "Terminated", "EXIT_FAILED", "add_cluster_arguments",
           "batch_options", "collect_results", "collect_systems", "status_text"]

EXIT_FAILED = 3


def _warn(prog, msg):
    sys.stderr.write(f"{prog}: warning: {msg}\n")


# ------------------------------------------------------------------ run
def _campaign(args):
    """The Campaign, cluster kind and workers of ``campaign run``'s arguments, every one checked (nothing is
    written yet)."""
    from .analysis import ANALYSIS_DEFAULTS
    from .config import read_campaign_toml
    from .engine import Campaign
    from .systems import parse_group_by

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
    group_by = cfg.get("group_by")
    if getattr(args, "group_by", None) is not None:
        group_by = parse_group_by(args.group_by)
    c = Campaign(out, pairs, analysis=analysis, retry_failed=retry, executable=args.yade,
                 min_free_mb=args.min_free_mb, progress=False if args.quiet else None, group_by=group_by)
    cluster = args.cluster or cfg.get("cluster") or "local"
    workers = args.workers or cfg.get("workers")
    return c, cluster, workers


class Terminated(KeyboardInterrupt):
    """SIGTERM (a batch system's walltime or ``scancel``, ``kill``) received by ``campaign run``: the campaign
    stops as it does on Ctrl-C (the running jobs' rows stay 'running', so the same command reruns them, from
    their restart checkpoints where they have one), and the command exits 143."""


def _raise_terminated(signum, frame):
    raise Terminated()


def stop_on_sigterm():
    """From now on SIGTERM raises :class:`Terminated` (a KeyboardInterrupt) in the main thread: a program that
    runs a campaign stops on it as on Ctrl-C, through its ``finally`` blocks."""
    signal.signal(signal.SIGTERM, _raise_terminated)


def cmd_run(args):
    from ..parallel import _main_thread, check_cluster_kind, close_client, make_cluster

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
    other = (f"; {summary['other_done']} more done earlier from rows no longer in the tables"
             if summary["other_done"] else "")
    print(f"campaign {c.outdir}: {n_ok} of {len(c.jobs)} job(s) done ({summary['run']} run now, "
          f"{summary['skipped']} earlier{other}), {summary['failed']} failed, {time.time() - t0:.1f} s; "
          f"'granperc campaign report {c.outdir} -o DIR' aggregates the analyses")
    ids = {j.id for j in c.jobs}
    for f in c.ledger.failures():
        if f["job"] in ids:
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
def _clock(t) -> str:
    return time.strftime("%H:%M:%S", time.localtime(t or 0))


def status_text(outdir, verify=False) -> str:
    """The ledger's summary, checked against what is there: counts, CPU-hours, the driver, running or
    interrupted jobs, done jobs whose states went missing or changed, each failure with its first error line.

    A job the ledger records running is *interrupted* when the campaign's
    driver (the ledger's meta ``driver``: pid and host) is no longer
    running (:func:`granperc.campaign.driver.driver_state`). A done (or
    partial) job counts as done only while its states are there with their
    recorded sizes, and with ``verify`` their recorded SHA-1
    (:func:`granperc.campaign.jobs.state_problems`); otherwise it is
    listed, as the next ``campaign run`` runs it again.

    Parameters
    ----------
    outdir : str
        The campaign directory.
    verify : bool
        Compare every state's SHA-1 too (reads every state).

    Returns
    -------
    str
    """
    from .driver import driver_state
    from .jobs import state_problems
    from .ledger import STATUSES, Ledger

    led = Ledger(outdir)
    try:
        rows = led.jobs()
        meta = led.meta()
        n_an = len(led.analysis())
        cpu_h = led.cpu_hours()
    finally:
        led.close()
    driver = meta.get("driver")
    alive = driver_state(outdir, driver)
    c = {s: 0 for s in STATUSES}
    c["interrupted"] = c["lost"] = 0
    jobs_lines, lost_lines, n_states, n_ok = [], [], 0, 0
    for r in sorted(rows.values(), key=lambda r: (r["tbl"] or "", r["line"] or 0, r["job"])):
        st = r["status"]
        where = f"{r['job']} ({r['tbl']}:{r['line']})"
        if st == "running" and alive == "gone":
            c["interrupted"] += 1
            jobs_lines.append(f"interrupted {where} on {r['host']} {r['worker']}, started {_clock(r['started'])}: "
                              "its driver is not running; 'granperc campaign run' again runs it")
            continue
        if st == "running":
            jobs_lines.append(f"running {where} on {r['host']} {r['worker']} since {_clock(r['started'])}"
                              + (" (the driver could not be checked)" if alive == "unknown" else ""))
        if st in ("done", "partial"):
            bad = state_problems(outdir, r["states"], verify=verify)
            n_states += len(r["states"])
            n_ok += len(r["states"]) - len(bad)
            if bad:
                c["lost"] += 1
                path, what = bad[0]
                more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
                lost_lines.append(f"{st} earlier {where}: its state {os.path.relpath(path, outdir)} is {what}{more}; "
                                  "'granperc campaign run' again runs the job")
                continue
        c[st] += 1
    total = len(rows)
    counts = (f"{c['done']} done, {c['partial']} partial, {c['failed']} failed, {c['running']} running"
              + (f", {c['interrupted']} interrupted" if c["interrupted"] else "") + f", {c['pending']} pending"
              + (f", {c['lost']} done earlier whose states went missing or changed" if c["lost"] else ""))
    lines = [f"campaign {os.path.abspath(outdir)}: {total} job(s): {counts}; {cpu_h:.3f} CPU-hours"]
    if driver:
        how = {"alive": "running", "unknown": "not checked (another host, its lock unreadable)"}.get(alive)
        if how is None:
            how = (f"ended {_clock(driver['ended'])}" if driver.get("ended")
                   else "not running (it ended without recording its end: killed, or its machine went down)")
        lines.append(f"driver: pid {driver.get('pid')} on {driver.get('host')}, started "
                     f"{_clock(driver.get('started'))}: {how}")
    lines.append(f"analysed states: {n_an}")
    lines.append(f"states of done jobs: {n_ok} of {n_states} "
                 + ("intact (SHA-1 checked)" if verify else "present with their recorded size (--verify: SHA-1 too)"))
    lines += jobs_lines + lost_lines
    for r in sorted(rows.values(), key=lambda r: (r["tbl"] or "", r["line"] or 0)):
        if r["status"] == "failed":
            lines.append(f"failed {r['job']} ({r['tbl']}:{r['line']}, exit {r['exit_code']}): {r['message']}")
    return "\n".join(lines)


def cmd_status(args):
    print(status_text(args.dir, verify=getattr(args, "verify", False)))
    return 0


def cmd_checkpoints(args):
    """``checkpoints save DIR DEST`` / ``checkpoints restore SRC DIR`` (:mod:`granperc.campaign.carry`)."""
    from . import carry
    if args.action == "save":
        r = carry.save(args.first, args.second)
        print(f"{args.second}: {len(r['saved'])} job checkpoint(s) saved, {len(r['unchanged'])} unchanged, "
              f"{len(r['removed'])} of jobs now done removed")
    else:
        if not os.path.isdir(args.first):
            raise GranpercError(f"{args.first}: no such directory of carried checkpoints")
        r = carry.restore(args.first, args.second, log=lambda m: print(m, file=sys.stderr))
        print(f"{args.second}: {len(r['restored'])} job checkpoint(s) restored, {len(r['skipped'])} skipped (done "
              "there, as new there, or damaged)")
    return 0


# --------------------------------------------------------------- report
#: ``collect_systems``'s ``group_by`` default: the grouping the campaign recorded (its ledger's meta).
RECORDED = object()


def collect_systems(outdir, group_by=RECORDED):
    """(systems, settings, n_computed): the campaign's systems with their final states and per-state results.

    Rows group into systems as :func:`granperc.campaign.systems.systems`
    (``group_by``: column names, None: every scene parameter but the seed;
    default: what the campaign recorded). State i of a system is analysed
    with seed + i, as ``granperc analyze`` on that system's states. Results
    stored by the campaign's analysis tasks are used when the state still
    has its recorded SHA-1 and was analysed with that seed and the
    campaign's settings; others are computed here
    (:func:`granperc.campaign.analysis.state_task`).

    Returns
    -------
    systems : list of System
        Each with ``paths`` (the states' paths under ``outdir``) and
        ``results`` (their per-state results) filled.
    settings : dict
        The analysis settings.
    n_computed : int
        Results computed here.

    Raises
    ------
    GranpercError
        No final state yet, a state that changed or went missing, or a
        ``group_by`` column that no job has.
    """
    import json

    from ..provenance import sha1_file
    from .analysis import ANALYSIS_DEFAULTS, decode_result, state_task
    from .systems import systems
    from .ledger import Ledger

    led = Ledger(outdir)
    try:
        meta = led.meta()
        rows = led.jobs()
        stored = led.analysis()
    finally:
        led.close()
    settings = meta.get("analysis") or dict(ANALYSIS_DEFAULTS)
    if group_by is RECORDED:
        group_by = meta.get("group_by")
    columns = {k for r in rows.values() for k in (r["params"] or {})}
    for name in group_by or ():
        if name not in columns:
            raise GranpercError(f"{outdir}: no job has a parameter {name!r} to group by (columns: "
                                f"{', '.join(sorted(c for c in columns if c != 'description')) or 'none'})")
    found = systems(rows, meta.get("pairs", []), group_by)
    if not found:
        raise GranpercError(f"{outdir}: no job has a final state yet ('granperc campaign status {outdir}')")
    n_computed = 0
    for sysm in found:
        for i, (jid, s) in enumerate(sysm.states):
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
                text = state_task(path, settings, seed)
                n_computed += 1
            sysm.paths.append(path)
            sysm.results.append(decode_result(json.loads(text)))
    return found, settings, n_computed


def collect_results(outdir, compute_missing=True, log=None):
    """(paths, results, settings, n_computed): the final states and per-state results of a campaign of one system.

    :func:`collect_systems` with the grouping the campaign recorded; state
    i uses seed + i.

    Raises
    ------
    GranpercError
        As :func:`collect_systems`, and when the campaign holds several
        systems (their states are never returned as one list).
    """
    found, settings, n_computed = collect_systems(outdir)
    if len(found) > 1:
        raise GranpercError(f"{outdir}: the campaign holds {len(found)} systems ({_names(found)}); "
                            "collect_systems gives each its own states")
    return found[0].paths, found[0].results, settings, n_computed


def _names(found, k=4) -> str:
    return ", ".join(s.name for s in found[:k]) + (", ..." if len(found) > k else "")


def _recorded_sizes(results) -> list:
    """The distinct metadata system sizes L of the usable per-state results, sorted."""
    return sorted({float(r["meta_L"]) for r in results if r.get("status") != "skipped" and r.get("meta_L") is not None})


def cmd_report(args):
    from ..outputs import ResultDir
    from ..provenance import write_run_json
    from .analysis import make_ensemble
    from .systems import parse_group_by

    t0 = time.perf_counter()
    group_by = RECORDED if args.group_by is None else parse_group_by(args.group_by)
    rd = ResultDir(args.out, args.prog).check()
    found, settings, n_computed = collect_systems(args.dir, group_by)
    many = len(found) > 1
    if many and args.L is not None:
        raise GranpercError(f"--L records one system size, and {args.dir} holds {len(found)} systems "
                            f"({_names(found)}); give --group-by to make them one")
    ensembles = []
    for sysm in found:
        sizes = _recorded_sizes(sysm.results)
        if len(sizes) > 1 and args.L is None:
            what = f"the states of system {sysm.name}" if many else "the campaign's states"
            raise GranpercError(f"{args.dir}: {what} are of {len(sizes)} different system sizes (metadata L = "
                                f"{', '.join(f'{v:g}' for v in sizes[:6])}{', ...' if len(sizes) > 6 else ''}): "
                                "group the rows by L (--group-by L, or group_by in the campaign's TOML), or give "
                                "--L to record one size for all")
        ensembles.append(make_ensemble(settings).conclude_results(sysm.results, sysm.paths))
    campaign = os.path.abspath(args.dir)
    with rd:
        if not many:   # one system: the result directory itself, as 'granperc analyze' writes it
            ens, paths = ensembles[0], found[0].paths
            figures = [ens.save(rd.tmp, L=args.L, inputs=paths, r_step=settings["r_step"], campaign=campaign,
                                wall_time_s=round(time.perf_counter() - t0, 3))]
        else:          # one result directory per system, and run.json naming them
            figures = []
            for sysm, ens in zip(found, ensembles):
                d = os.path.join(rd.tmp, sysm.name)
                os.mkdir(d)
                figures.append(ens.save(d, inputs=sysm.paths, r_step=settings["r_step"], campaign=campaign,
                                        system=dict(script=sysm.script, params=sysm.params),
                                        wall_time_s=round(time.perf_counter() - t0, 3)))
            write_run_json(rd.tmp, (), campaign=campaign, r_step=settings["r_step"], group_by=group_by
                           if group_by is not RECORDED else None,
                           systems=[dict(dir=sysm.name, script=sysm.script, params=sysm.params,
                                         n_states=ens.n_states, n_used=ens.n_used, L=ens.system_size[0])
                                    for sysm, ens in zip(found, ensembles)],
                           wall_time_s=round(time.perf_counter() - t0, 3))
    for sysm, ens in zip(found, ensembles):
        for w in ens.warnings():
            _warn(args.prog, f"{sysm.name}: {w}" if many else w)
    if n_computed:
        _warn(args.prog, f"{n_computed} per-state analysis(es) computed here (not stored by the campaign, or "
              "their place in the ensemble changed)")
    if not many:
        ens = ensembles[0]
        print(f"analysed {ens.n_used} of {ens.n_states} state(s) -> {rd.path}/rspan.csv, curves.csv, "
              f"{len(figures[0])} figure(s)")
    else:
        print(f"{len(found)} systems -> {rd.path}/ (one result directory each; run.json lists them)")
        for sysm, ens, figs in zip(found, ensembles, figures):
            print(f"  {sysm.name}: analysed {ens.n_used} of {ens.n_states} state(s) -> "
                  f"{os.path.join(rd.path, sysm.name)}/rspan.csv, curves.csv, {len(figs)} figure(s)")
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
    q.add_argument("--group-by", default=None, metavar="NAMES",
                   help="the table columns that name a system, comma-separated (default: every scene parameter "
                   "but the seed; '': one system per script): each system's states are analysed with seeds "
                   "counted from --seed, and 'report' writes one result per system")
    options.quiet(q)
    q.set_defaults(func=cmd_run)

    q = csub.add_parser("status", help="the ledger's summary (also while the campaign runs)",
                        description="Counts of done / partial / failed / running / interrupted / pending jobs, "
                        "CPU-hours, the campaign's driver, running jobs (interrupted: their driver is no longer "
                        "running), done jobs whose states went missing or changed, and each failure with its "
                        "first error line.")
    q.add_argument("dir", metavar="DIR", help="the campaign directory")
    q.add_argument("--verify", action="store_true",
                   help="compare every state's SHA-1 with the recorded one (default: sizes only)")
    q.set_defaults(func=cmd_status)

    q = csub.add_parser("checkpoints", help="carry the restart checkpoints of unfinished jobs to another machine",
                        description="save DIR DEST: copy the restart checkpoints of DIR's jobs that are not done "
                        "to DEST/JOB/ (with a manifest, carry.json), and remove those of jobs now done; restore "
                        "SRC DIR: put them back into campaign directory DIR (a fresh one is fine: job ids are "
                        "hashes of the script path and the row), where the next 'campaign run' continues each "
                        "job from its checkpoint.")
    q.add_argument("action", choices=("save", "restore"))
    q.add_argument("first", metavar="DIR|SRC", help="save: the campaign directory; restore: the carried directory")
    q.add_argument("second", metavar="DEST|DIR", help="save: the carried directory; restore: the campaign directory")
    q.set_defaults(func=cmd_checkpoints)

    q = csub.add_parser("report", help="the files and figures of 'granperc analyze' over the campaign's states",
                        description="Aggregate the per-state analyses of the campaign's final states (in "
                        "campaign order) into DIR/rspan.csv, curves.csv, the figures and run.json, through "
                        "the same code as 'granperc analyze'. A campaign of several systems (rows that differ "
                        "in a parameter other than the seed) gets one such directory per system, "
                        "DIR/<script>-<parameter><value>/, and DIR/run.json listing them.")
    q.add_argument("dir", metavar="CAMPAIGN_DIR", help="the campaign directory")
    options.out(q)
    q.add_argument("--L", type=_positive_float, default=None,
                   help="system size recorded for 'granperc fss' (default: the states' meta L); one system only")
    q.add_argument("--group-by", default=None, metavar="NAMES",
                   help="the table columns that name a system, comma-separated (default: what the campaign "
                   "recorded, else every scene parameter but the seed; '': one system per script)")
    q.set_defaults(func=cmd_report)
    return p
