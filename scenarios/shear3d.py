# -*- coding: utf-8 -*-
"""3D plane shear at constant volume between two particle walls (SPEC section 2, "plane shear, 3D").

Reproduces the 3D plane-shear packings of Krishnaraj & Nott, PRL 124, 198002
(2020): spheres (diameters uniform in [dMin, dMax]) in a cell periodic along x
(period Lx) and z (period Lz), between a bottom and a top wall of fixed spheres
on triangular lattices (normal y). No gravity.

Stages, chained by ONE PyRunner (``stageRunner``, iterPeriod from checkDt):

1. ``compress``: from a dilute pack (volume fraction ``phi0``, centre spacing
   >= ``spacing``) the two walls approach each other at the speed
   ``compRate * h / 2`` each (h the gap between the walls' inner faces), the
   last move landing exactly on the gap at which the volume fraction
   N <v> / (Lx Lz h) equals ``phi`` (0.595);
2. ``shear``: the gap is fixed (constant volume) and the top wall moves at
   +Vw, the bottom wall at -Vw along x (shear rate 2 Vw / h); when the shear
   strain passes ``strainSteady`` the run is in steady state and a state is
   written every ``strainEvery`` of strain until ``strainEnd``.

Progress lines report the wall normal stress sigma_yy, the shear stress
sigma_xy, the strain and the Savage and inertial numbers
Sa = rho_p d_p^2 gammadot^2 / sigma_yy, I = Sa^(1/2) (rho_p = 6/pi). The
saved states carry them in their metadata, with the imposed and the measured
wall velocities.

The number of grains is N = phi Lx Ly Lz / <v>, Ly = ``Ly`` the final gap; Lz
is rounded to an even number of lattice rows (row spacing sqrt(3)/2 d_p) so
the walls tile the period.

Run alone (small default, 6 x 6 x 6, strain 4, about a minute on one core)::

    yade -n -x -j1 scenarios/shear3d.py

Paper scale (30 x 20 x 21, published k_n, strain 100; see docs/scenes-3d.md)::

    yade-batch -j1 scenarios/shear3d.table scenarios/shear3d.py

Seed ensemble (10 seeds, small size)::

    yade-batch -j2 scenarios/shear3d-seeds.table scenarios/shear3d.py

Units: d_p = m_p = g = 1 (g only sets the units: the scene has no gravity);
stress in m_p g/d_p^2. Exit status 0 on success; 2 for bad parameters or
impossible geometry; 3 when the run fails (instability, lost grains,
compression not finished by tMax).
"""
import math
import sys

import numpy as np
from yade import O, PyRunner

from granperc.errors import GranpercError
from yadescripts import guard, inertial, naming, packing, progress, scene, stop, walls
from yadescripts.export import checkpoint, export_state
from yadescripts.geometry import Geometry
from yadescripts.model import FAST_DEFAULTS, engines
from yadescripts.params import read_params

SCENE = "shear3d"
DEFAULTS = dict(
    Lx=6.0,              # period along x (shear direction) [d_p] (paper 30)
    Ly=6.0,              # final gap between the walls' inner faces [d_p] (paper 20)
    Lz=6.0,              # period along z (vorticity), rounded to an even number of rows [d_p] (paper 21)
    phi=0.595,           # volume fraction at which the gap is fixed
    phi0=0.05,           # initial volume fraction (0.1 with spacing 1.5 is near the 3D RSA limit: slow to place)
    spacing=1.5,         # minimum initial centre spacing [d_p]
    compRate=0.2,        # compression rate: each wall moves at compRate * h / 2 [1/sqrt(d_p/g)]
    Vw=0.5,              # wall speed: top +Vw, bottom -Vw along x [sqrt(g d_p)]
    strainSteady=2.0,    # steady state from this shear strain on (paper ~10)
    strainEvery=1.0,     # a state every strainEvery of strain in steady state (paper 10)
    strainEnd=4.0,       # last state at this strain (paper 100)
    tMax=1000.0,         # fail if the compression has not finished by then
    checkDt=0.05,        # time between stage-runner calls [sqrt(d_p/g)]
    reportDt=2.0,        # progress line every reportDt
    maxOverlap=0.15,     # guard: largest overlap [d_p] (at constant volume above jamming the overlaps
                         # are set by geometry, not by kn: up to ~0.1 in small gaps; docs/scenes-3d.md)
    maxSteps=0,          # > 0: stop after this many steps (check run of a large table; no final state)
    seed=1,
    outdir="out/shear3d",
)
DEFAULTS.update(FAST_DEFAULTS)  # shortcuts: softer kn, same restitution, dt = t_coll/25 (tables: published)

