"""Inertial number of a loading stage, and the one "not quasistatic" warning per stage.

The inertial number (GDR MiDi, Eur. Phys. J. E 14, 341 (2004); da Cruz et al.,
Phys. Rev. E 72, 021309 (2005)) compares the time a grain takes to rearrange
under the confining pressure P, d_p sqrt(rho_p / P), with the time of the
imposed deformation, 1/gammadot::

    I = gammadot d_p sqrt(rho_p / P),     Sa = I^2 (Savage number, SPEC section 2)

with rho_p the grain density in these units (a grain of diameter d_p has mass
m_p = 1): 4/pi per unit depth in 2D (mass per disc area), 6/pi in 3D. The
flow is quasistatic for I << 1; the scenes warn above :data:`I_QUASISTATIC`
= 1e-3 (da Cruz et al.: the effective friction departs from its quasistatic
value by about 1 % near I = 1e-3).

What gammadot and P are, per scene family (the functions below):

* sheared scenes (shear2d, shear3d, column3d): gammadot = 2 Vw / gap
  (column3d: Vw / width), P = the normal stress (shear2d: the target
  sigma_yy; shear3d: the measured sigma_yy; column3d: the stationary wall's
  normal stress) - :func:`shear_rate_plane`;
* compression scenes (iso2d, uniaxial2d): gammadot = |d ln(gap)/dt|, the
  wall-gap strain rate (iso2d: gap = sqrt(box area), the mean of the two
  axes' strain rates), measured between stage calls and smoothed over a
  report interval (:class:`StrainRate`), P = the median wall stress over the
  same interval. Before the packing carries load (smoothed P below
  :data:`LOAD_FRACTION` = 10 % of the target) I is reported but never warned
  about;
* gravity scenes (silo2d, silo3d, pointforce2d, column3d's fill): a local
  definition, gammadot = v_rms / d_p (the root-mean-square grain velocity
  over one diameter: the rate at which a grain passes its neighbours), and
  P = phi rho_p g h / 2, the hydrostatic pressure at mid-depth of a bed of
  height h and solid fraction phi (:func:`gravity_pressure`; h = the bed's
  free surface above the floor). Raining deposition (pour) and the settling
  after it are dynamic by design (as in the published protocol): their I is
  reported, and the warning applies to the stages that load a static bed
  (pointforce2d's point-force stage; column3d's shear stage uses its Sa).

Cost: O(1) per call, except :func:`rms_velocity` (O(N) grains).
"""

from __future__ import annotations

import math
import sys
from collections import deque

#: above this inertial number a stage is "not quasistatic" (one warning per stage).
I_QUASISTATIC = 1e-3
#: compression scenes: below this fraction of the target stress the packing carries no load (no warning).
LOAD_FRACTION = 0.1


def density(dim: int) -> float:
    """Grain density rho_p with m_p = d_p = 1: 4/pi per unit depth in 2D, 6/pi in 3D."""
    if dim not in (2, 3):
        raise ValueError(f"density: dim must be 2 or 3, got {dim!r}")
    return 4.0 / math.pi if dim == 2 else 6.0 / math.pi


def inertial_number(gammadot: float, pressure: float, dim: int = 2, d: float = 1.0) -> float:
    """I = |gammadot| d sqrt(rho_p / P); inf when P <= 0 (no confinement), nan for a nan input."""
    if math.isnan(gammadot) or math.isnan(pressure):
        return float("nan")
    if pressure <= 0:
        return float("inf")
    return abs(gammadot) * d * math.sqrt(density(dim) / pressure)


def savage(gammadot: float, sigma: float, dim: int = 2) -> float:
    """Savage number Sa = rho_p d_p^2 gammadot^2 / sigma = I^2 (SPEC section 2); inf for sigma <= 0."""
    i = inertial_number(gammadot, sigma, dim)
    return i * i


def shear_rate_plane(vw: float, gap: float) -> float:
    """Plane shear between walls moving at +Vw and -Vw a gap apart: gammadot = 2 Vw / gap."""
    return 2.0 * vw / gap


