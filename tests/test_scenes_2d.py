"""The four 2D scenes at a tiny size, run in real YADE; each state must pass granperc validation.

Sizes are chosen so that the four runs take about half a minute together on
one core. Each test checks one physical property of its scene (SPEC section 2).
"""

import glob
import os

import numpy as np
import pytest

from conftest import needs_yade, run_scene
from granperc import load_state
from granperc.analysis.stress import ContactStress

COMMON = dict(kn=2e4, dtDiv=25.0, checkEvery=100, reportDt=5.0)


def state_file(outdir, base, suffix=""):
    """The one state ``base-p<8 hex>suffix.npz`` in ``outdir``: the name of a run with parameters off their
    defaults (docs/scenes.md, file names)."""
    from yadescripts.naming import HASH_GLOB
    paths = glob.glob(os.path.join(str(outdir), base + HASH_GLOB + suffix + ".npz"))
    assert len(paths) == 1, (base, suffix, sorted(os.listdir(str(outdir))))
    return paths[0]


def _run(name, params, tmp_path):
    p = dict(COMMON)
    p.update(params)
    r = run_scene(name, p, tmp_path, timeout=300)
    assert r.returncode == 0, r.stdout[-4000:]
    return r


@needs_yade
def test_iso2d(tmp_path):
    _run("iso2d", dict(L=8.0, tRamp=20.0, keStop=1e-5, stressTol=0.01, tMax=300.0, seed=3), tmp_path)
    st = load_state(state_file(tmp_path, "iso2d-L8-seed3"))
    assert st.dim == 2 and not st.periodic.any() and st.perc_axes == (0, 1)
    assert [w.name for w in st.walls] == ["x-", "x+", "y-", "y+"]
    # wall stress from the saved per-particle forces: |sum of F along the axis| / loaded length
    face = {}
    for k, w in enumerate(st.walls):
        face[w.name] = st.pos[st.wall == k, w.axis].mean() - w.side * 0.5
    length = {0: face["y+"] - face["y-"], 1: face["x+"] - face["x-"]}
    for k, w in enumerate(st.walls):
        f = st.force[st.wall == k, w.axis].sum() * w.side
        assert f / length[w.axis] == pytest.approx(2.45, rel=0.02), w.name
    # the KE criterion was met and the box is square to within a few d_p
    assert st.meta["ke_per_grain"] < 1e-5
    assert abs(length[0] - length[1]) < 0.15 * length[0]
    # area fraction of a dense frictional 2D pack
    phi = np.sum(np.pi * st.radius[st.is_grain] ** 2) / (length[0] * length[1])
    assert 0.72 < phi < 0.90
    # Love-Weber stress of the grains: the grain form (branch vectors, granperc.analysis.stress) equals the boundary
    # form -(1/V) sum over wall contacts of x_c (x) f(on the grain) for grains in equilibrium, and the
    # scene stored its ratio to sigma
    cs = ContactStress().compute(st)
    ci = st.contact_index()
    l = st.branch_vectors(ci)
    fa = -st.fn[:, None] * l / np.linalg.norm(l, axis=1)[:, None] + st.ft
    on_wall = ~st.is_grain[ci[:, 1]] & st.is_grain[ci[:, 0]]
    on_wall_a = ~st.is_grain[ci[:, 0]] & st.is_grain[ci[:, 1]]
    bound = -(np.einsum("ki,kj->ij", st.cpoint[on_wall], fa[on_wall])
              - np.einsum("ki,kj->ij", st.cpoint[on_wall_a], fa[on_wall_a]))[:2, :2] / cs.volume
    assert cs.tensor == pytest.approx(bound, abs=0.02 * 2.45)
    assert st.meta["p_contact"] == pytest.approx(cs.pressure / 2.45, rel=1e-9)
    assert 0.3 < st.meta["p_contact"] < 1.2


