# -*- coding: utf-8 -*-
"""3D silo filled by raining under gravity, periodic along x (SPEC section 2, "silo, 3D").

Reproduces the 3D silo packings of Krishnaraj & Nott, PRL 124, 198002 (2020):
spheres (diameters uniform in [dMin, dMax]) in a periodic cell of period L =
``length`` along x, between two side walls (triangular lattices of fixed
spheres) 2W = ``width`` apart along y, on a lattice floor, gravity g along -z.
YADE's particle factories throw in periodic cells; the grains are created by
yadescripts.rain (minimum image along x).
Grains are created at random in a pouring region (area fraction
``pourFraction``, its bottom ``pourGap`` above the highest bed grain, its height
``pourHeight`` x H) that follows the free surface up, and rain down until the
grains in the silo fill it to H = ``height`` above the floor; then the packing
settles until the kinetic energy per grain (grains only) is below ``keStop``.
The state is written with box_hi along z at the measured free surface (the
analysis counts a grain within boundary_width of it as touching the top) and
with the total force on every particle (wall shear stress profiles); the wall
stress profile along the left wall is written as CSV.

Run alone (small default, 2W = 6, L = 6, H = 12, about a minute on one core)::

    yade -n -x -j1 scenarios/silo3d.py

Paper scale (2W = 20, L = 25, H = 265, published k_n, pouring fraction
0.01, KE/grain 1e-12; weeks on one core, see docs/scenes-3d.md)::

    yade-batch -j1 scenarios/silo3d.table scenarios/silo3d.py

Seed ensemble (10 seeds, small size)::

    yade-batch -j2 scenarios/silo3d-seeds.table scenarios/silo3d.py

Units: d_p = m_p = g = 1; stress in m_p g/d_p^2.
Exit status 0 on success; 2 for bad parameters or impossible geometry; 3 when
the run fails (instability, lost grains, not filled or settled by tMax).
"""
import math
import os
import sys
import time

import numpy as np
from yade import O, PyRunner

from yadescripts import guard, progress, stop
from yadescripts.export import checkpoint, export_state
from yadescripts.model import engines
from yadescripts.params import contact_params, read_params
from yadescripts.silo import build_silo, make_rain, wall_profile, wall_top_needed

SCENE = "silo3d"
DEFAULTS = dict(
    width=6.0,           # 2W, distance between the side walls' inner faces [d_p] (paper 20)
    length=6.0,          # L, period along x [d_p] (paper 25)
    height=12.0,         # fill height H above the floor [d_p] (paper 265)
    pourFraction=0.1,    # volume fraction in the pouring region (paper 0.01)
    pourGap=6.0,         # region bottom above the highest bed grain [d_p] (paper 5-10)
    pourHeight=0.5,      # region height / H (paper 1/3-1/2)
    keStop=1e-6,         # settled when KE/grain < keStop [m_p g d_p] (paper 1e-12)
    tMax=2000.0,         # fail if not filled and settled by then [sqrt(d_p/g)]
    checkDt=0.5,         # time between stage-runner calls [sqrt(d_p/g)] (iterPeriod = checkDt/dt)
    reportDt=10.0,       # progress line every reportDt
    binWidth=2.0,        # wall-profile bin height [d_p] (paper ~11)
    maxOverlap=0.1,      # guard: largest overlap [d_p]
    maxSteps=0,          # > 0: stop after this many steps (check run of a large table; no final state)
    seed=1,
    outdir="out/silo3d",
)
DEFAULTS["kn"] = 2e4                                  # shortcut: published 1.336e5
DEFAULTS["gammaN"] = 87.82 * math.sqrt(2e4 / 1.336e5)  # keeps the published restitution
DEFAULTS["dtDiv"] = 25.0                              # shortcut: published 50

t, P = read_params(SCENE, DEFAULTS, checks=(
    ("width", lambda v, p: v >= 2 * p["dMax"] + 0.2, "silo width 2W must exceed two grain diameters"),
    ("length", lambda v, p: v >= 3, "period L must be >= 3 d_p"),
    ("height", lambda v, p: v >= 2 * p["dMax"], "fill height must be at least two grain diameters"),
    ("pourFraction", lambda v: 0 < v <= 0.3, "pouring area fraction must be in (0, 0.3]"),
    ("pourGap", lambda v, p: v >= p["dMax"], "pouring gap must be >= dMax"),
    ("pourHeight", lambda v, p: v * p["height"] >= 2 * p["dMax"], "pouring region (pourHeight x H) must be >= 2 dMax tall"),
    ("keStop", lambda v: v > 0, "must be > 0"),
    ("tMax", lambda v: v > 0, "must be > 0"),
    ("checkDt", lambda v: v > 0, "must be > 0"),
    ("binWidth", lambda v: v > 0, "must be > 0"),
    ("maxOverlap", lambda v: v > 0, "must be > 0"),
    ("maxSteps", lambda v: int(v) >= 0, "must be >= 0"),
))
cp = contact_params(SCENE, P)

# ------------------------------------------------------------------ geometry
geom = build_silo(cp, 3, t.width, wall_top_needed(t), length=t.length)
rain = make_rain(geom, cp, t, int(t.seed))
grd = guard.Guard([], (-math.inf, 0.0, 0.0), (math.inf, t.width + 2.0, geom.wall_top + 2.0), max_overlap=t.maxOverlap)
grd.ids = rain.grains  # the guard watches the growing list of rained grains

