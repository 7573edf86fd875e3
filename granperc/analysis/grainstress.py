"""Per-grain stress: the Love-Weber stress of every grain and its principal values and directions.

``GrainStress().compute(state)`` gives, for every grain p, the mean Cauchy
stress of the grain from the forces at its contacts (Love 1927; Weber 1966;
Christoffersen, Mehrabadi & Nemat-Nasser, J. Appl. Mech. 48, 339 (1981),
eq. 3.7 applied to one grain), compression positive, in the sign convention
of :class:`granperc.analysis.stress.ContactStress`:

.. math::

    \\sigma^p_{ij} = -\\frac{1}{V_p} \\sum_{c \\in p} l^{c,p}_i \\, f^{c,p}_j,
    \\qquad l^{c,p} = x^c - x^p ,

where the sum runs over the force-bearing contacts c of p, ``x^c`` is the
stored contact point, ``l^{c,p}`` the arm from the grain centre to it
(minimum image) and ``f^{c,p}`` the contact force on p (normal and
tangential: ``-fn n + ft`` on the first particle of a contact, its opposite
on the second, ``n`` from the first to the second). ``V_p`` is the grain's
own volume: the disc area ``pi R_p^2`` in 2D (stress per unit depth d_p,
as :class:`~granperc.analysis.stress.ContactStress` in 2D: forces over areas) and the
sphere volume ``4/3 pi R_p^3`` in 3D. This is the particle stress of
Peters, Muthuswamy, Wibowo & Tordesillas, Phys. Rev. E 72, 041307 (2005),
eq. (1), in our sign convention (their force chains use its most
compressive principal stress: :class:`granperc.analysis.forcechains.ForceChains`).

Identity with the contact stress: for a grain-grain contact the two ends
give ``l^{c,a} (x) f^a + l^{c,b} (x) f^b = (x^b - x^a) (x) f^a`` (the branch
form of :class:`~granperc.analysis.stress.ContactStress`), and both use the contact
point at a wall particle, so ``sum over grains of V_p sigma^p = V sigma``
exactly (up to round-off), V the domain of ContactStress. Tested.

Principal values: the eigenvalues of the symmetric part
``(sigma + sigma^T) / 2`` (a grain with an unbalanced torque has an
antisymmetric part; it does not enter the principal values), in decreasing
order, so ``principal[:, 0]`` is the most compressive (major) principal
stress, and ``directions[p, k]`` is the unit eigenvector of
``principal[p, k]``, its sign fixed so that its first component of magnitude
above 1e-9 is positive (a principal direction is an axis, not a vector).

Wall particles have no stress here (rows of NaN); grains without a
force-bearing contact have a zero tensor (``n_loaded == 0``).

Numpy only (no numba), so YADE's interpreter can import it. Cost O(N + M)
for N particles and M contacts (per-component ``bincount``), plus one
batched ``numpy.linalg.eigh`` of (N, dim, dim).
"""

from __future__ import annotations

import numpy as np

from ._compute import Compute, Result
from ..errors import UndefinedError
from ..state import coerce_state
from .stress import loaded_contacts

__all__ = ["GrainStress", "grain_volume"]


def grain_volume(radius, dim: int) -> np.ndarray:
    """(N,) float: the volume a grain's stress is averaged over: pi R^2 in 2D (per unit depth), 4/3 pi R^3 in 3D."""
    r = np.asarray(radius, dtype=np.float64)
    return np.pi * r * r if dim == 2 else (4.0 / 3.0) * np.pi * r ** 3


def _fix_signs(vec: np.ndarray) -> np.ndarray:
    """Flip each vector (last axis) so that its first component of magnitude > 1e-9 is positive."""
    big = np.abs(vec) > 1e-9
    first = np.argmax(big, axis=-1)
    lead = np.take_along_axis(vec, first[..., None], axis=-1)[..., 0]
    sign = np.where(lead < 0, -1.0, 1.0)
    return vec * sign[..., None]


