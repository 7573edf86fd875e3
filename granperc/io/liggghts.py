"""Read LIGGGHTS dumps (``dump custom`` atoms + ``dump local`` of ``compute pair/gran/local``) as a State.

LIGGGHTS (checked on Debian's LIGGGHTS-PUBLIC 3.8.0) writes LAMMPS text dumps,
so the atom dump is read exactly as by :mod:`granperc.io.lammps` (``id type x y
z radius [mass]``, box and periodic flags from its header, wall particles as
atom types through ``wall_types``). The contacts come from

.. code-block:: none

    compute cpgl all pair/gran/local pos id force force_normal force_tangential contactPoint
    dump    pairs all local N pairs.dump c_cpgl[1] c_cpgl[2] ... c_cpgl[21]

whose columns are not named: ``c_cpgl[k]`` is the k-th value of the compute,
in LIGGGHTS's fixed order whatever the order of the keywords (compute
pair/gran/local doc page of 3.8 and its source):

==================  =======  ==============================================
keyword             values   meaning
==================  =======  ==============================================
``pos``             6        x, y, z of atom i, then of atom j (wrapped)
``vel``             6        velocities of i and j
``id``              3        ids of i and j, 1 if the pair crosses a periodic boundary
``force``           3        contact force on atom i
``force_normal``    3        its component along x_j - x_i
``force_tangential`` 3       the rest (force - force_normal)
``torque``          3        torque / radius
``history``         H        contact history (H depends on the pair style)
``contactArea``     1
``delta``           1        overlap
``heatFlux``        1
``contactPoint``    3        where the force acts
==================  =======  ==============================================

The reader is told the keywords (``keywords=``, default
:data:`DEFAULT_KEYWORDS`, the line above) and ``history=H`` if ``history``
was requested, checks that the column count is their total, and takes

* ``ids`` from ``id`` (required);
* ``fn`` = ``|force_normal|`` (or the projection of ``force`` on the line of
  centres when ``force_normal`` was not requested). A repulsive normal force
  on atom i points from j to i; a contact whose normal force points the other
  way (a damping-dominated contact about to open) is kept with its magnitude,
  as YADE's exporter does (``attractive="keep"``, counted in
  ``meta["liggghts"]["attractive"]``), or dropped (``"drop"``) or refused
  (``"refuse"``);
* ``ft`` = ``force_tangential`` (on atom i, like :attr:`State.ft`), or
  ``force`` minus its normal part, or zero;
* ``cpoint`` = ``contactPoint`` (default: midpoint of the centres).

``compute pair/gran/local`` lists only touching pairs (distance < r_i + r_j)
once each (also across periodic boundaries with ``newton off``).

Wall contacts. ``compute pair/gran/local`` has no particle-wall contacts.
For primitive walls (``fix ID all wall/gran ... primitive type 1 zplane 0.0
store_force yes``: one plane per fix) LIGGGHTS stores the force of the wall on
each atom in a ``fix property/atom`` named ``force_ID``; dump it with the atoms
(``f_force_ID[1] f_force_ID[2] f_force_ID[3]``) and give ``wall_forces={"ID":
"z-"}`` (CLI ``--wall-force ID=z-``; ``ID=floor:z-@0.0`` also gives the plane's
coordinate). An atom whose stored force is not zero touches the plane; the
contact becomes a contact with a fixed *virtual wall particle* at the mirror
image of the atom's centre through the contact point (the point of the plane
below the centre; the plane's coordinate, when not given, is that of the
least-overlapping contact, ``max(x - r)`` for a ``-`` side: it is off by that
contact's overlap only), of the atom's radius and mass: the branch vector is
the plane's normal, so the linearity at the wall is right, and Z, stress and
percolation count the contact. ``fn`` is the force along the plane's normal
(``attractive`` as for pairs), ``ft`` the rest. ``compute wall/gran/local``
writes nothing for primitive walls (LIGGGHTS 3.8: "output will only happen
for mesh wall - particle pairs") and is not read here (docs/formats.md).
"""

