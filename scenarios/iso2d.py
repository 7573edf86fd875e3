# -*- coding: utf-8 -*-
"""2D isotropic compression in a square box of four particle walls (SPEC section 2).

Reproduces the isotropic-compression packings of Krishnaraj & Nott, PRL 124,
198002 (2020): a monolayer of spheres (diameters uniform in [dMin, dMax],
centres and rotations constrained to the plane) starts dilute (area fraction
phi0 = 0.1, centre spacing >= 1.5 d_p) in a square box of four walls of fixed
spheres; each wall is force-driven along its normal with the stress ramped
linearly from 0 to sigma over tRamp, then held (the force is sigma times the
current distance between the facing walls, per unit depth d_p, so the wall
STRESS is at the target). The run ends when t > tRamp, the kinetic energy per
grain (grains only) is below keStop and every wall stress is within stressTol
of sigma; the final state is written to outdir. With keGrains = 'bearing' the
KE of the stop criterion is that of the load-bearing grains only (rattlers,
grains left with < 2 contacts after iterative removal, excluded): the
leftover KE of a static packing sits almost all in rattlers (about 99%), so
this ends runs far earlier with the same load-bearing network
(docs/speed-accuracy.md). keSnapshots/keContinue: extra states when each
criterion first drops below a threshold (``-ke1e-07.npz``, ``-keb1e-07.npz``).
The stage (yadescripts.compression) is uniaxial2d's and pointforce2d's too.

Every state's metadata holds ``p_contact``, the Love-Weber mean pressure of
the contact network (granperc.analysis.stress) over sigma: about 1 for a packing
that carries the wall stress. The walls are lines of bumpy spheres that
cross at the corners, and a grain wedged between two walls there can hold
them apart; the network then carries less (p_contact < 0.8 warns: 1 in 5-20
states at L = 10-30, the worst 0.13; docs/speed-accuracy.md).

The box side at the end is about L: the number of grains is
N = phiEst L^2 / (pi <d^2>/4).

Run alone (small default, 412 grains: 14 s of CPU on one core, measured)::

    yade -n -x -j1 scenarios/iso2d.py

Paper scale (L = 100, published k_n, 940 time units ramp, KE 1e-11)::

    yade-batch -j1 scenarios/iso2d.table scenarios/iso2d.py

Seed ensemble (10 seeds at L = 20)::

    yade-batch -j2 scenarios/iso2d-seeds.table scenarios/iso2d.py

Units: d_p = m_p = g = 1; stress in m_p g/d_p^2 (2D, per unit depth d_p).
Exit status 0 on success; 2 for bad parameters or impossible geometry; 3 when
the run fails (instability, lost particles, no convergence by tMax).
"""
import math
import sys

import numpy as np

from yadescripts import guard, packers, walls
from yadescripts.compression import Compression, feature_checks
from yadescripts.geometry import Box
from yadescripts.model import FAST_DEFAULTS
from yadescripts.naming import Output
from yadescripts.params import DILUTE_CHECKS_2D, RUN_CHECKS_2D, read_params

SCENE = "iso2d"
DEFAULTS = dict(
    L=20.0,            # target box side at the end [d_p]
    phiEst=0.82,       # expected final area fraction (sets N)
    phi0=0.1,          # initial area fraction
    spacing=1.5,       # minimum initial centre spacing [d_p]
    sigma=2.45,        # target wall stress [m_p g/d_p^2]
    tRamp=100.0,       # ramp time [sqrt(d_p/g)] (paper 940)
    keStop=1e-6,       # stop when KE/grain < keStop [m_p g d_p] (paper 1e-11; rattlers carry most of the rest)
    keGrains="all",    # KE of the stop criterion over 'all' grains or the load-bearing grains only ('bearing')
    keSnapshots="",    # extra states when KE crosses these thresholds, e.g. "1e-7,1e-9" (both criteria)
    keContinue=0.0,    # after the final state, hold up to this long more for snapshots not yet reached
    stressTol=0.01,    # and every wall stress within this fraction of sigma
    vMax=0.0,          # > 0: cap of the walls' inward speed [sqrt(g d_p)] (fast protocol: no impact on the dilute pack)
    tMax=400.0,        # fail if not converged by then
    checkEvery=100,    # iterPeriod of the stage PyRunner
    reportDt=10.0,      # progress line every reportDt time units
    maxOverlap=0.1,    # guard: largest overlap [d_p]
    maxSteps=0,        # > 0: stop after this many steps with a '-partial' state (check runs)
    seed=1,
    outdir="out/iso2d",
)
DEFAULTS.update(FAST_DEFAULTS)  # shortcuts: softer kn, same restitution, dt = t_coll/25 (tables: published)

t, P, cp = read_params(SCENE, DEFAULTS, checks=(
    ("L", lambda v: v >= 4, "box side must be >= 4 d_p"),
    *DILUTE_CHECKS_2D,
    ("sigma", lambda v: v > 0, "wall stress must be > 0"),
    ("tRamp", lambda v: v >= 0, "ramp time must be >= 0"),
    ("keStop", lambda v: v > 0, "must be > 0"),
    *feature_checks(DEFAULTS),
    ("stressTol", lambda v: v > 0, "must be > 0"),
    ("vMax", lambda v: v >= 0, "must be >= 0 (0: no cap)"),
    ("tMax", lambda v, p: v > p["tRamp"], "must exceed tRamp"),
    *RUN_CHECKS_2D,
))
packers.check_packable(SCENE, (t.L, t.L), t.phiEst, 2, t.dMin, t.dMax, dict(L=t.L, phiEst=t.phiEst))
OUT = Output(SCENE, P, DEFAULTS, f"{SCENE}-L{t.L:g}-seed{t.seed}", shown=("L", "seed"), writes=Compression.writes(t))
rng = np.random.default_rng(t.seed)

# ------------------------------------------------------------------ geometry: a square box of four walls
n = packers.n_for_fraction((t.L, t.L), t.phiEst, 2, t.dMin, t.dMax)
L0 = math.sqrt(n * packers.mean_area(t.dMin, t.dMax) / t.phi0)
rmax, wr = 0.5 * t.dMax, 0.5
diam, grains = packers.dilute_grains(SCENE, cp, n, (rmax, rmax, 0.0), (L0 - rmax, L0 - rmax, 0.0), rng,
                                     t.spacing, t.dMin, t.dMax, 2)
W = [walls.line_wall(cp, "x-", 0, -1, -wr, 1, -wr, L0 + wr),
     walls.line_wall(cp, "x+", 0, +1, L0 + wr, 1, -wr, L0 + wr),
     walls.line_wall(cp, "y-", 1, -1, -wr, 0, -wr, L0 + wr),
     walls.line_wall(cp, "y+", 1, +1, L0 + wr, 0, -wr, L0 + wr)]
BOX = Box(W, perc_axes=(0, 1), n=n, diam=diam, grains=grains,
          guard=guard.Guard(grains, (-2, -2, -1), (L0 + 2, L0 + 2, 1), max_overlap=t.maxOverlap))

# ------------------------------------------------------------------ stage: ramp/hold the wall stress until static
STAGE = Compression(SCENE, t, P, cp, OUT, BOX, common=True, p_contact="mean")
STAGE.start()
print(f"[{SCENE}] N = {n} grains, L0 = {L0:.2f}, dt = {STAGE.dt:.4g} (t_coll/{t.dtDiv:g}), "
      f"e_n(pair) = {cp.restitution(0.5):.4f}, e_n(wall) = {cp.restitution(1.0):.4f}")
sys.stdout.flush()
STAGE.run()
