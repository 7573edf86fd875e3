"""Packing statistics of a state: solid fraction and mean coordination without rattlers.

``PackingStats(min_contacts=2).compute(state)`` gives the area (2D) or volume
(3D) fraction of the grains in the domain, and the mean coordination number
of the load-bearing grains, rattlers removed.

Definitions (documented in docs/method.md, "Packing statistics"):

* **Domain.** Along a periodic axis, the period. Along a walled side, the
  inner face of the wall (for the low wall: the largest ``pos + radius`` of its
  particles along the axis; for the high wall: the smallest ``pos - radius``).
  Along a wall-less, non-periodic side, the box bound (a silo's free surface
  is the highest grain centre, so the fraction there is a slight
  underestimate of the bulk value). In 2D the fraction is an area fraction of
  disks of the grains' radii; in 3D a volume fraction of spheres.
* **Rattlers.** Force-bearing contacts are those with ``fn > 0`` (wall-wall
  contacts never count). A grain with fewer than ``min_contacts``
  force-bearing contacts is a rattler; removing it can make its neighbours
  rattlers, so the removal is repeated until no grain changes (O(M) per
  pass). The default ``min_contacts = 2`` is the smallest number of contacts
  a frictional grain can be in equilibrium with; frictionless packings use
  ``dim + 1``.
* **Coordination.** Z = (number of contact ends on non-rattler grains, from
  contacts with other non-rattlers or with wall particles) / (number of
  non-rattler grains). ``Z_all`` is the same over every grain and every
  force-bearing contact, rattlers included.

Complexity O(N + M x passes); the number of passes is small (< 10 in practice).
"""

from __future__ import annotations

import numpy as np

from ._compute import Compute, Result, is_integer
from ..errors import GranpercError, UndefinedError
from ..state import coerce_state


class PackingStats(Compute):
    """Solid fraction and mean coordination number (rattlers excluded) of one state.

    Parameters
    ----------
    min_contacts : int
        A grain with fewer force-bearing contacts than this is a rattler
        (default 2, frictional grains; ``dim + 1`` is the frictionless
        convention, :func:`granperc.generators.synthetic.coordination`).

    Results (properties, after :meth:`compute`) are listed below.
    """

    fraction = Result("float: area (2D) or volume (3D) fraction of the grains in the domain.")
    domain = Result("(dim, 2) float: low and high bounds of the domain along each axis.")
    z = Result("float: mean coordination number of the non-rattler grains (NaN if all rattle).")
    z_all = Result("float: mean number of force-bearing contacts per grain, rattlers included.")
    rattler = Result("(N,) bool: True for grains removed as rattlers.")
    n_grains = Result("int: number of grains (particles that are not wall particles).")

    def __init__(self, min_contacts: int = 2):
        if not is_integer(min_contacts) or min_contacts < 1:
            raise GranpercError(f"min_contacts: must be an integer >= 1, got {min_contacts!r}")
        self.min_contacts = int(min_contacts)

    def compute(self, state) -> "PackingStats":
        """Compute the statistics of ``state`` (State or path); return self."""
        self._clear_results()
        st = coerce_state(state)
        grain = st.wall < 0
        if not grain.any():
            raise UndefinedError("packing statistics: the state has no grains")
        fraction, domain = _solid_fraction(st, grain)
        ci = st.contact_index() if st.n_contacts else np.zeros((0, 2), dtype=np.int64)
        keep = st.fn > 0 if st.n_contacts else np.zeros(0, dtype=bool)
        keep &= ~(~grain[ci[:, 0]] & ~grain[ci[:, 1]])  # wall-wall pairs are not contacts
        z, z_all, rattler = coordination_of(ci[keep, 0], ci[keep, 1], grain, self.min_contacts)
        self.fraction, self.domain = fraction, domain
        self.z, self.z_all, self.rattler = z, z_all, rattler
        self.n_grains = int(grain.sum())
        return self

    @property
    def rattler_fraction(self) -> float:
        """float: fraction of the grains that are rattlers."""
        return float(self._get("rattler", as_="rattler_fraction").sum() / self.n_grains)

    def as_dict(self) -> dict:
        """The scalar results, for tables."""
        return dict(fraction=self.fraction, z=self.z, z_all=self.z_all,
                    rattler_fraction=self.rattler_fraction, n_grains=self.n_grains)


