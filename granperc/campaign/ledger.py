"""The campaign ledger: ``DIR/campaign.sqlite`` (standard library sqlite3, WAL journal).

One row per job in ``jobs``, one per analysed state in ``analysis``, the
campaign's settings in ``meta``. The journal is WAL, so ``granperc campaign
status`` reads while ``run`` writes; a finished job's row is written in one
transaction (:meth:`Ledger.finish`), so a campaign killed at any moment
leaves each row either as it was or complete.

Schema::

    jobs(job TEXT PRIMARY KEY,       -- stable id: hash of (script, row parameters)
         script TEXT, tbl TEXT, line INTEGER, description TEXT,
         params TEXT,                -- JSON: column -> value text (as in the table)
         status TEXT,                -- pending / running / done / partial / failed
         exit_code INTEGER,          -- the scene's 0 / 2 / 3 (negative: killed by that signal)
         message TEXT,               -- the guard's or the error's first line
         states TEXT,                -- JSON list of {path (relative to DIR), sha1, bytes, status}
         cpu_s REAL, host TEXT, worker TEXT, pid INTEGER, slurm_job_id TEXT,
         started REAL, ended REAL,   -- Unix times
         log TEXT, runs INTEGER)     -- log path (relative to DIR); times the job was run
    analysis(state TEXT PRIMARY KEY, -- state path relative to DIR
             job TEXT, state_sha1 TEXT, settings TEXT, seed INTEGER, result TEXT, ended REAL)
    meta(key TEXT PRIMARY KEY, value TEXT)
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
from typing import Dict, List, Optional

from ..errors import GranpercError

__all__ = ["Ledger", "ResultStore", "LEDGER_NAME", "STATUSES"]

LEDGER_NAME = "campaign.sqlite"
STATUSES = ("pending", "running", "done", "partial", "failed")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    job TEXT PRIMARY KEY, script TEXT, tbl TEXT, line INTEGER, description TEXT, params TEXT,
    status TEXT NOT NULL DEFAULT 'pending', exit_code INTEGER, message TEXT, states TEXT,
    cpu_s REAL, host TEXT, worker TEXT, pid INTEGER, slurm_job_id TEXT, started REAL, ended REAL,
    log TEXT, runs INTEGER NOT NULL DEFAULT 0);
CREATE TABLE IF NOT EXISTS analysis (
    state TEXT PRIMARY KEY, job TEXT, state_sha1 TEXT, settings TEXT, seed INTEGER, result TEXT, ended REAL);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);
"""

_JOB_COLUMNS = ("job", "script", "tbl", "line", "description", "params", "status", "exit_code", "message",
                "states", "cpu_s", "host", "worker", "pid", "slurm_job_id", "started", "ended", "log", "runs")


