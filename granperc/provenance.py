"""Provenance of results: the record every output directory (``run.json``) and converted state carries.

:func:`run_record` is the one place the record is made: the command line,
the granperc and Python versions, the date (UTC), the working directory and
the input files with their size and SHA-1, plus the caller's settings and
counts. :func:`write_run_json` writes it (atomically) as ``DIR/run.json``;
``granperc convert`` stores the same record in the state's
``meta["provenance"]``.

:func:`cpu_model`, :func:`git_commit`, :func:`load_average` and
:func:`machine_line` describe the machine and checkout a measurement ran on
(the benchmarks' and studies' records).
"""

from __future__ import annotations

import datetime
import functools
import hashlib
import json
import os
import platform
import shlex
import subprocess
import sys

from ._version import __version__
from .errors import GranpercError
from .outputs import atomic_write_text
from .state import json_default

__all__ = ["sha1_file", "inputs_record", "run_record", "write_run_json", "cpu_model", "git_commit",
           "load_average", "machine_line"]

#: The checkout this package is imported from (the directory above ``granperc/``).
SOURCE_TREE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def sha1_file(path, block=1 << 20) -> str:
    """SHA-1 (hex) of a file's bytes, read in blocks (O(size), constant memory).

    Remembered per (real path, size, modification time), so a command that
    screens its inputs and then records them in run.json reads each once.
    """
    st = os.stat(path)
    return _sha1_of(os.path.realpath(path), st.st_size, st.st_mtime_ns, block)


@functools.lru_cache(maxsize=65536)
def _sha1_of(path, size, mtime_ns, block):
    h = hashlib.sha1()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(block), b""):
            h.update(chunk)
    return h.hexdigest()


def inputs_record(paths) -> list:
    """One dict per input: absolute path, and for a file its SHA-1 and size in bytes."""
    out = []
    for p in paths:
        entry = {"path": os.path.abspath(p)}
        if os.path.isfile(p):
            entry.update(sha1=sha1_file(p), bytes=os.path.getsize(p))
        out.append(entry)
    return out


def run_record(inputs=(), argv=None, **extra) -> dict:
    """The provenance record: command line, versions, date, working directory, inputs, ``extra``.

    ``argv`` defaults to this process's arguments (``sys.argv[1:]``), shown
    as a ``granperc ...`` command line.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    info = {
        "command": " ".join(shlex.quote(str(a)) for a in ["granperc"] + argv),
        "argv": argv,
        "granperc_version": __version__,
        "python": platform.python_version(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "cwd": os.getcwd(),
        "inputs": inputs_record(inputs),
    }
    info.update(extra)
    return info


def write_run_json(outdir, inputs=(), **extra) -> str:
    """Write ``outdir/run.json`` (:func:`run_record` of ``inputs`` and ``extra``); return its path.

    Raises
    ------
    GranpercError
        If a recorded value is NaN or infinite (it would make invalid JSON).
    """
    info = run_record(inputs, **extra)
    try:
        text = json.dumps(info, indent=2, sort_keys=False, default=json_default, allow_nan=False) + "\n"
    except ValueError as exc:
        raise GranpercError(f"run.json: a recorded value is not finite ({exc})") from None
    return atomic_write_text(os.path.join(outdir, "run.json"), text)


# ----------------------------------------------------------------------------- the machine
def cpu_model(default="unknown") -> str:
    """The CPU's model name (first ``model name`` line of /proc/cpuinfo), or ``default``."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return default


def git_commit(default="?", repo=None) -> str:
    """Short hash of the HEAD of the git checkout ``repo`` (default :data:`SOURCE_TREE`) by
    ``git rev-parse --short HEAD`` (empty output if git fails), or ``default`` when git cannot be run."""
    try:
        return subprocess.run(["git", "-C", repo or SOURCE_TREE, "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True).stdout.strip()
    except OSError:
        return default


def load_average(digits=None) -> tuple:
    """The 1, 5 and 15 minute load averages (rounded to ``digits`` if given); NaNs where unknown."""
    try:
        la = os.getloadavg()
    except OSError:
        return (float("nan"),) * 3
    return tuple(round(x, digits) for x in la) if digits is not None else la


def machine_line() -> str:
    """One line: CPU model, logical CPUs, operating system and kernel."""
    return f"{cpu_model('unknown CPU')}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}"
