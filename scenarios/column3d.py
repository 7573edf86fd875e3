# -*- coding: utf-8 -*-
"""3D sheared column: a silo column sheared by one side wall moving along the periodic axis (SPEC section 2).

Reproduces the sheared-column states of Krishnaraj & Nott, PRL 124, 198002
(2020). Stages, chained by ONE PyRunner (``stageRunner``, iterPeriod from
checkDt):

1. ``pour``/``settle``: exactly the 3D silo (scenarios/silo3d.py): spheres
   rained into a cell periodic along x (period L = ``length``) between two
   lattice side walls 2W = ``width`` apart along y, on a lattice floor,
   gravity along -z, to fill height H = ``height``, then settled to KE/grain
   < ``keSettle``;
2. ``shear``: the side wall ``y+`` moves at ``Vw`` along x (horizontally,
   along the periodic axis); the wall ``y-`` stays fixed. The column dilates
   (its free surface rises). The shear strain is Vw t / 2W. From strain
   ``strainSteady`` on (steady state) a state is written every
   ``strainEvery`` until ``strainEnd``, with box_hi along z at the current
   free surface and the total force on every particle; with each state a CSV
   profile of the force per unit area of the grains on the STATIONARY wall in
   bins of height ``binWidth`` (the z component is the wall shear stress
   sigma_yz of SPEC section 4), and at the end the profile averaged over
   every stage call in steady state.

Progress lines report the free surface, the strain and the Savage and
inertial numbers with gammadot = Vw / 2W and sigma = the mean normal stress on
the stationary wall.

Run alone (small default, 2W = 6, L = 6, H = 12, strain 2, about a minute on one core)::

    yade -n -x -j1 scenarios/column3d.py

Paper scale (2W = 20, L = D = 25, H = 265 (275 once dilated), published k_n,
strain 50; see docs/scenes-3d.md)::

    yade-batch -j1 scenarios/column3d.table scenarios/column3d.py

Seed ensemble (10 seeds, small size)::

    yade-batch -j2 scenarios/column3d-seeds.table scenarios/column3d.py

Units: d_p = m_p = g = 1; stress in m_p g/d_p^2. Exit status 0 on success;
2 for bad parameters or impossible geometry; 3 when the run fails
(instability, lost grains, not filled or settled by tMax).
"""
import math
import sys

import numpy as np
from yade import O, PyRunner

from yadescripts import inertial, naming, packing, progress, scene, stop
from yadescripts.export import checkpoint, export_state
from yadescripts.model import FAST_DEFAULTS, engines
from yadescripts.params import read_params
from yadescripts.silo import SiloFill, silo_checks

SCENE = "column3d"
DEFAULTS = dict(
    width=6.0,           # 2W, distance between the side walls' inner faces [d_p] (paper 20)
    length=6.0,          # L = D, period along x [d_p] (paper 25)
    height=12.0,         # fill height H above the floor [d_p] (paper 265)
    pourFraction=0.1,    # volume fraction in the pouring region (paper 0.01)
    pourGap=6.0,         # region bottom above the highest bed grain [d_p] (paper 5-10)
    pourHeight=0.5,      # region height / H (paper 1/3-1/2)
    keSettle=1e-5,       # settled (shear starts) when KE/grain < keSettle [m_p g d_p] (paper 1e-12)
    Vw=0.5,              # speed of the moving side wall y+ along x [sqrt(g d_p)]
    strainSteady=1.0,    # steady state from this strain Vw t / 2W on (paper ~10)
    strainEvery=0.5,     # a state every strainEvery of strain in steady state (paper 5)
    strainEnd=2.0,       # last state at this strain (paper 50)
    tMax=2000.0,         # fail if not filled and settled by then [sqrt(d_p/g)]
    checkDt=0.1,         # time between stage-runner calls [sqrt(d_p/g)]
    reportDt=5.0,        # progress line every reportDt
    binWidth=2.0,        # wall-profile bin height [d_p] (paper ~11)
    maxOverlap=0.1,      # guard: largest overlap [d_p]
    maxSteps=0,          # > 0: stop after this many steps (check run of a large table; no final state)
    seed=1,
    outdir="out/column3d",
)
DEFAULTS.update(FAST_DEFAULTS)  # shortcuts: softer kn, same restitution, dt = t_coll/25 (tables: published)

