"""Argument types and option parsers of the ``granperc`` command line, shared by its subcommands.

The argument types (granperc.cli, granperc.campaign.command, granperc.render)
return the parsed value or raise :class:`argparse.ArgumentTypeError` with a
one-line reason (argparse turns it into ``error: argument --X: ...``). The
option parsers turn the options of the commands that read other programs'
output (``analyze --format``, ``convert``) into the keyword arguments of
:func:`granperc.io.formats.read_state`, raising a one-line
:class:`~granperc.errors.GranpercError` that names the option.
"""

from __future__ import annotations

import argparse
import math

from .errors import GranpercError

__all__ = ["seed_fraction", "int_at_least", "positive_int", "int_or_all", "int_at_least_0", "positive_float",
           "nonneg_float", "linearity", "name_list", "wall_types", "wall_forces", "contact_columns", "unit_options",
           "reader_options", "gravity_vector", "convert_options"]


def seed_fraction(text):
    if text == "all":
        return "all"
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number in (0, 1] or 'all', got {text!r}") from None
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"must lie in (0, 1] (or be 'all'), got {text!r}")
    return v


def int_at_least(text, low, expected):
    """int(text) if it is >= low, else ArgumentTypeError "must be <expected>, got 'text'"."""
    try:
        v = int(text)
    except ValueError:
        v = None
    if v is None or v < low:
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text!r}")
    return v


def positive_int(text):
    return int_at_least(text, 1, "a positive integer")


def int_or_all(text):
    if text == "all":
        return "all"
    return int_at_least(text, 0, "an integer >= 0 or 'all'")


def int_at_least_0(text):
    return int_at_least(text, 0, "an integer >= 0")


def positive_float(text):
    """float(text) if it is finite and > 0, else ArgumentTypeError."""
    try:
        v = float(text)
    except ValueError:
        v = None
    if v is None or not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


def nonneg_float(text):
    """float(text) if it is finite and >= 0, else ArgumentTypeError."""
    try:
        v = float(text)
    except ValueError:
        v = None
    if v is None or not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return v


def linearity(text):
    """float(text) if it is a number in [0, 1] (a linearity r), else ArgumentTypeError."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        v = None
    if v is None or not (math.isfinite(v) and 0.0 <= v <= 1.0):
        raise argparse.ArgumentTypeError(f"must be a number in [0, 1], got {text!r}")
    return v


def name_list(choices):
    """An argument type: a comma-separated list of names among ``choices``, or 'all' (every one), as a list."""
    choices = list(choices)

    def names(text):
        out = list(choices) if text == "all" else [t.strip() for t in text.split(",") if t.strip()]
        if not out or any(t not in choices for t in out):
            raise argparse.ArgumentTypeError(f"expected {', '.join(choices)}, a comma-separated list of them or "
                                             f"'all', got {text!r}")
        return out

    return names


# ------------------------------------------------------- other programs' output
def wall_types(items, option="--wall-type"):
    """``--wall-type T=SPEC ...`` as ``{int T: SPEC}``.

    Raises
    ------
    GranpercError
        An item without ``=``, a T that is not an integer, or a T given twice
        with different specs (the last would silently replace the first, and
        a wall would be lost); the same item repeated is taken once.
    """
    out, given = {}, {}
    for item in items or []:
        if "=" not in item:
            raise GranpercError(f"{option} {item!r}: expected TYPE=SPEC, e.g. 2=y- or 3=top:y+")
        t, spec = item.split("=", 1)
        try:
            key = int(t)
        except ValueError:
            raise GranpercError(f"{option} {item!r}: {t!r} is not an integer") from None
        if key in out and out[key].strip() != spec.strip():
            raise GranpercError(f"{option}: type {key} given twice, as {given[key]} and as {item}; "
                                "give each type once (several types may form one wall)")
        out[key], given[key] = spec, item
    return out


def wall_forces(items, option="--wall-force"):
    """``--wall-force ID=SPEC ...`` (or ``--wall-fix``) as ``{ID: SPEC}``, or None (an ID given twice with different
    specs is refused)."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise GranpercError(f"{option} {item!r}: expected FIXID=SPEC, e.g. floor=z- or floor=bottom:z-")
        k, spec = item.split("=", 1)
        if k in out and out[k] != spec:
            raise GranpercError(f"{option}: fix {k} given twice, as {out[k]} and as {spec}")
        out[k] = spec
    return out or None


