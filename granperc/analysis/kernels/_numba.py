"""The numba set-up of the compiled kernels: whether their on-disk cache is possible (:data:`CACHE`).

Every kernel module of :mod:`granperc.analysis.kernels` compiles with
``@njit(cache=CACHE)``. Where no cache directory is writable the kernels
compile uncached in every process, with one warning (this module is
imported once).
"""

from __future__ import annotations

import os
import sys


def _writable_dir(path):
    """True when ``path`` is (or can be made) a directory this process may write."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def cache_possible() -> bool:
    """Whether numba can cache the compiled kernels for this process.

    numba writes its cache next to the kernel modules (this directory's
    ``__pycache__``), else under ``NUMBA_CACHE_DIR``, else in the user's
    cache directory (``~/.cache/numba``); a non-root user of a system-wide install with an
    unwritable HOME has none of them, and ``@njit(cache=CACHE)`` would then
    fail at import. O(1).
    """
    here = os.path.dirname(os.path.abspath(__file__))
    if _writable_dir(os.path.join(here, "__pycache__")):
        return True
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return _writable_dir(env)
    try:
        from numba.misc.appdirs import AppDirs

        user_cache = AppDirs(appname="numba", appauthor=False).user_cache_dir
    except Exception:  # pragma: no cover - numba's layout changed
        user_cache = os.path.join(os.path.expanduser("~"), ".cache", "numba")
    return _writable_dir(user_cache)


#: Cache the compiled kernels on disk (False, with one warning, where no cache
#: directory is writable: the kernels are then compiled in every process).
CACHE = cache_possible()
if not CACHE:
    sys.stderr.write("granperc: warning: no writable numba cache directory (the package directory, "
                     "NUMBA_CACHE_DIR and ~/.cache/numba are not writable): compiling the kernels without a "
                     "cache, about 10-20 s per process; set NUMBA_CACHE_DIR to a writable directory to keep them\n")