@needs_yade
def test_uniaxial2d(tmp_path):
    _run("uniaxial2d", dict(L=10, tRamp=20.0, keStop=1e-5, tMax=300.0, seed=2), tmp_path)
    st = load_state(state_file(tmp_path, "uniaxial2d-L10-seed2"))
    # x is periodic and has no walls; the walls bound y
    assert list(st.periodic) == [True, False, False]
    assert all(w.axis == 1 for w in st.walls) and len(st.walls) == 2
    assert st.box_size[0] == pytest.approx(10.0)
    assert np.all((st.pos[:, 0] >= 0) & (st.pos[:, 0] < 10.0))
    # contacts across the periodic boundary: the raw separation is about L, the minimum-image
    # branch vector is the real one (length <= r_i + r_j, overlaps small and positive)
    ci = st.contact_index()
    raw = st.pos[ci[:, 1]] - st.pos[ci[:, 0]]
    cross = np.abs(raw[:, 0]) > 5.0
    assert cross.sum() >= 2
    b = st.branch_vectors(ci)
    overlap = st.radius[ci[:, 0]] + st.radius[ci[:, 1]] - np.linalg.norm(b, axis=1)
    assert np.all(overlap > 0) and overlap.max() < 0.01
    assert np.all(np.abs(b[cross, 0]) < 1.3)
    # the contact point (YADE ScGeom: x_i + (r_i - overlap/2) n) belongs to the same step as
    # the saved positions, also across the boundary (positions at step n, not n + 1)
    rel = st.minimum_image(st.cpoint - st.pos[ci[:, 0]])
    n = b / np.linalg.norm(b, axis=1)[:, None]
    expect = (st.radius[ci[:, 0]] - 0.5 * overlap)[:, None] * n
    assert np.all(np.linalg.norm(rel - expect, axis=1) < 1e-9)
    for s in st.meta["wall_stress"]:
        assert s == pytest.approx(0.75, rel=0.01)
    # no side walls (periodic x): the contact network carries the wall stress, sigma_yy = 0.75 (Love-Weber)
    cs = ContactStress().compute(st)
    assert cs.tensor[1, 1] == pytest.approx(0.75, rel=0.03)


@needs_yade
def test_shear2d(tmp_path):
    vw = 0.2
    r = _run("shear2d", dict(L=10, aspect=0.6, tRamp=10.0, Vw=vw, strainSteady=0.2, strainEnd=0.5,
                             nStates=2, seed=1), tmp_path)
    paths = sorted(glob.glob(str(tmp_path / "shear2d-L10-seed1-p*-strain*.npz")))
    assert len(paths) == 2
    a, b = load_state(paths[0]), load_state(paths[1])
    assert b.meta["strain"] >= 0.5 > a.meta["strain"] >= 0.35
    # imposed wall velocity: measured clump velocities are exactly -Vw (bottom), +Vw (top)
    assert b.meta["wall_vel_x"] == [pytest.approx(-vw, abs=1e-12), pytest.approx(vw, abs=1e-12)]
    # and the wall spheres moved by +-Vw * (t_b - t_a) along x between the two states (mod L)
    dtm = b.meta["time"] - a.meta["time"]
    for k, sign in ((0, -1), (1, 1)):
        xa = a.pos[a.wall == k, 0]
        xb = b.pos[b.wall == k, 0]
        d = (xb - xa) - sign * vw * dtm
        d -= 10.0 * np.round(d / 10.0)
        assert np.all(np.abs(d) < 1e-6)
    # the strain is 2 Vw t / gap accumulated: consistent with the measured gap
    assert (b.meta["strain"] - a.meta["strain"]) == pytest.approx(2 * vw * dtm / b.meta["gap"], rel=0.05)
    assert b.meta["savage"] == pytest.approx((4 / np.pi) * (2 * vw / b.meta["gap"]) ** 2 / 0.75, rel=1e-6)
    assert "Sa=" in r.stdout and "I=" in r.stdout


@pytest.fixture(scope="module")
def pointforce_dir(tmp_path_factory):
    """The directory of one tiny pointforce2d run (W2 = 8, H = 5, seed 4), shared by the module's two tests of it."""
    d = tmp_path_factory.mktemp("pointforce2d")
    _run("pointforce2d", dict(W2=8.0, H=5.0, keStop=1e-6, tSettleMin=3.0, tMax=300.0, seed=4), d)
    return d


@needs_yade
def test_pointforce2d(pointforce_dir):
    tmp_path = pointforce_dir
    st = load_state(state_file(tmp_path, "pointforce2d-W8-H5-seed4"))
    before = load_state(state_file(tmp_path, "pointforce2d-W8-H5-seed4", "-before"))
    assert before.dfn is None and st.dfn is not None
    assert st.dfn.shape == (st.n_contacts,)
    assert np.abs(st.dfn).max() > 0.1          # recorded and nonzero
    assert st.perc_axes == (1,) and st.gravity[1] == -1.0
    assert st.box_hi[1] == pytest.approx(st.meta["free_surface"])
    # the loaded grain is at the free surface, near the middle
    tid = st.meta["point_force_id"]
    k = int(np.flatnonzero(st.ids == tid)[0])
    assert abs(st.pos[k, 0] - 4.0) <= 1.0 + 1e-9
    assert st.pos[k, 1] + st.radius[k] > st.box_hi[1] - 1.5
    # static balance of the loaded grain from the exported contact forces (normal and tangential:
    # -fn n + ft on the first particle of a pair): its contacts carry its weight before the point
    # force, and its weight plus the extra m_p g after it
    ci = st.contact_index()
    assert (ci == k).any(axis=1).any()
    kb = int(np.flatnonzero(before.ids == tid)[0])
    assert contact_force_on(st, k)[1] == pytest.approx(st.mass[k] + 1.0, rel=0.05)
    assert contact_force_on(before, kb)[1] == pytest.approx(before.mass[kb], rel=0.05)
    # the normal-force changes of its contacts point the same way: most of the extra load
    b = st.branch_vectors(ci)
    n = b / np.linalg.norm(b, axis=1)[:, None]
    mine = (ci == k).any(axis=1)
    assert 0.5 < np.sum(st.dfn[mine] * np.abs(n[mine, 1])) < 1.5


