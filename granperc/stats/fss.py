"""Finite-size scaling of linearity percolation (SPEC section 4, "Critical linearity and exponents").

From ensembles at several system sizes L (Krishnaraj & Nott, PRL 124,
198002 (2020), Fig. 2 and its supplemental material):

Estimators (per L, ``docs/fss.md``)
    Each configuration has a spanning linearity r_span (the largest r at
    which it percolates, :class:`granperc.analysis.percolation.Percolation`), so
    P(r) = Prob(r_span >= r) = 1 - CDF(r). The effective critical
    linearity r_c_eff(L) is the **mean** of the r_span distribution over
    configurations and the width Delta(L) its **standard deviation**
    (ddof = 1); standard errors sd/sqrt(n) and sd/sqrt(2(n-1)) (normal
    approximation). As a cross-check, an error-function fit
    P(r) = erfc((r - r_c_erf) / (sqrt(2) Delta_erf)) / 2 (least squares
    on the r grid) gives r_c_erf and Delta_erf; for normally distributed
    r_span the two agree. Configurations that do not percolate even at
    r = 0 count in P but have no r_span; they are counted (``n_nonperc``)
    and left out of the moments.

Exponents
    * ``log Delta = c - (1/nu) log L``: ordinary least squares over the
      sizes; 1/nu with a 95 % confidence interval from the t distribution
      with n_L - 2 degrees of freedom; nu = 1 / (1/nu), its CI the image
      of the 1/nu interval.
    * ``r_c_eff(L) = r_c + a L^(-1/nu)`` at the fitted nu: least squares
      in x = L^(-1/nu); r_c is the intercept, CI from the t distribution
      (this interval ignores the uncertainty of nu; the bootstrap below
      includes it).
    * ``S_max(L) ~ L^(gamma/nu)`` with S_max(L) the peak over r of the
      mean cluster size curve S(r): log-log slope with its t interval.
    * Optional bootstrap (``n_boot > 0``): configurations are resampled
      with replacement within each L, the whole regression is redone, and
      percentile 95 % intervals of nu and r_c are reported.
    * Degenerate resamples: a resample in which some size has fewer than 2
      distinct r_span values (width 0) or a non-finite width, or whose
      regression fails (1/nu <= 0, L^(-1/nu) not separating the sizes), is
      counted (``n_boot_degenerate``) and left out, never passed to a log.
      The percentile intervals use the other resamples; when more than
      half are degenerate they are NaN. Either case is reported once
      (:class:`DegenerateBootstrapWarning`, ``bootstrap_note``).

Ensemble size
    A size L with fewer configurations than the measured minimum
    at its width Delta(L) (:func:`granperc.stats.ensemble_size.min_configurations`, see
    ``docs/ensemble-size.md``) gets one
    :class:`~granperc.stats.ensemble_size.EnsembleSizeWarning` naming L, its
    count and the minimum (:attr:`FiniteSizeScaling.size_warnings`); the
    result is still computed. A size whose percolating configurations all
    have the same r_span (width 0) is refused with a :class:`GranpercError`
    naming L (its ``size`` attribute holds L).

With three sizes there is one residual degree of freedom (t_0.975 = 12.7),
so the regression intervals are honest but wide; with two sizes they are
undefined (NaN). Cost: O(n_L + sum n) per fit, O(n_boot sum n) bootstrap.
"""

from __future__ import annotations

import math
import os
import warnings
from typing import Optional, Sequence

import numpy as np

from ..analysis._compute import Compute, Result
from .ensemble_size import min_configurations, warn_small_ensembles
from ..errors import GranpercError
from .fits import erf_fit, linear_fit, plateau_peak  # noqa: F401  (importable from here too)

__all__ = ["FiniteSizeScaling", "DegenerateBootstrapWarning", "linear_fit", "erf_fit", "load_size_dir", "system_kind",
           "collapse"]


class DegenerateBootstrapWarning(UserWarning):
    """Some bootstrap resamples of :class:`FiniteSizeScaling` were degenerate (counted and left out)."""