from __future__ import annotations

import os
import re
from typing import Mapping, Optional, Sequence

import numpy as np

from ._readers import as_ids, percolation_axes, state_from_arrays, wall_text, walls_from_types
from ..errors import StateError
from .lammps import dump_atoms, dump_columns, padded_motion, pair_vectors, read_dump_pair
from ..state import State

__all__ = ["read_liggghts", "KEYWORD_ORDER", "KEYWORD_WIDTH", "DEFAULT_KEYWORDS", "contact_columns"]

#: LIGGGHTS's output order of the compute pair/gran/local keywords.
KEYWORD_ORDER = ("pos", "vel", "id", "force", "force_normal", "force_tangential", "torque", "history",
                 "contactArea", "delta", "heatFlux", "contactPoint")
#: Values per keyword (``history``: given by the ``history`` argument).
KEYWORD_WIDTH = dict(pos=6, vel=6, id=3, force=3, force_normal=3, force_tangential=3, torque=3, history=None,
                     contactArea=1, delta=1, heatFlux=1, contactPoint=3)
#: The keywords of the documented compute line (docs/formats.md).
DEFAULT_KEYWORDS = ("pos", "id", "force", "force_normal", "force_tangential", "contactPoint")

_COL_RE = re.compile(r"^c_([^\[\]]+)\[(\d+)\]$")


def contact_columns(keywords=DEFAULT_KEYWORDS, history: int = 0) -> dict:
    """{keyword: (first 0-based column, width)} of a compute pair/gran/local with ``keywords``."""
    kw = list(keywords)
    unknown = [k for k in kw if k not in KEYWORD_WIDTH]
    if unknown:
        raise StateError(f"keywords: unknown compute pair/gran/local keyword(s) {', '.join(unknown)} "
                         f"(known: {' '.join(KEYWORD_ORDER)})")
    if "history" in kw and int(history) <= 0:
        raise StateError("keywords: 'history' needs the number of history values (history=H)")
    out, q = {}, 0
    for k in KEYWORD_ORDER:
        if k in kw:
            w = int(history) if k == "history" else KEYWORD_WIDTH[k]
            out[k] = (q, w)
            q += w
    return out


