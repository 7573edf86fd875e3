# -*- coding: utf-8 -*-
"""2D uniaxial compression: periodic in x, particle walls top and bottom (SPEC section 2).

Reproduces the uniaxial-compression packings of Krishnaraj & Nott, PRL 124,
198002 (2020): a monolayer of spheres (diameters uniform in [dMin, dMax],
centres and rotations in the plane) starts dilute (area fraction phi0 = 0.1,
centre spacing >= 1.5 d_p) between two walls of fixed spheres in a cell
periodic along x (period L). Both walls are force-driven along y; the stress
sigma_yy is ramped linearly from 0 to sigma over tRamp (force sigma L per unit
depth d_p on each wall), then held. The run ends when t > tRamp, KE per grain
(grains only) < keStop and both wall stresses are within stressTol of sigma.
Percolation axis: y (the walled axis).

YADE's cell is periodic along all three axes: the cell is made taller than
the wall gap (y) and thicker than twice the largest bounding box (z), so only
x acts as periodic; the saved state is periodic along x only.

The final height is about aspect L: N = phiEst aspect L^2 / (pi <d^2>/4).

Run alone (small default)::

    yade -n -x -j1 scenarios/uniaxial2d.py

Paper scale (L = 100, sigma = 0.75, published k_n, ramp 940, KE 1e-11)::

    yade-batch -j1 scenarios/uniaxial2d.table scenarios/uniaxial2d.py

Seed ensemble::

    yade-batch -j2 scenarios/uniaxial2d-seeds.table scenarios/uniaxial2d.py

Units d_p = m_p = g = 1. Exit 0 on success; 2 bad parameters/geometry; 3 run failure.
"""
import sys

import numpy as np
from yade import O, PyRunner

from yadescripts import guard, inertial, naming, packing, progress, scene, stop
from yadescripts.channel import build_channel
from yadescripts.controllers import StressControl, ramp
from yadescripts.export import checkpoint, export_state
from yadescripts.model import FAST_DEFAULTS, engines
from yadescripts.params import DILUTE_CHECKS_2D, RUN_CHECKS_2D, read_params

SCENE = "uniaxial2d"
DEFAULTS = dict(
    L=20,              # period along x [d_p] (an integer: the walls are L touching spheres)
    aspect=1.0,        # expected final height / L
    phiEst=0.82,       # expected final area fraction (sets N)
    phi0=0.1,          # initial area fraction
    spacing=1.5,       # minimum initial centre spacing [d_p]
    sigma=0.75,        # target sigma_yy [m_p g/d_p^2]
    tRamp=100.0,       # ramp time (paper 940)
    keStop=1e-6,       # KE/grain threshold (paper 1e-11)
    stressTol=0.01,    # wall stresses within this fraction of sigma
    tMax=400.0,        # fail if not converged by then
    checkEvery=100,    # iterPeriod of the stage PyRunner
    reportDt=10.0,     # progress line every reportDt time units
    maxOverlap=0.1,    # guard: largest overlap [d_p]
    maxSteps=0,        # > 0: stop after this many steps with a '-partial' state (check runs)
    seed=1,
    outdir="out/uniaxial2d",
)
DEFAULTS.update(FAST_DEFAULTS)  # shortcuts: softer kn, same restitution, dt = t_coll/25 (tables: published)

t, P, cp = read_params(SCENE, DEFAULTS, checks=(
    ("L", lambda v: v >= 4, "period must be >= 4 d_p"),
    ("aspect", lambda v: v > 0, "must be > 0"),
    *DILUTE_CHECKS_2D,
    ("sigma", lambda v: v > 0, "wall stress must be > 0"),
    ("tRamp", lambda v: v >= 0, "ramp time must be >= 0"),
    ("keStop", lambda v: v > 0, "must be > 0"),
    ("stressTol", lambda v: v > 0, "must be > 0"),
    ("tMax", lambda v, p: v > p["tRamp"], "must exceed tRamp"),
    *RUN_CHECKS_2D,
))
packing.check_packable(SCENE, (t.L, t.aspect * t.L), t.phiEst, 2, t.dMin, t.dMax,
                       dict(L=t.L, aspect=t.aspect, phiEst=t.phiEst))
