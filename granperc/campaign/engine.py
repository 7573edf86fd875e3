"""The campaign engine: yade-batch rows as Dask tasks, a ledger, resume, per-state analysis tasks.

:class:`Campaign` prepares the jobs (every table read and every script
checked before any job starts), submits the ones to run to a Dask client
(:func:`make_cluster`), records each finished job in the ledger
(:class:`~granperc.campaign.ledger.Ledger`) and submits the per-state
analysis of its states (:func:`granperc.analysis.ensemble.analyze_one`) as tasks on
the same workers. Dask places, retries (a dead worker's task goes to
another) and reports the tasks; the engine schedules nothing itself.

A job is one table row run as ``yade -n -x -j1 SCRIPT`` with
``YADE_BATCH=DIR/tables/<job>.table:2``: a one-row table of the row's own
values (:func:`~granperc.campaign.table.write_row_table`), with ``outdir``
set to ``DIR/states/<job>/``; the log is ``DIR/logs/<job>.log``. The job
id is a stable hash of the script and the row's parameters
(:func:`job_id`), so a rerun of the same command finds its jobs again.

Resume rules (:meth:`Campaign.plan`): a job recorded done (or partial) whose
state files still have their recorded SHA-1 is skipped; a done job whose
states changed or went missing, and every pending or running job (the
campaign died under it) is run again, its state directory emptied first
(:func:`clean_outdir`), unless it holds a restart checkpoint of the job
(scenes with ``checkpointEvery > 0``): then the job continues from it; a failed job is reported, and run again only with
``retry_failed``. Only states recorded in the ledger count: a file a killed
job left behind (partial, truncated, without its run summary) is never a
result.
"""

from __future__ import annotations

import contextlib
import glob
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import sys
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

from ..errors import GranpercError
from ..parallel import (MMAP_THRESHOLD, TRIM_THRESHOLD, WORKER_CONFIG, WORKER_ENV, WorkerSetup,  # noqa: F401
                        _main_thread, _with_worker_setup, check_cluster_kind, close_client, make_cluster, map_tasks,
                        tune_worker_malloc)
from .ledger import STATUSES, Ledger
from .table import Row, evaluate, read_table, table_literal, write_row_table

__all__ = ["Job", "Campaign", "make_cluster", "job_id", "run_job", "analyze_state", "clean_outdir",
           "encode_result", "decode_result", "ANALYSIS_DEFAULTS", "read_campaign_toml", "CONTINUED",
           "map_tasks", "close_client", "tune_worker_malloc", "System", "systems", "system_params", "NOT_SYSTEM",
           "state_problems", "driver_record", "driver_state"]

#: Per-state analysis settings (those of ``granperc analyze``) and their defaults.
ANALYSIS_DEFAULTS = dict(r_step=0.01, seed_fraction=0.1, seed=0, clusters=True, spanning_sample=64, weight="fn")

#: Free space a campaign directory needs before any job starts (MiB).
MIN_FREE_MB = 100.0


# ------------------------------------------------------------------ jobs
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
    place or label in the table.
    """
    params = {k: ("*" if v == "*" else repr(evaluate(v))) for k, v in row.params.items() if k != "outdir"}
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


# -------------------------------------------------------------- analysis
def encode_result(obj):
    """A per-state result (:func:`granperc.analysis.ensemble.analyze_one`) as JSON-able data; :func:`decode_result` inverts it."""
    import numpy as np

    if isinstance(obj, np.ndarray):
        return {"__ndarray__": obj.tolist(), "dtype": str(obj.dtype)}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        if all(isinstance(k, str) for k in obj):
            return {k: encode_result(v) for k, v in obj.items()}
        return {"__items__": [[k, encode_result(v)] for k, v in obj.items()]}
    if isinstance(obj, (list, tuple)):
        return [encode_result(v) for v in obj]
    return obj


def decode_result(obj):
    import numpy as np

    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            return np.asarray(obj["__ndarray__"], dtype=obj["dtype"])
        if "__items__" in obj:
            return {k: decode_result(v) for k, v in obj["__items__"]}
        return {k: decode_result(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [decode_result(v) for v in obj]
    return obj


def r_grid(step):
    """The linearity grid of ``--r-step`` (as ``granperc analyze``: :func:`granperc.analysis._compute.r_grid_of_step`)."""
    from ..analysis._compute import r_grid_of_step

    return r_grid_of_step(step, "r_step")


def analyze_state(path, settings: dict, seed: int) -> str:
    """The per-state analysis of ``granperc analyze`` of one state (a Dask task): analyze_one's dict as JSON."""
    from ..analysis.ensemble import analyze_one

    res = analyze_one(path, r=r_grid(float(settings["r_step"])), seed_fraction=settings["seed_fraction"],
                      seed=seed, clusters=settings["clusters"], weight=settings["weight"],
                      spanning_sample=settings["spanning_sample"], threads=1, strict=False)
    return json.dumps(encode_result(res))


