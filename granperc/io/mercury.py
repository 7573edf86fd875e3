"""Read (and write) MercuryDPM ``.data`` + ``.fstat`` output as a :class:`~granperc.state.State`.

Layouts followed (MercuryDPM's source, ``DPMBase::outputXBallsData``,
``DPMBase::readNextDataFile`` formats 14 and 8, ``DPMBase::writeFstatHeader``,
``BaseInteraction::writeToFStat``, ``DPMBase::readNextFStatFile``; its
documentation page "Understanding the output files" gives the 2D columns as
x, z where the code writes x, y):

``.data``, one snapshot after the other::

    3D:  N time xmin ymin zmin xmax ymax zmax
         x y z vx vy vz rad q1 q2 q3 omex omey omez info      (N lines)
    2D:  N time xmin ymin xmax ymax
         x y vx vy rad q omez info                            (N lines)

``info`` is the species index by default. A particle's number is its line
in the snapshot (0-based): the ids of the state.

``.fstat``, one snapshot after the other::

    # time version            (version 1: c is the contact point; 0: the centre)
    # xmin ymin zmin xmax ymax zmax
    # rmin rmax 0 0 0 0
    time i j cx cy cz delta deltat fn ft nx ny nz tx ty tz    (one line per contact and side)

``j < 0`` is a wall: wall index ``-j - 1``. A particle pair is written twice
(``i j`` and ``j i`` with ``n``, ``t`` reversed), once when one of the two is
fixed (only the free side writes), so the reader keeps the first line of each
pair. ``fn`` is the normal force on ``i`` along ``n`` (> 0 repulsive), ``ft``
the magnitude of the tangential force and ``t`` its direction: ``ft_vector =
ft t`` on ``i``. Lines may carry extra columns (ignored, as MercuryDPM does).

Walls. MercuryDPM walls are usually infinite walls (``j < 0``), not
particles. granperc needs wall *particles* (paths end on them), so every
wall contact becomes one fixed **virtual wall particle**: the mirror image of
the particle through the contact point (position ``2 c - x_i``, radius
``r_i``, id ``N + k``), in contact with the particle at ``c`` with the
contact's forces. The branch vector of that contact points along the contact
normal, so linearity at the wall is measured as for a wall particle, and a
contact touches the wall exactly when MercuryDPM says so. Each wall index
becomes one granperc wall; which side of which axis it bounds is given by
``wall_types={-1: "z-", ...}`` (the fstat's negative number), or inferred
when its contact normals are all along one axis (side: where the contact
points lie relative to the particles). Fixed particles (a rough base) are
walls through their species: ``wall_types={2: "z-"}`` makes every particle
with ``info == 2`` a wall particle.

Not in the files: masses (``(2 r)^3``, the granperc convention), periodicity
(``periodic=``), gravity; a contact with a periodic ghost (an index >= N) is
refused.
"""

from __future__ import annotations

import os
from typing import Dict, Mapping, Optional, Sequence

import numpy as np

from ._readers import (add_wall, as_ids, parse_axes, parse_wall_spec, percolation_axes, require_file,
                       state_from_arrays, wall_text)
from ..errors import StateError
from ..state import State, Wall

__all__ = ["read_mercury", "write_mercury", "read_data", "read_fstat"]


# ---------------------------------------------------------------- parsing
def _lines(path):
    path = require_file(path, "is a directory")
    try:
        with open(path) as fh:
            return fh.read().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise StateError(f"{path}: cannot read as text ({exc})") from None


def _floats(path, lineno, text):
    try:
        return [float(v) for v in text.split()]
    except ValueError:
        raise StateError(f"{path}: line {lineno}: non-numeric value in {text[:60]!r}") from None


