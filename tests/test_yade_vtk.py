"""YADE VTKRecorder reader (granperc.io.yade_vtk) against the exporter's state of the same step, from a real YADE run."""

import glob
import itertools
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO, YADE, needs_yade
from granperc.errors import StateError
from granperc.io.formats import guess_format, read_state
from granperc.analysis.percolation import Percolation
from granperc.state import load_state
from granperc.io.yade_vtk import read_vtk_xml, read_yade_vtk

SCENE = os.path.join("tests", "data", "yade_vtk", "vtk_scene.py")


@pytest.fixture(scope="module")
def vtk_run(tmp_path_factory):
    """The three cases of tests/data/yade_vtk/vtk_scene.py (about 4 s each).

    Debian's YADE 2023.02a crashes (exit 139) in VTKRecorder's parallel writer right after it has written the
    intrs .vtp: the files are complete and the script says so first ("vtk_scene: exported").
    """
    out = tmp_path_factory.mktemp("vtk")
    if YADE is None:
        pytest.fail("yade executable not found: run `bash install.sh` first")
    for case in ("box", "min", "peri"):
        p = subprocess.run([YADE, "-n", "-x", "-j1", os.path.join(REPO, SCENE), str(out), case], cwd=str(out),
                           env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300)
        assert "vtk_scene: exported" in p.stdout and p.returncode in (0, 139, -11), p.stdout[-3000:]
    return out


