"""yadescripts.granperc_export on a user's own YADE script (issue 32, item 1).

The script below is written the way a YADE user writes one (SI units, its
own materials and engines, ``pack.SpherePack.makeCloud``): about a hundred
spheres and two clumps poured onto a ``utils.wall`` floor inside a box of
``geom.facetBox`` side facets with one side a ``utils.box`` plate; nothing
of the project's scenes or packers. A PyRunner calls the callback every
4000 steps; after the run the script calls it once more and writes what
YADE itself holds (``O.interactions``, body states, ``O.forces``) to
``ref.npz``. The test checks the exported state against that record:

* grain-grain contacts: the same id pairs, normal and tangential forces;
* wall contacts: one per real interaction of a grain with a non-sphere
  body (Wall, Facet and Box each present), each a virtual wall particle
  whose unit vector from the grain is YADE's contact normal, whose radius
  is the contact distance (the plane distance for a Wall, r - pen/2 for a
  Facet or Box, as YADE places the contact point), mirror image of the
  grain centre through the contact point; its force and velocity those of
  the wall body (their sum over a body is ``O.forces.f`` of that body);
* wall names: floor z-, facets x-, y-, y+, the plate x+;
* clump members are grains with their own contacts, the clump body absent;
* velocities and angular velocities as YADE holds them;
* ``PackingStats.z_all`` equals (2 grain-grain + wall contacts) / grains
  counted from ``O.interactions``; ``ContactStress`` times its volume
  equals the Love-Weber sum computed from YADE's contact points and forces;
  ``Percolation`` gives a defined r_span along z;
* the periodic states written by the PyRunner load and validate;
* a second export of the same scene with a clump and two grains named wall
  spheres (``wall_clumps``, ``wall_ids``, ``wall_sides``) and a given box:
  their contacts with wall bodies left out (wall-wall), the others kept;
  bad arguments give one-line GranpercErrors;
* a 2D script (discs in the x-y plane, three ``utils.wall`` planes): a 2D
  state, walls named by the planes' axes, every interaction exported, the
  virtual particles touching their planes from outside, the area fraction
  in the planes and the grains' top, the default and a given
  percolation axis.
"""

import glob
import os

import numpy as np
import pytest

from conftest import run_yade
from granperc.analysis.packing import PackingStats
from granperc.analysis.percolation import Percolation
from granperc.state import load_state
from granperc.analysis.stress import ContactStress