def read_liggghts(
    atom_dump,
    contact_dump,
    *,
    keywords: Sequence[str] = DEFAULT_KEYWORDS,
    history: int = 0,
    compute_id: Optional[str] = None,
    wall_types: Optional[Mapping] = None,
    perc_axes=None,
    dim: Optional[int] = None,
    timestep: Optional[int] = None,
    gravity: Sequence[float] = (0.0, 0.0, 0.0),
    boundary_width: float = 1.0,
    attractive: str = "keep",
    wall_forces: Optional[Mapping] = None,
    wall_dump=None,
    wall_keywords: Optional[Sequence[str]] = None,
    wall_meshes: Optional[Mapping] = None,
    meta: Optional[dict] = None,
) -> State:
    """Build a :class:`State` from a LIGGGHTS atom dump and a dump local of ``compute pair/gran/local``.

    Parameters
    ----------
    atom_dump, contact_dump : str or os.PathLike
        ``dump custom ... id type x y z radius [mass]`` and ``dump local ...
        c_ID[1] ... c_ID[n]`` of the same step.
    keywords : sequence of str
        The keywords of the compute (any order; :data:`KEYWORD_ORDER` is the
        column order). ``id`` is required, and ``force_normal`` or ``force``.
    history : int
        Number of history values, when ``history`` is among the keywords.
    compute_id : str, optional
        The compute's ID, when the dump has columns of several computes.
    wall_types, perc_axes, dim, timestep, gravity, boundary_width, meta :
        As :func:`granperc.io.lammps.read_lammps`.
    attractive : {"keep", "drop", "refuse"}
        What to do with contacts whose normal force is attractive (module doc).
    wall_forces : mapping {fix ID: spec}, optional
        Primitive ``fix wall/gran ... store_force yes`` walls whose stored
        forces ``f_force_ID[1..3]`` are columns of the atom dump; spec
        ``"z-"``, ``"floor:z-"`` or ``"floor:z-@0.0"`` (the plane's
        coordinate); each wall contact becomes a virtual wall particle
        (module doc).
    wall_dump : path, optional
        A dump local of ``compute wall/gran/local`` (mesh walls) of the same
        step; its keywords ``wall_keywords`` (default those of ``keywords``;
        ``pos`` and ``id`` required). LIGGGHTS writes there, per wall
        contact, ``pos`` = the contact point and the atom's centre, ``id`` =
        mesh, triangle and atom id (``contactPoint`` stays zero). The wall of
        a contact: ``wall_meshes={mesh index: spec}``, else from its normal,
        which must then lie along an axis (side: where the contact point is).

    Raises
    ------
    StateError
        One line naming the file: the LAMMPS-dump errors of
        :func:`granperc.io.lammps.read_dump`, a column count that does not match
        the keywords, unknown atom ids, refused attractive contacts, bad walls.
    """
    a_path, c_path = os.fspath(atom_dump), os.fspath(contact_dump)
    if attractive not in ("keep", "drop", "refuse"):
        raise StateError(f"attractive: expected 'keep', 'drop' or 'refuse', got {attractive!r}")
    layout = contact_columns(keywords, history)
    if "id" not in layout:
        raise StateError("keywords: 'id' is required (the ids of the two atoms)")
    if "force_normal" not in layout and "force" not in layout:
        raise StateError("keywords: 'force_normal' or 'force' is required (the normal force)")
    ncol = sum(w for _, w in layout.values())

    afr, cfr = read_dump_pair(a_path, c_path, timestep)

    # ---- compute columns: c_ID[k], k = 1..n
    groups = {}
    for q, name in enumerate(cfr.columns):
        m = _COL_RE.match(name)
        if m:
            groups.setdefault(m.group(1), {})[int(m.group(2))] = q
    if compute_id is not None:
        if compute_id.lower() not in groups:
            raise StateError(f"{c_path}: no columns c_{compute_id}[k] (columns found: {' '.join(cfr.columns)})")
        cols = groups[compute_id.lower()]
    elif len(groups) == 1:
        cols = next(iter(groups.values()))
    else:
        raise StateError(f"{c_path}: " + ("no c_ID[k] columns of a compute pair/gran/local" if not groups else
                                          f"columns of several computes ({', '.join(sorted(groups))}): give compute_id")
                         + f" (columns found: {' '.join(cfr.columns)})")
    if sorted(cols) != list(range(1, len(cols) + 1)) or len(cols) != ncol:
        raise StateError(
            f"{c_path}: the compute's columns are {len(cols)} (c_ID[1..{max(cols) if cols else 0}]), keywords "
            f"{' '.join(k for k in KEYWORD_ORDER if k in layout)} give {ncol}: dump every column of the compute "
            "and give its keywords (keywords=..., CLI --keywords)")
    data = cfr.data[:, [cols[k + 1] for k in range(ncol)]]

    def block(k):
        q, w = layout[k]
        return data[:, q:q + w]

    # ---- atoms (as granperc.io.lammps reads them), walls, percolation axes
    at = dump_atoms(afr, a_path, dim)
    from ._readers import unread_fix_columns

    unread_fix_columns(a_path, afr.columns, wall_forces, "force_", 3,
                       "fix wall/gran ... store_force yes: give wall_forces={ID: spec}, CLI --wall-force ID=z-")
    ids, pos, radius, mass, lo, hi, dim, periodic = (at.ids, at.pos, at.radius, at.mass, at.lo, at.hi, at.dim,
                                                     at.periodic)
    walls, wall, type_to_wall = walls_from_types(a_path, wall_types, at.types)
    perc = None if (wall_forces or wall_dump is not None) else percolation_axes(perc_axes, walls, dim, "e.g. perc_axes='z', CLI --perc-axes z")

    # ---- contacts
    idb = block("id")
    contacts = np.column_stack([as_ids(idb[:, 0], c_path, "id (atom i)"), as_ids(idb[:, 1], c_path, "id (atom j)")])
    known = np.isin(contacts, ids)
    if not np.all(known):
        bad = contacts[~known]
        raise StateError(f"{c_path}: {int(np.count_nonzero(~known.all(axis=1)))} contact(s) name atom ids missing "
                         f"from the atom dump {a_path} (first: id {int(bad[0])})")
    _, d = pair_vectors(ids, pos, contacts, periodic, lo, hi)
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite position is named by the state's validation
        dist = np.linalg.norm(d, axis=1)
        nij = d / np.where(dist > 0, dist, 1.0)[:, None]
    if "force_normal" in layout:
        fnv = block("force_normal")
    else:
        f = block("force")
        fnv = np.sum(f * nij, axis=1)[:, None] * nij
    signed = -np.sum(fnv * nij, axis=1)   # > 0: pushes i away from j (repulsive)
    fn = np.linalg.norm(fnv, axis=1)
    if "force_tangential" in layout:
        ft = block("force_tangential").copy()
    elif "force" in layout:
        ft = block("force") - fnv
    else:
        ft = None
    cpoint = block("contactPoint").copy() if "contactPoint" in layout else None
    attractive_rows = np.flatnonzero((signed < 0) & (fn > 0))
    if len(attractive_rows) and attractive == "refuse":
        k = int(attractive_rows[0])
        raise StateError(f"{c_path}: {len(attractive_rows)} contact(s) with an attractive normal force (first: atoms "
                         f"{int(contacts[k, 0])}-{int(contacts[k, 1])}, {signed[k]:.6g}); use attractive='keep' or 'drop'")
    dropped = 0
    if len(attractive_rows) and attractive == "drop":
        keep = np.ones(len(fn), bool)
        keep[attractive_rows] = False
        dropped = len(attractive_rows)
        contacts, fn = contacts[keep], fn[keep]
        ft = None if ft is None else ft[keep]
        cpoint = None if cpoint is None else cpoint[keep]
    n_real = len(ids)
    wall_info = {}
    if wall_forces or wall_dump is not None:
        if ft is None:
            ft = np.zeros((len(fn), 3))
        if cpoint is None:
            ci0, d0 = pair_vectors(ids, pos, contacts, periodic, lo, hi)
            cpoint = pos[ci0[:, 0]] + 0.5 * d0
        if mass is None:
            mass = (2.0 * radius) ** 3
    if wall_forces:
        (ids, pos, radius, mass, wall, contacts, fn, ft, cpoint, wall_info, n_attr_w) = _wall_contacts(
            a_path, afr, wall_forces, walls, ids, pos, radius, mass, wall, contacts, fn, ft, cpoint, dim, attractive)
        attractive_rows = np.concatenate([attractive_rows, np.full(n_attr_w, -1)])
    if wall_dump is not None:
        (ids, pos, radius, mass, wall, contacts, fn, ft, cpoint, mesh_info, n_attr_w) = _mesh_contacts(
            os.fspath(wall_dump), afr, wall_keywords or keywords, history, wall_meshes, walls, ids, pos, radius,
            mass, wall, contacts, fn, ft, cpoint, dim, attractive, n_real)
        wall_info.update(mesh_info)
        attractive_rows = np.concatenate([attractive_rows, np.full(n_attr_w, -1)])
    if wall_forces or wall_dump is not None:
        perc = percolation_axes(perc_axes, walls, dim, "e.g. perc_axes='z', CLI --perc-axes z")
    info = {
        "atom_dump": a_path, "contact_dump": c_path, "timestep": afr.timestep,
        "keywords": [k for k in KEYWORD_ORDER if k in layout], "history": int(history),
        "wall_types": {str(t): wall_text(walls[k]) for t, k in type_to_wall.items()},
        "boundary_flags": " ".join(afr.flags), "attractive": int(len(attractive_rows)),
        "attractive_policy": attractive, "dropped_attractive": dropped,
        "periodic_pairs": int(np.count_nonzero(idb[:, 2] != 0)),
        "mass_from": "mass column" if at.mass is not None else "(2 radius)^3",
    }
    if wall_dump is not None:
        info["wall_dump"] = os.fspath(wall_dump)
    if wall_forces or wall_dump is not None:
        info["wall_forces"] = wall_info
        info["virtual_wall_particles"] = int(len(ids) - n_real)
        info["atoms"] = int(n_real)
    full_meta = {"source": "liggghts", "liggghts": info}
    full_meta.update(meta or {})
    vel, angvel = padded_motion(at, len(ids))
    return state_from_arrays(
        a_path, c_path, pos, radius, contacts, fn, dim=dim, box_lo=lo, box_hi=hi, periodic=periodic,
        perc_axes=perc, ids=ids, mass=mass, wall=wall, walls=walls, ft=ft, cpoint=cpoint, gravity=gravity,
        boundary_width=boundary_width, meta=full_meta, vel=vel, angvel=angvel)


