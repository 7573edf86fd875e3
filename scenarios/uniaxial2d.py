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
Percolation axis: y (the walled axis). The stage is iso2d's
(yadescripts.compression): keGrains = 'bearing' stops on the KE of the
load-bearing grains only, keSnapshots/keContinue write extra states when KE
crosses thresholds (``-ke1e-07.npz``, ``-keb1e-07.npz``), pContact = 'yy'
records the contact network's Love-Weber sigma_yy over sigma (``p_contact``,
warned below 0.8).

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

from yadescripts import packers
from yadescripts.channel import build_channel
from yadescripts.compression import Compression, feature_checks
from yadescripts.model import FAST_DEFAULTS
from yadescripts.naming import Output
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
    keGrains="all",    # KE of the stop criterion over 'all' grains or the load-bearing grains only ('bearing')
    keSnapshots="",    # extra states when KE crosses these thresholds, e.g. "1e-7,1e-9" (both criteria)
    keContinue=0.0,    # after the final state, hold up to this long more for snapshots not yet reached
    pContact="off",    # contact-network check: 'yy' puts Love-Weber sigma_yy / sigma in the metadata (p_contact)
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
    *feature_checks(DEFAULTS),
    ("stressTol", lambda v: v > 0, "must be > 0"),
    ("tMax", lambda v, p: v > p["tRamp"], "must exceed tRamp"),
    *RUN_CHECKS_2D,
))
packers.check_packable(SCENE, (t.L, t.aspect * t.L), t.phiEst, 2, t.dMin, t.dMax,
                       dict(L=t.L, aspect=t.aspect, phiEst=t.phiEst))
OUT = Output(SCENE, P, DEFAULTS, f"{SCENE}-L{t.L:g}-seed{t.seed}", shown=("L", "seed"), writes=Compression.writes(t))
rng = np.random.default_rng(t.seed)

# ------------------------------------------------------------------ geometry: the periodic channel
CH = build_channel(SCENE, cp, t, rng)  # periodic cell, dilute grains, walls y-/y+, guard

# ------------------------------------------------------------------ stage: ramp/hold sigma_yy until static
STAGE = Compression(SCENE, t, P, cp, OUT, CH, periods=(CH.Lx, None, None))
STAGE.start()
print(f"[{SCENE}] N = {CH.n} grains, L = {CH.Lx:g}, H0 = {CH.H0:.2f}, dt = {STAGE.dt:.4g} (t_coll/{t.dtDiv:g})")
sys.stdout.flush()
STAGE.run()
