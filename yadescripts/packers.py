"""Packers: seeded dilute initial packings of the scenes (SPEC section 2: area fraction 0.1, spacing >= 1.5 d_p).

These make packings on the YADE side; ``granperc.analysis.packing``, on the analysis
side, measures saved ones (solid fraction, coordination, rattlers).

The geometry is pure numpy (no yade): :func:`diameters` draws diameters
uniform in [dMin, dMax]; :func:`dilute_positions` places centres by random
sequential addition with a cell grid (expected O(N) work), honouring a
minimum centre spacing and periodic axes; :func:`n_for_fraction`
counts the grains of a region at a target area/volume fraction. :func:`add_grains` turns
them into YADE bodies (one material per grain, see :mod:`yadescripts.model`).

:func:`check_packable` refuses (exit 2, at set-up) geometry that cannot make a
packing: fewer than :data:`MIN_GRAINS` grains, or a region less than
:data:`MIN_DIAMETERS` mean grain diameters across.

Every draw goes through a ``numpy.random.Generator`` seeded by the scene's
``seed`` parameter, so a pack is reproducible.
"""

from __future__ import annotations

import math

import numpy as np

from granperc.errors import GranpercError


def diameters(n: int, rng, d_min: float = 0.8, d_max: float = 1.2) -> np.ndarray:
    """(n,) diameters uniform in [d_min, d_max] (SPEC: [0.8, 1.2] d_p)."""
    if n < 1:
        raise GranpercError(f"diameters: need at least one grain, got n = {n}")
    if not 0 < d_min <= d_max:
        raise GranpercError(f"diameters: need 0 < dMin <= dMax, got dMin = {d_min}, dMax = {d_max}")
    return rng.uniform(d_min, d_max, n)


def mean_area(d_min: float = 0.8, d_max: float = 1.2) -> float:
    """Mean disk area pi <d^2>/4 for diameters uniform in [d_min, d_max]."""
    return math.pi / 4.0 * (d_min ** 2 + d_min * d_max + d_max ** 2) / 3.0


def mean_volume(d_min: float = 0.8, d_max: float = 1.2) -> float:
    """Mean sphere volume pi <d^3>/6 for diameters uniform in [d_min, d_max]."""
    return math.pi / 6.0 * (d_max ** 4 - d_min ** 4) / (4.0 * (d_max - d_min)) if d_max > d_min else math.pi / 6 * d_min ** 3


def n_for_fraction(size, fraction: float, dim: int, d_min=0.8, d_max=1.2) -> int:
    """Number of grains filling a region of extents ``size`` (dim entries) at ``fraction``."""
    vol = float(np.prod(size[:dim]))
    per = mean_area(d_min, d_max) if dim == 2 else mean_volume(d_min, d_max)
    return max(int(round(fraction * vol / per)), 1)


#: fewest grains of a packing: fewer make no contact network to speak of (no load paths, no
#: percolation to measure); the smallest default scene has about 200, the smallest test runs 16 or more.
MIN_GRAINS = 10
#: fewest mean grain diameters across every extent of a packed region: below two, grains cannot sit
#: side by side (a chain or a single grain, not a packing).
MIN_DIAMETERS = 2.0
#: nominal solid fraction of a poured, settled bed (2D, 3D): the grain count of a silo scene's fill
POURED_FRACTION = {2: 0.8, 3: 0.6}


def packable(size, fraction: float, dim: int, d_min=0.8, d_max=1.2):
    """Why a region of extents ``size`` at ``fraction`` cannot make a packing (one line), or None.

    Refused: an extent below :data:`MIN_DIAMETERS` mean diameters, or fewer
    than :data:`MIN_GRAINS` grains (:func:`n_for_fraction`).
    """
    ext = " x ".join(f"{float(x):.4g}" for x in size[:dim])
    need = MIN_DIAMETERS * 0.5 * (d_min + d_max)
    for a, x in enumerate(size[:dim]):
        if not x >= need:
            return (f"the {ext} d_p region is less than two grain diameters ({need:g} d_p) across along "
                    f"{'xyz'[a]}; a packing needs room for two grains side by side")
    n = int(round(fraction * float(np.prod(size[:dim])) / (mean_area(d_min, d_max) if dim == 2
                                                             else mean_volume(d_min, d_max))))
    if n < MIN_GRAINS:
        return (f"{n} grain{'' if n == 1 else 's'} in the {ext} d_p region at fraction {fraction:g}; a packing "
                f"needs at least {MIN_GRAINS} grains (fewer make no contact network)")
    return None


