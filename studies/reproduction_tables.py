# -*- coding: utf-8 -*-
"""The report's blocks of the reproduction's DEM parts (docs/reproduction.md, written by ``reproduction.py
report``), each a list of markdown lines: part 2's validations (steps 1 and 1b, :data:`VALIDATIONS`), parts 2,
3, 4, its size series and 6, and the publication-scale projection of part 5 (:data:`PAPER_CONFIG_H`)."""

from __future__ import annotations

from reproduction_fits import (FREE_EXPONENT_BOUNDS, R_GRID_STEP, compute, compute_part2, compute_part3_fss,
                               extrapolation_fits, kn_trend, peak_fits, peak_series, period_check, pressure_trend, profile_table,
                               rc_against_z, rc_model_error)
from reproduction_records import load
from reproduction_systems import (BOOT_SEED, KN_PUBLISHED_CHECK, N_BOOT, N_CONFIG, PART2, PART3, PART3_ALL,
                                  PART3_FSS, SIZES4, SYSTEMS, params_of, spec_of)

#: Part 2's sizes at which the table row's protocol is validated against the published one (docs/speed-accuracy.md).
ISO2D_VALIDATED = (10, 20)
#: The sizes that join once part 2 step 1 passes (:func:`~reproduction.validation_l30`).
ISO2D_AFTER_L30 = (30, 40)
#: The size that joins once part 2 step 1b (the L = 50 validation) passes too.
ISO2D_AFTER_L50 = (50,)
#: Part 2 step 1 (docs/reproduction.md): the table row at L = 30 (at least 10 seeds) against the published
#: protocol (``refL30``, at least 6); it passes when every metric is within the seed-to-seed scatter.
VALIDATION = dict(scene="iso2d", point="fast300kn05L30", n_min=10, n_ref_min=6)
#: CPU-seconds per seed of the validation's points before they have run (``speed_accuracy.py run --dry-run``);
#: measured means replace them once seeds are done.
VALIDATION_CPU_S = {VALIDATION["point"]: 296.0, "refL30": 2880.0}
#: The sweep points part 2 step 1 runs and counts: the table row at L = 30 and the reference there.
VALIDATION_POINTS = tuple(VALIDATION_CPU_S)
#: The sweep points step 1 ran before the table row changed (spent, counted in the status and part 5): point -> what.
VALIDATION_EARLIER = {"fast300L30": "the first table row (k_n x 0.3) at L = 30, failed on Z",
                      "fast300kn05L20": "the row now (k_n x 0.5) at L = 20, before the switch"}
#: Part 2 step 1b (issue 30, C): step 1's check at L = 50, 1.67 times L = 30, where the row's Z offset against the
#: published protocol grew from +0.0014 (L = 20) to +0.0069 (L = 30) while the noise floor shrinks with L.
VALIDATION_L50 = dict(scene="iso2d", point="fast300kn05L50", n_min=10, n_ref_min=6)
#: CPU-seconds per seed before they run: the row at iso2d-L40's measured 375 x (50/40)^2.1 (the exponent of part
#: 2's measured step from L = 30 to 40); the reference at refL30's measured 3258 x (50/30)^3.1 (the exponent of
#: the reference's measured cost grew from 2.06 over L = 10-20 to 2.59 over 20-30).
VALIDATION_L50_CPU_S = {VALIDATION_L50["point"]: 600.0, "refL50": 16000.0}
#: Part 2's validations by L: ``step`` (its name in docs/reproduction.md), ``check`` (the arguments of
#: ``speed_accuracy_report.validation``), ``cpu_s`` (its points -> CPU-s per seed before they run), ``sizes`` (part
#: 2's sizes that join once it and every validation at a smaller L passed), ``earlier`` (spent points before it).
VALIDATIONS = {30: dict(step="1", check=VALIDATION, cpu_s=VALIDATION_CPU_S, sizes=ISO2D_AFTER_L30,
                        earlier=VALIDATION_EARLIER),
               50: dict(step="1b", check=VALIDATION_L50, cpu_s=VALIDATION_L50_CPU_S, sizes=ISO2D_AFTER_L50,
                        earlier={})}


def validation_of(v):
    """(L, :data:`VALIDATIONS`[L]) of a validation's dict ``v`` (``speed_accuracy_report.validation``'s), by its point."""
    return next((L, spec) for L, spec in VALIDATIONS.items() if spec["check"]["point"] == v["point"])


def sizes_before(L):
    """Part 2's sizes while the validation at ``L`` has not passed: :data:`ISO2D_VALIDATED` and the sizes of every
    validation at a smaller L."""
    return ISO2D_VALIDATED + sum((spec["sizes"] for k, spec in sorted(VALIDATIONS.items()) if k < L), ())


def part2_sizes_of(checks):
    """Part 2's sizes from its validations ``checks`` ({L: validation dict}; one not given has not passed):
    :data:`ISO2D_VALIDATED`, with each validation's ``sizes`` once it and every one at a smaller L passed; none
    once the first failed (the table row must change), the sizes before it once a later one failed."""
    sizes = ISO2D_VALIDATED
    for i, L in enumerate(sorted(VALIDATIONS)):
        v = checks.get(L)
        if v is None or not v["passed"]:
            return () if i == 0 and v is not None and v["complete"] else sizes
        sizes += VALIDATIONS[L]["sizes"]
    return sizes


