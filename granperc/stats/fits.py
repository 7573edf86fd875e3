"""Fits: least squares with confidence intervals, the means r_c_eff(L) under a scaling form, and the
height and place of a peak on a grid.

* :func:`linear_fit`: ordinary least squares of a line (the exponents of :mod:`granperc.stats.fss`);
* :func:`erf_fit`: the error-function form of P(r);
* :func:`weighted_fit`, :func:`unweighted_fit`: least squares of any form, with the interval rule that
  every fit of the reproduction (docs/reproduction.md) uses;
* :func:`means_fit` (:data:`MEANS_FORMS`): r_c from the means r_c_eff(L);
* :func:`power_law_fit`, :func:`local_exponents`: a finite-size exponent (of the width Delta(L), of
  S_max(L)) with or without a correction to scaling, and pair by pair;
* :func:`plateau_peak`, :func:`parabola_peak`: the maximum of a curve on a grid; :func:`pooled_peak`: that of
  a ratio of sums over states (the pooled mean cluster size S(r)).

numpy at import; scipy when a fit is called.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import GranpercError

__all__ = ["linear_fit", "erf_fit", "weighted_fit", "unweighted_fit", "MEANS_FORMS", "means_fit", "power_law_fit",
           "local_exponents", "plateau_peak", "parabola_peak", "pooled_peak"]


def linear_fit(x, y, conf=0.95):
    """Ordinary least squares y = c + s x with t-based confidence intervals.

    Returns
    -------
    dict
        ``slope, slope_se, slope_ci, intercept, intercept_se, intercept_ci,
        dof``; SEs and CIs are NaN when there are fewer than 3 points.
    """
    from scipy import stats

    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = len(x)
    if n < 2 or np.ptp(x) == 0:
        raise GranpercError(f"fit: need at least 2 distinct sizes with finite values, got {n}")
    xm, ym = x.mean(), y.mean()
    sxx = float(np.sum((x - xm) ** 2))
    slope = float(np.sum((x - xm) * (y - ym)) / sxx)
    intercept = float(ym - slope * xm)
    dof = n - 2
    if dof > 0:
        resid = y - (intercept + slope * x)
        s2 = float(np.sum(resid ** 2) / dof)
        slope_se = math.sqrt(s2 / sxx)
        intercept_se = math.sqrt(s2 * (1.0 / n + xm * xm / sxx))
        t = float(stats.t.ppf(0.5 + conf / 2.0, dof))
    else:
        slope_se = intercept_se = t = float("nan")
    return {
        "slope": slope, "slope_se": slope_se, "slope_ci": [slope - t * slope_se, slope + t * slope_se],
        "intercept": intercept, "intercept_se": intercept_se,
        "intercept_ci": [intercept - t * intercept_se, intercept + t * intercept_se], "dof": dof,
    }


def erf_fit(r, P):
    """Fit P(r) = erfc((r - r_c) / (sqrt(2) Delta)) / 2; return (r_c, Delta) (NaN if it fails)."""
    from scipy.optimize import curve_fit
    from scipy.special import erfc

    r = np.asarray(r, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    ok = np.isfinite(P)
    r, P = r[ok], P[ok]
    if len(r) < 3 or np.ptp(P) == 0:
        return float("nan"), float("nan")

    def model(x, rc, d):
        return 0.5 * erfc((x - rc) / (math.sqrt(2.0) * abs(d) + 1e-300))

    # start: where P crosses 1/2, width from the 16-84 % span
    rc0 = float(np.interp(0.5, P[::-1], r[::-1])) if P[0] >= 0.5 >= P[-1] else float(np.mean(r))
    d0 = max(float(np.ptp(r)) / 20.0, 1e-3)
    # the covariance is not used: its OptimizeWarning and floating-point warnings of the fit are silenced
    from scipy.optimize import OptimizeWarning

    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", OptimizeWarning)
            (rc, d), _ = curve_fit(model, r, P, p0=(rc0, d0), maxfev=5000)
    except (RuntimeError, ValueError):
        return float("nan"), float("nan")
    if not (math.isfinite(rc) and math.isfinite(d)):
        return float("nan"), float("nan")
    return float(rc), float(abs(d))


def weighted_fit(f, x, y, se, p0, bounds=(-float("inf"), float("inf")), conf=0.95):
    """Weighted least squares of y = f(x, *p) with the per-point standard errors ``se`` (weights 1/se^2).

    The one rule every fit of the reproduction uses: scipy's ``curve_fit`` (trust region, deterministic,
    ``absolute_sigma=True``, so the SEs are taken as known); the parameters' covariance scaled up by
    chi^2/dof when that exceeds 1 (scatter beyond the stated errors widens the interval, scatter below
    them does not narrow it); Student's t with dof = n - len(p) for the ``conf`` intervals. Cost
    O(iterations x n x len(p)^2).

    Returns
    -------
    dict
        ``p`` (array), ``se`` (the scaled standard errors), ``half`` (half-widths of the ``conf``
        intervals), ``dof``, ``chi2`` (unscaled) and ``chi2_per_dof``; with no degree of freedom left,
        ``se`` and ``half`` are NaN and ``chi2_per_dof`` is None.
    """
    from scipy import stats
    from scipy.optimize import curve_fit

    x, y, se = (np.asarray(v, dtype=float) for v in (x, y, se))
    p, cov = curve_fit(f, x, y, p0=p0, sigma=se, absolute_sigma=True, bounds=bounds, method="trf",
                       maxfev=20000)
    dof = len(x) - len(p)
    chi2 = float(np.sum(((f(x, *p) - y) / se) ** 2))
    if dof <= 0:
        nan = np.full(len(p), np.nan)
        return dict(p=p, se=nan, half=nan, dof=dof, chi2=chi2, chi2_per_dof=None)
    s = np.sqrt(np.diag(cov) * max(1.0, chi2 / dof))
    return dict(p=p, se=s, half=float(stats.t.ppf(0.5 + conf / 2, dof)) * s, dof=dof, chi2=chi2,
                chi2_per_dof=chi2 / dof)


def unweighted_fit(f, x, y, p0, bounds=(-float("inf"), float("inf")), conf=0.95):
    """Ordinary (unweighted) least squares of y = f(x, *p): scipy's ``curve_fit`` with no ``sigma``, so the
    parameters' covariance is scaled by the residual variance RSS / dof (up or down: the scatter about the
    curve is the only error scale). Student's t with dof = n - len(p). Returns the dict of
    :func:`weighted_fit` (``chi2``: the RSS)."""
    from scipy import stats
    from scipy.optimize import curve_fit

    x, y = (np.asarray(v, dtype=float) for v in (x, y))
    dof = len(x) - len(p0)
    if dof <= 0:
        p = curve_fit(f, x, y, p0=p0, bounds=bounds, method="trf", maxfev=20000)[0]
        nan = np.full(len(p), np.nan)
        return dict(p=p, se=nan, half=nan, dof=dof, chi2=float(np.sum((f(x, *p) - y) ** 2)), chi2_per_dof=None)
    p, cov = curve_fit(f, x, y, p0=p0, bounds=bounds, method="trf", maxfev=20000)
    s = np.sqrt(np.diag(cov))
    rss = float(np.sum((f(x, *p) - y) ** 2))
    return dict(p=p, se=s, half=float(stats.t.ppf(0.5 + conf / 2, dof)) * s, dof=dof, chi2=rss,
                chi2_per_dof=rss / dof)


#: The forms :func:`means_fit` fits to the means r_c_eff(L): name -> (its text, the parameters' count).
MEANS_FORMS = {"shift": ("r_c + a L^(-1/nu)", 2), "correction": ("r_c + a L^(-1/nu) + b L^(-2/nu)", 3),
               "free": ("r_c + a L^(-x), x free", 3)}


def means_fit(L, y, se, form, nu=None, weighted=True, conf=0.95):
    """r_c from the means r_c_eff(L) +- se of the sizes ``L`` under one scaling form of
    :data:`MEANS_FORMS` (``nu``: the exponent of "shift" and "correction"), weighted by 1/se^2
    (:func:`weighted_fit`) or unweighted (:func:`unweighted_fit`). The chi^2 against the SEs is given for
    both (the test of the form: its p = P(chi^2_dof >= chi^2)). Cost O(iterations x n_L).

    Returns
    -------
    dict
        form, weighted, sizes, r_c, r_c_ci (None without a degree of freedom), dof, chi2 (against se),
        p_chi2 (None without a dof), x (the free form's exponent, else 1/nu).
    """
    from scipy import stats

    L, y, se = (np.asarray(v, dtype=float) for v in (L, y, se))
    if form == "shift":
        def f(L, rc, a):
            return rc + a * L ** (-1.0 / nu)
        p0, bounds = [y[-1], 0.0], (-np.inf, np.inf)
    elif form == "correction":
        def f(L, rc, a, b):
            return rc + a * L ** (-1.0 / nu) + b * L ** (-2.0 / nu)
        p0, bounds = [y[-1], 0.0, 0.0], (-np.inf, np.inf)
    elif form == "free":
        def f(L, rc, a, x):
            return rc + a * L ** (-x)
        p0, bounds = [y[-1], (y[0] - y[-1]) * L[0] ** 0.75, 0.75], ([-np.inf, -np.inf, 0.05], [np.inf, np.inf, 5.0])
    else:
        raise ValueError(f"means_fit: unknown form {form!r} (known: {', '.join(MEANS_FORMS)})")
    w = weighted_fit(f, L, y, se, p0, bounds, conf) if weighted else unweighted_fit(f, L, y, p0, bounds, conf)
    p, dof = w["p"], w["dof"]
    chi2 = float(np.sum(((f(L, *p) - y) / se) ** 2))
    ok = dof > 0 and np.isfinite(w["half"][0])
    return dict(form=form, weighted=bool(weighted), sizes=[float(v) for v in L], r_c=float(p[0]),
                r_c_ci=[float(p[0] - w["half"][0]), float(p[0] + w["half"][0])] if ok else None, dof=int(dof),
                chi2=chi2, p_chi2=float(stats.chi2.sf(chi2, dof)) if dof > 0 else None,
                x=float(p[2]) if form == "free" else (1.0 / nu))


def power_law_fit(L, y, se, omega=0.0, conf=0.95, p_bounds=(-5.0, 5.0)):
    """The exponent p of y(L) = c L^p (1 + d L^(-omega)), weighted by 1/se^2 (:func:`weighted_fit`).

    The finite-size forms of the exponents: the width Delta(L) ~ L^(-1/nu) and the peak S_max(L) ~
    L^(gamma/nu), with the leading correction to scaling of exponent omega (2D percolation: omega = 3/2,
    Ziff, Phys. Rev. E 83, 020107 (2011)). Cost O(iterations x n_L).

    Parameters
    ----------
    L, y, se : array_like
        Sizes, values and their standard errors (se > 0).
    omega : float or None
        0: no correction (y = c L^p, two parameters); > 0: the correction's exponent, held; None: free
        (0.1 <= omega <= 6; four parameters).
    conf : float
        Level of the intervals (Student's t with n_L - n_parameters dof).
    p_bounds : (float, float)
        The range searched for p.

    Returns
    -------
    dict
        form, sizes, p, p_se, p_ci (None without a degree of freedom), c, d, omega, omega_ci (free omega
        only), dof, chi2 (against se), chi2_per_dof and p_chi2 = P(chi^2_dof >= chi2) (None without a dof).
        The start is the power law through the end sizes, so the same inputs give the same fit.
    """
    from scipy import stats

    L, y, se = (np.asarray(v, dtype=float) for v in (L, y, se))
    p0 = float(np.log(y[-1] / y[0]) / np.log(L[-1] / L[0]))
    p0 = min(max(p0, p_bounds[0] + 1e-9), p_bounds[1] - 1e-9)
    c0 = float(y[-1] * L[-1] ** (-p0))
    lo, hi = [0.0, p_bounds[0]], [np.inf, p_bounds[1]]
    if omega is None:
        def f(L, c, p, d, om):
            return c * L ** p * (1.0 + d * L ** (-om))
        start, lo, hi = [c0, p0, 0.0, 1.0], lo + [-np.inf, 0.1], hi + [np.inf, 6.0]
        form = "c L^p (1 + d L^(-omega)), omega free"
    elif omega == 0:
        def f(L, c, p):
            return c * L ** p
        start, form = [c0, p0], "c L^p"
    else:
        def f(L, c, p, d):
            return c * L ** p * (1.0 + d * L ** (-omega))
        start, lo, hi = [c0, p0, 0.0], lo + [-np.inf], hi + [np.inf]
        form = f"c L^p (1 + d L^(-omega)), omega = {omega:g}"
    w = weighted_fit(f, L, y, se, start, (lo, hi), conf)
    p, half, dof = w["p"], w["half"], w["dof"]
    ok = dof > 0 and np.isfinite(half[1])
    return dict(form=form, sizes=[float(v) for v in L], p=float(p[1]), p_se=float(w["se"][1]),
                p_ci=[float(p[1] - half[1]), float(p[1] + half[1])] if ok else None, c=float(p[0]),
                d=float(p[2]) if len(p) > 2 else 0.0,
                omega=float(p[3]) if omega is None else float(omega),
                omega_ci=[float(p[3] - half[3]), float(p[3] + half[3])] if omega is None and ok else None,
                dof=int(dof), chi2=w["chi2"], chi2_per_dof=w["chi2_per_dof"],
                p_chi2=float(stats.chi2.sf(w["chi2"], dof)) if dof > 0 else None)


def local_exponents(L, y, se):
    """Pair-by-pair exponents p_i = log(y_(i+1) / y_i) / log(L_(i+1) / L_i) of consecutive sizes, with the
    standard error sqrt((se_i / y_i)^2 + (se_(i+1) / y_(i+1))^2) / log(L_(i+1) / L_i) (independent sizes,
    first order). O(n_L).

    Returns
    -------
    list of dict
        sizes (the pair), p, p_se.
    """
    L, y, se = (np.asarray(v, dtype=float) for v in (L, y, se))
    out = []
    for i in range(len(L) - 1):
        lr = math.log(L[i + 1] / L[i])
        out.append(dict(sizes=[float(L[i]), float(L[i + 1])], p=math.log(y[i + 1] / y[i]) / lr,
                        p_se=math.hypot(se[i] / y[i], se[i + 1] / y[i + 1]) / lr))
    return out


def plateau_peak(r, curve):
    """(r, value) of the maximum of ``curve`` on the grid ``r``, NaN entries ignored; where the maximum is a
    plateau of equal values, its middle grid point. (NaN, NaN) when no value is finite. O(n_r)."""
    curve = np.asarray(curve, dtype=np.float64)
    if not np.isfinite(curve).any():
        return float("nan"), float("nan")
    m = np.nanmax(curve)
    i0 = int(np.nanargmax(curve))
    i1 = i0
    while i1 + 1 < len(curve) and curve[i1 + 1] == m:
        i1 += 1
    return float(r[(i0 + i1) // 2]), float(m)


def parabola_peak(r, y):
    """The height of the parabola through the grid maximum of ``y`` and its two neighbours (the grid maximum
    itself at an end of the grid or where the three points do not bend down). O(n_r)."""
    y = np.asarray(y, dtype=float)
    i = int(np.nanargmax(y))
    if i == 0 or i == len(y) - 1 or not np.isfinite(y[i - 1:i + 2]).all():
        return float(y[i])
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    den = y0 - 2.0 * y1 + y2
    if den >= 0:
        return float(y1)
    d = 0.5 * (y0 - y2) / den
    return float(y1 - 0.25 * (y0 - y2) * d)


def pooled_peak(r, num, den):
    """The peak of a pooled ratio curve, S(r) = sum num / sum den over the rows (states) of ``num`` and ``den``.

    A column with a NaN or a zero denominator sum is NaN (a state without the sums at that r leaves the
    pooled value undefined); the peak is :func:`plateau_peak`'s. O(n_states n_r).

    Returns
    -------
    r_peak : float
        The r of the maximum (NaN when no value is finite).
    S : (n_r,) float
        The pooled curve.
    """
    with np.errstate(all="ignore"):
        S = np.asarray(num, dtype=float).sum(axis=0) / np.asarray(den, dtype=float).sum(axis=0)
    S = np.where(np.isfinite(S), S, np.nan)
    return plateau_peak(r, S)[0], S