t, P, cp = read_params(SCENE, DEFAULTS, checks=silo_checks(3, (
    ("keSettle", lambda v: v > 0, "must be > 0"),
    ("Vw", lambda v: v > 0, "wall speed must be > 0"),
    ("strainSteady", lambda v: v >= 0, "must be >= 0"),
    ("strainEvery", lambda v: v > 0, "must be > 0"),
    ("strainEnd", lambda v, p: v >= p["strainSteady"], "must be >= strainSteady"),
), fraction="volume"))
packing.check_packable(SCENE, (t.length, t.width, t.height), packing.POURED_FRACTION[3], 3, t.dMin, t.dMax,
                       dict(width=t.width, length=t.length, height=t.height))
OUT = naming.Output(SCENE, P, DEFAULTS, f"{SCENE}-W{t.width:g}-L{t.length:g}-H{t.height:g}-seed{t.seed}",
                    shown=("width", "length", "height", "seed"), writes=("-[0-9]*",))
LIMIT = scene.StepLimit(SCENE, t.maxSteps)

# ------------------------------------------------------------------ geometry
fill = SiloFill(SCENE, cp, t, 3, t.keSettle)  # silo walls, raining inserter, guard (as silo3d)
geom = fill.geom
STILL, MOVING = geom.left, geom.right          # y- stays, y+ moves along x

O.dt = cp.dt(t.dtDiv)
O.engines = engines(
    [PyRunner(command="stage()", iterPeriod=max(1, int(round(t.checkDt / O.dt))), label="stageRunner")],
    gravity=geom.gravity)
STATES = stop.StrainSchedule(t.strainSteady, t.strainEvery, t.strainEnd)  # states in steady state
S = dict(prof=[], surf0=None, t0=None, x0=None)
INERTIAL = inertial.Monitor(SCENE)  # one "not quasistatic" warning per stage
HEADER = "height,sx,sy,sz"

print(f"[{SCENE}] 2W = {t.width:g}, L = {t.length:g}, H = {t.height:g}, Vw = {t.Vw:g}, dt = {O.dt:.4g} "
      f"(t_coll/{t.dtDiv:g}), e_n(pair) = {cp.restitution(0.5):.4f}, "
      f"wall spheres = {geom.wall_spheres()}")
sys.stdout.flush()


def stage():
    """The ONE stage runner: pour -> settle -> shear (moving side wall) -> states in steady state."""
    shear_stage()
    LIMIT.check_run()


