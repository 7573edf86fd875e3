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

from ..errors import GranpercError, StateError
from ..state import State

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


#: The pair finders of :func:`random_geometric_graph` (the same links; the contacts in another order).
FINDERS = ("cells", "kdtree")


def random_geometric_graph(L, seed=0, rho=RHO_DEFAULT, k_mean=K_MEAN_DEFAULT, poisson=False,
                           validate=False, finder="cells") -> State:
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
    validate : bool
        Also run the full :meth:`State.validate` on the result (default
        False: only the checks that can fail for a generated graph are made,
        see Notes; the state is the same either way).
    finder : {"cells", "kdtree"}
        How the pairs closer than R are found. "cells" (default): a compiled
        cell list (:func:`granperc.analysis.kernels.rgg_cell_pairs`), contacts in the
        order of its row-major sweep of cells of side >= R. "kdtree":
        ``scipy.spatial.cKDTree.query_pairs``, contacts in its order: the
        states of granperc before issue 33 bit for bit (their cluster curves
        depend on the contact order through the seed draw; r_span does not).
        Both give the same points (the same random stream), the same links
        and, link by link, the same contact arrays.

    Returns
    -------
    State
        ``dim = 2``, box [0, L R]^2, no walls, ``boundary_width = R``,
        ``perc_axes = (0, 1)``, ``fn = 1`` on every link; ``meta`` records
        scene ``"rgg"``, L, R, rho, k_mean, seed, N.

    Raises
    ------
    GranpercError
        Bad L, rho or k_mean, or fewer than 2 points.
    StateError
        Two linked points coincide (centre distance <= 1e-9 R/2; what
        :meth:`State.validate` refuses), or, with ``validate=True``, any
        other validation failure.

    Notes
    -----
    Pairs come from the cell list (O(N + M) for N points and M links; about
    4 ms at L = 160 against 30 ms for the k-d tree), or from
    ``scipy.spatial.cKDTree.query_pairs`` (O(N log N + M)), each as (i, j)
    with i < j, kept when d = sqrt(dx^2 + dy^2) < R (the same floating-point
    operations either way, so the same pairs and bits). The state is
    built directly (ids = row numbers, contact points = midpoints), without
    :meth:`State.from_arrays`' id search and without the full validation:
    pairs from ``query_pairs`` are distinct and never self-pairs, points are
    finite and in the plane z = 0, and the cell is fixed, so of
    :meth:`State.validate` only the coincident-point check can fail, and it
    is made. The arrays are bit for bit those that ``State.from_arrays(...)``
    with the default validation gives for the same contacts
    (``tests/test_rgg.py`` checks the k-d tree finder against a copy of that
    construction, ``tests/test_fast_kernels.py`` the cell list against the
    k-d tree; ``benchmarks/speed33.py`` times both).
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
    if finder not in FINDERS:
        raise GranpercError(f"rgg: finder must be one of {', '.join(FINDERS)}, got {finder!r}")
    rng = np.random.default_rng(seed)
    R = rgg_radius(rho, k_mean)
    side = L * R
    n_mean = rho * side * side
    n = int(rng.poisson(n_mean)) if poisson else int(round(n_mean))
    if n < 2:
        raise GranpercError(f"rgg: only {n} point(s) for L={L}; use a larger L")
    xy = rng.uniform(0.0, side, size=(n, 2))
    radius = np.full(n, 0.5 * R)
    tiny_d = 1e-9 * float(np.mean(radius))  # State.validate's coincident-particle rule
    if finder == "cells":
        pairs, cpoint, k = _cell_pairs(xy, R, side, tiny_d, k_mean)
        m = len(pairs)
        if k >= 0:
            i, j = int(pairs[k, 0]), int(pairs[k, 1])
            dx, dy = xy[j, 0] - xy[i, 0], xy[j, 1] - xy[i, 1]
            raise StateError(f"coincident particles: ids {i} and {j} are in contact with centre distance "
                             f"{float(np.sqrt(dx * dx + dy * dy)):.3g}")
    else:
        pairs, xi, yi, dx, dy, d = _pairs_closer_than(xy, R)
        m = len(pairs)
        cpoint = np.zeros((m, 3))
        if m:
            # State.from_arrays' default contact point, pos_i + (pos_j - pos_i) / 2, in the same operations
            cpoint[:, 0] = xi + 0.5 * dx
            cpoint[:, 1] = yi + 0.5 * dy
            if d.min() <= tiny_d:
                k = int(np.argmax(d <= tiny_d))
                raise StateError(f"coincident particles: ids {int(pairs[k, 0])} and {int(pairs[k, 1])} "
                                 f"are in contact with centre distance {d[k]:.3g}")
    # State.from_arrays' default mass (2 radius)^3, by the same ufunc; every grain has the same one
    mass = np.full(n, ((2.0 * radius[:1]) ** 3)[0])
    pos = np.zeros((n, 3))
    pos[:, :2] = xy
    st = State(
        ids=np.arange(n, dtype=np.int64), pos=pos, radius=radius, mass=mass,
        wall=np.full(n, -1, dtype=np.int64), walls=[], contacts=pairs, fn=np.ones(m),
        ft=np.zeros((m, 3)), cpoint=cpoint, dim=2,
        box_lo=np.zeros(3), box_hi=np.array([side, side, 0.0]), periodic=np.zeros(3, dtype=bool),
        gravity=np.zeros(3), perc_axes=(0, 1), boundary_width=float(R),
        meta={"scene": "rgg", "L": L, "R": R, "rho": rho, "k_mean": k_mean, "seed": seed,
              "N": n, "poisson": bool(poisson)},
    )
    if validate:
        st.validate()
    return st