O.dt = cp.dt(t.dtDiv)
O.engines = engines(
    [PyRunner(command="stage()", iterPeriod=max(1, int(round(t.checkDt / O.dt))), label="stageRunner")],
    gravity=geom.gravity())
FLOOR_AREA = (t.width * t.length)  # floor area; progress lines show the floor's normal stress
os.makedirs(t.outdir, exist_ok=True)
tag = f"{SCENE}-W{t.width:g}-L{t.length:g}-H{t.height:g}-seed{int(t.seed)}"
STATE = os.path.join(t.outdir, tag + ".npz")
PROFILE = os.path.join(t.outdir, tag + "-profile.csv")
phase = ["pour"]
nextReport = [0.0]
result = {}

print(f"[{SCENE}] 2W = {t.width:g}, L = {t.length:g}, H = {t.height:g}, dt = {O.dt:.4g} (t_coll/{t.dtDiv:g}), "
      f"e_n(pair) = {cp.restitution(0.5):.4f}, e_n(wall) = {cp.restitution(1.0):.4f}, "
      f"wall spheres = {sum(len(w.members) for w in (geom.left, geom.right, geom.bottom))}")
sys.stdout.flush()

CHECK_RUN = []  # set when maxSteps stopped the run


def stage():
    """The ONE stage runner: pour (raining insertion) -> settle (KE/grain) -> export."""
    stage_work()
    if t.maxSteps and O.iter >= t.maxSteps and not guard.failed():
        CHECK_RUN.append(O.iter)
        O.pause()


def stage_work():
    """One call of the stage runner's work (see :func:`stage`)."""
    tm = O.time
    if phase[0] == "pour":
        rain.step()
        if rain.filled:
            phase[0] = "settle"
    else:
        rain.measure()
    m = rain.last
    ke = stop.ke_per_grain(rain.grains)
    if not grd.check(ke if phase[0] == "settle" else None):
        return
    if tm >= nextReport[0]:
        nextReport[0] += t.reportDt
        progress.report(SCENE, phase[0], tm, O.iter, ke, stress=geom.bottom.normal_load() / FLOOR_AREA,
                        overlap=grd.largest_overlap)
        print(f"[{SCENE}]   grains = {len(rain.grains)}, in flight = {m['n_flight']}, "
              f"free surface = {m['surface'] - geom.floor:.3f} (target {t.height:g})")
        sys.stdout.flush()
    if phase[0] == "settle" and ke < t.keStop:
        if not rain.filled:  # something moved again: keep settling / pouring
            phase[0] = "pour"
            return
        surf = m["surface"]
        z, prof = wall_profile(geom.left, geom.gaxis, geom.floor, surf, t.binWidth, t.length)
        np.savetxt(PROFILE, np.column_stack([z, prof]), delimiter=",",
                   header="height,sx,sy,sz", comments="")
        st = export_state(STATE, SCENE, P, perc_axes=(geom.gaxis,), dim=3, gravity=geom.gravity(),
                          periodic=geom.periodic(), box_hi=(None, None, surf), boundary_width=1.0,
                          extra_meta=dict(max_overlap=grd.largest_overlap, ke_per_grain=ke, fill_height=surf - geom.floor,
                                          free_surface=surf, floor=geom.floor, target_height=t.height,
                                          n_grains=len(rain.grains), in_pouring_region=m["in_region"],
                                          pour_region_lo=m["pour_lo"], n_flight=m["n_flight"],
                                          e_n_pair=cp.restitution(0.5), e_n_wall=cp.restitution(1.0),
                                          contact=cp.as_dict()))
        result.update(ke=ke, fill=surf - geom.floor, contacts=st.n_contacts, region=m["in_region"])
        O.pause()
    elif tm > t.tMax:
        guard.fail(f"not filled/settled: phase {phase[0]}, free surface {m['surface'] - geom.floor:.3f} "
                   f"(target {t.height:g}), {m['n_flight']} grains in flight, KE/grain = {ke:.3g} "
                   f"(target {t.keStop:g}) at t = {tm:.4g} > tMax = {t.tMax:g}")


WALL0 = time.time()
O.run()
O.wait()
WALL = time.time() - WALL0
guard.exit_status()
if CHECK_RUN:
    print(f"[{SCENE}] check run: stopped at step {CHECK_RUN[0]} (maxSteps = {int(t.maxSteps)}), t = {O.time:.4g}, "
          f"grains = {len(stop.grain_ids())}; no final state written")
    sys.stdout.flush()
    sys.exit(0)
checkpoint(os.path.join(t.outdir, tag + ".checkpoint.yade.gz"))
print(f"[{SCENE}] done: t = {O.time:.4g}, steps = {O.iter}, grains = {len(rain.grains)}, "
      f"fill height = {result['fill']:.3f} (target {t.height:g}), KE/grain = {result['ke']:.3g}, "
      f"grains left in the pouring region = {result['region']}, contacts = {result['contacts']}")
print(f"[{SCENE}] state: {STATE}")
print(f"[{SCENE}] cost: {WALL:.1f} s wall time for {O.iter} steps of {len(O.bodies)} bodies "
      f"({len(O.bodies) * O.iter / max(WALL, 1e-9):.3g} body-steps/s)")
sys.stdout.flush()
sys.exit(0)