class Ledger:
    """The sqlite3 ledger of a campaign directory.

    Parameters
    ----------
    outdir : str
        The campaign directory (the ledger is ``outdir/campaign.sqlite``).
    create : bool
        Create the file and its tables (``run``); False: it must exist
        (``status``, ``report``).
    """

    def __init__(self, outdir, create=False):
        self.outdir = os.fspath(outdir)
        self.path = os.path.join(self.outdir, LEDGER_NAME)
        if not create and not os.path.isfile(self.path):
            raise GranpercError(f"{self.outdir}: no campaign ledger ({LEDGER_NAME}); is it the -o DIR of a "
                                "'granperc campaign run'?")
        try:
            self.db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            self.db.row_factory = sqlite3.Row
            if create:
                self.db.execute("PRAGMA journal_mode=WAL")
                self.db.executescript(_SCHEMA)
            else:
                self.db.execute("SELECT count(*) FROM jobs").fetchone()
        except sqlite3.DatabaseError as exc:
            raise GranpercError(f"{self.path}: not a campaign ledger ({exc})") from None

    def close(self):
        self.db.close()

    # ------------------------------------------------------------ writes
    def _tx(self, statements):
        """Run (sql, args) pairs in one transaction."""
        db = self.db
        try:
            db.execute("BEGIN IMMEDIATE")
            for sql, args in statements:
                db.execute(sql, args)
            db.execute("COMMIT")
        except BaseException:
            _rollback_if_open(db)
            raise

    def set_meta(self, **items):
        self._tx([("INSERT OR REPLACE INTO meta(key, value) VALUES (?, ?)", (k, json.dumps(v)))
                  for k, v in items.items()])

    def meta(self) -> dict:
        return {r["key"]: json.loads(r["value"]) for r in self.db.execute("SELECT key, value FROM meta")}

    def register(self, jobs) -> None:
        """Insert the jobs not yet in the ledger as pending (one transaction); known rows are kept."""
        self._tx([("INSERT OR IGNORE INTO jobs(job, script, tbl, line, description, params, status, log) "
                   "VALUES (?, ?, ?, ?, ?, ?, 'pending', ?)",
                   (j.id, j.script, j.row.table, j.row.line, j.row.description, json.dumps(j.row.values),
                    os.path.relpath(j.log, self.outdir))) for j in jobs])

    def mark(self, job_ids, status, **cols):
        """Set the status (and columns) of jobs, in one transaction."""
        sets = ", ".join(["status = ?"] + [f"{k} = ?" for k in cols])
        self._tx([(f"UPDATE jobs SET {sets} WHERE job = ?", (status, *cols.values(), j)) for j in job_ids])

    def finish(self, job_id, status, result: dict) -> None:
        """Record a job's end: every column of its row in one transaction (runs + 1)."""
        cols = dict(status=status, exit_code=result.get("exit_code"), message=result.get("message", ""),
                    states=json.dumps(result.get("states", [])), cpu_s=result.get("cpu_s"),
                    host=result.get("host"), worker=result.get("worker"), pid=result.get("pid"),
                    slurm_job_id=result.get("slurm_job_id"), started=result.get("started"),
                    ended=result.get("ended", time.time()))
        sets = ", ".join(f"{k} = ?" for k in cols)
        self._tx([(f"UPDATE jobs SET {sets}, runs = runs + 1 WHERE job = ?", (*cols.values(), job_id))])

    def store_analysis(self, state, job_id, state_sha1, settings: dict, seed: int, result_json: str) -> None:
        self._tx([("INSERT OR REPLACE INTO analysis(state, job, state_sha1, settings, seed, result, ended) "
                   "VALUES (?, ?, ?, ?, ?, ?, ?)",
                   (state, job_id, state_sha1, json.dumps(settings, sort_keys=True), int(seed), result_json,
                    time.time()))])

    # ------------------------------------------------------------- reads
    def jobs(self) -> Dict[str, dict]:
        """job id -> row (dict; ``params`` and ``states`` decoded)."""
        out = {}
        for r in self.db.execute(f"SELECT {', '.join(_JOB_COLUMNS)} FROM jobs"):
            d = dict(r)
            d["params"] = json.loads(d["params"]) if d["params"] else {}
            d["states"] = json.loads(d["states"]) if d["states"] else []
            out[d["job"]] = d
        return out

    def analysis(self) -> Dict[str, dict]:
        """state (relative path) -> its analysis row (``settings`` decoded, ``result`` left as JSON text)."""
        out = {}
        for r in self.db.execute("SELECT state, job, state_sha1, settings, seed, result, ended FROM analysis"):
            d = dict(r)
            d["settings"] = json.loads(d["settings"])
            out[d["state"]] = d
        return out

    def counts(self) -> Dict[str, int]:
        c = {s: 0 for s in STATUSES}
        for r in self.db.execute("SELECT status, count(*) AS n FROM jobs GROUP BY status"):
            c[r["status"]] = r["n"]
        return c

    def failures(self) -> List[dict]:
        return [dict(r) for r in self.db.execute(
            "SELECT job, tbl, line, exit_code, message, log FROM jobs WHERE status = 'failed' ORDER BY tbl, line")]

    def cpu_hours(self) -> float:
        v = self.db.execute("SELECT sum(cpu_s) FROM jobs").fetchone()[0]
        return (v or 0.0) / 3600.0

    def get(self, job_id) -> Optional[dict]:
        return self.jobs().get(job_id)


