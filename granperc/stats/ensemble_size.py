"""Minimum ensemble sizes for stable P(r), S(r) and r_c_eff, and the resampling that measures them.

The one place in the code where the minimum number of configurations per
system size (and the minimum number of cluster seeds) is kept. The numbers in
:data:`MIN_CONFIGURATIONS`, :data:`TOLERANCES` and :data:`MIN_SEEDS` were measured by
``studies/ensemble_size_study.py`` (results in
``studies/results/ensemble_size.json``; method, data and tolerances in
``docs/ensemble-size.md``) by resampling: subsamples of n configurations,
drawn without replacement from a large ensemble, many times, and the spread
of each estimator over those subsamples as a function of n (subsampling:
Politis, Romano & Wolf, *Subsampling*, Springer 1999; the finite-population
correction is that of sampling without replacement, Cochran, *Sampling
Techniques*, 3rd ed., 1977, eq. 2.8). The estimators are those of
Krishnaraj & Nott, PRL 124, 198002 (2020): P(r), the mean cluster size S(r)
and r_c_eff (SPEC section 4).

Spread of a subsample mean without replacement (n of N):

    var_n = sigma^2 / n * (N - n) / (N - 1),

with sigma^2 the ensemble (ddof = 0) variance; for P(r), a mean of 0/1
values, sigma^2 = P (1 - P), which gives the binomial expectation
sd(P_n) = sqrt(P (1 - P) / n) for N >> n. Spreads reported by the benchmark
are divided by sqrt((N - n) / (N - 1)) so that they estimate the spread for
an infinite ensemble (exact for means, approximate for maxima and fits).

:class:`granperc.stats.fss.FiniteSizeScaling` (and so ``granperc fss``) issues one
:class:`EnsembleSizeWarning` per system size L whose ensemble has fewer
configurations than :func:`min_configurations` at its width Delta(L) (the
result is still computed).
"""

from __future__ import annotations

import math
import warnings
from typing import Callable, Dict, List, Sequence

import numpy as np

from ..errors import GranpercError

__all__ = ["MIN_CONFIGURATIONS", "MIN_SEEDS", "TOLERANCES", "EnsembleSizeWarning",
           "min_configurations", "size_warnings", "warn_small_ensembles", "subsample_indices",
           "resample", "fpc", "binomial_sd", "n_for_tolerance"]

#: Tolerances of the stability criteria (docs/ensemble-size.md, section "Criteria").
#: ``P``: 95 % of subsamples have max over r of |P_n(r) - P(r)| <= 0.2;
#: ``S_peak``: relative standard deviation of the peak height of S(r) (mean of
#: the configurations' curves, the S that ``granperc fss`` uses) <= 10 %;
#: ``r_c_eff``: standard deviation of the mean of r_span <= 0.01.
TOLERANCES: Dict[str, float] = {"P": 0.2, "S_peak": 0.10, "r_c_eff": 0.01}

#: Minimum configurations per system size for P(r) and the S(r) peak to meet
#: their tolerances (:data:`TOLERANCES`): the largest value measured by
#: studies/ensemble_size_study.py over its data sets (DEM and RGG, all sizes;
#: these two do not depend on L there), see docs/ensemble-size.md.
MIN_CONFIGURATIONS: Dict[str, int] = {"P": 40, "S_peak": 50}

#: Minimum cluster seeds per configuration for that configuration's own S(r)
#: peak within ~10 % and Fbar_n(r) within ~1 % of the all-seeds result
#: (docs/ensemble-size.md): use seed_fraction >= MIN_SEEDS / (2 n_contacts),
#: or "all" for small states. Ensemble curves over at least
#: min_configurations() states are fine with the default 10 %.
MIN_SEEDS: int = 500


class EnsembleSizeWarning(UserWarning):
    """An ensemble is smaller than the measured minimum (:func:`min_configurations`)."""