def _size_error(L, msg) -> GranpercError:
    """A GranpercError about one system size L, with L in its ``size`` attribute (the CLI names the input)."""
    exc = GranpercError(msg)
    exc.size = float(L)
    return exc


def percolation_probability(r_span, r, n_nonperc=0):
    """P(r) of an ensemble: the fraction of its configurations with r_span >= r (SPEC section 4).

    ``r_span``: one value per configuration, NaN for one that never percolates; ``n_nonperc`` more
    configurations that never percolate and are not in ``r_span``. Returns (n_r,) float. O(n_r x n).
    """
    rs = np.asarray(r_span, dtype=np.float64)
    c = rs[np.isfinite(rs)]
    r = np.asarray(r, dtype=np.float64)
    return np.count_nonzero(c[None, :] >= r[:, None] - 1e-9, axis=1) / float(len(rs) + n_nonperc)


def group_means(values, groups):
    """The NaN-ignoring mean over the rows of each group, groups in order of first appearance.

    ``values`` (n_rows, ...) float, ``groups`` (n_rows,) hashable labels; returns (n_groups, ...). A group
    whose entries are all NaN gives NaN there (no warning). O(n_rows)."""
    v = np.asarray(values, dtype=np.float64)
    keys = {}
    lab = np.array([keys.setdefault(k, len(keys)) for k in groups])
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.array([np.nanmean(v[lab == i], axis=0) for i in range(len(keys))])


def peak_linearity(r, curves, groups=None, n_boot=1000, conf=0.95, seed=0):
    """The linearity of the maximum of an ensemble-mean curve, with a bootstrap interval over configurations.

    The estimator of the critical linearity of anisotropic systems (SPEC
    section 4, "mean cluster force Fbar_n(r)"; Krishnaraj & Nott, PRL 124,
    198002 (2020), Fig. 3): r* = argmax_r of the mean over configurations
    of the per-configuration curves (Fbar_n(r), or S(r)). Where the maximum
    is a plateau of equal values on the grid (curves built from a finite
    set of triplet linearities are step functions of r), r* is its middle
    grid point.

    Interval: the configurations (or the groups of rows, ``groups``: e.g.
    the several steady-state states of one sheared run, which are not
    independent) are resampled with replacement ``n_boot`` times; r* of each
    resampled mean curve; the percentile interval at ``conf``. Seeded: the
    same input gives the same interval. Cost O(n_boot n_rows n_r).

    Parameters
    ----------
    r : (n_r,) float
        Linearity grid.
    curves : (n_rows, n_r) float
        One curve per row (state); NaN where undefined (a NaN entry is left
        out of that column's mean; a column NaN in every row is never the peak).
    groups : (n_rows,) hashable, optional
        Rows of one group are averaged first and resampled together.
    n_boot : int
        Bootstrap resamples (0: no interval).
    conf : float
        Confidence level of the interval.
    seed : int
        Seed of the resampling.

    Returns
    -------
    dict
        ``r_peak``, ``value`` (the mean curve's maximum), ``ci`` ([lo, hi];
        NaN with fewer than 2 groups or ``n_boot = 0``), ``n_groups``,
        ``n_rows``, ``boot`` (the resampled r*, an array).

    Raises
    ------
    GranpercError
        On shapes that do not match or a mean curve without a finite value.
    """
    r = np.asarray(r, dtype=np.float64)
    c = np.atleast_2d(np.asarray(curves, dtype=np.float64))
    if r.ndim != 1 or c.shape[1] != len(r) or c.shape[0] == 0:
        raise GranpercError(f"peak: curves of shape {c.shape} on a grid of {len(r)} values")
    if groups is None:
        g = c
    else:
        groups = list(groups)
        if len(groups) != c.shape[0]:
            raise GranpercError(f"peak: {len(groups)} group labels for {c.shape[0]} curves")
        g = group_means(c, groups)

    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        r_peak, value = plateau_peak(r, np.nanmean(g, axis=0))
        if not math.isfinite(r_peak):
            raise GranpercError("peak: the mean curve has no finite value")
        n = len(g)
        boot = np.full(int(n_boot) if n >= 2 else 0, np.nan)
        rng = np.random.default_rng(seed)
        for b in range(len(boot)):
            boot[b] = plateau_peak(r, np.nanmean(g[rng.integers(0, n, n)], axis=0))[0]
    ok = boot[np.isfinite(boot)]
    if len(ok):
        a = (1.0 - conf) / 2.0
        ci = [float(np.quantile(ok, a)), float(np.quantile(ok, 1.0 - a))]
    else:
        ci = [float("nan"), float("nan")]
    return {"r_peak": r_peak, "value": value, "ci": ci, "n_groups": n, "n_rows": int(c.shape[0]), "boot": boot}


