"""granperc render: real pictures (matplotlib for 2D, OVITO's Tachyon renderer for 3D), and the export fixes
of issue 32 item 6 (the .pvd's time steps, a GSD box that holds every particle).

The pictures are checked in their pixels: the PNG has the size asked for, is
not blank, and where the renderer says a contact of a wall-to-wall path was
drawn (its midpoint, mapped to a pixel by the picture's own projection: the
2D axes' transform, OVITO's orthographic camera) the pixel has that path's
colour, while the pixels of the other contacts mostly do not. OVITO runs
from its own virtual environment (``install.sh`` makes it; made here too
when missing, as tests/test_export.py does), so the 3D test renders on a
fresh machine with the packages install.sh installs.
"""

import dataclasses
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import ovito_venv as conftest_ovito_venv
from granperc import render as R
from granperc.errors import GranpercError
from granperc.export import StateExport, export_states
from granperc.state import State, load_state
from granperc.generators.synthetic import jammed_packing

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def pack2d():
    return jammed_packing(200, dim=2, seed=5)


@pytest.fixture(scope="module")
def pack3d():
    return jammed_packing(150, dim=3, seed=5)


@pytest.fixture(scope="module")
def ovito_venv():
    """OVITO's virtual environment, as install.sh makes it (conftest.ovito_venv)."""
    return conftest_ovito_venv()


# ------------------------------------------------------------------ pixels
def read_png(path):
    import matplotlib.image as mpimg

    return mpimg.imread(path)[..., :3]


def midpoints(st):
    ci = st.contact_index()
    return st.pos[ci[:, 0]] + 0.5 * st.branch_vectors(ci)


def sample(img, px):
    """RGB of the pixels holding the points px (K, 2) (column, row; must be inside)."""
    col, row = np.floor(px[:, 0]).astype(int), np.floor(px[:, 1]).astype(int)
    h, w = img.shape[:2]
    assert np.all((col >= 0) & (col < w) & (row >= 0) & (row < h)), "a contact was drawn outside the picture"
    return img[row, col]


def check_picture(path, info, size_px):
    img = read_png(path)
    assert img.shape[1] == size_px[0] and img.shape[0] == size_px[1]  # columns, rows
    assert tuple(info["size_px"]) == tuple(size_px)
    drawn = img.min(axis=2) < 0.97
    assert drawn.mean() > 0.05, "the picture is (nearly) blank"
    colours = np.unique((img[drawn] * 15).round().astype(int), axis=0)
    assert len(colours) > 20, "the picture has too few colours for clusters each in its own colour"
    return img


def test_render_2d(tmp_path, pack2d):
    st = pack2d
    out = tmp_path / "p2.png"
    info = R.render(st, out, size=(4, 4.5), dpi=100)
    assert info["engine"] == "matplotlib" and info["seconds"] < 30
    img = check_picture(out, info, (400, 450))
    ex = StateExport().compute(st)
    assert info["r"] == ex.r == ex.r_span
    path = ex.contacts["spanning"].to_numpy().astype(bool)
    spans = ex.contacts["cluster_spans"].to_numpy().astype(bool)
    np.testing.assert_array_equal(info["path_contacts"], path)
    assert 0 < path.sum() and path.sum() < spans.sum() < len(path)  # the fixture has all three kinds
    c = sample(img, info["pixel"](midpoints(st)))
    background = np.ones(3)
    # a wall-to-wall path contact: drawn black on top, so its pixel is dark, far from the white background
    dark = c.max(axis=1) < 0.35
    assert np.all(np.abs(c[path] - background).max(axis=1) > 0.5)
    assert dark[path].mean() > 0.9 and dark[~spans].mean() < 0.05
    # the rest of a spanning cluster: its own strong colour (the first spanning colour: one cluster spans here)
    rest = spans & ~path
    red = R._rgb(R.SPANNING_COLOURS[0])
    assert ex.n_spanning_clusters == 1
    assert (np.abs(c[rest] - red).max(axis=1) < 0.2).mean() > 0.8
    assert (np.abs(c[~spans] - red).max(axis=1) < 0.2).mean() < 0.05
    # the other clusters: each contact's pixel has its cluster's colour
    assert (np.abs(c[~spans] - info["colours"][~spans]).max(axis=1) < 0.2).mean() > 0.8


