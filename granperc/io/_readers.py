"""Pieces shared by the readers of other programs' output (lammps, liggghts, mercury, yade_vtk).

One implementation of each: wall specs and the wall list built from them,
percolation axes (given, or from the walls), the final
:meth:`State.from_arrays` call whose errors name the file the bad field came
from, integer-column checks and the input-file check. The readers import
from here; this module imports only :mod:`granperc.errors` and
:mod:`granperc.state`.
"""

from __future__ import annotations

import dataclasses
import os
import re

import numpy as np

from ..errors import StateError
from ..state import AXIS_NAMES, State, Wall

__all__ = ["parse_wall_spec", "parse_axes", "wall_text", "add_wall", "walls_from_types", "percolation_axes",
           "state_from_arrays", "as_ids", "require_file", "CONTACT_FIELDS", "parse_box", "parse_length_unit",
           "to_granperc_units", "ReaderWarning", "ISOLATED_GAP", "BAND_SHARE"]

_WALL_RE = re.compile(r"^(?:(?P<name>[^:=\s]+):)?(?P<axis>[xyzXYZ])(?P<side>[+-])$")

#: Fields of :meth:`State.from_arrays` that come from the contact file (the rest from the particle file).
CONTACT_FIELDS = ("contacts", "fn", "ft", "cpoint", "dfn", "coincident")


# ------------------------------------------------------------------ walls
def parse_wall_spec(spec) -> Wall:
    """Turn ``"y-"``, ``"bottom:y-"``, a Wall or ``(name, axis, side)`` into a :class:`Wall`.

    Raises
    ------
    StateError
        If the spec is not one of these forms.
    """
    if isinstance(spec, Wall):
        return spec
    if isinstance(spec, (tuple, list)) and len(spec) == 3:
        name, axis, side = spec
        return Wall(str(name), int(axis), int(side))
    if isinstance(spec, str):
        m = _WALL_RE.match(spec.strip())
        if m:
            axis = AXIS_NAMES.index(m.group("axis").lower())
            side = -1 if m.group("side") == "-" else 1
            tag = f"{AXIS_NAMES[axis]}{m.group('side')}"
            return Wall(m.group("name") or tag, axis, side)
    raise StateError(
        f"wall spec {spec!r}: expected AXIS SIDE like 'y-' or 'x+', optionally named as 'NAME:y-'"
    )


def wall_text(w: Wall) -> str:
    """``"name:y-"``: the spec :func:`parse_wall_spec` reads back as ``w``."""
    return f"{w.name}:{AXIS_NAMES[w.axis]}{'-' if w.side < 0 else '+'}"


def add_wall(walls: list, w: Wall) -> int:
    """Index of wall ``w`` in ``walls``, appending it if its name is new (several labels may form one wall).

    Raises
    ------
    StateError
        A wall of that name is already there with another axis or side.
    """
    for k, other in enumerate(walls):
        if other.name == w.name:
            if (other.axis, other.side) != (w.axis, w.side):
                raise StateError(f"wall_types: wall {w.name!r} given with two different axis/side")
            return k
    walls.append(w)
    return len(walls) - 1


def walls_from_types(path, wall_types, types):
    """Walls from ``{atom type: spec}`` over integer atom ``types`` (LAMMPS, LIGGGHTS).

    Returns
    -------
    walls : list of Wall
    wall : (N,) int64
        Wall index of each atom, -1 for grains.
    type_to_wall : dict {int type: wall index}

    Raises
    ------
    StateError
        A type that is not an integer, a bad spec, a wall given with two
        axis/sides, or a type no atom has (naming ``path``).
    """
    walls, type_to_wall = [], {}
    wall = np.full(len(types), -1, dtype=np.int64)
    for t, spec in (wall_types or {}).items():
        try:
            t = int(t)
        except (TypeError, ValueError):
            raise StateError(f"wall_types: atom type {t!r} is not an integer") from None
        type_to_wall[t] = add_wall(walls, parse_wall_spec(spec))
    present = set(np.unique(types).astype(int).tolist())
    for t, k in type_to_wall.items():
        if t not in present:
            raise StateError(f"{path}: wall_types names atom type {t}, but no atom has that type "
                             f"(types present: {', '.join(str(v) for v in sorted(present))})")
        wall[types == t] = k
    return walls, wall, type_to_wall


