# -*- coding: utf-8 -*-
"""The numbers of the reproduction's DEM parts from their stored records (docs/reproduction.md, parts 2-4):
summaries, configurations needed, FSS, r_c's model error, r*(L) fits, part 3's trends. Weighted fits are
:func:`granperc.stats.fits.weighted_fit`'s; bootstraps are seeded (:data:`~reproduction_systems.BOOT_SEED`).
"""

from __future__ import annotations

import functools
import os

import numpy as np

from granperc.analysis.ensemble import mean_se
from granperc.stats.fits import pooled_peak, weighted_fit
from granperc.stats.fss import group_means, peak_linearity, percolation_probability
from reproduction_records import load
from reproduction_systems import (BOOT_SEED, KN_PUBLISHED_CHECK, KN_ROW_OF_PUBLISHED, KN_SERIES, MU_FSS, N_BOOT,
                                  N_CONFIG, PART2, PART3, PEAK_GROW_MAX, PEAK_HW_TARGET, PRESSURE_SERIES, RESULTS_OF,
                                  SE_GROW_MAX, SE_TARGET, SIZE_OF, SIZES4, SYSTEMS, pressure_of, spec_of)


def configurations_needed(scene, rec):
    """Configurations system ``scene`` runs to from its records ``rec``, at least its ``n``: part 2 (sd(r_span)
    / :data:`SE_TARGET`)^2 plus its non-percolating and jammed states; part 3 ``n`` plus its jammed states
    (both <= :data:`SE_GROW_MAX` x n); ``peak_grow`` n (hw / :data:`PEAK_HW_TARGET`)^2, hw r*'s bootstrap
    half-width (<= :data:`PEAK_GROW_MAX` x n)."""
    spec = spec_of(scene)
    n0 = spec.get("n", N_CONFIG)
    if spec.get("peak_grow"):
        n, hw = peak_interval(rec)
        hw = round(hw, 9) if np.isfinite(hw) else hw   # a half-width of grid points: 0.02, not 0.02 + 2e-17
        if n < 2 or not np.isfinite(hw) or hw <= PEAK_HW_TARGET:
            return max(n0, n)
        return int(min(max(n0, int(np.ceil(n * (hw / PEAK_HW_TARGET) ** 2))), int(PEAK_GROW_MAX * n0)))
    if not spec.get("jam"):
        return n0
    if spec["part"] == 2:
        rs = _col(rec["configs"])
        ok = rs[np.isfinite(rs)]
        if len(ok) < 2:
            return n0
        need = (int(np.ceil((np.std(ok, ddof=1) / SE_TARGET) ** 2)) + int(np.sum(~np.isfinite(rs)))
                + len(rec["jammed"]))
    else:
        need = n0 + len(rec["jammed"])
    return int(min(max(n0, need), int(SE_GROW_MAX * n0)))


def peak_interval(rec, n_boot=N_BOOT):
    """(configurations, half-width of the 95 % bootstrap interval of r* = argmax Fbar_n) of records ``rec``
    (:func:`granperc.stats.fss.peak_linearity`, seeded as the report's)."""
    pk = peak_linearity(rec["r"], rec["fbar"], groups=rec["groups"], n_boot=n_boot, seed=BOOT_SEED)
    lo, hi = pk["ci"]
    return int(pk["n_groups"]), 0.5 * (float(hi) - float(lo))


def _col(configs, col="r_span"):
    """The column ``col`` of configs.csv rows as floats."""
    return np.array([float(c[col]) for c in configs])


def _line(x, y, se):
    """:func:`granperc.stats.fits.weighted_fit` of y = a + b x (weights 1/se^2) from the unweighted line."""
    return weighted_fit(lambda x, a, b: a + b * x, x, y, se, np.polyfit(x, y, 1)[::-1])


def _fss(n_boot, **kw):
    """:class:`granperc.stats.fss.FiniteSizeScaling` with a seeded bootstrap of ``n_boot``, quiet."""
    from granperc.stats.fss import FiniteSizeScaling
    return FiniteSizeScaling(n_boot=n_boot, seed=BOOT_SEED, progress=False, **kw)


