# -*- coding: utf-8 -*-
"""Reproduction part 1 (issue 11): finite-size scaling of the RGG records, with the model error in view.

    /usr/bin/python3 benchmarks/reproduction_rgg.py [--n-boot 1000]

Reads the per-configuration records ``benchmarks/results/reproduction/rgg/L<L>/`` (the output of
``granperc rgg --size L --count N --seed 1000000 ... -o DIR``; only r_span and P(r) are used, so records
made with ``--no-clusters`` serve) and fits, with :class:`granperc.fss.FiniteSizeScaling`
(``docs/fss.md``: r_c_eff(L) = mean r_span, Delta(L) = its standard deviation;
log Delta = c - (1/nu) log L; r_c_eff(L) = r_c + a L^(-1/nu)), with regression and bootstrap
(configurations resampled within each size) 95 % intervals:

* all sizes;
* without the smallest size, and without the two smallest (corrections to scaling show as a drift);
* a fit with a second correction term, r_c_eff(L) = r_c + a L^(-1/nu) + b L^(-2/nu) (the leading
  analytic correction; nu from the all-size width fit), weighted least squares with the per-size
  standard errors, its 95 % interval from the t distribution with n_L - 3 degrees of freedom (covariance
  from the standard errors, scaled up by chi^2/dof when that exceeds 1; nu held at its fitted value).

Writes ``benchmarks/results/reproduction/rgg/fss.json`` and prints a markdown table for
docs/reproduction.md. The numbers are those of the stored records: the same command gives the same file.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
RGG = os.path.join(HERE, "results", "reproduction", "rgg")


def size_dirs():
    """The record directories L<L> with a run.json, by increasing L."""
    dirs = [d for d in glob.glob(os.path.join(RGG, "L*")) if os.path.isfile(os.path.join(d, "run.json"))]
    return sorted(dirs, key=lambda d: float(os.path.basename(d)[1:]))


def fit(dirs, n_boot, seed=0):
    from granperc.fss import FiniteSizeScaling

    f = FiniteSizeScaling(n_boot=n_boot, seed=seed, progress=False).compute_dirs(dirs)
    return dict(sizes=[float(x) for x in f.sizes], r_c=f.r_c, r_c_ci=list(f.r_c_ci), r_c_ci_boot=list(f.r_c_ci_boot),
                nu=f.nu, nu_ci=list(f.nu_ci), nu_ci_boot=list(f.nu_ci_boot), a=f.a, dof=f.dof,
                table=f.table.to_dict(orient="list")), f


def correction_fit(table, nu, conf=0.95):
    """r_c_eff = r_c + a x + b x^2, x = L^(-1/nu); weighted by 1/SE^2. Returns r_c, its CI, a, b."""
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


def compute(n_boot=1000):
    """The fits of the stored records (the content of fss.json), as a dict."""
    if REPO not in sys.path:
        sys.path.insert(0, REPO)
    dirs = size_dirs()
    if len(dirs) < 3:
        raise SystemExit(f"reproduction_rgg: {len(dirs)} size(s) in {RGG}; the fit needs 3 or more")
    out = {"inputs": [os.path.relpath(d, REPO) for d in dirs], "n_boot": n_boot, "fits": {}}
    for name, ds in (("all", dirs), ("without smallest", dirs[1:]), ("without two smallest", dirs[2:])):
        if len(ds) >= 3:
            out["fits"][name], f = fit(ds, n_boot)
            if name == "all":
                out["correction"] = correction_fit(out["fits"]["all"]["table"], f.nu)
    return out


def dumps(out):
    """fss.json's text of ``out`` (the same dict gives the same bytes)."""
    return json.dumps(out, indent=1, default=float)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n-boot", type=int, default=1000)
    a = ap.parse_args(argv)
    out = compute(a.n_boot)
    path = os.path.join(RGG, "fss.json")
    with open(path + ".tmp", "w") as fh:
        fh.write(dumps(out))
    os.replace(path + ".tmp", path)
    t = out["fits"]["all"]["table"]
    print("| L | graphs | r_c_eff(L) | SE | Delta(L) |\n|---|---|---|---|---|")
    for i, L in enumerate(t["L"]):
        print(f"| {L:g} | {t['n'][i]} | {t['r_c_eff'][i]:.4f} | {t['r_c_eff_se'][i]:.4f} | {t['Delta'][i]:.4f} |")
    print("\n| fit | sizes | r_c | 95 % (regression) | 95 % (bootstrap) | nu | 95 % (regression) | 95 % (bootstrap) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, r in out["fits"].items():
        print(f"| {name} | {', '.join(f'{x:g}' for x in r['sizes'])} | {r['r_c']:.4f} | "
              f"[{r['r_c_ci'][0]:.4f}, {r['r_c_ci'][1]:.4f}] | [{r['r_c_ci_boot'][0]:.4f}, {r['r_c_ci_boot'][1]:.4f}] | "
              f"{r['nu']:.3f} | [{r['nu_ci'][0]:.3f}, {r['nu_ci'][1]:.3f}] | "
              f"[{r['nu_ci_boot'][0]:.3f}, {r['nu_ci_boot'][1]:.3f}] |")
    c = out["correction"]
    print(f"\ncorrection fit {c['form']} (nu = {c['nu']:.3f}): r_c = {c['r_c']:.4f} "
          f"[{c['r_c_ci'][0]:.4f}, {c['r_c_ci'][1]:.4f}], a = {c['a']:.3f}, b = {c['b']:.3f}, dof {c['dof']}, "
          f"chi2/dof {c['chi2_per_dof']}")
    print(f"written {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
