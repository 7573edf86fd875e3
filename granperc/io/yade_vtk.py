"""Read YADE VTKRecorder output (spheres ``.vtu`` + interactions ``.vtp``) as a :class:`~granperc.state.State`.

YADE's ``VTKRecorder(recorders=['spheres', 'intr', ...])`` writes, at one step,

* ``PREFIXspheres.ITER.vtu``: one point per sphere (centre, wrapped into a
  periodic cell), with point data ``radii`` and, when the ``ids``, ``mask``,
  ``clumpids`` recorders are on, ``id``, ``mask``, ``clumpId``;
* ``PREFIXintrs.ITER.vtp``: one point per body of the body container (all of
  them: spheres, clumps, facets..., in container order) and one line per real
  interaction between two of these points, with cell data ``forceN``
  (``normalForce . normal``, signed) and ``absForceT`` (``|shearForce|``
  component by component).

What this reader recovers: positions (``Float32`` in the files: about 7
significant digits), radii, ids (the ``id`` array; without it, the body's
place in the container, which is its id only when no body was ever erased),
the contacts between spheres and ``fn = |forceN|`` (the exporter's
``|normalForce|``), and walls from a point-data array (``wall_field``, default
``clumpId``) through ``wall_types``.

What it cannot recover, and what it does about it:

* the tangential force: VTKRecorder keeps ``|F_s|`` per component, not its
  sign, so ``ft`` is set to zero (``meta["yade_vtk"]["ft"]`` says so);
* the contact point (midpoint of the centres is used), masses (``(2 r)^3``),
  the box (the exporter's rule: walled axes enclose the wall spheres, other
  axes all spheres), gravity and periodicity;
* interactions are lines between *container places*: each line end is mapped
  to the sphere at exactly the same position (so a missing ``id`` array or
  erased bodies cannot mix bodies up); a line end with no sphere there
  (``skipNondynamic``, ``mask`` of the recorder, a non-sphere body with
  ``skipFacetIntr=False``) is refused, with the count of such lines;
* plane walls, facets and boxes: VTKRecorder leaves out their interactions
  with spheres (``skipFacetIntr=True``, its default) and the file does not
  say how many there were; every body of the container that is neither a
  recorded sphere nor a clump (``clumpId``) is named in a
  :class:`~granperc.io._readers.ReaderWarning` (and counted in
  ``meta["yade_vtk"]["non_sphere_bodies"]``): the state lacks those wall
  contacts, never silently;
* an axis walled on one side only (a floor) is bounded on the other by the
  spheres (their extreme ``x + r``), not by the wall spheres;
* a periodic interaction crossing the cell is recorded as two values and two
  extra points, and its lines are never stored (VTKRecorder bug): the values
  no longer match the lines, so such a file is refused in one line.

The XML is parsed here (``xml.etree`` for the header, base64/zlib/raw appended
data by hand), so reading needs neither VTK nor YADE.
"""

from __future__ import annotations

import base64
import os
import re
import xml.etree.ElementTree as ET
import zlib
from typing import Mapping, Optional, Sequence

import numpy as np

from ._readers import add_wall, as_ids, parse_wall_spec, percolation_axes, require_file, state_from_arrays, wall_text
from ..errors import StateError
from ..state import State

__all__ = ["read_yade_vtk", "read_vtk_xml"]

_NP_TYPES = {"Float32": "f4", "Float64": "f8", "Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2",
             "Int32": "i4", "UInt32": "u4", "Int64": "i8", "UInt64": "u8"}


class _VtkArrays:
    """Arrays of one VTK XML piece: ``point_data``, ``cell_data``, ``points``, ``cells`` (name -> array)."""

    def __init__(self):
        self.point_data, self.cell_data, self.cells, self.counts = {}, {}, {}, {}
        self.points = None


