"""The contact model of SPEC section 1 and its YADE realisation.

Model (Silbert et al., Phys. Rev. E 64, 051302 (2001); LAMMPS
``gran/hooke/history``): linear spring-dashpot normal force
``F_n = k_n delta - gamma_n m_eff v_n``, tangential spring with history and
dashpot ``F_t = -k_t u_t - gamma_t m_eff v_t`` capped at ``mu F_n``.
Units: d_p = m_p = g = 1; a grain of diameter d has mass d^3 (density 6/pi).

Published defaults (:data:`PUBLISHED`): k_n = 1.336e5, k_t = 2/7 k_n,
gamma_n = 87.82, gamma_t = gamma_n/2, mu = 0.5, dt = t_coll/50 with
``t_coll = pi (2 k_n/m_p - gamma_n^2/4)^(-1/2)`` (a pair of mean grains,
m_eff = 1/2).

Restitution. The damped oscillator ``m_eff x'' = -k_n x - gamma_n m_eff x'``
has ``omega^2 = k_n/m_eff - gamma_n^2/4``, contact duration
``t_coll = pi/omega`` and restitution ``e_n = exp(-gamma_n t_coll/2)``
(:func:`t_coll`, :func:`restitution`). The published parameters give
e_n = 0.765 for a pair of mean grains (m_eff = 1/2) and 0.684 for a grain on a
wall (m_eff = 1), not the 0.7 quoted by the publication; they are kept as
published. ``en > 0`` in a scene's parameters derives gamma_n from a requested
restitution instead (:func:`gamma_n_for_restitution`, for m_eff = 1/2).

YADE realisation (checked on YADE 2023.02a, see docs/contact-model.md):
``ViscElMat`` + ``Ip2_ViscElMat_ViscElMat_ViscElPhys`` +
``Law2_ScGeom_ViscElPhys_Basic`` with explicit kn, ks, cn, cs. Ip2 combines
the two materials in series (``1/(1/a + 1/b)``, a zero value skipped), so

* every material has ``kn = 2 k_n``, ``ks = 2 k_t`` (series of two equal
  springs gives k_n, k_t);
* every grain has ITS OWN material with ``cn = gamma_n m_i``,
  ``cs = gamma_t m_i``: the series combination is
  ``gamma_n m_i m_j/(m_i + m_j) = gamma_n m_eff`` exactly;
* wall particles share one material with ``cn = cs = 0`` (skipped in the
  series): grain-wall damping ``gamma_n m_i`` = infinite wall mass.

Known differences of Law2_ScGeom_ViscElPhys_Basic from LAMMPS, documented in
docs/contact-model.md: the normal force is clipped at zero (no attraction at
the end of a collision); the Coulomb cap is tested on the elastic (spring)
part only: when sliding the spring is rescaled to ``mu F_n`` and the
tangential dashpot is dropped; when sticking the dashpot is added on top.

Masks: grains have groupMask :data:`GRAIN_MASK` = 1, wall particles
:data:`WALL_MASK` = 3 and the collider has ``avoidSelfInteractionMask`` =
:data:`AVOID_MASK` = 2, so grain-grain and grain-wall pairs interact and
wall-wall pairs never do.

Only :mod:`yadescripts` imports yade; the pure functions here do not need it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, asdict, replace

#: groupMask of grains.
GRAIN_MASK = 1
#: groupMask of wall particles.
WALL_MASK = 3
#: collider avoidSelfInteractionMask: bodies with equal masks sharing this bit never interact.
AVOID_MASK = 2
#: grain density so that a grain of diameter d has mass d^3.
DENSITY = 6.0 / math.pi
#: blockedDOFs of grains in 2D monolayers (centres in the plane z = const, rotation about z only).
BLOCK_2D = "zXY"

#: Scene-table parameters of the contact model with the published values
#: (names as used in every scene's ``readParamsFromTable``).
MODEL_DEFAULTS = dict(
    kn=1.336e5,        # normal stiffness k_n [m_p g/d_p]
    ktRatio=2.0 / 7.0,  # k_t / k_n
    gammaN=87.82,      # normal damping gamma_n [(g/d_p)^(1/2)]
    gammaTRatio=0.5,   # gamma_t / gamma_n
    mu=0.5,            # friction coefficient (grain-grain and grain-wall)
    en=0.0,            # > 0: derive gamma_n from this restitution (pair of mean grains)
    dtDiv=50.0,        # dt = t_coll / dtDiv
    dMin=0.8,          # smallest grain diameter [d_p]
    dMax=1.2,          # largest grain diameter [d_p]
)

#: The contact-model shortcuts of every scene's small default (each scene's
#: ``.table`` restores the published values): a softer k_n, gamma_n scaled by
#: sqrt(k_n / 1.336e5) so that the restitution stays the published one (e_n
#: depends on gamma_n sqrt(m_eff / k_n) only), and dt = t_coll/25.
FAST_DEFAULTS = dict(
    kn=2e4,
    gammaN=MODEL_DEFAULTS["gammaN"] * math.sqrt(2e4 / MODEL_DEFAULTS["kn"]),
    dtDiv=25.0,
)


def t_coll(kn: float, gamma_n: float, m_eff: float = 0.5) -> float:
    """Contact duration ``pi (k_n/m_eff - gamma_n^2/4)^(-1/2)`` of a linear spring-dashpot.

    SPEC section 1 (m_eff = 1/2 for a pair of grains of mass m_p = 1).
    Raises ValueError when the contact is overdamped (no rebound).
    """
    w2 = kn / m_eff - gamma_n ** 2 / 4.0
    if not (kn > 0 and m_eff > 0):
        raise ValueError(f"t_coll: need kn > 0 and m_eff > 0 (got kn={kn}, m_eff={m_eff})")
    if w2 <= 0:
        raise ValueError(
            f"t_coll: the contact is overdamped (gamma_n = {gamma_n} >= 2 sqrt(k_n/m_eff) = "
            f"{2 * math.sqrt(kn / m_eff):.4g}); there is no collision time"
        )
    return math.pi / math.sqrt(w2)


def restitution(kn: float, gamma_n: float, m_eff: float = 0.5) -> float:
    """Normal restitution ``exp(-gamma_n t_coll / 2)`` of the unclipped linear spring-dashpot."""
    return math.exp(-gamma_n * t_coll(kn, gamma_n, m_eff) / 2.0)


def gamma_n_for_restitution(en: float, kn: float, m_eff: float = 0.5) -> float:
    """gamma_n giving restitution ``en`` for effective mass ``m_eff``.

    Inverts :func:`restitution`: with ``a = -ln e_n``,
    ``gamma_n = 2 a sqrt(k_n / (m_eff (pi^2 + a^2)))``.
    """
    if not 0.0 < en <= 1.0:
        raise ValueError(f"en: restitution must be in (0, 1], got {en}")
    a = -math.log(en)
    return 2.0 * a * math.sqrt(kn / (m_eff * (math.pi ** 2 + a ** 2)))


@dataclass(frozen=True)
class ContactParams:
    """Parameters of the SPEC contact law (units d_p = m_p = g = 1).

    Attributes
    ----------
    kn, kt : float
        Normal and tangential spring stiffness.
    gamma_n, gamma_t : float
        Normal and tangential damping rates (force = gamma m_eff v).
    mu : float
        Coulomb friction coefficient.
    """

    kn: float = MODEL_DEFAULTS["kn"]
    kt: float = MODEL_DEFAULTS["kn"] * 2.0 / 7.0
    gamma_n: float = MODEL_DEFAULTS["gammaN"]
    gamma_t: float = MODEL_DEFAULTS["gammaN"] / 2.0
    mu: float = MODEL_DEFAULTS["mu"]

    @classmethod
    def from_table(cls, p) -> "ContactParams":
        """Build from a scene's parameter object (``yade.params.table`` or a dict).

        Uses kn, ktRatio, gammaN, gammaTRatio, mu and en (``en > 0`` replaces
        gammaN by :func:`gamma_n_for_restitution` for a pair of mean grains).
        """
        g = (lambda k: p[k]) if isinstance(p, dict) else (lambda k: getattr(p, k))
        kn = float(g("kn"))
        gamma_n = float(g("gammaN"))
        en = float(g("en"))
        if en > 0:
            gamma_n = gamma_n_for_restitution(en, kn, 0.5)
        return cls(kn=kn, kt=float(g("ktRatio")) * kn, gamma_n=gamma_n,
                   gamma_t=float(g("gammaTRatio")) * gamma_n, mu=float(g("mu")))

    def with_restitution(self, en: float, m_eff: float = 0.5) -> "ContactParams":
        """Copy with gamma_n (and gamma_t in the same ratio) set to give restitution ``en``."""
        g = gamma_n_for_restitution(en, self.kn, m_eff)
        ratio = self.gamma_t / self.gamma_n if self.gamma_n else 0.5
        return replace(self, gamma_n=g, gamma_t=ratio * g)

    def t_coll(self, m_eff: float = 0.5) -> float:
        """Contact duration for effective mass ``m_eff`` (default: pair of mean grains)."""
        return t_coll(self.kn, self.gamma_n, m_eff)

    def restitution(self, m_eff: float = 0.5) -> float:
        """Restitution for effective mass ``m_eff`` (1/2: mean pair, 1: grain on wall)."""
        return restitution(self.kn, self.gamma_n, m_eff)

    def dt(self, dt_div: float = 50.0) -> float:
        """Time step ``t_coll(m_eff = 1/2) / dt_div`` (published: dt_div = 50)."""
        return self.t_coll(0.5) / dt_div

    def as_dict(self) -> dict:
        """Plain dict (for state metadata)."""
        return asdict(self)


#: The published parameter set of SPEC section 1.
PUBLISHED = ContactParams()


# --------------------------------------------------------------------- YADE
def grain_material(cp: ContactParams, mass: float) -> int:
    """Append the own material of one grain of mass ``mass``; return its id.

    ``kn = 2 k_n, ks = 2 k_t, cn = gamma_n m, cs = gamma_t m``; Ip2's series
    combination then gives exactly k_n, k_t, gamma_n m_eff, gamma_t m_eff.
    """
    from yade import O, ViscElMat
    return O.materials.append(ViscElMat(
        kn=2.0 * cp.kn, ks=2.0 * cp.kt, cn=cp.gamma_n * mass, cs=cp.gamma_t * mass,
        density=DENSITY, frictionAngle=math.atan(cp.mu)))


def wall_material(cp: ContactParams) -> int:
    """Append the (shared) wall-particle material, ``cn = cs = 0``; return its id."""
    from yade import O, ViscElMat
    return O.materials.append(ViscElMat(
        kn=2.0 * cp.kn, ks=2.0 * cp.kt, cn=0.0, cs=0.0, density=DENSITY,
        frictionAngle=math.atan(cp.mu)))


def add_grain(cp: ContactParams, center, diameter: float, dim: int = 2) -> int:
    """Append one grain (sphere, own material, grain mask; 2D: blockedDOFs 'zXY'); return its id."""
    from yade import O, utils
    mass = float(diameter) ** 3
    mid = grain_material(cp, mass)
    b = utils.sphere(tuple(float(c) for c in center), 0.5 * float(diameter), material=mid)
    b.groupMask = GRAIN_MASK
    if dim == 2:
        b.state.blockedDOFs = BLOCK_2D
    return O.bodies.append(b)


def engines(runners=(), gravity=None, verlet=None):
    """The canonical engine list, in order.

    ``ForceResetter``, ``InsertionSortCollider`` (wall self-interaction
    masked), ``InteractionLoop`` (ScGeom, ViscElPhys, ViscElPhys law),
    ``NewtonIntegrator`` (damping = 0, gravity only if given), then
    ``runners`` (the scene's stage PyRunner, :meth:`yadescripts.scene.Stage.start`).
    """
    from yade import (ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb, InteractionLoop,
                      Ig2_Sphere_Sphere_ScGeom, Ip2_ViscElMat_ViscElMat_ViscElPhys,
                      Law2_ScGeom_ViscElPhys_Basic, NewtonIntegrator)
    coll = InsertionSortCollider([Bo1_Sphere_Aabb()])
    coll.avoidSelfInteractionMask = AVOID_MASK
    if verlet is not None:
        coll.verletDist = verlet
    g = (0.0, 0.0, 0.0) if gravity is None else tuple(float(x) for x in gravity)
    return [
        ForceResetter(),
        coll,
        InteractionLoop([Ig2_Sphere_Sphere_ScGeom()], [Ip2_ViscElMat_ViscElMat_ViscElPhys()],
                        [Law2_ScGeom_ViscElPhys_Basic()]),
        NewtonIntegrator(damping=0.0, gravity=g),
    ] + list(runners)
