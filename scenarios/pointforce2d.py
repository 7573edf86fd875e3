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
from yade import O, PyRunner

from yadescripts import guard, inertial, naming, packing, progress, scene, stop, walls
from yadescripts.controllers import point_force
from yadescripts.export import checkpoint, export_state, normal_forces
from yadescripts.geometry import Box
from yadescripts.model import FAST_DEFAULTS, engines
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
    ("tSettleMin", lambda v: v >= 0, "must be >= 0"),
    ("tMax", lambda v: v > 0, "must be > 0"),
    *RUN_CHECKS_2D,
))
packing.check_packable(SCENE, (t.W2, t.H), t.phiEst, 2, t.dMin, t.dMax, dict(W2=t.W2, H=t.H, phiEst=t.phiEst))
OUT = naming.Output(SCENE, P, DEFAULTS, f"{SCENE}-W{t.W2:g}-H{t.H:g}-seed{t.seed}", shown=("W2", "H", "seed"),
                    writes=("-before", "") + (("-partial",) if t.maxSteps else ()))
LIMIT = scene.StepLimit(SCENE, t.maxSteps)
rng = np.random.default_rng(t.seed)

# ------------------------------------------------------------------ geometry
n = packing.n_for_fraction((t.W2, t.H), t.phiEst, 2, t.dMin, t.dMax)
H0 = n * packing.mean_area(t.dMin, t.dMax) / (t.phi0 * t.W2)
rmax, wr = 0.5 * t.dMax, 0.5
diam, grains = packing.dilute_grains(SCENE, cp, n, (rmax, rmax, 0.0), (t.W2 - rmax, H0 - rmax, 0.0), rng,
                                     t.spacing, t.dMin, t.dMax, 2)
W = [walls.line_wall(cp, "x-", 0, -1, -wr, 1, -wr, H0 + 1.0),
     walls.line_wall(cp, "x+", 0, +1, t.W2 + wr, 1, -wr, H0 + 1.0),
     walls.line_wall(cp, "y-", 1, -1, -wr, 0, -wr, t.W2 + wr)]
grd = guard.Guard(grains, (-1.0, -1.0, -1.0), (t.W2 + 1.0, H0 + 2.0, 1.0), max_overlap=t.maxOverlap)
GRAV = (0.0, -1.0, 0.0)
BED = Box(W, perc_axes=(1,), gravity=GRAV)

O.dt = cp.dt(t.dtDiv)
O.engines = engines([PyRunner(command="stage()", iterPeriod=int(t.checkEvery), label="stageRunner")], gravity=GRAV)
S = dict(stage="settle", t0=0.0, next_report=0.0, before=None, target=None)
INERTIAL = inertial.Monitor(SCENE)  # one "not quasistatic" warning per stage (the point-force stage)
print(f"[{SCENE}] N = {n} grains, 2W = {t.W2:g}, fill from height {H0:.1f}, dt = {O.dt:.4g} (t_coll/{t.dtDiv:g})")
sys.stdout.flush()


def free_surface():
    """Height of the top of the highest grain."""
    return max(O.bodies[i].state.pos[1] + O.bodies[i].shape.radius for i in grains)


def pick_target():
    """Id of the highest grain with |x - W| <= 1 d_p (widened until one is found)."""
    xc = 0.5 * t.W2
    for width in (1.0, 2.0, 4.0, t.W2):
        near = [i for i in grains if abs(O.bodies[i].state.pos[0] - xc) <= width]
        if near:
            return max(near, key=lambda i: O.bodies[i].state.pos[1])
    return grains[0]


def stage():
    """The ONE stage runner: settle, apply the point force, settle again, export with Delta F_n."""
    tm = O.time
    ke = stop.ke_per_grain(grains)
    if not grd.check(ke):
        return
    if LIMIT.reached():
        LIMIT.partial_state(OUT.state("-partial"), P, ke, BED, box_hi=(None, free_surface(), None))
        return
    if tm >= S["next_report"]:
        S["next_report"] += t.reportDt
        # local gravity I (yadescripts.inertial): v_rms/d_p against the mid-depth pressure of the bed;
        # warned about in the point-force stage only (settling from the dilute start is deposition)
        i_num = INERTIAL.update(S["stage"], inertial.gravity_inertial(grains, free_surface(), t.phiEst, 2), tm,
                                loaded=S["stage"] == "force", what="the bed is still moving under the point force")
        progress.report(SCENE, S["stage"], tm, O.iter, ke, stress=W[2].normal_load() / t.W2,
                        overlap=grd.largest_overlap, inertial_i=i_num)
    static = ke < t.keStop and tm - S["t0"] >= t.tSettleMin
    if static and S["stage"] == "settle":
        top = free_surface()
        export_state(OUT.state("-before"), SCENE, P, BED, box_hi=(None, top, None),
                     extra_meta=dict(stage="before", ke_per_grain=ke, free_surface=top, n_grains=n))
        S["before"] = normal_forces()
        S["target"] = pick_target()
        point_force(S["target"], (0.0, -t.pointForce, 0.0))
        S.update(stage="force", t0=tm, top=top)
        print(f"[{SCENE}] bed static at t = {tm:.4g} (free surface {top:.3f}); force {t.pointForce:g} m_p g "
              f"on grain {S['target']} at {tuple(round(x, 3) for x in O.bodies[S['target']].state.pos)}")
        sys.stdout.flush()
    elif static and S["stage"] == "force":
        path = OUT.state()
        st = export_state(path, SCENE, P, BED, dfn=S["before"], box_hi=(None, S["top"], None),
                          extra_meta=dict(stage="after", ke_per_grain=ke, free_surface=S["top"],
                                          point_force_id=S["target"], point_force=[0.0, -t.pointForce, 0.0],
                                          n_grains=n))
        S.update(stage="done", path=path, dfn=st.dfn)
        O.pause()
    elif tm > t.tMax:
        guard.fail(f"not static: KE/grain = {ke:.3g} > keStop = {t.keStop:g} in stage {S['stage']!r} "
                   f"at t = {tm:.4g} > tMax = {t.tMax:g}")


scene.run(LIMIT)
checkpoint(OUT.path(".checkpoint.yade.gz"))
d = S["dfn"]
print(f"[{SCENE}] done: t = {O.time:.4g}, steps = {O.iter}, contacts = {len(d)}, "
      f"Delta F_n > 0 on {int(np.sum(d > 1e-9))}, max Delta F_n = {d.max():.4g}, sum over bottom wall "
      f"should rise by {t.pointForce:g}")
print(f"[{SCENE}] state: {S['path']}")
sys.stdout.flush()
sys.exit(0)