def make_ensemble(settings: dict):
    """The :class:`~granperc.analysis.ensemble.EnsembleAnalysis` of the campaign's analysis settings."""
    from ..analysis.ensemble import EnsembleAnalysis

    return EnsembleAnalysis(r=r_grid(float(settings["r_step"])), seed_fraction=settings["seed_fraction"],
                            seed=settings["seed"], clusters=settings["clusters"],
                            spanning_sample=settings["spanning_sample"], weight=settings["weight"],
                            progress=False, strict=False)


# ----------------------------------------------------------------- TOML
def read_campaign_toml(path) -> dict:
    """A campaign file: ``[[batch]]`` tables (``table``, ``script``, relative to the file), ``[analysis]``,
    and optional ``outdir`` (a string), ``cluster`` (a string), ``workers`` (an integer >= 1),
    ``retry_failed`` (true or false), ``group_by`` (a list of column names: :func:`systems`). Returns the
    checked dict; a key of the wrong type is refused in one line naming the file."""
    import tomllib

    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except FileNotFoundError:
        raise GranpercError(f"{path}: no such campaign file") from None
    except tomllib.TOMLDecodeError as exc:
        raise GranpercError(f"{path}: not valid TOML ({exc})") from None
    except OSError as exc:
        raise GranpercError(f"{path}: cannot read it ({exc.strerror})") from None
    known = {"batch", "analysis", "outdir", "cluster", "workers", "retry_failed", "group_by"}
    bad = sorted(set(doc) - known)
    if bad:
        raise GranpercError(f"{path}: unknown key {bad[0]!r} (known: {', '.join(sorted(known))})")
    batches = doc.get("batch")
    if not isinstance(batches, list) or not batches:
        raise GranpercError(f"{path}: no [[batch]] entry (each with table = \"...\" and script = \"...\")")
    base = os.path.dirname(os.path.abspath(path))
    pairs = []
    for i, b in enumerate(batches, 1):
        if not isinstance(b, dict) or not isinstance(b.get("table"), str) or not isinstance(b.get("script"), str):
            raise GranpercError(f"{path}: [[batch]] entry {i} needs table = \"FILE\" and script = \"FILE\" "
                                "(strings)")
        extra = sorted(set(b) - {"table", "script"})
        if extra:
            raise GranpercError(f"{path}: [[batch]] entry {i}: unknown key {extra[0]!r}")
        pairs.append((os.path.join(base, b["table"]), os.path.join(base, b["script"])))
    analysis = doc.get("analysis", {})
    if not isinstance(analysis, dict):
        raise GranpercError(f"{path}: [analysis] must be a table")
    enabled = analysis.pop("enabled", True)
    bad = sorted(set(analysis) - set(ANALYSIS_DEFAULTS))
    if bad:
        raise GranpercError(f"{path}: [analysis]: unknown key {bad[0]!r} (known: enabled, "
                            f"{', '.join(ANALYSIS_DEFAULTS)})")
    out = {"pairs": pairs, "analysis": dict(ANALYSIS_DEFAULTS, **analysis) if enabled else None}
    for k in ("outdir", "cluster"):
        if k in doc and not (isinstance(doc[k], str) and doc[k]):
            raise GranpercError(f"{path}: {k} must be a string" + (" (local, slurm, pbs or tcp://HOST:PORT)" if
                                                                   k == "cluster" else "") + f", got {doc[k]!r}")
    w = doc.get("workers", 1)
    if isinstance(w, bool) or not isinstance(w, int) or w < 1:
        raise GranpercError(f"{path}: workers must be a whole number >= 1, got {w!r}")
    if not isinstance(doc.get("retry_failed", False), bool):
        raise GranpercError(f"{path}: retry_failed must be true or false, got {doc['retry_failed']!r}")
    if "group_by" in doc:
        out["group_by"] = check_group_by(doc["group_by"], f"{path}: group_by")
    for k in ("outdir", "cluster", "workers", "retry_failed"):
        if k in doc:
            out[k] = os.path.join(base, doc[k]) if k == "outdir" else doc[k]
    return out


