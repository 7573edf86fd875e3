"""The campaign engine: :class:`Campaign`, a campaign directory's jobs run as Dask tasks with a ledger and resume.

:class:`Campaign` prepares the jobs (every table read and every script
checked before any job starts: :class:`~granperc.campaign.jobs.Job`),
submits the ones to run to a Dask client
(:func:`granperc.parallel.make_cluster`) as
:func:`~granperc.campaign.jobs.run_job` tasks, records each finished job in
the ledger (:class:`~granperc.campaign.ledger.Ledger`) and submits the
per-state analysis of its states
(:func:`granperc.campaign.analysis.state_task`) as tasks on the same
workers. Dask places, retries (a dead worker's task goes to another) and
reports the tasks; the engine schedules nothing itself.

Resume rules (:meth:`Campaign.plan`): a job recorded done (or partial) whose
state files still have their recorded SHA-1 is skipped; a done job whose
states changed or went missing, and every pending or running job (the
campaign died under it) is run again, its state directory emptied first
(:func:`~granperc.campaign.jobs.clean_outdir`), unless it holds a restart
checkpoint of the job (scenes with ``checkpointEvery > 0``): then the job
continues from it; a failed job is reported, and run again only with
``retry_failed``. Only states recorded in the ledger count: a file a killed
job left behind (partial, truncated, without its run summary) is never a
result.
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import shutil
import socket
import sys
import time
from typing import Dict, List, Optional

from ..errors import GranpercError
from .analysis import check_analysis_settings, state_task
from .driver import driver_record
from .jobs import Job, job_id, run_job, state_problems
from .ledger import STATUSES, Ledger
from .systems import check_group_by, systems
from .table import read_table, table_literal, write_row_table

__all__ = ["Campaign", "campaign_from_ledger", "MIN_FREE_MB"]

#: Free space a campaign directory needs before any job starts (MiB).
MIN_FREE_MB = 100.0


# -------------------------------------------------------------- campaign
class Campaign:
    """A campaign directory and its jobs: prepare, plan, run on a Dask client.

    Parameters
    ----------
    outdir : str
        The campaign directory (ledger, states/, logs/, tables/, analysis).
    pairs : sequence of (table, script)
        yade-batch tables and the script each row runs (a row's ``!SCRIPT``
        column overrides it).
    analysis : dict or None
        Per-state analysis settings (:data:`~granperc.campaign.analysis.ANALYSIS_DEFAULTS`), None: none.
    retry_failed : bool
        Run failed jobs again.
    executable : str
        The YADE command (default ``yade``; a row's ``!EXEC`` overrides it).
    min_free_mb : float
        Refuse a directory with less free space.
    progress : bool or None
        False: no progress bar; None: a bar on a terminal, plain lines
        otherwise (:func:`granperc.progress.progress_bar`).
    log : callable, optional
        Where the campaign's lines go (default: print).
    group_by : list of str or None
        The columns that name a system (:func:`~granperc.campaign.systems.systems`; None: every scene
        parameter but the seed). The per-state analysis seeds count within
        each system, and ``report`` writes one result per system.
    """

    def __init__(self, outdir, pairs, analysis=None, retry_failed=False, executable="yade",
                 min_free_mb=MIN_FREE_MB, progress=None, log=None, group_by=None):
        self.outdir = os.path.abspath(os.fspath(outdir))
        self.pairs = [(os.fspath(t), os.fspath(s)) for t, s in pairs]
        self.analysis = check_analysis_settings(analysis) if analysis is not None else None
        self.group_by = None if group_by is None else check_group_by(group_by)
        self.retry_failed = bool(retry_failed)
        self.executable = executable
        self.min_free_mb = float(min_free_mb)
        self.progress = progress
        self.log = log or (lambda msg: print(msg, flush=True))
        self.jobs: List[Job] = []
        self.ledger: Optional[Ledger] = None
        self.client = None

    # ----------------------------------------------------------- prepare
    def prepare(self) -> List[Job]:
        """Read every table, check every script and the directory; build the jobs. Nothing runs yet.

        Raises GranpercError (one line) for a missing script or table, a
        malformed table, the same job twice, or a directory that cannot be
        written or is nearly full.
        """
        jobs, seen = [], {}
        if not self.pairs:
            raise GranpercError("no (table, script) pair given")
        for bi, (table, script) in enumerate(self.pairs):
            rows = read_table(table)
            for row in rows:
                scr = row.special.get("!SCRIPT", script)
                if "!SCRIPT" in row.special and not os.path.isabs(scr):
                    scr = os.path.join(os.path.dirname(os.path.abspath(table)), scr)
                scr = os.path.abspath(scr)
                if not os.path.isfile(scr):
                    raise GranpercError(f"{scr}: no such script" + (f" (row {row.where()})" if script != scr else ""))
                jid = job_id(scr, row)
                if jid in seen:
                    raise GranpercError(f"{row.where()}: the same parameters as {seen[jid]} (one job; remove one "
                                        "row, or give it another parameter)")
                seen[jid] = row.where()
                jobs.append(Job(jid, scr, row, os.path.join(self.outdir, "states", jid),
                                os.path.join(self.outdir, "logs", jid + ".log"),
                                os.path.join(self.outdir, "tables", jid + ".table"), (bi, row.line)))
        exe = shutil.which(self.executable)
        if exe is None and any("!EXEC" not in j.row.special for j in jobs):
            raise GranpercError(f"{self.executable}: YADE executable not found on PATH (bash install.sh)")
        columns = {k for j in jobs for k in j.row.params}
        for name in self.group_by or ():
            if name not in columns:
                raise GranpercError(f"group_by (--group-by) names {name!r}, which no row of the tables has (columns: "
                                    f"{', '.join(sorted(columns)) or 'none'})")
        self._check_outdir()
        self.jobs = jobs
        return jobs

    #: The campaign directory's subdirectories.
    SUBDIRS = ("states", "logs", "tables", "running", "analysis")

    def _check_outdir(self):
        """Check the directory (a directory or absent, on a filesystem with ``min_free_mb`` free), then make it
        and its subdirectories and write a probe file; a failure removes what this call made."""
        d = self.outdir
        if os.path.exists(d) and not os.path.isdir(d):
            raise GranpercError(f"output {d} exists and is not a directory")
        top, base = None, d  # top: the first directory on the way to d that does not exist yet
        while not os.path.exists(base) and os.path.dirname(base) != base:
            top, base = base, os.path.dirname(base)
        if not os.path.isdir(base):
            raise GranpercError(f"cannot write the campaign directory {d}: {base} is not a directory")
        try:
            st = os.statvfs(base)
        except OSError as exc:
            raise GranpercError(f"cannot write the campaign directory {d}: {exc.strerror or exc}") from None
        free = st.f_bavail * st.f_frsize / 2 ** 20
        if free < self.min_free_mb:
            raise GranpercError(f"campaign directory {d}: only {free:.0f} MiB free on its filesystem (needs "
                                f"{self.min_free_mb:g} MiB)")
        made = [os.path.join(d, sub) for sub in self.SUBDIRS if not os.path.isdir(os.path.join(d, sub))]
        try:
            for sub in ("",) + self.SUBDIRS:
                os.makedirs(os.path.join(d, sub), exist_ok=True)
            probe = os.path.join(d, f".probe-{os.getpid()}")
            with open(probe, "wb") as fh:
                fh.write(b"\0" * 4096)
                fh.flush()
                os.fsync(fh.fileno())
            os.remove(probe)
        except OSError as exc:
            if top is not None:
                shutil.rmtree(top, ignore_errors=True)
            else:
                for p in made:
                    with contextlib.suppress(OSError):
                        os.rmdir(p)
            raise GranpercError(f"cannot write the campaign directory {d}: {exc.strerror or exc}") from None

    def _lock(self):
        import fcntl

        self._lockfh = open(os.path.join(self.outdir, "campaign.lock"), "a+")
        try:
            fcntl.flock(self._lockfh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lockfh.seek(0)
            who = self._lockfh.read().strip()
            self._lockfh.close()
            self._lockfh = None
            raise GranpercError(f"{self.outdir}: another 'granperc campaign run' is using it ({who or 'running'})")
        self._lockfh.seek(0)
        self._lockfh.truncate()
        self._lockfh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        self._lockfh.flush()

    def _unlock(self):
        """Give the directory's lock up (:meth:`run`'s end), so that another Campaign of it, in this process or
        another, can run (flock is per open file: this process's second open of it would be refused too)."""
        import fcntl

        fh, self._lockfh = getattr(self, "_lockfh", None), None
        if fh is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(fh, fcntl.LOCK_UN)
            fh.close()

    # -------------------------------------------------------------- plan
    def _states_intact(self, row) -> bool:
        return bool(row["states"]) and not state_problems(self.outdir, row["states"], verify=True)

    def plan(self):
        """Sort the jobs: (to_run, skipped_done, failed_reported, changed) against the ledger."""
        rows = self.ledger.jobs()
        run, done, failed, changed = [], [], [], []
        for j in self.jobs:
            r = rows.get(j.id)
            st = r["status"] if r else "pending"
            if st in ("done", "partial"):
                if self._states_intact(r):
                    done.append(j)
                    continue
                changed.append(j)
            elif st == "failed" and not self.retry_failed:
                failed.append(j)
                continue
            run.append(j)
        return run, done, failed, changed

    def edited_rows(self) -> Dict[str, List[str]]:
        """Jobs done earlier from one of this campaign's tables that are no longer rows of it (the table was
        edited, or rows removed, since they ran): table -> their descriptions. Their states still count
        among the directory's results (:func:`~granperc.campaign.systems.final_states` takes every done job of
        the ledger). O(jobs)."""
        tables = {os.path.abspath(t) for t, _ in self.pairs}
        ids = {j.id for j in self.jobs}
        out: Dict[str, List[str]] = {}
        for r in self.ledger.jobs().values():
            if (r["status"] in ("done", "partial") and r["job"] not in ids and r["tbl"]
                    and os.path.abspath(r["tbl"]) in tables):
                out.setdefault(os.path.abspath(r["tbl"]), []).append(r["description"] or r["job"])
        return out

    def _warn_edited_tables(self):
        for table, rows in sorted(self.edited_rows().items()):
            shown = ", ".join(sorted(rows)[:3]) + (" ..." if len(rows) > 3 else "")
            self.log(f"campaign: WARNING: {len(rows)} job(s) done earlier from {table} are no longer rows of it "
                     f"(the table was edited since they ran: {shown}); their states stay among the results of "
                     f"{self.outdir}. Run an edited table into a new -o directory to keep its results apart.")

    # --------------------------------------------------------------- run
    def _spec(self, j: Job) -> dict:
        # the outdir as a literal YADE's table reader gives back (no blank, no '#': table_literal), and the
        # table named relative to the job's directory (its cwd) when the path holds a ':' (YADE splits
        # YADE_BATCH=FILE:LINE at the first ':')
        table = write_row_table(j.table_file, j.row, {"outdir": table_literal(j.outdir)})
        if ":" in j.table_file:
            table = os.path.relpath(j.table_file, j.outdir) + ":2"
        sp = j.row.special
        env = {k[1:]: v for k, v in sp.items() if k not in ("!SCRIPT", "!THREADS", "!OMP_NUM_THREADS", "!EXEC")}
        repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        if os.path.isdir(os.path.join(repo, "yadescripts")):  # the scenes' library beside this granperc
            env["PYTHONPATH"] = repo + os.pathsep + os.environ.get("PYTHONPATH", "")
        return dict(id=j.id, script=j.script, executable=sp.get("!EXEC", self.executable), threads=j.threads,
                    table=table, outdir=j.outdir, log=j.log, marker=self._marker(j), campaign_dir=self.outdir,
                    env=env)

    def _marker(self, j):
        return os.path.join(self.outdir, "running", j.id + ".json")

    def run(self, client) -> dict:
        """Run the planned jobs on ``client``; return the summary (counts). KeyboardInterrupt stops cleanly.

        ``client`` is a Dask client, or a zero-argument callable returning
        one (:func:`granperc.parallel.make_cluster`), called only when there is work to do
        (:attr:`client` then holds it, for the caller to close).
        """
        self._lock()
        self.ledger = Ledger(self.outdir, create=True)
        driver = driver_record()
        self.ledger.set_meta(driver=driver)  # `campaign status` tells a dead driver's jobs from running ones
        try:
            return self._run(client)
        finally:
            with contextlib.suppress(Exception):  # the driver's end: its running jobs are interrupted
                self.ledger.set_meta(driver=dict(driver, ended=time.time()))
            self._unlock()

    def _run(self, client) -> dict:
        from distributed import as_completed

        from ..progress import PLAIN_INTERVAL_S, progress_bar

        self.ledger.register(self.jobs)
        if self.analysis is not None:
            self.ledger.set_meta(analysis=self.analysis)
        self.ledger.set_meta(pairs=[[os.path.abspath(t), os.path.abspath(s)] for t, s in self.pairs],
                             group_by=self.group_by)
        run, done, failed, changed = self.plan()
        self._warn_edited_tables()
        for f in glob.glob(os.path.join(self.outdir, "running", "*.json")):
            os.remove(f)  # markers of a campaign that died: those jobs are pending again
        self.ledger.mark([j.id for j in run], "pending")
        msg = f"campaign: {len(self.jobs)} job(s): {len(run)} to run"
        if done:
            msg += f", {len(done)} done earlier (skipped)"
        if changed:
            msg += f", {len(changed)} done earlier whose states changed or went missing (run again)"
        if failed:
            msg += f", {len(failed)} failed earlier (not retried without --retry-failed)"
        self.log(msg)
        jobs_by_id = {j.id: j for j in run}
        self._run_ids = set(jobs_by_id)
        if callable(client) and not hasattr(client, "submit"):
            if not run and not self._analyses_needed():
                return self._summary(run, done, failed)
            client = client()
        self.client = client
        futs = {}
        ac = as_completed()
        for j in sorted(run, key=lambda j: j.order):
            fut = client.submit(run_job, self._spec(j), key=f"job-{j.id}-{os.urandom(4).hex()}", pure=False)
            futs[fut.key] = ("job", j.id, fut)
            ac.add(fut)
        counts = {"done": 0, "failed": 0, "partial": 0}
        running = set()
        self._submitted_analysis = set()
        bar = progress_bar(len(run), desc="jobs", enabled=self.progress, unit="job")
        tty = self.progress is not False and sys.stderr.isatty()
        plain = self.progress is not False and not tty
        last_line = time.monotonic()  # plain mode: a line at least every PLAIN_INTERVAL_S, jobs ending or not
        try:
            self._submit_analyses(client, ac, futs)
            while not ac.is_empty():
                if not ac.has_ready():
                    self._poll_markers(jobs_by_id, running)
                    bar.set_postfix_str(f"done {counts['done']} failed {counts['failed']} running {len(running)}",
                                        refresh=False)
                    if tty or (plain and time.monotonic() - last_line >= PLAIN_INTERVAL_S):
                        bar.refresh()
                        last_line = time.monotonic()
                    time.sleep(0.2)
                    continue
                for fut in ac.next_batch(block=False):
                    kind, ident, _ = futs.pop(fut.key)
                    if kind == "job":
                        status = self._record_job(jobs_by_id[ident], fut)
                        counts[status] += 1
                        running.discard(ident)
                        bar.set_postfix_str(f"done {counts['done']} failed {counts['failed']} running "
                                            f"{len(running)}", refresh=False)
                        bar.update()  # draws the line (plain mode: when PLAIN_INTERVAL_S have passed)
                        self._submit_analyses(client, ac, futs)
                    else:
                        self._record_analysis(ident, fut)
        except KeyboardInterrupt:
            bar.close()
            client.cancel([f for _, _, f in futs.values()])
            c = self._summary(run, done, failed)
            self.log(f"campaign: interrupted; {c['done'] + c['partial']} job(s) done, "
                     f"{c['pending'] + c['running']} left: the same command again runs the rest")
            raise
        finally:
            bar.close()
        return self._summary(run, done, failed)

    def _summary(self, run, done, failed):
        """The counts of this campaign's jobs (the tables' rows) by status; ``other_done``: jobs done earlier
        whose rows are no longer in the tables (their states stay among the directory's results)."""
        rows = self.ledger.jobs()
        ids = {j.id for j in self.jobs}
        c = {s: 0 for s in STATUSES}
        for jid in ids:
            c[rows[jid]["status"] if jid in rows else "pending"] += 1
        c["other_done"] = sum(r["status"] in ("done", "partial") for jid, r in rows.items() if jid not in ids)
        c["run"] = len(run)
        c["skipped"] = len(done)
        c["failed_earlier"] = len(failed)
        return c

    def _seeded_states(self):
        """(job id, state record, seed) of every final state whose place in its system is settled: state i of
        a system (:func:`~granperc.campaign.systems.systems`) has seed + i."""
        base = self.analysis["seed"]
        for sysm in systems(self.ledger.jobs(), self.pairs, self.group_by, blocking=self._run_ids):
            for i, (jid, s) in enumerate(sysm.states):
                yield jid, s, base + i

    def _analyses_needed(self) -> bool:
        if self.analysis is None:
            return False
        stored = self.ledger.analysis()
        for _, s, seed in self._seeded_states():
            a = stored.get(s["path"])
            if not (a and a["state_sha1"] == s["sha1"] and a["seed"] == seed and a["settings"] == self.analysis):
                return True
        return False

    def _poll_markers(self, jobs_by_id, running):
        for f in glob.glob(os.path.join(self.outdir, "running", "*.json")):
            jid = os.path.basename(f)[:-5]
            if jid in running or jid not in jobs_by_id:
                continue
            try:
                with open(f) as fh:
                    m = json.load(fh)
            except (OSError, ValueError):
                continue
            running.add(jid)
            self.ledger.mark([jid], "running", host=m.get("host"), worker=m.get("worker"), pid=m.get("pid"),
                             slurm_job_id=m.get("slurm_job_id"), started=m.get("started"))

    def _record_job(self, j: Job, fut) -> str:
        try:
            res = fut.result()
        except Exception as exc:  # KilledWorker (the worker died on it too often), or an engine bug
            res = dict(exit_code=None, message=f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}",
                       states=[], ended=time.time())
        if res.get("exit_code") == 0 and res["states"]:
            status = "done" if any(s["status"] == "final" for s in res["states"]) else "partial"
        else:
            status = "failed"
        self.ledger.finish(j.id, status, res)
        try:
            os.remove(self._marker(j))
        except OSError:
            pass
        return status

    def _submit_analyses(self, client, ac, futs):
        """Submit the analysis of every final state whose place (hence seed) is settled and not yet stored.

        State i of a system (:func:`~granperc.campaign.systems.systems`, in campaign order) uses seed +
        i, as ``granperc analyze`` on that system's states; its place is
        settled once every job of its system before it has ended.
        """
        if self.analysis is None:
            return
        stored = self.ledger.analysis()
        for jid, s, seed in self._seeded_states():
            a = stored.get(s["path"])
            if a and a["state_sha1"] == s["sha1"] and a["seed"] == seed and a["settings"] == self.analysis:
                continue
            ident = (s["path"], jid, s["sha1"], seed)
            if ident in self._submitted_analysis:
                continue
            self._submitted_analysis.add(ident)
            fut = client.submit(state_task, os.path.join(self.outdir, s["path"]), self.analysis, seed,
                                key=f"analysis-{jid}-{os.urandom(4).hex()}", pure=False)
            futs[fut.key] = ("analysis", ident, fut)
            ac.add(fut)

    def _record_analysis(self, ident, fut):
        path, jid, sha1, seed = ident
        try:
            text = fut.result()
        except Exception as exc:
            self.log(f"campaign: warning: the analysis of {path} failed ({type(exc).__name__}: {exc}); "
                     "'granperc campaign report' computes it")
            return
        self.ledger.store_analysis(path, jid, sha1, self.analysis, seed, text)


