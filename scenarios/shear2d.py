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
import sys

import numpy as np

from yadescripts import packers
from yadescripts.channel import build_channel
from yadescripts.model import FAST_DEFAULTS
from yadescripts.naming import Output
from yadescripts.params import DILUTE_CHECKS_2D, RUN_CHECKS_2D, read_params
from yadescripts.shear import PlaneShear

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
packers.check_packable(SCENE, (t.L, t.aspect * t.L), t.phiEst, 2, t.dMin, t.dMax,
                       dict(L=t.L, aspect=t.aspect, phiEst=t.phiEst))
OUT = Output(SCENE, P, DEFAULTS, f"{SCENE}-L{t.L:g}-seed{t.seed}", shown=("L", "seed"),
             writes=PlaneShear.writes(t, "stress"))
rng = np.random.default_rng(t.seed)

# ------------------------------------------------------------------ geometry: the periodic channel
CH = build_channel(SCENE, cp, t, rng)  # periodic cell, dilute grains, walls y-/y+, guard

# ------------------------------------------------------------------ stage: plane shear at constant normal stress
STAGE = PlaneShear(SCENE, t, P, cp, OUT, CH, mode="stress")
STAGE.start()
print(f"[{SCENE}] N = {CH.n} grains, L = {CH.Lx:g}, H0 = {CH.H0:.2f}, Vw = {t.Vw:g}, dt = {STAGE.dt:.4g} "
      f"(t_coll/{t.dtDiv:g}), states at strains {[round(x, 4) for x in STAGE.targets]}")
sys.stdout.flush()
STAGE.run()