t, P, cp = read_params(SCENE, DEFAULTS, checks=(
    ("Lx", lambda v: v >= 3, "period Lx must be >= 3 d_p"),
    ("Ly", lambda v, p: v >= 2 * p["dMax"], "gap Ly must be at least two grain diameters"),
    ("Lz", lambda v: v >= 3, "period Lz must be >= 3 d_p"),
    ("phi", lambda v: 0 < v < 0.74, "volume fraction must be in (0, 0.74)"),
    ("phi0", lambda v, p: 0 < v < p["phi"] and v <= 0.3, "initial fraction must be in (0, min(phi, 0.3)]"),
    ("spacing", lambda v, p: v >= p["dMax"], "centre spacing must be >= dMax (no initial overlaps)"),
    ("compRate", lambda v: v > 0, "must be > 0"),
    ("Vw", lambda v: v >= 0, "wall speed must be >= 0"),
    ("strainSteady", lambda v: v >= 0, "must be >= 0"),
    ("strainEvery", lambda v: v > 0, "must be > 0"),
    ("strainEnd", lambda v, p: v >= p["strainSteady"], "must be >= strainSteady"),
    ("tMax", lambda v: v > 0, "must be > 0"),
    ("checkDt", lambda v: v > 0, "must be > 0"),
    ("maxOverlap", lambda v: v > 0, "must be > 0"),
    ("maxSteps", lambda v: int(v) >= 0, "must be >= 0"),
))
if t.Vw <= 0 and t.strainEnd > 0:
    guard.die(f"{SCENE}: parameter Vw = {t.Vw!r} is invalid: a strain of {t.strainEnd:g} needs Vw > 0")
ROW = math.sqrt(3.0) / 2.0
Lx = float(t.Lx)
Lz = 2 * ROW * max(1, int(round(t.Lz / (2 * ROW))))   # even number of lattice rows
packing.check_packable(SCENE, (Lx, t.Ly, Lz), t.phi, 3, t.dMin, t.dMax, dict(Lx=t.Lx, Ly=t.Ly, Lz=t.Lz, phi=t.phi))
# Lz is shown rounded to whole lattice rows: not exactly, so an Lz off its default is in the hash
OUT = naming.Output(SCENE, P, DEFAULTS, f"{SCENE}-{Lx:g}x{t.Ly:g}x{Lz:.3g}-seed{t.seed}", shown=("Lx", "Ly", "seed"),
                    writes=("-[0-9]*",))
LIMIT = scene.StepLimit(SCENE, t.maxSteps)
rng = np.random.default_rng(t.seed)

# ------------------------------------------------------------------ geometry
vmean = packing.mean_volume(t.dMin, t.dMax)
n = packing.n_for_fraction((Lx, t.Ly, Lz), t.phi, 3, t.dMin, t.dMax)
diam = packing.diameters(n, rng, t.dMin, t.dMax)
vol = float(np.sum(math.pi / 6.0 * diam ** 3))
hTarget = vol / (t.phi * Lx * Lz)                      # gap giving exactly phi with these grains
h0 = vol / (t.phi0 * Lx * Lz)
yBot = 1.5                                             # bottom wall centre plane (face at 2)
yTop = yBot + h0 + 1.0                                 # top wall centre plane (face at yTop - 0.5)
cellY = yTop + 0.5 + 3.0                               # margin: no grain meets a wall's periodic image
O.periodic = True
O.cell.setBox(Lx, cellY, Lz)
rmax = 0.5 * t.dMax
try:
    pos = packing.dilute_positions(n, (0.0, yBot + 0.5 + rmax, 0.0), (Lx, yTop - 0.5 - rmax, Lz), rng,
                                   t.spacing, 3, periodic=(True, False, True))
