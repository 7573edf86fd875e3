"""Input formats: one registry of readers that turn other programs' output into a :class:`~granperc.state.State`.

==============  ===========================================  ==========================================
name            files (in any order where the names tell)    reader
==============  ===========================================  ==========================================
``granperc``    one ``STATE.npz``                            :func:`granperc.state.load_state`
``lammps``      atom dump, contact dump (this order)         :func:`granperc.io.lammps.read_lammps`
``liggghts``    atom dump, pair/gran/local dump (order)      :func:`granperc.io.liggghts.read_liggghts`
``mercury``     ``NAME.data``, ``NAME.fstat``                :func:`granperc.io.mercury.read_mercury`
``yade-vtk``    ``*spheres*.vtu``, ``*intrs*.vtp``           :func:`granperc.io.yade_vtk.read_yade_vtk`
==============  ===========================================  ==========================================

:func:`read_state` is the one entry point (``granperc convert`` uses it;
``docs/formats.md``). The format is guessed from the file names when not
given (:func:`guess_format`, :func:`guess_format_why` with the reason): one
``.npz`` is a granperc state, ``.data`` + ``.fstat`` MercuryDPM, ``.vtu`` +
``.vtp`` YADE VTK, two files with ``liggghts`` in a name LIGGGHTS, two dumps
whose contact dump has only the unnamed ``c_ID[k]`` columns of one compute
LIGGGHTS (``compute pair/gran/local``), any other two files LAMMPS. Readers
are imported only when used.

Every foreign state then goes through
:func:`granperc.io._readers.to_granperc_units` (options :data:`UNIT_OPTIONS`
and ``boundary_width``): ``box``, the free side of a floor-only axis bounded
by the particles, lengths in d_p (``length_unit``), ``boundary_width`` in
those units, and the checks (a contacting particle far from all others, a
particle outside the box, wide or overlapping boundary bands).
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass
from typing import Sequence, Tuple, Union

from ..errors import StateError
from ..state import State

__all__ = ["FORMATS", "Format", "read_state", "guess_format", "guess_format_why", "order_paths", "UNIT_OPTIONS"]


@dataclass(frozen=True)
class Format:
    """One input format: its reader (``module:function``), its files and the options it takes."""

    name: str
    reader: str
    files: Tuple[str, ...]
    options: Tuple[str, ...]
    doc: str

    def function(self):
        mod, fn = self.reader.split(":")
        return getattr(importlib.import_module(mod, __package__), fn)


_COMMON = ("perc_axes", "gravity", "boundary_width", "meta")
#: Options :func:`read_state` applies itself to every foreign format (granperc.io._readers.to_granperc_units).
UNIT_OPTIONS = ("length_unit", "box", "isolated_gap", "band_share")

#: The registry: format name -> :class:`Format`.
FORMATS = {
    "granperc": Format("granperc", ".state:load_state", ("STATE.npz",), ("validate",),
                       "a granperc state file (docs/state-format.md)"),
    "lammps": Format("lammps", ".lammps:read_lammps", ("ATOMDUMP", "CONTACTDUMP"),
                     _COMMON + ("wall_types", "dim", "columns", "timestep", "drop_inactive", "wall_fixes"),
                     "LAMMPS atom dump + local dump of contacts (docs/lammps.md)"),
    "liggghts": Format("liggghts", ".liggghts:read_liggghts", ("ATOMDUMP", "PAIRDUMP"),
                       _COMMON + ("wall_types", "dim", "keywords", "history", "compute_id", "timestep",
                                  "attractive", "wall_forces", "wall_dump", "wall_keywords",
                                  "wall_meshes"),
                       "LIGGGHTS dump custom atoms + dump local of compute pair/gran/local"),
    "mercury": Format("mercury", ".mercury:read_mercury", ("NAME.data", "NAME.fstat"),
                      _COMMON + ("wall_types", "periodic", "time"),
                      "MercuryDPM .data (particles) + .fstat (contacts)"),
    "yade-vtk": Format("yade-vtk", ".yade_vtk:read_yade_vtk", ("SPHERES.vtu", "INTRS.vtp"),
                       _COMMON + ("wall_types", "wall_field", "dim", "box_lo", "box_hi"),
                       "YADE VTKRecorder spheres .vtu + intrs .vtp"),
}


def _ext(p):
    return os.path.splitext(os.fspath(p))[1].lower()


def guess_format(paths) -> str:
    """The format name :func:`read_state` uses for ``paths`` when none is given (rules: module docstring)."""
    return guess_format_why(paths)[0]


def _entries_columns(path):
    """The column names of the first ``ITEM: ENTRIES`` line of a LAMMPS local dump (None if none in its head)."""
    try:
        with open(path, "r", errors="replace") as fh:
            for _ in range(200):
                line = fh.readline()
                if not line:
                    break
                if line.startswith("ITEM: ENTRIES"):
                    return line.split()[2:]
    except OSError:
        return None
    return None


def guess_format_why(paths):
    """``(format, reason)``: the format :func:`guess_format` picks for ``paths`` and, in a few words, why."""
    paths = _as_list(paths)
    exts = sorted(_ext(p) for p in paths)
    if len(paths) == 1 and exts == [".npz"]:
        return "granperc", "one .npz file"
    if exts == [".data", ".fstat"]:
        return "mercury", "a .data and a .fstat file"
    if exts == [".vtp", ".vtu"]:
        return "yade-vtk", "a .vtu and a .vtp file"
    if len(paths) == 2 and any("liggghts" in os.path.basename(os.fspath(p)).lower() for p in paths):
        return "liggghts", "'liggghts' in a file name"
    if len(paths) == 2:
        cols = _entries_columns(os.fspath(paths[1]))
        if cols:
            import re

            low = [c.lower() for c in cols]
            computes = {m.group(1) for m in (re.match(r"^c_([^\[\]]+)\[(\d+)\]$", c) for c in low) if m}
            named = {"patom1", "patom2", "id1", "id2", "atom1", "atom2", "i", "j"} & set(low)
            if (len(computes) == 1 and not named and all(re.match(r"^c_[^\[\]]+\[\d+\]$", c) for c in low)
                    and len(low) >= 3):
                return "liggghts", (f"the contact dump {os.fspath(paths[1])} has only the unnamed columns "
                                    f"c_{next(iter(computes))}[1..{len(low)}] of one compute (a LIGGGHTS compute "
                                    "pair/gran/local; LAMMPS contact dumps name patom1 patom2)")
            if named:
                return "lammps", f"two files, the contact dump names {' '.join(sorted(named))}"
        return "lammps", "two files (the default: LAMMPS atom dump, then contact dump)"
    raise StateError(f"cannot tell the format of {len(paths)} file(s) ({', '.join(os.fspath(p) for p in paths)}): "
                     f"give it (--format {'|'.join(FORMATS)}); formats and their files: "
                     + "; ".join(f"{f.name}: {' '.join(f.files)}" for f in FORMATS.values()))


def order_paths(fmt: str, paths) -> list:
    """``paths`` in the order the reader of ``fmt`` takes them (mercury: .data first; yade-vtk: .vtu first)."""
    paths = _as_list(paths)
    f = _format(fmt)
    if len(paths) != len(f.files):
        raise StateError(f"format {fmt}: expected {len(f.files)} file(s) ({' '.join(f.files)}), got {len(paths)}")
    key = {"mercury": (".data", ".fstat"), "yade-vtk": (".vtu", ".vtp")}.get(fmt)
    if key:
        by_ext = {_ext(p): p for p in paths}
        if sorted(by_ext) != sorted(key):
            raise StateError(f"format {fmt}: expected one {key[0]} and one {key[1]} file, got "
                             f"{', '.join(os.fspath(p) for p in paths)}")
        return [by_ext[e] for e in key]
    return paths


def read_state(paths: Union[str, os.PathLike, Sequence[Union[str, os.PathLike]]], fmt: str = None,
               **options) -> State:
    """Read one configuration in any registered format into a validated :class:`State`.

    Parameters
    ----------
    paths : path or sequence of paths
        The file(s) of one configuration (:data:`FORMATS` lists each format's).
    fmt : str, optional
        A key of :data:`FORMATS`; default :func:`guess_format` (from the names).
    **options
        Passed to the format's reader; an option the reader does not take is
        an error, except that options given as None are dropped (so a CLI can
        pass all its options).

    Raises
    ------
    StateError
        Unknown format, wrong number or kind of files, an option the format
        does not take, and every error of the reader (one line naming the file).
    """
    paths = _as_list(paths)
    fmt = guess_format(paths) if fmt is None else fmt
    f = _format(fmt)
    paths = order_paths(fmt, paths)
    opts = {k: v for k, v in options.items() if v is not None}
    own = {k: opts.pop(k) for k in UNIT_OPTIONS if k in opts}
    if fmt == "granperc" and own:
        raise StateError(f"format granperc: option(s) {', '.join(sorted(own))} are for other programs' output")
    if fmt != "granperc" and "boundary_width" in opts:
        own["boundary_width"] = opts.pop("boundary_width")
    bad = sorted(set(opts) - set(f.options))
    if bad:
        raise StateError(f"format {fmt}: option(s) {', '.join(bad)} not taken (its options: "
                         f"{', '.join(f.options + (UNIT_OPTIONS if fmt != 'granperc' else ()))})")
    st = f.function()(*paths, **opts)
    if fmt == "granperc":
        return st
    from ._readers import to_granperc_units

    return to_granperc_units(st, ", ".join(os.fspath(p) for p in paths), **own)


def _format(fmt) -> Format:
    if fmt not in FORMATS:
        raise StateError(f"unknown format {fmt!r} (known: {', '.join(FORMATS)})")
    return FORMATS[fmt]


def _as_list(paths) -> list:
    if isinstance(paths, (str, os.PathLike)):
        return [paths]
    paths = list(paths)
    if not paths:
        raise StateError("no input file given")
    return paths
