"""Read (and write) LAMMPS text dumps of a granular packing as a :class:`~granperc.state.State`.

Two dumps describe one configuration (``docs/lammps.md`` has a complete
LAMMPS input snippet):

* an **atom dump** (``dump ... custom ... id type x y z radius``), one row
  per particle. Accepted columns: ``id``, ``type`` (required); positions
  ``x y z`` or unwrapped ``xu yu zu`` or scaled ``xs ys zs`` (required, one
  set); ``radius`` or ``diameter`` (required); ``mass`` (optional, default
  (2 radius)^3, the granperc convention); other columns (``vx``, ``fx``,
  ...) are ignored.
* a **local dump of contacts** (``dump ... local ...`` of
  ``compute property/local patom1 patom2`` and ``compute pair/local force``),
  one row per interacting pair. Accepted column names (case-insensitive):

  ====================  ===============================================
  role                  names
  ====================  ===============================================
  first atom id         ``patom1``, ``id1``, ``atom1``, ``i``
  second atom id        ``patom2``, ``id2``, ``atom2``, ``j``
  normal force          ``fn``, ``force``, ``fnorm``, ``f_n``
  tangential force      ``ftx fty ftz`` or ``ft1 ft2 ft3`` (optional)
  contact point         ``cx cy cz`` or ``cpx cpy cpz`` (optional)
  force change          ``dfn`` (optional; point-force states)
  ====================  ===============================================

  LAMMPS names unnamed compute columns ``c_ID[k]``; either rename them with
  ``dump_modify ID colname ...`` or map them with ``columns=``, e.g.
  ``columns={"id1": "c_pl[1]", "id2": "c_pl[2]", "fn": "c_pf[1]"}`` (names
  or 1-based column numbers).

The periodic axes come from the dump header ``ITEM: BOX BOUNDS pp ff pp``
(``p`` = periodic; for a 2D state the z flag is ignored, LAMMPS requires it
to be ``p``). Which atom types are wall particles, and which wall each type
forms, is given by ``wall_types``: a mapping ``{type: spec}`` where a spec is
``"y-"`` (the wall bounding the low side of y, named ``"y-"``),
``"bottom:y-"`` (the same wall, named ``bottom``), a
:class:`~granperc.state.Wall`, or a tuple ``(name, axis, side)``. Several
types may form one wall (same name, axis and side). All other types are
grains.

A granular ``compute pair/local`` lists every pair within the neighbour
cutoff, touching or not; rows with zero force whose centres do not overlap
(distance >= r_i + r_j) are therefore dropped (``drop_inactive=True``); the
number dropped is kept in ``meta["lammps"]["dropped_inactive"]``.

Reading is O(N + M) in N atoms and M contact rows (numpy, no per-row Python
work beyond splitting lines).
"""

from __future__ import annotations

import os
import re as _re
from typing import Dict, Mapping, Optional, Sequence, Union

import numpy as np

from ._readers import (as_ids, parse_axes, parse_wall_spec, percolation_axes, require_file, state_from_arrays,
                       wall_text, walls_from_types)
from ..errors import StateError
from .writers import dump_header
from ..state import State

__all__ = ["read_lammps", "write_lammps", "parse_wall_spec", "parse_axes", "read_dump"]

#: Accepted names (lower case) of the contact-dump columns, by role.
CONTACT_NAMES = {
    "id1": ("patom1", "id1", "atom1", "i"),
    "id2": ("patom2", "id2", "atom2", "j"),
    "fn": ("fn", "force", "fnorm", "f_n"),
    "dfn": ("dfn",),
}
#: Accepted vector column triplets of the contact dump, by role.
CONTACT_VECTORS = {
    "ft": (("ftx", "fty", "ftz"), ("ft1", "ft2", "ft3")),
    "cpoint": (("cx", "cy", "cz"), ("cpx", "cpy", "cpz")),
}