# ------------------------------------------------------------------ axes
def parse_axes(axes) -> tuple:
    """Turn ``"y"``, ``"xy"``, ``"x,y"``, ``1`` or ``(0, 1)`` into a tuple of axis indices."""
    if isinstance(axes, (int, np.integer)):
        return (int(axes),)
    if isinstance(axes, str):
        letters = axes.replace(",", "").replace(" ", "").lower()
        if not letters or any(c not in AXIS_NAMES for c in letters):
            raise StateError(f"percolation axes {axes!r}: expected letters from 'xyz', e.g. 'y' or 'xy'")
        return tuple(AXIS_NAMES.index(c) for c in letters)
    try:
        return tuple(int(a) for a in axes)
    except (TypeError, ValueError):
        raise StateError(f"percolation axes {axes!r}: expected axis letters or integers") from None


def percolation_axes(perc_axes, walls, dim, hint="e.g. perc_axes='y', CLI --perc-axes y") -> tuple:
    """``perc_axes`` parsed, or by default every axis below ``dim`` with walls on both sides.

    ``hint`` is the example the error gives when no axis has walls on both sides.
    """
    if perc_axes is not None:
        return parse_axes(perc_axes)
    perc = tuple(ax for ax in range(dim)
                 if any(w.axis == ax and w.side < 0 for w in walls)
                 and any(w.axis == ax and w.side > 0 for w in walls))
    if not perc:
        raise StateError(f"perc_axes: no axis has walls on both sides; say which axes count for "
                         f"percolation ({hint})")
    return perc


# ------------------------------------------------------------------ state
def state_from_arrays(particle_path, contact_path, *args, **kwargs) -> State:
    """:meth:`State.from_arrays` whose StateError names the file the offending field came from.

    A field of :data:`CONTACT_FIELDS` names ``contact_path``, any other
    ``particle_path`` (give the same path twice to name one file always).
    """
    try:
        return State.from_arrays(*args, **kwargs)
    except StateError as exc:
        msg = str(exc)
        field_name = msg.split(":", 1)[0].split()[0] if msg.strip() else ""
        where = contact_path if field_name in CONTACT_FIELDS else particle_path
        raise StateError(f"{where}: {msg}") from None


# ------------------------------------------------------------------ columns and files
#: The largest magnitude an integer column read as float64 may hold: every integer up to 2^53 is exact there.
MAX_EXACT_INT = 2.0 ** 53