def test_render_3d_with_ovito(tmp_path, pack3d, ovito_venv):
    st = pack3d
    out = tmp_path / "p3.png"
    info = R.render(st, out, size=(4, 4), dpi=100)
    assert info["engine"] == "ovito" and info["seconds"] < 60
    img = check_picture(out, info, (400, 400))
    cam = info["camera"]
    assert cam["ovito"] == R.OVITO_VERSION and np.allclose(cam["up"], np.eye(3)[st.perc_axes[0]])
    ex = StateExport().compute(st)
    path = ex.contacts["spanning"].to_numpy().astype(bool)
    spans = ex.contacts["cluster_spans"].to_numpy().astype(bool)
    assert path.sum() >= 5
    px = info["pixel"](midpoints(st))
    c = sample(img, px)
    # OVITO's picture: the path bonds are black cylinders; in 3D some lie behind other bonds or grains
    dark = c.max(axis=1) < 0.3
    assert dark[path].mean() >= 0.5, dark[path]
    assert dark[~spans].mean() < 0.1
    assert (np.abs(c[path] - 1.0).max(axis=1) > 0.3).mean() >= 0.8  # not the background
    # the projection is the picture's: the grains' centres fall inside the drawn part, the corners are white
    g = info["pixel"](st.pos[st.wall < 0])
    assert g[:, 0].min() > 0 and g[:, 0].max() < 400 and g[:, 1].min() > 0 and g[:, 1].max() < 400 - 40
    assert np.all(img[:5, :5] > 0.97) and np.all(img[-5:, -5:] > 0.97)


def test_render_chains_2d_and_3d(tmp_path, pack2d, pack3d, ovito_venv):
    for st, name, engine in ((pack2d, "c2.png", "matplotlib"), (pack3d, "c3.png", "ovito")):
        info = R.render(st, tmp_path / name, chains=True, size=(4, 4), dpi=80)
        assert info["engine"] == engine
        check_picture(tmp_path / name, info, (320, 320))
        assert set(info["sets"]) == {"span", "span_path", "strong", "chains"}
        assert info["sets"]["chains"].any() and info["sets"]["span_path"].any()


def test_render_3d_projection_by_matplotlib(tmp_path, pack3d):
    info = R.render(pack3d, tmp_path / "m3.png", engine="matplotlib", size=(4, 4), dpi=80)
    img = check_picture(tmp_path / "m3.png", info, (320, 320))
    path = info["path_contacts"]
    c = sample(img, info["pixel"](midpoints(pack3d)))
    assert (c[path].max(axis=1) < 0.5).mean() > 0.8  # thin black lines at 80 dpi, antialiased


def test_axis_and_r(tmp_path, pack2d):
    # --axis: the wall-walled axis y is this packing's only percolation axis; x is periodic
    info = R.render(pack2d, tmp_path / "a.png", axis="y", r=0.3, size=(3, 3), dpi=60)
    assert info["r"] == 0.3 and pack2d.perc_axes == (1,)
    ex = StateExport(r=0.3).compute(pack2d)
    np.testing.assert_array_equal(info["path_contacts"], ex.contacts["spanning"].to_numpy().astype(bool))
    with pytest.raises(GranpercError, match="periodic along x"):
        R.render(pack2d, tmp_path / "b.png", axis="x")
    with pytest.raises(GranpercError, match="2D"):
        R.render(pack2d, tmp_path / "b.png", axis="z")
    with pytest.raises(GranpercError, match="3D states"):
        R.render(pack2d, tmp_path / "b.png", engine="ovito")
    with pytest.raises(GranpercError, match="pixels"):
        R.render(pack2d, tmp_path / "b.png", size=(0.1, 0.1), dpi=50)


def test_missing_venv_says_run_install(tmp_path, pack3d, monkeypatch):
    monkeypatch.setenv("GRANPERC_OVITO_VENV", str(tmp_path / "no-venv"))
    with pytest.raises(GranpercError, match="run bash install.sh"):
        R.render(pack3d, tmp_path / "x.png")
    assert not os.path.exists(tmp_path / "x.png")


def test_ovito_failure_messages():
    assert "install.sh" in R._ovito_failure("ModuleNotFoundError: No module named 'ovito'", "/v")
    m = R._ovito_failure("RuntimeError: Could not initialize the Vulkan graphics backend.", "/v")
    assert "libvulkan1 mesa-vulkan-drivers" in m and "install.sh" in m
    assert R._ovito_failure("boom\nValueError: bad", "/v").endswith("ValueError: bad")