except GranpercError as exc:
    guard.die(f"{SCENE}: impossible geometry: {exc}")
grains = packing.add_grains(cp, pos, diam, 3)
mat = walls.wall_material(cp)
bot = walls.lattice_wall(cp, "y-", 1, -1, yBot, 0, (0.0, Lx), 2, (0.0, Lz), periodic1=True, periodic2=True,
                         material=mat)
top = walls.lattice_wall(cp, "y+", 1, +1, yTop, 0, (0.0, Lx), 2, (0.0, Lz), periodic1=True, periodic2=True,
                         material=mat)
AREA = Lx * Lz
CELL = Geometry(3, perc_axes=(1,), periodic=(True, False, True), walls=(bot, top))
grd = guard.Guard(grains, (-math.inf, 0.0, -math.inf), (math.inf, cellY, math.inf), max_overlap=t.maxOverlap)

O.dt = cp.dt(t.dtDiv)
PERIOD = max(1, int(round(t.checkDt / O.dt)))
O.engines = engines([PyRunner(command="stage()", iterPeriod=PERIOD, label="stageRunner")])
phase = ["compress"]
STATES = stop.StrainSchedule(t.strainSteady, t.strainEvery, t.strainEnd)  # states in steady state
S = dict(t0=None, x0=None, nextReport=0.0, samples=[])
INERTIAL = inertial.Monitor(SCENE)  # one "not quasistatic" warning per stage

print(f"[{SCENE}] N = {n} grains, cell {Lx:g} x {cellY:.3g} x {Lz:.4g}, initial gap {h0:.3f}, target gap "
      f"{hTarget:.4f} (phi = {t.phi:g}), wall spheres = {len(bot.members) + len(top.members)}, "
      f"dt = {O.dt:.4g} (t_coll/{t.dtDiv:g}), e_n(pair) = {cp.restitution(0.5):.4f}")
sys.stdout.flush()


def gap():
    """Distance between the walls' inner faces."""
    return top.face() - bot.face()


def set_wall_vel(vx, vy):
    """Top wall (vx, -vy, 0), bottom wall (-vx, +vy, 0) (clumps with all DOFs blocked)."""
    O.bodies[top.clump].state.vel = (vx, -vy, 0.0)
    O.bodies[bot.clump].state.vel = (-vx, vy, 0.0)


def stresses():
    """(sigma_yy, sigma_xy): mean normal stress on the two walls and the shear stress.

    sigma_xy > 0 is the resistance of the grains: minus the x force of the
    grains on the top wall (moving at +Vw), averaged with the bottom wall's.
    """
    syy = 0.5 * (top.normal_load() + bot.normal_load()) / AREA
    sxy = 0.5 * (bot.contact_force()[0] - top.contact_force()[0]) / AREA
    return syy, sxy



def stage():
    """The ONE stage runner: compress to phi -> shear at constant volume -> states in steady state."""
    stage_work()
    LIMIT.check_run()