def read_vtk_xml(path) -> _VtkArrays:
    """Parse a VTK XML ``.vtu``/``.vtp`` file (one piece; ascii, binary or appended; zlib or uncompressed)."""
    path = require_file(path, "is a directory, expected a VTK XML file")
    with open(path, "rb") as fh:
        raw = fh.read()
    at = raw.find(b"<AppendedData")
    head = raw if at < 0 else raw[:at] + b"</VTKFile>"
    try:
        root = ET.fromstring(head)
    except ET.ParseError as exc:
        raise StateError(f"{path}: not a VTK XML file ({exc})") from None
    if root.tag != "VTKFile":
        raise StateError(f"{path}: not a VTK XML file (root element {root.tag!r})")
    appended = b""
    app_encoding = None
    if at >= 0:
        m = re.match(rb"<AppendedData[^>]*encoding=\"(\w+)\"[^>]*>\s*_", raw[at:])
        if not m:
            raise StateError(f"{path}: malformed AppendedData section")
        app_encoding = m.group(1).decode()
        appended = raw[at + m.end():]
        if app_encoding == "base64":
            end = appended.find(b"<")
            appended = appended[:end if end >= 0 else len(appended)].strip()
    htype = {"UInt32": "<u4", "UInt64": "<u8"}.get(root.get("header_type", "UInt32"))
    if htype is None:
        raise StateError(f"{path}: unknown header_type {root.get('header_type')!r}")
    if root.get("byte_order", "LittleEndian") != "LittleEndian":
        htype = ">" + htype[1:]
    compressor = root.get("compressor", "")
    if compressor and compressor != "vtkZLibDataCompressor":
        raise StateError(f"{path}: compressor {compressor!r} not supported (only vtkZLibDataCompressor)")
    big = root.get("byte_order", "LittleEndian") != "LittleEndian"
    pieces = root.findall("./*/Piece")
    if len(pieces) != 1:
        raise StateError(f"{path}: expected one Piece, found {len(pieces)} (a parallel or multiblock file?)")
    piece = pieces[0]
    out = _VtkArrays()
    for k in ("NumberOfPoints", "NumberOfCells", "NumberOfLines", "NumberOfVerts"):
        if piece.get(k) is not None:
            out.counts[k] = int(piece.get(k))
    for section in piece:
        for da in section.iter("DataArray"):
            arr = _decode(path, da, appended, app_encoding, htype, bool(compressor), big)
            name = da.get("Name", "")
            if section.tag == "PointData":
                out.point_data[name] = arr
            elif section.tag == "CellData":
                out.cell_data[name] = arr
            elif section.tag == "Points":
                out.points = arr
            else:
                out.cells[f"{section.tag}/{name}"] = arr
    return out


def _decode(path, da, appended, app_encoding, htype, compressed, big):
    name = da.get("Name", "?")
    typ = _NP_TYPES.get(da.get("type", ""))
    if typ is None:
        raise StateError(f"{path}: DataArray {name!r} has unsupported type {da.get('type')!r}")
    dtype = np.dtype((">" if big else "<") + typ)
    ncomp = int(da.get("NumberOfComponents", "1"))
    fmt = da.get("format", "ascii")
    try:
        if fmt == "ascii":
            vals = np.array((da.text or "").split(), dtype=np.float64)
        elif fmt == "binary":
            vals = _binary_b64_appended("".join((da.text or "").split()).encode(), 0, htype, compressed, dtype)
        elif fmt == "appended":
            off = int(da.get("offset", "0"))
            if app_encoding == "base64":
                vals = _binary_b64_appended(appended, off, htype, compressed, dtype)
            else:
                vals = _binary(appended[off:], htype, compressed, dtype)
        else:
            raise StateError(f"{path}: DataArray {name!r} has unknown format {fmt!r}")
    except StateError:
        raise
    except (ValueError, zlib.error, IndexError, TypeError) as exc:
        raise StateError(f"{path}: DataArray {name!r} is damaged ({type(exc).__name__}: {exc})") from None
    vals = np.asarray(vals, dtype=np.float64)
    if ncomp > 1:
        if vals.size % ncomp:
            raise StateError(f"{path}: DataArray {name!r}: {vals.size} values are not a multiple of "
                             f"{ncomp} components")
        vals = vals.reshape(-1, ncomp)
    return vals


def _binary(buf, htype, compressed, dtype):
    """Header + data of one array of raw appended bytes."""
    hs = np.dtype(htype).itemsize
    if not compressed:
        n = int(np.frombuffer(buf[:hs], htype)[0])
        return np.frombuffer(buf[hs:hs + n], dtype)
    nb, _bs, _last = (int(v) for v in np.frombuffer(buf[:3 * hs], htype))
    sizes = np.frombuffer(buf[3 * hs:(3 + nb) * hs], htype).astype(np.int64)
    pos = (3 + nb) * hs
    data = b"".join(zlib.decompress(buf[pos + a:pos + a + s])
                    for a, s in zip(np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int), sizes))
    return np.frombuffer(data, dtype)