def _env():
    env = dict(os.environ, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    env["PYTHONPATH"] = REPO + os.pathsep + env.get("PYTHONPATH", "")
    return env


def files(out, case):
    (vtu,), (vtp,) = glob.glob(str(out / f"{case}-spheres.*.vtu")), glob.glob(str(out / f"{case}-intrs.*.vtp"))
    return vtu, vtp


def wall_types_of(ref):
    return {w["clump"]: f"{w['name']}:{'xyz'[w['axis']]}{'-' if w['side'] < 0 else '+'}" for w in ref.meta["walls"]}


def by_pair(st):
    return {tuple(sorted(c)): f for c, f in zip(st.contacts.tolist(), st.fn.tolist())}


@needs_yade
def test_matches_exporter_state(vtk_run):
    ref = load_state(vtk_run / "box-reference.npz")
    st = read_yade_vtk(*files(vtk_run, "box"), wall_types=wall_types_of(ref))
    o1, o2 = np.argsort(ref.ids), np.argsort(st.ids)
    assert np.array_equal(ref.ids[o1], st.ids[o2])
    assert np.array_equal(ref.radius[o1], st.radius[o2])           # radii are Float64 in the file
    assert np.abs(ref.pos[o1] - st.pos[o2]).max() <= 1e-6 * np.abs(ref.pos).max()  # positions are Float32
    assert np.array_equal(ref.wall[o1], st.wall[o2]) and st.walls == ref.walls
    a, b = by_pair(ref), by_pair(st)
    assert set(a) == set(b) and len(a) == ref.n_contacts > 40
    assert max(abs(a[k] - b[k]) / max(a[k], 1e-300) for k in a) < 1e-12   # |normalForce| vs |forceN|
    assert np.allclose(st.box_lo, ref.box_lo, atol=1e-6) and np.allclose(st.box_hi, ref.box_hi, atol=1e-6)
    assert st.dim == ref.dim == 2 and st.perc_axes == (0, 1)
    r_ref, r_vtk = Percolation().compute(ref).r_span_max, Percolation().compute(st).r_span_max
    assert np.isfinite(r_ref) and abs(r_ref - r_vtk) < 1e-6, (r_ref, r_vtk)  # float32 positions
    # what cannot be recovered, said in the metadata
    assert np.all(st.ft == 0) and "sign lost" in st.meta["yade_vtk"]["ft"]
    assert st.meta["yade_vtk"]["ids_from"] == "id array" and st.meta["yade_vtk"]["ids_not_container_order"] == 0


@needs_yade
def test_minimal_recorders_container_order(vtk_run):
    """recorders=['spheres', 'intr'] only: ids from the container order (no body was erased: the body ids)."""
    ref = load_state(vtk_run / "box-reference.npz")
    st = read_yade_vtk(*files(vtk_run, "min"), perc_axes="xy")
    assert by_pair(st).keys() == by_pair(ref).keys()
    assert "container order" in st.meta["yade_vtk"]["ids_from"]
    with pytest.raises(StateError, match="no 'clumpId' array"):
        read_yade_vtk(*files(vtk_run, "min"), wall_types={8: "x-"})


@needs_yade
def test_periodic_refused(vtk_run):
    vtu, vtp = files(vtk_run, "peri")
    with pytest.raises(StateError, match="periodic boundary twice") as exc:
        read_yade_vtk(vtu, vtp, perc_axes="y")
    assert "\n" not in str(exc.value) and vtp in str(exc.value)


@needs_yade
def test_registry_and_cli(vtk_run, tmp_path):
    vtu, vtp = files(vtk_run, "box")
    assert guess_format([vtp, vtu]) == "yade-vtk"
    ref = load_state(vtk_run / "box-reference.npz")
    wt = wall_types_of(ref)
    st = read_state([vtp, vtu], wall_types=wt)
    assert st.n_contacts == ref.n_contacts
    out = tmp_path / "s.npz"
    args = [sys.executable, "-m", "granperc.cli", "convert", vtu, vtp, "-o", str(out)]
    p = subprocess.run(args + [f"--wall-type={k}={v}" for k, v in wt.items()], capture_output=True, text=True,
                       env=_env(), timeout=300)
    assert p.returncode == 0, p.stderr
    assert load_state(out).meta["input_format"] == "yade-vtk"
    p = subprocess.run(args + ["--perc-axes", "y", "--wall-field", "mask", "--wall-type", "77=y+"],
                       capture_output=True, text=True, env=_env(), timeout=300)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "no sphere has mask = 77" in p.stderr


# ------------------------------------------------------ without YADE
SPHERES = """<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">
  <UnstructuredGrid><Piece NumberOfPoints="{n}" NumberOfCells="0">
    <PointData><DataArray type="Float64" Name="radii" format="ascii">{radii}</DataArray></PointData>
    <Points><DataArray type="Float32" NumberOfComponents="3" format="ascii">{points}</DataArray></Points>
  </Piece></UnstructuredGrid></VTKFile>
"""
INTRS = """<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">
  <PolyData><Piece NumberOfPoints="{n}" NumberOfLines="{m}">
    <CellData><DataArray type="Float64" Name="forceN" format="ascii">{fn}</DataArray>
      <DataArray type="Float64" Name="absForceT" NumberOfComponents="3" format="ascii">{ft}</DataArray></CellData>
    <Points><DataArray type="Float32" NumberOfComponents="3" format="ascii">{points}</DataArray></Points>
    <Lines><DataArray type="Int64" Name="connectivity" format="ascii">{conn}</DataArray>
      <DataArray type="Int64" Name="offsets" format="ascii">{offs}</DataArray></Lines>
  </Piece></PolyData></VTKFile>
"""


def write_pair(tmp_path, pts_s, pts_i, lines, fn):
    s, i = tmp_path / "a-spheres.1.vtu", tmp_path / "a-intrs.1.vtp"
    s.write_text(SPHERES.format(n=len(pts_s), radii=" ".join(["0.5"] * len(pts_s)),
                                points=" ".join(str(v) for p in pts_s for v in p)))
    i.write_text(INTRS.format(n=len(pts_i), m=len(lines), fn=" ".join(map(str, fn)), ft=" ".join(["0"] * 3 * len(fn)),
                              points=" ".join(str(v) for p in pts_i for v in p),
                              conn=" ".join(str(v) for ln in lines for v in ln),
                              offs=" ".join(str(2 * (k + 1)) for k in range(len(lines)))))
    return s, i


def test_ascii_and_container_order(tmp_path):
    # body container: 0 sphere, 1 a clump-like non-sphere point, 2 sphere, 3 sphere
    pts = [(0, 0, 0), (5, 5, 0), (0, 0.9, 0), (0, 1.8, 0)]
    s, i = write_pair(tmp_path, [pts[0], pts[2], pts[3]], pts, [(0, 2), (2, 3)], [1.5, -0.25])
    st = read_yade_vtk(s, i, perc_axes="y")
    assert st.ids.tolist() == [0, 2, 3] and st.contacts.tolist() == [[0, 2], [2, 3]]
    assert st.fn.tolist() == [1.5, 0.25] and st.meta["yade_vtk"]["negative_forceN"] == 1
    # a line end with no recorded sphere (skipNondynamic, a mask): refused
    s, i = write_pair(tmp_path, [pts[0], pts[2]], pts, [(0, 2), (2, 3)], [1.5, 1.0])
    with pytest.raises(StateError, match="is not a sphere of"):
        read_yade_vtk(s, i, perc_axes="y")
    # two values for one line (periodic): refused
    s, i = write_pair(tmp_path, [pts[0], pts[2], pts[3]], pts, [(0, 2)], [1.5, 1.0])
    with pytest.raises(StateError, match="2 forceN values for 1 interaction lines"):
        read_yade_vtk(s, i, perc_axes="y")


@pytest.mark.parametrize("text, message", [
    ("hello", "not a VTK XML file"),
    ("<VTKFile type='PolyData'><PolyData></PolyData></VTKFile>", "expected one Piece"),
])
def test_not_vtk(tmp_path, text, message):
    p = tmp_path / "x.vtu"
    p.write_text(text)
    with pytest.raises(StateError, match=message):
        read_vtk_xml(p)
    with pytest.raises(StateError, match="no such file"):
        read_vtk_xml(tmp_path / "missing.vtu")


def test_parser_against_vtk_writer(tmp_path):
    """Every data mode, encoding, compression and header size of VTK's own XML writer (when VTK is importable)."""
    # VTK's data-model and XML-writer modules only, as granperc.export takes them: `import vtk` loads every
    # module, the rendering ones too, and that import crashed the pytest process once (SIGSEGV in an extension
    # module's load, late in a full run) where these never did
    pytest.importorskip("vtkmodules")
    from types import SimpleNamespace

    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkLine, vtkPolyData
    from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter
    vtk = SimpleNamespace(vtkPolyData=vtkPolyData, vtkPoints=vtkPoints, vtkCellArray=vtkCellArray, vtkLine=vtkLine,
                          vtkXMLPolyDataWriter=vtkXMLPolyDataWriter)
    rng = np.random.default_rng(0)
    P, R, F = rng.normal(size=(7, 3)), rng.uniform(size=7), rng.normal(size=3)
    for mode, enc, comp, ht in itertools.product(("Ascii", "Binary", "Appended"), (True, False), (True, False),
                                                 (32, 64)):
        pd = vtk.vtkPolyData()
        pts = vtk.vtkPoints()
        pts.SetDataTypeToDouble()
        for p in P:
            pts.InsertNextPoint(*p)
        pd.SetPoints(pts)
        lines = vtk.vtkCellArray()
        for a, b in ((0, 1), (2, 3), (4, 6)):
            ln = vtk.vtkLine()
            ln.GetPointIds().SetId(0, a)
            ln.GetPointIds().SetId(1, b)
            lines.InsertNextCell(ln)
        pd.SetLines(lines)
        for arr, name, where in ((R, "radii", pd.GetPointData()), (F, "forceN", pd.GetCellData())):
            va = numpy_to_vtk(arr, deep=1)
            va.SetName(name)
            where.AddArray(va)
        w = vtk.vtkXMLPolyDataWriter()
        w.SetFileName(str(tmp_path / "t.vtp"))
        w.SetInputData(pd)
        getattr(w, f"SetDataModeTo{mode}")()
        w.SetEncodeAppendedData(enc)
        w.SetCompressorTypeToZLib() if comp else w.SetCompressorTypeToNone()
        w.SetHeaderTypeToUInt32() if ht == 32 else w.SetHeaderTypeToUInt64()
        assert w.Write() == 1
        a = read_vtk_xml(tmp_path / "t.vtp")
        case = (mode, enc, comp, ht)
        assert np.array_equal(a.points, P) and np.array_equal(a.point_data["radii"], R), case
        assert np.array_equal(a.cell_data["forceN"], F), case
        assert a.cells["Lines/connectivity"].tolist() == [0, 1, 2, 3, 4, 6], case