def _Ls(sizes):
    return ", ".join(f"{L:g}" for L in sizes)


def validation_sentence(v):
    """One line of a validation's state (``v``: :func:`~reproduction.validations`' dict of one L)."""
    L, spec = validation_of(v)
    before, first = sizes_before(L), L == min(VALIDATIONS)
    head = (f"Step {spec['step']}, the table row at L = {L} ({v['point']}, {v['n']} of {spec['check']['n_min']} seeds) "
            f"against the published protocol ({v['ref']}, {v['n_ref']} of {spec['check']['n_ref_min']} seeds): ")
    if v["passed"]:
        return head + ("**passed**, every metric within the seed-to-seed scatter (docs/speed-accuracy.md); "
                       f"part 2 runs L = {_Ls(before + spec['sizes'])}.")
    if v["complete"] and v["flagged"]:
        return head + (f"**failed**: beyond the scatter: {', '.join(v['flagged'])}; " + (
            "the table row must change before part 2 runs (every size with the new row)." if first else
            f"L = {_Ls(spec['sizes'])} waits for a table row that passes at L = {L} (part 2 keeps L = {_Ls(before)})."))
    if not v["n"] and not v["n_ref"]:
        return head + f"not run yet (its cost: the status table); until it passes part 2 runs L = {_Ls(before)}."
    return head + (f"in progress; until it passes part 2 runs L = {_Ls(before)}"
                   + (f" (so far beyond the scatter: {', '.join(v['flagged'])})" if v["flagged"] else "") + ".")


def _pm(m, se, fmt):
    return (fmt % m) + ("" if se != se else " +- " + (fmt % se))


def _ci(c, fmt="%.3f"):
    return "[" + ", ".join(fmt % x for x in c) + "]"


def _rows(systems, summaries, n_cols, missing, cells):
    """A markdown row per system: ``cells(name, spec, summary)``, else ``missing(name, spec)``, padded to ``n_cols``."""
    out = []
    for name, spec in systems.items():
        c = cells(name, spec, summaries[name]) if name in summaries else missing(name, spec)
        out.append("|" + "|".join(f" {x} " if x else " " for x in c + [""] * (n_cols - len(c))) + "|")
    return out


def jammed_line(jammed):
    """The sentence of the states left out as corner-jammed (``jammed``: {system: [(seed, p_contact)]}), or []."""
    jammed = {k: v for k, v in jammed.items() if v}
    if not jammed:
        return []
    return ["", "Left out as not packings at sigma (walls jammed at a corner: the contact network carries "
            "less than half the wall stress, p_contact < 0.5, the rule of docs/speed-accuracy.md): "
            + "; ".join(f"{k}: seed{'s' if len(v) > 1 else ''} " + ", ".join(f"{sd} ({pc:.2f})" for sd, pc in v)
                        for k, v in jammed.items()) + "."]


def block_part2(part2=None, checks=None):
    """Part 2's block: the validations' states (``checks``: {L: validation dict}, or none), the sizes (one without
    records only while its validations allow it: :func:`part2_sizes_of`), the FSS (``part2``: compute_part2's)."""
    summaries, recs, fss = compute_part2() if part2 is None else part2
    lines = [x for L in sorted(checks or {}) for x in (validation_sentence(checks[L]), "")]
    shown = {k: spec for k, spec in PART2.items() if k in summaries or not checks or spec["L"] in part2_sizes_of(checks)}
    lines += ["| L | configurations (target) | grains | area fraction | Z (no rattlers) | r_c_eff = mean r_span | "
             "Delta | r* = argmax Fbar_n [95 %] | r of the S(r) peak [95 %] | F_c / <F_n> [95 %] | r_m(F_c) | "
             "CPU-hours |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    lines += _rows(shown, summaries, 12, lambda name, spec: [str(spec["L"]), f"0 ({spec['n']})"],
                   lambda name, spec, a: [
                       str(spec["L"]), f"{a['n_configs']} ({a['target']})", f"{a['grains']:.0f}",
                       _pm(a["phi"], a["phi_se"], "%.4f"), _pm(a["Z"], a["Z_se"], "%.3f"),
                       _pm(a["r_span"], a["r_span_se"], "%.4f"), f"{a['Delta']:.4f}",
                       *(f"{a[k]:.2f} {_ci(a[k + '_ci'], '%.2f')}" for k in ("r_peak", "r_S_peak", "F_c")),
                       _pm(a.get("r_m_Fc", float("nan")), a.get("r_m_Fc_se", float("nan")), "%.3f"), f"{a['cpu_h']:.2f}"])
    lines += jammed_line({k: a.get("jammed") for k, a in summaries.items()})
    lines.append("")
    if fss is None:
        lines.append(f"FSS: needs records at 3 or more sizes ({len(summaries)} so far).")
    elif "error" in fss:
        lines.append(f"FSS over L = {', '.join(f'{x:g}' for x in fss['sizes'])}: not defined ({fss['error']}).")
    else:
        lines += [f"FSS over L = {', '.join(f'{x:g}' for x in fss['sizes'])}: r_c = {fss['r_c']:.4f} "
                  f"{_ci(fss['r_c_ci'], '%.4f')} (regression) {_ci(fss['r_c_ci_boot'], '%.4f')} (bootstrap); "
                  f"nu = {fss['nu']:.3f} {_ci(fss['nu_ci'])} {_ci(fss['nu_ci_boot'])}; gamma/nu = "
                  f"{fss['gamma_over_nu']:.3f} {_ci(fss['gamma_over_nu_ci'])}.", "",
                  f"Extrapolated (a + b/L, t interval): area fraction {fss['phi_inf']:.4f} {_ci(fss['phi_inf_ci'], '%.4f')}, "
                  f"Z {fss['Z_inf']:.3f} {_ci(fss['Z_inf_ci'])}.", "",
                  *block_rc_model_error(rc_model_error(summaries, recs, fss), fss), "",
                  "Against r_c: " + "; ".join(
                      f"L = {spec['L']}: r* - r_c = {a['r_peak'] - fss['r_c']:+.3f}, S peak - r_c = "
                      f"{a['r_S_peak'] - fss['r_c']:+.3f}"
                      for name, spec in PART2.items() for a in [summaries.get(name)] if a) + ".", "",
                  "![P and S collapses; area fraction and Z against 1/L; r_c_eff, r* and the S peak against L^(-1/nu)](figures/reproduction_part2_fss.png)"]
    return lines