_PLANE_RE = re.compile(r"^(?P<spec>[^@]+?)(?:@(?P<pos>[-+0-9.eE]+))?$")


def _wall_contacts(a_path, afr, wall_forces, walls, ids, pos, radius, mass, wall, contacts, fn, ft, cpoint, dim,
                   attractive):
    """Append the contacts of primitive ``store_force`` walls as contacts with virtual wall particles.

    Returns the extended ``ids, pos, radius, mass, wall, contacts, fn, ft, cpoint``, the per-wall record
    for the metadata and the number of attractive wall contacts (kept or dropped by ``attractive``).
    """
    from ._readers import add_wall, parse_wall_spec
    from ..state import AXIS_NAMES

    grain = wall < 0
    next_id = int(ids.max()) + 1
    add = dict(ids=[], pos=[], radius=[], mass=[], wall=[], contacts=[], fn=[], ft=[], cpoint=[])
    record, n_attr = {}, 0
    for fix_id, spec in wall_forces.items():
        m = _PLANE_RE.match(str(spec).strip())
        if not m:
            raise StateError(f"wall_forces: {fix_id}={spec!r}: expected AXIS SIDE, NAME:AXIS SIDE or NAME:AXIS SIDE@POS")
        w = parse_wall_spec(m.group("spec"))
        if w.axis >= dim:
            raise StateError(f"wall_forces: {fix_id}={spec}: axis {AXIS_NAMES[w.axis]} of a {dim}D state")
        names = [f"f_force_{str(fix_id).lower()}[{k}]" for k in (1, 2, 3)]
        F = dump_columns(afr, names)
        if F is None:
            raise StateError(f"{a_path}: no columns {' '.join(names)} for wall {fix_id} (dump the force that "
                             f"'fix {fix_id} ... wall/gran ... store_force yes' stores; columns found: "
                             f"{' '.join(afr.columns)})")
        if not np.all(np.isfinite(F)):
            k = int(np.flatnonzero(~np.isfinite(F).all(axis=1))[0])
            raise StateError(f"{a_path}: non-finite wall force {fix_id} on atom id {int(ids[k])}")
        touching = np.flatnonzero(np.any(F != 0, axis=1))
        not_grain = touching[~grain[touching]]
        if len(not_grain):
            raise StateError(f"{a_path}: atom id {int(ids[not_grain[0]])} is a wall particle (wall_types) but "
                             f"wall {fix_id} pushes it: a wall particle cannot touch a wall")
        k_wall = add_wall(walls, w)
        e = np.zeros(3)
        e[w.axis] = 1.0
        nvec = -w.side * e                        # the plane's normal, into the packing
        xa = pos[touching, w.axis]
        ra = radius[touching]
        if m.group("pos") is not None:
            plane = float(m.group("pos"))
            plane_from = "given"
        elif len(touching):
            plane = float(np.max(xa - ra)) if w.side < 0 else float(np.min(xa + ra))
            plane_from = "least-overlapping contact"
        else:
            plane, plane_from = None, "no contact"
        signed = F[touching] @ nvec               # > 0: pushes the atom away from the wall (repulsive)
        attr = np.flatnonzero(signed < 0)
        if len(attr) and attractive == "refuse":
            q = int(touching[attr[0]])
            raise StateError(f"{a_path}: {len(attr)} contact(s) with wall {fix_id} with an attractive normal force "
                             f"(first: atom {int(ids[q])}, {float(signed[attr[0]]):.6g}); use attractive='keep' or 'drop'")
        keep = np.ones(len(touching), bool)
        if attractive == "drop":
            keep[attr] = False
        n_attr += len(attr)
        touching, signed, Fk = touching[keep], signed[keep], F[touching][keep]
        c = pos[touching].copy()
        if len(touching):
            c[:, w.axis] = plane
        vpos = 2.0 * c - pos[touching]
        nv = len(touching)
        vids = next_id + np.arange(nv, dtype=np.int64)
        next_id += nv
        add["ids"].append(vids)
        add["pos"].append(vpos)
        add["radius"].append(radius[touching])
        add["mass"].append(mass[touching])
        add["wall"].append(np.full(nv, k_wall, dtype=np.int64))
        add["contacts"].append(np.column_stack([ids[touching], vids]))
        add["fn"].append(np.abs(signed))
        add["ft"].append(Fk - signed[:, None] * nvec)
        add["cpoint"].append(c)
        record[str(fix_id)] = {"wall": walls[k_wall].name, "spec": wall_text(w), "contacts": int(nv),
                               "plane": plane, "plane_from": plane_from, "attractive": int(len(attr))}
    cat = {k: np.concatenate(v) if v else None for k, v in add.items()}
    if cat["ids"] is None or not len(cat["ids"]):
        return ids, pos, radius, mass, wall, contacts, fn, ft, cpoint, record, n_attr
    return (np.concatenate([ids, cat["ids"]]), np.vstack([pos, cat["pos"]]), np.concatenate([radius, cat["radius"]]),
            np.concatenate([mass, cat["mass"]]), np.concatenate([wall, cat["wall"]]),
            np.vstack([contacts, cat["contacts"]]), np.concatenate([fn, cat["fn"]]), np.vstack([ft, cat["ft"]]),
            np.vstack([cpoint, cat["cpoint"]]), record, n_attr)