def min_configurations(delta: float = None) -> int:
    """Minimum configurations of one system size.

    ``max(MIN_CONFIGURATIONS.values())`` (P(r) and the S peak), and, when the
    width ``delta`` (sd of r_span at that size) is given, at least
    ceil((delta / tol)^2) with tol = ``TOLERANCES["r_c_eff"]``: the n at
    which the standard error delta / sqrt(n) of r_c_eff reaches tol (the
    central-limit law, which the resampling of studies/ensemble_size_study.py
    reproduces within a few per cent).
    """
    base = max(int(v) for v in MIN_CONFIGURATIONS.values())
    if delta is not None:
        d = float(delta)
        if math.isfinite(d) and d > 0:
            base = max(base, int(math.ceil((d / TOLERANCES["r_c_eff"]) ** 2 - 1e-9)))
    return base


def size_warnings(sizes: Sequence[float], counts: Sequence[int], deltas: Sequence[float] = None,
                  minimum: int = None) -> List[str]:
    """One message per size L with fewer configurations than its minimum.

    Parameters
    ----------
    sizes, counts : sequences
        System sizes and their numbers of configurations.
    deltas : sequence of float, optional
        Width (sd of r_span) per size, for the r_c_eff part of
        :func:`min_configurations`.
    minimum : int, optional
        A fixed minimum instead of :func:`min_configurations` (0: no warnings).

    Returns
    -------
    list of str
        e.g. ``"L = 20: 12 configurations, fewer than the minimum 59 for
        stable P(r), S(r) and r_c_eff (...)"``.
    """
    if deltas is None:
        deltas = [None] * len(sizes)
    base = max(int(v) for v in MIN_CONFIGURATIONS.values())
    out = []
    for L, c, d in zip(sizes, counts, deltas):
        m = min_configurations(d) if minimum is None else int(minimum)
        if int(c) >= m:
            continue
        if minimum is not None:
            why = "given minimum"
        elif m > base:
            why = (f"r_c_eff to {TOLERANCES['r_c_eff']:g} needs (Delta/{TOLERANCES['r_c_eff']:g})^2 at "
                   f"Delta = {float(d):.3g}; P(r) and S(r) need {base}")
        else:
            why = f"P(r) within {TOLERANCES['P']:g} and the S(r) peak within {TOLERANCES['S_peak']:.0%}"
        out.append(f"L = {float(L):g}: {int(c)} configurations, fewer than the minimum {m} for stable "
                   f"P(r), S(r) and r_c_eff ({why}; docs/ensemble-size.md); results are computed but noisy")
    return out


def warn_small_ensembles(sizes, counts, deltas=None, minimum=None, stacklevel=3) -> List[str]:
    """Issue one :class:`EnsembleSizeWarning` per message of :func:`size_warnings`; return the messages."""
    msgs = size_warnings(sizes, counts, deltas, minimum)
    for m in msgs:
        warnings.warn(m, EnsembleSizeWarning, stacklevel=stacklevel)
    return msgs


# ------------------------------------------------------------- resampling
def subsample_indices(n_total: int, n: int, repeats: int, rng) -> np.ndarray:
    """(repeats, n) int: ``repeats`` independent subsamples of n of range(n_total), without replacement.

    Each row is a uniformly random n-subset (the first n of a random
    permutation: ``argpartition`` of uniform keys). Cost O(repeats n_total).
    """
    n_total, n, repeats = int(n_total), int(n), int(repeats)
    if not (1 <= n <= n_total):
        raise GranpercError(f"resample: subsample size n must lie in [1, {n_total}], got {n}")
    if repeats < 1:
        raise GranpercError(f"resample: repeats must be >= 1, got {repeats}")
    keys = rng.random((repeats, n_total))
    if n == n_total:
        return np.argsort(keys, axis=1)
    return np.argpartition(keys, n - 1, axis=1)[:, :n]