def block_rc_model_error(me, fss):
    """Part 2's r_c with its model error (``me``: :func:`rc_model_error`) and the weighted extrapolations."""
    if not me:
        return []
    lines = ["r_c with its model error (issue 30, C; `reproduction_fits.rc_model_error`). The FSS "
             "(granperc.stats.fss.FiniteSizeScaling) fits r_c_eff(L) = r_c + a L^(-1/nu) by UNWEIGHTED least squares "
             "with nu from the width Delta(L); the fits of the means below are weighted by 1/SE^2 or unweighted, "
             "as marked; chi^2 is against the SEs in both; acceptable: a degree of freedom left and p(chi^2) >= 0.05; "
             "the interval each brings to the union: the FSS fits' bootstrap, the others' regression interval.",
             "", "| fit | weighting | sizes | r_c | 95 % (regression) | 95 % (bootstrap) | chi^2 / dof | p | acceptable |",
             "|---|---|---|---|---|---|---|---|---|"]
    for f in me["fits"]:
        lines.append(f"| {f['label']} | {'weighted' if f['weighted'] else 'unweighted'} | "
                     f"{', '.join(f'{x:g}' for x in f['sizes'])} | {f['r_c']:.4f} | "
                     + (_ci(f["r_c_ci"], "%.4f") if f["r_c_ci"] else "(no dof)") + " | "
                     + (_ci(f["r_c_ci_boot"], "%.4f") if f.get("r_c_ci_boot") else "") + " | "
                     f"{f['chi2']:.2f} / {f['dof']} | " + (f"{f['p_chi2']:.2f}" if f["p_chi2"] is not None else "")
                     + f" | {'yes' if f['acceptable'] else 'no'} |")
    u, a = me["union_fixed"], me["union_all"]
    lines += ["", "r_c with the model error: " + (f"{0.5 * (u[0] + u[1]):.3f} +- {0.5 * (u[1] - u[0]):.3f} "
              f"{_ci(u)} over the acceptable fixed-form fits" if u else "no acceptable fixed-form fit")
              + (f"; {_ci(a)} with the correction-term and free-exponent fits too" if a else "") + "."]
    ex = extrapolation_fits(me["summaries"]) if me.get("summaries") else {}
    if ex:
        lines += ["", "The extrapolations a + b/L above are unweighted; weighted by 1/SE^2 (the interval widened by "
                  "(chi^2/dof)^(1/2) where the form misses the sizes): " + "; ".join(
                      f"{what} {g['value']:{fmt}} {_ci(g['ci'], '%' + fmt)} (chi^2 = {g['chi2']:.1f} for {g['dof']} dof, "
                      f"p = {g['p_chi2']:.2g}" + (": a + b/L does not describe the sizes within their errors"
                                                   if g["p_chi2"] < 0.05 else "") + ")"
                      for q, what, fmt in (("phi", "area fraction", ".4f"), ("Z", "Z", ".3f")) for g in [ex[q]]) + "."]
    return lines