# ---------------------------------------------------------------- parsing
class _Frame:
    """One snapshot of a dump: timestep, box, column names, data rows."""

    def __init__(self, timestep, flags, bounds, columns, data):
        self.timestep = timestep
        self.flags = flags          # list of 3 two-letter boundary flags
        self.bounds = bounds        # (3, 2) lo, hi
        self.columns = columns      # list of str
        self.data = data            # (n, len(columns)) float64


def read_dump(path, kind) -> list:
    """Parse every snapshot of a LAMMPS text dump; return a list of frames.

    Parameters
    ----------
    path : str
        Dump file.
    kind : {"ATOMS", "ENTRIES"}
        Which data section is expected (atom dump or local dump).

    Raises
    ------
    StateError
        Missing file, no snapshot, truncated snapshot, non-numeric data, or a
        header that is not a LAMMPS dump header.
    """
    path = require_file(path)
    try:
        with open(path, "r") as fh:
            lines = fh.read().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise StateError(f"{path}: cannot read as a LAMMPS text dump ({exc})") from None
    count_item = "NUMBER OF ATOMS" if kind == "ATOMS" else "NUMBER OF ENTRIES"
    frames = []
    k = 0
    nlines = len(lines)
    timestep = None
    count = None
    flags = None
    bounds = None
    while k < nlines:
        line = lines[k].strip()
        if not line:
            k += 1
            continue
        if not line.startswith("ITEM:"):
            raise StateError(f"{path}: line {k + 1}: expected an 'ITEM:' header, got {line[:40]!r} "
                             "(not a LAMMPS text dump, or a snapshot longer than its NUMBER OF ... says)")
        item = line[5:].strip()
        if item == "TIMESTEP":
            timestep = _int_line(path, lines, k + 1, "TIMESTEP")
            count = flags = bounds = None
            k += 2
        elif item == count_item:
            count = _int_line(path, lines, k + 1, count_item)
            if count < 0:
                raise StateError(f"{path}: line {k + 2}: negative {count_item}")
            k += 2
        elif item.startswith("NUMBER OF"):
            raise StateError(f"{path}: found 'ITEM: {item}', expected '{count_item}' "
                             f"(is this an {'atom' if kind == 'ATOMS' else 'contact (local)'} dump?)")
        elif item.startswith("BOX BOUNDS"):
            words = item.split()[2:]
            tilt = [w for w in words if w in ("xy", "xz", "yz")]
            flags = [w for w in words if w not in ("xy", "xz", "yz")]
            if len(flags) != 3 or any(len(f) != 2 or any(c not in "pfsm" for c in f) for f in flags):
                raise StateError(f"{path}: line {k + 1}: cannot read boundary flags from {line!r} (expected e.g. 'pp ff pp')")
            rows = []
            for q in range(3):
                if k + 1 + q >= nlines:
                    raise StateError(f"{path}: truncated in BOX BOUNDS (line {k + 2 + q})")
                try:
                    rows.append([float(v) for v in lines[k + 1 + q].split()])
                except ValueError:
                    raise StateError(f"{path}: line {k + 2 + q}: non-numeric box bound") from None
            ncol = 3 if tilt else 2
            if any(len(r) != ncol for r in rows):
                raise StateError(f"{path}: line {k + 2}: box bounds need {ncol} numbers per line")
            rows = np.array(rows)
            if tilt and np.any(rows[:, 2] != 0):
                raise StateError(f"{path}: triclinic boxes (non-zero tilt factors) are not supported")
            bounds = rows[:, :2]
            k += 4
        elif item.startswith(kind):
            columns = item.split()[1:]
            if not columns:
                raise StateError(f"{path}: line {k + 1}: 'ITEM: {kind}' lists no column names")
            if count is None:
                raise StateError(f"{path}: line {k + 1}: data section before 'ITEM: {count_item}'")
            block = lines[k + 1:k + 1 + count]
            if len(block) < count:
                raise StateError(f"{path}: truncated: snapshot at timestep {timestep} announces {count} rows, "
                                 f"file ends after {len(block)}")
            data = _parse_block(path, block, len(columns), k + 2)
            frames.append(_Frame(timestep, flags, bounds, [c.lower() for c in columns], data))
            k += 1 + count
        elif item.startswith("ATOMS") or item.startswith("ENTRIES"):
            other = "an atom dump" if item.startswith("ATOMS") else "a local (contact) dump"
            raise StateError(f"{path}: this is {other}, expected {'an atom' if kind == 'ATOMS' else 'a contact (local)'} dump")
        else:  # ITEM: TIME, ITEM: UNITS, ... : skip the value line
            k += 2
    if not frames:
        raise StateError(f"{path}: no 'ITEM: {kind}' section found (empty or not a LAMMPS {kind.lower()} dump)")
    return frames