SCRIPT = r'''
# A user's script: spheres and clumps poured into a box (SI units).
from yade import pack, utils, geom
from yade import *
import numpy as np
from yadescripts import granperc_export

L, H, t = 0.06, 0.20, 0.004
O.materials.append(FrictMat(young=5e6, poisson=0.3, frictionAngle=0.5, density=2600, label='grains'))
O.materials.append(FrictMat(young=5e6, poisson=0.3, frictionAngle=0.3, density=2600, label='walls'))
floor = O.bodies.append(utils.wall(0.0, axis=2, sense=1, material='walls'))
facets = O.bodies.append(geom.facetBox((L / 2, L / 2, H / 2), (L / 2, L / 2, H / 2), wallMask=1 + 4 + 8,
                                        material='walls'))
plate = O.bodies.append(utils.box((L + t, L / 2, H / 2), (t, L / 2, H / 2), fixed=True, material='walls'))
sp = pack.SpherePack()
sp.makeCloud((0.006, 0.006, 0.006), (L - 0.006, L - 0.006, 0.13), rMean=0.005, rRelFuzz=0.1, num=110, seed=3)
grains = [O.bodies.append(utils.sphere(c, r, material='grains')) for c, r in sp]
clumps = []
for x in (0.018, 0.042):
    cid, mem = O.bodies.appendClumped([utils.sphere((x, L / 2, 0.15), 0.005, material='grains'),
                                       utils.sphere((x + 0.008, L / 2, 0.152), 0.005, material='grains')])
    clumps.append((cid, mem))
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Wall_Aabb(), Bo1_Facet_Aabb(), Bo1_Box_Aabb()]),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom(),
                     Ig2_Box_Sphere_ScGeom()],
                    [Ip2_FrictMat_FrictMat_FrictPhys()], [Law2_ScGeom_FrictPhys_CundallStrack()]),
    NewtonIntegrator(gravity=(0, 0, -9.81), damping=0.4),
    PyRunner(command="granperc_export('run/pour-{iter:06d}.npz', perc_axes='z')", iterPeriod=4000),
]
O.dt = 0.5 * PWaveTimeStep()
O.run(14000, True)
st = granperc_export('final.npz', perc_axes='z')

# what YADE holds, for the test
def rewound(b):
    return np.array(b.state.pos) - np.array(b.state.vel) * O.dt
rows = []
for i in O.interactions:
    if not i.isReal or i.geom.penetrationDepth <= 0:
        continue
    b1, b2 = O.bodies[i.id1], O.bodies[i.id2]
    rows.append((i.id1, i.id2, isinstance(b1.shape, Sphere), isinstance(b2.shape, Sphere),
                 *i.phys.normalForce, *i.phys.shearForce, *i.geom.normal, *i.geom.contactPoint,
                 i.geom.penetrationDepth))
bodies = [b for b in O.bodies if not b.isClump]
np.savez('ref.npz', inter=np.array(rows, dtype=float),
         ids=np.array([b.id for b in bodies]),
         shape=np.array([type(b.shape).__name__ for b in bodies]),
         pos=np.array([rewound(b) for b in bodies]), radius=np.array([getattr(b.shape, 'radius', 0.0) for b in bodies]),
         vel=np.array([tuple(b.state.vel) for b in bodies]), angvel=np.array([tuple(b.state.angVel) for b in bodies]),
         force=np.array([tuple(O.forces.f(b.id)) for b in bodies]),
         clump_member=np.array([b.isClumpMember for b in bodies]),
         clump_ids=np.array([c for c, _ in clumps]), floor=floor, facets=np.array(facets), plate=plate,
         dt=O.dt, iter=O.iter)

# the same scene with the first clump and two grains named wall spheres, and a given box
import json
cid0 = clumps[0][0]
st2 = granperc_export('walls.npz', perc_axes='z', wall_clumps=[cid0], wall_ids=[grains[0], grains[1]],
                      wall_sides={cid0: 'z+', grains[0]: 'x-', grains[1]: 'x-'},
                      box=((None, None, -0.5), (None, None, 0.5)), boundary_width=0.02)
errors = {}
for key, kw in (('axes', dict(perc_axes='w')), ('box', dict(box='auto')), ('side', dict(wall_sides={0: 'top'})),
                ('dim', dict(dim=4)), ('allwalls', dict(wall_material='grains'))):
    try:
        granperc_export('never.npz', save=False, **kw)
    except Exception as exc:
        errors[key] = type(exc).__name__ + ': ' + str(exc)
json.dump(errors, open('errors.json', 'w'))
print('USER-SCRIPT-DONE', O.iter, len(O.interactions), st.n_contacts)
'''


@pytest.fixture(scope="module")
def user_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("user_yade")
    (d / "pour.py").write_text(SCRIPT)
    p = run_yade(str(d / "pour.py"), cwd=str(d), timeout=300)
    assert p.returncode == 0 and "USER-SCRIPT-DONE" in p.stdout, p.stdout[-3000:]
    ref = dict(np.load(d / "ref.npz"))
    return d, load_state(d / "final.npz"), ref


def split(ref):
    inter = ref["inter"]
    a, b = inter[:, 0].astype(int), inter[:, 1].astype(int)
    s1, s2 = inter[:, 2] > 0, inter[:, 3] > 0
    return inter, a, b, s1, s2


