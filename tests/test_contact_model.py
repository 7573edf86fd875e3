"""The contact model in real YADE: collisions, Coulomb cap, 2D constraint (SPEC section 1).

Each test writes a short YADE script that builds its bodies with
``yadescripts.model`` (the same code the scenes use), runs it with
``yade -n -x -j1`` and reads the JSON it prints.

Reference. The SPEC law for a head-on collision is the damped oscillator
``m_eff d'' = -k_n d - gamma_n m_eff d'`` with duration
``t_coll = pi / sqrt(k_n/m_eff - gamma_n^2/4)`` and restitution
``e_n = exp(-gamma_n t_coll/2)``. YADE's Law2_ScGeom_ViscElPhys_Basic clips
the normal force at zero, so near the end of the collision, where
``k_n d + gamma_n m_eff d' < 0``, there is no attraction. The grains then
separate a little faster: e comes out above the formula (measured: +0.011
for a mean pair, +0.020 on a wall), while the overlap ends within 0.1% of
t_coll. The tests therefore compare YADE with (a) an
independent fine-step integration of the CLIPPED equation (tight tolerance:
discretisation with dt = t_coll/50), and (b) the unclipped formula (the
documented difference, measured here, must have the sign clipping implies
and be small).
"""

import json
import math
import textwrap

import numpy as np
import pytest

from conftest import needs_yade, run_yade
from yadescripts.model import PUBLISHED, restitution, t_coll

KN, GN = PUBLISHED.kn, PUBLISHED.gamma_n


def _run_script(tmp_path, body):
    script = tmp_path / "probe.py"
    script.write_text(textwrap.dedent(body))
    r = run_yade(str(script), cwd=str(tmp_path), timeout=120)
    assert r.returncode == 0, r.stdout[-3000:]
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    assert lines, r.stdout[-3000:]
    return json.loads(lines[-1][7:])


def clipped_reference(kn, gamma_n, m_eff, v0=1.0, n=200000):
    """Fine-step velocity-Verlet solution (step 2 t_coll/n) of the CLIPPED oscillator.

    Returns (duration of overlap > 0, restitution).
    """
    tc = t_coll(kn, gamma_n, m_eff)
    h = 2.0 * tc / n
    d, v, t = 0.0, v0, 0.0
    while True:
        a = -max(kn * d + gamma_n * m_eff * v, 0.0) / m_eff
        vh = v + 0.5 * h * a
        d += h * vh
        a2 = -max(kn * d + gamma_n * m_eff * vh, 0.0) / m_eff
        v = vh + 0.5 * h * a2
        t += h
        if d <= 0.0:
            return t, -v / v0


COLLISION = """
import json, math, sys
from yade import O
from yadescripts.model import PUBLISHED, add_grain, wall_material, engines, WALL_MASK
from yadescripts.walls import line_wall
cp = PUBLISHED
cases = [(1.0, 1.0, False), (1.0, 1.2, False), (1.0, 1.0, True)]
out = []
for d1, d2, wall in cases:
    O.reset()
    a = add_grain(cp, (0, 0, 0), d1, dim=3)
    if wall:
        from yade import utils
        b = utils.sphere((0.5 * (d1 + d2) + 1e-3, 0, 0), 0.5 * d2, material=wall_material(cp), fixed=True)
        b.groupMask = WALL_MASK
        b = O.bodies.append(b)
        O.bodies[a].state.vel = (1.0, 0, 0)
    else:
        b = add_grain(cp, (0.5 * (d1 + d2) + 1e-3, 0, 0), d2, dim=3)
        m1, m2 = d1 ** 3, d2 ** 3
        O.bodies[a].state.vel = (m2 / (m1 + m2), 0, 0)     # relative speed 1, zero total momentum
        O.bodies[b].state.vel = (-m1 / (m1 + m2), 0, 0)
    O.engines = engines()
    O.dt = cp.dt(50.0)
    steps_overlap = steps_force = 0
    phys = None
    for k in range(2000):
        O.step()
        i = O.interactions[a, b] if O.interactions.has(a, b) else None
        if i is not None and i.isReal and i.geom.penetrationDepth > 0:
            steps_overlap += 1
            if i.phys.normalForce.norm() > 0:
                steps_force += 1
            phys = dict(kn=i.phys.kn, cn=i.phys.cn, ks=i.phys.ks, cs=i.phys.cs, mu=i.phys.tangensOfFrictionAngle)
        elif steps_overlap:
            break
    vrel = O.bodies[b].state.vel[0] - O.bodies[a].state.vel[0]
    out.append(dict(d1=d1, d2=d2, wall=wall, m1=O.bodies[a].state.mass, m2=O.bodies[b].state.mass,
                    dt=O.dt, steps_overlap=steps_overlap, steps_force=steps_force, e=vrel / 1.0, phys=phys))
print("RESULT " + json.dumps(out))
"""