# ---------------------------------------------------------------------- CLI
def run_cli(argv, monkeypatch, capsys):
    """``granperc`` main() on ``argv``: (exit status, stdout, stderr)."""
    from granperc import cli

    try:
        rc = cli.main(argv)
    except SystemExit as exc:  # argparse's own errors (exit status 2)
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_cli_render(tmp_path, pack2d, monkeypatch, capsys):
    s = tmp_path / "s.npz"
    pack2d.save(s)
    out = tmp_path / "pic.png"
    rc, so, se = run_cli(["render", str(s), "-o", str(out), "--size", "3x3.5", "--dpi", "80"], monkeypatch, capsys)
    assert rc == 0, se
    assert read_png(out).shape[:2] == (280, 240)
    assert so.startswith(f"rendered {s}") and "matplotlib" in so and "240 x 280 px" in so
    rc, so, se = run_cli(["render", str(s), "-o", str(out), "--chains", "--r", "0.5", "--size", "3"], monkeypatch,
                         capsys)
    assert rc == 0, se
    assert "force chains three ways" in so and "r = 0.5000" in so


def test_cli_bad_input(tmp_path, pack2d, pack3d, monkeypatch, capsys):
    s, s3 = tmp_path / "s.npz", tmp_path / "s3.npz"
    pack2d.save(s)
    pack3d.save(s3)
    bad = tmp_path / "bad.npz"
    bad.write_text("not a state")
    monkeypatch.setenv("GRANPERC_OVITO_VENV", str(tmp_path / "none"))
    for argv, needle in (
        (["render", str(s), "-o", str(tmp_path / "x.png"), "--r", "2"], "--r"),
        (["render", str(s), "-o", str(tmp_path / "x.jpg")], "PNG"),
        (["render", str(s), "-o", str(tmp_path / "nodir" / "x.png")], "does not exist"),
        (["render", str(bad), "-o", str(tmp_path / "x.png")], "not a granperc state file"),
        (["render", str(tmp_path / "missing.npz"), "-o", str(tmp_path / "x.png")], "missing.npz"),
        (["render", str(s), "-o", str(tmp_path / "x.png"), "--size", "0x3"], "--size"),
        (["render", str(s), "-o", str(tmp_path / "x.png"), "--dpi", "5"], "--dpi"),
        (["render", str(s), "-o", str(tmp_path / "x.png"), "--axis", "x"], "periodic"),
        (["render", str(s3), "-o", str(tmp_path / "x.png")], "run bash install.sh"),
    ):
        rc, so, se = run_cli(argv, monkeypatch, capsys)
        assert rc == 2, (argv, se)
        errors = [ln for ln in se.splitlines() if ln.startswith("granperc render: error: ")]
        assert len(errors) == 1 and needle in errors[0] and "Traceback" not in se, (argv, se)
    assert not os.path.exists(tmp_path / "x.png")


# ------------------------------------------------------------- export fixes
def test_pvd_time_steps_in_input_order(tmp_path, pack2d):
    """Three states of 'different runs' whose simulation times are out of order: the .pvd keeps input order
    (time steps 0, 1, 2) and each .vtp keeps its state's time and step in its field data."""
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    times, steps = [50.0, 2.5, 20.0], [5000, 250, 2000]
    sts = [dataclasses.replace(pack2d, meta=dict(pack2d.meta, time=t, step=k)) for t, k in zip(times, steps)]
    sts.append(dataclasses.replace(pack2d, meta={}))  # no time: NaN, step 0
    export_states(sts, str(tmp_path), formats=["vtk"], stems=["runB", "runA", "runC", "notime"])
    sets = ET.parse(tmp_path / "states.pvd").getroot().findall("Collection/DataSet")
    assert [d.get("file") for d in sets] == ["runB.vtp", "runA.vtp", "runC.vtp", "notime.vtp"]
    assert [d.get("timestep") for d in sets] == ["0.0", "1.0", "2.0", "3.0"]
    for d, t, k in zip(sets, times + [float("nan")], steps + [0]):
        rd = vtkXMLPolyDataReader()
        rd.SetFileName(str(tmp_path / d.get("file")))
        rd.Update()
        fd = rd.GetOutput().GetFieldData()
        got_t, got_k = fd.GetArray("time").GetValue(0), fd.GetArray("step").GetValue(0)
        assert (np.isnan(t) and np.isnan(got_t)) or got_t == t
        assert got_k == k