def read_data(path) -> list:
    """Snapshots of a ``.data`` file: list of dicts ``time``, ``dim``, ``lo``, ``hi`` ((3,)), ``rows`` ((N, 14|8))."""
    path = os.fspath(path)
    lines = _lines(path)
    snaps, k = [], 0
    while k < len(lines):
        if not lines[k].strip():
            k += 1
            continue
        head = _floats(path, k + 1, lines[k])
        if len(head) not in (6, 8) or head[0] != int(head[0]) or head[0] < 0:
            raise StateError(f"{path}: line {k + 1}: expected a MercuryDPM .data header 'N time xmin ymin [zmin] "
                             f"xmax ymax [zmax]' (6 or 8 numbers), got {lines[k][:60]!r}")
        n, dim = int(head[0]), 3 if len(head) == 8 else 2
        width = 14 if dim == 3 else 8
        block = lines[k + 1:k + 1 + n]
        if len(block) < n:
            raise StateError(f"{path}: truncated: the snapshot at time {head[1]:g} announces {n} particles, "
                             f"the file ends after {len(block)}")
        rows = []
        for q, s in enumerate(block):
            v = _floats(path, k + 2 + q, s)
            if len(v) != width:
                raise StateError(f"{path}: line {k + 2 + q}: expected {width} columns ({dim}D .data), found {len(v)}")
            rows.append(v)
        if dim == 3:
            lo, hi = np.array(head[2:5]), np.array(head[5:8])
        else:
            lo, hi = np.array([head[2], head[3], 0.0]), np.array([head[4], head[5], 0.0])
        snaps.append(dict(time=head[1], dim=dim, lo=lo, hi=hi, rows=np.array(rows, dtype=float).reshape(n, width)))
        k += 1 + n
    if not snaps:
        raise StateError(f"{path}: empty (no MercuryDPM .data snapshot)")
    return snaps


def read_fstat(path) -> list:
    """Snapshots of a ``.fstat`` file: list of dicts ``time``, ``version``, ``rows`` ((M, 16))."""
    path = os.fspath(path)
    lines = _lines(path)
    snaps, k = [], 0
    while k < len(lines):
        s = lines[k].strip()
        if not s:
            k += 1
            continue
        if not s.startswith("#"):
            raise StateError(f"{path}: line {k + 1}: expected a '# time version' header line, got {s[:60]!r} "
                             "(not a MercuryDPM .fstat file?)")
        head = _floats(path, k + 1, s[1:])
        if len(head) < 1:
            raise StateError(f"{path}: line {k + 1}: the header line holds no time")
        if k + 2 >= len(lines) or not lines[k + 1].lstrip().startswith("#") or not lines[k + 2].lstrip().startswith("#"):
            raise StateError(f"{path}: line {k + 1}: a snapshot starts with three '#' lines")
        k += 3
        rows = []
        while k < len(lines) and not lines[k].lstrip().startswith("#"):
            if lines[k].strip():
                v = _floats(path, k + 1, lines[k])
                if len(v) < 16:
                    raise StateError(f"{path}: line {k + 1}: expected 16 columns 'time i j cx cy cz delta deltat fn "
                                     f"ft nx ny nz tx ty tz', found {len(v)}")
                rows.append(v[:16])
            k += 1
        snaps.append(dict(time=head[0], version=int(head[1]) if len(head) > 1 else None,
                          rows=np.array(rows, dtype=float).reshape(-1, 16)))
    if not snaps:
        raise StateError(f"{path}: empty (no MercuryDPM .fstat snapshot)")
    return snaps