@pytest.fixture(scope="module")
def collisions(tmp_path_factory):
    return _run_script(tmp_path_factory.mktemp("coll"), COLLISION)


@needs_yade
@pytest.mark.parametrize("case", [0, 1, 2], ids=["equal", "unequal", "wall"])
def test_head_on_collision(collisions, case):
    c = collisions[case]
    m_eff = 1.0 * c["d2"] ** 3 / (1.0 + c["d2"] ** 3) if not c["wall"] else 1.0
    # the law's parameters are exactly the SPEC's (series combination of the per-grain materials)
    assert c["phys"]["kn"] == pytest.approx(KN, rel=1e-12)
    assert c["phys"]["cn"] == pytest.approx(GN * m_eff, rel=1e-12)
    assert c["phys"]["ks"] == pytest.approx(2 / 7 * KN, rel=1e-12)
    assert c["phys"]["cs"] == pytest.approx(GN / 2 * m_eff, rel=1e-12)
    assert c["phys"]["mu"] == pytest.approx(0.5, rel=1e-12)
    tc = t_coll(KN, GN, m_eff)
    e0 = restitution(KN, GN, m_eff)
    t_ref, e_ref = clipped_reference(KN, GN, m_eff)
    dt = c["dt"]
    t_meas = c["steps_overlap"] * dt
    # (a) against the clipped law: the overlap is sampled once per step, so the
    # duration is known to +-1 step (dt <= t_coll/50 -> <= 2.9% for m_eff = 1/2..1);
    # velocity Verlet with 35-70 steps per collision puts e within 0.5%.
    assert abs(t_meas - t_ref) <= 1.01 * dt
    assert c["e"] == pytest.approx(e_ref, rel=5e-3)
    # (b) against the SPEC (unclipped) formula: clipping removes the attraction at the end,
    # so e is ABOVE exp(-gamma t_coll/2) (by 0.011 to 0.020 here); the overlap duration is
    # barely changed (the clipped phase is short): t_ref within 0.1% of t_coll
    assert 0.005 < c["e"] - e0 < 0.03
    assert abs(t_ref - tc) <= 1e-3 * tc
    assert abs(t_meas - tc) <= 1.01 * dt
    # the force-carrying part ends before the overlap does (the clipped phase)
    assert c["steps_force"] < c["steps_overlap"]


@needs_yade
def test_published_restitution_numbers():
    """The numbers quoted in docs/contact-model.md (pure formulas, no YADE)."""
    assert restitution(KN, GN, 0.5) == pytest.approx(0.7650, abs=1e-4)
    assert restitution(KN, GN, 1.0) == pytest.approx(0.6838, abs=1e-4)
    assert t_coll(KN, GN, 0.5) == pytest.approx(6.0996e-3, rel=1e-4)
    t_ref, e_ref = clipped_reference(KN, GN, 0.5)
    assert e_ref == pytest.approx(0.7762, abs=1e-3)
    assert clipped_reference(KN, GN, 1.0)[1] == pytest.approx(0.7040, abs=1e-3)


SLIDE = """
import json, math
from yade import O, utils
from yadescripts.model import PUBLISHED, add_grain, wall_material, engines, WALL_MASK
cp = PUBLISHED
R = 1.0                       # sum of radii (two d_p spheres)
h = R - 0.002                 # passes with up to 0.002 d_p overlap
A = utils.sphere((0, 0, 0), 0.5, material=wall_material(cp), fixed=True)
A.groupMask = WALL_MASK
A = O.bodies.append(A)
x0 = -math.sqrt(R * R - h * h) - 0.01
B = add_grain(cp, (x0, h, 0), 1.0, dim=3)
O.bodies[B].state.blockedDOFs = "xyzXYZ"    # imposed motion: slides over A at constant height
O.bodies[B].state.vel = (0.05, 0, 0)
O.engines = engines()
O.dt = cp.dt(50.0)
rows = []
for k in range(int(2 * abs(x0) / 0.05 / O.dt) + 10):
    O.step()
    if O.interactions.has(A, B) and O.interactions[A, B].isReal:
        i = O.interactions[A, B]
        n = i.geom.normal
        f = O.forces.f(B)
        fnv = f.dot(n)
        ft = (f - fnv * n).norm()
        rows.append((i.geom.penetrationDepth, abs(fnv), ft, i.phys.shearForce.norm(), i.phys.normalForce.norm()))
print("RESULT " + json.dumps(rows))
"""