def stage_work():
    """One call of the stage runner's work (see :func:`stage`)."""
    tm = O.time
    ke = stop.ke_per_grain(grains)
    if not grd.check(ke):
        return
    h = gap()
    syy, sxy = stresses()
    strain = gd = None
    if phase[0] == "compress":
        T = PERIOD * O.dt                       # time to the next call
        v = 0.5 * t.compRate * h
        if h - hTarget <= 2 * v * T:             # last move: land exactly on the target gap
            v = 0.5 * (h - hTarget) / T
            phase[0] = "land"
        set_wall_vel(0.0, v)
        if tm > t.tMax:
            guard.fail(f"compression not finished: gap {h:.4f} (target {hTarget:.4f}) at t = {tm:.4g} > tMax = {t.tMax:g}")
            return
    elif phase[0] == "land":
        set_wall_vel(t.Vw, 0.0)                  # gap fixed: constant volume from here on
        for w in (top, bot):
            w.drive(vel=tuple(O.bodies[w.clump].state.vel))  # record the mode (velocity-driven)
        S["t0"] = tm
        S["x0"] = float(O.bodies[top.clump].state.pos[0] - O.bodies[bot.clump].state.pos[0])
        S["h"] = h
        phase[0] = "shear"
        print(f"[{SCENE}] compressed: gap {h:.5f} (target {hTarget:.5f}), phi = {vol / (AREA * h):.5f} "
              f"at t = {tm:.4g}; shearing at Vw = +-{t.Vw:g}")
        sys.stdout.flush()
        checkpoint(OUT.path("-compressed.checkpoint.yade.gz"))
    if phase[0] == "shear":
        disp = float(O.bodies[top.clump].state.pos[0] - O.bodies[bot.clump].state.pos[0]) - S["x0"]
        strain = disp / S["h"]
        gd = 2.0 * t.Vw / S["h"]
        if strain >= t.strainSteady:
            S["samples"].append((syy, sxy))
    sa = progress.savage(gd, syy, dim=3) if gd is not None else None
    i_comp = None
    if sa is not None:
        INERTIAL.update("shear", math.sqrt(sa), tm, what="walls too fast: lower Vw")
    elif phase[0] in ("compress", "land"):
        # compression at the gap strain rate compRate; I meaningful once the pack forms
        # (load on the walls and the gap within 5 % of its target)
        i_comp = INERTIAL.update("compress", inertial.inertial_number(t.compRate, syy, 3), tm,
                                 loaded=syy > 0 and h <= 1.05 * hTarget, what="compression too fast: lower compRate")
    if tm >= S["nextReport"]:
        S["nextReport"] += t.reportDt
        progress.report(SCENE, phase[0], tm, O.iter, ke, stress=syy, overlap=grd.largest_overlap,
                        strain=strain, sa=sa if sa is not None and math.isfinite(sa) else None, inertial_i=i_comp)
    if phase[0] == "shear" and STATES.due(strain):
        vt = tuple(O.bodies[top.clump].state.vel)
        vb = tuple(O.bodies[bot.clump].state.vel)
        path = OUT.state(f"-{STATES.k:03d}")
        export_state(path, SCENE, P, CELL,
                     extra_meta=dict(max_overlap=grd.largest_overlap, strain=strain, gammadot=gd, wall_velocity=t.Vw,
                                     top_wall_velocity=vt, bottom_wall_velocity=vb,
                                     sigma_yy=syy, sigma_xy=sxy, savage=sa, inertial=math.sqrt(sa),
                                     mu_eff=sxy / syy if syy > 0 else None, gap=h,
                                     phi=vol / (AREA * h), ke_per_grain=ke, n_grains=n))
        STATES.saved((path, strain, syy, sxy, sa))


WALL = scene.run(LIMIT)
checkpoint(OUT.path(".checkpoint.yade.gz"))
ss = np.array(S["samples"]) if S["samples"] else np.full((1, 2), np.nan)
syy_m, sxy_m = float(np.mean(ss[:, 0])), float(np.mean(ss[:, 1]))
gd = 2.0 * t.Vw / S["h"]
sa = progress.savage(gd, syy_m, dim=3)
print(f"[{SCENE}] done: t = {O.time:.4g}, steps = {O.iter}, strain = {STATES.states[-1][1]:.3f}, "
      f"steady state (strain >= {t.strainSteady:g}): sigma_yy = {syy_m:.4g}, sigma_xy = {sxy_m:.4g}, "
      f"mu_eff = {sxy_m / syy_m:.3f}, gammadot = {gd:.4g}, Sa = {sa:.3e}, I = {math.sqrt(sa):.3e}")
if len(ss) >= 4:  # steady-state check: the two halves of the steady-state samples
    h1, h2 = ss[: len(ss) // 2, 0].mean(), ss[len(ss) // 2:, 0].mean()
    drift = abs(h2 - h1) / max(abs(h1), abs(h2), 1e-300)
    print(f"[{SCENE}] steady-state check: mean sigma_yy {h1:.4g} (first half) vs {h2:.4g} (second half), "
          f"relative change {drift:.2f}" + ("  WARNING: not steady (> 0.2); raise strainSteady/strainEnd" if drift > 0.2 else ""))
for path, strain, syy, sxy, sa in STATES.states:
    print(f"[{SCENE}] state: {path}  strain = {strain:.3f}  sigma_yy = {syy:.4g}  Sa = {sa:.3e}")
scene.report_cost(SCENE, WALL)
sys.exit(0)
