"""Optional per-particle velocities ``vel`` and angular velocities ``angvel`` (issue 32, item 5).

Round trip through ``State.save`` / ``load_state`` (exact float64), files
without them still loading (no format version bump), validation errors
naming the field, the export writers carrying them (VTK read back by
VTK's XML reader, GSD by the gsd package, CSV by pandas), and the scenes'
exporter (``yadescripts.snapshot.export_state``, in a 4-sphere YADE run)
writing YADE's ``state.vel`` and ``state.angVel``. (The callback for any
script, ``yadescripts.granperc_export``, is tested in test_user_yade.py.)
"""

import numpy as np
import pytest

from granperc.errors import StateError
from granperc.export import MOTION_COLUMNS, StateExport
from granperc.state import FORMAT_VERSION, State, Wall, load_state


def chain_state(vel=None, angvel=None):
    """A vertical chain of 4 grains between a floor and a lid particle (6 particles, 5 contacts)."""
    z = np.arange(6, dtype=float)
    pos = np.column_stack([np.zeros(6), np.zeros(6), z])
    wall = np.array([0, -1, -1, -1, -1, 1])
    contacts = np.column_stack([np.arange(5), np.arange(1, 6)]) + 10
    return State.from_arrays(
        pos, np.full(6, 0.5), contacts, np.array([1.0, 2.0, 3.0, 4.0, 5.0]), dim=3,
        box_lo=[-1, -1, -0.5], box_hi=[1, 1, 5.5], perc_axes=[2], ids=np.arange(6) + 10, wall=wall,
        walls=[Wall("z-", 2, -1), Wall("z+", 2, 1)], vel=vel, angvel=angvel)


@pytest.fixture
def motion():
    rng = np.random.default_rng(7)
    return rng.normal(size=(6, 3)), rng.normal(size=(6, 3))


def test_round_trip_exact(tmp_path, motion):
    vel, angvel = motion
    st = chain_state(vel, angvel)
    path = st.save(tmp_path / "s.npz")
    back = load_state(path)
    np.testing.assert_array_equal(back.vel, vel)
    np.testing.assert_array_equal(back.angvel, angvel)
    assert back.vel.dtype == np.float64 and back.vel.shape == (6, 3)
    with np.load(path) as d:
        assert "vel" in d.files and "angvel" in d.files
        assert int(d["format_version"]) == FORMAT_VERSION == 1


def test_without_velocities_nothing_stored(tmp_path):
    path = chain_state().save(tmp_path / "s.npz")
    with np.load(path) as d:
        assert "vel" not in d.files and "angvel" not in d.files
    back = load_state(path)
    assert back.vel is None and back.angvel is None


def test_only_one_of_them(tmp_path, motion):
    back = load_state(chain_state(angvel=motion[1]).save(tmp_path / "s.npz"))
    assert back.vel is None
    np.testing.assert_array_equal(back.angvel, motion[1])


def test_2d_shapes_padded():
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    st = State.from_arrays(pos, [0.5, 0.5], [[0, 1]], [1.0], dim=2, box_lo=[-1, -1, -1], box_hi=[2, 1, 1],
                           perc_axes=[0], vel=[[1.0, 2.0], [3.0, 4.0]], angvel=[0.5, -0.5])
    np.testing.assert_array_equal(st.vel, [[1, 2, 0], [3, 4, 0]])
    np.testing.assert_array_equal(st.angvel, [[0, 0, 0.5], [0, 0, -0.5]])


@pytest.mark.parametrize("name", ["vel", "angvel"])
def test_validation_errors(name):
    with pytest.raises(StateError, match=rf"^{name}: expected shape \(6, 3\), got \(5, 3\)"):
        chain_state(**{name: np.zeros((5, 3))})
    bad = np.zeros((6, 3))
    bad[3, 1] = np.nan
    with pytest.raises(StateError, match=rf"^{name}: non-finite value \(NaN or inf\) for particle id 13$"):
        chain_state(**{name: bad})
    bad[3, 1] = np.inf
    with pytest.raises(StateError, match="particle id 13"):
        chain_state(**{name: bad})


def test_damaged_field_in_file_refused(tmp_path, motion):
    path = chain_state(*motion).save(tmp_path / "s.npz")
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    arrays["vel"] = np.array(["fast"] * 6)
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    with pytest.raises(StateError, match=r"bad\.npz: field 'vel': expected numbers"):
        load_state(bad)
    arrays["vel"] = np.zeros((6, 2))
    np.savez(bad, **arrays)
    with pytest.raises(StateError, match=r"vel: expected shape \(6, 3\), got \(6, 2\)"):
        load_state(bad)


# -------------------------------------------------------------- the export writers
def test_table_columns(motion):
    vel, angvel = motion
    ex = StateExport().compute(chain_state(vel, angvel))
    assert list(ex.particles.columns[-6:]) == list(MOTION_COLUMNS)
    np.testing.assert_array_equal(ex.particles[["vel_x", "vel_y", "vel_z"]].to_numpy(), vel)
    np.testing.assert_array_equal(ex.particles[["angvel_x", "angvel_y", "angvel_z"]].to_numpy(), angvel)
    plain = StateExport().compute(chain_state())
    assert not set(MOTION_COLUMNS) & set(plain.particles.columns)