def _mean_se(a):
    """granperc.analysis.ensemble.mean_se over axis 0 of ``a``, for one value per row (1-D) as for curves (2-D)."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        m, se, n = mean_se(a[:, None])
        return m[0], se[0], n[0]
    return mean_se(a)


def summarize_part2(name, rec, n_boot=N_BOOT):
    """Part 2's numbers of one size: :func:`summarize`'s, Delta = sd(r_span), the peak of the pooled
    S(r) = sum s^2 n(s) / sum s n(s), F_c (P_F(F_c) = 1/2: the median of the largest spanning force cut, a
    configuration that never spans below every cut) and r_m(F_c) (the mean over the configurations that span
    at the grid cut nearest F_c); seeded bootstrap intervals over configurations."""
    out = summarize(name, rec, n_boot)
    rs = _col(rec["configs"])
    ok = rs[np.isfinite(rs)]
    out["Delta"] = float(np.std(ok, ddof=1)) if len(ok) > 1 else float("nan")
    out["n_nonperc"] = int(np.sum(~np.isfinite(rs)))
    rng = np.random.default_rng(BOOT_SEED)
    n = len(rs)
    if "s_num" in rec:
        out["r_S_peak"], out["S_pooled"] = pooled_peak(rec["r"], rec["s_num"], rec["s_den"])
        boot = [pooled_peak(rec["r"], rec["s_num"][i], rec["s_den"][i])[0]
                for i in (rng.integers(0, n, n) for _ in range(n_boot))] if n > 1 else []
        out["r_S_peak_ci"] = list(np.quantile(boot, [0.025, 0.975])) if len(boot) else [float("nan")] * 2
    if "r_m" in rec:
        fs = _col(rec["configs"], "F_span")
        fs = np.where(np.isfinite(fs), fs, -np.inf)
        out["F_c"] = float(np.median(fs))
        boot = [float(np.median(fs[rng.integers(0, n, n)])) for _ in range(n_boot)] if n > 1 else []
        out["F_c_ci"] = list(np.quantile(boot, [0.025, 0.975])) if len(boot) else [float("nan")] * 2
        k = int(np.argmin(np.abs(rec["F"] - out["F_c"]))) if np.isfinite(out["F_c"]) else None
        if k is not None:
            v = rec["r_m"][:, k]
            m, se, nn = _mean_se(v[np.isfinite(v)])
            out["r_m_Fc"], out["r_m_Fc_se"], out["r_m_Fc_n"] = float(m), float(se), int(nn)
    return out


def part2_fss(summaries, recs, n_boot=N_BOOT):
    """The FSS of the part 2 sizes (seeded bootstrap) and phi(L), Z(L) = a + b / L (dict); None under 3 sizes."""
    from granperc.errors import GranpercError
    from granperc.stats.fss import linear_fit
    names = [k for k in summaries if k in recs]
    if len(names) < 3:
        return None
    Ls = [float(spec_of(k)["L"]) for k in names]
    r = recs[names[0]]["r"]
    rspan = [_col(recs[k]["configs"]) for k in names]
    S = [summaries[k]["S_pooled"] for k in names]
    try:
        f = _fss(n_boot).compute(Ls, rspan, r=r, S=S)
    except GranpercError as exc:
        return dict(sizes=Ls, error=str(exc))
    out = dict(systems=names, sizes=Ls, r_c=f.r_c, r_c_ci=list(f.r_c_ci), r_c_ci_boot=list(f.r_c_ci_boot), nu=f.nu,
               nu_ci=list(f.nu_ci), nu_ci_boot=list(f.nu_ci_boot), gamma_over_nu=f.gamma_over_nu,
               gamma_over_nu_ci=list(f.gamma_over_nu_ci), a=f.a, P=f.P, r=r, S=S)
    x = [1.0 / L for L in Ls]
    for q in ("phi", "Z"):
        fit = linear_fit(x, [summaries[k][q] for k in names])
        out[q + "_inf"], out[q + "_inf_ci"], out[q + "_b"] = fit["intercept"], fit["intercept_ci"], fit["slope"]
    return out


def extrapolation_fits(summaries):
    """phi and Z of part 2's sizes extrapolated as a + b/L, weights 1/SE^2: {"phi": fit, "Z": fit}, each a dict
    value, ci, chi2, dof, p_chi2; {} under 3 sizes."""
    from scipy import stats
    names = sorted(summaries, key=lambda k: spec_of(k)["L"])
    if len(names) < 3:
        return {}
    x = np.array([1.0 / float(spec_of(k)["L"]) for k in names])
    out = {}
    for q in ("phi", "Z"):
        y = np.array([summaries[k][q] for k in names])
        se = np.array([summaries[k][q + "_se"] for k in names])
        w = _line(x, y, se)
        a, h = float(w["p"][0]), float(w["half"][0])
        out[q] = dict(value=a, ci=[a - h, a + h], chi2=w["chi2"], dof=w["dof"],
                      p_chi2=float(stats.chi2.sf(w["chi2"], w["dof"])))
    return out


def rc_model_error(summaries, recs, fss, n_boot=N_BOOT):
    """Part 2's r_c with its model error (issue 30, C; the rules: the report's text): the FSS over all sizes,
    without the smallest one and two, and ``granperc.stats.fits.means_fit`` of the means, weighted and not.
    Returns a dict fits (label, weighted, sizes, r_c, r_c_ci, r_c_ci_boot, dof, chi2, p_chi2, x, interval,
    acceptable), union_fixed, union_all (with the correction and free fits), nu, sizes, summaries; None
    without an FSS."""
    from granperc.stats.fits import means_fit
    from granperc.errors import GranpercError
    if not fss or "r_c" not in fss:
        return None
    names = [k for k in summaries if k in recs]
    Ls = np.array([float(spec_of(k)["L"]) for k in names])
    order = np.argsort(Ls)
    names, Ls = [names[i] for i in order], Ls[order]
    y, se = (np.array([summaries[k][q] for k in names]) for q in ("r_span", "r_span_se"))
    nu = float(fss["nu"])
    fits = []
    for label, drop in (("FSS, all sizes", 0), ("FSS without the smallest size", 1),
                        ("FSS without the two smallest sizes", 2)):
        sub = names[drop:]
        if len(sub) < 3:
            continue
        rs = [_col(recs[k]["configs"]) for k in sub]
        try:
            f = _fss(n_boot).compute(list(Ls[drop:]), rs)
        except GranpercError:
            continue
        # the FSS's own shift fit is unweighted; its chi^2 against the SEs is that of the same curve
        chi = means_fit(Ls[drop:], y[drop:], se[drop:], "shift", nu=f.nu, weighted=False)
        fits.append(dict(label=label, fixed=True, weighted=False, sizes=list(Ls[drop:]), r_c=float(f.r_c),
                         r_c_ci=[float(v) for v in f.r_c_ci], r_c_ci_boot=[float(v) for v in f.r_c_ci_boot],
                         dof=chi["dof"], chi2=chi["chi2"], p_chi2=chi["p_chi2"], x=1.0 / float(f.nu)))
    for label, form, nu_, fixed in ((f"r_c + a L^(-1/nu), nu = {nu:.3f} (the FSS's)", "shift", nu, True),
                                    ("r_c + a L^(-1/nu), nu = 4/3", "shift", 4.0 / 3.0, True),
                                    (f"r_c + a L^(-1/nu) + b L^(-2/nu), nu = {nu:.3f}", "correction", nu, False),
                                    ("r_c + a L^(-x), x free", "free", None, False)) if len(Ls) >= 3 else ():
        for weighted in (True, False):
            try:
                m = means_fit(Ls, y, se, form, nu=nu_, weighted=weighted)
            except (RuntimeError, ValueError):
                continue
            fits.append(dict(m, label=label, fixed=fixed, r_c_ci_boot=None))
    for f in fits:
        # the interval a fit brings to the union: the FSS's bootstrap (its regression interval has t = 12.7
        # with one residual dof), the regression interval of the fits of the means
        f["interval"] = f["r_c_ci_boot"] if f.get("r_c_ci_boot") else f["r_c_ci"]
        f["acceptable"] = bool(f["interval"] is not None and f["dof"] > 0 and (f["p_chi2"] or 0.0) >= 0.05)

    def union(group):
        ends = [v for f in group if f["acceptable"] for v in f["interval"]]
        return [float(min(ends)), float(max(ends))] if ends else None
    return dict(fits=fits, nu=nu, sizes=list(Ls), union_fixed=union([f for f in fits if f["fixed"]]),
                union_all=union(fits), summaries={k: summaries[k] for k in names})


def summarize(scene, rec, n_boot=N_BOOT):
    """The report's numbers of one system from its records (dict)."""
    pk = peak_linearity(rec["r"], rec["fbar"], groups=rec["groups"], n_boot=n_boot, seed=BOOT_SEED)
    cfg = rec["configs"]
    jobs = [c["job"] for c in cfg]
    out = dict(scene=scene, n_configs=pk["n_groups"], n_states=pk["n_rows"], r_peak=pk["r_peak"], r_peak_ci=pk["ci"],
               fbar_max=pk["value"], cpu_h=rec["meta"].get("cpu_h"), grains=float(np.mean([float(c["grains"]) for c in cfg])),
               jammed=list(rec.get("jammed", [])), target=target_of(scene, rec))
    for name in ("phi", "Z", "r_span"):
        m, se, n = _mean_se(group_means([float(c[name]) for c in cfg], jobs))
        out[name], out[name + "_se"] = float(m), float(se)
    if "pcl" in rec:
        # the orientation order of the clusters at r*: <cos 2 theta> over P_cl (+1 all horizontal, -1 all
        # vertical, 0 isotropic), per configuration, then mean +- SE over configurations
        g = group_means(rec["pcl"], rec["pcl_groups"])
        c2 = np.nansum(g * np.cos(2.0 * np.radians(rec["pcl_theta"]))[None, :], axis=1)
        m, se, _ = _mean_se(c2)
        out.update(pcl_r=rec["pcl_r"], pcl_cos2=float(m), pcl_cos2_se=float(se))
    return out


