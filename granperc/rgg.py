"""Random geometric graphs (RGG) as granperc states (SPEC section 4, "Random geometric graphs").

The null model of Krishnaraj & Nott (PRL 124, 198002 (2020)): points
scattered uniformly in a square, linked when closer than a connection
distance R, analysed exactly like a contact network.

Conventions (fixed here, see also ``docs/fss.md``):

* Lengths are in the units in which the number density is ``rho`` (default
  0.6363); the connection distance is ``R = sqrt(k_mean / (pi rho))`` so
  that the mean degree (ignoring boundaries) is ``rho pi R^2 = k_mean``
  (default 6, R = 1.7325).
* The system size ``L`` is in units of R: the square has side ``L R``.
* The number of points is fixed, ``N = round(rho (L R)^2) = round(k_mean L^2 / pi)``
  (a binomial point process: the density is exactly rho at every L, which
  removes one source of sample-to-sample scatter in finite-size scaling);
  ``poisson=True`` draws N from a Poisson law of that mean instead.
* Every pair at distance < R is a link; a link is a contact with fn = 1.
  Every point has radius R/2, so "linked" is "overlapping" and the
  contact point is the midpoint.
* There are no walls and no periodic axes. A link touches a side of the
  square when one of its points lies within R of that side
  (``State.boundary_width = R``).
* ``perc_axes = (0, 1)``: the square is isotropic, so, as for isotropic
  compression, both axes count and a graph percolates at r when it
  spans either axis (the core's "any axis" rule).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from .errors import GranpercError
from .state import State

__all__ = ["random_geometric_graph", "rgg_radius", "rgg_count", "RHO_DEFAULT", "K_MEAN_DEFAULT"]

#: Default number density of the RGG (SPEC section 4).
RHO_DEFAULT = 0.6363
#: Default mean degree rho pi R^2.
K_MEAN_DEFAULT = 6.0


def rgg_radius(rho=RHO_DEFAULT, k_mean=K_MEAN_DEFAULT) -> float:
    """Connection distance R with rho pi R^2 = k_mean."""
    return math.sqrt(float(k_mean) / (math.pi * float(rho)))


def rgg_count(L, rho=RHO_DEFAULT, k_mean=K_MEAN_DEFAULT) -> int:
    """Number of points of a size-L graph: round(rho (L R)^2)."""
    R = rgg_radius(rho, k_mean)
    return int(round(float(rho) * (float(L) * R) ** 2))


def random_geometric_graph(L, seed=0, rho=RHO_DEFAULT, k_mean=K_MEAN_DEFAULT, poisson=False) -> State:
    """One random geometric graph of size ``L`` as a 2D :class:`State`.

    Parameters
    ----------
    L : float
        Side of the square in units of the connection distance R (> 2, so
        that no point is within R of two opposite sides at once).
    seed : int
        Seed of ``numpy.random.default_rng``; equal seeds give equal graphs.
    rho : float
        Number density (points per unit area).
    k_mean : float
        Target mean degree rho pi R^2 (sets R).
    poisson : bool
        Draw the number of points from a Poisson law (default: fixed N).

    Returns
    -------
    State
        ``dim = 2``, box [0, L R]^2, no walls, ``boundary_width = R``,
        ``perc_axes = (0, 1)``, ``fn = 1`` on every link; ``meta`` records
        scene ``"rgg"``, L, R, rho, k_mean, seed, N.

    Notes
    -----
    Pairs come from ``scipy.spatial.cKDTree.query_pairs`` (O(N log N + M)
    for N points and M links, vectorised).
    """
    try:
        L = float(L)
        rho = float(rho)
        k_mean = float(k_mean)
    except (TypeError, ValueError):
        raise GranpercError("rgg: L, rho and k_mean must be numbers") from None
    if not (math.isfinite(L) and L > 2):
        raise GranpercError(f"rgg: size L must be a number > 2 (in units of R), got {L}")
    if not (rho > 0 and k_mean > 0 and math.isfinite(rho) and math.isfinite(k_mean)):
        raise GranpercError(f"rgg: rho and k_mean must be > 0, got rho={rho}, k_mean={k_mean}")
    rng = np.random.default_rng(seed)
    R = rgg_radius(rho, k_mean)
    side = L * R
    n_mean = rho * side * side
    n = int(rng.poisson(n_mean)) if poisson else int(round(n_mean))
    if n < 2:
        raise GranpercError(f"rgg: only {n} point(s) for L={L}; use a larger L")
    xy = rng.uniform(0.0, side, size=(n, 2))
    pairs = cKDTree(xy).query_pairs(R, output_type="ndarray").astype(np.int64)
    if len(pairs):
        d = np.linalg.norm(xy[pairs[:, 1]] - xy[pairs[:, 0]], axis=1)
        pairs = pairs[d < R]  # "closer than R": query_pairs includes d == R
    m = len(pairs)
    return State.from_arrays(
        xy, np.full(n, 0.5 * R), pairs, np.ones(m), dim=2,
        box_lo=(0.0, 0.0, 0.0), box_hi=(side, side, 0.0), periodic=(False, False, False),
        perc_axes=(0, 1), boundary_width=R,
        meta={"scene": "rgg", "L": L, "R": R, "rho": rho, "k_mean": k_mean, "seed": seed,
              "N": n, "poisson": bool(poisson)},
    )