def block_part6():
    """Part 6 (issue 34): a column per system, the mean +- SE over configurations of each overlap."""
    import reproduction_chains as ch
    names = list(ch.SYSTEMS)
    recs = {k: ch.load(k) for k in names}
    sm = {k: ch.summarize(v[1]) for k, v in recs.items() if v is not None}
    n_of = {k: len({r["job"] for r in v[1]}) for k, v in recs.items() if v is not None}
    lines = ["| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names),
             "| configurations (target) | " + " | ".join(f"{n_of.get(k, 0)} ({ch.SYSTEMS[k]})" for k in names) + " |",
             "| r_c compared at | " + " | ".join(f"{ch.R_C[k]:g}" for k in names) + " |",
             "| states regenerated bit for bit | " + " | ".join(
                 ("yes" if recs[k][0].get("regenerated") else "NO") if recs[k] else "" for k in names) + " |"]

    def cell(k, key):   # mean +- SE, and the configurations where it is defined when fewer
        m, se, n = sm[k][key]
        return _pm(m, se, "%.3f") + ("" if n == n_of[k] else f" ({n})")
    for key, what in ch.REPORT_KEYS.items():
        lines.append(f"| {what} | " + " | ".join(cell(k, key) if k in sm else "" for k in names) + " |")
    lines.append("| compare_one, CPU-s per state | " + " | ".join(
        f"{recs[k][0]['cpu_s_compare_per_state']:.3f}" if recs[k] else "" for k in names) + " |")
    lines += ["", "Mean +- SE over configurations (in parentheses: the configurations where a number is defined; a "
              "fraction of an empty set is not). Settings: " + ", ".join(f"{k} = {v:g}" for k, v in ch.SETTINGS.items())
              + " (`reproduction_chains.SETTINGS`)."]
    return lines


def block_kn(s3, s2, rcz=None):
    """The stiffness test's lines (:func:`kn_trend`, then :func:`pressure_trend` with ``rcz``, the r_c_eff-Z line);
    [] with fewer than three ensembles."""
    t = kn_trend(s3, s2 or {})
    if t is None:
        return []
    lines = ["", "The stiffness test at L = 20 (issue 30, B; gamma_n x f^(1/2) keeps the normal restitution; "
             "`reproduction_fits.kn_trend`):", "",
             "| ensemble | k_n / k_n,pub | configurations | solid fraction | Z (no rattlers) | r_c_eff = mean r_span |",
             "|---|---|---|---|---|---|"]
    for name, f, a in t["rows"]:
        lines.append(f"| {name} | {f:g} | {a['n_configs']} | {_pm(a['phi'], a['phi_se'], '%.4f')} | "
                     f"{_pm(a['Z'], a['Z_se'], '%.3f')} | {_pm(a['r_span'], a['r_span_se'], '%.3f')} |")
    lines.append("")
    for q, what, fmt in (("r_span", "r_c_eff", "%.4f"), ("Z", "Z", "%.3f"), ("phi", "the solid fraction", "%.4f")):
        g = t[q]
        lines.append(f"* {what} against log10(k_n / k_n,pub), weighted least squares: slope {_pm(g['slope'], g['slope_se'], fmt)} "
                     f"per decade, 95 % {_ci(g['slope_ci'], fmt)}, p = {g['p_slope']:.2g} (t, {g['dof']} dof; "
                     f"chi^2 = {g['chi2']:.1f})")
    soft, stiff = t["ends"]
    lines.append(f"* r_c_eff at the ends, {soft} minus {stiff}: {t['diff']:+.4f} +- {t['diff_se']:.4f} "
                 f"({t['diff_in_se']:+.1f} SE; Welch's t on the configurations' r_span: p = {t['p_welch']:.2g})")
    g = t["pooled"]
    lines.append(f"* r_span of every configuration ({g['n']}) against log10(k_n / k_n,pub), ordinary least squares: "
                 f"slope {_pm(g['slope'], g['slope_se'], '%.4f')} per decade, 95 % {_ci(g['slope_ci'], '%.4f')}, "
                 f"p = {g['p_slope']:.2g} (t, {g['n'] - 2} dof); Spearman's rank correlation with k_n "
                 f"{g['rho']:+.3f}, p = {g['p_rho']:.2g}")
    pub = t.get("published")
    if pub:
        a, b = pub["names"]
        lines.append(f"* the published protocol's check, {a} minus {b}: {pub['diff']:+.4f} +- {pub['diff_se']:.4f} "
                     f"(Welch's p = {pub['p_welch']:.2g}; {pub['rows'][0]['n_configs']} and {pub['rows'][1]['n_configs']} "
                     f"configurations), against the fast protocol's {pub['fast_diff']:+.4f} +- {pub['fast_diff_se']:.4f}: "
                     f"the protocols differ by {pub['protocol_diff_in_se']:+.1f} SE")
    return lines + block_pressure(s3, s2 or {}, rcz)


