"""The compression stage of the 2D packing scenes: load a dilute pack until it is static, then export.

One class per family, called by the scene's ONE PyRunner (SPEC section 2):

* :class:`Compression` (iso2d, uniaxial2d): force-driven walls with the wall
  stress ramped linearly from 0 to ``sigma`` over ``tRamp``, then held
  (:class:`yadescripts.controllers.StressControl`; iso2d: four walls with
  equal forces during the ramp, ``common``; uniaxial2d: the two walls of the
  periodic channel). The run ends when t > tRamp, every wall stress is
  within ``stressTol`` of sigma and the KE criterion holds (below);
* :class:`PointForce` (pointforce2d): the bed settles under gravity until
  static (KE criterion and at least ``tSettleMin``), is saved (``-before``),
  takes a point force on the grain at the middle of its free surface,
  settles again and is saved with Delta F_n.

What the family shares (:class:`StaticCriterion` and :meth:`Compression.save`):

* the KE criterion: KE per grain below ``keStop`` over all grains
  (``keGrains = 'all'``) or over the load-bearing grains only
  (``'bearing'``: rattlers, grains left with < 2 contacts after iterative
  removal, excluded; :func:`yadescripts.stop.ke_bearing`);
* KE snapshots (``keSnapshots``, e.g. ``"1e-7,1e-9"``): an extra state the
  first time each criterion drops below each threshold while the load is
  held (``-ke1e-07.npz``, ``-keb1e-07.npz``), and ``keContinue``: hold up to
  this long after the final state for the snapshots not reached yet;
* the contact-network pressure check (``pContact``): the Love-Weber stress
  of the contact network (:class:`granperc.analysis.stress.ContactStress`) over the
  applied stress, in the state's metadata ``p_contact`` (and the tensor
  ``s_contact``), with a warning below :data:`granperc.analysis.stress.JAM_RATIO`
  (walls held apart by grains wedged at a corner). 'mean': the mean
  pressure over sigma (iso2d); 'yy': sigma_yy over sigma (uniaxial2d);
  'off': not computed.

A scene without a parameter (``keGrains``, ``keSnapshots``, ``keContinue``,
``pContact``, ``vMax``) gets the default that keeps its behaviour: 'all',
none, 0, the scene's own check (iso2d 'mean', else 'off'), no cap. Cost per call: O(N + M) (KE, guard, stresses; the
load-bearing grains only when the load is held and they are needed).
"""

from __future__ import annotations

import sys

import numpy as np

from . import guard as guard_
from . import inertial, progress_lines, stop
from .controllers import StressControl, point_force, ramp
from .snapshot import export_state, normal_forces, save_state
from .scene import Stage


def table_value(t, name, default):
    """``t.name`` where the scene has the parameter, else ``default``."""
    return getattr(t, name, default)


#: the parameters of the family features, with the defaults that keep a scene's behaviour
FEATURE_DEFAULTS = dict(keGrains="all", keSnapshots="", keContinue=0.0, pContact="off")


def feature_checks(defaults):
    """The :func:`yadescripts.params.read_params` checks of the family features' parameters in ``defaults``."""
    checks = (
        ("keGrains", lambda v: v in ("all", "bearing"), "must be 'all' or 'bearing'"),
        ("keSnapshots", stop.valid_thresholds, "must be comma-separated positive numbers, e.g. '1e-7,1e-9'"),
        ("keContinue", lambda v: v >= 0, "must be >= 0"),
        ("pContact", lambda v: v in ("mean", "yy", "off"), "must be 'mean', 'yy' or 'off'"),
    )
    return tuple(c for c in checks if c[0] in defaults)


def snapshot_suffixes(t) -> dict:
    """{(criterion, threshold): file suffix} of the KE snapshots of table ``t`` ('all': -ke, 'bearing': -keb)."""
    return {(kind, thr): f"-{'ke' if kind == 'all' else 'keb'}{thr:g}"
            for thr in stop.parse_thresholds(table_value(t, "keSnapshots", "")) for kind in ("all", "bearing")}


