"""Result directories and files written atomically: a reader never sees a half-written result.

A command's results (CSV tables, figures, ``run.json``) are written into a
temporary sibling directory, ``.NAME.tmp-PID``, and moved into place as a
whole when they are complete (:class:`ResultDir`). An existing result
directory (one that holds a ``run.json``) is replaced as a whole, with a
one-line notice, so outputs of an earlier run with other options never stay
beside new ones; a directory that exists, is not empty and holds no
``run.json`` is not granperc's and is refused rather than deleted. A kill
at any moment leaves either the old result or the new one under NAME (plus
a temporary that the next run removes), never a mixture.

:func:`atomic_write_text` does the same for one file (temporary name, then
``os.replace``); :func:`write_json` / :func:`read_json` keep a JSON record
that way (:func:`json_ready`: numpy values and NaN made JSON's),
:func:`read_jsonl` / :func:`append_lines` a record of JSON lines, and
:func:`write_block` puts a generated block into a hand-written document
(:func:`replace_block`). :class:`DirectoryLock` keeps a second run of a
command from using the same output at the same time (``granperc rgg``, whose resume
store beside its output another run would discard).
"""

from __future__ import annotations

import glob
import json
import math
import os
import shutil
import sys

from .errors import GranpercError

__all__ = ["ResultDir", "DirectoryLock", "file_in_the_way", "check_no_file_in_the_way", "atomic_write",
           "atomic_write_by_name", "atomic_write_text", "write_json", "read_json", "json_ready", "read_jsonl",
           "append_lines", "replace_block", "write_block",
           "remove_stale_temporaries", "RESULT_MARKER", "TMP_INFIX"]

#: The file that marks a directory as a granperc result (written last).
RESULT_MARKER = "run.json"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale(parent: str, name: str) -> None:
    """Remove ``.NAME.tmp-PID`` / ``.NAME.old-PID`` siblings left by killed runs."""
    for pat in (f".{name}.tmp-*", f".{name}.old-*"):
        for d in glob.glob(os.path.join(glob.escape(parent), pat)):
            try:
                pid = int(d.rsplit("-", 1)[1])
            except ValueError:
                continue
            if pid == os.getpid() or not _pid_alive(pid):
                shutil.rmtree(d, ignore_errors=True)


def file_in_the_way(path) -> "str | None":
    """The first ancestor of ``path`` (as given: ``af`` for ``af/sub``) that exists and is not a directory, or None.

    Such a file makes ``path`` impossible to create; ``os.makedirs`` would
    only say "File exists".
    """
    p = os.path.normpath(os.fspath(path))
    parent = os.path.dirname(p)
    while parent and parent != p:
        if os.path.lexists(parent):
            return None if os.path.isdir(parent) else parent
        p, parent = parent, os.path.dirname(parent)
    return None


def check_no_file_in_the_way(path) -> None:
    """Raise GranpercError ``output PATH: F is a file, not a directory`` when :func:`file_in_the_way` finds F."""
    blocking = file_in_the_way(path)
    if blocking is not None:
        raise GranpercError(f"output {os.fspath(path)}: {blocking} is a file, not a directory")


class DirectoryLock:
    """An exclusive lock on an output for one run of a command: a second run is refused while the first holds it.

    The lock is an ``flock`` on the hidden sibling ``.NAME.lock`` of the
    output ``NAME`` (not inside it: :class:`ResultDir` replaces the
    directory as a whole), holding ``pid P on HOST`` of its holder. The
    kernel drops the lock when the holder ends in any way (a kill -9
    included), so a lock file left behind never blocks a later run; a
    release removes the file. As ``granperc campaign run`` locks its
    directory (``campaign.lock``).

    Parameters
    ----------
    path : str
        The output (a directory or a file) to lock.
    command : str
        The command named in the refusal (``granperc rgg``).
    lock_file : str, optional
        The lock file (default ``.NAME.lock`` beside ``path``).
    remove : bool
        Remove the lock file on release (default True).

    Raises
    ------
    GranpercError
        From :meth:`acquire`: another process holds the lock
        (``PATH: another 'granperc rgg' is using it (pid P on HOST)``), or
        the lock file cannot be created.

    Examples
    --------
    >>> with DirectoryLock("rgg40", "granperc rgg"):     # doctest: +SKIP
    ...     run_the_ensemble()
    """

    def __init__(self, path, command, lock_file=None, remove=True):
        self.path = os.path.normpath(os.fspath(path))
        self.command = command
        parent, name = os.path.split(os.path.abspath(self.path))
        self.lock_file = os.fspath(lock_file) if lock_file else os.path.join(parent, f".{name}.lock")
        self.remove = remove
        self._fh = None

    def acquire(self) -> "DirectoryLock":
        """Take the lock without waiting; return self (raises GranpercError when it is held)."""
        import fcntl
        import socket

        try:
            os.makedirs(os.path.dirname(self.lock_file) or ".", exist_ok=True)
        except OSError as exc:
            raise GranpercError(f"cannot create output directory {os.path.dirname(self.lock_file)}: "
                                f"{exc.strerror}") from None
        while True:
            try:
                fh = open(self.lock_file, "a+")
            except OSError as exc:
                raise GranpercError(f"{self.path}: cannot create its lock file {self.lock_file}: "
                                    f"{exc.strerror}") from None
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.seek(0)
                who = fh.read().strip()
                fh.close()
                raise GranpercError(f"{self.path}: another '{self.command}' is using it ({who or 'running'}); "
                                    "wait for it to end, or use another output") from None
            try:  # the file a releasing holder removed between our open and our lock: lock the new one
                same = os.fstat(fh.fileno()).st_ino == os.stat(self.lock_file).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            fh.close()
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        fh.flush()
        self._fh = fh
        return self

    def release(self) -> None:
        """Give the lock up (and remove its file, while still held, when ``remove``)."""
        if self._fh is None:
            return
        if self.remove:
            try:
                os.remove(self.lock_file)
            except OSError:
                pass
        self._fh.close()
        self._fh = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, exc_type, exc, tb):
        self.release()
        return False