def _mesh_contacts(w_path, afr, keywords, history, wall_meshes, walls, ids, pos, radius, mass, wall, contacts, fn,
                   ft, cpoint, dim, attractive, n_real):
    """Append the contacts of a dump local of ``compute wall/gran/local`` as contacts with virtual wall particles."""
    from ._readers import add_wall, parse_wall_spec
    from .lammps import read_dump
    from ..state import AXIS_NAMES

    layout = contact_columns(keywords, history)
    for need in ("pos", "id"):
        if need not in layout:
            raise StateError(f"wall keywords: {need!r} is required for a compute wall/gran/local dump "
                             "(pos: the contact point; id: mesh, triangle, atom)")
    if "force" not in layout and "force_normal" not in layout:
        raise StateError("wall keywords: 'force' or 'force_normal' is required")
    ncol = sum(w for _, w in layout.values())
    frames = read_dump(w_path, "ENTRIES")
    steps = [fr.timestep for fr in frames]
    wfr = next((fr for fr in frames if fr.timestep == afr.timestep), None)
    if wfr is None:
        raise StateError(f"{w_path}: no snapshot at timestep {afr.timestep} of the atom dump (found {steps[:5]})")
    if len(wfr.columns) != ncol:
        raise StateError(f"{w_path}: {len(wfr.columns)} columns, the keywords "
                         f"{' '.join(k for k in KEYWORD_ORDER if k in layout)} give {ncol} (--wall-keywords)")
    data = wfr.data

    def block(k):
        q, w = layout[k]
        return data[:, q:q + w]

    c = block("pos")[:, 0:3].copy()
    idb = block("id")
    mesh = as_ids(idb[:, 0], w_path, "id (mesh)")
    atom = as_ids(idb[:, 2], w_path, "id (atom)")
    order = np.argsort(ids[:n_real])
    where = np.searchsorted(ids[:n_real][order], atom)
    bad = (where >= n_real) | (ids[:n_real][order][np.minimum(where, n_real - 1)] != atom)
    if np.any(bad):
        raise StateError(f"{w_path}: {int(bad.sum())} wall contact(s) name atom ids missing from the atom dump "
                         f"(first: id {int(atom[bad][0])})")
    rows = order[where]
    if np.any(wall[rows] >= 0):
        raise StateError(f"{w_path}: atom id {int(atom[wall[rows] >= 0][0])} is a wall particle (wall_types) but "
                         "touches a mesh wall")
    branch = pos[rows] - c                       # from the contact point to the centre: into the packing
    dist = np.linalg.norm(branch[:, :dim], axis=1)
    if np.any(dist <= 0):
        raise StateError(f"{w_path}: atom id {int(atom[np.argmin(dist)])} has its centre on its wall contact point")
    nvec = branch / dist[:, None]
    if "force" in layout:
        F = block("force")
        signed = np.sum(F * nvec, axis=1)
        ftv = block("force_tangential").copy() if "force_tangential" in layout else F - signed[:, None] * nvec
    else:
        fnv = block("force_normal")
        signed = np.sum(fnv * nvec, axis=1)
        ftv = block("force_tangential").copy() if "force_tangential" in layout else np.zeros((len(rows), 3))
    given = {int(k): parse_wall_spec(v) for k, v in (wall_meshes or {}).items()}
    kwall = np.empty(len(rows), dtype=np.int64)
    for q in range(len(rows)):
        m = int(mesh[q])
        if m in given:
            kwall[q] = add_wall(walls, given[m])
            continue
        a = int(np.argmax(np.abs(nvec[q, :dim])))
        if abs(nvec[q, a]) < 1 - 1e-6:
            raise StateError(f"{w_path}: the wall contact of atom id {int(atom[q])} (mesh {m}, triangle "
                             f"{int(idb[q, 1])}) has a normal {np.round(nvec[q], 6).tolist()} along no axis: give "
                             f"the mesh's wall (wall_meshes={{{m}: 'z-'}}, CLI --wall-mesh {m}=z-)")
        side = -1 if nvec[q, a] > 0 else 1        # normal into the packing +a: the wall bounds the - side
        kwall[q] = add_wall(walls, parse_wall_spec(f"{AXIS_NAMES[a]}{'-' if side < 0 else '+'}"))
    attr = np.flatnonzero(signed < 0)
    if len(attr) and attractive == "refuse":
        raise StateError(f"{w_path}: {len(attr)} wall contact(s) with an attractive normal force (first: atom "
                         f"{int(atom[attr[0]])}); use attractive='keep' or 'drop'")
    keep = np.ones(len(rows), bool)
    if attractive == "drop":
        keep[attr] = False
    rows, c, signed, ftv, kwall, nvec = rows[keep], c[keep], signed[keep], ftv[keep], kwall[keep], nvec[keep]
    nv = len(rows)
    vids = int(ids.max()) + 1 + np.arange(nv, dtype=np.int64)
    counts = {walls[k].name: int(np.count_nonzero(kwall == k)) for k in sorted(set(kwall.tolist()))}
    record = {"wall/gran/local": {"dump": w_path, "contacts": int(nv), "per_wall": counts,
                                  "attractive": int(len(attr))}}
    if not nv:
        return ids, pos, radius, mass, wall, contacts, fn, ft, cpoint, record, len(attr)
    return (np.concatenate([ids, vids]), np.vstack([pos, 2.0 * c - pos[rows]]), np.concatenate([radius, radius[rows]]),
            np.concatenate([mass, mass[rows]]), np.concatenate([wall, kwall]),
            np.vstack([contacts, np.column_stack([ids[rows], vids])]), np.concatenate([fn, np.abs(signed)]),
            np.vstack([ft, ftv]), np.vstack([cpoint, c]), record, len(attr))