class StaticCriterion:
    """The KE criterion and the KE snapshots of a static packing (see the module docstring)."""

    def __init__(self, t, grains):
        self.grains = grains
        self.ke_grains = table_value(t, "keGrains", "all")
        self.ke_stop = t.keStop
        self.suffixes = snapshot_suffixes(t)
        self.snap = {key: None for key in self.suffixes}   # (criterion, threshold) -> path once written

    def info(self, ke, loaded):
        """KE metadata of a call: KE/grain, and where needed (``loaded`` and snapshots or 'bearing') the
        load-bearing KE, the rattlers' share and the number of bearing grains."""
        if loaded and (self.snap or self.ke_grains == "bearing"):
            keb, rat_frac, nb = stop.ke_bearing(self.grains)
            return dict(ke_per_grain=ke, ke_bearing=keb, ke_rattler_fraction=rat_frac, n_bearing=nb)
        return dict(ke_per_grain=ke)

    def ke(self, info):
        """The KE of the stop criterion (inf where the bearing KE was not computed)."""
        return info["ke_per_grain"] if self.ke_grains == "all" else info.get("ke_bearing", float("inf"))

    def due(self, info):
        """[(criterion, threshold, path suffix)] of the snapshots first reached now."""
        if "ke_bearing" not in info:
            return []
        return [(kind, thr, self.suffixes[(kind, thr)]) for (kind, thr), done in self.snap.items()
                if done is None and (info["ke_per_grain"] if kind == "all" else info["ke_bearing"]) < thr]

    def all_taken(self) -> bool:
        """True when every snapshot was written (or none was asked for)."""
        return all(v is not None for v in self.snap.values())

    def complete(self, info):
        """``info`` with the load-bearing KE added (the final state always records it)."""
        if "ke_rattler_fraction" not in info:
            keb, rat_frac, nb = stop.ke_bearing(self.grains)
            info.update(ke_bearing=keb, ke_rattler_fraction=rat_frac, n_bearing=nb)
        return info