def _int_line(path, lines, k, what):
    if k >= len(lines):
        raise StateError(f"{path}: truncated after 'ITEM: {what}'")
    try:
        return int(lines[k].strip())
    except ValueError:
        raise StateError(f"{path}: line {k + 1}: expected an integer after 'ITEM: {what}', got {lines[k][:40]!r}") from None


def _parse_block(path, block, ncol, first_line):
    counts = np.fromiter((len(s.split()) for s in block), dtype=np.int64, count=len(block))
    bad = np.flatnonzero(counts != ncol)
    if len(bad):
        q = int(bad[0])
        raise StateError(f"{path}: line {first_line + q}: expected {ncol} columns, found {int(counts[q])} "
                         "(truncated or malformed row)")
    try:
        data = np.array(" ".join(block).split(), dtype=np.float64)
    except ValueError:
        for q, s in enumerate(block):
            try:
                [float(v) for v in s.split()]
            except ValueError:
                raise StateError(f"{path}: line {first_line + q}: non-numeric value in {s[:60]!r}") from None
        raise StateError(f"{path}: non-numeric value") from None
    return data.reshape(len(block), ncol)


def pick_frame(path, frames, timestep):
    if timestep is None:
        return frames[-1]
    for fr in frames:
        if fr.timestep == timestep:
            return fr
    steps = [fr.timestep for fr in frames]
    raise StateError(f"{path}: no snapshot at timestep {timestep} (found {steps[:5]}{'...' if len(steps) > 5 else ''})")


def _col(frame, path, names, role, required=True):
    for n in names:
        if n in frame.columns:
            return frame.data[:, frame.columns.index(n)]
    if required:
        raise StateError(f"{path}: missing column for {role}: need one of {', '.join(names)} "
                         f"(columns found: {' '.join(frame.columns)})")
    return None


def _mapped(frame, path, key):
    """Column given by name or by 1-based number."""
    if isinstance(key, (int, np.integer)) or (isinstance(key, str) and key.isdigit()):
        q = int(key)
        if not 1 <= q <= len(frame.columns):
            raise StateError(f"{path}: column number {q} out of range 1..{len(frame.columns)}")
        return frame.data[:, q - 1]
    name = str(key).lower()
    if name not in frame.columns:
        raise StateError(f"{path}: mapped column {key!r} not found (columns found: {' '.join(frame.columns)})")
    return frame.data[:, frame.columns.index(name)]


# ------------------------------------------- shared by the readers of LAMMPS-format dumps (also liggghts)
def read_dump_pair(a_path, c_path, timestep=None):
    """The atom-dump frame and the contact-dump frame of one step (``timestep``, default the atom dump's last).

    A contact dump of one snapshot is taken whatever its step unless
    ``timestep`` is given; the two steps must agree and the atom frame must
    have a box.
    """
    afr = pick_frame(a_path, read_dump(a_path, "ATOMS"), timestep)
    cframes = read_dump(c_path, "ENTRIES")
    cfr = pick_frame(c_path, cframes, afr.timestep) if len(cframes) > 1 or timestep is not None else cframes[0]
    if afr.timestep is not None and cfr.timestep is not None and afr.timestep != cfr.timestep:
        raise StateError(f"timesteps differ: atom dump {a_path} is at {afr.timestep}, "
                         f"contact dump {c_path} at {cfr.timestep}")
    if afr.bounds is None or afr.flags is None:
        raise StateError(f"{a_path}: no 'ITEM: BOX BOUNDS' header before the atoms")
    return afr, cfr