def contact_columns(text):
    """``--contact-columns ROLE=COL,...`` as ``{ROLE: COL}``, or None."""
    if not text:
        return None
    out = {}
    for part in text.split(","):
        if "=" not in part:
            raise GranpercError(f"--contact-columns {text!r}: expected ROLE=COLUMN pairs, e.g. "
                                "id1=c_pl[1],id2=c_pl[2],fn=c_pf[1]")
        k, v = part.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def unit_options(args):
    """--length-unit, --box, --boundary-width: read_state's own options for every foreign format (checked here)."""
    from .io._readers import parse_box, parse_length_unit

    for option, check, value in (("--length-unit", parse_length_unit, args.length_unit),
                                 ("--box", parse_box, args.box)):
        try:
            check(value)
        except GranpercError as exc:
            raise GranpercError(f"{option}: {exc}") from None
    return dict(length_unit=args.length_unit, box=args.box, boundary_width=args.boundary_width)


def reader_options(args, n_configurations):
    """The read_state options of ``analyze --format F`` and the wall dump of each configuration (or None).

    Returns (options, wall_dumps). Raises GranpercError for a malformed
    option or one that is not for ``args.format``.
    """
    opts = dict(wall_types=wall_types(args.wall_type) or None, perc_axes=args.perc_axes, **unit_options(args))
    wall_dumps = [None] * n_configurations
    if args.format == "liggghts":
        opts["wall_forces"] = wall_forces(args.wall_force)
        opts["wall_meshes"] = wall_types(args.wall_mesh, "--wall-mesh") or None
        if args.wall_dump:
            if len(args.wall_dump) != n_configurations:
                raise GranpercError(f"--wall-dump: give one per configuration ({n_configurations}), "
                                    f"got {len(args.wall_dump)}")
            from .analysis.screening import check_files

            check_files(args.wall_dump, what="wall/gran/local dump")
            wall_dumps = list(args.wall_dump)
    elif args.wall_force or args.wall_dump or args.wall_mesh:
        raise GranpercError("--wall-force, --wall-dump and --wall-mesh are for --format liggghts")
    if args.format == "lammps":
        opts["wall_fixes"] = wall_forces(args.wall_fix, "--wall-fix")
    elif args.wall_fix:
        raise GranpercError("--wall-fix is for --format lammps (fix wall/gran ... contacts)")
    return opts, wall_dumps


def gravity_vector(text):
    """``--gravity GX,GY,GZ`` as a tuple of three floats (GranpercError naming the option otherwise)."""
    try:
        g = tuple(float(v) for v in text.split(","))
    except ValueError:
        g = ()
    if len(g) != 3:
        raise GranpercError(f"--gravity {text!r}: expected three numbers gx,gy,gz")
    return g


def convert_options(args, gravity=None):
    """The read_state options of ``granperc convert`` (its ``--gravity`` already read: ``gravity``)."""
    words = (lambda text: text.replace(",", " ").split() if text else None)
    return dict(wall_types=wall_types(args.wall_type) or None, perc_axes=args.perc_axes, dim=args.dim,
                columns=contact_columns(args.contact_columns), timestep=args.timestep, gravity=gravity,
                keywords=words(args.keywords), history=args.history, attractive=args.attractive,
                periodic=args.periodic, time=args.time, wall_field=args.wall_field,
                wall_forces=wall_forces(args.wall_force), wall_fixes=wall_forces(args.wall_fix, "--wall-fix"),
                wall_dump=args.wall_dump, wall_meshes=wall_types(args.wall_mesh, "--wall-mesh") or None,
                wall_keywords=words(args.wall_keywords), **unit_options(args))


# the names granperc.cli used
_seed_fraction, _positive_int, _int_or_all = seed_fraction, positive_int, int_or_all