def _b64len(nbytes):
    return 4 * ((int(nbytes) + 2) // 3)


def _binary_b64_appended(text, off, htype, compressed, dtype):
    """One base64 array (appended or inline): compressed, header and data are separate chunks."""
    hs = np.dtype(htype).itemsize
    if not compressed:  # one chunk: byte count, then the data
        n = int(np.frombuffer(base64.b64decode(text[off:off + _b64len(hs)])[:hs], htype)[0])
        return np.frombuffer(base64.b64decode(text[off:off + _b64len(hs + n)])[hs:hs + n], dtype)
    first = base64.b64decode(text[off:off + _b64len(3 * hs)])
    nb = int(np.frombuffer(first[:hs], htype)[0])
    hlen = _b64len((3 + nb) * hs)
    hdr = base64.b64decode(text[off:off + hlen])
    sizes = np.frombuffer(hdr[3 * hs:(3 + nb) * hs], htype).astype(np.int64)
    total = int(sizes.sum())
    blob = base64.b64decode(text[off + hlen:off + hlen + _b64len(total)])[:total]
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
    return np.frombuffer(b"".join(zlib.decompress(blob[a:a + s]) for a, s in zip(starts, sizes)), dtype)


# ------------------------------------------------------------------ reader
def read_yade_vtk(
    spheres_vtu,
    intrs_vtp,
    *,
    wall_types: Optional[Mapping] = None,
    wall_field: str = "clumpId",
    perc_axes=None,
    dim: Optional[int] = None,
    box_lo: Optional[Sequence[Optional[float]]] = None,
    box_hi: Optional[Sequence[Optional[float]]] = None,
    gravity: Sequence[float] = (0.0, 0.0, 0.0),
    boundary_width: float = 1.0,
    meta: Optional[dict] = None,
) -> State:
    """Build a :class:`State` from one step of YADE VTKRecorder output.

    Parameters
    ----------
    spheres_vtu, intrs_vtp : str or os.PathLike
        ``PREFIXspheres.ITER.vtu`` and ``PREFIXintrs.ITER.vtp`` of the same step.
    wall_types : mapping {value: spec}, optional
        Spheres whose ``wall_field`` array has ``value`` are wall particles of
        the wall ``spec`` (``"y-"``, ``"bottom:y-"``, as in
        :func:`granperc.io.lammps.parse_wall_spec`). With yadescripts walls (one
        clump per wall) the clump ids: ``{clump_id: "y-", ...}``.
    wall_field : str
        Point-data array naming the walls: ``clumpId`` (recorder ``clumpids``,
        default), ``mask`` (recorder ``mask``) or ``id``.
    perc_axes, dim, gravity, boundary_width :
        As :func:`granperc.io.lammps.read_lammps` (dim: 2 when all z are equal).
    box_lo, box_hi : sequence of 3 (float or None), optional
        Box bounds; a None entry is computed (walled axes enclose the wall
        spheres, others all spheres: :func:`yadescripts.snapshot.export_state`'s rule).
    meta : dict, optional
        Extra metadata merged into ``State.meta``.

    Raises
    ------
    StateError
        One line naming the file: not VTK, missing ``radii`` or ``forceN``,
        force values that do not match the lines (a periodic interaction), a
        line end that is no recorded sphere, duplicate ids, bad wall specs.
    """
    s_path, i_path = os.fspath(spheres_vtu), os.fspath(intrs_vtp)
    sph = read_vtk_xml(s_path)
    itr = read_vtk_xml(i_path)
    if sph.points is None or "radii" not in sph.point_data:
        raise StateError(f"{s_path}: not a VTKRecorder spheres file (no Points or no 'radii' array; "
                         f"arrays found: {' '.join(sph.point_data) or 'none'})")
    if itr.points is None or "Lines/connectivity" not in itr.cells:
        raise StateError(f"{i_path}: not a VTKRecorder interactions file (no Points or no Lines)")
    if "forceN" not in itr.cell_data:
        raise StateError(f"{i_path}: no 'forceN' cell data (arrays found: {' '.join(itr.cell_data) or 'none'})")
    pos = np.asarray(sph.points, dtype=np.float64).reshape(-1, 3)
    n = len(pos)
    radius = sph.point_data["radii"].reshape(-1)
    if len(radius) != n:
        raise StateError(f"{s_path}: {len(radius)} radii for {n} spheres")
    conn = itr.cells["Lines/connectivity"].astype(np.int64).reshape(-1)
    offs = itr.cells["Lines/offsets"].astype(np.int64).reshape(-1)
    n_lines = len(offs)
    forceN = itr.cell_data["forceN"].reshape(-1)
    if len(forceN) != n_lines:
        raise StateError(
            f"{i_path}: {len(forceN)} forceN values for {n_lines} interaction lines: VTKRecorder records an "
            "interaction across a periodic boundary twice without its lines, so the forces cannot be matched "
            "to contacts (periodic scenes cannot be read from VTK; export the state with yadescripts.snapshot)")
    if n_lines and (np.any(np.diff(np.concatenate([[0], offs])) != 2) or len(conn) != 2 * n_lines):
        raise StateError(f"{i_path}: interaction cells are not two-point lines")
    ends = conn.reshape(-1, 2)
    ipts = np.asarray(itr.points, dtype=np.float64).reshape(-1, 3)
    if n_lines and (ends.min() < 0 or ends.max() >= len(ipts)):
        raise StateError(f"{i_path}: a line refers to point {int(ends.max())} of {len(ipts)}")

    # line ends -> spheres, by exact position (both files hold the same float32 centres)
    key = {tuple(p): k for k, p in enumerate(pos.tolist())}
    if len(key) != n:
        raise StateError(f"{s_path}: two spheres have the same centre")
    used = np.unique(ends.reshape(-1))
    where = {}
    for q in used.tolist():
        k = key.get(tuple(ipts[q].tolist()))
        if k is None:
            bad = [a for a in used.tolist() if tuple(ipts[a].tolist()) not in key]
            n_bad = int(np.count_nonzero(np.isin(ends, bad).any(axis=1)))
            raise StateError(
                f"{i_path}: interaction line end {q} (body at {np.round(ipts[q], 6).tolist()}) is not a sphere of "
                f"{s_path} (recorded with skipNondynamic or a mask, or a non-sphere body: a Wall, Facet or Box "
                f"with skipFacetIntr=False); {n_bad} of {n_lines} interaction lines end on {len(bad)} such "
                f"bod{'y' if len(bad) == 1 else 'ies'} (places {', '.join(map(str, bad[:8]))}"
                f"{', ...' if len(bad) > 8 else ''}): VTK has no contact point or wall normal to place them, "
                "refused (export the state with yadescripts' exporter, which keeps wall contacts)")
        where[q] = k
    # bodies of the container that are no sphere and no clump: walls, facets, boxes, whose interactions with the
    # spheres VTKRecorder leaves out by default (skipFacetIntr=True): the state lacks them; say so by name
    clump_ids = set()
    if "clumpId" in sph.point_data:
        clump_ids = {int(v) for v in sph.point_data["clumpId"].reshape(-1).tolist() if v >= 0}
    others = [q for q in range(len(ipts)) if tuple(ipts[q].tolist()) not in key and q not in clump_ids]
    if others:
        import warnings

        from ._readers import ReaderWarning

        shown = "; ".join(f"place {q} at {np.round(ipts[q], 6).tolist()}" for q in others[:6])
        warnings.warn(ReaderWarning(
            f"{i_path}: {len(others)} bod{'y of the scene is' if len(others) == 1 else 'ies of the scene are'} neither "
            f"spheres of "
            f"{s_path} nor clumps ({shown}{'; ...' if len(others) > 6 else ''}): Walls, Facets or Boxes, whose "
            "interactions with the spheres VTKRecorder leaves out (skipFacetIntr=True, the default), so the "
            "state lacks those wall contacts (Z, stress and percolation without them; the file does not say how "
            "many); export with yadescripts' exporter to keep them" + ("" if "clumpId" in sph.point_data else
                                                                       " (record 'clumpids' to tell clumps apart)")),
            stacklevel=2)
    ci = np.array([[where[a], where[b]] for a, b in ends.tolist()], dtype=np.int64).reshape(-1, 2)

    if "id" in sph.point_data:
        ids_f = sph.point_data["id"].reshape(-1)
        ids = as_ids(ids_f, s_path, "id")
        id_from = "id array"
        mismatch = [q for q, k in where.items() if q != ids[k]]
    else:
        # container place of each sphere: the intr point at its position (every sphere in a contact has one)
        ids = np.full(n, -1, dtype=np.int64)
        for q, k in where.items():
            ids[k] = q
        free = np.flatnonzero(ids < 0)
        ids[free] = len(ipts) + np.arange(len(free))
        id_from = "container order (no 'id' array: ids of spheres without contacts are made up)"
        mismatch = []
    if len(np.unique(ids)) != n:
        raise StateError(f"{s_path}: sphere ids are not unique")

    # walls
    walls, wall = [], np.full(n, -1, dtype=np.int64)
    if wall_types:
        if wall_field not in sph.point_data:
            raise StateError(f"{s_path}: wall_types given but no {wall_field!r} array (arrays found: "
                             f"{' '.join(sph.point_data)}; record it: recorders 'clumpids', 'mask' or 'ids')")
        field = sph.point_data[wall_field].reshape(-1)
        for value, spec in wall_types.items():
            k = add_wall(walls, parse_wall_spec(spec))
            sel = field == float(value)
            if not np.any(sel):
                raise StateError(f"{s_path}: no sphere has {wall_field} = {value} (values present: "
                                 f"{', '.join(str(int(v)) for v in np.unique(field)[:12])})")
            wall[sel] = k

    # contacts (wall-wall lines kept, as the exporter keeps them; the analysis ignores them)
    fn = np.abs(forceN)
    contacts = ids[ci]

    if dim is None:
        scale = max(float(np.mean(radius)), 1e-300)
        dim = 2 if np.ptp(pos[:, 2]) <= 1e-6 * scale else 3
    dim = int(dim)
    if dim == 2:
        pos[:, 2] = pos[0, 2]
    lo, hi = np.full(3, np.nan), np.full(3, np.nan)
    for a in range(3):
        on = np.zeros(n, bool)
        sides = set()
        for k, w in enumerate(walls):
            if w.axis == a:
                on |= wall == k
                sides.add(w.side)
        sel = on if on.any() else np.ones(n, bool)
        lo[a], hi[a] = np.min(pos[sel, a] - radius[sel]), np.max(pos[sel, a] + radius[sel])
        if sides == {-1}:      # a floor only: the other side is bounded by the spheres (a free surface)
            hi[a] = np.max(pos[:, a] + radius)
        elif sides == {1}:
            lo[a] = np.min(pos[:, a] - radius)
    for user, arr in ((box_lo, lo), (box_hi, hi)):
        if user is not None:
            for a, v in enumerate(user):
                if v is not None:
                    arr[a] = float(v)
    perc = percolation_axes(perc_axes, walls, dim, "perc_axes='y', CLI --perc-axes y")
    info = {
        "spheres": s_path, "intrs": i_path, "ids_from": id_from,
        "ids_not_container_order": len(mismatch),
        "ft": "absent: VTKRecorder stores |shearForce| per component (sign lost); set to 0",
        "cpoint": "midpoint of the centres (not recorded)", "positions": "float32 in the files",
        "fn": "|forceN| (forceN = normalForce . normal, signed in the file)",
        "negative_forceN": int(np.count_nonzero(forceN < 0)),
        "non_sphere_bodies": len(others), "non_sphere_places": others[:100],
        "wall_field": wall_field if wall_types else None,
        "wall_types": {str(v): wall_text(parse_wall_spec(spec)) for v, spec in (wall_types or {}).items()},
    }
    full_meta = {"source": "yade-vtk", "yade_vtk": info}
    full_meta.update(meta or {})
    return state_from_arrays(i_path, i_path, pos, radius, contacts, fn, dim=dim, box_lo=lo, box_hi=hi,
                             perc_axes=perc, ids=ids, wall=wall, walls=walls, ft=np.zeros((len(fn), 3)),
                             gravity=gravity, boundary_width=boundary_width, meta=full_meta)
