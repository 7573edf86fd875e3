# -*- coding: utf-8 -*-
"""2D plane shear at constant normal stress: periodic in x, walls top and bottom (SPEC section 2).

Reproduces the plane-shear packings of Krishnaraj & Nott, PRL 124, 198002
(2020): a monolayer of spheres starts dilute (area fraction phi0, centre
spacing >= 1.5 d_p) between two walls of fixed spheres in a cell periodic
along x (period L). From t = 0 the bottom wall moves at -Vw and the top wall
at +Vw along x (imposed velocity) while both are force-driven along y, the
normal stress sigma_yy ramped linearly from 0 to sigma over tRamp and then
held (constant normal stress). The shear strain gamma = int 2 Vw / gap dt is
accumulated; after strainSteady (steady state) nStates states are saved at
equal strain intervals up to strainEnd. Each progress line and state reports
the Savage number Sa = rho_p d_p^2 gammadot^2 / sigma_yy (rho_p = 4/pi per
unit depth) and the inertial number I = Sa^(1/2), with gammadot = 2 Vw / gap,
and the effective friction (wall shear stress / normal stress).
Percolation axis: y.

Run alone (small default)::

    yade -n -x -j1 scenarios/shear2d.py

Paper scale (L = 100, Sa ~ 1e-8, ramp 1880, strain 30; far too long for a
small machine: about 3.9e5 time units)::

    yade-batch -j1 scenarios/shear2d.table scenarios/shear2d.py

Seed ensemble::

    yade-batch -j2 scenarios/shear2d-seeds.table scenarios/shear2d.py

Units d_p = m_p = g = 1. Exit 0 on success; 2 bad parameters/geometry; 3 run failure.
"""
import math
import sys

import numpy as np
from yade import O, PyRunner

from yadescripts import guard, inertial, naming, packing, progress, scene, stop
from yadescripts.channel import build_channel
from yadescripts.controllers import StressControl, ramp
from yadescripts.export import checkpoint, export_state
from yadescripts.model import FAST_DEFAULTS, engines
from yadescripts.params import DILUTE_CHECKS_2D, RUN_CHECKS_2D, read_params

SCENE = "shear2d"
DEFAULTS = dict(
    L=20,              # period along x [d_p] (integer)
    aspect=0.5,        # expected gap / L
    phiEst=0.80,       # expected area fraction under shear (sets N)
    phi0=0.1,          # initial area fraction
    spacing=1.5,       # minimum initial centre spacing [d_p]
    sigma=0.75,        # normal stress sigma_yy [m_p g/d_p^2]
    vMax=0.0,          # > 0: cap of the walls' inward (y) speed [sqrt(g d_p)] (fast protocol: no impact on the dilute pack)
    tRamp=30.0,        # normal-stress ramp time (paper 1880)
    Vw=0.1,            # wall speed; walls at +Vw (top) and -Vw (bottom) [sqrt(g d_p)]
    strainSteady=1.0,  # strain after which the flow is taken as steady (paper ~10)
    strainEnd=2.0,     # final strain (paper 30)
    nStates=3,         # states saved at equal strain steps in (strainSteady, strainEnd]
    tMax=1e4,          # fail if strainEnd is not reached by then
    checkEvery=100,    # iterPeriod of the stage PyRunner
    reportDt=10.0,     # progress line every reportDt time units
    maxOverlap=0.1,    # guard: largest overlap [d_p]
    maxSteps=0,        # > 0: stop after this many steps with a '-partial' state (check runs)
    seed=1,
    outdir="out/shear2d",
)
DEFAULTS.update(FAST_DEFAULTS)  # shortcuts: softer kn, same restitution, dt = t_coll/25 (tables: published)

t, P, cp = read_params(SCENE, DEFAULTS, checks=(
    ("L", lambda v: v >= 4, "period must be >= 4 d_p"),
    ("aspect", lambda v: v > 0, "must be > 0"),
    *DILUTE_CHECKS_2D,
    ("sigma", lambda v: v > 0, "normal stress must be > 0"),
    ("vMax", lambda v: v >= 0, "must be >= 0 (0: no cap)"),
    ("tRamp", lambda v: v >= 0, "ramp time must be >= 0"),
    ("Vw", lambda v: v > 0, "wall speed must be > 0"),
    ("strainSteady", lambda v: v >= 0, "must be >= 0"),
    ("strainEnd", lambda v, p: v > p["strainSteady"], "must exceed strainSteady"),
    ("nStates", lambda v: int(v) >= 1, "must be >= 1"),
    ("tMax", lambda v: v > 0, "must be > 0"),
    *RUN_CHECKS_2D,
))
packing.check_packable(SCENE, (t.L, t.aspect * t.L), t.phiEst, 2, t.dMin, t.dMax,
                       dict(L=t.L, aspect=t.aspect, phiEst=t.phiEst))