def contact_force_on(st, k):
    """Total contact force on particle row k from the state's fn, ft and branch vectors."""
    ci = st.contact_index()
    b = st.branch_vectors(ci)
    n = b / np.linalg.norm(b, axis=1)[:, None]
    f_first = -st.fn[:, None] * n + st.ft          # force on the first particle of each pair
    return f_first[ci[:, 0] == k].sum(axis=0) - f_first[ci[:, 1] == k].sum(axis=0)


@needs_yade
# the paper-scale tables at 10-15 s each: two in the default suite, all four with `make test-slow`
@pytest.mark.parametrize("name", [pytest.param("iso2d", marks=pytest.mark.slow),
                                  pytest.param("uniaxial2d", marks=pytest.mark.slow),
                                  pytest.param("shear2d", marks=pytest.mark.slow), "pointforce2d"])
def test_paper_table_starts(tmp_path, name):
    """The paper-scale table line runs (checked for 3000 steps, not to the end): ~5-10 s each."""
    from conftest import REPO, run_yade, write_table
    rows = [ln.split() for ln in open(os.path.join(REPO, "scenarios", name + ".table"))
            if ln.strip() and not ln.startswith("#")]
    params = {k: v for k, v in zip(rows[0], rows[1]) if k != "description"}
    params = {k: eval(v) for k, v in params.items()}  # table values are Python literals
    params.update(maxSteps=3000, outdir=str(tmp_path))
    r = run_yade(os.path.join("scenarios", name + ".py"), params, cwd=str(tmp_path), timeout=300)
    assert r.returncode == 0, r.stdout[-3000:]
    (path,) = glob.glob(str(tmp_path / "*-partial.npz"))
    st = load_state(path)
    assert st.meta["partial"] is True and st.meta["step"] == 3000
    assert st.meta["params"]["kn"] == 1.336e5 and st.meta["params"]["dtDiv"] == 50.0
    assert st.n_grains > 5000


def test_dilute_pack_geometry():
    """The scenes' initial packs: spacing honoured (minimum image along periodic x), seeded, sized."""
    from yadescripts import packers as packing
    rng = np.random.default_rng(7)
    n = packing.n_for_fraction((30.0, 30.0), 0.1, 2)
    assert n == round(0.1 * 900 / (np.pi / 4 * (0.64 + 0.96 + 1.44) / 3))
    pos = packing.dilute_positions(n, (0, 0, 0), (30.0, 30.0, 0), rng, 1.5, 2, periodic=(True, False, False))
    d = pos[:, None, :2] - pos[None, :, :2]
    d[..., 0] -= 30.0 * np.round(d[..., 0] / 30.0)
    dist = np.sqrt((d ** 2).sum(-1)) + np.eye(n) * 1e9
    assert dist.min() >= 1.5
    assert np.all(pos[:, 2] == 0) and pos[:, 0].min() >= 0 and pos[:, 1].max() <= 30.0
    again = packing.dilute_positions(n, (0, 0, 0), (30.0, 30.0, 0), np.random.default_rng(7), 1.5, 2,
                                     periodic=(True, False, False))
    assert np.array_equal(pos, again)
    diam = packing.diameters(1000, rng)
    assert 0.8 <= diam.min() and diam.max() <= 1.2 and abs(diam.mean() - 1.0) < 0.01
    from granperc.errors import GranpercError
    with pytest.raises(GranpercError, match="cannot place"):
        packing.dilute_positions(200, (0, 0, 0), (10.0, 10.0, 0), rng, 1.5, 2)


