"""Stability guard: stop a run with a clear message naming the cause.

* :func:`check_time_step` (at set-up): refuses (exit 2) dt >
  t_coll(lightest pair)/:data:`MIN_DT_DIV` (= dtDiv < 4.9 of the mean pair
  for dMin = 0.8, :func:`refusal_dt_div`) and warns below dtDiv =
  :data:`ADVICE_DT_DIV` (accuracy). The threshold comes from the stability
  map of docs/stability.md (studies/stability_map.py): failures at
  dtDiv <= 2, stable from 2.5 (the velocity-Verlet limit 2/omega of the
  lightest pair is dtDiv = 2.2). The scenes' ``dtCheck=0`` turns the
  refusal into a warning (maps only).
* :class:`Guard` (called from the scene's stage PyRunner), in this order:
  NaN positions or velocities, kinetic energy per grain above a bound or
  growing tenfold between checks (energy growth), particles outside the box
  (lost), the largest overlap above a fraction of d_p (k_n too soft for the
  load). Cost O(N + M) per check.

A failure calls :func:`fail`, which records the message and pauses the
simulation; the scene's main thread then calls :func:`exit_status`, which
prints the message and exits non-zero. (An exception raised inside a
PyRunner only pauses YADE, so it cannot give a non-zero exit by itself.)
"""

from __future__ import annotations

import math
import sys

from .model import ContactParams, t_coll

#: dt must be <= t_coll(lightest pair) / MIN_DT_DIV (= t_coll(mean pair)/4.9 for dMin = 0.8):
#: the stability map (docs/stability.md, 2D) fails at dtDiv <= 2 and runs at dtDiv >= 2.5 (kn >= 3e3;
#: the binary-collision Verlet limit of the lightest pair is dtDiv = 2.2), 3D spot checks fail at
#: dtDiv <= 2.5 and run from 3; 3.5 keeps a factor 2 from the failures and accepts the accuracy
#: sweep's t_coll/10.
MIN_DT_DIV = 3.5
#: below dtDiv = t_coll(mean pair)/dt = ADVICE_DT_DIV a warning is printed (accuracy, not stability).
ADVICE_DT_DIV = 20.0
#: exit status of a run stopped by the guard or a scene failure.
EXIT_FAILURE = 3

_failure = []


def fail(msg: str) -> None:
    """Record a failure message and pause the simulation (safe inside a PyRunner)."""
    from yade import O
    if not _failure:
        _failure.append(str(msg))
    O.pause()


def failed() -> bool:
    """True once :func:`fail` was called."""
    return bool(_failure)


def exit_status() -> None:
    """After ``O.wait()``: if a failure was recorded print it to stderr and exit non-zero."""
    if _failure:
        sys.stdout.flush()
        sys.stderr.write(f"granperc: FAILED: {_failure[0]}\n")
        sys.stderr.flush()
        sys.exit(EXIT_FAILURE)


def die(msg: str, code: int = 2) -> None:
    """Print ``granperc: error: msg`` to stderr and exit with ``code`` (set-up errors)."""
    sys.stdout.flush()
    sys.stderr.write(f"granperc: error: {msg}\n")
    sys.stderr.flush()
    sys.exit(code)


def warn(msg: str) -> None:
    """Print ``granperc: warning: msg`` to stderr (flushed)."""
    sys.stdout.flush()
    sys.stderr.write(f"granperc: warning: {msg}\n")
    sys.stderr.flush()


def check_time_step(cp: ContactParams, dt: float, d_min: float = 0.8, refuse: bool = True,
                    dt_div: float = None) -> None:
    """Exit non-zero if ``dt`` is too large for the stiffness (lightest pair, m_eff = d_min^3/2).

    ``refuse=False`` (the scenes' ``dtCheck=0``, stability maps only) prints a
    warning instead of exiting. ``dt_div``: ``t_coll(mean pair)/dt`` when the
    caller knows it (the scenes' dtDiv), else computed from ``dt``.
    """
    m_eff = d_min ** 3 / 2.0
    try:
        tc = t_coll(cp.kn, cp.gamma_n, m_eff)
    except ValueError as exc:
        die(f"gammaN: {exc}")
    if not (dt > 0 and math.isfinite(dt)):
        die(f"dtDiv: time step must be > 0, got dt = {dt}")
    if dt_div is None:
        dt_div = cp.t_coll() / dt
    if dt > tc / MIN_DT_DIV:
        msg = (f"dtDiv: time step dt = {dt:.4g} is too large for the stiffness kn = {cp.kn:.4g}: "
               f"need dt <= t_coll(lightest pair)/{MIN_DT_DIV:g} = {tc / MIN_DT_DIV:.4g} "
               f"(dt = t_coll/{dt_div:.3g}; the published choice is t_coll/50)")
        if refuse:
            die(msg)
        warn(msg + "; NOT refused because dtCheck = 0 (stability maps only)")
    if dt_div < ADVICE_DT_DIV:
        warn(f"dtDiv: time step dt = t_coll/{dt_div:.3g} is stable but coarse: below t_coll/{ADVICE_DT_DIV:g} "
             f"the contact forces and restitution lose accuracy (the published choice is t_coll/50; "
             f"docs/stability.md)")


def refusal_dt_div(cp: ContactParams = None, d_min: float = 0.8) -> float:
    """The refusal threshold as a dtDiv of the mean pair: dtDiv below it is refused.

    ``MIN_DT_DIV t_coll(mean pair) / t_coll(lightest pair)``; with gamma_n
    scaled by sqrt(k_n) (the published restitution) it does not depend on k_n.
    """
    cp = cp or ContactParams()
    return MIN_DT_DIV * cp.t_coll(0.5) / t_coll(cp.kn, cp.gamma_n, d_min ** 3 / 2.0)