def _rollback_if_open(db) -> None:
    """Roll back ``db``'s open transaction, if there is one: an exception (Ctrl-C's KeyboardInterrupt included)
    that lands just after COMMIT or before BEGIN has none, and a ROLLBACK then would replace it with sqlite's
    'cannot rollback - no transaction is active'."""
    if db.in_transaction:
        try:
            db.execute("ROLLBACK")
        except sqlite3.Error:
            pass


class ResultStore:
    """Per-state results of a long ensemble (``granperc rgg``), kept across interruptions: ``PATH`` (sqlite3, WAL).

    ``results(idx INTEGER PRIMARY KEY, name TEXT, result BLOB)`` holds each
    finished state's result (a pickle of the ensemble's per-state dict),
    written a chunk per transaction as the chunks end; ``meta(key, value)``
    the settings the results belong to. Opening a store whose settings
    differ from ``settings`` empties it (the results are of another run:
    they are never mixed), with :attr:`note` saying so.

    Parameters
    ----------
    path : str
        The store file.
    settings : dict
        JSON-able settings the results depend on (sizes, seeds, analysis settings, version).
    """

    def __init__(self, path, settings: dict):
        self.path = os.fspath(path)
        self.settings = json.dumps(settings, sort_keys=True)
        self.note = ""
        try:
            self.db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.executescript("CREATE TABLE IF NOT EXISTS results (idx INTEGER PRIMARY KEY, name TEXT, "
                                  "result BLOB); CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);")
            row = self.db.execute("SELECT value FROM meta WHERE key = 'settings'").fetchone()
        except sqlite3.DatabaseError as exc:
            raise GranpercError(f"{self.path}: not a result store of granperc ({exc}); delete it") from None
        if row is None or row[0] != self.settings:
            n = self.db.execute("SELECT count(*) FROM results").fetchone()[0]
            if n:
                self.note = f"{self.path}: {n} stored result(s) of other settings discarded"
            self.db.execute("BEGIN IMMEDIATE")
            self.db.execute("DELETE FROM results")
            self.db.execute("INSERT OR REPLACE INTO meta VALUES ('settings', ?)", (self.settings,))
            self.db.execute("COMMIT")

    def load(self, names) -> Dict[int, dict]:
        """{index: result} of the stored results whose index and name match ``names``."""
        import pickle

        out = {}
        for idx, name, blob in self.db.execute("SELECT idx, name, result FROM results"):
            if 0 <= idx < len(names) and names[idx] == name:
                out[idx] = pickle.loads(blob)
        return out

    def put(self, items) -> None:
        """Store ``[(index, name, result)]`` in one transaction.

        An exception at any point (a KeyboardInterrupt from Ctrl-C included) leaves the store as it was before
        the call or with the whole chunk, never half of it, and is raised as it came: the rollback runs only
        while a transaction is open (an interrupt just after COMMIT has none to roll back).
        """
        import pickle

        blobs = [(int(i), str(n), pickle.dumps(r, protocol=4)) for i, n, r in items]
        try:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.executemany("INSERT OR REPLACE INTO results VALUES (?, ?, ?)", blobs)
            self.db.execute("COMMIT")
        except BaseException:
            _rollback_if_open(self.db)
            raise

    def count(self) -> int:
        return self.db.execute("SELECT count(*) FROM results").fetchone()[0]

    def remove(self) -> None:
        """Close and delete the store (its run's result is written)."""
        self.db.close()
        for suffix in ("", "-wal", "-shm"):
            try:
                os.remove(self.path + suffix)
            except OSError:
                pass