def test_vtk_gsd_csv_carry_them(tmp_path, motion):
    import gsd.hoomd
    import pandas as pd
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    vel, angvel = motion
    st = chain_state(vel, angvel)
    ex = StateExport().compute(st)
    assert ex.r_span == 1.0  # a straight chain
    ex.write_vtk(tmp_path / "s.vtp")
    rd = vtkXMLPolyDataReader()
    rd.SetFileName(str(tmp_path / "s.vtp"))
    rd.Update()
    pdata = rd.GetOutput().GetPointData()
    np.testing.assert_array_equal(vtk_to_numpy(pdata.GetArray("vel")), vel)
    np.testing.assert_array_equal(vtk_to_numpy(pdata.GetArray("angvel")), angvel)
    assert pdata.GetArray("vel").GetNumberOfComponents() == 3

    ex.write_gsd(tmp_path / "s.gsd")
    with gsd.hoomd.open(str(tmp_path / "s.gsd"), "rb") as traj:
        f = traj[0]
    np.testing.assert_allclose(f.particles.velocity, vel, rtol=1e-6)
    assert f.particles.velocity.dtype == np.float32
    np.testing.assert_array_equal(f.log["particles/vel"], vel)
    np.testing.assert_array_equal(f.log["particles/angvel"], angvel)

    ex.write_csv(tmp_path / "c.csv", tmp_path / "p.csv")
    p = pd.read_csv(tmp_path / "p.csv", float_precision="round_trip")
    np.testing.assert_array_equal(p[["vel_x", "vel_y", "vel_z"]].to_numpy(), vel)
    np.testing.assert_array_equal(p[["angvel_x", "angvel_y", "angvel_z"]].to_numpy(), angvel)


def test_writers_without_velocities(tmp_path):
    import gsd.hoomd
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    ex = StateExport().compute(chain_state())
    ex.write_vtk(tmp_path / "s.vtp")
    rd = vtkXMLPolyDataReader()
    rd.SetFileName(str(tmp_path / "s.vtp"))
    rd.Update()
    assert rd.GetOutput().GetPointData().GetArray("vel") is None
    ex.write_gsd(tmp_path / "s.gsd")
    with gsd.hoomd.open(str(tmp_path / "s.gsd"), "rb") as traj:
        f = traj[0]
    assert "particles/vel" not in f.log
    np.testing.assert_array_equal(f.particles.velocity, np.zeros((6, 3)))  # GSD's default


# ------------------------------------------------------- the scenes' exporter writes them
EXPORTER_SCRIPT = r'''
from yade import utils
from yade import *
import numpy as np
from yadescripts.snapshot import export_state
from yadescripts.geometry import Geometry
O.materials.append(FrictMat(young=1e5, poisson=0.3, frictionAngle=0.5, density=1.0))
ids = [O.bodies.append(utils.sphere((1.1 * k, 0, 0.5 * k), 0.5)) for k in range(4)]
for k, i in enumerate(ids):
    O.bodies[i].state.vel = (0.1 * k, -0.2, 0.3)
    O.bodies[i].state.angVel = (0.0, 0.5 * k, -1.0)
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb()]),
             InteractionLoop([Ig2_Sphere_Sphere_ScGeom()], [Ip2_FrictMat_FrictMat_FrictPhys()],
                             [Law2_ScGeom_FrictPhys_CundallStrack()]),
             NewtonIntegrator(gravity=(0, 0, -1), damping=0.0),
             PyRunner(command="done()", iterPeriod=3)]
O.dt = 1e-4
def done():
    params = dict(kn=1e5, ktRatio=0.5, gammaN=0.0, gammaTRatio=0.0, mu=0.5, en=0.0, seed=1)
    st = export_state("s.npz", "velocity-test", params, Geometry(3, (2,), gravity=(0, 0, -1)), walls=[], save=False)
    st.save("s.npz")
    np.savez("ref.npz", vel=np.array([tuple(O.bodies[i].state.vel) for i in ids]),
             angvel=np.array([tuple(O.bodies[i].state.angVel) for i in ids]))
    O.pause()
O.run(10, True)
print("EXPORTER-DONE", O.iter)
'''


def test_scene_exporter_writes_velocities(tmp_path):
    from conftest import run_yade

    (tmp_path / "v.py").write_text(EXPORTER_SCRIPT)
    p = run_yade(str(tmp_path / "v.py"), cwd=str(tmp_path), timeout=120)
    assert p.returncode == 0 and "EXPORTER-DONE" in p.stdout, p.stdout[-2000:]
    st = load_state(tmp_path / "s.npz")
    ref = np.load(tmp_path / "ref.npz")
    np.testing.assert_array_equal(st.vel, ref["vel"])
    np.testing.assert_array_equal(st.angvel, ref["angvel"])
    # the runner after NewtonIntegrator at step n: gravity has acted n + 1 times (no contacts: spheres apart)
    assert st.meta["step"] == 3 and st.n_contacts == 0
    np.testing.assert_allclose(st.vel[:, 2], 0.3 - 4 * 1e-4, rtol=1e-12)
    np.testing.assert_allclose(st.angvel[:, 1], 0.5 * np.arange(4))
