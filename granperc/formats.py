"""Input formats: one registry of readers that turn other programs' output into a :class:`~granperc.state.State`.

==============  ===========================================  ==========================================
name            files (in any order where the names tell)    reader
==============  ===========================================  ==========================================
``granperc``    one ``STATE.npz``                            :func:`granperc.state.load_state`
``lammps``      atom dump, contact dump (this order)         :func:`granperc.lammps.read_lammps`
``liggghts``    atom dump, pair/gran/local dump (order)      :func:`granperc.liggghts.read_liggghts`
``mercury``     ``NAME.data``, ``NAME.fstat``                :func:`granperc.mercury.read_mercury`
``yade-vtk``    ``*spheres*.vtu``, ``*intrs*.vtp``           :func:`granperc.yade_vtk.read_yade_vtk`
==============  ===========================================  ==========================================

:func:`read_state` is the one entry point (``granperc convert`` uses it;
``docs/formats.md``). The format is guessed from the file names when not
given (:func:`guess_format`): one ``.npz`` is a granperc state, ``.data`` +
``.fstat`` MercuryDPM, ``.vtu`` + ``.vtp`` YADE VTK, two files with
``liggghts`` in a name LIGGGHTS, any other two files LAMMPS (as
``granperc convert`` has always read them). Readers are imported only when
used.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass
from typing import Sequence, Tuple, Union

from .errors import StateError
from .state import State

__all__ = ["FORMATS", "Format", "read_state", "guess_format", "order_paths"]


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

#: The registry: format name -> :class:`Format`.
FORMATS = {
    "granperc": Format("granperc", ".state:load_state", ("STATE.npz",), ("validate",),
                       "a granperc state file (docs/state-format.md)"),
    "lammps": Format("lammps", ".lammps:read_lammps", ("ATOMDUMP", "CONTACTDUMP"),
                     _COMMON + ("wall_types", "dim", "columns", "timestep", "drop_inactive"),
                     "LAMMPS atom dump + local dump of contacts (docs/lammps.md)"),
    "liggghts": Format("liggghts", ".liggghts:read_liggghts", ("ATOMDUMP", "PAIRDUMP"),
                       _COMMON + ("wall_types", "dim", "keywords", "history", "compute_id", "timestep",
                                  "attractive"),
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
    paths = _as_list(paths)
    exts = sorted(_ext(p) for p in paths)
    if len(paths) == 1 and exts == [".npz"]:
        return "granperc"
    if exts == [".data", ".fstat"]:
        return "mercury"
    if exts == [".vtp", ".vtu"]:
        return "yade-vtk"
    if len(paths) == 2 and any("liggghts" in os.path.basename(os.fspath(p)).lower() for p in paths):
        return "liggghts"
    if len(paths) == 2:
        return "lammps"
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
    bad = sorted(set(opts) - set(f.options))
    if bad:
        raise StateError(f"format {fmt}: option(s) {', '.join(bad)} not taken (its options: {', '.join(f.options)})")
    return f.function()(*paths, **opts)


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
