# -*- coding: utf-8 -*-
"""The figures of the reproduction's DEM parts (docs/figures/reproduction_part*.png) from their stored
records and summaries (``reproduction_fits``); each written atomically without a timestamp."""

from __future__ import annotations

import os

import numpy as np

from granperc.plot import pyplot as _pyplot
from granperc.stats.fss import group_means
from reproduction_fits import _mean_se, p_of_r, profile_table, rc_against_z, summarize
from reproduction_records import load
from reproduction_systems import FIGURES, MU_FSS, N_CONFIG, PART3, SYSTEMS, spec_of


def figures_part2(summaries, recs, fss, outdir=FIGURES):
    """Part 2's curves per size (reproduction_part2_curves.png) and with the FSS its collapses, extrapolations and
    linearities against L^(-1/nu) (reproduction_part2_fss.png). Returns the paths written."""
    plt = _pyplot()
    if not summaries:
        return []
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for name, s in summaries.items():
        rec = recs[name]
        r = rec["r"]
        P = p_of_r(rec["configs"], r)
        lab = f"L = {spec_of(name)['L']} ({s['n_configs']})"
        axes[0, 0].plot(r, P, label=lab)
        for ax, key in ((axes[0, 1], "fbar"), (axes[1, 1], "rg"), (axes[1, 2], "n")):
            if key in rec:
                m, se, _ = _mean_se(rec[key])
                ax.plot(r, m, label=lab)
                ax.fill_between(r, m - se, m + se, alpha=0.25)
        if "S_pooled" in s:
            axes[0, 2].plot(r, s["S_pooled"], label=lab)
        axes[1, 0].errorbar([1.0 / spec_of(name)["L"]], [s["phi"]], yerr=[s["phi_se"]], marker="o", color="k")
    for ax, yl in zip(axes.flat, ("P(r)", r"$\bar F_n(r)$", "S(r) (pooled)", "area fraction (mean +- SE)",
                                  r"$R_g(r)$", r"$N(r)/N_T$")):
        ax.set_ylabel(yl)
    axes[1, 0].set(xlabel="1/L", xlim=(0.0, 1.15 / min(spec_of(name)["L"] for name in summaries)))
    for ax in (axes[0, 0], axes[0, 1], axes[0, 2], axes[1, 1], axes[1, 2]):   # the r panels
        ax.set(xlim=(0.0, 1.0), xlabel="r")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Part 2: 2D isotropic compression per size (mean +- SE over configurations)", fontsize=9)
    fig.tight_layout()
    paths = [_save(fig, os.path.join(outdir, "reproduction_part2_curves.png"))]
    if fss and "error" not in fss:
        from granperc.stats.fss import collapse
        fig, axes = plt.subplots(1, 5, figsize=(20, 4))
        for ax, c, ye, yl in ((axes[0], "P", 0.0, "P"), (axes[1], "S", fss["gamma_over_nu"], r"$S L^{-\gamma/\nu}$")):
            for (x, y), L in zip(collapse(fss["r"], fss[c], fss["sizes"], fss["r_c"], fss["nu"], ye), fss["sizes"]):
                ax.plot(x, y, label=f"L = {L:g}")
            ax.set(xlabel=r"$(r - r_c) L^{1/\nu}$", ylabel=yl)
        axes[0].legend(fontsize=7)
        # the linearities of each size against L^(-1/nu): r_c_eff with its FSS line r_c + a L^(-1/nu), the
        # Fbar_n and S peaks with their bootstrap intervals, r_c with its regression interval at 0
        ax = axes[4]
        names = fss["systems"]
        w = np.array([L ** (-1.0 / fss["nu"]) for L in fss["sizes"]])
        ws = np.linspace(0.0, w.max() * 1.05, 50)
        ax.errorbar(w, [summaries[k]["r_span"] for k in names], yerr=[summaries[k]["r_span_se"] for k in names],
                    marker="o", ls="none", color="k", label=r"$r_{c,\mathrm{eff}}$ (mean $r_{span}$ +- SE)")
        ax.plot(ws, fss["r_c"] + fss["a"] * ws, color="k", lw=0.8)
        for key, lab, c, dx in (("r_peak", r"$r^*$: $\bar F_n$ peak", "C0", -0.004), ("r_S_peak", "S peak", "C2", 0.004)):
            y = np.array([summaries[k][key] for k in names])
            ci = np.array([summaries[k][key + "_ci"] for k in names])
            ax.errorbar(w + dx * w.max(), y, yerr=[y - ci[:, 0], ci[:, 1] - y], marker="^", ls="none", color=c,
                        capsize=2, label=lab + " [95 %]")
        lo, hi = fss["r_c_ci"]
        ax.errorbar([0.0], [fss["r_c"]], yerr=[[fss["r_c"] - lo], [hi - fss["r_c"]]], marker="s", color="C3",
                    capsize=3, label=r"$r_c$ (FSS, 95 %)")
        ax.set(xlabel=r"$L^{-1/\nu}$", ylabel="r")
        ax.legend(fontsize=7)
        # the box averages against 1/L with their a + b/L fit and its extrapolation to L -> infinity
        x = np.array([1.0 / L for L in fss["sizes"]])
        xs = np.linspace(0.0, x.max() * 1.05, 50)
        for ax, q, lab in ((axes[2], "phi", "area fraction"), (axes[3], "Z", "Z (no rattlers)")):
            ax.errorbar(x, [summaries[k][q] for k in names], yerr=[summaries[k][q + "_se"] for k in names],
                        marker="o", ls="none", color="k", label="per size (mean +- SE)")
            ax.plot(xs, fss[q + "_inf"] + fss[q + "_b"] * xs, color="C3", label="a + b/L")
            lo, hi = fss[q + "_inf_ci"]
            ax.errorbar([0.0], [fss[q + "_inf"]], yerr=[[fss[q + "_inf"] - lo], [hi - fss[q + "_inf"]]],
                        marker="s", color="C3", capsize=3, label="L -> infinity (95 %)")
            ax.set(xlabel="1/L", ylabel=lab)
            ax.legend(fontsize=7)
        fig.tight_layout()
        paths.append(_save(fig, os.path.join(outdir, "reproduction_part2_fss.png")))
    return paths