class Compression(Stage):
    """Ramp and hold the wall stress until the packing is static; export (iso2d, uniaxial2d).

    Parameters (beyond :class:`yadescripts.scene.Stage`'s)
    ----------
    geom : yadescripts.geometry.Box or yadescripts.channel.Channel
        Walls (all force-driven), grains, guard, ``gap()`` (the strain-rate
        gap), ``n`` and ``diam``.
    periods : sequence of 3 (float or None) or None
        Cell periods of :class:`~yadescripts.controllers.StressControl` (channel: (L, None, None)).
    common : bool
        Equal wall forces (the mean loaded extent) during the ramp (iso2d's box).
    p_contact : str
        The contact-network check where the scene has no ``pContact`` parameter (iso2d: 'mean').

    Reads from ``t``: sigma, tRamp, keStop, stressTol, tMax, reportDt, and
    where the scene has them vMax, keGrains, keSnapshots, keContinue, pContact.
    """

    def __init__(self, scene, t, params, cp, out, geom, periods=None, common=False, p_contact="off"):
        super().__init__(scene, t, params, cp, out, geom)
        self.common = common
        self.v_max = table_value(t, "vMax", 0.0)
        self.ke_continue = table_value(t, "keContinue", 0.0)
        self.p_contact = table_value(t, "pContact", p_contact)
        self.ctl = StressControl(geom.walls, geom.walls, 2, periods=periods)
        self.static = StaticCriterion(t, geom.grains)
        self.rate = inertial.StrainRate(t.reportDt)   # wall stress and |d ln(gap)/dt|, smoothed over reportDt
        self.inertial = inertial.Monitor(scene)       # one "not quasistatic" warning per stage
        self.next_report = 0.0
        self.result = {}
        self.state = out.state()

    @staticmethod
    def writes(t):
        """Suffixes of the states a run of table ``t`` may write (final, partial, KE snapshots)."""
        return ("",) + (("-partial",) if t.maxSteps else ()) + tuple(snapshot_suffixes(t).values())

    def save(self, path, stresses, info, status="final"):
        """Write the state to ``path`` with the wall stresses, the geometry's size, ``info`` and (pContact)
        the contact network's stress over sigma in its metadata; return the state. A ratio below
        JAM_RATIO means the walls are held apart by a few grains wedged between two walls at a corner
        rather than by the packing: warned, the state is still written."""
        g = self.geom
        st = export_state(path, self.scene, self.params, g, save=False,
                          extra_meta=dict(info, wall_stress=stresses, **g.size_meta(), n_grains=g.n,
                                          inertial_max=dict(self.inertial.largest)))
        if self.p_contact != "off":
            from granperc.analysis.stress import JAM_RATIO, ContactStress
            cs = ContactStress().compute(st)
            carried = cs.pressure if self.p_contact == "mean" else float(cs.tensor[1, 1])
            ratio = carried / self.t.sigma
            st.meta.update(p_contact=ratio, s_contact=cs.tensor.tolist())
            if ratio < JAM_RATIO:
                print(f"[{self.scene}] WARNING: the contact network carries {100 * ratio:.0f}% of the wall stress "
                      f"(Love-Weber {'pressure' if self.p_contact == 'mean' else 'sigma_yy'} {carried:.4g}, "
                      f"sigma {self.t.sigma:g}): the walls are jammed at a corner by grains wedged between two "
                      f"walls; this state is not a packing at sigma ({path})")
        save_state(st, path, self.scene, self.params, status)   # a state of other parameters there: exit 2
        return st

    def step(self):
        """One call: ramp/hold the stress, guard, report, snapshots, stop and export."""
        from yade import O
        t, g = self.t, self.geom
        tm = O.time
        self.ctl.apply(ramp(tm, t.tRamp, t.sigma), common=self.common and tm < t.tRamp, v_max=self.v_max)
        ke = stop.ke_per_grain(g.grains)
        if not g.guard.check(ke):
            return
        if self.limit.partial_state(self.out.state("-partial"), self.params, ke, g):
            return
        stresses = [self.ctl.stress(w) for w in g.walls]
        p_wall = float(np.mean(stresses))
        stg = "ramp" if tm < t.tRamp else "hold"
        self.rate.add(tm, g.gap(), p_wall)
        i_num = self.inertial.update(stg, self.rate.inertial(2), tm,
                                     loaded=self.rate.pressure >= inertial.LOAD_FRACTION * t.sigma,
                                     what="compression too fast: raise tRamp")
        if tm >= self.next_report:
            self.next_report += t.reportDt
            progress_lines.report(self.scene, stg, tm, O.iter, ke, stress=p_wall, overlap=g.guard.largest_overlap,
                                  inertial_i=i_num)
        held = tm > t.tRamp and all(abs(s - t.sigma) <= t.stressTol * t.sigma for s in stresses)
        info = self.static.info(ke, held)
        for kind, thr, suffix in self.static.due(info):
            path = self.out.state(suffix)
            self.save(path, stresses, dict(info, snapshot=dict(criterion=kind, threshold=thr)), status="snapshot")
            self.static.snap[(kind, thr)] = path
            print(f"[{self.scene}] snapshot at KE({kind}) < {thr:g}: t = {tm:.5g}, KE/grain = {ke:.3g}, "
                  f"KE/bearing grain = {info['ke_bearing']:.3g}, rattlers hold "
                  f"{100 * info['ke_rattler_fraction']:.1f}% of the KE: {path}")
            sys.stdout.flush()
        if self.result:  # final state written: hold on (keContinue) only for snapshots not reached yet
            if self.static.all_taken() or tm > self.result["t"] + self.ke_continue:
                O.pause()
            return
        if held and self.static.ke(info) < t.keStop:
            info = self.static.complete(info)
            st = self.save(self.state, stresses, info)
            self.result.update(ke=ke, stresses=stresses, size=g.size_meta(), contacts=st.n_contacts, info=info, t=tm)
            if self.ke_continue <= 0 or self.static.all_taken():
                O.pause()
        elif tm > t.tMax:  # (not reached once the final state is written)
            kt, kr, kq = stop.ke_parts(g.grains)
            guard_.fail(f"not converged: KE/grain = {ke:.3g} (translational {kt:.3g}, rotational {kr:.3g}, "
                        f"of which rattlers with < 2 contacts {kq:.3g}; target {t.keStop:g}), wall stresses "
                        f"{[round(s, 4) for s in stresses]} (target {t.sigma:g}) at t = {tm:.4g} > tMax = {t.tMax:g}")

    def done(self, wall):
        """The summary lines: final state, wall stresses, size, area fraction, contacts, KE left."""
        from yade import O
        r, g = self.result, self.geom
        phi = float(np.sum(np.pi * g.diam ** 2 / 4) / g.area(r["size"]))
        print(f"[{self.scene}] done: final state at t = {r['t']:.5g} (run ended at t = {O.time:.5g}, steps = {O.iter}), "
              f"KE/grain = {r['ke']:.3g}, wall stresses = {[round(s, 4) for s in r['stresses']]}, "
              f"{g.size_text(r['size'])}, area fraction = {phi:.4f}, contacts = {r['contacts']}")
        info = r["info"]
        print(f"[{self.scene}] kinetic energy left: {r['ke']:.3g} per grain, {info['ke_bearing']:.3g} per "
              f"load-bearing grain ({info['n_bearing']} of {g.n}); rattlers hold "
              f"{100 * info['ke_rattler_fraction']:.1f}% of it")
        print(f"[{self.scene}] state: {self.state}")