def _walls_beyond_the_cell(st):
    """The packing with its cell shrunk along y so that both wall lattices lie outside it (as iso2d's crossing
    walls do), and one grain moved a period along x (outside the periodic cell)."""
    lo, hi = st.box_lo.copy(), st.box_hi.copy()
    g = st.pos[st.wall < 0]
    lo[1], hi[1] = g[:, 1].min() - 0.1, g[:, 1].max() + 0.1
    pos = st.pos.copy()
    k = int(np.flatnonzero(st.wall < 0)[0])
    pos[k, 0] += st.box_size[0]
    return dataclasses.replace(st, box_lo=lo, box_hi=hi, pos=pos).validate(), k


def gsd_frame(path):
    import gsd.hoomd

    with gsd.hoomd.open(str(path), "rb") as traj:
        return traj[0]


def check_gsd_box(f, st):
    L = np.asarray(f.configuration.box[:3], dtype=np.float64)
    p = np.asarray(f.particles.position, dtype=np.float64)
    for ax in range(st.dim):
        assert np.all(p[:, ax] >= -L[ax] / 2) and np.all(p[:, ax] < L[ax] / 2), "a particle outside the GSD box"
    if st.dim == 2:
        assert L[2] == 0 and np.all(p[:, 2] == 0)
    # the same configuration: positions + box centre are the state's, modulo the period along periodic axes
    d = p + f.log["box_center"] - st.pos
    for ax in range(st.dim):
        if st.periodic[ax]:
            d[:, ax] -= np.round(d[:, ax] / st.box_size[ax]) * st.box_size[ax]
    assert np.abs(d[:, :st.dim]).max() < 1e-4
    np.testing.assert_array_equal(f.log["state_box_lo"], st.box_lo)
    np.testing.assert_array_equal(f.log["state_box_hi"], st.box_hi)
    return L


def test_gsd_box_holds_every_particle(tmp_path, pack2d, pack3d):
    st, k = _walls_beyond_the_cell(pack2d)
    outside = np.any((st.pos[:, :2] < st.box_lo[:2]) | (st.pos[:, :2] >= st.box_hi[:2]), axis=1)
    assert outside.sum() > 20 and outside[k]  # the case of issue 32: wall particles beyond the cell
    path = StateExport().compute(st).write_gsd(tmp_path / "w.gsd")
    f = gsd_frame(path)
    L = check_gsd_box(f, st)
    assert L[0] == pytest.approx(st.box_size[0])  # periodic x: the period
    assert L[1] > st.box_size[1] + 1.0  # walled y: widened to the walls
    # a state whose particles are all inside keeps its cell as the box; and a 3D one
    for s in (pack2d, pack3d):
        f = gsd_frame(StateExport().compute(s).write_gsd(tmp_path / "in.gsd"))
        L = check_gsd_box(f, s)
        np.testing.assert_allclose(L[:s.dim], s.box_size[:s.dim], rtol=1e-6)


@pytest.mark.yade
def test_gsd_box_of_an_iso2d_state(tmp_path, scene_run):
    """Issue 32's case on a real YADE state: iso2d's crossing walls reach past its cell (its small default had
    152 of 652 wall particles outside; this tiny row, 1.5 s, has 48 of 117), and HOOMD refuses such a box."""
    import glob

    res = scene_run("iso2d", dict(L=6.0, tRamp=3.0, tMax=200.0, reportDt=2.0, maxOverlap=0.05, keStop=1e-4,
                                  keGrains="bearing", seed=1), tmp_path)
    assert res.returncode == 0, res.stdout[-2000:]
    (p,) = glob.glob(str(tmp_path / "iso2d-L6-seed1*.npz"))
    st = load_state(p)
    outside = np.any((st.pos[:, :2] < st.box_lo[:2]) | (st.pos[:, :2] >= st.box_hi[:2]), axis=1)
    assert outside.sum() > 10 and np.all(st.wall[outside] >= 0)
    os.makedirs(tmp_path / "view")
    out = export_states([p], str(tmp_path / "view"), formats=["gsd", "vtk"])
    check_gsd_box(gsd_frame(tmp_path / "view" / (os.path.basename(p)[:-4] + ".gsd")), st)
    assert out["states"][0]["particles"] == st.n_particles


def test_render_module_imports_no_matplotlib():
    code = "import sys, granperc.render; print('matplotlib' in sys.modules, 'vtkmodules' in sys.modules)"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert res.stdout.split() == ["False", "False"], res.stderr