def figure_part3(s3, fss3, s2, outdir=FIGURES, root=None):
    """reproduction_part3_rc.png (None without records): P(r) at L = 20, r_c_eff(20) and the FSS r_c against Z,
    r_c(mu) (``s3``, ``fss3``: summaries, FSS of r_c(mu); ``s2``: part 2's; ``root``: part 3's records)."""
    pts = [(name, s3[name]) for name in PART3 if name in s3]
    if "iso2d-L20" in s2:
        pts.append(("baseline", s2["iso2d-L20"]))
    if not pts and not any(v["per_L"] for v in fss3.values()):
        return None
    plt = _pyplot()
    fig, (ap, a0, a1) = plt.subplots(1, 3, figsize=(15, 5.3))
    rf = np.linspace(0.3, 1.0, 701)
    for name in [n for n, _ in pts]:
        rec = load("iso2d-L20") if name == "baseline" else load(name, root)
        if rec is not None:
            ap.plot(rf, p_of_r(rec["configs"], rf), label=f"{name} ({len(rec['configs'])})",
                    color="k" if name == "baseline" else None, lw=1.6 if name == "baseline" else 1.0)
    ap.set(xlabel="r", ylabel="P(r), L = 20")
    ap.legend(fontsize=7)
    for name, a in pts:
        a0.errorbar([a["Z"]], [a["r_span"]], xerr=[a["Z_se"]], yerr=[a["r_span_se"]], marker="o", ms=4,
                    color="C0", capsize=2)
        a0.annotate(name, (a["Z"], a["r_span"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    fit = rc_against_z(s3, fss3)
    if fit is not None:
        zz = np.array([min(a["Z"] for _, a in pts), max(a["Z"] for _, a in pts)])
        a0.plot(zz, fit["intercept"] + fit["slope"] * zz, "--", color="C0", lw=0.8,
                label=f"r_c_eff(20) = a + b Z: b = {fit['slope']:.3f} +- {fit['slope_se']:.3f}, "
                      f"chi2/dof = {fit['chi2']:.1f}/{fit['dof']}")
    labelled = set()
    for mu, v in fss3.items():
        if "r_c" in v and 30 in v["per_L"]:
            z = v["per_L"][30]
            ye = [[v["r_c"] - v["r_c_ci"][0]], [v["r_c_ci"][1] - v["r_c"]]]
            a0.errorbar([z["Z"]], [v["r_c"]], xerr=[z["Z_se"]], yerr=ye, marker="s", mfc="none", color="C3", capsize=2,
                        label=None if "fss" in labelled else "FSS r_c (L = 10-30) against Z at L = 30,\n"
                        "95 %: regression (thin), bootstrap (thick)")
            a1.errorbar([mu], [v["r_c"]], yerr=ye, marker="s", color="C3", capsize=3, lw=0.8,
                        label=None if "fss" in labelled else "r_c (FSS), 95 %:\nregression (thin), bootstrap (thick)")
            # the bootstrap interval as a thick bar over the regression's (one residual dof: t = 12.7)
            for ax, x in ((a0, z["Z"]), (a1, mu)):
                ax.plot([x, x], v["r_c_ci_boot"], color="C3", lw=4, alpha=0.5, solid_capstyle="butt")
            labelled.add("fss")
        for L, q in sorted(v["per_L"].items()):
            j = sorted(MU_FSS[mu]).index(L)
            a1.errorbar([mu * (1 + 0.04 * (j - 1))], [q["r_c_eff"]], yerr=[q["r_c_eff_se"]], marker=".",
                        color=f"C{j}", lw=0.8, label=None if L in labelled else f"r_c_eff, L = {L}")
            labelled.add(L)
    a0.set(xlabel="Z (rattlers excluded)", ylabel="r_c_eff (L = 20; circles) or r_c (squares)")
    a1.set_xscale("log")
    # the friction coefficients of the FSS as the only ticks, whichever of them have records yet
    a1.set(xlim=(0.7 * min(MU_FSS), 1.4 * max(MU_FSS)), xlabel=r"$\mu$", ylabel="critical linearity")
    a1.set_xticks(sorted(MU_FSS), [f"{mu:g}" for mu in sorted(MU_FSS)])
    a1.minorticks_off()
    for ax in (a0, a1):
        if ax.get_legend_handles_labels()[0]:
            # below the axes: the FSS bars span most of the height wherever their mu or Z falls
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=1 if ax is a0 else 2)
        else:
            ax.text(0.03, 0.95, "no FSS yet", ha="left", va="top", transform=ax.transAxes, fontsize=8)
    fig.suptitle("Part 3: P(r) of the variants at L = 20, the critical linearity against Z over all of part 3, and "
                 "r_c(mu) (mean +- SE; FSS 95 %)", fontsize=9)
    fig.tight_layout()
    return _save(fig, os.path.join(outdir, "reproduction_part3_rc.png"))


def figures(root=None, outdir=FIGURES, summaries=None):
    """The part 4 PNGs from the stored records (``summaries``: :func:`~reproduction_fits.compute`'s); their paths."""
    plt = _pyplot()
    recs = {s: r for s in SYSTEMS for r in [load(s, root)] if r is not None}
    if not recs:
        return []
    paths = []
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True)
    for ax, scene in zip(axes.flat, SYSTEMS):
        ax.set_title(scene)
        if scene not in recs:
            ax.text(0.5, 0.5, "not run", ha="center", transform=ax.transAxes)
            continue
        rec = recs[scene]
        g = group_means(rec["fbar"], rec["groups"])
        m, se, _ = _mean_se(g)
        s = summaries[scene] if summaries and scene in summaries else summarize(scene, rec)
        ax.fill_between(rec["r"], m - se, m + se, alpha=0.3)
        ax.plot(rec["r"], m, lw=1.2)
        ax.axvspan(*s["r_peak_ci"], color="C3", alpha=0.15)
        ax.axvline(s["r_peak"], color="C3", lw=1, label=f"r* = {s['r_peak']:.2f} [{s['r_peak_ci'][0]:.2f}, "
                   f"{s['r_peak_ci'][1]:.2f}]")
        ax.set_ylabel(r"$\bar F_n(r)$" + (r" ($\Delta F_n$)" if SYSTEMS[scene]["weight"] == "dfn" else ""))
        ax.legend(fontsize=7, loc="upper left")
    for ax in axes[-1]:
        ax.set_xlabel("r")
    fig.suptitle(f"Part 4: mean cluster force, {N_CONFIG} configurations per system (mean +- SE; "
                 "peak with its 95 % bootstrap interval)", fontsize=9)
    fig.tight_layout()
    paths.append(_save(fig, os.path.join(outdir, "reproduction_part4_fbar.png")))

    two_d = [s for s in SYSTEMS if SYSTEMS[s]["dim"] == 2 and s in recs and "pcl" in recs[s]]
    if two_d:
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for scene in two_d:
            rec = recs[scene]
            m, se, _ = _mean_se(group_means(rec["pcl"], rec["pcl_groups"]))
            ax.errorbar(rec["pcl_theta"], m, yerr=se, marker=".", ms=3, lw=1, capsize=0,
                        label=f"{scene} (r* = {rec['pcl_r']:.2f})")
        ax.set(xlabel=r"$\theta$ (degrees, x-y plane, modulo 180)", ylabel=r"$P_{cl}(\theta, r^*)$")
        ax.legend(fontsize=7)
        fig.tight_layout()
        paths.append(_save(fig, os.path.join(outdir, "reproduction_part4_pcl.png")))

    walls = [s for s in SYSTEMS if SYSTEMS[s]["profiles"] and s in recs and "profiles" in recs[s]]
    if walls:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.5), sharey=True)
        for scene in walls:
            z, tm, tse, sm, sse, _ = profile_table(recs[scene])
            axes[0].errorbar(tm, z, xerr=tse, marker="o", ms=3, lw=1, label=scene)
            axes[1].errorbar(sm, z, xerr=sse, marker="o", ms=3, lw=1, label=scene)
        axes[0].set(xlabel=r"$\theta(z)$ at r* (degrees to the horizontal)", ylabel="z (d_p, height of the bin centre)")
        axes[1].set_xlabel(r"$\sigma_{yz}(z)$ ($m_p g / d_p^2$)")
        axes[0].legend(fontsize=7)
        fig.tight_layout()
        paths.append(_save(fig, os.path.join(outdir, "reproduction_part4_walls.png")))
    return paths


