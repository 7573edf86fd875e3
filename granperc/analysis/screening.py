"""Where an ensemble's states come from: resolving each source, skipping bad and partial files, screening a list.

A source is a :class:`~granperc.state.State`, a path to a state file, or a
zero-argument callable returning a State (read lazily, in the worker that
analyses it). :func:`load_checked` resolves one source to a usable state or
the reason to skip it: a file that cannot be read as a state (damaged, not
a state, invalid: the reason names the problem) and, unless
``allow_partial``, a partial state (metadata ``partial``: a check run stopped
at ``maxSteps``, not a result); with ``strict`` it raises the
:class:`~granperc.errors.StateError` instead. :func:`screen_states` checks a
list of files cheaply before an analysis (unreadable, partial, the same
file twice, the system size of each), and :func:`screen_files` is the
screening of the ``granperc`` commands: missing files and directories
refused, the screen's warnings reported, mixed system sizes refused.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import GranpercError, StateError
from ..state import State, coerce_state, peek_state

__all__ = ["PARTIAL_NOTE", "load_checked", "Screen", "screen_states", "check_files", "screen_files",
           "source_name", "meta_size", "group_files", "read_configuration", "load_states"]

#: Why a partial state is skipped (the note of its row in the r_span table).
PARTIAL_NOTE = ("partial state (meta partial: a check run stopped at maxSteps, not a result; "
                "--allow-partial analyses it)")


def _resolve(source):
    """A State from a State, a path, or a zero-argument callable returning a State."""
    if isinstance(source, State) or isinstance(source, (str, os.PathLike)):
        return coerce_state(source)
    if callable(source):
        st = source()
        if not isinstance(st, State):
            raise GranpercError(f"ensemble: a state factory returned {type(st).__name__}, not a State")
        return st
    raise GranpercError(f"ensemble: cannot analyse a {type(source).__name__} "
                        "(give States, paths to .npz state files, or callables returning States)")


def _strip_path(msg, source):
    """A StateError message without its leading ``path: `` (the name is shown beside it)."""
    if isinstance(source, (str, os.PathLike)):
        prefix = os.fspath(source) + ": "
        if msg.startswith(prefix):
            return msg[len(prefix):]
    return msg


def load_checked(source, strict=True, allow_partial=False, partial_note=PARTIAL_NOTE):
    """Resolve one source to a usable state: ``(State, "")`` or ``(None, why)``.

    Parameters
    ----------
    source : State, path or callable
        What :class:`~granperc.analysis.ensemble_analysis.EnsembleAnalysis` accepts.
    strict : bool
        Raise the :class:`~granperc.errors.StateError` of an unreadable or
        invalid file (default) instead of returning it as the reason to skip it.
    allow_partial : bool
        Use partial states (metadata ``partial``) instead of skipping them.
    partial_note : str
        Why a partial state is skipped (default :data:`PARTIAL_NOTE`).
    """
    try:
        st = _resolve(source)
    except StateError as exc:
        if strict:
            raise
        return None, _strip_path(str(exc), source)
    if not allow_partial and isinstance(st.meta, dict) and st.meta.get("partial"):
        if strict:
            raise StateError(f"{source_name(source, 0)}: {partial_note}")
        return None, partial_note
    return st, ""


class Screen:
    """What :func:`screen_states` found in a list of state files.

    Attributes
    ----------
    usable : list of str
        Files that read as complete states (in input order).
    skipped : list of (str, str)
        (file, reason): unreadable or invalid files, and partial states.
    duplicates : list of list of str
        Groups of inputs with identical content (the same file named twice,
        or a copy of it).
    sizes : dict
        file -> (L, source): the system size recorded in the metadata
        ("meta", see :func:`meta_size`) or the box size along the first
        percolation axis ("box").
    """

    def __init__(self):
        self.usable, self.skipped, self.duplicates, self.sizes = [], [], [], {}

    def recorded_sizes(self):
        """Distinct recorded (metadata) system sizes of the usable states, sorted."""
        return sorted({L for L, src in self.sizes.values() if src == "meta"})

    def box_size_spread(self):
        """(min, max) of the box-size estimates of L of the usable states without a recorded L, or None."""
        vals = [L for L, src in self.sizes.values() if src == "box"]
        return (min(vals), max(vals)) if vals else None

    def size_check(self, L_given=None):
        """Whether the states make one system size: (error or None, list of warnings).

        States whose metadata records different sizes are an error unless
        ``L_given`` names the one size to record; box-size estimates that
        differ by more than 10 % are a warning. Duplicates are a warning.
        """
        warnings = [f"the same state is given {len(g)} times (identical files: "
                    f"{', '.join(g[:3])}{', ...' if len(g) > 3 else ''}); each copy counts as a configuration"
                    for g in self.duplicates]
        if L_given is not None:
            return None, warnings
        rec = self.recorded_sizes()
        if len(rec) > 1:
            return (f"the states are of {len(rec)} different system sizes (metadata L = "
                    f"{', '.join(f'{v:g}' for v in rec[:6])}{', ...' if len(rec) > 6 else ''}): analyse each "
                    "size on its own, or give --L to record one size for all"), warnings
        spread = self.box_size_spread()
        if spread and spread[1] > 1.1 * spread[0]:
            warnings.append(f"the box sizes along the percolation axis differ from {spread[0]:.4g} to "
                            f"{spread[1]:.4g} (states without a recorded L): is this one system size? "
                            "(--L records one)")
        return None, warnings


def screen_states(paths, strict=False, allow_partial=False) -> Screen:
    """Check state files before an ensemble analysis, reading only their small fields.

    O(n) cheap reads (:func:`granperc.state.peek_state`: metadata and box)
    plus one SHA-1 of each file's bytes (for duplicates).

    Raises
    ------
    StateError
        With ``strict``, at the first unreadable file or partial state.
    """
    from ..provenance import sha1_file

    out = Screen()
    by_hash = {}
    for p in paths:
        p = os.fspath(p)
        try:
            info = peek_state(p)
        except StateError as exc:
            if strict:
                raise
            out.skipped.append((p, _strip_path(str(exc), p)))
            continue
        if info["meta"].get("partial") and not allow_partial:
            if strict:
                raise StateError(f"{p}: {PARTIAL_NOTE}")
            out.skipped.append((p, PARTIAL_NOTE))
            continue
        by_hash.setdefault(sha1_file(p), []).append(p)
        out.usable.append(p)
        L = meta_size(info["meta"])
        if L is not None:
            out.sizes[p] = (L, "meta")
        elif info["perc_axes"]:
            out.sizes[p] = (float(info["box_size"][info["perc_axes"][0]]), "box")
    out.duplicates = [g for g in by_hash.values() if len(g) > 1]
    return out

def load_states(paths, strict=False, allow_partial=False, warn=None, partial_note=PARTIAL_NOTE) -> list:
    """(path, State) of each usable file of ``paths``, in order (:func:`load_checked` of each).

    A directory is refused (GranpercError); an unreadable or partial file
    is skipped with a ``skipped PATH: why`` line to ``warn`` (with
    ``strict``: its StateError raised).
    """
    usable = []
    for p in paths:
        if os.path.isdir(p):
            raise GranpercError(f"{p}: is a directory, expected a state file")
        st, why = load_checked(p, strict, allow_partial, partial_note=partial_note)
        if st is not None:
            usable.append((p, st))
        elif warn is not None:
            warn(f"skipped {p}: {why}")
    return usable


def check_files(paths, what="state file"):
    """Refuse a missing path or a directory among ``paths`` (GranpercError naming it and ``what`` was expected)."""
    for p in paths:
        if not os.path.exists(p):
            raise GranpercError(f"{p}: no such {what} (no such file or directory)")
        if os.path.isdir(p):
            raise GranpercError(f"{p}: is a directory, expected a {what}")


def screen_files(paths, strict=False, allow_partial=False, L_given=None, warn=None) -> Screen:
    """The screening of the ``granperc`` commands: :func:`check_files`, :func:`screen_states`, then the size check.

    The warnings of :meth:`Screen.size_check` (duplicates, box sizes that
    differ) go to ``warn`` (one line each) before a mixed-size error is
    raised. ``L_given``: the system size the command records (``--L``),
    None when the states' own sizes are recorded.

    Raises
    ------
    GranpercError
        A missing file or a directory; states of different recorded sizes
        without ``L_given``; with ``strict``, an unreadable or partial state.
    """
    check_files(paths)
    scr = screen_states(paths, strict=strict, allow_partial=allow_partial)
    error, warnings = scr.size_check(L_given)
    for w in warnings:
        if warn is not None:
            warn(w)
    if error:
        raise GranpercError(error)
    return scr


def group_files(paths, fmt):
    """Another program's output files grouped per configuration (each group in the order of
    ``granperc.io.formats.FORMATS[fmt].files``).

    Raises GranpercError for a missing file or directory, or a number of
    files that is not a multiple of the files per configuration.
    """
    from ..io.formats import FORMATS

    check_files(paths, what=f"{fmt} file")
    k = len(FORMATS[fmt].files)
    if len(paths) % k:
        raise GranpercError(f"--format {fmt} takes {k} files per configuration "
                            f"({' '.join(FORMATS[fmt].files)}); got {len(paths)} files")
    return [list(paths[i:i + k]) for i in range(0, len(paths), k)]


def read_configuration(paths, fmt, prog, **opts):
    """granperc.io.formats.read_state, its :class:`~granperc.io._readers.ReaderWarning` lines printed on stderr
    as ``PROG: warning: ...`` (a source of an ensemble that reads another program's output in its worker)."""
    import sys
    import warnings

    from ..io._readers import ReaderWarning
    from ..io.formats import read_state

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ReaderWarning)
        st = read_state(paths, fmt, **opts)
    for w in caught:
        if issubclass(w.category, ReaderWarning):
            sys.stderr.write(f"{prog}: warning: {w.message}\n")
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return st


def meta_size(meta):
    """System size recorded by the producer: meta "L", else meta["params"]["L"] (YADE scenes), else None."""
    if not isinstance(meta, dict):
        return None
    for v in (meta.get("L"), (meta.get("params") or {}).get("L") if isinstance(meta.get("params"), dict) else None):
        try:
            if v is not None and np.isfinite(float(v)):
                return float(v)
        except (TypeError, ValueError):
            pass
    return None


def source_name(source, i) -> str:
    """The name of source ``i``: its path, a State's meta ``name``, else ``state<i>``."""
    if isinstance(source, (str, os.PathLike)):
        return os.fspath(source)
    if isinstance(source, State):
        nm = source.meta.get("name") if isinstance(source.meta, dict) else None
        return str(nm) if nm else f"state{i}"
    return f"state{i}"