# ------------------------------------------------------------------ reader
def read_mercury(
    data_file,
    fstat_file,
    *,
    wall_types: Optional[Mapping] = None,
    perc_axes=None,
    periodic=None,
    time: Optional[float] = None,
    gravity: Sequence[float] = (0.0, 0.0, 0.0),
    boundary_width: float = 1.0,
    meta: Optional[dict] = None,
) -> State:
    """Build a :class:`State` from a MercuryDPM ``.data`` and ``.fstat`` of the same time.

    Parameters
    ----------
    data_file, fstat_file : str or os.PathLike
        The two files (layouts: module docstring).
    wall_types : mapping {int: spec}, optional
        ``-k`` (k >= 1): the infinite wall written as ``j = -k`` in the fstat
        (wall index k - 1); ``s >= 0``: the particles of species (``info``)
        ``s`` are wall particles. Spec as :func:`granperc.io.lammps.parse_wall_spec`.
        Infinite walls not given are inferred (module docstring).
    perc_axes : optional
        Default: the axes with walls on both sides.
    periodic : str or sequence of int, optional
        Periodic axes (not in the files), e.g. ``"x"``.
    time : float, optional
        Snapshot to read (default: the last of the .data; the .fstat must have
        one at the same time, or a single snapshot).
    gravity, boundary_width, meta :
        As :func:`granperc.io.lammps.read_lammps`.

    Raises
    ------
    StateError
        One line naming the file: not a .data / .fstat, truncated snapshot,
        wrong column count, times that differ, a contact with an unknown
        particle, a wall that cannot be inferred, bad wall specs.
    """
    d_path, f_path = os.fspath(data_file), os.fspath(fstat_file)
    dsnaps = read_data(d_path)
    fsnaps = read_fstat(f_path)
    if time is None:
        ds = dsnaps[-1]
    else:
        match = [s for s in dsnaps if s["time"] == float(time)]
        if not match:
            raise StateError(f"{d_path}: no snapshot at time {time} (found {[s['time'] for s in dsnaps][:5]})")
        ds = match[-1]
    if len(fsnaps) == 1:
        fs = fsnaps[0]
    else:
        match = [s for s in fsnaps if s["time"] == ds["time"]]
        if not match:
            raise StateError(f"{f_path}: no snapshot at time {ds['time']:.17g} of {d_path} "
                             f"(found {[s['time'] for s in fsnaps][:5]})")
        fs = match[-1]
    if fs["time"] != ds["time"]:
        raise StateError(f"times differ: {d_path} is at {ds['time']:.17g}, {f_path} at {fs['time']:.17g}")
    dim, rows = ds["dim"], ds["rows"]
    n = len(rows)
    if n == 0:
        raise StateError(f"{d_path}: the snapshot holds no particles")
    if dim == 3:
        pos, radius, info = rows[:, 0:3].copy(), rows[:, 6].copy(), rows[:, 13]
    else:
        pos = np.column_stack([rows[:, 0], rows[:, 1], np.zeros(n)])
        radius, info = rows[:, 4].copy(), rows[:, 7]
    per = np.zeros(3, bool)
    if periodic is not None:
        for a in parse_axes(periodic):
            per[a] = True

    c = fs["rows"]
    i_idx, j_idx = as_ids(c[:, 1], f_path, "i"), as_ids(c[:, 2], f_path, "j")
    bad = (i_idx < 0) | (i_idx >= n) | (j_idx >= n)
    if np.any(bad):
        q = int(np.flatnonzero(bad)[0])
        raise StateError(f"{f_path}: contact line {q + 1} names particle {int(i_idx[q])}-{int(j_idx[q])}, but "
                         f"{d_path} has {n} particles (0..{n - 1}; a periodic ghost?)")
    # first line of each particle pair; every wall line
    pair_seen, keep = set(), []
    for q, (a, b) in enumerate(zip(i_idx.tolist(), j_idx.tolist())):
        if b < 0:
            keep.append(q)
            continue
        key = (a, b) if a < b else (b, a)
        if key not in pair_seen:
            pair_seen.add(key)
            keep.append(q)
    c = c[keep]
    i_idx, j_idx = i_idx[keep], j_idx[keep]
    cp, fn, ftm, nrm, tan = c[:, 3:6], c[:, 8], c[:, 9], c[:, 10:13], c[:, 13:16]
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite value is named by the state's validation
        ftv = ftm[:, None] * tan

    # walls: species of fixed particles, then the infinite walls
    walls, wall = [], np.full(n, -1, dtype=np.int64)
    given = {}
    for t, spec in (wall_types or {}).items():
        try:
            t = int(t)
        except (TypeError, ValueError):
            raise StateError(f"wall_types: {t!r} is not an integer (species >= 0, or -k for fstat wall j = -k)") from None
        given[t] = parse_wall_spec(spec)

    for t, w in sorted(given.items()):  # species walls first, in species order (the writer's wall order)
        if t >= 0:
            sel = info == t
            if not np.any(sel):
                raise StateError(f"{d_path}: wall_types names species {t}, but no particle has it (species present: "
                                 f"{', '.join(str(int(v)) for v in np.unique(info)[:12])})")
            wall[sel] = add_wall(walls, w)
    wall_rows = np.flatnonzero(j_idx < 0)
    wall_of_contact = {}
    for jw in sorted(set(j_idx[wall_rows].tolist()), reverse=True):
        sel = wall_rows[j_idx[wall_rows] == jw]
        if jw in given:
            w = given[jw]
        else:
            w = _infer_wall(f_path, jw, pos[i_idx[sel]], cp[sel], nrm[sel], dim)
        wall_of_contact[jw] = add_wall(walls, w)
    unused = [t for t in given if t < 0 and t not in wall_of_contact]
    # a wall given but without contacts still exists (it bounds its side; nothing touches it)
    for t in unused:
        add_wall(walls, given[t])

    # virtual wall particles: mirror of the particle through the contact point
    nv = len(wall_rows)
    vpos = 2.0 * cp[wall_rows] - pos[i_idx[wall_rows]]
    vrad = radius[i_idx[wall_rows]]
    ids = np.arange(n + nv, dtype=np.int64)
    all_pos = np.vstack([pos, vpos]) if nv else pos
    if dim == 2 and nv:
        all_pos[n:, 2] = 0.0
    all_rad = np.concatenate([radius, vrad])
    all_wall = np.concatenate([wall, np.array([wall_of_contact[j] for j in j_idx[wall_rows].tolist()],
                                              dtype=np.int64)])
    jj = j_idx.copy()
    jj[wall_rows] = n + np.arange(nv)
    contacts = np.column_stack([i_idx, jj])
    perc = percolation_axes(perc_axes, walls, dim, "perc_axes='z', CLI --perc-axes z")
    info_meta = {
        "data": d_path, "fstat": f_path, "time": ds["time"], "fstat_version": fs["version"],
        "particles": n, "virtual_wall_particles": int(nv),
        "walls": {str(j): walls[k].name for j, k in wall_of_contact.items()},
        "species_walls": {str(t): wall_text(w) for t, w in given.items() if t >= 0},
        "mass_from": "(2 radius)^3",
    }
    full_meta = {"source": "mercury", "mercury": info_meta}
    full_meta.update(meta or {})
    return state_from_arrays(f_path, f_path, all_pos, all_rad, contacts, fn, dim=dim, box_lo=ds["lo"],
                             box_hi=ds["hi"], periodic=per, perc_axes=perc, ids=ids, wall=all_wall, walls=walls,
                             ft=ftv, cpoint=cp, gravity=gravity, boundary_width=boundary_width, meta=full_meta)