def profile_table(rec):
    """(z, theta mean, theta SE, sigma mean, sigma SE, configurations) per bin centre over configurations."""
    pr = rec["profiles"]
    zs = sorted({float(p["z"]) for p in pr})
    jobs = list(dict.fromkeys(p["job"] for p in pr))
    th, sg = np.full((len(jobs), len(zs)), np.nan), np.full((len(jobs), len(zs)), np.nan)
    acc = {}
    for p in pr:
        acc.setdefault((jobs.index(p["job"]), zs.index(float(p["z"]))), []).append((float(p["theta"]), float(p["sigma_yz"])))
    for (i, k), vals in acc.items():
        v = np.array(vals)
        with np.errstate(all="ignore"):
            for a, col in ((th, 0), (sg, 1)):
                a[i, k] = np.nanmean(v[:, col]) if np.isfinite(v[:, col]).any() else np.nan
    tm, tse, tn = _mean_se(th)
    sm, sse, _ = _mean_se(sg)
    keep = tn > 0   # bins with wall clusters in some configuration (not the empty wall above the fill)
    return np.array(zs)[keep], tm[keep], tse[keep], sm[keep], sse[keep], tn[keep]


def compute(root=None, n_boot=N_BOOT, systems=SYSTEMS):
    """{name: summary} of every system of ``systems`` with stored records."""
    out = {}
    for scene in systems:
        rec = load(scene, root)
        if rec is not None:
            out[scene] = (summarize_part2 if spec_of(scene)["part"] == 2 else summarize)(scene, rec, n_boot)
    return out