def collapse(r, curves, sizes, r_c, nu, y_exponent=0.0):
    """Data-collapse coordinates: x = (r - r_c) L^(1/nu), y = curve * L^(-y_exponent).

    Returns a list of (x, y) arrays, one per size (y_exponent = gamma/nu for S).
    """
    r = np.asarray(r, dtype=np.float64)
    out = []
    for L, y in zip(sizes, curves):
        out.append(((r - r_c) * float(L) ** (1.0 / nu), np.asarray(y, dtype=np.float64) * float(L) ** (-y_exponent)))
    return out


class FiniteSizeScaling(Compute):
    """Critical linearity r_c and exponents nu, gamma/nu from ensembles at several sizes.

    Parameters
    ----------
    conf : float
        Confidence level of the intervals (default 0.95).
    n_boot : int
        Bootstrap resamples over configurations (0: none).
    seed : int
        Seed of the bootstrap.
    min_configurations : int, optional
        Sizes with fewer configurations (percolating or not) get an
        :class:`~granperc.stats.ensemble_size.EnsembleSizeWarning`. Default
        (None): the measured minimum at each size's width Delta,
        :func:`granperc.stats.ensemble_size.min_configurations` (Delta); an
        integer: that fixed minimum; 0 disables.
    progress : bool or None
        Progress bar of the bootstrap on stderr (granperc.progress; False: none).

    Results (properties, after :meth:`compute`; reading one before raises
    :class:`~granperc.analysis._compute.NotComputedError`) are listed below.
    """

    table = Result("pandas.DataFrame: one row per size: L, n, n_nonperc, r_c_eff, r_c_eff_se, Delta, "
                   "Delta_se, r_c_erf, Delta_erf, S_max, r_S_max.")
    sizes = Result("(n_L,) float: the system sizes L, increasing.")
    r = Result("(n_r,) float or None: grid of the P and S curves (None when not given).")
    P = Result("list of (n_r,) float or None: P(r) per size (given, or from r_span on r).")
    S = Result("list of (n_r,) float or None: S(r) per size, as given.")
    inv_nu = Result("float: 1/nu (from log Delta vs log L).")
    inv_nu_ci = Result("[lo, hi]: confidence interval of 1/nu.")
    nu = Result("float: nu = 1/(1/nu).")
    nu_ci = Result("[lo, hi]: confidence interval of nu (the image of the 1/nu interval).")
    r_c = Result("float: critical linearity (intercept of r_c_eff vs L^(-1/nu)).")
    r_c_ci = Result("[lo, hi]: confidence interval of r_c.")
    r_c_se = Result("float: standard error of r_c (the intercept).")
    a = Result("float: slope of r_c_eff vs L^(-1/nu).")
    dof = Result("int: residual degrees of freedom of the r_c regression.")
    gamma_over_nu = Result("float: gamma/nu from the peak of S(r) vs L (NaN without S curves).")
    gamma_over_nu_ci = Result("[lo, hi]: confidence interval of gamma/nu.")
    nu_ci_boot = Result("[lo, hi]: bootstrap percentile interval of nu over the non-degenerate resamples "
                        "(NaN without bootstrap, or when more than half are degenerate).")
    r_c_ci_boot = Result("[lo, hi]: bootstrap percentile interval of r_c (as nu_ci_boot).")
    n_boot_degenerate = Result("int: bootstrap resamples left out: some size with fewer than 2 distinct r_span "
                               "values (width 0) or a non-finite width, or a failed regression "
                               "(0 without bootstrap).")
    n_boot_degenerate_by_reason = Result('dict: the same count split into "width_0" and "regression".')
    bootstrap_note = Result('str: how many resamples were degenerate and what the intervals use ("" when '
                            "none; also issued as DegenerateBootstrapWarning).")
    size_warnings = Result("list of str: one message per size below min_configurations (also issued as "
                           "EnsembleSizeWarning).")

    def __init__(self, conf: float = 0.95, n_boot: int = 0, seed: int = 0,
                 min_configurations: Optional[int] = None, progress=None):
        if min_configurations is not None and (
                isinstance(min_configurations, bool) or not isinstance(min_configurations, (int, np.integer))
                or min_configurations < 0):
            raise GranpercError(f"min_configurations: must be an integer >= 0 or None, got {min_configurations!r}")
        self.min_configurations = None if min_configurations is None else int(min_configurations)
        if not (0.0 < float(conf) < 1.0):
            raise GranpercError(f"conf: must lie in (0, 1), got {conf}")
        if int(n_boot) < 0:
            raise GranpercError(f"n_boot: must be >= 0, got {n_boot}")
        self.conf = float(conf)
        self.n_boot = int(n_boot)
        self.seed = int(seed)
        self.progress = progress

    # ----------------------------------------------------------------- core
    @staticmethod
    def _moments(rs):
        n = len(rs)
        mean = float(np.mean(rs)) if n else float("nan")
        sd = float(np.std(rs, ddof=1)) if n > 1 else float("nan")
        return mean, sd

    def _regress(self, sizes, rc_eff, delta):
        """Fits of log Delta vs log L and r_c_eff vs L^(-1/nu); ``delta`` must be finite and > 0."""
        lf = linear_fit(np.log(sizes), np.log(delta), self.conf)
        inv_nu = -lf["slope"]
        inv_ci = sorted([-lf["slope_ci"][1], -lf["slope_ci"][0]])
        if not inv_nu > 0:
            widths = ", ".join(f"{d:.3g} at L = {L:g}" for L, d in zip(sizes, delta))
            raise GranpercError(f"fss: the width Delta(L) does not shrink with L (Delta = {widths}; fitted "
                                f"1/nu = {inv_nu:.3g}); finite-size scaling needs more configurations or larger sizes")
        with np.errstate(under="ignore", over="ignore"):
            x = np.asarray(sizes, dtype=np.float64) ** (-inv_nu)
        # L^(-1/nu) and L^(1/nu) (the collapse) must be finite, and the sizes distinct in x
        if not (np.all(x > 1e-300) and np.all(np.isfinite(x)) and np.ptp(x) > 0):
            raise GranpercError(f"fss: the fitted 1/nu = {inv_nu:.3g} is too large for L^(-1/nu) to separate "
                                "the sizes; finite-size scaling needs more configurations or larger sizes")
        lr = linear_fit(x, rc_eff, self.conf)
        return inv_nu, inv_ci, lr

    def compute(self, sizes: Sequence[float], r_span: Sequence, r=None, P=None, S=None,
                n_nonperc: Optional[Sequence[int]] = None) -> "FiniteSizeScaling":
        """Run the scaling analysis; return self.

        Parameters
        ----------
        sizes : (n_L,) float
            System sizes L (distinct, > 0).
        r_span : sequence of 1D arrays
            Spanning linearities of the configurations at each size (NaN
            entries are dropped and counted as non-percolating).
        r : (n_r,) float, optional
            Grid of the P and S curves.
        P, S : sequences of (n_r,) arrays, optional
            Percolation probability and mean cluster size per size. P is
            computed from r_span on ``r`` when not given (needs ``r``).
        n_nonperc : sequence of int, optional
            Extra non-percolating configurations per size (not in r_span).
        """
        self._clear_results()
        sizes = np.asarray(sizes, dtype=np.float64).reshape(-1)
        if len(sizes) != len(r_span):
            raise GranpercError(f"fss: {len(sizes)} sizes but {len(r_span)} r_span sets")
        if len(sizes) < 2:
            raise GranpercError("fss: need ensembles at 2 or more system sizes (3 or more for confidence intervals)")
        if np.any(~np.isfinite(sizes)) or np.any(sizes <= 0) or len(np.unique(sizes)) != len(sizes):
            raise GranpercError(f"fss: sizes must be distinct positive numbers, got {sizes.tolist()}")
        order = np.argsort(sizes)
        sizes = sizes[order]
        spans = [np.asarray(r_span[k], dtype=np.float64).reshape(-1) for k in order]
        extra = np.zeros(len(sizes), dtype=int) if n_nonperc is None else np.asarray(n_nonperc, dtype=int)[order]
        clean = [s[np.isfinite(s)] for s in spans]
        for L, s in zip(sizes, clean):
            if len(s) < 2:
                raise _size_error(L, f"fss: size L={L:g} has {len(s)} percolating configuration(s); "
                                     "need at least 2 for a width")
            if np.ptp(s) == 0:
                raise _size_error(L, f"fss: size L={L:g} has width Delta = 0: its {len(s)} percolating "
                                     f"configurations all have r_span = {s[0]:.6g}; need at least 2 distinct "
                                     "values")
        self.r = None if r is None else np.asarray(r, dtype=np.float64)
        if P is not None:
            P = [np.asarray(P[k], dtype=np.float64) for k in order]
        elif self.r is not None:
            # P(r) = fraction of all configurations (non-percolating included) with r <= r_span
            P = [percolation_probability(s, self.r, e) for s, e in zip(spans, extra)]
        S = None if S is None else [np.asarray(S[k], dtype=np.float64) for k in order]
        self.sizes, self.P, self.S = sizes, P, S

        rows = []
        for k, (L, s) in enumerate(zip(sizes, clean)):
            mean, sd = self._moments(s)
            n = len(s)
            rc_erf, d_erf = erf_fit(self.r, P[k]) if (P is not None and self.r is not None) else (np.nan, np.nan)
            if S is not None and self.r is not None and np.any(np.isfinite(S[k])):
                i = int(np.nanargmax(S[k]))
                s_max, r_s = float(S[k][i]), float(self.r[i])
            else:
                s_max, r_s = float("nan"), float("nan")
            rows.append({
                "L": float(L), "n": n, "n_nonperc": int(len(spans[k]) - n + extra[k]),
                "r_c_eff": mean, "r_c_eff_se": sd / math.sqrt(n), "Delta": sd,
                "Delta_se": sd / math.sqrt(2.0 * (n - 1)), "r_c_erf": rc_erf, "Delta_erf": d_erf,
                "S_max": s_max, "r_S_max": r_s,
            })
        import pandas as pd

        self.table = pd.DataFrame(rows)
        counts = [len(spans[k]) + int(extra[k]) for k in range(len(sizes))]
        self.size_warnings = warn_small_ensembles(sizes, counts, self.table["Delta"].to_numpy(),
                                                  self.min_configurations)
        inv_nu, inv_ci, lr = self._regress(sizes, self.table["r_c_eff"].to_numpy(), self.table["Delta"].to_numpy())
        self.inv_nu, self.inv_nu_ci = inv_nu, inv_ci
        self.nu = 1.0 / inv_nu
        lo, hi = inv_ci
        self.nu_ci = [1.0 / hi if hi > 0 else float("nan"), 1.0 / lo if lo > 0 else float("inf")] \
            if np.isfinite(lo) else [float("nan"), float("nan")]
        self.r_c, self.r_c_ci, self.a = lr["intercept"], lr["intercept_ci"], lr["slope"]
        self.r_c_se = lr["intercept_se"]
        self.dof = lr["dof"]

        smax = self.table["S_max"].to_numpy()
        if np.count_nonzero(np.isfinite(smax) & (smax > 0)) >= 2:
            good = np.isfinite(smax) & (smax > 0)
            g = linear_fit(np.log(sizes[good]), np.log(smax[good]), self.conf)
            self.gamma_over_nu, self.gamma_over_nu_ci = g["slope"], g["slope_ci"]
        else:
            self.gamma_over_nu, self.gamma_over_nu_ci = float("nan"), [float("nan"), float("nan")]

        self._bootstrap(sizes, clean)
        return self

    def _bootstrap(self, sizes, clean):
        """Percentile intervals of nu and r_c over resamples; degenerate resamples counted and left out.

        A resample is degenerate when some size has fewer than 2 distinct
        r_span values (width 0) or a non-finite width, or when
        :meth:`_regress` refuses it or gives a non-finite nu or r_c. The
        intervals use the other resamples, and are NaN when more than half
        are degenerate. Sets ``nu_ci_boot``, ``r_c_ci_boot``,
        ``n_boot_degenerate`` and ``bootstrap_note`` (issued once as a
        :class:`DegenerateBootstrapWarning` when not empty).
        """
        nan2 = [float("nan"), float("nan")]
        self.nu_ci_boot, self.r_c_ci_boot = list(nan2), list(nan2)
        self.n_boot_degenerate, self.bootstrap_note = 0, ""
        self.n_boot_degenerate_by_reason = {"width_0": 0, "regression": 0}
        if not self.n_boot:
            return
        from ..progress import progress_bar

        rng = np.random.default_rng(self.seed)
        nus, rcs = [], []
        n_width = n_fit = 0
        bar = progress_bar(self.n_boot, desc="fss bootstrap", enabled=self.progress, unit="resample")
        for _ in range(self.n_boot):
            bar.update()
            rc_b, d_b = [], []
            flat = False
            for s in clean:
                b = s[rng.integers(0, len(s), len(s))]
                m, sd = self._moments(b)
                # fewer than 2 distinct values: width 0 (the moments may still round to a tiny sd)
                if np.ptp(b) == 0 or not (math.isfinite(sd) and sd > 0):
                    flat = True
                rc_b.append(m)
                d_b.append(sd)
            if flat:
                n_width += 1
                continue
            try:
                i_b, _, l_b = self._regress(sizes, np.array(rc_b), np.array(d_b))
            except GranpercError:
                n_fit += 1
                continue
            if not (math.isfinite(1.0 / i_b) and math.isfinite(l_b["intercept"])):
                n_fit += 1
                continue
            nus.append(1.0 / i_b)
            rcs.append(l_b["intercept"])
        bar.close()
        n_bad = n_width + n_fit
        self.n_boot_degenerate = n_bad
        self.n_boot_degenerate_by_reason = {"width_0": n_width, "regression": n_fit}
        if n_bad == 0:
            q = [50 * (1 - self.conf), 50 * (1 + self.conf)]
            self.nu_ci_boot = np.percentile(nus, q).tolist()
            self.r_c_ci_boot = np.percentile(rcs, q).tolist()
            return
        why = (f"{n_bad} of {self.n_boot} bootstrap resamples were degenerate ({n_width} with a size of fewer "
               f"than 2 distinct r_span values, width 0; {n_fit} where the regression failed, e.g. Delta not "
               "shrinking with L)")
        if 2 * n_bad > self.n_boot:
            self.bootstrap_note = (f"{why}: more than half, so the bootstrap intervals are not given (NaN); "
                                   "more configurations per size are needed")
        else:
            q = [50 * (1 - self.conf), 50 * (1 + self.conf)]
            self.nu_ci_boot = np.percentile(nus, q).tolist()
            self.r_c_ci_boot = np.percentile(rcs, q).tolist()
            self.bootstrap_note = (f"{why}; the bootstrap intervals use the other "
                                   f"{self.n_boot - n_bad}")
        warnings.warn(self.bootstrap_note, DegenerateBootstrapWarning, stacklevel=3)

    # -------------------------------------------------------------- results
    def compute_dirs(self, dirs) -> "FiniteSizeScaling":
        """Run :meth:`compute` on result directories of ``granperc analyze``/``rgg``, one per size; return self.

        Each directory is read through :func:`load_size_dir`; they must be of
        one kind of system (:func:`system_kind`: states, or random geometric
        graphs of one density and mean degree), and have distinct L and one
        r grid. An error about one size names that size's
        directory, any other error all of them.
        """
        data = [load_size_dir(d) for d in dirs]
        kinds = {}
        for d in data:
            kinds.setdefault(d["kind"], []).append(d["path"])
        if len(kinds) > 1:
            shown = "; ".join(f"{', '.join(paths)}: {kind}" for kind, paths in kinds.items())
            raise GranpercError(f"cannot fit different kinds of system together ({shown}); give directories of "
                                "one kind of system, one per size")
        sizes = [d["L"] for d in data]
        if len(set(sizes)) != len(sizes):
            raise GranpercError(f"two input directories have the same system size L (sizes: {sizes})")
        r = data[0]["r"]
        for d in data[1:]:
            if len(d["r"]) != len(r) or not np.allclose(d["r"], r):
                raise GranpercError(f"{d['path']}: its r grid differs from that of {data[0]['path']}")
        S = [d["S"] for d in data] if all(d["S"] is not None for d in data) else None
        try:
            self.compute(sizes, [d["r_span"] for d in data], r=r, P=[d["P"] for d in data], S=S)
        except GranpercError as exc:
            where = {d["L"]: d["path"] for d in data}.get(getattr(exc, "size", None))
            raise GranpercError(f"{where or ', '.join(d['path'] for d in data)}: {exc}") from None
        self.inputs = [d["path"] for d in data]
        return self

    def save(self, outdir, inputs=()) -> list:
        """Write fss.json, fss_table.csv, the P and collapse figures and run.json into ``outdir``.

        ``inputs``: the result directories (their run.json and rspan.csv go
        into the provenance record). Returns the figure names.
        """
        import json

        from .. import plot
        from ..provenance import write_run_json

        res = self.to_dict()
        res["inputs"] = [os.fspath(d) for d in inputs]
        with open(os.path.join(outdir, "fss.json"), "w") as fh:
            json.dump(res, fh, indent=2)
            fh.write("\n")
        self.table.to_csv(os.path.join(outdir, "fss_table.csv"), index=False)
        figures = []
        ax = None
        for L, P in zip(self.sizes, self.P):
            ax = plot.plot_curve(self.r, P, ax=ax, label=f"L = {L:g}", ylabel="percolation probability P")
        plot.savefig(ax, os.path.join(outdir, "P_vs_r.png"))
        figures.append("P_vs_r.png")
        cp = self.collapse_P()
        xs = np.concatenate([x[(y > 0.005) & (y < 0.995) & np.isfinite(x)] for x, y in cp])
        xlim = None
        if len(xs) and np.ptp(xs) > 0:
            pad = 0.5 * np.ptp(xs)
            xlim = (float(xs.min() - pad), float(xs.max() + pad))
        plot.savefig(plot.plot_collapse(cp, self.sizes, ylabel="P", xlim=xlim), os.path.join(outdir, "collapse_P.png"))
        figures.append("collapse_P.png")
        if self.S is not None and np.isfinite(self.gamma_over_nu):
            plot.savefig(plot.plot_collapse(self.collapse_S(), self.sizes, ylabel=r"$S\,L^{-\gamma/\nu}$",
                                            logy=True), os.path.join(outdir, "collapse_S.png"))
            figures.append("collapse_S.png")
        files = [os.path.join(d, f) for d in inputs for f in ("run.json", "rspan.csv")]
        write_run_json(outdir, files, figures=figures, sizes=sorted(float(L) for L in self.sizes))
        return figures

    def collapse_P(self):
        """Collapse of P: list of (x, y) per size, x = (r - r_c) L^(1/nu)."""
        if self.P is None or self.r is None:
            raise GranpercError("fss: no P(r) curves to collapse")
        return collapse(self.r, self.P, self.sizes, self.r_c, self.nu)

    def collapse_S(self):
        """Collapse of S: list of (x, y) per size, y = S L^(-gamma/nu)."""
        if self.S is None or self.r is None or not np.isfinite(self.gamma_over_nu):
            raise GranpercError("fss: no S(r) curves (or no gamma/nu) to collapse")
        return collapse(self.r, self.S, self.sizes, self.r_c, self.nu, self.gamma_over_nu)

    def to_dict(self) -> dict:
        """JSON-ready results (the ``fss.json`` of ``granperc fss``)."""
        def f(v):
            v = float(v)
            return v if math.isfinite(v) else None

        return {
            "r_c": f(self.r_c), "r_c_ci": [f(v) for v in self.r_c_ci],
            "nu": f(self.nu), "nu_ci": [f(v) for v in self.nu_ci],
            "inv_nu": f(self.inv_nu), "inv_nu_ci": [f(v) for v in self.inv_nu_ci],
            "a": f(self.a), "gamma_over_nu": f(self.gamma_over_nu),
            "gamma_over_nu_ci": [f(v) for v in self.gamma_over_nu_ci],
            "nu_ci_bootstrap": [f(v) for v in self.nu_ci_boot],
            "r_c_ci_bootstrap": [f(v) for v in self.r_c_ci_boot],
            "conf": self.conf, "dof": int(self.dof), "n_boot": self.n_boot,
            "n_boot_degenerate": int(self.n_boot_degenerate),
            "n_boot_degenerate_by_reason": dict(self.n_boot_degenerate_by_reason),
            "bootstrap_note": self.bootstrap_note,
            "min_configurations": self.min_configurations if self.min_configurations is not None
            else [min_configurations(d) for d in self.table["Delta"]],
            "size_warnings": list(self.size_warnings),
            "estimator": "r_c_eff = mean of r_span over configurations, Delta = its standard deviation; "
                         "erf fit of P(r) as cross-check (r_c_erf, Delta_erf)",
            "per_L": [{k: (f(v) if isinstance(v, float) else v) for k, v in row.items()}
                      for row in self.table.to_dict(orient="records")],
        }