class ResultDir:
    """Context manager: write into a temporary directory, move it to ``path`` on success.

    Parameters
    ----------
    path : str
        The result directory.
    prog : str, optional
        Command name for the one-line notice on stderr when an existing
        result is replaced (None: no notice).

    Attributes
    ----------
    path : str
        The final directory.
    tmp : str
        The directory to write into (inside the ``with`` block).
    replaced : bool
        True when an earlier result was replaced.

    Raises
    ------
    GranpercError
        On entry, if ``path`` or one of its parents exists and is not a directory, or ``path`` is a
        non-empty directory without ``run.json`` (not a granperc result), or
        its parent cannot be written.

    Examples
    --------
    >>> with ResultDir("results/L20") as rd:          # doctest: +SKIP
    ...     df.to_csv(os.path.join(rd.tmp, "rspan.csv"))
    """

    def __init__(self, path, prog=None):
        self.path = os.path.normpath(os.fspath(path))
        self.prog = prog
        self.replaced = False
        self.tmp = None

    def check(self) -> "ResultDir":
        """Refuse an output that is a file or a foreign non-empty directory (before any work)."""
        p = self.path
        check_no_file_in_the_way(p)
        if os.path.exists(p) and not os.path.isdir(p):
            raise GranpercError(f"output {p} exists and is not a directory")
        if os.path.isdir(p) and os.listdir(p) and not os.path.isfile(os.path.join(p, RESULT_MARKER)):
            raise GranpercError(f"output {p} is a non-empty directory that holds no granperc result "
                                f"(no {RESULT_MARKER}); choose a new or empty directory")
        return self

    def __enter__(self):
        self.check()
        parent, name = os.path.split(os.path.abspath(self.path))
        try:
            os.makedirs(parent, exist_ok=True)
        except OSError as exc:
            raise GranpercError(f"cannot create output directory {parent}: {exc.strerror}") from None
        _remove_stale(parent, name)
        self.tmp = os.path.join(parent, f".{name}.tmp-{os.getpid()}")
        shutil.rmtree(self.tmp, ignore_errors=True)
        try:
            os.makedirs(self.tmp)
        except OSError as exc:
            raise GranpercError(f"cannot write output directory {self.path}: {exc.strerror}") from None
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return False
        parent, name = os.path.split(os.path.abspath(self.path))
        final = os.path.join(parent, name)
        old = None
        if os.path.isdir(final):
            old = os.path.join(parent, f".{name}.old-{os.getpid()}")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(final, old)
            self.replaced = True
        os.replace(self.tmp, final)
        if old:
            shutil.rmtree(old, ignore_errors=True)
            if self.prog:
                sys.stderr.write(f"{self.prog}: note: replaced the earlier result in {self.path}\n")
        return False


#: Infix of the temporary file an atomic write uses before renaming it (``X.npz.tmp-PID``):
#: it does not end in the target's extension, so no glob of results matches a half-written file.
TMP_INFIX = ".tmp-"


def remove_stale_temporaries(path) -> int:
    """Remove temporaries of ``path`` (``path.tmp-PID``) whose writing process is gone; return the count.

    A write killed midway leaves such a file; :func:`atomic_write` calls
    this first, so a rerun cleans up after an interrupted one. A temporary
    whose process still runs on this machine is left alone.
    """
    removed = 0
    for tmp in glob.glob(glob.escape(os.fspath(path)) + TMP_INFIX + "*"):
        try:
            pid = int(tmp.rsplit(TMP_INFIX, 1)[1])
        except ValueError:
            continue
        if pid != os.getpid() and _pid_alive(pid):
            continue
        try:
            os.remove(tmp)
            removed += 1
        except OSError:
            pass
    return removed