def peak_series(s4, s_sizes, s2=None):
    """{system: [(size, name, summary), ...] by size} of r* for each part 4 system with a size recorded
    (``s4``: at the small default, ``s_sizes``: :data:`SIZES4`) and ``iso2d`` from part 2's ``s2``."""
    out = {}
    for base in SYSTEMS:
        members = {k: o for k, o in SIZES4.items() if o["series"] == base}
        # the small default is the series' first size unless a member of the series runs that size again
        # (with the series' own protocol: uniaxial2d's load-bearing KE)
        own = base in s4 and not any(o["size"] == SIZE_OF[base] for o in members.values())
        rows = [(SIZE_OF[base], base, s4[base])] if own else []
        rows += [(o["size"], k, s_sizes[k]) for k, o in members.items() if k in s_sizes]
        if rows:
            out[base] = sorted(rows, key=lambda t: t[0])
    if s2:
        out["iso2d"] = sorted(((spec_of(k)["L"], k, a) for k, a in s2.items()), key=lambda t: t[0])
    return out


#: The standard error of r* taken from its 95 % bootstrap interval (half-width / 1.96), never below the
#: r grid's rounding error (step / sqrt(12)): a peak whose resamples all fall on one grid point is still
#: known only to the grid.
R_GRID_STEP = 0.01


def peak_se(ci):
    lo, hi = ci
    return max(0.5 * (float(hi) - float(lo)) / 1.96, R_GRID_STEP / 12 ** 0.5)


#: The range of the free exponent 1/nu of :func:`peak_fits` (nu from 0.2 to 20).
FREE_EXPONENT_BOUNDS = (0.05, 5.0)


