"""File writers for 3D viewers: VTK XML PolyData and ParaView collections, HOOMD GSD frames, LAMMPS dumps, CSV.

Each writer takes arrays (or a table) and writes one format; it knows
nothing of the analysis (:class:`granperc.export.StateExport` builds the
arrays of a state and its clusters and calls these). Every file is written
to a temporary name, then renamed (:mod:`granperc.outputs`): a reader never
sees a half-written file. VTK and gsd are imported when a file of theirs is
written, so importing this module loads neither.

* :func:`write_vtp` / :func:`write_pvd`: a ``.vtp`` PolyData of points and
  line cells through VTK's own XML writer; a ``.pvd`` collection of several.
* :func:`gsd_box` / :func:`write_gsd`: a HOOMD box holding every particle;
  one GSD frame through the ``gsd`` package.
* :func:`dump_header` / :func:`write_dump`: a LAMMPS dump (atom or local)
  with floats of 17 significant digits.
* :func:`write_csv`: a pandas table as CSV with exact floats.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import GranpercError
from ..outputs import atomic_write, atomic_write_by_name, atomic_write_text

__all__ = ["vtk_modules", "gsd_hoomd", "write_vtp", "write_pvd", "gsd_box", "write_gsd", "dump_header",
           "write_dump", "write_rows", "write_csv"]


# --------------------------------------------------------------------- VTK
def vtk_modules():
    """VTK's data-model and XML-writer classes (``vtkmodules``, without the rendering modules).

    Raises
    ------
    GranpercError
        If VTK's Python module is not installed.
    """
    try:
        from types import SimpleNamespace

        from vtkmodules.vtkCommonCore import VTK_ID_TYPE, vtkPoints, vtkStringArray
        from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
        from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter
    except ImportError:
        raise GranpercError("--format vtk needs VTK's Python module (Debian: apt-get install python3-vtk9; "
                            "PyPI: vtk)") from None
    return SimpleNamespace(vtkPoints=vtkPoints, vtkStringArray=vtkStringArray, vtkCellArray=vtkCellArray,
                           vtkPolyData=vtkPolyData, vtkXMLPolyDataWriter=vtkXMLPolyDataWriter,
                           VTK_ID_TYPE=VTK_ID_TYPE)


def write_vtp(path, points, point_data, lines, cell_data, field_data) -> str:
    """Write one ``.vtp`` (VTK XML PolyData, zlib-compressed, raw appended) through VTK; return the path.

    Parameters
    ----------
    points : (P, 3) float64 array
        The points.
    point_data : dict
        {name: (P,) or (P, k) array, or a sequence of P str}, added in
        order; numeric arrays keep their dtype, str sequences become a
        ``vtkStringArray``.
    lines : (L, 2) int array
        The line cells, as pairs of point indices.
    cell_data : dict
        {name: (L,) or (L, k) array}, added in order.
    field_data : dict
        {name: str or number}, added in order (numbers as float64).
    """
    vtk = vtk_modules()
    from vtkmodules.util.numpy_support import numpy_to_vtk

    def arr(values, name):
        v = numpy_to_vtk(np.ascontiguousarray(values), deep=1)
        v.SetName(name)
        return v

    def strings(values, name):
        s = vtk.vtkStringArray()
        s.SetName(name)
        s.SetNumberOfValues(len(values))
        for k, text in enumerate(values):
            s.SetValue(k, text)
        return s

    poly = vtk.vtkPolyData()
    pts = vtk.vtkPoints()
    pts.SetData(arr(points, "Points"))
    poly.SetPoints(pts)
    pd_ = poly.GetPointData()
    for name, values in point_data.items():
        is_str = isinstance(values, np.ndarray) and values.dtype == object
        pd_.AddArray(strings(values, name) if is_str else arr(values, name))

    m = len(lines)
    conn = np.asarray(lines).reshape(-1).astype(np.int64)
    offsets = np.arange(0, 2 * m + 1, 2, dtype=np.int64)
    cells = vtk.vtkCellArray()
    cells.SetData(numpy_to_vtk(offsets, deep=1, array_type=vtk.VTK_ID_TYPE),
                  numpy_to_vtk(conn, deep=1, array_type=vtk.VTK_ID_TYPE))
    poly.SetLines(cells)
    cd = poly.GetCellData()
    for name, values in cell_data.items():
        cd.AddArray(arr(values, name))
    fd = poly.GetFieldData()
    for key, val in field_data.items():
        if isinstance(val, str):
            s = vtk.vtkStringArray()
            s.SetName(key)
            s.InsertNextValue(val)
            fd.AddArray(s)
        else:
            fd.AddArray(arr(np.array([val], dtype=np.float64), key))

    w = vtk.vtkXMLPolyDataWriter()
    w.SetInputData(poly)
    w.SetDataModeToAppended()
    w.EncodeAppendedDataOff()
    w.SetCompressorTypeToZLib()

    def write(tmp):
        w.SetFileName(tmp)
        if w.Write() != 1:
            raise GranpercError(f"{path}: VTK could not write the file")

    return atomic_write_by_name(path, write)


def write_pvd(path, entries) -> str:
    """Write a ParaView collection (``.pvd``) of ``entries`` [(time, file), ...]; return the path.

    ``file`` is written relative to the directory of ``path`` (ParaView
    resolves it there). ParaView opens the collection as one time series.
    """
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    base = os.path.dirname(os.path.abspath(path))
    for t, f in entries:
        rel = os.path.relpath(os.path.abspath(f), base)
        ET.SubElement(coll, "DataSet", timestep=repr(float(t)), group="", part="0", file=rel)
    ET.indent(root)
    text = '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
    return atomic_write_text(path, text)


# --------------------------------------------------------------------- GSD
def gsd_hoomd():
    """The ``gsd.hoomd`` module; GranpercError when the gsd package is not installed."""
    try:
        import gsd.hoomd
    except ImportError:
        raise GranpercError("--format gsd needs the gsd package (Debian: apt-get install python3-gsd; "
                            "PyPI: gsd)") from None
    return gsd.hoomd


def gsd_box(box_lo, box_hi, pos, radius, periodic, dim):
    """(centre (3,) float64, size (3,) float64, positions (N, 3) float32): a GSD box holding every particle.

    HOOMD's box is centred on the origin and needs -L/2 <= x < L/2 for
    every particle along each axis. Periodic axis: the period
    ``box_hi - box_lo``, centred on the cell, positions wrapped into it.
    Other axes: the union of the cell and every particle's extent (centre
    +- radius). 2D (``dim`` 2): Lz = 0 and z = 0. Positions are relative to
    ``centre`` and in float32, checked against the float32 box after
    rounding.
    """
    lo, hi = np.asarray(box_lo).astype(np.float64).copy(), np.asarray(box_hi).astype(np.float64).copy()
    pos = np.asarray(pos).astype(np.float64).copy()
    for ax in range(dim):
        if periodic[ax]:
            length = hi[ax] - lo[ax]
            pos[:, ax] = lo[ax] + np.mod(pos[:, ax] - lo[ax], length)
        elif len(pos):
            lo[ax] = min(lo[ax], float(np.min(pos[:, ax] - radius)))
            hi[ax] = max(hi[ax], float(np.max(pos[:, ax] + radius)))
    centre = 0.5 * (lo + hi)
    size = hi - lo
    if dim == 2:
        size[2] = 0.0
    rel = pos - centre
    if dim == 2:
        rel[:, 2] = 0.0
    out = rel.astype(np.float32)
    half = 0.5 * size.astype(np.float32)
    for ax in range(dim):
        # float32 rounding may put a wrapped position on +L/2 or a walled one past it: fold or clip
        top = out[:, ax] >= half[ax]
        if periodic[ax]:
            out[top, ax] -= np.float32(size[ax])
        else:
            out[top, ax] = np.nextafter(half[ax], np.float32(0))
        low = out[:, ax] < -half[ax]
        out[low, ax] = -half[ax]
    return centre, size, out


def write_gsd(path, step, dim, box_size, particles, bonds, log) -> str:
    """Write one GSD (HOOMD schema) frame through the ``gsd`` package; return the path.

    Parameters
    ----------
    step, dim : int
        ``configuration/step`` and ``configuration/dimensions``.
    box_size : (3,) float
        Lx, Ly, Lz of ``configuration/box`` (no tilt), stored as float32.
    particles, bonds : dict
        Attributes of the frame's ``particles`` and ``bonds`` (``N``,
        ``types``, ``typeid``, ``position``, ``group``, ...), set in order.
    log : dict
        The frame's ``log`` chunks {name: array}.
    """
    gsd_mod = gsd_hoomd()
    frame = (getattr(gsd_mod, "Frame", None) or gsd_mod.Snapshot)()
    frame.configuration.step = step
    frame.configuration.dimensions = int(dim)
    frame.configuration.box = np.array([box_size[0], box_size[1], box_size[2], 0.0, 0.0, 0.0], dtype=np.float32)
    for key, val in particles.items():
        setattr(frame.particles, key, val)
    for key, val in bonds.items():
        setattr(frame.bonds, key, val)
    frame.log = log
    import gsd

    mode = "w" if int(str(gsd.__version__).split(".")[0]) >= 3 else "wb"

    def write(tmp):
        with gsd_mod.open(tmp, mode) as traj:
            traj.append(frame)

    return atomic_write_by_name(path, write)


# ------------------------------------------------------------ LAMMPS dumps
def dump_header(step, count_item, n, box_lo, box_hi, periodic, dim) -> str:
    """The header of one LAMMPS dump frame: TIMESTEP, ``count_item`` (e.g. NUMBER OF ATOMS) = n, BOX BOUNDS.

    Box flags ``pp`` along periodic axes (and z in 2D), else ``ff``; the
    bounds written with ``repr`` (exact floats).
    """
    flags = " ".join("pp" if (p or (dim == 2 and ax == 2)) else "ff" for ax, p in enumerate(periodic))
    box = "\n".join(f"{lo!r} {hi!r}" for lo, hi in zip(np.asarray(box_lo).tolist(), np.asarray(box_hi).tolist()))
    return f"ITEM: TIMESTEP\n{step}\nITEM: {count_item}\n{n}\nITEM: BOX BOUNDS {flags}\n{box}\n"


def write_dump(path, header, item, columns, *groups) -> str:
    """Write one LAMMPS dump frame: ``header`` (:func:`dump_header`), ``ITEM: item columns...``, the rows.

    ``groups``: the row data, as for :func:`write_rows`. Returns the path.
    """
    def write(fh):
        fh.write(header)
        fh.write(f"ITEM: {item} " + " ".join(columns) + "\n")
        write_rows(fh, *groups)

    atomic_write(path, write, mode="w")
    return os.fspath(path)


def write_rows(fh, *groups):
    """Write rows of int columns / float columns (17 significant digits) / int / float ..., space-separated.

    ``groups``: lists of 1D or 2D arrays, alternating int and float kinds
    (int first). Nothing is written when a column has no rows.
    """
    blocks = []
    fmts = []
    for k, group in enumerate(groups):
        for a in group:
            a = np.asarray(a)
            if len(a) == 0:
                return  # no rows
            a = a.reshape(len(a), -1)
            blocks.append(a.astype(np.float64) if k % 2 else a.astype(np.int64))
            fmts += (["%.17g"] if k % 2 else ["%d"]) * a.shape[1]
    if not blocks:
        return
    n = len(blocks[0])
    cols = [b[:, q] for b in blocks for q in range(b.shape[1])]
    table = np.empty((n, len(cols)), dtype=object)
    for q, col in enumerate(cols):
        table[:, q] = col.tolist()
    line = " ".join(fmts) + "\n"
    fh.write("".join(line % tuple(row) for row in table.tolist()))


# --------------------------------------------------------------------- CSV
def write_csv(path, table) -> str:
    """Write a pandas DataFrame as CSV (header row, no index, ``\\n`` line ends); return the path.

    Floats are written round-trip exact: read them back with
    ``pandas.read_csv(path, float_precision="round_trip")``.
    """
    atomic_write(path, lambda fh: table.to_csv(fh, index=False, lineterminator="\n"), mode="w")
    return os.fspath(path)