class DumpAtoms:
    """The atoms of one atom-dump frame: ``ids``, ``types``, ``pos``, ``radius``, ``mass`` (or None),
    box ``lo``, ``hi``, ``dim`` and ``periodic`` (see :func:`dump_atoms`)."""

    def __init__(self, **fields):
        self.__dict__.update(fields)


def dump_atoms(afr, a_path, dim=None) -> DumpAtoms:
    """Ids, types, positions (``x y z``, ``xu yu zu`` or scaled ``xs ys zs``), radii (``radius`` or
    ``diameter``), masses, box, dimension (default 2 when all z are equal) and periodic axes of a frame."""
    ids = as_ids(_col(afr, a_path, ("id",), "atom id"), a_path, "id")
    types = as_ids(_col(afr, a_path, ("type",), "atom type"), a_path, "type")
    lo, hi = afr.bounds[:, 0].copy(), afr.bounds[:, 1].copy()
    pos = None
    for names in (("x", "y", "z"), ("xu", "yu", "zu"), ("xs", "ys", "zs")):
        if all(n in afr.columns for n in names):
            pos = np.column_stack([afr.data[:, afr.columns.index(n)] for n in names])
            if names[0] == "xs":
                pos = lo + pos * (hi - lo)
            break
    if pos is None:
        raise StateError(f"{a_path}: missing position columns: need x y z (or xu yu zu, or xs ys zs) "
                         f"(columns found: {' '.join(afr.columns)})")
    if "radius" in afr.columns:
        radius = afr.data[:, afr.columns.index("radius")].copy()
    elif "diameter" in afr.columns:
        radius = 0.5 * afr.data[:, afr.columns.index("diameter")]
    else:
        raise StateError(f"{a_path}: missing column radius (or diameter) (columns found: {' '.join(afr.columns)})")
    mass = afr.data[:, afr.columns.index("mass")].copy() if "mass" in afr.columns else None
    vel = dump_columns(afr, ("vx", "vy", "vz"))
    angvel = dump_columns(afr, ("omegax", "omegay", "omegaz"))
    if len(ids) == 0:
        raise StateError(f"{a_path}: the atom dump holds no atoms")
    if len(np.unique(ids)) != len(ids):
        raise StateError(f"{a_path}: atom ids are not unique")
    if dim is None:
        scale = max(float(np.mean(np.abs(radius))), 1e-300)
        dim = 2 if np.ptp(pos[:, 2]) <= 1e-9 * scale else 3
    dim = int(dim)
    if dim not in (2, 3):
        raise StateError(f"dim: must be 2 or 3, got {dim}")
    periodic = np.array([f == "pp" for f in afr.flags], dtype=bool)
    if dim == 2:
        periodic[2] = False
    return DumpAtoms(ids=ids, types=types, pos=pos, radius=radius, mass=mass, lo=lo, hi=hi, dim=dim,
                     periodic=periodic, vel=vel, angvel=angvel)


def dump_columns(afr, names):
    """The (N, len(names)) float array of the columns ``names`` of a frame, in that order, or None unless all
    are there (velocities ``vx vy vz``, a wall fix's ``f_ID[k]``)."""
    if not all(n in afr.columns for n in names):
        return None
    return np.column_stack([afr.data[:, afr.columns.index(n)] for n in names]).astype(np.float64)


def padded_motion(at, n):
    """``vel`` and ``angvel`` of the atoms ``at`` (:func:`dump_atoms`) for a state of ``n`` particles: the
    atoms' own rows, then zeros for the virtual wall particles appended after them (fixed walls); None where
    the dump has no such columns."""
    out = []
    for v in (at.vel, at.angvel):
        if v is None:
            out.append(None)
            continue
        full = np.zeros((n, 3))
        full[:len(v)] = v
        out.append(full)
    return out


def pair_vectors(ids, pos, contacts, periodic, lo, hi):
    """Rows ``ci`` (M, 2) of each contact's atoms in ``ids`` and their minimum-image ``x_j - x_i`` (M, 3)."""
    order = np.argsort(ids)
    ci = order[np.searchsorted(ids[order], contacts)]
    d = pos[ci[:, 1]] - pos[ci[:, 0]]
    size = hi - lo
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite position is named by the state's validation
        for ax in range(3):
            if periodic[ax]:
                d[:, ax] -= size[ax] * np.round(d[:, ax] / size[ax])
    return ci, d