def peak_fits(rows, nus):
    """Fits of r*(L) = r*_inf + a L^(-1/nu) over a size series ``rows`` (:func:`peak_series`'), weights
    1/:func:`peak_se`^2: dict ``fixed`` {label: fit} per exponent of ``nus``, ``free`` (nu fitted; None under
    4 sizes; ``at_bound``: 1/nu at a bound of :data:`FREE_EXPONENT_BOUNDS`, so not determined), each a dict
    r_inf, r_inf_ci (None without dof), a, nu, chi2, dof; ``union`` (None under 3 sizes): the fixed fits'
    intervals and the free fit's r_inf unless it is at a bound."""
    L = np.array([float(t[0]) for t in rows])
    y = np.array([float(t[2]["r_peak"]) for t in rows])
    se = np.array([peak_se(t[2]["r_peak_ci"]) for t in rows])
    out = dict(sizes=list(L), fixed={}, free=None, union=None)
    if len(L) < 2:
        return out

    def one(f, p0, nu, bounds=(-np.inf, np.inf)):
        fit = weighted_fit(f, L, y, se, p0, bounds=bounds)
        p = fit["p"]
        ok = fit["dof"] > 0
        return dict(r_inf=float(p[0]), a=float(p[1]), nu=float(nu if nu is not None else 1.0 / p[2]),
                    r_inf_ci=[float(p[0] - fit["half"][0]), float(p[0] + fit["half"][0])] if ok else None,
                    chi2=fit["chi2"], dof=fit["dof"])

    for label, nu in nus.items():
        out["fixed"][label] = one(lambda x, r0, a, nu=nu: r0 + a * x ** (-1.0 / nu), [y[-1], 0.0], nu)
    if len(L) >= 4:
        lo, hi = FREE_EXPONENT_BOUNDS
        try:
            out["free"] = one(lambda x, r0, a, k: r0 + a * x ** (-k), [y[-1], 0.0, 0.7], None,
                              bounds=([-np.inf, -np.inf, lo], [np.inf, np.inf, hi]))
        except (RuntimeError, ValueError):
            out["free"] = None
        if out["free"] is not None:
            # an exponent 1/nu at a bound of its range is not determined by the sizes (the fit runs off toward
            # a flat or a step-like r*(L)): reported, and left out of the union
            k = 1.0 / out["free"]["nu"]
            out["free"]["at_bound"] = bool(min(abs(k - lo) / lo, abs(k - hi) / hi) < 1e-3)
    ends = [v for f in out["fixed"].values() if f["r_inf_ci"] for v in f["r_inf_ci"]]
    if out["free"] is not None and not out["free"]["at_bound"]:
        ends.append(out["free"]["r_inf"])
    if len(L) >= 3 and ends:
        out["union"] = [float(min(ends)), float(max(ends))]
    return out


def compute_part2(root=None, n_boot=N_BOOT):
    """(summaries, records, fss) of part 2 from the stored records."""
    recs = {k: v for k in PART2 for v in [load(k, root)] if v is not None}
    summaries = {k: summarize_part2(k, v, n_boot) for k, v in recs.items()}
    return summaries, recs, part2_fss(summaries, recs, n_boot)


def target_of(name, rec):
    """The configurations system ``name`` runs to: :func:`configurations_needed` of its records ``rec``, else its ``n``."""
    return configurations_needed(name, rec) if rec is not None else spec_of(name).get("n", N_CONFIG)