def _infer_wall(path, jw, xi, c, nrm, dim) -> Wall:
    """Axis and side of infinite wall ``jw`` from its contacts (normals along one axis)."""
    if len(nrm) == 0:
        raise StateError(f"{path}: wall {jw} has no contacts; give its side (wall_types={{{jw}: 'z-'}})")
    mean = np.abs(nrm[:, :dim]).mean(axis=0)
    axis = int(np.argmax(mean))
    if np.any(np.abs(nrm[:, axis]) < 1 - 1e-6):
        raise StateError(f"{path}: wall {jw} (j = {jw}) has contact normals that are not all along one axis; "
                         f"give its side (wall_types={{{jw}: 'z-'}}, CLI --wall-type {jw}=z-)")
    below = c[:, axis] < xi[:, axis]
    if np.all(below):
        side = -1
    elif not np.any(below):
        side = 1
    else:
        raise StateError(f"{path}: wall {jw}: its contact points lie on both sides of the particles; give its side "
                         f"(wall_types={{{jw}: 'z-'}})")
    return Wall(f"wall{-jw - 1}", axis, side)


# ------------------------------------------------------------------ writer
def write_mercury(state: State, data_path, fstat_path, time: float = 0.0) -> Dict[int, str]:
    """Write ``state`` as a MercuryDPM ``.data`` and ``.fstat`` (one snapshot each).

    Particles are written in state order (their number is their row: ids
    become 0..N-1); grains get species 0, the particles of wall ``k`` species
    ``k + 1`` and are fixed (so a grain-wall contact is written once, from the
    grain's side, and wall-wall contacts not at all). Velocities, angles and
    angular velocities are zero. Floats have 17 significant digits, so
    :func:`read_mercury` with the returned ``wall_types`` gives back the same
    positions, radii, walls, contacts (a contact whose first particle is a wall
    particle comes back reversed, with ``-ft``), fn and contact points; ``ft``
    is written as magnitude and direction, so it comes back to rounding.

    Returns
    -------
    dict
        ``wall_types`` for :func:`read_mercury` ({species: "name:axis side"}).
    """
    st = state
    n = st.n_particles
    species = np.where(st.wall < 0, 0, st.wall + 1).astype(np.int64)
    f = repr
    with open(data_path, "w") as fh:
        if st.dim == 3:
            fh.write(f"{n} {f(float(time))} " + " ".join(f(float(v)) for v in list(st.box_lo) + list(st.box_hi)) + "\n")
            for p, r, s in zip(st.pos.tolist(), st.radius.tolist(), species.tolist()):
                fh.write(f"{f(p[0])} {f(p[1])} {f(p[2])} 0 0 0 {f(r)} 0 0 0 0 0 0 {s}\n")
        else:
            b = [st.box_lo[0], st.box_lo[1], st.box_hi[0], st.box_hi[1]]
            fh.write(f"{n} {f(float(time))} " + " ".join(f(float(v)) for v in b) + "\n")
            for p, r, s in zip(st.pos.tolist(), st.radius.tolist(), species.tolist()):
                fh.write(f"{f(p[0])} {f(p[1])} 0 0 {f(r)} 0 0 {s}\n")
    ci = st.contact_index() if st.n_contacts else np.zeros((0, 2), dtype=np.int64)
    d = st.branch_vectors(ci) if st.n_contacts else np.zeros((0, 3))   # x_j - x_i
    dist = np.linalg.norm(d, axis=1)
    nji = -d / np.where(dist > 0, dist, 1.0)[:, None]                     # from j to i
    delta = st.radius[ci[:, 0]] + st.radius[ci[:, 1]] - dist if st.n_contacts else np.zeros(0)
    ftm = np.linalg.norm(st.ft, axis=1) if st.n_contacts else np.zeros(0)
    tdir = st.ft / np.where(ftm > 0, ftm, 1.0)[:, None] if st.n_contacts else np.zeros((0, 3))
    with open(fstat_path, "w") as fh:
        fh.write(f"# {f(float(time))} 1\n")
        fh.write("# " + " ".join(f(float(v)) for v in list(st.box_lo) + list(st.box_hi)) + "\n")
        fh.write(f"# {f(float(st.radius.min()))} {f(float(st.radius.max()))} 0 0 0 0\n")

        def line(a, b, k, sign):
            vec = " ".join(f(float(v)) for v in st.cpoint[k])
            nn = " ".join(f(float(sign * v)) for v in nji[k])
            tt = " ".join(f(float(sign * v)) for v in tdir[k])
            return (f"{f(float(time))} {a} {b} {vec} {f(float(delta[k]))} 0 {f(float(st.fn[k]))} "
                    f"{f(float(ftm[k]))} {nn} {tt}\n")

        for k, (a, b) in enumerate(ci.tolist()):
            wa, wb = st.wall[a] >= 0, st.wall[b] >= 0
            if wa and wb:
                continue
            if not wa:
                fh.write(line(a, b, k, 1.0))
            if not wb:
                fh.write(line(b, a, k, -1.0))
    return {k + 1: wall_text(w) for k, w in enumerate(st.walls)}