def check_analysis_settings(s: dict) -> dict:
    """Validate analysis settings (as ``granperc analyze`` would) before any job starts."""
    s = dict(ANALYSIS_DEFAULTS, **s)
    try:
        s["r_step"] = float(s["r_step"])
        r_grid(s["r_step"])
        s["seed"] = int(s["seed"])
        if s["seed_fraction"] != "all":
            s["seed_fraction"] = float(s["seed_fraction"])
            if not 0 < s["seed_fraction"] <= 1:
                raise ValueError("seed_fraction must lie in (0, 1] or be 'all'")
        if s["spanning_sample"] != "all":
            s["spanning_sample"] = int(s["spanning_sample"])
        if s["weight"] not in ("fn", "dfn"):
            raise ValueError("weight must be fn or dfn")
        s["clusters"] = bool(s["clusters"])
    except (TypeError, ValueError) as exc:
        raise GranpercError(f"analysis settings: {exc}") from None
    return s



def ordered_jobs(rows: Dict[str, dict], pairs) -> List[dict]:
    """Ledger rows in campaign order: the tables in the order given (others after), then line numbers."""
    place = {os.path.abspath(t): i for i, (t, _) in enumerate(pairs)}
    return sorted(rows.values(), key=lambda r: (place.get(os.path.abspath(r["tbl"] or ""), len(place)),
                                                r["tbl"] or "", r["line"] or 0, r["job"]))


def final_states(rows: Dict[str, dict], pairs, blocking=()) -> Tuple[List[Tuple[str, dict]], bool]:
    """(job id, state record) of every final state of the done jobs in campaign order, and whether complete.

    All systems together; the analysis seeds count within each system
    (:func:`systems`: of a campaign of one system, state i of this list is
    analysed with seed + i). The list stops (complete False) at the first
    job in ``blocking`` still pending or running.
    """
    out = []
    for r in ordered_jobs(rows, pairs):
        if r["status"] in ("pending", "running"):
            if r["job"] in blocking:
                return out, False
            continue
        if r["status"] == "done":
            out += [(r["job"], s) for s in r["states"] if s.get("status") == "final"]
    return out, True


# -------------------------------------------------------------- systems
#: Table columns that do not make another system: ``seed`` (another member of the same ensemble), ``outdir``
#: (the campaign sets it) and ``checkpointEvery`` (restart checkpoints change a run at round-off level only,
#: docs/campaign.md); ``description`` and the ``!`` columns are labels and job settings, never parameters.
NOT_SYSTEM = ("seed", "outdir", "checkpointEvery")


def _canonical(text: str) -> str:
    """A parameter's value text as part of a system's key: ``*`` as it is; a number as the repr of its float
    (``8`` and ``8.0`` are one size, as the scenes make them: yadescripts.params); another value as the repr
    of what it evaluates to (``'a'`` and ``"a"`` are one value); text that does not evaluate as it is."""
    if text == "*":
        return "*"
    try:
        v = evaluate(text)
    except Exception:  # a ledger of another version: compare the text
        return text
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return repr(float(v))
    return repr(v)