def gravity_pressure(height: float, phi: float, dim: int, g: float = 1.0) -> float:
    """Hydrostatic pressure at mid-depth of a bed: phi rho_p g height / 2 (no Janssen screening)."""
    return phi * density(dim) * g * max(height, 0.0) / 2.0


def rms_velocity(ids) -> float:
    """Root-mean-square translational velocity of the grains ``ids`` (YADE bodies); O(N)."""
    from yade import O
    if not ids:
        return 0.0
    s = 0.0
    for i in ids:
        s += O.bodies[i].state.vel.squaredNorm()
    return math.sqrt(s / len(ids))


def gravity_inertial(ids, height: float, phi: float, dim: int, g: float = 1.0) -> float:
    """Local inertial number of a gravity bed: gammadot = v_rms/d_p, P = :func:`gravity_pressure`."""
    return inertial_number(rms_velocity(ids), gravity_pressure(height, phi, dim, g), dim)


class StrainRate:
    """Wall-gap strain rate and wall stress of a compression, both smoothed over ``window``.

    :meth:`add` records (t, gap, P) at every stage call. The strain rate is
    |ln gap(now) - ln gap(then)| / (now - then), "then" being the oldest call
    within ``window`` of now (0 until two calls exist); the pressure is the
    MEDIAN P over the same calls (single impacts of a wall on a dilute pack
    make the instantaneous wall stress flicker; the median ignores them).
    O(K log K) per call for the K calls of a window.
    """

    def __init__(self, window: float):
        self.window = float(window)
        self.hist = deque()

    def add(self, t: float, gap: float, p: float = 0.0) -> float:
        """Record the gap and wall stress at time t; return the smoothed strain rate."""
        self.hist.append((float(t), math.log(gap) if gap > 0 else float("nan"), float(p)))
        while len(self.hist) > 2 and self.hist[1][0] <= t - self.window:
            self.hist.popleft()
        (t0, l0, _), (t1, l1, _) = self.hist[0], self.hist[-1]
        return abs(l1 - l0) / (t1 - t0) if t1 > t0 else 0.0

    @property
    def pressure(self) -> float:
        """Median wall stress over the calls of the current window."""
        if not self.hist:
            return 0.0
        v = sorted(h[2] for h in self.hist)
        k = len(v) // 2
        return v[k] if len(v) % 2 else 0.5 * (v[k - 1] + v[k])

    def inertial(self, dim: int = 2) -> float:
        """I of the smoothed strain rate and pressure (call after :meth:`add`)."""
        (t0, l0, _), (t1, l1, _) = self.hist[0], self.hist[-1]
        rate = abs(l1 - l0) / (t1 - t0) if t1 > t0 else 0.0
        return inertial_number(rate, self.pressure, dim)


class Monitor:
    """The inertial number of a scene's stages: largest value per stage and ONE warning per stage.

    Parameters
    ----------
    scene : str
        Scene name (messages).
    limit : float
        Warning threshold (default :data:`I_QUASISTATIC`).
    """

    def __init__(self, scene: str, limit: float = I_QUASISTATIC):
        self.scene, self.limit = scene, float(limit)
        self.largest = {}    # stage -> largest I seen while loaded
        self.warned = set()

    def update(self, stage: str, value: float, t: float, loaded: bool = True, what: str = "") -> float:
        """Record I of ``stage`` at time ``t``; warn once per stage if loaded and I > limit; return I."""
        if loaded and math.isfinite(value):
            self.largest[stage] = max(self.largest.get(stage, 0.0), value)
            if value > self.limit and stage not in self.warned:
                self.warned.add(stage)
                sys.stdout.flush()
                sys.stderr.write(
                    f"granperc: warning: [{self.scene}] stage {stage!r}: inertial number I = {value:.3g} > "
                    f"{self.limit:g} at t = {t:.4g}: not quasistatic ({what or 'loading too fast'}); "
                    f"results may depend on the loading rate (docs/stability.md)\n")
                sys.stderr.flush()
        return value