def compute_part3_fss(roots=None, n_boot=N_BOOT):
    """Part 3's FSS of r_c per friction coefficient of :data:`MU_FSS` (``roots``: {part: records root}).
    Returns mu -> dict(sizes: {L: (configurations, target)}, jammed, per_L: {L: dict(r_c_eff, r_c_eff_se,
    Delta, phi, phi_se, Z, Z_se)}, with all three sizes r_c, r_c_ci, r_c_ci_boot, nu, nu_ci, or error)."""
    from granperc.errors import GranpercError
    roots = {**RESULTS_OF, **(roots or {})}
    out = {}
    for mu, by_L in MU_FSS.items():
        recs = {L: load(name, roots[spec_of(name)["part"]]) for L, name in by_L.items()}
        row = dict(sizes={L: (0 if recs[L] is None else len(recs[L]["configs"]), target_of(name, recs[L]))
                          for L, name in by_L.items()}, per_L={},
                   jammed={name: recs[L]["jammed"] for L, name in by_L.items() if recs[L] and recs[L]["jammed"]})
        for L, rec in recs.items():
            if rec is None:
                continue
            v = {}
            for q, col in (("r_c_eff", "r_span"), ("phi", "phi"), ("Z", "Z")):
                a = _col(rec["configs"], col)
                a = a[np.isfinite(a)]
                m, se, _ = _mean_se(a)
                v[q], v[q + "_se"] = float(m), float(se)
                if q == "r_c_eff":
                    v["Delta"] = float(np.std(a, ddof=1)) if len(a) > 1 else float("nan")
            row["per_L"][L] = v
        if len(row["per_L"]) == len(by_L):
            Ls = sorted(by_L)
            rspan = [_col(recs[L]["configs"]) for L in Ls]
            try:
                f = _fss(n_boot, min_configurations=0).compute([float(L) for L in Ls], rspan)
                row.update(r_c=f.r_c, r_c_ci=list(f.r_c_ci), r_c_ci_boot=list(f.r_c_ci_boot), nu=f.nu,
                           nu_ci=list(f.nu_ci))
            except GranpercError as exc:
                row["error"] = str(exc)
        out[mu] = row
    return out


def rc_against_z(s3, fss3):
    """r_c_eff(L = 20) = a + b Z, weights 1 / SE(r_c_eff)^2 (Z's own errors, a few 0.001, ignored), over part
    3's L = 20 ensembles in ``s3`` and the baseline (``fss3``'s mu = 0.5). Returns a dict n, names, slope,
    slope_se, slope_ci, intercept, chi2, dof, p_chi2, pearson; None under three ensembles or one Z for all."""
    from scipy import stats
    pts = [(name, a["Z"], a["r_span"], a["r_span_se"]) for name, a in s3.items()
           if name in PART3 and name not in KN_PUBLISHED_CHECK]
    base = fss3.get(0.5, {}).get("per_L", {}).get(20)
    if base is not None:
        pts.append(("baseline", base["Z"], base["r_c_eff"], base["r_c_eff_se"]))
    pts = [p for p in pts if np.isfinite(p[1:]).all() and p[3] > 0]
    z, r, se = (np.array([p[k] for p in pts], dtype=float) for k in (1, 2, 3))
    if len(pts) < 3 or np.ptp(z) == 0:
        return None
    w = _line(z, r, se)
    (a, b), (_, b_se), (_, b_half) = w["p"], w["se"], w["half"]
    return dict(n=len(pts), names=[p[0] for p in pts], slope=float(b), slope_se=float(b_se),
                slope_ci=[float(b - b_half), float(b + b_half)], intercept=float(a), chi2=w["chi2"],
                dof=w["dof"], p_chi2=float(stats.chi2.sf(w["chi2"], w["dof"])),
                pearson=float(np.corrcoef(z, r)[0, 1]))


def superseded_kn(entries, root=None, n_boot=N_BOOT, differ=("checkEvery",)):
    """{name: summary} of the stiffness variants' superseded records whose protocol differs from the variant's
    now in exactly the parameters ``differ``: the first series, whose stage runner ran at another period in time
    (issue 30, B). ``entries``: :func:`reproduction_dem.superseded`'s (part, system, directory, run.json, the
    parameters that differ) with part 3's records under ``root`` (default its records root); of several such
    directories of a variant, the one whose jobs ended last. O(records)."""
    base = os.path.join(root or RESULTS_OF[3], "superseded")
    picked = {}
    for part, name, d, meta, diffs in entries:
        if part == 3 and name in KN_SERIES and name in PART3 and sorted(diffs) == sorted(differ):
            if name not in picked or meta.get("jobs_ended", "") >= picked[name][1].get("jobs_ended", ""):
                picked[name] = (d, meta, diffs)
    return {name: dict(summarize(name, load(name, base, dirname=d), n_boot), dirname=d,
                       old={k: diffs[k] for k in differ})
            for name, (d, meta, diffs) in picked.items()}