def block_pressure(s3, s2, rcz=None):
    """The lines of :func:`pressure_trend`: stress and stiffness as sigma / k_n."""
    t = pressure_trend(s3, s2, rcz)
    if t is None:
        return []
    lines = ["", "Stress and stiffness as one variable, the pressure P = sigma / k_n over the baseline's "
             "(`reproduction_fits.pressure_trend`; weighted least squares on log10 P; the stress series is sigma0.8, "
             "sigma7.5 and the baseline, the stiffness series the table above):", "",
             "| ensemble | P | Z (no rattlers) | r_c_eff |", "|---|---|---|---|"]
    for name, P, a in t["rows"]:
        lines.append(f"| {name} | {P:.3g} | {_pm(a['Z'], a['Z_se'], '%.3f')} | {_pm(a['r_span'], a['r_span_se'], '%.3f')} |")
    lines.append("")
    for q, what, fmt in (("Z", "Z", "%.3f"), ("r_span", "r_c_eff", "%.4f")):
        g = t[q]
        by = "; ".join(f"the {k} series alone {_pm(v[0], v[1], fmt)}" for k, v in g["by_series"].items())
        diff = (f", {g['series_diff_in_se']:+.1f} SE apart" if "series_diff_in_se" in g else "")
        lines.append(f"* {what} against log10 P, all {t['n']}: slope {_pm(g['slope'], g['slope_se'], fmt)} per decade, "
                     f"chi^2 = {g['chi2']:.1f} for {g['dof']} dof (p = {g['p_chi2']:.2g}); {by}{diff}")
    pr = t["predicted"]
    if pr is not None:
        lines.append(f"* the r_c_eff slope Z predicts (Z's slope x the r_c_eff-Z line's {rcz['slope']:.3f} per unit Z): "
                     f"{_pm(pr['slope'], pr['slope_se'], '%.4f')} per decade of P, i.e. "
                     f"{_pm(-pr['slope'], pr['slope_se'], '%.4f')} per decade of k_n at fixed sigma")
    return lines


def block_period(s3, old):
    """The lines of :func:`period_check`: the stiffness variants now (``s3``) against their superseded first series
    (``old``: :func:`~reproduction_fits.superseded_kn`); [] where no variant has both."""
    rows = period_check(s3, old or {})
    if not rows:
        return []
    lines = ["", "The stage runner's period (issue 30, B): the stiffness variants made again at the row's period in "
             "time against their first series (superseded, `part3/superseded/`: the runner's period in steps divided by "
             "f^(1/2) instead of multiplied; new minus old, combined SE, two-sided normal p; "
             "`reproduction_fits.period_check`):", "",
             "| variant | checkEvery, first series -> now | configurations, first series -> now | solid fraction, new - old | "
             "Z, new - old | r_c_eff, new - old |", "|---|---|---|---|---|---|"]
    for name, a, b, d in rows:
        cells = [name, f"{a['old']['checkEvery']} -> {params_of(name)['checkEvery']}", f"{a['n_configs']} -> {b['n_configs']}"]
        for q, fmt in (("phi", "%+.4f"), ("Z", "%+.3f"), ("r_span", "%+.4f")):
            diff, se, p = d[q]
            cells.append(f"{fmt % diff} +- {fmt.replace('+', '') % se} (p = {p:.2g})")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def block_part3(summary=None, fss=None, s2=None, old_kn=None):
    """Part 3's tables: the variants (``summary``), the FSS of r_c(mu) (``fss``), r_c_eff against Z, the stiffness
    test (``s2``: part 2's summaries) and the stage runner's period check (``old_kn``: the superseded first series
    of the stiffness variants, :func:`~reproduction_fits.superseded_kn`)."""
    s = compute(systems=PART3_ALL) if summary is None else summary
    fss = compute_part3_fss() if fss is None else fss
    lines = ["| variant | protocol | configurations | solid fraction | Z (no rattlers) | r_c_eff = mean r_span | "
             "r* = argmax Fbar_n | 95 % (bootstrap) | CPU-hours |", "|---|---|---|---|---|---|---|---|---|"]
    lines += _rows(PART3, s, 9, lambda name, spec: [name, spec["what"], f"0 (target {spec.get('n', N_CONFIG)})"],
                   lambda name, spec, a: [
                       # short of its target (configurations run, a corner-jammed one among them): the target
                       name, spec["what"], str(a["n_configs"]) + (
                           f" (target {a['target']})" if a["n_configs"] + len(a["jammed"]) < a["target"] else ""),
                       _pm(a["phi"], a["phi_se"], "%.4f"), _pm(a["Z"], a["Z_se"], "%.3f"),
                       _pm(a["r_span"], a["r_span_se"], "%.3f"), f"{a['r_peak']:.2f}", _ci(a["r_peak_ci"], "%.2f"),
                       f"{a['cpu_h']:.2f}"])
    lines += ["", "The FSS of r_c(mu) (granperc.stats.fss.FiniteSizeScaling over L = 10, 20, 30; mu = 0.5 is part 2's "
              "ensembles; 95 % intervals, regression and bootstrap):", "",
              "| mu | configurations at L = 10, 20, 30 (target) | r_c_eff(L) +- SE | r_c [95 %, regression] | "
              "[95 %, bootstrap] | nu [95 %] | Z at L = 10, 20, 30 |", "|---|---|---|---|---|---|---|"]
    for mu, v in fss.items():
        Ls = sorted(v["sizes"])
        per = v["per_L"]
        cells = [f"{mu:g}", ", ".join(f"{v['sizes'][L][0]} ({v['sizes'][L][1]})" for L in Ls),
                 ", ".join(_pm(per[L]["r_c_eff"], per[L]["r_c_eff_se"], "%.3f") if L in per else "-" for L in Ls)]
        cells += ([f"{v['r_c']:.3f} {_ci(v['r_c_ci'])}", _ci(v["r_c_ci_boot"]), f"{v['nu']:.2f} {_ci(v['nu_ci'], '%.2f')}"]
                  if "r_c" in v else [v.get("error", "needs all three sizes"), "", ""])
        cells.append(", ".join(_pm(per[L]["Z"], per[L]["Z_se"], "%.3f") if L in per else "-" for L in Ls))
        lines.append("| " + " | ".join(cells) + " |")
    fit = rc_against_z(s, fss)
    if fit is not None:
        lines += ["", f"r_c_eff(L = 20) against Z over the {fit['n']} L = 20 ensembles ({', '.join(fit['names'])}; "
                  f"weighted least squares, weights 1/SE^2, `reproduction_fits.rc_against_z`): slope "
                  f"{fit['slope']:.3f} +- {fit['slope_se']:.3f} per unit Z, 95 % {_ci(fit['slope_ci'])}; "
                  f"chi^2 = {fit['chi2']:.1f} for {fit['dof']} dof (p = {fit['p_chi2']:.2g}: "
                  + ("the line is consistent with their errors" if fit["p_chi2"] >= 0.05 else
                     "more scatter about the line than their errors allow, at the 5 % level")
                  + f"); Pearson r = {fit['pearson']:.2f}."]
    lines += block_kn(s, s2, fit)
    lines += block_period(s, old_kn)
    jam = {k: a.get("jammed") for k, a in s.items()}
    for v in fss.values():
        jam.update({k: j for k, j in v.get("jammed", {}).items() if k not in jam})
    lines += jammed_line(jam)
    n_var = len([k for k in s if k in PART3])
    lines += ["", f"Part 3 so far: {sum(a['cpu_h'] for a in s.values()):.2f} CPU-hours over {n_var} of "
              f"{len(PART3)} variants and {len(s) - n_var} of {len(PART3_FSS)} FSS sizes."]
    return lines


