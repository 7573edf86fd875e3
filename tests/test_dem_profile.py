"""Issue 15: the scene profiler (benchmarks/dem_profile.py), the runner's shared passes (yadescripts.stop),
the wall forces by utils.sumForces, the walls sized to the box, and the LAMMPS box (benchmarks/dem_scenes.py).

Real YADE (and LAMMPS where installed) runs; each asserts a number that a wrong implementation changes.
"""

import os
import sys

import pytest

from conftest import REPO, small_wall_scene, yade_printed

BENCH = os.path.join(REPO, "benchmarks")
sys.path[:0] = [BENCH]

import dem_profile  # noqa: E402
import dem_scenes  # noqa: E402  (benchmarks/dem_scenes.py: the scenes before/after, LAMMPS)

TINY = dict(L=6.0, tRamp=3.0, tMax=200.0, reportDt=2.0, maxOverlap=0.05, keStop=1e-4, keGrains="bearing", seed=2)

#: A scene of grains and one particle wall with random velocities and contacts: the old Python loops
#: (KE, load-bearing KE, guard overlap, wall force) against the shared passes and utils.sumForces.
EQUIV = r'''
import math, sys
''' + small_wall_scene(3) + r'''
O.run(30000, True)
for i in ids:
    O.bodies[i].state.angVel = tuple(rng.normal(size=3) * (0, 0, 1))
def ke_loop(ids):
    ke = 0.0
    for i in ids:
        s = O.bodies[i].state
        v, w, inertia = s.vel, s.angVel, s.inertia
        ke += 0.5 * s.mass * v.squaredNorm() + 0.5 * (inertia[0] * w[0] ** 2 + inertia[1] * w[1] ** 2 + inertia[2] * w[2] ** 2)
    return ke / len(ids)
f = np.zeros(3)
for m in W.members:
    f += np.asarray(O.forces.f(m))
ov = 0.0
n_iter = 0
for it in O.interactions:
    n_iter += 1
    if it.isReal and it.geom.penetrationDepth > ov:
        ov = it.geom.penetrationDepth
g = guard.Guard(ids, (-1e9, -1e9, -1), (1e9, 1e9, 1), max_overlap=1.0)
ok = g.check(stop.ke_per_grain(ids))
bear = stop.bearing_ids(ids)
kb, frac, nb = stop.ke_bearing(ids)
total = ke_loop(ids) * len(ids)
kb_old = ke_loop(bear) * len(bear)
print("EQUIV " + repr(dict(
    ke_same=stop.ke_per_grain(ids) == ke_loop(ids), ke=ke_loop(ids),
    kb_same=kb == kb_old / len(bear), frac_same=frac == (total - kb_old) / total, nb=nb, n=len(ids),
    force_same=bool(np.all(W.contact_force() == f)), fy=float(f[1]),
    load_same=W.normal_load() == float(-1 * f[1]),
    ov_same=g.largest_overlap == ov, ov=ov, gov=g.largest_overlap, ok=ok, why=guard._failure[:1], n_iter=n_iter, n_real=O.interactions.countReal())))
'''


def _equiv(tmp_path):
    return yade_printed(tmp_path, EQUIV, "EQUIV")


def test_shared_passes_give_the_same_floats(tmp_path):
    r = _equiv(tmp_path)
    # the settled bed has contacts, a loaded wall and moving grains: the comparisons are not of zeros
    assert r["ke"] > 0 and r["fy"] < -1.0 and r["ov"] > 0 and 0 < r["nb"] < r["n"], r
    assert r["ke_same"] and r["kb_same"] and r["frac_same"]
    assert r["force_same"] and r["load_same"]
    assert r["ov_same"] and r["ok"], r


def test_profile_of_a_tiny_iso2d(tmp_path):
    dem_profile.CASES["tiny"] = ("iso2d", TINY, "test")
    try:
        r = dem_profile.run_case("tiny", REPO, str(tmp_path))
        c = dem_profile.run_case("tiny", REPO, str(tmp_path), mode="cost", tag="-cost")
    finally:
        del dem_profile.CASES["tiny"]
    assert r["status"] == 0 and r["steps"] > 1000
    names = [e["name"] for e in r["engines"]]
    assert names[:4] == ["ForceResetter", "InsertionSortCollider", "InteractionLoop", "NewtonIntegrator"]
    runner = [e for e in r["engines"] if e["name"] == "PyRunner"][0]
    # the PyRunner ran once per stage call; the profiled stage calls are those calls
    assert runner["count"] == r["runner"]["calls"] > 10
    # YADE's engine times (wall clock) are a part of the run's wall time (one thread)
    assert 0.2 * r["wall_run"] < r["engines_s"] <= 1.01 * r["wall_run"]
    assert r["cpu_run"] <= 1.05 * r["wall_run"]
    assert r["python_groups"]["kinetic energy (stop.ke_per_grain)"] > 0
    assert r["python_groups"]["guard (Guard.check)"] > 0
    assert any(t["func"] == "stop.py:grain_pass" for t in r["python_top"])
    fin = [s for s in r["states"] if s["status"] == "final"]
    assert len(fin) == 1 and fin[0]["steps"] <= r["steps"]
    # the cost mode runs the same scene without timing: same steps (deterministic), no profile
    assert c["steps"] == r["steps"] and c["python_top"] == [] and all(e["exec_s"] == 0 for e in c["engines"])
    cells = dem_profile.summary_rows(r)
    assert abs(sum(v[1] for v in cells.values()) - 1.0) < 1e-9


def test_table_row_reader(tmp_path):
    names, values, line = dem_profile.table_row(os.path.join(REPO, "scenarios", "iso2d-fast.table"))
    assert names[0] == "description" and values[0] == "iso2d-fast-L20-s1" and line == 5
    scene, params = dem_profile.case_params("iso2d-fast-row", REPO)
    assert scene == "iso2d" and params["L"] == "20.0" and params["seed"] == "1" and "description" not in params


def test_iso2d_start_matches_the_scene():
    # the LAMMPS data file's grains: the same count and first draws as scenarios/iso2d.py at L = 17.9
    pos, diam, L0, w = dem_scenes.iso2d_start(17.9, 1)
    assert len(diam) == 330 and 51.0 < L0 < 51.5
    assert 0.8 <= diam.min() and diam.max() <= 1.2
    assert {k: len(v) for k, v in w.items()} == {k: 54 for k in ("x-", "x+", "y-", "y+")}


@pytest.mark.skipif(dem_scenes.lammps_exe() is None, reason="LAMMPS (lmp) is not installed")
def test_lammps_box_runs_to_its_stop(tmp_path):
    pr = dict(L=6.0, kn=2e4, gammaN=87.82 * (2e4 / 1.336e5) ** 0.5, dtDiv=25.0, tRamp=3.0, sigma=2.45,
              keStop=1e-4, stressTol=0.01, checkEvery=100, tMax=200.0, reportDt=2.0)
    r = dem_scenes.lammps_iso2d(6.0, 2, pr, str(tmp_path))
    assert r["reached"], r["final"]
    # the box shrank from L0 (about 3.2 L) to about L: the walls moved under the stress control
    assert 4.5 < r["final"]["ext_x"] < 8.0 and 4.5 < r["final"]["ext_y"] < 8.0
    for k in ("sxlo", "sxhi", "sylo", "syhi"):
        assert abs(r["final"][k] - 2.45) <= 0.0245 + 1e-9
    assert r["steps"] > 1000 and r["loop_s"] > 0 and r["cpu_s"] > 0 and r["atoms"] == 37 + 80  # no wall-vs-CPU relation: the machine may be loaded
