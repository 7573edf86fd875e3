"""The plane-shear stage of shear2d and shear3d: two walls moving at +-Vw along x, states in steady state.

One class, :class:`PlaneShear`, called by the scene's ONE PyRunner (SPEC
section 2), with one of two normal loadings (``mode``):

* ``"stress"`` (shear2d, constant normal stress): from t = 0 the walls of a
  periodic channel (:class:`yadescripts.channel.Channel`) move at -Vw
  (bottom) and +Vw (top) along x (imposed velocity) while both are
  force-driven along y, sigma_yy ramped from 0 to ``sigma`` over ``tRamp``
  and held. The strain gamma = int 2 Vw / gap dt is accumulated between
  calls; ``nStates`` states at equal strain steps in (strainSteady,
  strainEnd]. The Savage number uses the target sigma;
* ``"volume"`` (shear3d, constant volume): phase ``compress``, the walls
  approach at ``compRate h / 2`` each, the last move landing on the gap of
  volume fraction ``phi`` (``land``); then ``shear``, gap fixed, top wall at
  +Vw and bottom wall at -Vw; strain = relative wall displacement / gap;
  a state every ``strainEvery`` from ``strainSteady`` to ``strainEnd``
  (:class:`yadescripts.stop.StrainSchedule`). The Savage number uses the
  measured sigma_yy.

Both report gammadot = 2 Vw / gap (:func:`yadescripts.inertial.shear_rate_plane`),
the Savage number Sa = rho_p d_p^2 gammadot^2 / sigma_yy, I = Sa^(1/2), and
the effective friction in every progress line and state; one "not
quasistatic" warning per stage (:class:`yadescripts.inertial.Monitor`).
Cost per call: O(N + M) (KE, guard) plus O(wall spheres) (stresses).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from . import guard as guard_
from . import inertial, packers, progress_lines, stop, walls
from .controllers import StressControl, ramp
from .snapshot import checkpoint, export_state
from .geometry import Geometry
from .scene import Stage


def build_cell(scene, cp, t, rng, Lx, Lz):
    """shear3d's cell: periodic along x (period ``Lx``) and z (``Lz``, whole lattice rows), grains at a
    dilute start (volume fraction ``t.phi0``, spacing ``t.spacing``) between two lattice walls normal to y.

    The number of grains is N = phi Lx Ly Lz / <v>; the target gap ``h_target`` gives exactly
    ``t.phi`` with the grains drawn (diameters first, then centres from ``rng``). The cell is taller
    than the walls by a margin, so no grain meets a wall's periodic image. Returns a
    :class:`yadescripts.geometry.Geometry` with walls [y-, y+], grains, guard, n, area (Lx Lz), vol
    (grain volume), h_target, h_start (initial gap) and cell_y. Exits 2 on an impossible pack.
    """
    from yade import O
    from granperc.errors import GranpercError
    n = packers.n_for_fraction((Lx, t.Ly, Lz), t.phi, 3, t.dMin, t.dMax)
    diam = packers.diameters(n, rng, t.dMin, t.dMax)
    vol = float(np.sum(math.pi / 6.0 * diam ** 3))
    h_target = vol / (t.phi * Lx * Lz)                     # gap giving exactly phi with these grains
    h0 = vol / (t.phi0 * Lx * Lz)
    y_bot = 1.5                                            # bottom wall centre plane (face at 2)
    y_top = y_bot + h0 + 1.0                               # top wall centre plane (face at y_top - 0.5)
    cell_y = y_top + 0.5 + 3.0                             # margin: no grain meets a wall's periodic image
    O.periodic = True
    O.cell.setBox(Lx, cell_y, Lz)
    rmax = 0.5 * t.dMax
    try:
        pos = packers.dilute_positions(n, (0.0, y_bot + 0.5 + rmax, 0.0), (Lx, y_top - 0.5 - rmax, Lz), rng,
                                       t.spacing, 3, periodic=(True, False, True))
    except GranpercError as exc:
        guard_.die(f"{scene}: impossible geometry: {exc}")
    grains = packers.add_grains(cp, pos, diam, 3)
    mat = walls.wall_material(cp)
    bot = walls.lattice_wall(cp, "y-", 1, -1, y_bot, 0, (0.0, Lx), 2, (0.0, Lz), periodic1=True, periodic2=True,
                             material=mat)
    top = walls.lattice_wall(cp, "y+", 1, +1, y_top, 0, (0.0, Lx), 2, (0.0, Lz), periodic1=True, periodic2=True,
                             material=mat)
    grd = guard_.Guard(grains, (-math.inf, 0.0, -math.inf), (math.inf, cell_y, math.inf), max_overlap=t.maxOverlap)
    return Geometry(3, perc_axes=(1,), periodic=(True, False, True), walls=(bot, top), grains=grains, n=n,
                    guard=grd, area=Lx * Lz, vol=vol, h_target=h_target, h_start=h0, cell_y=cell_y)


class PlaneShear(Stage):
    """Plane shear between two walls (see the module docstring).

    Parameters (beyond :class:`yadescripts.scene.Stage`'s)
    ----------
    geom : Geometry with ``walls`` = [bottom (y-), top (y+)], ``grains``, ``guard``, ``n``
        shear2d: the channel (``Lx``); shear3d: the cell with ``area``
        (Lx Lz), ``vol`` (grain volume) and ``h_target`` (gap at phi).
    mode : str
        "stress" (shear2d) or "volume" (shear3d).
    """

    def __init__(self, scene, t, params, cp, out, geom, mode):
        super().__init__(scene, t, params, cp, out, geom)
        self.mode = mode
        self.bot, self.top = geom.walls
        self.inertial = inertial.Monitor(scene)  # one "not quasistatic" warning per stage (I = Sa^(1/2))
        self.next_report = 0.0
        self.strain = 0.0
        self.saved = []   # (path, strain, sigma_yy, sigma_xy, Sa) of every state written
        if mode == "stress":
            self.phase = "ramp"
            nS = int(t.nStates)
            self.targets = [t.strainEnd] if nS == 1 else list(
                t.strainSteady + (t.strainEnd - t.strainSteady) * (np.arange(1, nS + 1) / nS))
            self.last = 0.0
            self.friction = stop.SteadyState(window=5, rtol=0.1)
            self.load = inertial.StrainRate(t.reportDt)  # median wall stress over reportDt: is the pack loaded?
            self.ctl = StressControl(geom.walls, geom.walls, 2, periods=(geom.Lx, None, None),
                                     vel={"y-": (-t.Vw, 0, 0), "y+": (t.Vw, 0, 0)})
        else:
            self.phase = "compress"
            self.check_run = True   # no partial state: a maxSteps stop ends the run with no state
            self.schedule = stop.StrainSchedule(t.strainSteady, t.strainEvery, t.strainEnd)
            self.x0 = self.h0 = None
            self.samples = []     # (sigma_yy, sigma_xy) of every call in steady state

    @staticmethod
    def writes(t, mode):
        """Suffixes of the states a run of table ``t`` may write."""
        if mode == "stress":
            return ("-strain*",) + (("-partial",) if t.maxSteps else ())
        return ("-[0-9]*",)

    # ------------------------------------------------------------------ measurements
    def gap(self) -> float:
        """Distance between the walls' inner faces."""
        return self.top.face() - self.bot.face()

    def stresses_3d(self):
        """(sigma_yy, sigma_xy) of the 3D cell: mean normal stress on the two walls and the shear stress
        (sigma_xy > 0 is the grains' resistance: minus the x force on the top wall, averaged with the
        bottom wall's)."""
        area = self.geom.area
        syy = 0.5 * (self.top.normal_load() + self.bot.normal_load()) / area
        sxy = 0.5 * (self.bot.contact_force()[0] - self.top.contact_force()[0]) / area
        return syy, sxy

    def set_wall_vel(self, vx, vy):
        """Top wall (vx, -vy, 0), bottom wall (-vx, +vy, 0) (clumps with all DOFs blocked)."""
        from yade import O
        O.bodies[self.top.clump].state.vel = (vx, -vy, 0.0)
        O.bodies[self.bot.clump].state.vel = (-vx, vy, 0.0)

    # ------------------------------------------------------------------ one call
    def step(self):
        """One call of the ONE stage runner."""
        if self.mode == "stress":
            self.step_stress()
        else:
            self.step_volume()

    def step_stress(self):
        """shear2d: ramp/hold sigma_yy, accumulate strain, guard, report, sample states."""
        from yade import O
        t, g = self.t, self.geom
        tm = O.time
        self.ctl.apply(ramp(tm, t.tRamp, t.sigma), v_max=t.vMax)
        gap = g.walls[1].face() - g.walls[0].face()
        self.strain += 2.0 * t.Vw * (tm - self.last) / gap
        self.last = tm
        ke = stop.ke_per_grain(g.grains)
        if not g.guard.check(ke):
            return
        if self.limit.partial_state(self.out.state("-partial"), self.params, ke, g):
            return
        stresses = [self.ctl.stress(w) for w in g.walls]
        sig = float(np.mean(stresses))
        shear = float(np.mean([abs(w.contact_force()[0]) for w in g.walls])) / g.Lx
        gdot = inertial.shear_rate_plane(t.Vw, gap)
        sa = inertial.savage(gdot, t.sigma, 2)
        mu_eff = shear / sig if sig > 0 else float("nan")
        self.phase = "ramp" if tm < t.tRamp else "shear"
        self.load.add(tm, gap, sig)
        self.inertial.update(self.phase, math.sqrt(sa), tm,
                             loaded=self.load.pressure >= inertial.LOAD_FRACTION * t.sigma,
                             what="walls too fast for the normal stress: lower Vw")
        if tm >= self.next_report:
            self.next_report += t.reportDt
            self.friction.add(mu_eff)
            progress_lines.report(self.scene, self.phase, tm, O.iter, ke, stress=sig,
                                  overlap=g.guard.largest_overlap, strain=self.strain, sa=sa)
        k = len(self.saved)
        if k < len(self.targets) and self.strain >= self.targets[k] and tm >= t.tRamp:
            path = self.out.state(f"-strain{self.strain:.3f}")
            wv = [float(O.bodies[w.clump].state.vel[0]) for w in g.walls]
            export_state(path, self.scene, self.params, g,
                         extra_meta=dict(strain=self.strain, gap=gap, wall_vel_x=wv, wall_stress=stresses,
                                         shear_stress=shear, mu_eff=mu_eff, gammadot=gdot, savage=sa,
                                         inertial=math.sqrt(sa), ke_per_grain=ke, n_grains=g.n,
                                         steady=self.friction.steady(self.strain)))
            self.saved.append((path, self.strain, sig, shear, sa))
            print(f"[{self.scene}] state {k + 1}/{len(self.targets)} at strain {self.strain:.4f}: {path}  "
                  f"(Sa = {sa:.3g}, I = {math.sqrt(sa):.3g}, mu_eff = {mu_eff:.3f})")
            sys.stdout.flush()
            if len(self.saved) == len(self.targets):
                O.pause()
        elif tm > t.tMax:
            guard_.fail(f"not finished: strain {self.strain:.4g} < strainEnd = {t.strainEnd:g} at t = {tm:.4g} "
                        f"> tMax = {t.tMax:g}")

    def step_volume(self):
        """shear3d: compress to phi -> shear at constant volume -> states in steady state."""
        from yade import O
        t, g = self.t, self.geom
        top, bot = self.top, self.bot
        tm = O.time
        ke = stop.ke_per_grain(g.grains)
        if not g.guard.check(ke):
            return
        h = self.gap()
        syy, sxy = self.stresses_3d()
        strain = gd = None
        if self.phase == "compress":
            T = self.period * O.dt                   # time to the next call
            v = 0.5 * t.compRate * h
            if h - g.h_target <= 2 * v * T:          # last move: land exactly on the target gap
                v = 0.5 * (h - g.h_target) / T
                self.phase = "land"
            self.set_wall_vel(0.0, v)
            if tm > t.tMax:
                guard_.fail(f"compression not finished: gap {h:.4f} (target {g.h_target:.4f}) at t = {tm:.4g} "
                            f"> tMax = {t.tMax:g}")
                return
        elif self.phase == "land":
            self.set_wall_vel(t.Vw, 0.0)             # gap fixed: constant volume from here on
            for w in (top, bot):
                w.drive(vel=tuple(O.bodies[w.clump].state.vel))  # record the mode (velocity-driven)
            self.x0 = float(O.bodies[top.clump].state.pos[0] - O.bodies[bot.clump].state.pos[0])
            self.h0 = h
            self.phase = "shear"
            print(f"[{self.scene}] compressed: gap {h:.5f} (target {g.h_target:.5f}), "
                  f"phi = {g.vol / (g.area * h):.5f} at t = {tm:.4g}; shearing at Vw = +-{t.Vw:g}")
            sys.stdout.flush()
            checkpoint(self.out.path("-compressed.checkpoint.yade.gz"))
        if self.phase == "shear":
            disp = float(O.bodies[top.clump].state.pos[0] - O.bodies[bot.clump].state.pos[0]) - self.x0
            strain = disp / self.h0
            gd = inertial.shear_rate_plane(t.Vw, self.h0)
            if strain >= t.strainSteady:
                self.samples.append((syy, sxy))
        sa = inertial.savage(gd, syy, dim=3) if gd is not None else None
        i_comp = None
        if sa is not None:
            self.inertial.update("shear", math.sqrt(sa), tm, what="walls too fast: lower Vw")
        elif self.phase in ("compress", "land"):
            # compression at the gap strain rate compRate; I meaningful once the pack forms
            # (load on the walls and the gap within 5 % of its target)
            i_comp = self.inertial.update("compress", inertial.inertial_number(t.compRate, syy, 3), tm,
                                          loaded=syy > 0 and h <= 1.05 * g.h_target,
                                          what="compression too fast: lower compRate")
        if tm >= self.next_report:
            self.next_report += t.reportDt
            progress_lines.report(self.scene, self.phase, tm, O.iter, ke, stress=syy, overlap=g.guard.largest_overlap,
                                  strain=strain, sa=sa if sa is not None and math.isfinite(sa) else None,
                                  inertial_i=i_comp)
        if self.phase == "shear" and self.schedule.due(strain):
            self.strain = strain
            vt = tuple(O.bodies[top.clump].state.vel)
            vb = tuple(O.bodies[bot.clump].state.vel)
            path = self.out.state(f"-{self.schedule.k:03d}")
            export_state(path, self.scene, self.params, g,
                         extra_meta=dict(max_overlap=g.guard.largest_overlap, strain=strain, gammadot=gd,
                                         wall_velocity=t.Vw, top_wall_velocity=vt, bottom_wall_velocity=vb,
                                         sigma_yy=syy, sigma_xy=sxy, savage=sa, inertial=math.sqrt(sa),
                                         mu_eff=sxy / syy if syy > 0 else None, gap=h,
                                         phi=g.vol / (g.area * h), ke_per_grain=ke, n_grains=g.n))
            self.saved.append((path, strain, syy, sxy, sa))
            self.schedule.saved(self.saved[-1])

    # ------------------------------------------------------------------ the end
    def done(self, wall):
        """The summary lines (shear2d: strain and states; shear3d: steady-state means, check, states, cost)."""
        from yade import O
        t = self.t
        if self.mode == "stress":
            print(f"[{self.scene}] done: t = {O.time:.4g}, steps = {O.iter}, strain = {self.strain:.4f}, "
                  f"{len(self.saved)} states in {t.outdir}")
            return
        ss = np.array(self.samples) if self.samples else np.full((1, 2), np.nan)
        syy_m, sxy_m = float(np.mean(ss[:, 0])), float(np.mean(ss[:, 1]))
        gd = inertial.shear_rate_plane(t.Vw, self.h0)
        sa = inertial.savage(gd, syy_m, dim=3)
        print(f"[{self.scene}] done: t = {O.time:.4g}, steps = {O.iter}, strain = {self.saved[-1][1]:.3f}, "
              f"steady state (strain >= {t.strainSteady:g}): sigma_yy = {syy_m:.4g}, sigma_xy = {sxy_m:.4g}, "
              f"mu_eff = {sxy_m / syy_m:.3f}, gammadot = {gd:.4g}, Sa = {sa:.3e}, I = {math.sqrt(sa):.3e}")
        if len(ss) >= 4:  # steady-state check: the two halves of the steady-state samples
            h1, h2 = ss[: len(ss) // 2, 0].mean(), ss[len(ss) // 2:, 0].mean()
            drift = abs(h2 - h1) / max(abs(h1), abs(h2), 1e-300)
            print(f"[{self.scene}] steady-state check: mean sigma_yy {h1:.4g} (first half) vs {h2:.4g} "
                  f"(second half), relative change {drift:.2f}"
                  + ("  WARNING: not steady (> 0.2); raise strainSteady/strainEnd" if drift > 0.2 else ""))
        for path, strain, syy, sxy, sa in self.saved:
            print(f"[{self.scene}] state: {path}  strain = {strain:.3f}  sigma_yy = {syy:.4g}  Sa = {sa:.3e}")
        from .scene import report_cost
        report_cost(self.scene, wall)
