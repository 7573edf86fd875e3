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
(docs/speed-accuracy.md). keSnapshots writes extra states the first time
each criterion ('all', 'bearing') drops below each listed threshold
(``-ke1e-07.npz``, ``-keb1e-07.npz``, ...), and keContinue holds on after
the final state for the snapshots not yet reached.

Every state's metadata holds ``p_contact``, the Love-Weber mean pressure of
the contact network (granperc.stress) over sigma: about 1 for a packing
that carries the wall stress. The walls are lines of bumpy spheres that
cross at the corners, and a grain wedged between two walls there can hold
them apart; the network then carries less (p_contact < 0.8 warns: 1 in 5-20
states at L = 10-30, the worst 0.13; docs/speed-accuracy.md).

The box side at the end is about L: the number of grains is
N = phiEst L^2 / (pi <d^2>/4).

Run alone (small default, about 20 s on one core)::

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
from yade import O, PyRunner

from yadescripts import guard, inertial, naming, packing, progress, scene, stop, walls
from yadescripts.controllers import StressControl, ramp
from yadescripts.export import checkpoint, export_state
from yadescripts.geometry import Box
from yadescripts.model import FAST_DEFAULTS, engines
from yadescripts.params import DILUTE_CHECKS_2D, RUN_CHECKS_2D, read_params
from granperc.stress import JAM_RATIO, ContactStress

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
    ("keGrains", lambda v: v in ("all", "bearing"), "must be 'all' or 'bearing'"),
    ("keSnapshots", stop.valid_thresholds, "must be comma-separated positive numbers, e.g. '1e-7,1e-9'"),
    ("keContinue", lambda v: v >= 0, "must be >= 0"),
    ("stressTol", lambda v: v > 0, "must be > 0"),
    ("vMax", lambda v: v >= 0, "must be >= 0 (0: no cap)"),
    ("tMax", lambda v, p: v > p["tRamp"], "must exceed tRamp"),
    *RUN_CHECKS_2D,
))
packing.check_packable(SCENE, (t.L, t.L), t.phiEst, 2, t.dMin, t.dMax, dict(L=t.L, phiEst=t.phiEst))
SNAP_SUFFIXES = {(kind, thr): f"-{'ke' if kind == 'all' else 'keb'}{thr:g}"
                 for thr in stop.parse_thresholds(t.keSnapshots) for kind in ("all", "bearing")}
OUT = naming.Output(SCENE, P, DEFAULTS, f"{SCENE}-L{t.L:g}-seed{t.seed}", shown=("L", "seed"),
                    writes=("",) + (("-partial",) if t.maxSteps else ()) + tuple(SNAP_SUFFIXES.values()))
LIMIT = scene.StepLimit(SCENE, t.maxSteps)
rng = np.random.default_rng(t.seed)

# ------------------------------------------------------------------ geometry
n = packing.n_for_fraction((t.L, t.L), t.phiEst, 2, t.dMin, t.dMax)
L0 = math.sqrt(n * packing.mean_area(t.dMin, t.dMax) / t.phi0)
rmax = 0.5 * t.dMax
diam, grains = packing.dilute_grains(SCENE, cp, n, (rmax, rmax, 0.0), (L0 - rmax, L0 - rmax, 0.0), rng,
                                     t.spacing, t.dMin, t.dMax, 2)
wr = 0.5
W = [walls.line_wall(cp, "x-", 0, -1, -wr, 1, -wr, L0 + wr),
     walls.line_wall(cp, "x+", 0, +1, L0 + wr, 1, -wr, L0 + wr),
     walls.line_wall(cp, "y-", 1, -1, -wr, 0, -wr, L0 + wr),
     walls.line_wall(cp, "y+", 1, +1, L0 + wr, 0, -wr, L0 + wr)]
BOX = Box(W, perc_axes=(0, 1))
ctl = StressControl(W, W, 2)
grd = guard.Guard(grains, (-2, -2, -1), (L0 + 2, L0 + 2, 1), max_overlap=t.maxOverlap)

O.dt = cp.dt(t.dtDiv)
O.engines = engines(
    [PyRunner(command="stage()", iterPeriod=int(t.checkEvery), label="stageRunner")])
STATE = OUT.state()              # the final state; every file of the run is OUTDIR/TAG... (yadescripts.naming)
nextReport = [0.0]
result = {}
RATE = inertial.StrainRate(t.reportDt)   # wall stress and |d ln(gap)/dt|, gap = sqrt(box area), smoothed over reportDt
INERTIAL = inertial.Monitor(SCENE)      # one "not quasistatic" warning per stage
SNAP = {key: None for key in SNAP_SUFFIXES}

print(f"[{SCENE}] N = {n} grains, L0 = {L0:.2f}, dt = {O.dt:.4g} (t_coll/{t.dtDiv:g}), "
      f"e_n(pair) = {cp.restitution(0.5):.4f}, e_n(wall) = {cp.restitution(1.0):.4f}")
sys.stdout.flush()