@needs_yade
def test_coulomb_cap_sliding(tmp_path):
    rows = np.array(_run_script(tmp_path, SLIDE))
    assert len(rows) > 1000
    pen, fn, ft, spring, fn_law = rows.T
    assert fn.max() > 100  # the contact really is loaded (k_n * 0.002 = 267)
    loaded = fn > 1e-9
    # Coulomb cap on the total tangential force, every step of the pass
    assert np.all(ft[loaded] <= 0.5 * fn[loaded] * (1 + 1e-9) + 1e-12)
    # and the contact slides: the cap is reached over most of the pass
    sliding = np.abs(ft - 0.5 * fn) <= 1e-6 * np.maximum(fn, 1e-300)
    assert sliding[loaded].mean() > 0.8
    # the spring is never longer than the cap either
    assert np.all(spring[loaded] <= 0.5 * fn_law[loaded] * (1 + 1e-9) + 1e-12)


PLANE = """
import json, math
from yade import O
from yadescripts.model import PUBLISHED, add_grain, engines
cp = PUBLISHED
ids = [add_grain(cp, (0, 0, 0.0), 1.0, dim=2), add_grain(cp, (1.05, 0.4, 0.0), 1.1, dim=2),
       add_grain(cp, (2.2, -0.3, 0.0), 0.9, dim=2)]
O.bodies[ids[0]].state.vel = (1.0, 0.3, 0.0)
O.bodies[ids[0]].state.angVel = (0.0, 0.0, 5.0)
O.bodies[ids[2]].state.vel = (-1.0, 0.2, 0.0)
O.engines = engines(gravity=(0, -1, 0))
O.dt = cp.dt(50.0)
contacts = 0
for k in range(3000):
    O.step()
    contacts = max(contacts, len([i for i in O.interactions if i.isReal]))
zs = [O.bodies[i].state.pos[2] for i in ids]
vz = [O.bodies[i].state.vel[2] for i in ids]
wxy = [abs(O.bodies[i].state.angVel[0]) + abs(O.bodies[i].state.angVel[1]) for i in ids]
wz = [O.bodies[i].state.angVel[2] for i in ids]
ori = [list(O.bodies[i].state.ori.toAxisAngle()[0]) for i in ids]
ang = [O.bodies[i].state.ori.toAxisAngle()[1] for i in ids]
print("RESULT " + json.dumps(dict(z=zs, vz=vz, wxy=wxy, wz=wz, axis=ori, angle=ang, contacts=contacts)))
"""


@needs_yade
def test_2d_constraint(tmp_path):
    r = _run_script(tmp_path, PLANE)
    assert r["contacts"] >= 1                      # the grains did collide (oblique, with spin)
    assert max(abs(z) for z in r["z"]) == 0.0      # centres stay exactly in the plane
    assert max(abs(v) for v in r["vz"]) == 0.0
    assert max(r["wxy"]) == 0.0                    # no rotation out of the plane
    assert max(abs(w) for w in r["wz"]) > 0.1      # while in-plane rotation is free
    for ax, ang in zip(r["axis"], r["angle"]):     # orientation: a rotation about z only
        if abs(ang) > 1e-12:
            assert abs(ax[0]) < 1e-12 and abs(ax[1]) < 1e-12


@needs_yade
def test_restitution_option(tmp_path):
    """``en`` derives gamma_n so the (unclipped) pair restitution is exactly e_n; YADE follows it."""
    from yadescripts.model import MODEL_DEFAULTS, ContactParams
    p = dict(MODEL_DEFAULTS, en=0.7)
    cp = ContactParams.from_table(p)
    assert cp.restitution(0.5) == pytest.approx(0.7, abs=1e-12)
    assert cp.gamma_n == pytest.approx(116.6245, rel=1e-5)
    assert cp.gamma_t == pytest.approx(cp.gamma_n / 2)
    assert cp.kn == KN                                  # only the damping changes
    body = COLLISION.replace("cp = PUBLISHED", "cp = PUBLISHED.with_restitution(0.7)").replace(
        "cases = [(1.0, 1.0, False), (1.0, 1.2, False), (1.0, 1.0, True)]", "cases = [(1.0, 1.0, False)]")
    (c,) = _run_script(tmp_path, body)
    assert c["phys"]["cn"] == pytest.approx(cp.gamma_n * 0.5, rel=1e-12)
    t_ref, e_ref = clipped_reference(KN, cp.gamma_n, 0.5)
    assert c["e"] == pytest.approx(e_ref, rel=5e-3)
    assert 0.7 < c["e"] < 0.73                          # clipping again lifts e a little