def test_grain_contacts_match_yade(user_run):
    d, st, ref = user_run
    inter, a, b, s1, s2 = split(ref)
    gg = s1 & s2
    virt = st.meta["virtual_walls"]
    first = virt["first_id"]
    real = st.contacts[:, 1] < first
    assert st.n_contacts == len(inter)            # every real interaction, once
    assert int(real.sum()) == int(gg.sum()) > 50
    want = {(int(x), int(y)): k for k, (x, y) in enumerate(zip(a[gg], b[gg]))}
    got = {(int(x), int(y)): k for k, (x, y) in enumerate(st.contacts[real])}
    assert set(got) == set(want)
    rows = np.array([got[p] for p in want])
    sel = inter[gg]
    np.testing.assert_allclose(st.fn[real][rows], np.linalg.norm(sel[:, 4:7], axis=1), rtol=1e-13)
    np.testing.assert_allclose(st.ft[real][rows], -sel[:, 7:10], rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(st.cpoint[real][rows], sel[:, 13:16], rtol=1e-13)


def test_wall_contacts_are_virtual_particles(user_run):
    d, st, ref = user_run
    inter, a, b, s1, s2 = split(ref)
    wall_rows = np.flatnonzero(s1 ^ s2)
    shape = dict(zip(ref["ids"].tolist(), ref["shape"].tolist()))
    body = np.where(s1[wall_rows], b[wall_rows], a[wall_rows])
    kinds = {k: int(sum(shape[int(x)] == k for x in body)) for k in ("Wall", "Facet", "Box")}
    assert min(kinds.values()) > 0, kinds                      # floor, facets and the plate all touched
    virt = st.meta["virtual_walls"]
    assert st.meta["n_wall_contacts"] == virt["n"] == len(wall_rows)
    assert int(np.count_nonzero(st.wall >= 0)) == len(wall_rows)  # no wall spheres: one particle per contact
    row = {int(i): k for k, i in enumerate(st.ids)}
    pos_ref = dict(zip(ref["ids"].tolist(), ref["pos"]))
    rad_ref = dict(zip(ref["ids"].tolist(), ref["radius"]))
    member = dict(zip(ref["ids"].tolist(), ref["clump_member"].tolist()))
    byid = {(int(g), int(w)): virt["first_id"] + k for k, (g, w) in enumerate(zip(virt["grain"], virt["body"]))}
    names = {w.name for w in st.walls}
    assert names == {"x-", "x+", "y-", "y+", "z-"}
    side = {"Wall": {"z-"}, "Box": {"x+"}, "Facet": {"x-", "y-", "y+"}}
    cid = {(int(x), int(y)): k for k, (x, y) in enumerate(st.contacts)}
    wall_force = {}
    checked = 0
    for q in wall_rows:
        grain_first = bool(s1[q])
        g, w = (a[q], b[q]) if grain_first else (b[q], a[q])
        v = byid[(int(g), int(w))]
        k = cid[(int(g), v)]
        rv = row[v]
        n = inter[q, 10:13] * (1 if grain_first else -1)           # from the grain towards the body
        xg = st.pos[row[int(g)]]
        u = (st.pos[rv] - xg) / np.linalg.norm(st.pos[rv] - xg)
        np.testing.assert_allclose(u, n / np.linalg.norm(n), atol=1e-12)
        cp = inter[q, 13:16]
        np.testing.assert_allclose(0.5 * (st.pos[rv] + xg), cp, atol=1e-12)   # mirror image through cp
        np.testing.assert_allclose(st.radius[rv], np.dot(cp - xg, n), rtol=1e-12)
        assert st.fn[k] == pytest.approx(np.linalg.norm(inter[q, 4:7]), rel=1e-13)
        np.testing.assert_allclose(st.ft[k], inter[q, 7:10] * (-1 if grain_first else 1), atol=1e-15)
        assert st.walls[st.wall[rv]].name in side[shape[int(w)]]
        if not member[int(g)]:   # exact rewound positions: YADE's contact-point conventions
            r, pen = rad_ref[int(g)], inter[q, 16]
            np.testing.assert_allclose(xg, pos_ref[int(g)], rtol=1e-15, atol=1e-15)
            want = r - pen if shape[int(w)] == "Wall" else r - 0.5 * pen
            assert st.radius[rv] == pytest.approx(want, rel=1e-9)
            checked += 1
        wall_force[int(w)] = wall_force.get(int(w), 0) + st.force[rv]
    assert checked > 20
    force_ref = dict(zip(ref["ids"].tolist(), ref["force"]))
    for w, f in wall_force.items():                      # sum over a body's virtual particles = O.forces.f
        np.testing.assert_allclose(f, force_ref[w], rtol=1e-9, atol=1e-12 * np.abs(force_ref[w]).max() + 1e-15)


def test_clumps_velocities_and_ids(user_run):
    d, st, ref = user_run
    ids = st.ids.tolist()
    for c in ref["clump_ids"]:
        assert int(c) not in ids                          # the clump body is a container
    members = ref["ids"][ref["clump_member"]]
    assert len(members) == 4 and all(int(m) in ids for m in members)
    grains = st.wall < 0
    assert st.n_grains == 110 + 4 == st.meta["n_grains"] and st.meta["n_clumps"] == 2
    touching = set(st.contacts.reshape(-1).tolist())
    assert any(int(m) in touching for m in members)
    row = {int(i): k for k, i in enumerate(st.ids)}
    for i, v, w, x, r in zip(ref["ids"], ref["vel"], ref["angvel"], ref["pos"], ref["radius"]):
        if int(i) in row and grains[row[int(i)]]:
            np.testing.assert_array_equal(st.vel[row[int(i)]], v)
            np.testing.assert_array_equal(st.angvel[row[int(i)]], w)
            np.testing.assert_array_equal(st.pos[row[int(i)]], x)
            assert st.radius[row[int(i)]] == r
    assert st.meta["step"] == int(ref["iter"]) and st.dim == 3 and st.perc_axes == (2,)
    np.testing.assert_allclose(st.gravity, [0, 0, -9.81])
    assert st.boundary_width == pytest.approx(2 * np.mean(st.radius[grains]))
    # the box: the floor plane below, the facets and the plate at the sides, the grains' top above
    assert st.box_lo[2] <= 0 and st.box_lo[0] <= 0 and st.box_hi[0] >= 0.06 + 0.008 - 1e-12
    assert st.box_hi[2] == pytest.approx(np.max(st.pos[grains, 2] + st.radius[grains]))


def test_analysis_counts_wall_contacts(user_run):
    d, st, ref = user_run
    inter, a, b, s1, s2 = split(ref)
    loaded = np.linalg.norm(inter[:, 4:7], axis=1) > 0
    n_gg, n_gw = int(np.sum(s1 & s2 & loaded)), int(np.sum((s1 ^ s2) & loaded))
    ps = PackingStats().compute(st)
    assert ps.n_grains == 114
    assert ps.z_all == pytest.approx((2 * n_gg + n_gw) / 114, rel=1e-12)
    assert 0.3 < ps.fraction < 0.75 and ps.z > 3
    # Love-Weber from YADE's own contact points and forces (arm x_c - x_p at each grain end)
    pos = dict(zip(ref["ids"].tolist(), ref["pos"]))
    sig = np.zeros((3, 3))
    for q in range(len(inter)):
        f1 = -(inter[q, 4:7] + inter[q, 7:10])       # YADE's force on id1
        c = inter[q, 13:16]
        for i, f, sph in ((a[q], f1, s1[q]), (b[q], -f1, s2[q])):
            if sph:
                sig -= np.outer(c - pos[int(i)], f)
    cs = ContactStress().compute(st)
    np.testing.assert_allclose(cs.tensor * cs.volume, sig, rtol=1e-6, atol=1e-9 * np.abs(sig).max())
    assert cs.tensor[2, 2] > 0
    p = Percolation().compute(st)
    assert p.defined[2] and 0.0 <= p.r_span_max <= 1.0


def test_periodic_runner_states(user_run):
    d, st, ref = user_run
    files = sorted(glob.glob(os.path.join(d, "run", "pour-*.npz")))
    assert [os.path.basename(f) for f in files] == [f"pour-{k:06d}.npz" for k in (4000, 8000, 12000)]
    for f in files:
        s = load_state(f)
        assert s.meta["exporter"] == "yadescripts.granperc_export" and s.vel.shape == (s.n_particles, 3)
        assert int(os.path.basename(f)[5:11]) == s.meta["step"]


def test_wall_spheres_selected_and_box_given(user_run):
    d, st, ref = user_run
    s2 = load_state(d / "walls.npz")
    inter, a, b, s1, s2_ = split(ref)
    members = [int(m) for m in ref["ids"][ref["clump_member"]]][:2]   # the first clump's members
    row = {int(i): k for k, i in enumerate(s2.ids)}
    names = [w.name for w in s2.walls]
    assert s2.n_grains == 114 - 4
    assert {names[s2.wall[row[m]]] for m in members} == {"z+"}
    g0, g1 = int(ref["ids"][ref["shape"] == "Sphere"][0]), int(ref["ids"][ref["shape"] == "Sphere"][1])
    assert names[s2.wall[row[g0]]] == names[s2.wall[row[g1]]] == "x-"
    wallsph = set(members) | {g0, g1}
    # contacts: grain-grain and grain-wall sphere kept as they are; wall sphere-wall sphere and wall
    # sphere-body dropped; grain-body as virtual particles
    sph = s1 & s2_
    keep_real = sph & ~(np.isin(a, list(wallsph)) & np.isin(b, list(wallsph)))
    body_grain = (s1 ^ s2_) & ~np.isin(np.where(s1, a, b), list(wallsph))
    assert s2.n_contacts == int(keep_real.sum() + body_grain.sum())
    assert s2.meta["n_wall_contacts"] == int(body_grain.sum())
    assert int(((s1 ^ s2_) & np.isin(np.where(s1, a, b), list(wallsph))).sum()) > 0   # some were dropped
    assert s2.box_lo[2] == -0.5 and s2.box_hi[2] == 0.5 and s2.boundary_width == 0.02


def test_bad_arguments_one_line_errors(user_run):
    import json

    d, st, ref = user_run
    err = json.load(open(d / "errors.json"))
    assert err["axes"] == "GranpercError: perc_axes: 'w' is not a list of axes (use x, y, z or 0, 1, 2)"
    assert err["box"] == "GranpercError: granperc_export: box must be 'walls' or (lo, hi), got 'auto'"
    assert err["side"] == "GranpercError: wall_sides[0]: 'top' is not a side (one of x-, x+, y-, y+, z-, z+)"
    assert err["dim"] == "GranpercError: granperc_export: dim must be 2 or 3, got 4"
    assert err["allwalls"].startswith("GranpercError: granperc_export: the scene has no grains")
    assert all("\n" not in m for m in err.values())


SCRIPT_2D = r'''
# A user's 2D script: discs (spheres moving in the x-y plane) settling in a box of three utils.wall planes.
from yade import utils
from yade import *
import numpy as np
from yadescripts import granperc_export

O.materials.append(FrictMat(young=2e4, poisson=0.3, frictionAngle=0.4, density=1.9))
walls = [O.bodies.append(utils.wall(0.0, axis=0)), O.bodies.append(utils.wall(8.0, axis=0)),
         O.bodies.append(utils.wall(0.0, axis=1))]
rng = np.random.default_rng(5)
grains = []
for k in range(54):
    b = utils.sphere((0.85 + 1.25 * (k % 6) + rng.uniform(-0.1, 0.1), 0.7 + 1.15 * (k // 6), 0.0),
                     0.5 * rng.uniform(0.8, 1.1))
    b.state.blockedDOFs = 'zXY'
    grains.append(O.bodies.append(b))
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Wall_Aabb()]),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom()],
                    [Ip2_FrictMat_FrictMat_FrictPhys()], [Law2_ScGeom_FrictPhys_CundallStrack()]),
    NewtonIntegrator(gravity=(0, -1, 0), damping=0.5),
]
O.dt = 0.5 * PWaveTimeStep()
O.run(6000, True)
granperc_export('default.npz')
granperc_export('y.npz', perc_axes='y')
n_wall = sum(1 for i in O.interactions if i.isReal and (i.id1 in walls or i.id2 in walls))
n_all = sum(1 for i in O.interactions if i.isReal)
np.savez('ref2d.npz', n_wall=n_wall, n_all=n_all, top=max(O.bodies[g].state.pos[1] - O.bodies[g].state.vel[1] * O.dt
                                                                 + O.bodies[g].shape.radius for g in grains))
print('USER-2D-DONE', O.iter, n_all, n_wall)
'''


def test_user_2d_script(tmp_path):
    (tmp_path / "box2d.py").write_text(SCRIPT_2D)
    p = run_yade(str(tmp_path / "box2d.py"), cwd=str(tmp_path), timeout=300)
    assert p.returncode == 0 and "USER-2D-DONE" in p.stdout, p.stdout[-3000:]
    ref = np.load(tmp_path / "ref2d.npz")
    st = load_state(tmp_path / "default.npz")
    assert st.dim == 2 and st.n_grains == 54
    assert [w.name for w in st.walls] == ["x-", "x+", "y-"]
    assert st.perc_axes == (0,)                      # the only axis walled on both sides
    assert st.n_contacts == int(ref["n_all"]) and st.meta["n_wall_contacts"] == int(ref["n_wall"]) > 10
    v = st.wall >= 0
    assert np.all(st.pos[:, 2] == 0.0)                # virtual particles in the plane
    # a Wall's contact point is on the plane: the virtual particle touches the plane from outside
    for k, w in enumerate(st.walls):
        on = st.wall == k
        face = st.pos[on, w.axis] - w.side * st.radius[on]
        np.testing.assert_allclose(face, {"x-": 0.0, "x+": 8.0, "y-": 0.0}[w.name], atol=1e-12)
    ps = PackingStats().compute(st)
    # area fraction: the domain is the walls' planes (x 0..8, floor y = 0) and the grains' top
    g = st.wall < 0
    area = np.sum(np.pi * st.radius[g] ** 2)
    assert ps.fraction == pytest.approx(area / (8.0 * float(ref["top"])), rel=1e-12)
    assert 0.5 < ps.fraction < 0.9
    sy = load_state(tmp_path / "y.npz")
    assert sy.perc_axes == (1,) and sy.box_hi[1] == pytest.approx(float(ref["top"]))
    p = Percolation().compute(sy)
    assert p.defined[1] and 0.0 <= p.r_span_max <= 1.0
    assert int(np.count_nonzero(v)) == st.meta["n_wall_contacts"]
