"""Mean stress of the grains from their contact forces (Love-Weber formula).

``ContactStress().compute(state)`` gives the mean Cauchy stress tensor of the
grains of a state from its contact forces alone:

.. math::

    \\sigma_{ij} = -\\frac{1}{V} \\sum_{p \\in \\mathrm{grains}} \\sum_{c \\in p}
        (x^c - x^p)_i \\, f^{c,p}_j

(compression positive), where the inner sum runs over the contacts ``c`` of
grain ``p``, ``x^c`` is the contact point, ``x^p`` the grain centre and
``f^{c,p}`` the contact force on ``p`` (normal and tangential). For a
contact between two grains the two ends combine into the branch form
``-l_i f^a_j`` with ``l = x^b - x^a`` (minimum image) and ``f^a`` the force
on ``a``, so the contact point is needed only at a wall particle (YADE's
contact point, minimum image from the grain centre). ``V`` is the domain of
:func:`granperc.analysis.packing.domain_bounds` (the period along a periodic axis,
the walls' inner faces along a walled one). References: A. E. H. Love,
*A Treatise on the Mathematical Theory of Elasticity* (1927), sec. 3;
K. Weber, Bull. Liaison Lab. Ponts Chauss. 20, 1 (1966); J. Christoffersen,
M. M. Mehrabadi, S. Nemat-Nasser, J. Appl. Mech. 48, 339 (1981), eq. (3.7).

The formula is exact for grains in static equilibrium (no inertia, no body
force); the kinetic part (``-m v v / V``) is not included because states
carry no velocities. Gravity and unbalanced forces make the tensor depend
on the reference point chosen inside each grain (the contact-point form
above is the usual choice). Its use here is as an independent check on the
wall stress of a compression scene: the walls impose ``sigma`` and, at
equilibrium, the contact network must carry the same mean pressure
(``studies/speed_accuracy.py`` records ``p_contact / sigma``);
:func:`contact_load_ratio` is that ratio of one state (the ``p_contact`` of
the ensembles, below :data:`JAM_RATIO` for walls jammed at a corner).

Sign conventions of a state (docs/state-format.md): ``fn >= 0`` is the
magnitude of the normal force, repulsive, along ``n = l / |l|`` from the first
particle of the pair to the second; ``ft`` is the tangential force on the
first particle. Force on the first particle: ``-fn n + ft``; on the second,
its opposite.

Complexity O(M) in the contacts.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from ._compute import Compute, Result
from ..errors import UndefinedError
from .packing import domain_bounds
from ..state import coerce_state


#: A walled scene whose contact network carries less than this fraction of its imposed stress
#: (``meta['p_contact']``) is reported as jammed: its walls rest on a few grains wedged at a corner
#: rather than on the packing (iso2d warns when it writes such a state; ``granperc analyze`` lists them).
JAM_RATIO = 0.8

#: A boxed packing (walls on both axes, crossing at the corners: iso2d) whose contact network carries less
#: than this fraction of its imposed stress is not a packing at sigma: the walls, not the grains, carry
#: most of sigma. The studies count such a state as a failed configuration and leave it out of their
#: averages (the speed-accuracy sweep, the reproduction's box ensembles). Two cuts, two uses:
#: :data:`JAM_RATIO` flags a state to look at (it is still analysed); this one excludes it.
NOT_A_PACKING = 0.5


def loaded_contacts(st, grain, what):
    """The contacts of ``st`` that carry the stress of the grains ``grain`` (bool per particle): a grain at
    one end at least and a force (wall-wall pairs and force-free contacts add nothing).

    Returns ``ci`` (the contacts' particle rows), ``ga``, ``gb`` (whether each end is a grain), ``l`` (the
    branch vectors, minimum image), ``fa`` (the contact force on the first particle: -f_n n + f_t) and
    ``used``. O(contacts). Raises UndefinedError (``what`` starts the message) when a used contact joins
    coincident particles (no normal direction).
    """
    ci = st.contact_index()
    ga, gb = grain[ci[:, 0]], grain[ci[:, 1]]
    l = st.branch_vectors(ci)
    dist = np.linalg.norm(l, axis=1)
    loaded = (st.fn != 0.0) | np.any(st.ft != 0.0, axis=1)
    used = (ga | gb) & loaded
    if np.any(used & (dist <= 0)):
        k = int(np.flatnonzero(used & (dist <= 0))[0])
        raise UndefinedError(f"{what}: contact {k} joins coincident particles "
                             f"(ids {int(st.contacts[k, 0])}, {int(st.contacts[k, 1])}): no normal direction")
    n = np.divide(l, dist[:, None], out=np.zeros_like(l), where=dist[:, None] > 0)
    return ci, ga, gb, l, -st.fn[:, None] * n + st.ft, used


class ContactStress(Compute):
    """Mean stress tensor of the grains from contact forces (Love-Weber), compression positive.

    No settings; the domain volume is the one of the packing statistics
    (:func:`granperc.analysis.packing.domain_bounds`: walls' inner faces, periods).
    Results (properties, after :meth:`compute`) are listed below.
    """

    tensor = Result("(dim, dim) float: mean stress tensor sigma_ij of the grains, compression positive.")
    volume = Result("float: area (2D) or volume (3D) of the domain the stress is averaged over.")

    def compute(self, state) -> "ContactStress":
        """Compute the stress of ``state`` (State or path); return self."""
        self._clear_results()
        st = coerce_state(state)
        dim = st.dim
        grain = st.wall < 0
        if not grain.any():
            raise UndefinedError("contact stress: the state has no grains")
        dom = domain_bounds(st)
        volume = float(np.prod(dom[:, 1] - dom[:, 0]))
        sig = np.zeros((3, 3))
        if st.n_contacts:
            ci, ga, gb, l, fa, used = loaded_contacts(st, grain, "contact stress")
            both = used & ga & gb
            sig -= np.einsum("ki,kj->ij", l[both], fa[both])
            # grain-wall contacts: the grain's end only, arm = contact point - grain centre
            for end, sign, g_end, g_other in ((0, 1.0, ga, gb), (1, -1.0, gb, ga)):
                sel = used & g_end & ~g_other
                if sel.any():
                    arm = st.minimum_image(st.cpoint[sel] - st.pos[ci[sel, end]])
                    sig -= np.einsum("ki,kj->ij", arm, sign * fa[sel])
        sig /= volume
        self.tensor = sig[:dim, :dim]
        self.volume = volume
        return self

    @property
    def pressure(self) -> float:
        """float: mean pressure p = trace(sigma) / dim."""
        t = self._get("tensor", as_="pressure")
        return float(np.trace(t) / len(t))

    def as_dict(self) -> dict:
        """The pressure and the tensor components (``s_xx``, ``s_xy``, ...), for tables."""
        t = self.tensor
        out = {"pressure": self.pressure}
        ax = "xyz"
        for i in range(len(t)):
            for j in range(i, len(t)):
                out[f"s_{ax[i]}{ax[j]}"] = float(0.5 * (t[i, j] + t[j, i]))
        return out


def contact_load_ratio(st) -> Optional[float]:
    """p_contact: the network's normal stress along the walled axes over the imposed stress, or None.

    ``mean_a sigma_aa / sigma`` over the axes ``a`` that have walls, with
    sigma_aa the Love-Weber stress of the grains
    (:class:`ContactStress`) and sigma the imposed stress
    of the scene (metadata ``params.sigma``; for iso2d, walled along x and
    y, it is the network pressure over sigma, the scene's own ``p_contact``).
    Without walls or an imposed stress: the metadata's ``p_contact`` if
    the producer wrote one, else None; None too where the stress is
    undefined. O(M).
    """
    meta = st.meta if isinstance(st.meta, dict) else {}
    params = meta.get("params")
    sigma = _finite_or_none(params.get("sigma")) if isinstance(params, dict) else None
    if not st.walls or not sigma or sigma <= 0:
        return _finite_or_none(meta.get("p_contact"))
    try:
        t = ContactStress().compute(st).tensor
    except UndefinedError:
        return None
    axes = sorted({w.axis for w in st.walls})
    return _finite_or_none(np.mean([t[a, a] for a in axes]) / sigma)


def _finite_or_none(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if np.isfinite(v) else None