def campaign_from_ledger(outdir) -> Campaign:
    """The Campaign of an existing directory (its pairs and analysis settings from the ledger's meta)."""
    led = Ledger(outdir)
    meta = led.meta()
    c = Campaign(outdir, [tuple(p) for p in meta.get("pairs", [])], group_by=meta.get("group_by"))
    c.analysis = meta.get("analysis")
    c.ledger = led
    return c


#: Names this module held before the campaign package was split: name -> (module, name) now. Served with a
#: DeprecationWarning naming the new place (:func:`__getattr__`) for one release.
MOVED_NAMES = {
    **{n: ("granperc.campaign.jobs", n) for n in ("CONTINUED", "clean_outdir")},
    **{n: ("granperc.campaign.analysis", n) for n in ("ANALYSIS_DEFAULTS", "encode_result", "decode_result",
                                                       "r_grid", "make_ensemble")},
    "analyze_state": ("granperc.campaign.analysis", "state_task"),
    **{n: ("granperc.campaign.systems", n) for n in ("NOT_SYSTEM", "ordered_jobs", "final_states",
                                                      "system_params", "System", "parse_group_by")},
    "driver_state": ("granperc.campaign.driver", "driver_state"),
    "read_campaign_toml": ("granperc.campaign.config", "read_campaign_toml"),
    **{n: ("granperc.parallel", n) for n in ("WORKER_ENV", "WORKER_CONFIG", "MMAP_THRESHOLD", "TRIM_THRESHOLD",
                                             "tune_worker_malloc", "WorkerSetup", "make_cluster", "map_tasks",
                                             "close_client", "check_cluster_kind", "_main_thread",
                                             "_with_worker_setup")},
}


def __getattr__(name):
    """PEP 562: a name that moved out of this module (:data:`MOVED_NAMES`), with a DeprecationWarning."""
    if name not in MOVED_NAMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    from .._moved import _warn

    module, new = MOVED_NAMES[name]
    _warn(f"{__name__}.{name}", f"{module}.{new}", 2)
    return getattr(importlib.import_module(module), new)