def atomic_write_by_name(path, write) -> str:
    """Write a file through ``write(tmp_name)`` (a writer that opens the file by name), then flush and rename.

    The temporary is ``path.tmp-PID``; it is flushed to disk and renamed to
    ``path`` (with the permissions ``open`` would give it: some C writers use
    0640), and removed on failure. Returns ``path``. A reader sees the old
    file or the complete new one, never a part; a kill leaves only the
    temporary, which the next write removes. An OSError on the temporary
    (no such directory, no permission) is raised naming ``path``.
    """
    path = os.fspath(path)
    remove_stale_temporaries(path)
    tmp = f"{path}{TMP_INFIX}{os.getpid()}"
    try:
        try:
            write(tmp)
            if not os.path.isfile(tmp):
                raise GranpercError(f"{path}: the writer produced no file")
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except OSError as exc:
            if tmp not in (exc.filename, exc.filename2):
                raise
            # the temporary is this function's detail: the error names the file the caller asked for
            raise OSError(exc.errno, f"cannot write {path}: {exc.strerror}") from None
    except BaseException:
        try:
            os.remove(tmp)
        except OSError:
            pass
        raise
    return path


def atomic_write(path, write, mode="wb") -> str:
    """Write a file through ``write(fh)`` on an open temporary (:func:`atomic_write_by_name`); return ``path``."""
    def by_name(tmp):
        with open(tmp, mode) as fh:
            write(fh)

    return atomic_write_by_name(path, by_name)


def atomic_write_text(path, text: str) -> str:
    """Write ``text`` to ``path`` through :func:`atomic_write`; return ``path``."""
    return atomic_write(path, lambda fh: fh.write(text), mode="w")


# ----------------------------------------------------------------------------- records and documents
def write_json(path, obj, end="\n", indent=1, sort_keys=True, **dumps) -> str:
    """Write ``obj`` to ``path`` as JSON (``json.dumps`` with ``indent``, ``sort_keys`` and ``dumps``), then
    ``end``, atomically (:func:`atomic_write_text`); return ``path``."""
    return atomic_write_text(path, json.dumps(obj, indent=indent, sort_keys=sort_keys, **dumps) + end)


def json_ready(v):
    """``v`` as plain JSON values: dicts (keys as text), lists (from tuples and numpy arrays too), and
    numpy scalars as Python numbers, with every non-finite float as None (JSON has no NaN). O(size)."""
    if isinstance(v, dict):
        return {str(k): json_ready(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_ready(x) for x in v]
    if type(v).__module__ == "numpy" and hasattr(v, "tolist"):   # an array or a numpy scalar
        return json_ready(v.tolist())
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    return v


def read_jsonl(path):
    """The JSON lines of ``path``: ([(line number, value)], [numbers of the lines that are not JSON: a line
    cut by a kill during its write]); blank lines are skipped, a missing file gives ([], []). O(size)."""
    rows, bad = [], []
    if not os.path.exists(path):
        return rows, bad
    with open(path) as f:
        for k, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            try:
                rows.append((k, json.loads(line)))
            except json.JSONDecodeError:
                bad.append(k)
    return rows, bad


def append_lines(path, lines) -> None:
    """Append ``lines`` (texts without their newline) to ``path``, one per line (the file is created if
    missing). A last line left without its newline (a kill during a write) is ended first, so that it
    does not swallow the first new line."""
    torn_tail = False
    if os.path.exists(path) and os.path.getsize(path):
        with open(path, "rb") as f:
            f.seek(-1, os.SEEK_END)
            torn_tail = f.read(1) != b"\n"
    with open(path, "a") as f:
        if torn_tail:
            f.write("\n")
        for line in lines:
            f.write(line + "\n")


def read_json(path):
    """The JSON document at ``path``, or None when it is missing or not valid JSON (a record not written yet)."""
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def replace_block(text, block, begin, end=None) -> str:
    """``text`` with its generated block replaced by ``block``.

    With ``end``: the block runs from the line ``begin`` through the line ``end`` (both markers are part
    of ``block``) and is replaced where it stands. Without: ``begin`` is a section heading (``## ...``);
    the section, up to the next ``## `` heading, is taken out and ``block`` goes at the end of the text.
    A block not found is appended, after one blank line. The result ends with a newline.
    """
    if end is not None and begin in text and end in text:
        a, b = text.index(begin), text.index(end) + len(end)
        return text[:a] + block + text[b:]
    if end is None:
        k = text.find(begin)
        if k >= 0:
            nxt = text.find("\n## ", k + len(begin))
            rest = text[nxt + 1:] if nxt >= 0 else ""
            text = text[:k].rstrip("\n") + "\n\n" + rest
    return text.rstrip("\n") + "\n\n" + block + ("" if block.endswith("\n") else "\n")


def write_block(path, block, begin, end=None, new=None) -> bool:
    """Put ``block`` into the document ``path`` (:func:`replace_block`), atomically. A missing document is
    started with the text ``new``, or, if ``new`` is None, left alone (returns False). Returns True when
    written."""
    if os.path.exists(path):
        with open(path) as f:
            text = f.read()
    elif new is None:
        return False
    else:
        text = new
    atomic_write_text(path, replace_block(text, block, begin, end))
    return True