class PointForce(Compression):
    """Settle a bed under gravity, apply a point force at its free surface, settle again (pointforce2d).

    ``geom``: a :class:`yadescripts.geometry.Box` with the side walls and the
    floor (walls x-, x+, y-), gravity, grains and guard. Reads from ``t``:
    W2, pointForce, keStop, tSettleMin, tMax, reportDt, phiEst, and where the
    scene has them keGrains, keSnapshots, keContinue. The KE criterion
    (:class:`StaticCriterion`) decides "static" in both settling phases; KE
    snapshots are taken in the point-force phase (the bed loaded by the force).
    """

    def __init__(self, scene, t, params, cp, out, geom):
        Stage.__init__(self, scene, t, params, cp, out, geom)
        self.static = StaticCriterion(t, geom.grains)
        self.ke_continue = table_value(t, "keContinue", 0.0)
        self.inertial = inertial.Monitor(scene)  # one "not quasistatic" warning per stage (the point-force stage)
        self.phase, self.t0, self.next_report = "settle", 0.0, 0.0
        self.before = self.target = self.top = self.dfn = None
        self.result = {}
        self.state = out.state()

    @staticmethod
    def writes(t):
        """Suffixes of the states a run of table ``t`` may write (before, final, partial, KE snapshots)."""
        return ("-before", "") + (("-partial",) if t.maxSteps else ()) + tuple(snapshot_suffixes(t).values())

    def free_surface(self):
        """Height of the top of the highest grain."""
        from yade import O
        return max(O.bodies[i].state.pos[1] + O.bodies[i].shape.radius for i in self.geom.grains)

    def pick_target(self):
        """Id of the highest grain with |x - W| <= 1 d_p (widened until one is found)."""
        from yade import O
        grains, xc = self.geom.grains, 0.5 * self.t.W2
        for width in (1.0, 2.0, 4.0, self.t.W2):
            near = [i for i in grains if abs(O.bodies[i].state.pos[0] - xc) <= width]
            if near:
                return max(near, key=lambda i: O.bodies[i].state.pos[1])
        return grains[0]

    def export(self, path, ke, info, **kw):
        """Write a state of the bed (box_hi along y at the free surface of the settled bed)."""
        return export_state(path, self.scene, self.params, self.geom, box_hi=(None, self.top, None),
                            extra_meta=dict(info, ke_per_grain=ke, free_surface=self.top, n_grains=self.geom.n,
                                            **kw.pop("meta", {})), **kw)

    def step(self):
        """One call: settle, apply the point force, settle again, export with Delta F_n."""
        from yade import O
        t, g = self.t, self.geom
        tm = O.time
        ke = stop.ke_per_grain(g.grains)
        if not g.guard.check(ke):
            return
        if self.limit.reached():
            self.limit.partial_state(self.out.state("-partial"), self.params, ke, g,
                                     box_hi=(None, self.free_surface(), None))
            return
        if tm >= self.next_report:
            self.next_report += t.reportDt
            # local gravity I (yadescripts.inertial): v_rms/d_p against the mid-depth pressure of the bed;
            # warned about in the point-force stage only (settling from the dilute start is deposition)
            i_num = self.inertial.update(self.phase, inertial.gravity_inertial(g.grains, self.free_surface(),
                                                                                t.phiEst, 2), tm,
                                         loaded=self.phase == "force",
                                         what="the bed is still moving under the point force")
            progress_lines.report(self.scene, self.phase, tm, O.iter, ke, stress=g.walls[2].normal_load() / t.W2,
                                  overlap=g.guard.largest_overlap, inertial_i=i_num)
        settled = tm - self.t0 >= t.tSettleMin
        info = self.static.info(ke, settled)
        static = settled and self.static.ke(info) < t.keStop
        if self.phase != "settle":
            for kind, thr, suffix in self.static.due(info):
                path = self.out.state(suffix)
                self.export(path, ke, dict(info, snapshot=dict(criterion=kind, threshold=thr)), dfn=self.before,
                            meta=self.force_meta(), status="snapshot")
                self.static.snap[(kind, thr)] = path
                print(f"[{self.scene}] snapshot at KE({kind}) < {thr:g}: t = {tm:.5g}, KE/grain = {ke:.3g}: {path}")
                sys.stdout.flush()
        if self.phase == "done":  # final state written: hold on (keContinue) only for snapshots not reached
            if self.static.all_taken() or tm > self.result["t"] + self.ke_continue:
                O.pause()
            return
        if static and self.phase == "settle":
            self.top = self.free_surface()
            self.export(self.out.state("-before"), ke, dict(stage="before"), status="snapshot")
            self.before = normal_forces()
            self.target = self.pick_target()
            point_force(self.target, (0.0, -t.pointForce, 0.0))
            self.phase, self.t0 = "force", tm
            print(f"[{self.scene}] bed static at t = {tm:.4g} (free surface {self.top:.3f}); force "
                  f"{t.pointForce:g} m_p g on grain {self.target} at "
                  f"{tuple(round(x, 3) for x in O.bodies[self.target].state.pos)}")
            sys.stdout.flush()
        elif static and self.phase == "force":
            st = self.export(self.state, ke, dict(info, stage="after"), dfn=self.before, meta=self.force_meta())
            self.phase, self.dfn = "done", st.dfn
            self.result.update(t=tm)
            if self.ke_continue <= 0 or self.static.all_taken():
                O.pause()
        elif tm > t.tMax:
            guard_.fail(f"not static: KE/grain = {ke:.3g} > keStop = {t.keStop:g} in stage {self.phase!r} "
                        f"at t = {tm:.4g} > tMax = {t.tMax:g}")

    def force_meta(self):
        """Metadata of the states under the point force."""
        return dict(point_force_id=self.target, point_force=[0.0, -self.t.pointForce, 0.0])

    def done(self, wall):
        """The summary lines: contacts, Delta F_n, the state."""
        from yade import O
        d = self.dfn
        print(f"[{self.scene}] done: t = {O.time:.4g}, steps = {O.iter}, contacts = {len(d)}, "
              f"Delta F_n > 0 on {int(np.sum(d > 1e-9))}, max Delta F_n = {d.max():.4g}, sum over bottom wall "
              f"should rise by {self.t.pointForce:g}")
        print(f"[{self.scene}] state: {self.state}")