def check_packable(scene, size, fraction: float, dim: int, d_min, d_max, given) -> None:
    """Exit 2 with one line (``scene: impossible geometry (given): why``) if :func:`packable` refuses.

    ``given``: dict name -> value of the parameters that set ``size`` and
    ``fraction`` (named in the message).
    """
    why = packable(size, fraction, dim, d_min, d_max)
    if why is not None:
        from .guard import die
        names = ", ".join(f"{k} = {v!r}" for k, v in given.items())
        die(f"{scene}: impossible geometry ({names}): {why}")


def dilute_positions(n: int, lo, hi, rng, spacing: float = 1.5, dim: int = 2,
                     periodic=(False, False, False), max_attempts: int = 200) -> np.ndarray:
    """(n, 3) random centres in the box [lo, hi] with centre distance >= ``spacing``.

    Random sequential addition on a grid of cells of side >= spacing (each
    trial checks the 3^dim neighbouring cells: O(1)); expected total cost
    O(n) at dilute fractions. Along a periodic axis distances use the minimum
    image. In 2D the third coordinate is ``lo[2]``.

    Raises
    ------
    GranpercError
        If the box cannot hold n centres at this spacing (after
        ``max_attempts * n`` trials): the geometry is impossible or too dense.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    size = hi - lo
    if np.any(size[:dim] <= 0):
        raise GranpercError(f"dilute_positions: empty region lo={lo.tolist()}, hi={hi.tolist()}")
    ncell = np.maximum((size[:dim] // spacing).astype(int), 1)
    cell = size[:dim] / ncell
    grid = {}
    out = np.zeros((n, 3))
    out[:, dim:] = lo[dim:]
    placed = 0
    tries = 0
    limit = max_attempts * max(n, 1)
    s2 = spacing * spacing
    per = np.asarray(periodic[:dim], dtype=bool)
    offsets = np.array(np.meshgrid(*[[-1, 0, 1]] * dim, indexing="ij")).reshape(dim, -1).T
    while placed < n:
        tries += 1
        if tries > limit:
            frac = placed / max(n, 1)
            raise GranpercError(
                f"dilute_positions: cannot place {n} grains with centre spacing {spacing} in a region "
                f"of size {size[:dim].tolist()} (placed {placed}, {frac:.0%}); enlarge the region or "
                f"lower the number of grains"
            )
        p = lo[:dim] + rng.random(dim) * size[:dim]
        c = np.minimum((( p - lo[:dim]) / cell).astype(int), ncell - 1)
        ok = True
        for off in offsets:
            q = c + off
            if np.any((q < 0) | (q >= ncell)):
                if not np.all(per[(q < 0) | (q >= ncell)]):
                    continue
                q = q % ncell
            for k in grid.get(tuple(q), ()):
                dvec = out[k, :dim] - p
                if per.any():
                    dvec = np.where(per, dvec - size[:dim] * np.round(dvec / size[:dim]), dvec)
                if dvec @ dvec < s2:
                    ok = False
                    break
            if not ok:
                break
        if ok:
            out[placed, :dim] = p
            grid.setdefault(tuple(c), []).append(placed)
            placed += 1
    return out


def add_grains(cp, pos, diam, dim: int = 2) -> list:
    """Append grains at ``pos`` (n, 3) with diameters ``diam``; return their YADE ids."""
    from .model import add_grain
    return [add_grain(cp, p, d, dim) for p, d in zip(pos, diam)]


def dilute_grains(scene, cp, n, lo, hi, rng, spacing, d_min, d_max, dim=2, periodic=(False, False, False)):
    """Create ``n`` grains at a dilute start: (diameters, YADE ids).

    Centres from :func:`dilute_positions` (drawn first from ``rng``), then
    diameters from :func:`diameters`, then the bodies (:func:`add_grains`).
    An impossible pack exits with status 2 and a message naming the scene
    (:func:`yadescripts.guard.die`) instead of a traceback.
    """
    from .guard import die
    try:
        pos = dilute_positions(n, lo, hi, rng, spacing, dim, periodic=periodic)
    except ValueError as exc:
        die(f"{scene}: impossible geometry: {exc}")
    diam = diameters(n, rng, d_min, d_max)
    return diam, add_grains(cp, pos, diam, dim)