# ------------------------------------------------------------------ reader
def read_lammps(
    atom_dump,
    contact_dump,
    *,
    wall_types: Optional[Mapping] = None,
    perc_axes=None,
    dim: Optional[int] = None,
    columns: Optional[Mapping[str, Union[str, int]]] = None,
    timestep: Optional[int] = None,
    gravity: Sequence[float] = (0.0, 0.0, 0.0),
    boundary_width: float = 1.0,
    drop_inactive: bool = True,
    wall_fixes: Optional[Mapping] = None,
    meta: Optional[dict] = None,
) -> State:
    """Build a :class:`State` from a LAMMPS atom dump and a local dump of contacts.

    Parameters
    ----------
    atom_dump, contact_dump : str or os.PathLike
        The two text dumps (columns: module docstring).
    wall_types : mapping {int: spec}, optional
        Atom types that are wall particles and the wall each forms; spec as
        in :func:`parse_wall_spec` (``"y-"``, ``"bottom:y-"``, Wall, tuple).
    perc_axes : str or sequence of int, optional
        Percolation axes (``"y"``, ``(1,)``, ...). Default: every axis with
        walls on both sides; an error when there is none.
    dim : {2, 3}, optional
        Default: 2 when every atom has the same z, else 3.
    columns : mapping, optional
        Explicit contact columns by role (``id1``, ``id2``, ``fn``, ``dfn``,
        ``ftx``/``fty``/``ftz``, ``cx``/``cy``/``cz``), each a column name
        or a 1-based column number; overrides the accepted names.
    timestep : int, optional
        Snapshot to read (default: the last snapshot of the atom dump; the
        contact dump must have a snapshot at the same timestep).
    gravity : (3,) float
        Gravity vector (not in the dumps).
    boundary_width : float
        :attr:`State.boundary_width` (dump length units).
    drop_inactive : bool
        Drop contact rows with zero force and no overlap (see module docs).
    wall_fixes : mapping {fix ID: spec}, optional
        ``fix ID ... wall/gran ... contacts`` walls (LAMMPS 2020 and later)
        whose per-atom array ``f_ID[1..7]`` (contact flag, force on the atom,
        contact point) is in the atom dump; spec as ``wall_types``, or a bare
        axis (``"z"``: a fix with planes at both ends, walls ``z-`` and
        ``z+``, the side of each contact from its contact point). Each wall
        contact becomes a virtual wall particle (:func:`_wall_fix_contacts`).
    meta : dict, optional
        Extra metadata merged into ``State.meta``.

    Returns
    -------
    State
        Validated; ``meta["lammps"]`` records the files, timestep and mapping.

    Raises
    ------
    StateError
        Missing files or columns, truncated or malformed dumps, contact rows
        naming unknown atom ids, mismatched timesteps, bad wall specs.
    """
    a_path, c_path = os.fspath(atom_dump), os.fspath(contact_dump)
    afr, cfr = read_dump_pair(a_path, c_path, timestep)
    at = dump_atoms(afr, a_path, dim)
    from ._readers import unread_fix_columns

    unread_fix_columns(a_path, afr.columns, wall_fixes, "", 7,
                       "fix wall/gran ... contacts: give wall_fixes={ID: spec}, CLI --wall-fix ID=z-")
    ids, pos, radius, mass, lo, hi, dim, periodic = (at.ids, at.pos, at.radius, at.mass, at.lo, at.hi, at.dim,
                                                     at.periodic)
    walls, wall, type_to_wall = walls_from_types(a_path, wall_types, at.types)
    perc = None if wall_fixes else percolation_axes(perc_axes, walls, dim)

    # ---- contacts
    cmap = {k.lower(): v for k, v in (columns or {}).items()}
    unknown = set(cmap) - {"id1", "id2", "fn", "dfn", "ftx", "fty", "ftz", "cx", "cy", "cz"}
    if unknown:
        raise StateError(f"columns: unknown role(s) {', '.join(sorted(unknown))} "
                         "(known: id1 id2 fn dfn ftx fty ftz cx cy cz)")

    def role(r, required=True):
        if r in cmap:
            return _mapped(cfr, c_path, cmap[r])
        return _col(cfr, c_path, CONTACT_NAMES[r], {"id1": "the first atom id", "id2": "the second atom id",
                                                    "fn": "the normal force", "dfn": "dfn"}[r] +
                    ("" if r == "dfn" else " (or map it with columns=/--contact-columns)"), required)

    def vector(r, keys):
        if all(k in cmap for k in keys):
            return np.column_stack([_mapped(cfr, c_path, cmap[k]) for k in keys])
        for names in CONTACT_VECTORS[r]:
            if all(n in cfr.columns for n in names):
                return np.column_stack([cfr.data[:, cfr.columns.index(n)] for n in names])
        return None

    try:
        id1 = as_ids(role("id1"), c_path, "id1")
    except StateError as exc:
        if cfr.columns and all(_re.match(r"^c_[^\[\]]+\[\d+\]$", c) for c in cfr.columns):
            raise StateError(f"{exc}; these unnamed columns of one compute look like a LIGGGHTS compute "
                             "pair/gran/local dump: --format liggghts (docs/formats.md)") from None
        raise
    id2 = as_ids(role("id2"), c_path, "id2")
    fn = role("fn").copy()
    dfn = role("dfn", required=False)
    ft = vector("ft", ("ftx", "fty", "ftz"))
    cpoint = vector("cpoint", ("cx", "cy", "cz"))
    contacts = np.column_stack([id1, id2]).astype(np.int64)

    known = np.isin(contacts, ids)
    if not np.all(known):
        bad = contacts[~known]
        row = int(np.flatnonzero(~known.all(axis=1))[0])
        raise StateError(f"{c_path}: {int(np.count_nonzero(~known.all(axis=1)))} contact(s) name atom ids "
                         f"missing from the atom dump {a_path} ({len(np.unique(bad))} distinct id(s); first: "
                         f"id {int(bad[0])} in contact row {row + 1})")

    dropped = 0
    if drop_inactive and len(contacts):
        ci, d = pair_vectors(ids, pos, contacts, periodic, lo, hi)
        dist = np.linalg.norm(d[:, :dim], axis=1)
        inactive = (fn == 0) & (dist >= radius[ci[:, 0]] + radius[ci[:, 1]])
        dropped = int(np.count_nonzero(inactive))
        if dropped:
            keep = ~inactive
            contacts, fn = contacts[keep], fn[keep]
            dfn = None if dfn is None else dfn[keep]
            ft = None if ft is None else ft[keep]
            cpoint = None if cpoint is None else cpoint[keep]

    n_real, fix_info = len(ids), None
    if wall_fixes:
        if ft is None:
            ft = np.zeros((len(fn), 3))
        if cpoint is None:
            ci0, d0 = pair_vectors(ids, pos, contacts, periodic, lo, hi)
            cpoint = pos[ci0[:, 0]] + 0.5 * d0
        mass_in = (2.0 * radius) ** 3 if mass is None else mass
        ids, pos, radius, mass_out, wall, contacts, fn, ft, cpoint, dfn, fix_info = _wall_fix_contacts(
            a_path, afr, wall_fixes, walls, ids, pos, radius, mass_in, wall, contacts, fn, ft, cpoint, dfn, dim)
        mass = None if mass is None else mass_out
        if mass is None:
            mass = (2.0 * radius) ** 3
        perc = percolation_axes(perc_axes, walls, dim)
    info = {
        "atom_dump": a_path, "contact_dump": c_path, "timestep": afr.timestep,
        "wall_types": {str(t): wall_text(walls[k]) for t, k in type_to_wall.items()},
        "boundary_flags": " ".join(afr.flags), "dropped_inactive": dropped,
        "mass_from": "mass column" if at.mass is not None else "(2 radius)^3",
    }
    if wall_fixes:
        info.update(wall_fixes=fix_info, virtual_wall_particles=int(len(ids) - n_real), atoms=int(n_real))
    full_meta = {"source": "lammps", "lammps": info}
    full_meta.update(meta or {})
    vel, angvel = padded_motion(at, len(ids))
    return state_from_arrays(  # an error names the dump the offending field came from
        a_path, c_path, pos, radius, contacts, fn, dim=dim, box_lo=lo, box_hi=hi, periodic=periodic,
        perc_axes=perc, ids=ids, mass=mass, wall=wall, walls=walls, ft=ft, cpoint=cpoint,
        gravity=gravity, boundary_width=boundary_width, dfn=dfn, meta=full_meta, vel=vel, angvel=angvel,
    )


