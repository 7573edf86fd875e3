# -*- coding: utf-8 -*-
"""2D point force on a static bed under gravity (SPEC section 2).

Reproduces the point-force experiment of Krishnaraj & Nott, PRL 124, 198002
(2020): a monolayer bed of width 2W and height about H, made by letting a
dilute arrangement (area fraction phi0, centre spacing >= 1.5 d_p) settle under
gravity (0, -g, 0) between two side walls on a bottom wall (all walls rows of
fixed spheres). Once KE per grain (grains only) < keStop, the normal force of
every contact is recorded and a force F = pointForce m_p g (downward) is applied
to the grain nearest the middle of the free surface (the highest grain within
1 d_p of x = W). When the bed is static again (KE < keStop) the state is saved
with ``dfn`` = F_n - F_n(before) of every contact (0 before for new
contacts). The settled bed before the force is saved too. Percolation axis:
y (gravity); box_hi along y is the free surface (top of the highest grain).
The KE criterion is iso2d's (yadescripts.compression): keGrains = 'bearing'
counts the load-bearing grains only; keSnapshots/keContinue write extra
states under the force when KE crosses thresholds.

Run alone (small default)::

    yade -n -x -j1 scenarios/pointforce2d.py

Paper scale (2W = 100, H = 50, published k_n, KE 1e-12)::

    yade-batch -j1 scenarios/pointforce2d.table scenarios/pointforce2d.py

Seed ensemble::

    yade-batch -j2 scenarios/pointforce2d-seeds.table scenarios/pointforce2d.py

Units d_p = m_p = g = 1. Exit 0 on success; 2 bad parameters/geometry; 3 run failure.
"""
import sys

import numpy as np

from yadescripts import guard, packers, walls
from yadescripts.compression import PointForce, feature_checks
from yadescripts.geometry import Box
from yadescripts.model import FAST_DEFAULTS
from yadescripts.naming import Output
from yadescripts.params import DILUTE_CHECKS_2D, RUN_CHECKS_2D, read_params

SCENE = "pointforce2d"
DEFAULTS = dict(
    W2=20.0,           # bed width 2W [d_p]
    H=10.0,            # bed height [d_p] (sets N with phiEst)
    phiEst=0.82,       # expected area fraction of the bed
    phi0=0.1,          # initial area fraction of the dilute arrangement
    spacing=1.5,       # minimum initial centre spacing [d_p]
    pointForce=1.0,    # applied force [m_p g], downward
    keStop=1e-6,       # KE/grain threshold for "static" (paper 1e-12)
    keGrains="all",    # KE of the "static" criterion over 'all' grains or the load-bearing grains only ('bearing')
    keSnapshots="",    # extra states under the force when KE crosses these thresholds, e.g. "1e-7,1e-9"
    keContinue=0.0,    # after the final state, hold up to this long more for snapshots not yet reached
    tSettleMin=5.0,    # minimum settling time after release / after the force
    tMax=500.0,        # fail if not static by then
    checkEvery=100,    # iterPeriod of the stage PyRunner
    reportDt=10.0,     # progress line every reportDt time units
    maxOverlap=0.1,    # guard: largest overlap [d_p]
    maxSteps=0,        # > 0: stop after this many steps with a '-partial' state (check runs)
    seed=1,
    outdir="out/pointforce2d",
)
DEFAULTS.update(FAST_DEFAULTS)  # shortcuts: softer kn, same restitution, dt = t_coll/25 (tables: published)

t, P, cp = read_params(SCENE, DEFAULTS, checks=(
    ("W2", lambda v: v >= 4, "bed width must be >= 4 d_p"),
    ("H", lambda v: v >= 2, "bed height must be >= 2 d_p"),
    *DILUTE_CHECKS_2D,
    ("pointForce", lambda v: v > 0, "must be > 0"),
    ("keStop", lambda v: v > 0, "must be > 0"),
    *feature_checks(DEFAULTS),
    ("tSettleMin", lambda v: v >= 0, "must be >= 0"),
    ("tMax", lambda v: v > 0, "must be > 0"),
    *RUN_CHECKS_2D,
))
packers.check_packable(SCENE, (t.W2, t.H), t.phiEst, 2, t.dMin, t.dMax, dict(W2=t.W2, H=t.H, phiEst=t.phiEst))
OUT = Output(SCENE, P, DEFAULTS, f"{SCENE}-W{t.W2:g}-H{t.H:g}-seed{t.seed}", shown=("W2", "H", "seed"),
             writes=PointForce.writes(t))
rng = np.random.default_rng(t.seed)

# ------------------------------------------------------------------ geometry: a bed between two side walls, gravity -y
n = packers.n_for_fraction((t.W2, t.H), t.phiEst, 2, t.dMin, t.dMax)
H0 = n * packers.mean_area(t.dMin, t.dMax) / (t.phi0 * t.W2)
rmax, wr = 0.5 * t.dMax, 0.5
diam, grains = packers.dilute_grains(SCENE, cp, n, (rmax, rmax, 0.0), (t.W2 - rmax, H0 - rmax, 0.0), rng,
                                     t.spacing, t.dMin, t.dMax, 2)
W = [walls.line_wall(cp, "x-", 0, -1, -wr, 1, -wr, H0 + 1.0),
     walls.line_wall(cp, "x+", 0, +1, t.W2 + wr, 1, -wr, H0 + 1.0),
     walls.line_wall(cp, "y-", 1, -1, -wr, 0, -wr, t.W2 + wr)]
BED = Box(W, perc_axes=(1,), gravity=(0.0, -1.0, 0.0), n=n, diam=diam, grains=grains,
          guard=guard.Guard(grains, (-1.0, -1.0, -1.0), (t.W2 + 1.0, H0 + 2.0, 1.0), max_overlap=t.maxOverlap))

# ------------------------------------------------------------------ stage: settle, point force, settle
STAGE = PointForce(SCENE, t, P, cp, OUT, BED)
STAGE.start()
print(f"[{SCENE}] N = {n} grains, 2W = {t.W2:g}, fill from height {H0:.1f}, dt = {STAGE.dt:.4g} "
      f"(t_coll/{t.dtDiv:g})")
sys.stdout.flush()
STAGE.run()