def resample(data, stat: Callable, ns: Sequence[int], repeats: int = 500, seed: int = 0,
             groups=None) -> Dict[int, np.ndarray]:
    """Statistic of many subsamples of n configurations, for every n in ``ns``.

    Parameters
    ----------
    data : array_like, (N, ...) or tuple of such arrays
        Per-configuration values (first axis: configuration).
    stat : callable
        ``stat(sub)`` with ``sub = data[idx]`` of shape (repeats, n, ...)
        (a tuple when ``data`` is a tuple) returns an array with first axis
        ``repeats``: the estimator on each subsample (vectorised).
    ns : sequence of int
        Subsample sizes, each in [1, N] (N: configurations, or groups).
    repeats : int
        Subsamples per n.
    seed : int
        Seed of ``numpy.random.default_rng``.
    groups : (N,) array_like, optional
        Group label per configuration (e.g. the DEM seed of shear states
        sampled from one run): whole groups are drawn, n counts groups, and
        every group must hold the same number of configurations.

    Returns
    -------
    dict
        n -> (repeats, ...) array of the statistic.

    Notes
    -----
    Cost O(len(ns) repeats (N + n m)) for m values per configuration.
    """
    tup = isinstance(data, tuple)
    arrs = tuple(np.asarray(a) for a in (data if tup else (data,)))
    N = len(arrs[0])
    if any(len(a) != N for a in arrs):
        raise GranpercError("resample: the data arrays have different numbers of configurations")
    if N < 2:
        raise GranpercError(f"resample: need at least 2 configurations, got {N}")
    members = None
    if groups is not None:
        g = np.asarray(groups)
        if len(g) != N:
            raise GranpercError(f"resample: {len(g)} group labels for {N} configurations")
        labels, inv = np.unique(g, return_inverse=True)
        sizes = np.bincount(inv)
        if np.ptp(sizes) != 0:
            raise GranpercError(f"resample: groups of unequal size ({sizes.min()}..{sizes.max()} configurations)")
        members = np.argsort(inv, kind="stable").reshape(len(labels), sizes[0])
        N = len(labels)
    rng = np.random.default_rng(seed)
    out = {}
    for n in ns:
        idx = subsample_indices(N, n, repeats, rng)
        if members is not None:
            idx = members[idx].reshape(repeats, -1)
        subs = tuple(a[idx] for a in arrs)
        out[int(n)] = np.asarray(stat(subs if tup else subs[0]))
    return out


def fpc(n: int, n_total: int) -> float:
    """Finite-population factor sqrt((N - n) / (N - 1)) of a mean of n drawn without replacement from N."""
    n, n_total = int(n), int(n_total)
    if n_total < 2 or not (1 <= n <= n_total):
        raise GranpercError(f"fpc: need 1 <= n <= N and N >= 2, got n={n}, N={n_total}")
    return math.sqrt((n_total - n) / (n_total - 1.0))


def binomial_sd(P, n: int, n_total: int = None) -> np.ndarray:
    """sqrt(P (1 - P) / n), times :func:`fpc` when the ensemble size ``n_total`` is given."""
    P = np.asarray(P, dtype=np.float64)
    sd = np.sqrt(P * (1.0 - P) / float(n))
    return sd * fpc(n, n_total) if n_total is not None else sd


def n_for_tolerance(ns: Sequence[int], spread: Sequence[float], tol: float):
    """Smallest n meeting ``spread(n) <= tol``, and how it was found.

    Returns
    -------
    (int, str)
        ``(n, "measured")``: the spread is within ``tol`` at some n of
        ``ns`` and at every larger one; n is interpolated linearly in
        log n - log spread between that grid point and the one below it
        (rounded up; the first grid point itself if it already meets tol).
        ``(n, "extrapolated")``: no n of ``ns`` meets it, so the 1/sqrt(n)
        law is continued from the largest n with a finite spread,
        n = ceil(n_max (spread(n_max) / tol)^2).
    """
    ns = np.asarray(ns, dtype=np.float64)
    sp = np.asarray(spread, dtype=np.float64)
    ok = np.isfinite(sp) & (sp > 0)
    ns, sp = ns[ok], sp[ok]
    if not len(ns):
        raise GranpercError("n_for_tolerance: no finite, positive spread")
    if not tol > 0:
        raise GranpercError(f"n_for_tolerance: tolerance must be > 0, got {tol}")
    order = np.argsort(ns)
    ns, sp = ns[order], sp[order]
    good = sp <= tol
    for k in range(len(ns)):
        if good[k:].all():
            if k == 0:
                return int(ns[0]), "measured"
            x0, x1 = math.log(ns[k - 1]), math.log(ns[k])
            y0, y1 = math.log(sp[k - 1]), math.log(sp[k])
            x = x0 + (math.log(tol) - y0) * (x1 - x0) / (y1 - y0)
            return int(min(ns[k], math.ceil(math.exp(x) - 1e-9))), "measured"
    return int(math.ceil(ns[-1] * (sp[-1] / tol) ** 2 - 1e-9)), "extrapolated"