class Guard:
    """Runtime checks; call :meth:`check` from the stage PyRunner.

    Checks, in this order (the first that fails names the cause):

    1. NaN/inf position or velocity of a grain -> ``instability: ... non-finite``;
    2. energy growth (``ke`` given): KE per grain above ``max_ke``, or more
       than ``growth`` times its (non-zero) value at the previous check while
       above ``ke_floor`` -> ``instability: kinetic energy ...``. Grains set
       moving from rest (previous KE zero) or small energies are not tested:
       walls and impacts legitimately multiply small energies;
    3. a grain outside the box -> ``particle lost: ...``;
    4. the largest overlap above ``max_overlap`` d_p -> ``overlap too large: ...``.

    Parameters
    ----------
    ids : list of int
        Grain ids to watch.
    lo, hi : sequence of 3 floats
        Box a grain must stay in (give +-inf along periodic axes).
    max_overlap : float
        Largest allowed overlap as a fraction of d_p (default 0.05).
    max_ke : float
        Largest allowed KE per grain [m_p g d_p] (default 1e3).
    growth : float
        Largest allowed factor of KE growth between two checks (default 10).
    ke_floor : float
        The growth test applies only above this KE per grain [m_p g d_p]
        (default 1: a grain moving at about 1.4 sqrt(g d_p)).

    follow : list of (axis, low wall, high wall) or None
        Along these axes the box follows two moving walls (ParticleWall):
        a grain is lost when it is more than ``margin`` beyond a wall's centre
        line. Force-driven wall pairs with no gravity (plane shear,
        uniaxial compression) can drift together as a whole: a fixed box
        would call that drift a loss.
    margin : float
        Distance beyond a followed wall's centre line at which a grain counts
        as lost [d_p] (default 1.5).

    Notes
    -----
    Cost O(N + M) per check (N watched grains, M interactions); the grains and contacts are read
    from YADE once per step (:func:`yadescripts.stop.grain_pass`, :func:`yadescripts.stop.contact_pass`,
    shared with the KE criterion of the same stage call).
    """

    def __init__(self, ids, lo, hi, max_overlap=0.05, max_ke=1e3, growth=10.0, ke_floor=1.0, follow=None,
                 margin=1.5):
        self.follow, self.margin = list(follow or []), float(margin)
        self.ids = list(ids)
        self.lo, self.hi = list(lo), list(hi)
        self.max_overlap, self.max_ke = float(max_overlap), float(max_ke)
        self.growth, self.ke_floor = float(growth), float(ke_floor)
        self.largest_overlap = 0.0
        self.prev_ke = None      # KE/grain at the previous check
        self.prev_step = None

    def check(self, ke=None) -> bool:
        """Run the checks; on failure call :func:`fail` and return False."""
        from yade import O
        for axis, w_lo, w_hi in self.follow:
            self.lo[axis] = w_lo.position() - self.margin
            self.hi[axis] = w_hi.position() + self.margin
        import numpy as np
        from .stop import contact_pass, grain_pass
        gp = grain_pass(self.ids)   # the step's one read of the grains (shared with the KE criterion)
        lost = None
        if gp["pos"]:
            P = np.array(gp["pos"], dtype=float)
            bad = ~(np.isfinite(P).all(axis=1) & np.isfinite(np.array(gp["v2"], dtype=float)))
            if bad.any():   # the first grain (in order) with a non-finite position or velocity
                i = self.ids[int(np.argmax(bad))]
                fail(f"instability: grain {i} has a non-finite position or velocity (NaN/inf) at "
                     f"step {O.iter}; the time step is too large or the loading too violent")
                return False
            out = (P < np.array(self.lo, dtype=float)) | (P > np.array(self.hi, dtype=float))
            rows = out.any(axis=1)
            if rows.any():  # the first lost grain, along its first axis out of the box
                k = int(np.argmax(rows))
                a = int(np.argmax(out[k]))
                lost = (self.ids[k], a, gp["pos"][k][a])
        if ke is not None:
            prev, pstep = self.prev_ke, self.prev_step
            self.prev_ke, self.prev_step = ke, O.iter
            if not math.isfinite(ke) or ke > self.max_ke:
                fail(f"instability: kinetic energy per grain {ke:.3g} m_p g d_p exceeds {self.max_ke:g} "
                     f"at step {O.iter} (energy growing without bound; time step too large?)")
                return False
            if prev and ke > self.ke_floor and ke > self.growth * prev:
                fail(f"instability: kinetic energy growing: KE/grain rose from {prev:.3g} to {ke:.3g} "
                     f"m_p g d_p (x{ke / prev:.3g}) in {O.iter - pstep} steps, at step {O.iter}; "
                     f"the time step is too large for the stiffness (or the loading too violent)")
                return False
        if lost is not None:
            i, a, x = lost
            kes = "" if ke is None else f", KE/grain {ke:.3g} m_p g d_p"
            fail(f"particle lost: grain {i} left the box along {'xyz'[a]} "
                 f"(at {x:.4g}, box {self.lo[a]:.4g}..{self.hi[a]:.4g}) at step {O.iter}{kes}; "
                 f"a grain that passes through a wall means the time step is too large or the load too violent")
            return False
        ov = 0.0
        for pd in contact_pass(ids=False)[2]:
            if pd > ov:
                ov = pd
        self.largest_overlap = ov
        if ov > self.max_overlap:
            fail(f"overlap too large: largest overlap {ov:.3g} d_p exceeds {self.max_overlap:g} d_p at "
                 f"step {O.iter}; kn is too soft for the load or the run is unstable")
            return False
        return True