def as_ids(values, path, what):
    """``values`` as int64, or a StateError naming the first value that is not a finite integer of at most 2^53.

    A value beyond 2^53 (an id of 1e30) is no exact integer in float64 and
    would wrap around when cast; it is named as read, not as its cast.
    """
    values = np.asarray(values, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(values) | (values != np.round(values)) | (np.abs(values) > MAX_EXACT_INT)
    if np.any(bad):
        v = float(values.reshape(-1)[np.flatnonzero(bad.reshape(-1))[0]])
        beyond = " (beyond 2^53, the largest exact integer)" if np.isfinite(v) and v == round(v) else ""
        raise StateError(f"{path}: column {what} must hold integers, got {v!r}{beyond}")
    return values.astype(np.int64)


def require_file(path, directory: str = None) -> str:
    """``os.fspath(path)``, or a StateError when it does not exist (or, with ``directory``, is a directory).

    ``directory`` is the message for a directory (``"is a directory"``); None
    lets a directory through (its reader's ``open`` then fails).
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise StateError(f"{path}: no such file")
    if directory is not None and os.path.isdir(path):
        raise StateError(f"{path}: {directory}")
    return path


# ------------------------------------------------------------------ units, box, sanity (granperc.io.formats.read_state)
class ReaderWarning(UserWarning):
    """Something in another program's output the state keeps but the user should know (one line, names it)."""


#: A particle whose surface is more than this many mean diameters from every other particle's is isolated.
ISOLATED_GAP = 3.0
#: Largest share of the grains a wall-less boundary band may hold without a warning.
BAND_SHARE = 0.25


def parse_length_unit(value):
    """``"dp"`` (default: the mean grain diameter), ``"input"`` (keep the input's lengths) or a number > 0.

    A number L is the length, in the input's unit, that becomes 1 (``0.01``: a
    state length unit of 1 cm for an SI input).
    """
    if value is None or (isinstance(value, str) and value.strip().lower() in ("dp", "d_p")):
        return "dp"
    if isinstance(value, str) and value.strip().lower() in ("input", "none"):
        return "input"
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise StateError(f"length_unit {value!r}: expected 'dp' (mean grain diameter), 'input' or a length > 0")
    if not np.isfinite(v) or v <= 0:
        raise StateError(f"length_unit {value!r}: must be a finite length > 0")
    return v


def parse_box(value):
    """A box ``"xlo,xhi,ylo,yhi,zlo,zhi"`` (input length units; ``-`` keeps a bound) as two (3,) arrays with NaN kept."""
    if value is None:
        return None
    if isinstance(value, str):
        parts = [p.strip() for p in value.split(",")]
    else:
        parts = list(value)
    if len(parts) != 6:
        raise StateError(f"box {value!r}: expected six values xlo,xhi,ylo,yhi,zlo,zhi ('-' keeps a bound)")
    vals = []
    for p in parts:
        if p is None or (isinstance(p, str) and p in ("-", "", "auto")):
            vals.append(np.nan)
            continue
        try:
            v = float(p)
        except (TypeError, ValueError):
            raise StateError(f"box {value!r}: {p!r} is not a number ('-' keeps a bound)") from None
        if not np.isfinite(v):
            raise StateError(f"box {value!r}: {p!r} is not finite")
        vals.append(v)
    lo, hi = np.array(vals[0::2]), np.array(vals[1::2])
    both = np.isfinite(lo) & np.isfinite(hi)
    if np.any(lo[both] >= hi[both]):
        a = int(np.flatnonzero(both & (lo >= hi))[0])
        raise StateError(f"box {value!r}: {AXIS_NAMES[a]}lo must be below {AXIS_NAMES[a]}hi")
    return lo, hi


def unread_fix_columns(path, columns, used, prefix, min_width, hint):
    """Warn (ReaderWarning) about per-atom fix columns ``f_PREFIXID[1..k]`` (k >= ``min_width``) not among ``used``.

    Wall forces or wall contacts a dump holds but the user did not name would otherwise be dropped silently.
    """
    groups = {}
    for c in columns:
        m = re.match(r"^f_(" + re.escape(prefix) + r"[^\[\]]+)\[(\d+)\]$", c)
        if m:
            groups.setdefault(m.group(1), set()).add(int(m.group(2)))
    used = {str(u).lower() for u in (used or ())}
    left = sorted(g for g, ks in groups.items() if max(ks) >= min_width and g[len(prefix):] not in used)
    if left:
        _warn(path, f"columns {', '.join(f'f_{g}[1..{max(groups[g])}]' for g in left)} look like wall contacts "
                    f"that were not read ({hint}); the state has no contact with those walls")


def _warn(where, msg):
    import warnings

    warnings.warn(ReaderWarning(f"{where}: {msg}"), stacklevel=3)


def to_granperc_units(st: State, where: str, length_unit="dp", boundary_width=1.0, box=None,
                      isolated_gap=ISOLATED_GAP, band_share=BAND_SHARE) -> State:
    """Box, units and sanity of a state read from another program (``granperc.io.formats.read_state``).

    In this order: ``box`` (input length units) replaces the bounds it gives;
    a non-periodic axis with a wall on one side only gets its other bound
    from the particles (the free surface of a bed on a floor: the grains'
    extreme ``x + r``); lengths (positions, radii, box, contact points,
    gravity) are divided by the length unit (``"dp"``: the mean grain
    diameter, so that d_p = 1; a number; ``"input"``: none) and masses made
    by the readers' default ``(2 r)^3`` are made again from the new radii;
    forces stay in the input's unit (``meta["units"]``). Then
    ``boundary_width`` (in the new units) is set, and the state is checked:
    a particle in a contact but more than ``isolated_gap`` mean grain
    diameters (surface to surface) from every other particle (a typo in a dump) is refused; one without
    contacts so far away, or a particle outside the box along a non-periodic
    axis, is warned about (:class:`ReaderWarning`, naming it); a wall-less
    boundary band that holds more than ``band_share`` of the grains is
    warned about, and two bands of one percolation axis that overlap (every
    path would span) are refused. ``where`` (the input files) starts every
    message.
    """
    unit = parse_length_unit(length_unit)
    lo, hi = st.box_lo.copy(), st.box_hi.copy()
    given = np.zeros(3, bool), np.zeros(3, bool)
    if box is not None:
        blo, bhi = parse_box(box) if not isinstance(box, tuple) or len(box) != 2 else box
        for a in range(3):
            if np.isfinite(blo[a]):
                lo[a], given[0][a] = blo[a], True
            if np.isfinite(bhi[a]):
                hi[a], given[1][a] = bhi[a], True
    grain = st.wall < 0
    sel = grain if grain.any() else np.ones(st.n_particles, bool)
    bounded = []
    for a in range(st.dim):
        if st.periodic[a]:
            continue
        sides = {w.side for w in st.walls if w.axis == a}
        if sides == {-1} and not given[1][a]:
            hi[a] = float(np.max(st.pos[sel, a] + st.radius[sel]))
            bounded.append(f"{AXIS_NAMES[a]}+")
        elif sides == {1} and not given[0][a]:
            lo[a] = float(np.min(st.pos[sel, a] - st.radius[sel]))
            bounded.append(f"{AXIS_NAMES[a]}-")
    d_mean = float(np.mean(2.0 * st.radius[sel]))
    if unit == "dp":
        L = d_mean
    elif unit == "input":
        L = 1.0
    else:
        L = float(unit)
    k = 1.0 / L
    default_mass = np.array_equal(st.mass, (2.0 * st.radius) ** 3)
    radius = st.radius * k
    meta = dict(st.meta)
    meta["units"] = {
        "length_unit": L, "length_unit_from": {"dp": "mean grain diameter", "input": "input"}.get(unit, "given"),
        "mean_diameter_input": d_mean, "lengths": "input lengths / length_unit",
        "forces": "input units (fn, ft, dfn as read; the dimensionless analyses divide by <F_n>)",
        "mass": "(2 r)^3 of the scaled radii" if default_mass else "input units (mass column)",
        "box_bounded_by_particles": bounded,
        "box_given": None if box is None else [lo.tolist(), hi.tolist()],
    }
    changes = dict(pos=st.pos * k, radius=radius, mass=(2.0 * radius) ** 3 if default_mass else st.mass,
                   box_lo=lo * k, box_hi=hi * k, cpoint=st.cpoint * k, gravity=st.gravity * k,
                   boundary_width=float(boundary_width), meta=meta)
    for name in ("vel", "velocity", "velocities"):   # optional velocity fields (length / time) scale too
        v = getattr(st, name, None)
        if isinstance(v, np.ndarray):
            changes[name] = v * k
    out = dataclasses.replace(st, **changes)
    try:
        out.validate()
    except StateError as exc:
        raise StateError(f"{where}: {exc}") from None
    _check_particles(out, where, isolated_gap)
    _check_bands(out, where, band_share)
    return out


def _check_particles(st: State, where, isolated_gap):
    """Refuse a contacting particle far from all others; warn about isolated or out-of-box particles."""
    n = st.n_particles
    if n < 2:
        return
    from scipy.spatial import cKDTree

    pos = st.pos[:, :st.dim]
    size = (st.box_hi - st.box_lo)[:st.dim]
    per = st.periodic[:st.dim]
    if np.any(per):
        # wrap into the box so that a periodic KD-tree can be used
        q = pos - st.box_lo[:st.dim]
        q[:, per] = np.mod(q[:, per], size[per])
        bs = np.where(per, size, 0.0)
        bs = np.where(per, bs, np.ptp(q, axis=0) * 4 + 1.0)
        q[:, ~per] -= q[:, ~per].min(axis=0)
        tree = cKDTree(q, boxsize=bs)
    else:
        q = pos
        tree = cKDTree(q)
    dist, idx = tree.query(q, k=2)
    grain = st.wall < 0
    d_mean = float(np.mean(2.0 * st.radius[grain])) if grain.any() else float(np.mean(2.0 * st.radius))
    gap = (dist[:, 1] - st.radius - st.radius[idx[:, 1]]) / d_mean    # in mean grain diameters
    far = np.flatnonzero(gap > isolated_gap)
    if len(far):
        in_contact = np.isin(st.ids[far], st.contacts.reshape(-1)) if st.n_contacts else np.zeros(len(far), bool)
        bad = far[in_contact]
        if len(bad):
            k = int(bad[0])
            raise StateError(
                f"{where}: particle id {int(st.ids[k])} at {np.round(st.pos[k], 6).tolist()} is in a contact but "
                f"{gap[k]:.4g} d_p from every other particle (more than {isolated_gap:g}; {len(bad)} such "
                "particle(s)): a wrong position in the input?")
        k = int(far[0])
        _warn(where, f"{len(far)} particle(s) without contacts more than {isolated_gap:g} d_p from every other "
                     f"particle (first: id {int(st.ids[k])} at {np.round(st.pos[k], 6).tolist()}, {gap[k]:.4g} d_p)")
    real = np.ones(n, bool)
    src = st.meta.get("source")
    nv = (st.meta.get(src, {}) or {}).get("virtual_wall_particles", 0) if isinstance(src, str) else 0
    if nv:
        real[n - int(nv):] = False   # the readers append the virtual wall particles (beyond the planes)
    out = np.zeros(n, bool)
    for a in range(st.dim):
        if not st.periodic[a]:
            out |= (st.pos[:, a] < st.box_lo[a]) | (st.pos[:, a] > st.box_hi[a])
    out &= real
    if np.any(out):
        k = int(np.flatnonzero(out)[0])
        _warn(where, f"{int(out.sum())} particle(s) with their centre outside the box lo "
                     f"{np.round(st.box_lo, 6).tolist()} hi {np.round(st.box_hi, 6).tolist()} (first: id "
                     f"{int(st.ids[k])} at {np.round(st.pos[k], 6).tolist()})")


def _check_bands(st: State, where, band_share):
    """Refuse overlapping boundary bands of a percolation axis; warn about a band holding many grains."""
    grain = st.wall < 0
    ng = int(np.count_nonzero(grain))
    w = st.boundary_width
    u = "d_p" if st.meta.get("units", {}).get("length_unit_from") == "mean grain diameter" else "length units"
    for a in st.perc_axes:
        bands = {}
        for side in (-1, 1):
            if st.wall_of_side(a, side) is not None:
                continue
            on = (st.pos[:, a] <= st.box_lo[a] + w) if side < 0 else (st.pos[:, a] >= st.box_hi[a] - w)
            bands[side] = on
            share = np.count_nonzero(on & grain) / max(ng, 1)
            if share > band_share:
                _warn(where, f"boundary {AXIS_NAMES[a]}{'-' if side < 0 else '+'}: its band of width {w:g} "
                             f"(--boundary-width, {u}) holds {100 * share:.0f}% of the grains (more than "
                             f"{100 * band_share:.0f}%): percolation along {AXIS_NAMES[a]} is then nearly trivial")
        if len(bands) == 2 and st.box_lo[a] + w >= st.box_hi[a] - w:
            raise StateError(f"{where}: the two boundary bands of {AXIS_NAMES[a]} (width {w:g} from "
                             f"{st.box_lo[a]:.6g} and {st.box_hi[a]:.6g}) overlap: every grain path would span; "
                             f"give a smaller --boundary-width ({u}) or the box (--box)")
        if len(bands) == 1 and (st.box_hi[a] - st.box_lo[a]) <= w:
            raise StateError(f"{where}: the boundary band of {AXIS_NAMES[a]} (width {w:g}) covers the whole box "
                             f"({st.box_lo[a]:.6g} to {st.box_hi[a]:.6g}); give a smaller --boundary-width ({u})")