def block_part4(summary=None):
    """Part 4's table and wall profiles (``summary``: :func:`compute`'s)."""
    s = compute() if summary is None else summary
    lines = ["| system | protocol | configurations (states) | grains | solid fraction | Z (no rattlers) | "
             "mean r_span | r* = argmax Fbar_n | 95 % (bootstrap) | Fbar_n(r*) | <cos 2 theta> of P_cl(theta, r*) | "
             "CPU-hours |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    lines += _rows(SYSTEMS, s, 12, lambda name, spec: [name, spec["what"], f"0 (target {N_CONFIG})"],
                   lambda name, spec, a: [
                       name, spec["what"], f"{a['n_configs']} ({a['n_states']})", f"{a['grains']:.0f}",
                       _pm(a["phi"], a["phi_se"], "%.4f"), _pm(a["Z"], a["Z_se"], "%.3f"),
                       _pm(a["r_span"], a["r_span_se"], "%.3f"), f"{a['r_peak']:.2f}", _ci(a["r_peak_ci"], "%.2f"),
                       f"{a['fbar_max']:.3f}", _pm(a["pcl_cos2"], a["pcl_cos2_se"], "%.3f") if "pcl_cos2" in a else "(3D)",
                       f"{a['cpu_h']:.2f}"])
    lines += ["", f"Part 4 in all: {sum(a['cpu_h'] for a in s.values()):.2f} CPU-hours over {len(s)} of "
              f"{len(SYSTEMS)} systems (run.json of each: the CPU seconds of every job, from the campaign's ledger). "
              f"Bootstrap: {N_BOOT} resamples of the configurations (a sheared run's steady-state states "
              f"together), seed {BOOT_SEED}."]
    for scene in [sc for sc in SYSTEMS if SYSTEMS[sc]["profiles"] and sc in s]:
        lines += profile_lines(scene, load(scene), s[scene]["r_peak"], SYSTEMS[scene]["profiles"])
    return lines


def profile_lines(name, rec, r_peak, bin_width):
    """The lines of system ``name``'s wall profiles theta(z), sigma_yz(z) at r* (``rec``: its records)."""
    z, tm, tse, sm, sse, tn = profile_table(rec)
    return ["", f"{name}: theta(z) and sigma_yz(z) at r* = {r_peak:.2f} (bins of {bin_width:g} d_p; mean +- SE "
            "over configurations)", "", "| z | configurations | theta (deg) | sigma_yz |", "|---|---|---|---|"] + [
        f"| {z[k]:g} | {int(tn[k])} | {_pm(tm[k], tse[k], '%.1f')} | {_pm(sm[k], sse[k], '%.3f')} |"
        for k in range(len(z))]


#: The fixed exponents of the r*(L) fits besides part 2's FSS nu: 2D percolation's.
NU_PERC_2D = 4.0 / 3.0