def _wall_fix_contacts(a_path, afr, wall_fixes, walls, ids, pos, radius, mass, wall, contacts, fn, ft, cpoint, dfn,
                       dim):
    """The contacts of ``fix wall/gran ... contacts`` walls as contacts with virtual wall particles.

    The fix's per-atom array (LAMMPS docs, fix wall/gran, "contacts"): 1 =
    1 if the atom touches the wall, 2-4 = the wall's force on it, 5-7 = the
    contact point (8 = radius, not needed). A touching atom i at x_i with
    contact point c gets a fixed virtual wall particle at 2 c - x_i (its
    radius and mass), ids after the largest atom id; the normal is
    n = (x_i - c) / |x_i - c|, fn = |F . n| (F . n < 0, attractive, is kept
    with its magnitude), ft = F - (F . n) n (on the atom, first of the pair).
    """
    from ._readers import add_wall
    from ..state import AXIS_NAMES

    next_id = int(ids.max()) + 1
    parts, record = [], {}
    for fix_id, spec in wall_fixes.items():
        names = [f"f_{str(fix_id).lower()}[{k}]" for k in range(1, 8)]
        arr = dump_columns(afr, names)
        if arr is None:
            raise StateError(f"{a_path}: no columns {' '.join(names)} for wall fix {fix_id} (add the keyword "
                             f"'contacts' to 'fix {fix_id} ... wall/gran ...' and dump f_{fix_id}[1] ... "
                             f"f_{fix_id}[7]; columns found: {' '.join(afr.columns)})")
        if not np.all(np.isfinite(arr)):
            k = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
            raise StateError(f"{a_path}: non-finite value of wall fix {fix_id} for atom id {int(ids[k])}")
        rows = np.flatnonzero(arr[:, 0] != 0)
        if np.any(wall[rows] >= 0):
            k = int(rows[wall[rows] >= 0][0])
            raise StateError(f"{a_path}: atom id {int(ids[k])} is a wall particle (wall_types) but touches wall "
                             f"fix {fix_id}")
        F, c = arr[rows, 1:4], arr[rows, 4:7]
        branch = pos[rows] - c
        dist = np.linalg.norm(branch[:, :dim], axis=1)
        if np.any(dist <= 0):
            k = int(rows[np.argmin(dist)])
            raise StateError(f"{a_path}: wall fix {fix_id}: atom id {int(ids[k])} has its centre on the contact point")
        nvec = branch / dist[:, None]
        text = str(spec).strip()
        if text.lower() in AXIS_NAMES[:dim]:
            axis = AXIS_NAMES.index(text.lower())
            side = np.where(c[:, axis] < pos[rows, axis], -1, 1)
            kw = {sd: add_wall(walls, parse_wall_spec(f"{text.lower()}{'-' if sd < 0 else '+'}")) for sd in (-1, 1)}
            kwall = np.array([kw[int(sd)] for sd in side], dtype=np.int64)
        else:
            w = parse_wall_spec(text)
            if w.axis >= dim:
                raise StateError(f"wall_fixes: {fix_id}={spec}: axis {AXIS_NAMES[w.axis]} of a {dim}D state")
            wrong = np.flatnonzero(np.sign(c[:, w.axis] - pos[rows, w.axis]) != w.side)
            if len(wrong):
                k = int(rows[wrong[0]])
                raise StateError(f"{a_path}: wall fix {fix_id} given as {wall_text(w)}, but atom id {int(ids[k])} "
                                 f"touches it on the other side (a fix with planes at both ends: give the axis, "
                                 f"{fix_id}={AXIS_NAMES[w.axis]})")
            kwall = np.full(len(rows), add_wall(walls, w), dtype=np.int64)
        signed = np.sum(F * nvec, axis=1)
        nv = len(rows)
        vids = next_id + np.arange(nv, dtype=np.int64)
        next_id += nv
        parts.append(dict(ids=vids, pos=2.0 * c - pos[rows], radius=radius[rows], mass=mass[rows], wall=kwall,
                          contacts=np.column_stack([ids[rows], vids]), fn=np.abs(signed),
                          ft=F - signed[:, None] * nvec, cpoint=c))
        record[str(fix_id)] = {"spec": text, "contacts": int(nv), "attractive": int(np.count_nonzero(signed < 0))}
    if not parts or not sum(len(p["ids"]) for p in parts):
        return ids, pos, radius, mass, wall, contacts, fn, ft, cpoint, dfn, record
    cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    nw = len(cat["ids"])
    if dim == 2:
        cat["pos"][:, 2] = pos[0, 2]
    return (np.concatenate([ids, cat["ids"]]), np.vstack([pos, cat["pos"]]), np.concatenate([radius, cat["radius"]]),
            np.concatenate([mass, cat["mass"]]), np.concatenate([wall, cat["wall"]]),
            np.vstack([contacts, cat["contacts"]]), np.concatenate([fn, cat["fn"]]), np.vstack([ft, cat["ft"]]),
            np.vstack([cpoint, cat["cpoint"]]), None if dfn is None else np.concatenate([dfn, np.zeros(nw)]), record)