def shear_stage():
    """One call of the stage runner's work (see :func:`stage`); the fill stages are :class:`SiloFill`'s."""
    tm = O.time
    got = fill.advance()
    if got is None:
        return
    m, ke = got
    surf = m["surface"]
    strain = sa = None
    if fill.phase == "shear":
        strain = float(O.bodies[MOVING.clump].state.pos[0] - S["x0"]) / t.width
        sig = STILL.normal_load() / (t.length * max(surf - geom.floor, 1.0))
        sa = progress.savage(t.Vw / t.width, sig, dim=3)
        INERTIAL.update("shear", math.sqrt(sa), tm, what="moving wall too fast: lower Vw")
        if strain >= t.strainSteady:
            z, pr = fill.profile(STILL, surf)
            S["prof"].append((z, pr))
            S.setdefault("fill", []).append(surf - geom.floor)
    if sa is None and tm >= fill.next_report:
        # fill (pour, settle): local gravity definition, reported as Sa = I^2, no warning (deposition)
        sa = inertial.gravity_inertial(fill.rain.grains, surf - geom.floor, m["phi"], 3) ** 2
    fill.report(tm, ke, m, strain=strain, sa=sa if sa is not None and math.isfinite(sa) else None,
                target="fill target")
    if fill.settled(tm, ke, m):
        S["surf0"], S["t0"] = surf, tm
        S["x0"] = float(O.bodies[MOVING.clump].state.pos[0])
        checkpoint(OUT.path("-settled.checkpoint.yade.gz"))
        MOVING.drive(vel=(t.Vw, 0.0, 0.0))
        fill.phase = "shear"
        print(f"[{SCENE}] settled: {len(fill.rain.grains)} grains, free surface {surf - geom.floor:.3f} at t = {tm:.4g}; "
              f"wall {MOVING.name} now moves at {t.Vw:g} along x")
        sys.stdout.flush()
    elif fill.phase == "shear" and STATES.due(strain):
        z, pr = fill.profile(STILL, surf)
        base = OUT.path(f"-{STATES.k:03d}")
        np.savetxt(base + "-profile.csv", np.column_stack([z, pr]), delimiter=",", header=HEADER, comments="")
        vm = tuple(O.bodies[MOVING.clump].state.vel)
        vs = tuple(O.bodies[STILL.clump].state.vel)
        export_state(base + ".npz", SCENE, P, geom, box_hi=fill.box_hi(surf), boundary_width=1.0,
                     extra_meta=dict(max_overlap=fill.guard.largest_overlap, strain=strain, gammadot=t.Vw / t.width,
                                     wall_velocity=t.Vw, moving_wall=MOVING.name, stationary_wall=STILL.name,
                                     moving_wall_velocity=vm, stationary_wall_velocity=vs,
                                     free_surface=surf, fill_height=surf - geom.floor,
                                     settled_fill_height=S["surf0"] - geom.floor, dilation=surf - S["surf0"],
                                     floor=geom.floor, savage=sa, inertial=math.sqrt(sa),
                                     profile_height=z.tolist(), profile_stress=pr.tolist(),
                                     ke_per_grain=ke, n_grains=len(fill.rain.grains)))
        STATES.saved((base + ".npz", strain, surf - geom.floor, sa))


WALL = scene.run(LIMIT)
checkpoint(OUT.path(".checkpoint.yade.gz"))
nb = min(len(z) for z, _ in S["prof"])
zmean = S["prof"][0][0][:nb]
pmean = np.mean([pr[:nb] for _, pr in S["prof"]], axis=0)
np.savetxt(OUT.path("-profile-mean.csv"), np.column_stack([zmean, pmean]), delimiter=",",
           header=HEADER, comments="")
print(f"[{SCENE}] done: t = {O.time:.4g}, steps = {O.iter}, grains = {len(fill.rain.grains)}, "
      f"fill height settled {S['surf0'] - geom.floor:.3f} -> sheared {STATES.states[-1][2]:.3f}; "
      f"mean wall shear stress sigma_yz on {STILL.name} (steady state, {len(S['prof'])} samples): "
      + ", ".join(f"{a:.3g}" for a in pmean[:, geom.gaxis]))
fh = np.asarray(S.get("fill", []))
if len(fh) >= 4:  # steady-state check: the column stops dilating
    h1, h2 = fh[: len(fh) // 2].mean(), fh[len(fh) // 2:].mean()
    print(f"[{SCENE}] steady-state check: mean fill height {h1:.4g} (first half) vs {h2:.4g} (second half) "
          f"of the steady-state samples" + ("  WARNING: still dilating (> 0.5 d_p); raise strainSteady/strainEnd"
                                           if abs(h2 - h1) > 0.5 else ""))
for path, strain, height, sa in STATES.states:
    print(f"[{SCENE}] state: {path}  strain = {strain:.3f}  fill height = {height:.3f}  Sa = {sa:.3e}")
scene.report_cost(SCENE, WALL)
sys.exit(0)