def period_check(new, old):
    """The series made again (``new``: summaries of the variants now) against the superseded one (``old``:
    :func:`superseded_kn`), for each variant in both: per quantity (phi, Z, r_span) new minus old, its combined
    SE and two-sided normal p. Returns [(name, old summary, new summary, {q: (diff, se, p)})], in KN_SERIES order."""
    from scipy import stats
    rows = []
    for name in KN_SERIES:
        if name in new and name in old:
            a, b = old[name], new[name]
            d = {}
            for q in ("phi", "Z", "r_span"):
                diff, se = b[q] - a[q], float(np.hypot(a[q + "_se"], b[q + "_se"]))
                d[q] = (float(diff), se, float(2 * stats.norm.sf(abs(diff) / se)) if se > 0 else float("nan"))
            rows.append((name, a, b, d))
    return rows


def kn_trend(s3, s2, r_span_of=None):
    """The stiffness test (issue 30, B) over :data:`KN_SERIES` (variants in ``s3``, the baseline in ``s2``):
    r_c_eff, Z, phi = a + b log10(k_n / k_n,pub) weighted (slope's p: Student's t, n - 2 dof); the softest
    minus the stiffest in combined SE, Welch's t on r_span (``r_span_of(name)``, default the stored records);
    ``pooled``: r_span = a + b log10(k_n / k_n,pub) by ordinary least squares over every configuration of the
    series (N configurations, N - 2 dof: the test with the power of all of them; it assumes one spread of r_span
    at every k_n) and Spearman's rank correlation of r_span with k_n (rho, p_rho: a monotone trend, no line
    assumed). Returns a dict rows, per quantity slope, slope_se, slope_ci, p_slope, chi2, dof; ends, diff, diff_se,
    diff_in_se, p_welch, pooled (and ``published``); None with fewer than three ensembles. O(N)."""
    from scipy import stats
    rows = []
    for name, f in KN_SERIES.items():
        a = (s2 if name in PART2 else s3).get(name)
        if a is not None:
            rows.append((name, f * KN_ROW_OF_PUBLISHED, a))
    if len(rows) < 3:
        return None
    x = np.log10([t[1] for t in rows])
    out = dict(rows=rows, n=len(rows))
    for q in ("r_span", "Z", "phi"):
        y = np.array([t[2][q] for t in rows], dtype=float)
        se = np.array([t[2][q + "_se"] for t in rows], dtype=float)
        w = _line(x, y, se)
        b, b_se, b_half = w["p"][1], w["se"][1], w["half"][1]
        out[q] = dict(slope=float(b), slope_se=float(b_se), slope_ci=[float(b - b_half), float(b + b_half)],
                      p_slope=float(2.0 * stats.t.sf(abs(b / b_se), w["dof"])), chi2=w["chi2"], dof=w["dof"])
    soft, stiff = rows[0], rows[-1]

    def rspan(name):
        cfg = load(name)["configs"]
        v = np.asarray(group_means([float(c["r_span"]) for c in cfg], [c["job"] for c in cfg]), dtype=float)
        return v[np.isfinite(v)]
    r_span_of = functools.lru_cache(maxsize=None)(r_span_of or rspan)   # the ends' records read once, not twice

    def diff(a, b):   # a's minus b's r_span, and its combined SE
        return a["r_span"] - b["r_span"], float(np.hypot(a["r_span_se"], b["r_span_se"]))

    def welch(a, b):
        return float(stats.ttest_ind(r_span_of(a), r_span_of(b), equal_var=False).pvalue)
    d, d_se = diff(soft[2], stiff[2])
    out.update(ends=(soft[0], stiff[0]), diff=float(d), diff_se=d_se, diff_in_se=float(d / d_se),
               p_welch=welch(soft[0], stiff[0]))
    # the same slope from every configuration (N - 2 dof, not n - 2), and a rank test of a monotone trend
    xs, ys = [], []
    for (name, f, _), xi in zip(rows, x):
        v = np.asarray(r_span_of(name), dtype=float)
        xs.append(np.full(v.size, xi))
        ys.append(v)
    xs, ys = np.concatenate(xs), np.concatenate(ys)
    lr, sp = stats.linregress(xs, ys), stats.spearmanr(xs, ys)
    out["pooled"] = dict(n=int(ys.size), slope=float(lr.slope), slope_se=float(lr.stderr), p_slope=float(lr.pvalue),
                         slope_ci=[float(lr.slope - stats.t.ppf(0.975, ys.size - 2) * lr.stderr),
                                   float(lr.slope + stats.t.ppf(0.975, ys.size - 2) * lr.stderr)],
                         rho=float(sp.correlation), p_rho=float(sp.pvalue))
    # the published protocol's end points (KN_PUBLISHED_CHECK), against the fast protocol's same pair
    pub, fast = [s3.get(k) for k in KN_PUBLISHED_CHECK], [s3.get(k) for k in KN_PUBLISHED_CHECK.values()]
    if all(a is not None for a in pub):
        nan = float("nan")
        (dp, dp_se), (df, df_se) = diff(*pub), diff(*fast) if all(a is not None for a in fast) else (nan, nan)
        out["published"] = dict(names=list(KN_PUBLISHED_CHECK), rows=pub, diff=float(dp), diff_se=dp_se,
                                p_welch=welch(*KN_PUBLISHED_CHECK), fast_diff=float(df),
                                fast_diff_se=df_se if np.isfinite(df) else nan,
                                protocol_diff_in_se=float((dp - df) / np.hypot(dp_se, df_se if np.isfinite(df) else nan)))
    return out