def save(path, stresses, info):
    """Write the state to ``path`` with the wall stresses, box side, ``info`` and the contact network's
    pressure (Love-Weber, granperc.stress; ``p_contact`` = its ratio to sigma) in its metadata. A ratio
    below JAM_RATIO means the walls are held apart by a few grains wedged between two walls at a corner
    (bumpy particle walls cross there) rather than by the packing: warned, the state is still written."""
    side = [W[1].face() - W[0].face(), W[3].face() - W[2].face()]
    st = export_state(path, SCENE, P, BOX, save=False,
                      extra_meta=dict(info, wall_stress=stresses, box_side=side, n_grains=n,
                                      inertial_max=dict(INERTIAL.largest)))
    cs = ContactStress().compute(st)
    ratio = cs.pressure / t.sigma
    st.meta.update(p_contact=ratio, s_contact=cs.tensor.tolist())
    if ratio < JAM_RATIO:
        print(f"[{SCENE}] WARNING: the contact network carries {100 * ratio:.0f}% of the wall stress "
              f"(Love-Weber pressure {cs.pressure:.4g}, sigma {t.sigma:g}): the walls are jammed at a corner "
              f"by grains wedged between two walls; this state is not a packing at sigma ({path})")
    if naming.may_write(SCENE, path, P):   # a state of other parameters there is refused (exit 2)
        st.save(path)
    return side, st


def stage():
    """The ONE stage runner: ramp/hold the stress, guard, report, stop and export."""
    tm = O.time
    sig = ramp(tm, t.tRamp, t.sigma)
    ctl.apply(sig, common=tm < t.tRamp, v_max=t.vMax)
    ke = stop.ke_per_grain(grains)
    if not grd.check(ke):
        return
    if LIMIT.partial_state(OUT.state("-partial"), P, ke, BOX):
        return
    stresses = [ctl.stress(w) for w in W]
    p_wall = float(np.mean(stresses))
    stg = "ramp" if tm < t.tRamp else "hold"
    RATE.add(tm, math.sqrt((W[1].face() - W[0].face()) * (W[3].face() - W[2].face())), p_wall)
    i_num = INERTIAL.update(stg, RATE.inertial(2), tm, loaded=RATE.pressure >= inertial.LOAD_FRACTION * t.sigma,
                            what="compression too fast: raise tRamp")
    if tm >= nextReport[0]:
        nextReport[0] += t.reportDt
        progress.report(SCENE, stg, tm, O.iter, ke, stress=p_wall, overlap=grd.largest_overlap, inertial_i=i_num)
    held = tm > t.tRamp and all(abs(s - t.sigma) <= t.stressTol * t.sigma for s in stresses)
    if held and (SNAP or t.keGrains == "bearing"):
        keb, rat_frac, nb = stop.ke_bearing(grains)
        info = dict(ke_per_grain=ke, ke_bearing=keb, ke_rattler_fraction=rat_frac, n_bearing=nb)
        for (kind, thr), done in SNAP.items():
            if done is None and (ke if kind == "all" else keb) < thr:
                path = OUT.state(SNAP_SUFFIXES[(kind, thr)])
                save(path, stresses, dict(info, snapshot=dict(criterion=kind, threshold=thr)))
                SNAP[(kind, thr)] = path
                print(f"[{SCENE}] snapshot at KE({kind}) < {thr:g}: t = {tm:.5g}, KE/grain = {ke:.3g}, "
                      f"KE/bearing grain = {keb:.3g}, rattlers hold {100 * rat_frac:.1f}% of the KE: {path}")
                sys.stdout.flush()
    else:
        info = dict(ke_per_grain=ke)
    ke_stop = ke if t.keGrains == "all" else info.get("ke_bearing", float("inf"))
    if result:  # final state written: hold on (keContinue) only for snapshots not reached yet
        if all(v is not None for v in SNAP.values()) or tm > result["t"] + t.keContinue:
            O.pause()
        return
    if held and ke_stop < t.keStop:
        if "ke_rattler_fraction" not in info:
            keb, rat_frac, nb = stop.ke_bearing(grains)
            info.update(ke_bearing=keb, ke_rattler_fraction=rat_frac, n_bearing=nb)
        side, st = save(STATE, stresses, info)
        result.update(ke=ke, stresses=stresses, side=side, contacts=st.n_contacts, info=info, t=tm)
        if t.keContinue <= 0 or all(v is not None for v in SNAP.values()):
            O.pause()
    elif tm > t.tMax:  # (not reached once the final state is written)
        kt, kr, kq = stop.ke_parts(grains)
        guard.fail(f"not converged: KE/grain = {ke:.3g} (translational {kt:.3g}, rotational {kr:.3g}, "
                   f"of which rattlers with < 2 contacts {kq:.3g}; target {t.keStop:g}), wall stresses "
                   f"{[round(s, 4) for s in stresses]} (target {t.sigma:g}) at t = {tm:.4g} > tMax = {t.tMax:g}")


scene.run(LIMIT)
checkpoint(OUT.path(".checkpoint.yade.gz"))
phi = float(np.sum(np.pi * diam ** 2 / 4) / (result["side"][0] * result["side"][1]))
print(f"[{SCENE}] done: final state at t = {result['t']:.5g} (run ended at t = {O.time:.5g}, step {O.iter}), KE/grain = {result['ke']:.3g}, "
      f"wall stresses = {[round(s, 4) for s in result['stresses']]}, box = {result['side'][0]:.3f} x "
      f"{result['side'][1]:.3f}, area fraction = {phi:.4f}, contacts = {result['contacts']}")
print(f"[{SCENE}] kinetic energy left: {result['ke']:.3g} per grain, {result['info']['ke_bearing']:.3g} per "
      f"load-bearing grain ({result['info']['n_bearing']} of {n}); rattlers hold "
      f"{100 * result['info']['ke_rattler_fraction']:.1f}% of it")
print(f"[{SCENE}] state: {STATE}")
sys.stdout.flush()
sys.exit(0)