def system_kind(run: dict) -> str:
    """The kind of system a result directory's ``run.json`` record describes, in words.

    ``granperc rgg`` records the graphs' ``rho`` and ``k_mean``: such a
    directory holds "random geometric graphs (rho R, k_mean K)"; any other
    (``granperc analyze``, ``campaign report``) holds analysed states.
    Directories of different kinds are different systems, whose sizes do
    not make one finite-size scaling.
    """
    if "rho" not in run and "k_mean" not in run:
        return "analysed states (granperc analyze)"

    def num(v):
        try:
            return f"{float(v):g}"
        except (TypeError, ValueError):
            return repr(v)

    return f"random geometric graphs (rho {num(run.get('rho'))}, k_mean {num(run.get('k_mean'))})"


def load_size_dir(path) -> dict:
    """Read one ``granperc analyze``/``rgg`` output directory (one system size).

    Reads through :meth:`granperc.analysis.ensemble.EnsembleAnalysis.load`, the owner
    of those files.

    Returns
    -------
    dict
        ``L`` (from run.json), ``r_span`` (per-state largest r_span over the
        axes; NaN where no axis percolates), ``n_nonperc``, ``r``, ``P``,
        ``S`` (from curves.csv; S may be None), ``path``, ``kind``
        (:func:`system_kind` of its run.json).

    Raises
    ------
    GranpercError
        Missing directory, run.json without ``L``, or missing/malformed CSVs.
    """
    from ..analysis.ensemble import EnsembleAnalysis

    ens = EnsembleAnalysis.load(path)
    cv = ens.curves
    return {"L": ens.L, "path": ens.path, "r_span": ens.r_span_config, "n_nonperc": ens.n_nonperc,
            "r": ens.r, "P": cv["P"].to_numpy(dtype=np.float64),
            "S": cv["S"].to_numpy(dtype=np.float64) if "S" in cv.columns else None,
            "kind": system_kind(ens.run)}
