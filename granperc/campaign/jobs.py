"""A campaign's jobs: one yade-batch row run as ``yade -n -x -jN SCRIPT`` in a Dask worker, and its states.

A job (:class:`Job`) is one table row run as ``yade -n -x -j1 SCRIPT`` with
``YADE_BATCH=DIR/tables/<job>.table:2``: a one-row table of the row's own
values (:func:`~granperc.campaign.table.write_row_table`), with ``outdir``
set to ``DIR/states/<job>/``; the log is ``DIR/logs/<job>.log``. The job
id is a stable hash of the script and the row's parameters
(:func:`job_id`), so a rerun of the same command finds its jobs again.
:func:`run_job` is the Dask task that runs it and returns its record (the
states it wrote, with their SHA-1); :func:`state_problems` checks such a
record against the files.
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import time
from dataclasses import dataclass
from typing import List, Tuple

from .table import Row, evaluate

__all__ = ["Job", "job_id", "clean_outdir", "CONTINUED", "run_job", "state_problems"]


@dataclass
class Job:
    """One table row to run: id, script, row, and its paths under the campaign directory."""

    id: str
    script: str
    row: Row
    outdir: str
    log: str
    table_file: str
    order: Tuple[int, int]

    @property
    def threads(self) -> int:
        sp = self.row.special
        return int(sp.get("!THREADS", sp.get("!OMP_NUM_THREADS", 1)))


def job_id(script, row: Row) -> str:
    """``<script stem>-<12 hex>``: SHA-1 of the script's real path and the row's evaluated parameters.

    ``outdir`` and ``description`` are left out (the campaign sets the
    first, the second is a label), so a rerun matches rows whatever their
    place or label in the table; so are the columns whose value is ``*``
    (the scene's default: the job is the one without that column).
    """
    params = {k: repr(evaluate(v)) for k, v in row.params.items() if k != "outdir" and v != "*"}
    special = {k: v for k, v in row.special.items() if k in ("!EXEC",)}
    blob = json.dumps({"script": os.path.realpath(script), "params": params, "special": special}, sort_keys=True)
    # blanks, '#' and ':' of the script's name become '_': the id names the job's table, which YADE_BATCH
    # (FILE:LINE) names, and its state directory (a job of such a script never ran before: its table was
    # unreadable), so every id that worked before is unchanged
    stem = re.sub(r"[\s#:]", "_", os.path.splitext(os.path.basename(script))[0])
    return f"{stem}-{hashlib.sha1(blob.encode()).hexdigest()[:12]}"


def clean_outdir(path) -> bool:
    """Make a job's state directory ready for the job to run (again); True if it will continue from a checkpoint.

    A directory holding a restart checkpoint (``*.restart.pkl``, written by a
    scene with ``checkpointEvery > 0``, :mod:`yadescripts.restart`) keeps
    everything but temporaries: the scene continues from the checkpoint (it
    checks the checkpoint's parameters, code and checksum, and otherwise
    starts again and removes its earlier states), and the states written
    before the checkpoint stay (complete files, written through a temporary
    name; the continued run rewrites the later ones bit for bit). Any other
    directory is emptied: a rerun starts from nothing.
    """
    from ..outputs import TMP_INFIX

    os.makedirs(path, exist_ok=True)
    names = os.listdir(path)
    resume = any(n.endswith(".restart.pkl") for n in names)
    for name in names:
        if resume and TMP_INFIX not in name:
            continue
        p = os.path.join(path, name)
        if os.path.isdir(p) and not os.path.islink(p):
            shutil.rmtree(p, ignore_errors=True)
        else:
            try:
                os.remove(p)
            except OSError:
                pass
    return resume


#: the line a scene prints when it continues from a restart checkpoint (yadescripts/restart.py)
CONTINUED = "continuing from the restart checkpoint"


def _continued_line(log) -> str:
    """The scene's last "continuing from the restart checkpoint ..." line in a job's log, else ''."""
    line = ""
    try:
        with open(log, errors="replace") as fh:
            for ln in fh:
                if CONTINUED in ln:
                    line = ln.strip()
    except OSError:
        pass
    return line


def _first_error_line(log, rc) -> str:
    """The guard's or the error's first line of a job's log (``granperc: FAILED:`` / ``error:``), else its last."""
    try:
        with open(log, errors="replace") as fh:
            lines = [ln.strip() for ln in fh]
    except OSError:
        lines = []
    for prefix in ("granperc: FAILED:", "granperc: error:"):
        for ln in lines:
            if ln.startswith(prefix):
                return ln
    errors = [ln for ln in lines if "Error" in ln and not ln.startswith("File ")]
    tail = [ln for ln in lines if ln]
    return errors[-1] if errors else (tail[-1] if tail else f"exit status {rc}, empty log")


def _collect_states(outdir, campaign_dir) -> List[dict]:
    """The states a job wrote: every ``*.npz`` with its run summary (``.summary.json``), with SHA-1 and status."""
    from ..provenance import sha1_file

    out = []
    for p in sorted(glob.glob(os.path.join(glob.escape(outdir), "*.npz"))):
        summ = p[:-4] + ".summary.json"
        try:
            with open(summ) as fh:
                status = json.load(fh).get("status", "final")
        except (OSError, ValueError):
            continue  # a state without its summary: the run did not finish writing it
        out.append({"path": os.path.relpath(p, campaign_dir), "sha1": sha1_file(p), "bytes": os.path.getsize(p),
                    "status": status})
    return out


def _set_pdeathsig():  # the yade process dies with the worker thread that started it
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:
        pass


def run_job(spec: dict) -> dict:
    """Run one job (in a Dask worker): ``yade -n -x -jN SCRIPT`` with its one-row table; return its record.

    ``spec``: id, script, executable, threads, table (``FILE:2``), outdir,
    log, marker, campaign_dir, env. The marker file (host, worker, pid,
    start) says the job runs; the driver turns it into the ledger's
    ``running``. Returns exit_code, message, states, cpu_s, host, worker,
    pid, slurm_job_id, started, ended. Never raises for a failing job.
    """
    import subprocess

    started = time.time()
    try:
        from distributed import get_worker

        worker = get_worker().address
    except Exception:
        worker = ""
    host = socket.gethostname()
    base = dict(host=host, worker=worker, pid=os.getpid(), slurm_job_id=os.environ.get("SLURM_JOB_ID"),
                started=started)
    resume = clean_outdir(spec["outdir"])
    from ..outputs import atomic_write_text

    atomic_write_text(spec["marker"], json.dumps(base))
    env = dict(os.environ)
    env.update(spec["env"])
    env.update(YADE_BATCH=spec["table"], DISPLAY="", OMP_NUM_THREADS=str(spec["threads"]),
               OMP_WAIT_POLICY="PASSIVE")
    cmd = [spec["executable"], "-n", "-x", f"-j{spec['threads']}", spec["script"]]
    try:
        with open(spec["log"], "a" if resume else "w") as log:
            log.write(f"# granperc campaign job {spec['id']} on {host} ({worker}): YADE_BATCH={spec['table']} "
                      f"{' '.join(cmd)}\n")
            log.flush()
            proc = subprocess.Popen(cmd, cwd=spec["outdir"], env=env, stdout=log, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, preexec_fn=_set_pdeathsig)
            _, status, ru = os.wait4(proc.pid, 0)
            proc.returncode = rc = os.waitstatus_to_exitcode(status)
        cpu = ru.ru_utime + ru.ru_stime
    except OSError as exc:
        return dict(base, exit_code=127, message=f"cannot start {cmd[0]}: {exc.strerror or exc}", states=[],
                    cpu_s=0.0, ended=time.time())
    states = _collect_states(spec["outdir"], spec["campaign_dir"]) if rc == 0 else []
    if rc == 0:
        message = _continued_line(spec["log"]) if states else "exit 0 but no state written (no .npz with its run " \
                                                              "summary)"
    elif rc < 0:
        message = f"killed by signal {-rc}"
    else:
        message = _first_error_line(spec["log"], rc)
    return dict(base, exit_code=rc, message=message, states=states, cpu_s=round(cpu, 3), ended=time.time())


def state_problems(outdir, states, verify=True) -> List[Tuple[str, str]]:
    """(path, what) for each recorded state that is missing, of another size or (``verify``) of another SHA-1.

    Parameters
    ----------
    outdir : str
        The campaign directory (state paths are relative to it).
    states : list of dict
        A ledger row's ``states``.
    verify : bool
        Also compare every file's SHA-1 (reads every byte); False: sizes only.
    """
    from ..provenance import sha1_file

    out = []
    for s in states:
        p = os.path.join(outdir, s["path"])
        try:
            size = os.path.getsize(p)
        except OSError:
            out.append((p, "missing"))
            continue
        if size != s.get("bytes", size):
            out.append((p, f"changed ({size} bytes, recorded {s['bytes']})"))
        elif verify:
            try:
                if sha1_file(p) != s["sha1"]:
                    out.append((p, "changed (SHA-1 differs from the recorded one)"))
            except OSError as exc:
                out.append((p, f"unreadable ({exc.strerror or exc})"))
    return out