def system_params(row: dict, group_by=None) -> Dict[str, str]:
    """The parameters that name a ledger row's system: column -> canonical value text (:func:`_canonical`).

    Parameters
    ----------
    row : dict
        A ledger row (:meth:`Ledger.jobs`: ``params`` decoded).
    group_by : list of str or None
        The columns that name a system; None: every scene parameter but
        those of :data:`NOT_SYSTEM` (a column left at the script's default,
        ``*`` or absent, is left out, so the two are one system). A named
        column a row lacks is ``'*'``.

    Returns
    -------
    dict
    """
    params = row.get("params") or {}
    if group_by is None:
        out = {k: _canonical(v) for k, v in params.items()
               if k != "description" and not k.startswith("!") and k not in NOT_SYSTEM}
        return {k: v for k, v in out.items() if v != "*"}
    return {k: (_canonical(params[k]) if k in params else "*") for k in group_by}


@dataclass
class System:
    """The final states of one system of a campaign: the same script and the same :func:`system_params`.

    Attributes
    ----------
    script : str
        The script's real path.
    params : dict
        Its parameters (column -> canonical value text).
    states : list of (str, dict)
        (job id, state record) of its final states, in campaign order:
        state i is analysed with seed + i.
    complete : bool
        False when the list stops at a job still to run (the places after
        it are not settled).
    name : str
        The name of its result directory in a report (:func:`systems`).
    paths, results : list
        Filled by :func:`granperc.campaign.command.collect_systems`.
    """

    script: str
    params: Dict[str, str]
    states: List[Tuple[str, dict]] = field(default_factory=list)
    complete: bool = True
    name: str = ""
    paths: List[str] = field(default_factory=list)
    results: List[dict] = field(default_factory=list)


def _value_label(v: str) -> str:
    """A canonical value as a short label: numbers with %g, strings without quotes, ``*`` as 'default'."""
    if v == "*":
        return "default"
    try:
        x = evaluate(v)
    except Exception:
        return v
    if isinstance(x, float):
        return f"{x:g}"
    return str(x)


def _name_systems(found: List[System]) -> None:
    """Name each system's result directory: the script's stem, then ``-NAMEVALUE`` for every parameter whose
    value is not the same in all systems (``iso2d-L6``, ``iso2d-L7``); ``-2``, ``-3`` ... where two names
    would be equal."""
    names = sorted({k for s in found for k in s.params})
    differ = [k for k in names if len({s.params.get(k, "*") for s in found}) > 1]
    taken = set()
    for s in found:
        stem = os.path.splitext(os.path.basename(s.script))[0]
        name = stem + "".join(f"-{k}{_value_label(s.params.get(k, '*'))}" for k in differ)
        name = re.sub(r"[^A-Za-z0-9._+=-]", "_", name).lstrip(".") or "system"
        k, s.name = 1, name
        while s.name in taken:
            k += 1
            s.name = f"{name}-{k}"
        taken.add(s.name)


def systems(rows: Dict[str, dict], pairs, group_by=None, blocking=()) -> List[System]:
    """The final states of the done jobs, one :class:`System` per system, in campaign order.

    Jobs group by their script and :func:`system_params` (``group_by``);
    the systems come in the order of their first job, each with its states
    in campaign order (:func:`ordered_jobs`), so state i of a system is
    analysed with seed + i, as ``granperc analyze`` on that system's files.
    A system's list stops (``complete`` False) at its first job in
    ``blocking`` still pending or running. Systems without a final state
    are left out. O(jobs).
    """
    found: Dict[tuple, System] = {}
    for r in ordered_jobs(rows, pairs):
        p = system_params(r, group_by)
        key = (os.path.realpath(r["script"] or ""), tuple(sorted(p.items())))
        s = found.get(key)
        if s is None:
            s = found[key] = System(key[0], p)
        if not s.complete:
            continue
        if r["status"] in ("pending", "running"):
            if r["job"] in blocking:
                s.complete = False
            continue
        if r["status"] == "done":
            s.states += [(r["job"], st) for st in r["states"] if st.get("status") == "final"]
    out = [s for s in found.values() if s.states]
    _name_systems(out)
    return out


def parse_group_by(text, where="--group-by") -> List[str]:
    """Column names of ``--group-by`` (comma- or blank-separated; ``''``: none, one system per script)."""
    names = [n for n in re.split(r"[,\s]+", str(text).strip()) if n]
    return check_group_by(names, where)