class GrainStress(Compute):
    """Love-Weber stress of every grain, its principal values and directions (compression positive).

    No settings. ``compute(state)`` takes a :class:`~granperc.state.State`
    or a path. Results (properties, after :meth:`compute`) are listed below;
    arrays have one row per particle in state order, NaN on wall particles.

    Notes
    -----
    Formula, sign convention and references in the module docstring
    (Peters et al., Phys. Rev. E 72, 041307 (2005), eq. (1)). Cost
    O(N + M); about 10 ms for 10^4 grains in 2D.
    """

    tensor = Result("(N, dim, dim) float: stress tensor sigma^p_ij of each grain (compression positive); "
                    "NaN for wall particles.")
    principal = Result("(N, dim) float: principal values of the symmetric part, decreasing (column 0: the "
                       "most compressive, major principal stress); NaN for wall particles.")
    directions = Result("(N, dim, dim) float: directions[p, k] is the unit principal direction of "
                        "principal[p, k] (sign: first component > 1e-9 in magnitude positive); NaN for walls.")
    volume = Result("(N,) float: the volume V_p of each particle (pi R^2 in 2D, 4/3 pi R^3 in 3D).")
    n_loaded = Result("(N,) int: force-bearing contacts (fn != 0 or ft != 0) of each grain; 0 for wall particles.")
    grain = Result("(N,) bool: True for grains (rows with a stress).")
    state = Result("State: the state analysed.")

    def compute(self, state) -> "GrainStress":
        """Compute the stress of every grain of ``state`` (State or path); return self.

        Raises
        ------
        UndefinedError
            The state has no grains, or a force-bearing contact joins two
            coincident particles (no normal direction).
        """
        self._clear_results()
        st = coerce_state(state)
        dim, n = st.dim, st.n_particles
        grain = st.wall < 0
        if not grain.any():
            raise UndefinedError("grain stress: the state has no grains")
        acc = np.zeros((dim, dim, n))
        n_loaded = np.zeros(n, dtype=np.int64)
        if st.n_contacts:
            ci, ga, gb, _, fa, used = loaded_contacts(st, grain, "grain stress")
            for end, sign, g_end in ((0, 1.0, ga), (1, -1.0, gb)):
                sel = np.flatnonzero(used & g_end)
                if not len(sel):
                    continue
                p = ci[sel, end]
                arm = st.minimum_image(st.cpoint[sel] - st.pos[p])
                f = sign * fa[sel]
                for i in range(dim):
                    for j in range(dim):
                        acc[i, j] -= np.bincount(p, weights=arm[:, i] * f[:, j], minlength=n)
                n_loaded += np.bincount(p, minlength=n)
        vol = grain_volume(st.radius, dim)
        tensor = np.moveaxis(acc, 2, 0) / vol[:, None, None]
        tensor[~grain] = np.nan
        principal = np.full((n, dim), np.nan)
        directions = np.full((n, dim, dim), np.nan)
        sym = 0.5 * (tensor[grain] + np.swapaxes(tensor[grain], 1, 2))
        w, v = np.linalg.eigh(sym)                      # ascending; v[:, :, k] is the k-th eigenvector
        principal[grain] = w[:, ::-1]
        directions[grain] = _fix_signs(np.swapaxes(v, 1, 2)[:, ::-1, :])
        self.tensor, self.principal, self.directions = tensor, principal, directions
        self.volume, self.n_loaded, self.grain, self.state = vol, n_loaded, grain, st
        return self

    # ---------------------------------------------------------------- derived
    @property
    def major(self) -> np.ndarray:
        """(N,) float: the most compressive (major) principal stress of each grain, principal[:, 0]."""
        return self._get("principal", as_="major")[:, 0]

    @property
    def major_direction(self) -> np.ndarray:
        """(N, dim) float: the unit major principal direction of each grain, directions[:, 0]."""
        return self._get("directions", as_="major_direction")[:, 0]

    @property
    def pressure(self) -> np.ndarray:
        """(N,) float: the mean stress trace(sigma^p) / dim of each grain."""
        t = self._get("tensor", as_="pressure")
        return np.trace(t, axis1=1, axis2=2) / t.shape[1]

    def total(self) -> np.ndarray:
        """(dim, dim) float: sum over grains of V_p sigma^p, equal to V sigma of ContactStress."""
        t = self._get("tensor", as_="total")
        g = self.grain
        return np.einsum("p,pij->ij", self.volume[g], t[g])

    def fields(self) -> dict:
        """Per-particle columns for tables and viewers: {name: (N,) float}.

        ``s_xx, s_xy, s_yy`` (3D: also ``s_xz, s_yz, s_zz``; the symmetric
        part), ``s1, s2`` (3D: ``s3``) the principal values in decreasing
        order, ``s_dir_x, s_dir_y`` (3D: ``s_dir_z``) the major principal
        direction and ``s_p`` the mean stress; NaN on wall particles.
        """
        t = self._get("tensor", as_="fields")
        dim = t.shape[1]
        ax = "xyz"
        out = {}
        for i in range(dim):
            for j in range(i, dim):
                out[f"s_{ax[i]}{ax[j]}"] = 0.5 * (t[:, i, j] + t[:, j, i])
        for k in range(dim):
            out[f"s{k + 1}"] = self.principal[:, k]
        for i in range(dim):
            out[f"s_dir_{ax[i]}"] = self.directions[:, 0, i]
        out["s_p"] = self.pressure
        return out