@needs_yade
def test_iso2d_load_bearing_stop_and_snapshots(tmp_path):
    """keGrains='bearing': the stop and the snapshots use the load-bearing grains, which are exactly the
    non-rattlers of granperc.analysis.packing.PackingStats on the saved state (one definition on both sides)."""
    from conftest import run_scene
    from granperc.analysis.packing import PackingStats
    r = run_scene("iso2d", dict(L=8.0, tRamp=20.0, keStop=1e-8, keGrains="bearing", keSnapshots="1e-6",
                                tMax=600.0), tmp_path)
    assert r.returncode == 0, r.stdout[-3000:]
    st = load_state(state_file(tmp_path, "iso2d-L8-seed1"))
    assert st.meta["ke_bearing"] < 1e-8 <= st.meta["ke_per_grain"] * 10   # rattlers keep far more
    assert st.meta["ke_rattler_fraction"] > 0.5
    pk = PackingStats().compute(st)
    assert abs(st.meta["n_bearing"] - (st.n_grains - int(pk.rattler.sum()))) <= 1
    snap = load_state(state_file(tmp_path, "iso2d-L8-seed1", "-keb1e-06"))   # bearing KE passed 1e-6 first
    assert snap.meta["snapshot"] == dict(criterion="bearing", threshold=1e-6)
    assert snap.meta["ke_bearing"] < 1e-6 and snap.meta["time"] <= st.meta["time"]


def summary_of(state_path):
    """The run summary ``PATH.summary.json`` written next to the state ``PATH.npz``."""
    import json
    path = state_path[:-4] + ".summary.json"
    assert os.path.exists(path), sorted(os.listdir(os.path.dirname(state_path)))
    with open(path) as f:
        return json.load(f)


@needs_yade
def test_summary_next_to_each_state(pointforce_dir, tmp_path):
    """Every state a scene writes has its run summary PATH.summary.json beside it, with the state's steps,
    time, scene, parameters and grains, a status ('final' / 'snapshot' / 'partial') and the run's cost;
    no temporary file is left, and a state glob does not pick the summaries up."""
    for suffix, status in (("", "final"), ("-before", "snapshot")):
        path = state_file(pointforce_dir, "pointforce2d-W8-H5-seed4", suffix)
        st, s = load_state(path), summary_of(path)
        assert s["status"] == status and s["scene"] == "pointforce2d" == st.meta["scene"]
        assert s["steps"] == st.meta["step"] and s["time"] == st.meta["time"]
        assert s["params"] == st.meta["params"] and s["cpu_s"] == st.meta["cpu_s"]
        assert s["n_grains"] == st.n_grains and s["n_contacts"] == st.n_contacts
        assert s["n_bodies"] > st.n_grains and s["wall_s"] > 0 and s["body_steps_per_s"] > 0
        assert s["ke_per_grain"] == st.meta["ke_per_grain"] < 1e-6
        assert s["progress"] and s["progress"][-1]["step"] <= s["steps"]
    assert not [f for f in os.listdir(str(pointforce_dir)) if f.endswith(".tmp") or ".tmp" in f]
    assert all(f.endswith(".npz") for f in glob.glob(str(pointforce_dir / "*.npz")))
    # a maxSteps stop: the partial state's summary says so
    part = tmp_path / "partial"
    part.mkdir()
    _run("uniaxial2d", dict(L=10, tRamp=20.0, keStop=1e-5, tMax=300.0, seed=2, maxSteps=2000), part)
    path = state_file(part, "uniaxial2d-L10-seed2", "-partial")
    s = summary_of(path)
    assert s["status"] == "partial" and s["steps"] == load_state(path).meta["step"] == 2000


@needs_yade
def test_uniaxial2d_family_features(tmp_path):
    """uniaxial2d has iso2d's stage: the load-bearing KE stop, KE snapshots and the contact-network check
    (pContact='yy': Love-Weber sigma_yy of the contacts over sigma in the metadata)."""
    _run("uniaxial2d", dict(L=10, tRamp=20.0, keStop=1e-7, keGrains="bearing", keSnapshots="1e-5",
                            pContact="yy", tMax=400.0, seed=2), tmp_path)
    st = load_state(state_file(tmp_path, "uniaxial2d-L10-seed2"))
    assert st.meta["ke_bearing"] < 1e-7
    assert st.meta["p_contact"] == pytest.approx(ContactStress().compute(st).tensor[1, 1] / 0.75, rel=1e-9)
    assert 0.8 < st.meta["p_contact"] < 1.2
    snap = load_state(state_file(tmp_path, "uniaxial2d-L10-seed2", "-keb1e-05"))   # bearing KE passed 1e-5 first
    assert snap.meta["snapshot"] == dict(criterion="bearing", threshold=1e-5)
    assert snap.meta["ke_bearing"] < 1e-5 and snap.meta["time"] <= st.meta["time"]
    assert summary_of(state_file(tmp_path, "uniaxial2d-L10-seed2", "-keb1e-05"))["status"] == "snapshot"