def check_group_by(names, where="group_by") -> List[str]:
    """A checked ``group_by``: a list of column names (identifiers, none of :data:`NOT_SYSTEM`)."""
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise GranpercError(f"{where} must be a list of parameter names, e.g. group_by = [\"L\"], got {names!r}")
    for n in names:
        if not n.isidentifier():
            raise GranpercError(f"{where}: {n!r} is not a parameter name")
        if n in NOT_SYSTEM:
            raise GranpercError(f"{where}: {n!r} does not name a system (rows that differ only in seed, outdir "
                                "or checkpointEvery are one ensemble)")
    return list(dict.fromkeys(names))


# ------------------------------------------------------- states, driver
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


def _boot_id() -> Optional[str]:
    try:
        with open("/proc/sys/kernel/random/boot_id") as fh:
            return fh.read().strip()
    except OSError:
        return None


def _proc_start(pid) -> Optional[Tuple[str, int]]:
    """(state letter, start time in clock ticks since boot) of a process from /proc, None if there is none."""
    try:
        with open(f"/proc/{int(pid)}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return fields[0], int(fields[19])
    except (OSError, ValueError, IndexError):
        return None


def driver_record() -> dict:
    """The running driver (this process), for the ledger's meta ``driver``: pid, host, start (Unix time), and
    the boot id and start ticks that tell it from a later process of the same pid."""
    st = _proc_start(os.getpid())
    return dict(pid=os.getpid(), host=socket.gethostname(), started=time.time(), boot=_boot_id(),
                ticks=st[1] if st else None, ended=None)


def _lock_held(outdir) -> Optional[bool]:
    """Whether a process holds the campaign's lock (``DIR/campaign.lock``, taken by every driver for its whole
    run): a shared lock tried and let go at once. None when the file cannot be opened."""
    import fcntl

    try:
        fh = open(os.path.join(outdir, "campaign.lock"), "r")
    except FileNotFoundError:
        return False
    except OSError:
        return None
    try:
        fcntl.flock(fh, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    else:
        fcntl.flock(fh, fcntl.LOCK_UN)
        return False
    finally:
        fh.close()


def driver_state(outdir, rec: Optional[dict]) -> str:
    """'alive', 'gone' or 'unknown': whether the driver of a ledger's meta ``driver`` still runs.

    A driver that recorded its end is gone. On its own host (same boot) its
    pid is looked up in /proc, with its start time (a later process of the
    same pid is not it; a zombie is gone). Elsewhere, or for a ledger
    without the record, the campaign's lock tells: every driver holds it
    while it runs and the system lets it go when the process dies.
    """
    if rec and rec.get("ended"):
        return "gone"
    if rec and rec.get("host") == socket.gethostname() and rec.get("pid"):
        boot = _boot_id()
        if rec.get("boot") and boot and rec["boot"] != boot:
            return "gone"  # the machine rebooted since
        st = _proc_start(rec["pid"])
        if st is None or st[0] in "ZXx" or (rec.get("ticks") is not None and st[1] != rec["ticks"]):
            return "gone"
        return "alive"
    held = _lock_held(outdir)
    return "unknown" if held is None else ("alive" if held else "gone")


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
        Per-state analysis settings (:data:`ANALYSIS_DEFAULTS`), None: none.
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
        The columns that name a system (:func:`systems`; None: every scene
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
            raise GranpercError(f"{self.outdir}: another 'granperc campaign run' is using it ({who or 'running'})")
        self._lockfh.seek(0)
        self._lockfh.truncate()
        self._lockfh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        self._lockfh.flush()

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
        among the directory's results (:func:`final_states` takes every done job of the ledger). O(jobs)."""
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
        one (:func:`make_cluster`), called only when there is work to do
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
        a system (:func:`systems`) has seed + i."""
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

        State i of a system (:func:`systems`, in campaign order) uses seed +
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
            fut = client.submit(analyze_state, os.path.join(self.outdir, s["path"]), self.analysis, seed,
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

