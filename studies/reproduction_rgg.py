# -*- coding: utf-8 -*-
"""Reproduction part 1 (issue 11; docs/reproduction.md, part 1): finite-size scaling of the RGG records,
with the model error in view.

    /usr/bin/python3 studies/reproduction_rgg.py [--n-boot 1000]

Fits ``rgg/L<L>/`` (r_span, P(r)) with :class:`granperc.stats.fss.FiniteSizeScaling` and the corrections,
gamma/nu from ``rgg/S/L<L>/``; writes ``rgg/fss.json`` (the fits in docs/reproduction.md, part 1).
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path[:0] = [p for p in (REPO, HERE) if p not in sys.path]

import numpy as np  # noqa: E402

from granperc.outputs import atomic_write_text, read_json  # noqa: E402
from granperc.stats.fits import (linear_fit, local_exponents, means_fit, parabola_peak, power_law_fit,  # noqa: E402
                                 weighted_fit)
RGG = os.path.join(HERE, "results", "reproduction", "rgg")


def size_dirs(root=None):
    """The record directories L<L> with a run.json under ``root`` (default :data:`RGG`), by increasing L."""
    dirs = [d for d in glob.glob(os.path.join(root or RGG, "L*")) if os.path.isfile(os.path.join(d, "run.json"))]
    return sorted(dirs, key=lambda d: float(os.path.basename(d)[1:]))


def read_rspan(path):
    """{(state, axis): (r_span text, status)} of an ``rspan.csv`` (the text itself: compared bit for bit)."""
    with open(path, newline="") as f:
        return {(r["state"], r["axis"]): (r["r_span"], r["status"]) for r in csv.DictReader(f)}


def compare_rspan(new_path, stored_path):
    """One line per row of ``new_path`` that differs from (or is missing in) the (state, axis) rows of ``stored_path``."""
    new, old = read_rspan(new_path), read_rspan(stored_path)
    bad = []
    for key, val in new.items():
        if key not in old:
            bad.append(f"{key[0]} axis {key[1]}: not in {stored_path}")
        elif old[key] != val:
            bad.append(f"{key[0]} axis {key[1]}: r_span {val[0]} ({val[1]}) against stored {old[key][0]} ({old[key][1]})")
    return bad


def _s_sources(d, root):
    """The S(r) records of size directory ``d``, in the order they are preferred: its fine-grid S ensemble
    (``S/L<L>-fine``), its own cluster curves, its S ensemble (``S/L<L>``); (directory, is-an-S-ensemble)."""
    base = os.path.basename(d)
    return [(os.path.join(root, "S", base + "-fine"), True), (d, False), (os.path.join(root, "S", base), True)]


def gamma_fit(root=None):
    """gamma/nu from the peak of S(r) against L over every size with S (:func:`_s_sources`; an S ensemble's
    r_span rows checked against the main records'). Returns a dict (None under 3 sizes): per size its graphs,
    source, grid step, the grid maximum S_max with its r and standard error (curves.csv's S_se there), the
    parabola peak; the unweighted log-log slopes "all" and "without smallest" (the FSS's rule), "refined" (the
    parabola peaks), and the checks."""
    import pandas as pd
    root = root or RGG
    rows = []
    mismatches, checked = [], 0
    for d in size_dirs(root):
        for sd, aux in _s_sources(d, root):    # the first with S values (--no-clusters records: S of NaN)
            run = read_json(os.path.join(sd, "run.json"))
            if run is not None:
                cv = pd.read_csv(os.path.join(sd, "curves.csv"))
                r, S = cv["r"].to_numpy(float), cv["S"].to_numpy(float)
                if np.isfinite(S).any():
                    break
        else:
            continue
        if aux:
            bad = compare_rspan(os.path.join(sd, "rspan.csv"), os.path.join(d, "rspan.csv"))
            mismatches += [f"{os.path.relpath(sd, REPO)}: {b}" for b in bad]
            checked += len(read_rspan(os.path.join(sd, "rspan.csv")))
        i = int(np.nanargmax(S))
        rows.append(dict(L=float(run["L"]), n_S=int(run["n_states"]), source=os.path.relpath(sd, REPO),
                         r_step=float(run.get("r_step", 0.01)), S_max=float(S[i]), r_S_max=float(r[i]),
                         S_max_se=float(cv["S_se"].to_numpy(float)[i]), S_peak=parabola_peak(r, S)))
    if len(rows) < 3:
        return None
    out = dict(sizes=[x["L"] for x in rows], graphs_S=[x["n_S"] for x in rows], sources=[x["source"] for x in rows],
               r_steps=[x["r_step"] for x in rows], S_max_se=[x["S_max_se"] for x in rows],
               rspan_rows_checked=checked, rspan_mismatches=mismatches[:20], n_rspan_mismatches=len(mismatches))
    for name, sel in (("all", rows), ("without smallest", rows[1:])):
        if len(sel) >= 3:
            g = linear_fit(np.log([x["L"] for x in sel]), np.log([x["S_max"] for x in sel]))
            out[name] = dict(sizes=[x["L"] for x in sel], gamma_over_nu=g["slope"], gamma_over_nu_ci=list(g["slope_ci"]),
                             S_max=[x["S_max"] for x in sel], r_S_max=[x["r_S_max"] for x in sel])
    # the grid's share of the error: where the S peak is about as wide as the grid step its grid maximum is
    # below the peak; the parabola through the grid maximum and its two neighbours estimates the peak
    ref = [x["S_peak"] for x in rows]
    fit_ = linear_fit(np.log(out["sizes"]), np.log(ref))
    out["refined"] = dict(sizes=out["sizes"], S_max=ref, gamma_over_nu=fit_["slope"],
                          gamma_over_nu_ci=list(fit_["slope_ci"]))
    return out


#: The candidate exponents each fit is tested against: 2D percolation's nu = 4/3, gamma/nu = 43/24 and the
#: fractal dimension d_f = 91/48 (the size-biased seeded S's exponent, docs/reproduction.md part 1), and d = 2.
CANDIDATES = {"nu": {"4/3": 4 / 3}, "gamma_over_nu": {"43/24": 43 / 24, "91/48": 91 / 48, "2": 2.0}}


def _exponent_fits(L, y, se, to_exponent):
    """The weighted fits of y(L) = c L^p (1 + d L^(-omega)) (:func:`granperc.stats.fits.power_law_fit`): no
    correction over all sizes and without the smallest one, two and three; omega = 3/2 over all and without the
    smallest; omega free over all (six or more sizes: two dof). ``to_exponent`` maps p (and its interval's ends) to the exponent."""
    n = len(L)
    plan = [("no correction", k, 0.0) for k in range(4) if n - k >= 3] + \
           [("omega = 3/2", k, 1.5) for k in range(2) if n - k >= 4] + ([("omega free", 0, None)] if n >= 6 else [])
    out = []
    for corr, k, om in plan:
        f = power_law_fit(L[k:], y[k:], se[k:], omega=om)
        ci = sorted(to_exponent(v) for v in f["p_ci"]) if f["p_ci"] else None
        out.append(dict(correction=corr, sizes=f["sizes"], value=to_exponent(f["p"]), ci=ci, dof=f["dof"],
                        chi2_per_dof=f["chi2_per_dof"], p_chi2=f["p_chi2"], omega=f["omega"], omega_ci=f["omega_ci"]))
    return out


def _verdict(fits, candidates, p_min=0.05):
    """Per candidate value: the fits whose 95 % interval excludes it, among the acceptable ones (chi^2
    p >= ``p_min``); ``excluded``: by every acceptable fit that allows for a correction to scaling (None: no
    such fit)."""
    ok = [f for f in fits if f["ci"] and f["p_chi2"] is not None and f["p_chi2"] >= p_min]
    corr = [f for f in ok if f["correction"] != "no correction"]
    out = {}
    for name, v in candidates.items():
        outside = [not (f["ci"][0] <= v <= f["ci"][1]) for f in ok]
        out[name] = dict(value=v, acceptable=len(ok), excluded_by=int(sum(outside)),
                         excluded=all(not (f["ci"][0] <= v <= f["ci"][1]) for f in corr) if corr else None)
    return out


def exponents(fss, gamma):
    """nu from the width Delta(L) (the FSS table over every size) and gamma/nu from the S peak
    (:func:`gamma_fit`'s parabola peaks, SE from curves.csv): :func:`_exponent_fits`, the pair-by-pair local
    exponents (:func:`granperc.stats.fits.local_exponents`) and :func:`_verdict` on :data:`CANDIDATES`."""
    t = fss["fits"]["all"]["table"]
    L, D, se = (np.asarray(t[k], float) for k in ("L", "Delta", "Delta_se"))
    nu_fits = _exponent_fits(L, D, se, lambda p: -1.0 / p)
    nu_local = [dict(sizes=x["sizes"], value=-1.0 / x["p"], se=x["p_se"] / x["p"] ** 2)
                for x in local_exponents(L, D, se)]
    out = dict(nu=dict(fits=nu_fits, local=nu_local, verdict=_verdict(nu_fits, CANDIDATES["nu"])))
    if gamma:
        Lg, S = np.asarray(gamma["sizes"], float), np.asarray(gamma["refined"]["S_max"], float)
        sg = np.asarray(gamma["S_max_se"], float)
        g_fits = _exponent_fits(Lg, S, sg, float)
        out["gamma_over_nu"] = dict(fits=g_fits, local=[dict(sizes=x["sizes"], value=x["p"], se=x["p_se"])
                                                        for x in local_exponents(Lg, S, sg)],
                                    verdict=_verdict(g_fits, CANDIDATES["gamma_over_nu"]))
    return out


def fit(dirs, n_boot, seed=0):
    from granperc.stats.fss import FiniteSizeScaling
    f = FiniteSizeScaling(n_boot=n_boot, seed=seed, progress=False).compute_dirs(dirs)
    return dict(sizes=[float(x) for x in f.sizes], r_c=f.r_c, r_c_ci=list(f.r_c_ci), r_c_ci_boot=list(f.r_c_ci_boot),
                nu=f.nu, nu_ci=list(f.nu_ci), nu_ci_boot=list(f.nu_ci_boot), a=f.a, dof=f.dof,
                table=f.table.to_dict(orient="list")), f


def correction_fit(table, nu, conf=0.95):
    """r_c_eff = r_c + a x + b x^2, x = L^(-1/nu) (nu held), weighted by 1/SE^2; its 95 % interval from t with
    n_L - 3 dof. Returns r_c, its CI, a, b."""
    from scipy import stats
    L = np.asarray(table["L"], float)
    y = np.asarray(table["r_c_eff"], float)
    se = np.asarray(table["r_c_eff_se"], float)
    x = L ** (-1.0 / nu)
    A = np.column_stack([np.ones_like(x), x, x * x]) / se[:, None]
    coef, res, rank, _ = np.linalg.lstsq(A, y / se, rcond=None)
    dof = len(L) - 3
    chi2 = float(np.sum((A @ coef - y / se) ** 2))
    # the per-size standard errors set the scale; a chi^2/dof above 1 widens it (never narrows it: with one or
    # two residual degrees of freedom a near-interpolating fit would otherwise claim a tiny interval)
    cov = np.linalg.inv(A.T @ A) * (max(1.0, chi2 / dof) if dof > 0 else np.nan)
    t = stats.t.ppf(0.5 + conf / 2, dof) if dof > 0 else np.nan
    half = t * np.sqrt(cov[0, 0])
    return dict(form="r_c + a L^(-1/nu) + b L^(-2/nu)", nu=nu, r_c=float(coef[0]),
                r_c_ci=[float(coef[0] - half), float(coef[0] + half)], a=float(coef[1]), b=float(coef[2]),
                dof=dof, chi2_per_dof=chi2 / dof if dof > 0 else None)


def free_correction_fit(table, nu, conf=0.95):
    """r_c_eff = r_c + a L^(-1/nu) + b L^(-omega), omega free (0.1 <= omega <= 6, nu held), weighted by
    1/SE^2, from :func:`correction_fit` (omega = 2/nu). Returns r_c, a, b, omega with CIs, dof, chi^2/dof."""
    L = np.asarray(table["L"], float)
    y = np.asarray(table["r_c_eff"], float)
    se = np.asarray(table["r_c_eff_se"], float)
    c = correction_fit(table, nu, conf)

    def f(L, rc, a, b, om):
        return rc + a * L ** (-1.0 / nu) + b * L ** (-om)

    w = weighted_fit(f, L, y, se, [c["r_c"], c["a"], c["b"], 2.0 / nu],
                     ([-np.inf, -np.inf, -np.inf, 0.1], [np.inf, np.inf, np.inf, 6.0]), conf)
    p, half, dof, chi = w["p"], w["half"], w["dof"], w["chi2_per_dof"]
    return dict(form="r_c + a L^(-1/nu) + b L^(-omega), omega free", nu=nu, r_c=float(p[0]),
                r_c_ci=[float(p[0] - half[0]), float(p[0] + half[0])], a=float(p[1]), b=float(p[2]),
                omega=float(p[3]), omega_ci=[float(p[3] - half[3]), float(p[3] + half[3])], dof=dof,
                chi2_per_dof=chi)


def width_correction_fit(table, omega=None, conf=0.95):
    """nu from Delta(L) = c L^(-1/nu) (1 + d L^(-omega)), weighted by 1/SE(Delta)^2
    (:func:`granperc.stats.fits.power_law_fit`, p = -1/nu): ``omega`` fixed (3/2: 2D percolation's leading
    correction, Ziff, PRE 83, 020107 (2011)) or None (free, 0.1 <= omega <= 6). Returns nu with its CI (from
    that of 1/nu), d, omega, dof, chi^2/dof."""
    L, D, se = (np.asarray(table[k], float) for k in ("L", "Delta", "Delta_se"))
    w = power_law_fit(L, D, se, omega=omega, conf=conf, p_bounds=(-5.0, -0.05))
    lo, hi = w["p_ci"]
    return dict(form="Delta = c L^(-1/nu) (1 + d L^(-omega))" + (", omega free" if omega is None else
                                                                 f", omega = {omega:g}"),
                nu=-1.0 / w["p"], nu_ci=[-1.0 / lo, -1.0 / hi if hi < 0 else float("inf")], d=w["d"],
                omega=w["omega"], omega_ci=w["omega_ci"], sizes=w["sizes"], dof=w["dof"],
                chi2_per_dof=w["chi2_per_dof"])


def compute(n_boot=1000):
    """The fits of the stored records (the content of fss.json), as a dict."""
    dirs = size_dirs()
    if len(dirs) < 3:
        raise SystemExit(f"reproduction_rgg: {len(dirs)} size(s) in {RGG}; the fit needs 3 or more")
    out = {"inputs": [os.path.relpath(d, REPO) for d in dirs], "n_boot": n_boot, "fits": {}}
    for name, ds in (("all", dirs), ("without smallest", dirs[1:]), ("without two smallest", dirs[2:])):
        if len(ds) >= 3:
            out["fits"][name], f = fit(ds, n_boot)
            if name == "all":
                t = out["fits"]["all"]["table"]
                out["correction"] = correction_fit(t, f.nu)
                out["correction_free"] = free_correction_fit(t, f.nu)
                out["width_correction"] = [width_correction_fit(t, 1.5), width_correction_fit(t, None)]
                # the means r_c_eff(L) = r_c + a L^(-x), x free, weighted by 1/SE^2 and unweighted
                L, y, se = (np.asarray(t[k], float) for k in ("L", "r_c_eff", "r_c_eff_se"))
                out["means_free"] = [means_fit(L, y, se, "free", weighted=w) for w in (True, False)]
    out["gamma"] = gamma_fit()
    out["exponents"] = exponents(out, out["gamma"])
    return out


def figures(out, outdir=None, root=None):
    """reproduction_part1_P.png (P(r) and its collapse) and, with :func:`gamma_fit`'s, reproduction_part1_S.png
    (S(r) and its collapse). Returns the paths."""
    from granperc.stats.fss import collapse, load_size_dir, percolation_probability
    from reproduction_figures import _pyplot, _save   # the report's PNG writer (atomic, no timestamp)
    plt = _pyplot()
    root = root or RGG
    outdir = outdir or os.path.join(REPO, "docs", "figures")
    os.makedirs(outdir, exist_ok=True)
    fit_name = "without two smallest" if "without two smallest" in out["fits"] else "all"
    fit_ = out["fits"][fit_name]
    # P(r) from the exact r_span of every graph on a fine grid (the stored curves are on the 0.01 grid, coarse
    # next to the width of P at L >= 160): P(r) = the fraction of graphs with r_span >= r
    rf = np.linspace(0.5, 0.8, 1201)
    Ls, Ps = [], []
    for d in size_dirs(root):
        x = load_size_dir(d)
        Ls.append(float(x["L"]))
        Ps.append(percolation_probability(x["r_span"], rf))
    paths = []
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(10, 4))
    for L, P in zip(Ls, Ps):
        a0.plot(rf, P, label=f"L = {L:g}")
    a0.set(xlim=(0.5, 0.8), xlabel="r", ylabel="P(r)")
    a0.axvline(fit_["r_c"], color="k", lw=0.6, ls=":")
    for (x, y), L in zip(collapse(rf, Ps, Ls, fit_["r_c"], fit_["nu"]), Ls):
        a1.plot(x, y, label=f"L = {L:g}")
    a1.set(xlim=(-3, 3), xlabel=r"$(r - r_c) L^{1/\nu}$", ylabel="P")
    a1.legend(fontsize=7)
    fig.suptitle(f"Part 1, RGGs: P(r) and its collapse (r_c = {fit_['r_c']:.4f}, nu = {fit_['nu']:.3f}: fit "
                 f"{fit_name})", fontsize=9)
    fig.tight_layout()
    paths.append(_save(fig, os.path.join(outdir, "reproduction_part1_P.png")))
    g = out.get("gamma")
    if g and "all" in g:
        Ls_S = list(g["sizes"])
        curves = [load_size_dir(os.path.join(REPO, src)) for src in g["sources"]]   # each on its own r grid
        fig, (a0, a1) = plt.subplots(1, 2, figsize=(10, 4))
        for L, c, n in zip(Ls_S, curves, g["graphs_S"]):
            a0.semilogy(c["r"], c["S"], label=f"L = {L:g} ({n} graphs)")
        a0.set(xlabel="r", ylabel="S(r)")
        a0.legend(fontsize=7)
        gn = g["all"]["gamma_over_nu"]
        for c, L in zip(curves, Ls_S):
            (x, y), = collapse(c["r"], [c["S"]], [L], fit_["r_c"], fit_["nu"], gn)
            a1.plot(x, y, label=f"L = {L:g}")
        a1.set(xlim=(-4, 4), xlabel=r"$(r - r_c) L^{1/\nu}$", ylabel=r"$S L^{-\gamma/\nu}$")
        fig.suptitle(f"Part 1, RGGs: S(r) and its collapse (gamma/nu = {gn:.3f}; r_c, nu as for P)", fontsize=9)
        fig.tight_layout()
        paths.append(_save(fig, os.path.join(outdir, "reproduction_part1_S.png")))
    return paths


#: Significant digits of fss.json's numbers (far below every interval).
FSS_DIGITS = 10

#: How far fss.json's numbers may move between CPUs and still be the same fits (:func:`same_fits`): the fits
#: with omega free are so ill-conditioned that where the trust region stops moves by up to ~4e-5 between BLAS
#: kernels (OpenBLAS's Prescott and Haswell on one AMD EPYC: omega_ci[0] -0.10286 against -0.10282); 1e-4 of
#: max(1, |value|) is far below every interval quoted and far above that scatter.
FSS_TOL = 1e-4


def _rounded(x):
    """``x`` with every float (numpy's too) to :data:`FSS_DIGITS` significant digits, containers walked."""
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_rounded(v) for v in x]
    if isinstance(x, np.ndarray):
        return _rounded(x.tolist())
    if isinstance(x, (bool, int, str, np.bool_)) or x is None:
        return x
    if isinstance(x, np.integer):
        return int(x)
    try:
        v = float(x)
    except (TypeError, ValueError):
        return x
    return float(f"{v:.{FSS_DIGITS}g}") if np.isfinite(v) else v


def dumps(out):
    """fss.json's text of ``out`` (numbers to :data:`FSS_DIGITS` significant digits)."""
    return json.dumps(_rounded(out), indent=1, default=float)


def same_fits(a, b, tol=FSS_TOL):
    """Whether two fss.json texts hold the same fits: the same keys, lengths, strings, integers and None,
    every float within ``tol`` x max(1, |a|, |b|) of the other (NaN equal to NaN, an infinity to itself)."""
    import math

    def same(x, y):
        if isinstance(x, dict):
            return isinstance(y, dict) and x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
        if isinstance(x, list):
            return isinstance(y, list) and len(x) == len(y) and all(same(u, v) for u, v in zip(x, y))
        if isinstance(x, float) and isinstance(y, (int, float)) and not isinstance(y, bool):
            if math.isnan(x) or math.isnan(y) or math.isinf(x) or math.isinf(y):
                return (math.isnan(x) and math.isnan(y)) or x == y
            return abs(x - y) <= tol * max(1.0, abs(x), abs(y))
        return type(x) is type(y) and x == y

    try:
        return same(json.loads(a), json.loads(b))
    except ValueError:
        return False


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n-boot", type=int, default=1000)
    a = ap.parse_args(argv)
    out = compute(a.n_boot)
    path = atomic_write_text(os.path.join(RGG, "fss.json"), dumps(out))
    t = out["fits"]["all"]["table"]
    print("| L | graphs | r_c_eff(L) | SE | Delta(L) |\n|---|---|---|---|---|")
    for i, L in enumerate(t["L"]):
        print(f"| {L:g} | {t['n'][i]} | {t['r_c_eff'][i]:.4f} | {t['r_c_eff_se'][i]:.4f} | {t['Delta'][i]:.4f} |")
    for name, r in out["fits"].items():
        print(f"{name}: r_c = {r['r_c']:.4f} [{r['r_c_ci'][0]:.4f}, {r['r_c_ci'][1]:.4f}], "
              f"nu = {r['nu']:.3f} [{r['nu_ci'][0]:.3f}, {r['nu_ci'][1]:.3f}]")
    for c in (out["correction"], out["correction_free"]):
        print(f"{c['form']}: r_c = {c['r_c']:.4f} [{c['r_c_ci'][0]:.4f}, {c['r_c_ci'][1]:.4f}]")
    for w in out["width_correction"]:
        print(f"{w['form']}: nu = {w['nu']:.3f} [{w['nu_ci'][0]:.3f}, {w['nu_ci'][1]:.3f}]")
    print("the report's tables: /usr/bin/python3 studies/reproduction.py report")
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