def figure_sizes(series, fits, nu, r_c=None, outdir=FIGURES):
    """reproduction_part4_sizes.png (None without a series of 2 sizes): r*(L) against L^(-1/nu) with ``fits`` at
    ``nu`` and part 2's FSS r_c (``r_c``: (value, ci)) at 0."""
    if not any(len(rows) > 1 for rows in series.values()):
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    for k, (name, rows) in enumerate(series.items()):
        x = np.array([float(t[0]) ** (-1.0 / nu) for t in rows])
        y = np.array([t[2]["r_peak"] for t in rows])
        ci = np.array([t[2]["r_peak_ci"] for t in rows], dtype=float)
        ax.errorbar(x + 0.002 * (k - 3), y, yerr=[y - ci[:, 0], ci[:, 1] - y], fmt="os^vDP*"[k % 7] + "-", ms=4, lw=0.8, capsize=2,
                    color=f"C{k}", label=name)
        f = (fits.get(name) or {}).get("fixed", {}).get("nu = part 2")
        if f and f["dof"] >= 0 and len(rows) > 1:
            xx = np.linspace(0.0, x.max(), 50)
            ax.plot(xx, f["r_inf"] + f["a"] * xx, ls=":", lw=0.8, color=f"C{k}")
    if r_c is not None:
        v, ci = r_c
        ax.errorbar([0.0], [v], yerr=[[v - ci[0]], [ci[1] - v]], fmt="k*", ms=10, capsize=3,
                    label=f"iso2d FSS r_c = {v:.3f}")
    ax.set(xlabel=f"L^(-1/nu), nu = {nu:.3f} (part 2's FSS); L: 2W of the silos, column and bed, the box's L",
           ylabel="r* = argmax Fbar_n (95 % bootstrap)", xlim=(-0.01, None))
    ax.legend(fontsize=7, loc="lower left", ncol=2)
    fig.tight_layout()
    return _save(fig, os.path.join(outdir, "reproduction_part4_sizes.png"))


def _save(fig, path):
    """Write ``fig`` to ``path`` (PNG, 110 dpi, no software stamp) through a temporary, then close it."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path[:-4] + ".tmp.png"
    fig.savefig(tmp, dpi=110, metadata={"Software": None})
    os.replace(tmp, path)
    _pyplot().close(fig)
    return path