def coordination_of(a, b, grain, min_contacts: int = 2):
    """(z, z_all, rattler): mean coordination without and with rattlers, and the rattlers.

    ``a``, ``b`` (M,) int: particle indices of the force-bearing contacts
    (wall-wall pairs left out); ``grain`` (n,) bool: which particles are
    grains. ``z_all``: contact ends on grains / number of grains (every
    contact counts). Rattlers are found by :func:`load_bearing` with
    ``min_contacts``; ``z``: contact ends on non-rattler grains from contacts
    with other non-rattlers or wall particles / number of non-rattler grains
    (NaN if every grain rattles); ``rattler`` (n,) bool. The one definition
    behind :class:`PackingStats` and :func:`granperc.generators.synthetic.coordination`.
    O(M) per removal pass.
    """
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    grain = np.asarray(grain, dtype=bool)
    n = len(grain)
    ends = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
    z_all = float(ends[grain].sum() / grain.sum())
    active, deg = load_bearing(a, b, grain, min_contacts)
    n_active = int(active.sum())
    z = float(deg[active].sum() / n_active) if n_active else float("nan")
    return z, z_all, grain & ~active


def load_bearing(a, b, grain, min_contacts: int = 2):
    """(n,) bool: the load-bearing grains, by iterative removal of rattlers; and (n,) int: their degrees.

    ``a``, ``b`` (M,) int: the particle indices of the contacts (force-bearing
    ones only); ``grain`` (n,) bool: which particles are grains (the others,
    wall particles, are never removed and always count as partners). A grain
    with fewer than ``min_contacts`` contacts with particles still in the set
    is a rattler and is removed, until none changes. O(M) per pass, a few
    passes. Used by :class:`PackingStats` on saved states and by the YADE
    scenes' load-bearing KE criterion (``yadescripts.stop.bearing_ids``), so
    both use one definition.
    """
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    grain = np.asarray(grain, dtype=bool)
    n = len(grain)
    active = grain.copy()
    while True:
        live = (active[a] | ~grain[a]) & (active[b] | ~grain[b])  # both ends alive (walls always alive)
        deg = np.bincount(a[live], minlength=n) + np.bincount(b[live], minlength=n)
        new = active & (deg >= min_contacts)
        if np.array_equal(new, active):
            return active, deg
        active = new


def _solid_fraction(st, grain):
    dom = domain_bounds(st)
    size = dom[:, 1] - dom[:, 0]
    r = st.radius[grain]
    solid = np.sum(np.pi * r ** 2) if st.dim == 2 else np.sum(4.0 / 3.0 * np.pi * r ** 3)
    return float(solid / np.prod(size)), dom


def domain_bounds(st) -> np.ndarray:
    """(dim, 2) float: low and high bounds of the domain of a state along each axis (module docstring:
    the period, the walls' inner faces, or the box bound); raises UndefinedError if it is empty."""
    dim = st.dim
    dom = np.empty((dim, 2))
    for ax in range(dim):
        for k, side in enumerate((-1, 1)):
            w = st.wall_of_side(ax, side)
            if st.periodic[ax] or w is None:
                dom[ax, k] = st.box_lo[ax] if side < 0 else st.box_hi[ax]
            else:
                sel = st.wall == w
                face = st.pos[sel, ax] - side * st.radius[sel]  # inner faces
                dom[ax, k] = face.max() if side < 0 else face.min()
    size = dom[:, 1] - dom[:, 0]
    if np.any(size <= 0):
        raise UndefinedError(f"packing statistics: empty domain between the walls (sizes {size.tolist()})")
    return dom