def pressure_trend(s3, s2, rcz=None):
    """Wall stress and stiffness as one variable, the dimensionless pressure P = sigma / k_n over the baseline's
    (:func:`~reproduction_systems.pressure_of`), over :data:`PRESSURE_SERIES` (variants in ``s3``, the baseline in
    ``s2``): Z and r_c_eff = a + b log10 P, weighted (1/SE^2), over all of them (chi^2 against its dof: do the
    two series fall on one line?) and over each series alone (the stress series: sigma0.8, sigma7.5 and the
    baseline; the stiffness series: :data:`KN_SERIES`), the two slopes' difference in combined SE; and, from
    ``rcz`` (:func:`rc_against_z`), the r_c_eff slope the Z slope predicts, b_Z x (dr_c_eff/dZ), its SE by
    propagation. Returns a dict rows (name, P, ensemble), Z, r_span (each: slope, slope_se, chi2, dof, p_chi2,
    by_series {series: (slope, slope_se)}, series_diff_in_se), predicted (slope, slope_se) or None; None under
    three ensembles. O(n)."""
    from scipy import stats
    rows = [(name, pressure_of(name), (s2 if name in PART2 else s3)[name]) for name in PRESSURE_SERIES
            if name in (s2 if name in PART2 else s3)]
    if len(rows) < 3:
        return None
    series = {"stress": [n for n in PRESSURE_SERIES if n.startswith("sigma") or n in PART2],
              "stiffness": list(KN_SERIES)}
    out = dict(rows=rows, n=len(rows))
    for q in ("Z", "r_span"):
        def fit(names):
            pts = [(np.log10(P), a[q], a[q + "_se"]) for name, P, a in rows if name in names]
            if len(pts) < 2:
                return None
            x, y, se = (np.array([t[k] for t in pts], dtype=float) for k in range(3))
            if len(pts) == 2:   # two points: the line through them, its slope's SE from theirs
                return dict(slope=float((y[1] - y[0]) / (x[1] - x[0])),
                            slope_se=float(np.hypot(*se) / abs(x[1] - x[0])), chi2=0.0, dof=0)
            w = _line(x, y, se)
            return dict(slope=float(w["p"][1]), slope_se=float(w["se"][1]), chi2=float(w["chi2"]), dof=int(w["dof"]))
        g = fit([r[0] for r in rows])
        g["p_chi2"] = float(stats.chi2.sf(g["chi2"], g["dof"])) if g["dof"] > 0 else float("nan")
        by = {k: fit(v) for k, v in series.items()}
        g["by_series"] = {k: (v["slope"], v["slope_se"]) for k, v in by.items() if v is not None}
        if len(g["by_series"]) == 2:
            (a, ae), (b, be) = g["by_series"].values()
            g["series_diff_in_se"] = float((a - b) / np.hypot(ae, be))
        out[q] = g
    out["predicted"] = None
    if rcz is not None:
        bz, bz_se, m, m_se = out["Z"]["slope"], out["Z"]["slope_se"], rcz["slope"], rcz["slope_se"]
        out["predicted"] = dict(slope=float(bz * m), slope_se=float(np.hypot(bz * m_se, m * bz_se)))
    return out


def p_of_r(configs, r):
    """P(r) of the configurations' records (:func:`granperc.stats.fss.percolation_probability`: the fraction whose
    r_span >= r; one that never percolates counts as below every r)."""
    return percolation_probability([float(c["r_span"]) for c in configs], r)