def _cell_pairs(xy, R, side, tiny, k_mean):
    """(pairs (M, 2), cpoint (M, 3), first coincident pair or -1) from :func:`granperc.analysis.kernels.rgg_cell_pairs`.

    The buffers are sized for the expected number of links plus a margin
    (untouched pages cost nothing) and made again at the exact size in the
    rare case the graph has more (the kernel needs one spare row); the arrays
    returned are their first M rows.
    """
    from ..analysis.kernels import rgg_cell_pairs

    n = len(xy)
    cap = int(0.5 * float(k_mean) * n * 1.05) + 1024
    while True:
        pairs = np.empty((cap, 2), dtype=np.int64)
        cpoint = np.empty((cap, 3))
        m, first = rgg_cell_pairs(np.ascontiguousarray(xy), float(R), float(side), float(tiny), pairs, cpoint)
        if m < cap:  # the kernel writes every candidate at the next free row: one spare row needed
            return pairs[:m], cpoint[:m], int(first)
        cap = int(m) + 1


def _pairs_closer_than(xy, R):
    """Pairs (i < j) of rows of ``xy`` (N, 2) at distance < R, in ``cKDTree.query_pairs`` order.

    Returns ``(pairs, xi, yi, dx, dy, d)``: pairs (M, 2) int64 and, per
    pair, the coordinates xi, yi of point i, dx = x_j - x_i, dy = y_j - y_i and
    d = sqrt(dx^2 + dy^2) (M,): the same floating-point operations as
    ``numpy.linalg.norm(xy[j] - xy[i], axis=1)``, so the d < R cut is bit
    for bit the one of that expression. ``query_pairs`` includes d <= R (in
    its own arithmetic); the cut keeps "closer than R".
    """
    pairs = cKDTree(xy).query_pairs(R, output_type="ndarray")
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
    x = np.ascontiguousarray(xy[:, 0])
    y = np.ascontiguousarray(xy[:, 1])
    i = np.ascontiguousarray(pairs[:, 0])
    j = np.ascontiguousarray(pairs[:, 1])
    xi = x.take(i)
    yi = y.take(i)
    dx = x.take(j) - xi
    dy = y.take(j) - yi
    d = np.sqrt(dx * dx + dy * dy)
    if len(pairs) and np.any(i >= j):  # query_pairs' contract; a self or reversed pair would break the State
        raise StateError("rgg: cKDTree.query_pairs returned a pair with i >= j")
    keep = d < R
    if not keep.all():
        pairs, xi, yi, dx, dy, d = pairs[keep], xi[keep], yi[keep], dx[keep], dy[keep], d[keep]
    return pairs, xi, yi, dx, dy, d