OUT = naming.Output(SCENE, P, DEFAULTS, f"{SCENE}-L{t.L:g}-seed{t.seed}", shown=("L", "seed"),
                    writes=("-strain*",) + (("-partial",) if t.maxSteps else ()))
LIMIT = scene.StepLimit(SCENE, t.maxSteps)
rng = np.random.default_rng(t.seed)

# ------------------------------------------------------------------ geometry
ch = build_channel(SCENE, cp, t, rng)  # periodic cell, dilute grains, walls y-/y+, guard
Lx, n, H0, diam, grains, W, grd = ch.Lx, ch.n, ch.H0, ch.diam, ch.grains, ch.walls, ch.guard
ctl = StressControl(W, W, 2, periods=(Lx, None, None), vel={"y-": (-t.Vw, 0, 0), "y+": (t.Vw, 0, 0)})

O.dt = cp.dt(t.dtDiv)
O.engines = engines([PyRunner(command="stage()", iterPeriod=int(t.checkEvery), label="stageRunner")])
nS = int(t.nStates)
targets = [t.strainEnd] if nS == 1 else list(t.strainSteady + (t.strainEnd - t.strainSteady) * (np.arange(1, nS + 1) / nS))
S = dict(strain=0.0, last=0.0, next_report=0.0, saved=[], friction=stop.SteadyState(window=5, rtol=0.1))
INERTIAL = inertial.Monitor(SCENE)  # one "not quasistatic" warning per stage (I = Sa^(1/2))
LOAD = inertial.StrainRate(t.reportDt)  # median wall stress over reportDt: is the pack loaded?
print(f"[{SCENE}] N = {n} grains, L = {Lx:g}, H0 = {H0:.2f}, Vw = {t.Vw:g}, dt = {O.dt:.4g} "
      f"(t_coll/{t.dtDiv:g}), states at strains {[round(x, 4) for x in targets]}")
sys.stdout.flush()


def stage():
    """The ONE stage runner: ramp/hold sigma_yy, accumulate strain, guard, report, sample states."""
    tm = O.time
    ctl.apply(ramp(tm, t.tRamp, t.sigma), v_max=t.vMax)
    gap = W[1].face() - W[0].face()
    S["strain"] += 2.0 * t.Vw * (tm - S["last"]) / gap
    S["last"] = tm
    ke = stop.ke_per_grain(grains)
    if not grd.check(ke):
        return
    if LIMIT.partial_state(OUT.state("-partial"), P, ke, ch):
        return
    stresses = [ctl.stress(w) for w in W]
    sig = float(np.mean(stresses))
    shear = float(np.mean([abs(w.contact_force()[0]) for w in W])) / Lx
    gdot = 2.0 * t.Vw / gap
    sa = progress.savage(gdot, t.sigma, 2)
    mu_eff = shear / sig if sig > 0 else float("nan")
    stg = "ramp" if tm < t.tRamp else "shear"
    LOAD.add(tm, gap, sig)
    INERTIAL.update(stg, math.sqrt(sa), tm, loaded=LOAD.pressure >= inertial.LOAD_FRACTION * t.sigma,
                    what="walls too fast for the normal stress: lower Vw")
    if tm >= S["next_report"]:
        S["next_report"] += t.reportDt
        S["friction"].add(mu_eff)
        progress.report(SCENE, stg, tm, O.iter, ke, stress=sig,
                        overlap=grd.largest_overlap, strain=S["strain"], sa=sa)
    k = len(S["saved"])
    if k < len(targets) and S["strain"] >= targets[k] and tm >= t.tRamp:
        path = OUT.state(f"-strain{S['strain']:.3f}")
        wv = [float(O.bodies[w.clump].state.vel[0]) for w in W]
        export_state(path, SCENE, P, ch,
                     extra_meta=dict(strain=S["strain"], gap=gap, wall_vel_x=wv, wall_stress=stresses,
                                     shear_stress=shear, mu_eff=mu_eff, gammadot=gdot, savage=sa,
                                     inertial=math.sqrt(sa), ke_per_grain=ke, n_grains=n,
                                     steady=S["friction"].steady(S["strain"])))
        S["saved"].append(path)
        print(f"[{SCENE}] state {k + 1}/{len(targets)} at strain {S['strain']:.4f}: {path}  "
              f"(Sa = {sa:.3g}, I = {math.sqrt(sa):.3g}, mu_eff = {mu_eff:.3f})")
        sys.stdout.flush()
        if len(S["saved"]) == len(targets):
            O.pause()
    elif tm > t.tMax:
        guard.fail(f"not finished: strain {S['strain']:.4g} < strainEnd = {t.strainEnd:g} at t = {tm:.4g} > tMax = {t.tMax:g}")


scene.run(LIMIT)
checkpoint(OUT.path(".checkpoint.yade.gz"))
print(f"[{SCENE}] done: t = {O.time:.4g}, steps = {O.iter}, strain = {S['strain']:.4f}, "
      f"{len(S['saved'])} states in {t.outdir}")
sys.stdout.flush()
sys.exit(0)