def block_part4_sizes(s4, s_sizes, part2):
    """Part 4's size series: r*(L) and its fits beside part 2's FSS r_c (``s4``, ``s_sizes``: summaries;
    ``part2``: compute_part2's triple). Returns (lines, series, fits, nu of part 2)."""
    s2, _, fss2 = part2
    series = peak_series(s4, s_sizes, s2)
    nu2 = float(fss2["nu"]) if fss2 and "nu" in fss2 else NU_PERC_2D
    nus = {"nu = part 2": nu2, "nu = 4/3": NU_PERC_2D}
    lines = ["| system | size L | configurations (target) | grains | r* = argmax Fbar_n | 95 % (bootstrap) | "
             "Fbar_n(r*) | mean r_span | <cos 2 theta> of P_cl(theta, r*) | CPU-hours |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, rows in series.items():
        for size, sysname, a in rows:
            target = a.get("target")
            lines.append(f"| {sysname} | {size:g} | {a['n_configs']}" + (f" ({target})" if target else "")
                         + f" | {a['grains']:.0f} | {a['r_peak']:.2f} | {_ci(a['r_peak_ci'], '%.2f')} | "
                         f"{a['fbar_max']:.3f} | {_pm(a['r_span'], a['r_span_se'], '%.3f')} | "
                         + (_pm(a["pcl_cos2"], a["pcl_cos2_se"], "%.3f") if "pcl_cos2" in a else "") + " | "
                         f"{a['cpu_h']:.2f} |")
    missing = [k for k in SIZES4 if k not in s_sizes]
    if missing:
        lines += ["", "Not run yet: " + ", ".join(missing) + " (their estimated cost: the status table)."]
    lines += ["", f"Fits of r*(L) = r*_inf + a L^(-1/nu), weighted by 1/SE^2 (SE = the bootstrap half-width / 1.96, "
              f"at least the r grid's {R_GRID_STEP} / 12^(1/2); `reproduction_fits.peak_fits`), Student t intervals; "
              "\"with fit choice\": the smallest interval holding every fixed-exponent fit's 95 % interval and the "
              "free fit's r*_inf (unless its exponent ran to a bound of its range, 1/nu in "
              f"[{FREE_EXPONENT_BOUNDS[0]:g}, {FREE_EXPONENT_BOUNDS[1]:g}]).", "",
              f"| system | sizes | r*_inf, nu = {nu2:.3f} (part 2) | chi^2 / dof | r*_inf, nu = 4/3 | chi^2 / dof | "
              "nu free: r*_inf, nu | r*_inf with fit choice |", "|---|---|---|---|---|---|---|---|"]
    fits = {}
    for name, rows in series.items():
        f = fits[name] = peak_fits(rows, nus)
        if len(rows) < 2:
            continue
        cells = [name, ", ".join(f"{x:g}" for x in f["sizes"])]
        for label in nus:
            g = f["fixed"][label]
            cells += [f"{g['r_inf']:.3f} " + (_ci(g["r_inf_ci"]) if g["r_inf_ci"] else "(no dof)"),
                      f"{g['chi2']:.1f} / {g['dof']}"]
        fr = f["free"]
        free = ("(needs 4 sizes)" if not fr else f"{fr['r_inf']:.3f}, {fr['nu']:.2f}" + (
            " (nu at the bound of its range: not determined by these sizes; not in the union)" if fr["at_bound"] else ""))
        lines.append("| " + " | ".join(cells + [free,
                                               _ci(f["union"]) if f["union"] else "(needs 3 sizes)"]) + " |")
    if fss2 and "r_c" in fss2:
        lines += ["", f"Part 2's FSS (iso2d, L = {', '.join(f'{x:g}' for x in fss2['sizes'])}): r_c = "
                  f"{fss2['r_c']:.3f} {_ci(fss2['r_c_ci_boot'])} (bootstrap), nu = {nu2:.3f}."]
    for name, rows in series.items():   # the wall profiles at the largest size recorded above the small default
        size, sysname, a = rows[-1]
        spec = spec_of(sysname)
        rec = load(sysname) if sysname in SIZES4 and spec["profiles"] else None
        if rec is None or "profiles" not in rec:
            continue
        lines += profile_lines(sysname, rec, a["r_peak"], spec["profiles"])
    lines += ["", f"Size series so far: {sum(a['cpu_h'] for a in s_sizes.values()):.2f} CPU-hours over "
              f"{len(s_sizes)} of {len(SIZES4)} larger sizes."]
    return lines, series, fits, nu2


#: Projected CPU-hours of ONE configuration at the publication's scale with the published contact model,
#: from the measured dense throughput of each scene (docs/scenes-2d.md, docs/scenes-3d.md: projected, not
#: run to the end; measured before issue 15's cut, which took 8-21 % off a step). Ranges: the middle value.
#: pointforce2d from its measured bed at KE/grain < 1e-12 instead (the noise study's 2W = 80 force run: 829 601
#: steps, 3204 CPU-s, ~3300 grains, static at t = 387 and again at 523): x 5152/3300 grains, x (100/80)^1.8 in
#: settling time (2W = 40 -> 80 took 3.5x as long: t 150 -> 523), x 5.17 steps per time unit (dt ~ k_n^(-1/2)
#: / dtDiv: (1.336e5 / 2e4)^(1/2) x 50 / 25): about 11 h, not the hour the throughput at the small default's
#: 1e-6 gave.
PAPER_CONFIG_H = {"iso2d": 8.5, "uniaxial2d": 8.5, "shear2d": 2160.0, "pointforce2d": 11.0, "silo2d": 38.0,
                  "silo3d": 360.0, "column3d": 864.0}
#: The publication-scale design: part 2 the FSS at these L with 50 configurations each (docs/ensemble-size.md's
#: minimum; a configuration's cost ~ L^2); part 3 the variants x 30 at L = 100 (each at its ``cost``) and the
#: FSS of 3 friction coefficients; part 4 30 per system at the paper's geometry.
PAPER_FSS_SIZES = (25, 50, 75, 100)
PAPER_FSS_N = 50
CORES = (1, 100, 1000)


def _paper_designs():
    # the variants (not the published protocol's check), each at its ``cost`` (k_n x f: the steps ~ f^(1/2))
    design = [spec for name, spec in PART3.items() if name not in KN_PUBLISHED_CHECK]
    nv = len(design)
    costs = [spec.get("cost", 1.0) for spec in design]
    cost3, max_cost3 = sum(costs), max(costs)
    fss = sum((L / 100.0) ** 2 for L in PAPER_FSS_SIZES) * PAPER_FSS_N * PAPER_CONFIG_H["iso2d"]
    rows = [("2: 2D isotropic FSS", f"L = {', '.join(map(str, PAPER_FSS_SIZES))}, {PAPER_FSS_N} each",
             PAPER_FSS_N * len(PAPER_FSS_SIZES), fss, PAPER_CONFIG_H["iso2d"]),
            ("3: stress, friction, stiffness", f"{nv} variants x 30 at L = 100, FSS of 3 mu as part 2",
             nv * 30 + 3 * PAPER_FSS_N * len(PAPER_FSS_SIZES),
             cost3 * 30 * PAPER_CONFIG_H["iso2d"] + 3 * fss, PAPER_CONFIG_H["iso2d"] * max_cost3)]
    four = sum(30 * PAPER_CONFIG_H[s] for s in SYSTEMS)
    rows.append(("4: six anisotropic systems", "30 each at the paper's geometry", 30 * len(SYSTEMS), four,
                 max(PAPER_CONFIG_H[s] for s in SYSTEMS)))
    return rows


def _wall_h(total_h, n_jobs, longest_h, cores):
    """Wall hours of ``n_jobs`` single-core jobs on ``cores`` cores: a lower bound (greedy scheduling: within 2x)."""
    return max(longest_h, total_h / min(cores, n_jobs))


def _fmt_h(h):
    return f"{h:.1f} h" if h < 48 else f"{h / 24:.0f} days" if h < 24 * 365 else f"{h / 24 / 365:.1f} years"


def block_exponents(fss):
    """The generated lines of part 1's exponents (fss.json's "exponents", ``reproduction_rgg.exponents``): per
    exponent its fits with their 95 % intervals and chi^2, the local exponents pair by pair, and which candidate
    values are excluded."""
    ex = fss.get("exponents") or {}
    lines = []
    for key, name, digits in (("nu", "nu (from the width Delta(L))", 3), ("gamma_over_nu", "gamma/nu (from the "
                              "S peak, parabola through the grid maximum)", 3)):
        e = ex.get(key)
        if not e:
            continue
        fmt = f"%.{digits}f"
        lines += ["", f"| {name}: fit, weighted by 1/SE^2 | sizes | value | 95 % | dof | chi^2/dof | p(chi^2) |",
                  "|---|---|---|---|---|---|---|"]
        for f in e["fits"]:
            om = f" (omega = {f['omega']:.2f} [{f['omega_ci'][0]:.2f}, {f['omega_ci'][1]:.2f}])" \
                if f["correction"] == "omega free" and f["omega_ci"] else ""
            lines.append(f"| {f['correction']}{om} | {f['sizes'][0]:g}-{f['sizes'][-1]:g} ({len(f['sizes'])}) | "
                         f"{f['value']:.{digits}f} | {_ci(f['ci'], fmt) if f['ci'] else '(no dof)'} | {f['dof']} | "
                         + (f"{f['chi2_per_dof']:.2f} | {f['p_chi2']:.3f} |" if f["p_chi2"] is not None else "| |"))
        lines += ["", "Pair by pair: " + "; ".join(f"{x['sizes'][0]:g}-{x['sizes'][1]:g}: {x['value']:.3f} +- "
                                                  f"{x['se']:.3f}" for x in e["local"]) + " (value +- SE)."]
        lines.append("Candidates: " + "; ".join(
            f"{c} = {v['value']:.4f}: outside the interval of {v['excluded_by']} of the {v['acceptable']} "
            f"fits with p(chi^2) >= 0.05; excluded by every such fit with a correction: "
            f"{ {True: 'YES', False: 'no', None: 'no such fit'}[v['excluded']]}" for c, v in e["verdict"].items()) + ".")
    return lines