# ------------------------------------------------------------------ writer
def write_lammps(state: State, atom_path, contact_path, timestep: int = 0) -> Dict[int, str]:
    """Write ``state`` as a LAMMPS atom dump and a local dump of contacts.

    Grains get atom type 1 and wall ``k`` type ``k + 2``. The atom dump has
    columns ``id type x y z radius mass``; the contact dump ``patom1 patom2
    fn ftx fty ftz cx cy cz`` (and ``dfn`` when the state has it). Floats
    are written with 17 significant digits, so :func:`read_lammps` gives
    back the same arrays.

    Returns
    -------
    dict
        The ``wall_types`` mapping to pass to :func:`read_lammps`.
    """
    st = state
    types = np.where(st.wall < 0, 1, st.wall + 2).astype(np.int64)

    def header(count_item, n):
        return dump_header(int(timestep), count_item, n, st.box_lo, st.box_hi, st.periodic, st.dim)

    with open(atom_path, "w") as fh:
        fh.write(header("NUMBER OF ATOMS", st.n_particles))
        fh.write("ITEM: ATOMS id type x y z radius mass\n")
        rows = np.column_stack([st.ids, types]).astype(np.int64)
        vals = np.column_stack([st.pos, st.radius, st.mass])
        fh.writelines(f"{i} {t} " + " ".join(repr(v) for v in row) + "\n"
                      for (i, t), row in zip(rows.tolist(), vals.tolist()))
    with open(contact_path, "w") as fh:
        fh.write(header("NUMBER OF ENTRIES", st.n_contacts))
        cols = "patom1 patom2 fn ftx fty ftz cx cy cz" + (" dfn" if st.dfn is not None else "")
        fh.write(f"ITEM: ENTRIES {cols}\n")
        parts = [st.fn[:, None], st.ft, st.cpoint] + ([st.dfn[:, None]] if st.dfn is not None else [])
        vals = np.column_stack(parts) if st.n_contacts else np.zeros((0, 1))
        fh.writelines(f"{a} {b} " + " ".join(repr(v) for v in row) + "\n"
                      for (a, b), row in zip(st.contacts.tolist(), vals.tolist()))
    return {k + 2: wall_text(w) for k, w in enumerate(st.walls)}