OUT = naming.Output(SCENE, P, DEFAULTS, f"{SCENE}-L{t.L:g}-seed{t.seed}", shown=("L", "seed"),
                    writes=("",) + (("-partial",) if t.maxSteps else ()))
LIMIT = scene.StepLimit(SCENE, t.maxSteps)
rng = np.random.default_rng(t.seed)

# ------------------------------------------------------------------ geometry
ch = build_channel(SCENE, cp, t, rng)  # periodic cell, dilute grains, walls y-/y+, guard
Lx, n, H0, diam, grains, W, grd = ch.Lx, ch.n, ch.H0, ch.diam, ch.grains, ch.walls, ch.guard
ctl = StressControl(W, W, 2, periods=(Lx, None, None))

O.dt = cp.dt(t.dtDiv)
O.engines = engines([PyRunner(command="stage()", iterPeriod=int(t.checkEvery), label="stageRunner")])
STATE = OUT.state()              # the final state; every file of the run is OUTDIR/TAG... (yadescripts.naming)
nextReport = [0.0]
result = {}
RATE = inertial.StrainRate(t.reportDt)   # wall stress and |d ln(gap)/dt| of the wall gap, smoothed over reportDt
INERTIAL = inertial.Monitor(SCENE)      # one "not quasistatic" warning per stage
print(f"[{SCENE}] N = {n} grains, L = {Lx:g}, H0 = {H0:.2f}, dt = {O.dt:.4g} (t_coll/{t.dtDiv:g})")
sys.stdout.flush()


def stage():
    """The ONE stage runner: ramp/hold the stress, guard, report, stop and export."""
    tm = O.time
    ctl.apply(ramp(tm, t.tRamp, t.sigma))
    ke = stop.ke_per_grain(grains)
    if not grd.check(ke):
        return
    if LIMIT.partial_state(OUT.state("-partial"), P, ke, ch):
        return
    stresses = [ctl.stress(w) for w in W]
    p_wall = float(np.mean(stresses))
    stg = "ramp" if tm < t.tRamp else "hold"
    RATE.add(tm, W[1].face() - W[0].face(), p_wall)
    i_num = INERTIAL.update(stg, RATE.inertial(2), tm, loaded=RATE.pressure >= inertial.LOAD_FRACTION * t.sigma,
                            what="compression too fast: raise tRamp")
    if tm >= nextReport[0]:
        nextReport[0] += t.reportDt
        progress.report(SCENE, stg, tm, O.iter, ke, stress=p_wall, overlap=grd.largest_overlap, inertial_i=i_num)
    if tm > t.tRamp and ke < t.keStop and all(abs(s - t.sigma) <= t.stressTol * t.sigma for s in stresses):
        gap = W[1].face() - W[0].face()
        st = export_state(STATE, SCENE, P, ch,
                          extra_meta=dict(ke_per_grain=ke, wall_stress=stresses, gap=gap, n_grains=n,
                                          inertial_max=dict(INERTIAL.largest)))
        result.update(ke=ke, stresses=stresses, gap=gap, contacts=st.n_contacts)
        O.pause()
    elif tm > t.tMax:
        kt, kr, kq = stop.ke_parts(grains)
        guard.fail(f"not converged: KE/grain = {ke:.3g} (translational {kt:.3g}, rotational {kr:.3g}, "
                   f"rattlers {kq:.3g}; target {t.keStop:g}), wall stresses "
                   f"{[round(s, 4) for s in stresses]} (target {t.sigma:g}) at t = {tm:.4g} > tMax = {t.tMax:g}")


scene.run(LIMIT)
checkpoint(OUT.path(".checkpoint.yade.gz"))
phi = float(np.sum(np.pi * diam ** 2 / 4) / (Lx * result["gap"]))
print(f"[{SCENE}] done: t = {O.time:.4g}, steps = {O.iter}, KE/grain = {result['ke']:.3g}, "
      f"wall stresses = {[round(s, 4) for s in result['stresses']]}, gap = {result['gap']:.3f}, "
      f"area fraction = {phi:.4f}, contacts = {result['contacts']}")
print(f"[{SCENE}] state: {STATE}")
sys.stdout.flush()
sys.exit(0)
