"""docs/benchmarks.md from the records of the analysis benchmarks (benchmarks/analysis_speed.py, parts a-d) and
of the RGG finite-size scaling (benchmarks/rgg_fss.py): :func:`render_doc`. The sections that other
benchmarks write into the same document are kept (:func:`foreign_sections`).
"""

from __future__ import annotations

import os

import numpy as np


def _fmt_t(ts, cpu=None):
    ts = np.atleast_1d(ts)
    if len(ts) == 1:
        txt = f"{ts[0]:.3g} s"
    else:
        txt = f"{np.median(ts):.3g} s (min {np.min(ts):.3g}, {len(ts)} runs)"
    if cpu is not None:
        txt += f"; CPU {np.median(cpu):.3g} s"
    return txt


def acceptance_summary(an, fss):
    """Markdown table of the issue's acceptance criteria with the measured numbers."""
    rows = []
    a, b, cs, d = an.get("a"), an.get("b"), an.get("c"), an.get("d")
    if a:
        t = float(np.median(a["t_fast100"]))
        cpu = a.get("cpu_t_fast100")
        rows.append((f"(a) all-r, 100 %-seed analysis of the 2D {a['n_grains']}-grain state <= 0.5 s (1 thread)",
                     f"{t:.2f} s wall" + (f", {np.median(cpu):.2f} s CPU" if cpu else ""), t <= 0.5))
        if a.get("t_fast100_jobs2"):
            t2 = float(np.median(a["t_fast100_jobs2"]))
            rows.append(("(a) the same with the default `SeededClusters(n_jobs='auto')` (all cores: 2 here; "
                         "bit-identical results)", f"{t2:.2f} s wall", t2 <= 0.5))
        rows.append(("(a) >= 1000x faster than naive at 10 % seeds", f"{a['ratio10']:.0f}x", a["ratio10"] >= 1000))
        same = a["P_mismatch"] == 0 and a["sizes_maxdiff"] == 0 and a["spanning_mismatch"] == 0 \
            and a.get("sizes_maxdiff_full_r", 0) == 0 and a.get("spanning_mismatch_full_r", 0) == 0 \
            and a["S_subset_maxdiff"] == 0 and a["r_span_absdiff"] < 1e-12
        rows.append(("(a) equal results where they overlap (P, r_span, sizes, spanning, S)",
                     f"{a['P_mismatch']} P mismatches; differences: r_span {a['r_span_absdiff']:.2g}, sizes "
                     f"{a['sizes_maxdiff']}, S {a['S_subset_maxdiff']:.2g}", same))
    if b:
        gib = b["peak_rss_kib"] / 2**20
        rows.append((f"(b) 3D, {b['n_grains']} grains: build + exact P + S(100 %) <= 60 s", f"{b['t_total']:.1f} s",
                     b["t_total"] <= 60))
        rows.append(("(b) ... and <= 8 GiB", f"{gib:.2f} GiB", gib <= 8))
    if cs:
        cs = cs if isinstance(cs, list) else [cs]
        for c in cs:
            rows.append((f"(c) RGG L = {c['L']:g} ({c['n_points']:.0f} points): r_span <= 0.05 s per configuration",
                         f"{c['t_rspan_median'] * 1e3:.0f} ms", c["t_rspan_median"] <= 0.05))
    if d:
        rows.append(("(d) speed-accuracy chart", f"figures/{d['figure']}", True))
    if fss:
        rows.append((f"RGG ensemble L = {', '.join(f'{x:g}' for x in fss['sizes'])} x {fss['count']} graphs "
                     "through rgg + fss < 15 min", f"{fss['total_time'] / 60:.1f} min", fss["total_time"] < 900))
    if not rows:
        return []
    out = ["## Acceptance summary", "", "| criterion (issue 2) | measured | |", "|---|---|---|"]
    out += [f"| {c} | {m} | {'met' if ok else '**NOT met**'} |" for c, m, ok in rows]
    out += ["", "Times on the shared 2-core machine (load averages in each section).", ""]
    return out


def packing_section(an):
    """Markdown lines on the synthetic packings used by (a), (b) and (d)."""
    a, b = an.get("a"), an.get("b")
    if not (a or b):
        return []
    out = ["## The synthetic packings", "",
           "`granperc.generators.synthetic.jammed_packing`: polydisperse frictionless spheres (diameters uniform in "
           "[0.8, 1.2]) at random positions at a packing fraction above jamming (default 0.85 in 2D, 0.655 "
           "in 3D, over the gap between the wall rows), then FIRE minimisation of the harmonic overlap "
           "energy (compiled steps, cKDTree Verlet lists) between two rows of fixed wall particles "
           "(periodic in x, and z in 3D). Contacts are the overlapping pairs, fn = 1.336e5 x overlap. "
           "Stopping rule: rms net force / mean contact force < 1e-3 (2D), 1e-2 (3D, which relaxes much "
           "more slowly near jamming). The isostatic coordination of frictionless spheres is 2 dim.", "",
           "| packing | grains | contacts | Z (all grains) | Z (non-rattlers) | rattlers | time to make |",
           "|---|---|---|---|---|---|---|"]
    if a:
        out.append(f"| 2D, (a) | {a['n_grains']} | {a['n_contacts']} | {a['z_mean']:.3f} | {a['z_nonrattler']:.3f} | "
                   f"{a['n_rattlers']} | {a['packing_time_s']:.1f} s |")
    if b:
        out.append(f"| 3D, (b) | {b['n_grains']} | {b['n_contacts']} | {b['z_mean']:.3f} | {b['z_nonrattler']:.3f} | "
                   f"{b['n_rattlers']} | {b['packing_time_s']:.0f} s |")
    out += ["", "Both are somewhat above isostatic (4 and 6) because the default packing fractions are a "
            "little above jamming, which keeps the minimisation short; `phi` closer to jamming lowers Z "
            "(3D, 2e4 grains: Z = 6.67 at phi = 0.652, 7.12 at 0.665) at a higher cost.", ""]
    return out


def _stamp(x):
    x = x[0] if isinstance(x, list) else x
    r = x.get("run") if isinstance(x, dict) else None
    if not r:
        return []
    la = tuple(round(v, 2) for v in r.get("loadavg_start", ()))
    lb = tuple(round(v, 2) for v in r.get("loadavg_end", ()))
    return [f"_Run {r.get('date')}, git {r.get('commit')}, load average {la} at start, {lb} at end._", ""]


def render_doc(path_md, analysis=None, fss=None, quick=False):
    """Write docs/benchmarks.md from the results dicts (either may be None)."""
    L = ["# granperc benchmarks", ""]
    L += ["Made by `/usr/bin/python3 benchmarks/analysis_speed.py` (parts a-d) and "
          "`/usr/bin/python3 benchmarks/rgg_fss.py` (RGG finite-size scaling); raw numbers in "
          "`benchmarks/results/*.json`. Times are wall-clock seconds (`time.perf_counter`). "
          "**The machine is shared**: other engineers' tests and YADE runs may run at the same "
          "time (the load averages of each run are given), so absolute times can be pessimistic and noisy; the "
          "fast/naive ratios are measured in one process, back to back, and are the robust numbers. "
          "Where given, 'CPU' is the process CPU time of the same call (`time.process_time`): for "
          "single-threaded code it is close to what the wall time would be on an idle machine. "
          "No wall time is asserted in a test.", "",
          "YADE (DEM) throughput, 2D and 3D, one and two threads: [dem-benchmark.md](dem-benchmark.md) "
          "(`benchmarks/dem.py`). RGG generation speed: [rgg-speed.md](rgg-speed.md) (`benchmarks/rgg_speed.py`). "
          "The speed of issue 33 (RGG r_span at L = 160 and 1280, cluster curves), old code against new: the "
          "section 'Speed of the analysis (issue 33)' below (`benchmarks/speed33.py`). "
          "Export formats: [viewers.md](viewers.md) (`benchmarks/export_speed.py`).", ""]
    if quick:
        L += ["**QUICK RUN (small sizes): not the reference numbers.**", ""]
    info = (analysis or fss or {}).get("machine", {})
    if info:
        L += ["## Machine", "",
              f"- date: {info.get('date')}; granperc {info.get('granperc')} (git {info.get('commit')})",
              f"- CPU: {info.get('cpu')}, `nproc` = {info.get('nproc')}; {info.get('platform')}",
              f"- Python {info.get('python')}, numpy {info.get('numpy')}, scipy {info.get('scipy')}, "
              f"python-igraph {info.get('igraph')}, numba {info.get('numba')}",
              f"- load average at start {tuple(round(x, 2) for x in info.get('loadavg_start', ()))}"
              + (f", at end {tuple(round(x, 2) for x in info.get('loadavg_end', ()))}" if info.get("loadavg_end") else ""),
              ""]
    L += acceptance_summary(analysis or {}, fss)
    L += packing_section(analysis or {})
    a = (analysis or {}).get("a")
    if a:
        ok_t = np.median(a["t_fast100"]) <= 0.5
        ok_r = a["ratio10"] >= 1000
        L += ["## (a) 2D state, fast path against the naive baseline", ""] + _stamp(a) + [
              f"State: `granperc.generators.synthetic.jammed_packing(n={a['n_grains']}, dim=2, seed=0)` "
              f"({a['n_particles']} particles with the wall rows, {a['n_contacts']} contacts, "
              f"{a['n_directed']} directed contacts, {a['n_edges']} triplet edges; mean coordination "
              f"{a['z_mean']:.3f}, {a['z_nonrattler']:.3f} without the {a['n_rattlers']} rattlers; made in "
              f"{a['packing_time_s']:.1f} s). Grid: {a['n_r']} r values 0..1. Fast path = "
              f"`TripletGraph` + `Percolation` + `SeededClusters` (default `spanning_sample={a.get('spanning_sample_default')}`), timed "
              "after a numba warm-up.", "",
              "| quantity | time |", "|---|---|",
              f"| graph build, triplet CSR included (built lazily on first use) | {_fmt_t(a['t_graph'], a.get('cpu_t_graph'))} |",
              f"| graph + exact P, r_span (all r) | {_fmt_t(a['t_graph_perc'], a.get('cpu_t_graph_perc'))} |",
              f"| fast, all r, 10 % seeds ({a['n_seeds10']}) | {_fmt_t(a['t_fast10'], a.get('cpu_t_fast10'))} |",
              f"| **fast, all r, 100 % seeds ({a['n_seeds100']})** | **{_fmt_t(a['t_fast100'], a.get('cpu_t_fast100'))}** |",
              f"| fast, all r, 100 % seeds, default `SeededClusters(n_jobs='auto')` (2 threads on the 2 cores) | {_fmt_t(a['t_fast100_jobs2'], a.get('cpu_t_fast100_jobs2'))} |",
              f"| fast, all r, 100 % seeds, `spanning_sample=0` (no full search of spanning clusters: Fbar, N undefined below r_span) | {_fmt_t(a['t_fast100_nospan'], a.get('cpu_t_fast100_nospan'))} |",
              f"| fast clusters, 10 % seeds, `spanning_sample='all'` (exact Fbar, N) | {_fmt_t(a['t_fast10_exact_clusters'])} |",
              f"| naive P on the grid ({a['n_r']} BFS) | {a['t_naive_perc_grid']:.3g} s |",
              f"| naive exact r_span (bisection over edge weights) | {a['t_naive_perc_bisect']:.3g} s |",
              f"| naive clusters, {a['naive_seeds']} seeds x {a['n_r']} r (measured) | {a['t_naive_clusters_subset']:.3g} s |",
              f"| naive, all r, 10 % seeds (extrapolated per seed) | {a['t_naive10_est']:.4g} s |",
              f"| naive, all r, 100 % seeds (extrapolated per seed) | {a['t_naive100_est']:.4g} s |",
              "",
              (lambda w, cpu: f"- Work of the fast path's pruned searches (100 % seeds): each seed is searched from its "
               f"first non-spanning level up; the clusters at that level hold {w['sum']:.3g} contacts in all "
               f"(mean {w['mean']:.0f}, median {w['median']:.0f}, max {w['max']}), with {w['edges_per_vertex']:.2f} "
               f"triplet edges per directed contact: at most about {2 * w['sum'] * w['edges_per_vertex']:.2g} edge "
               f"visits (both directions of every contact), so the {cpu:.3g} s CPU of the `spanning_sample=0` row "
               f"is at least {cpu / (2 * w['sum'] * w['edges_per_vertex']) * 1e9:.1f} ns per edge visit. The "
               "remaining factor to 0.5 s can come from a tighter inner loop (a few ns per visit), from sharing "
               "work between seeds, or from more threads.")(a["work_first_nonspanning"], float(np.median(a["cpu_t_fast100_nospan"])))
              if a.get("work_first_nonspanning") else "",
              f"- ratio naive/fast at 10 % seeds: **{a['ratio10']:.0f}x** (acceptance >= 1000x: "
              f"{'met' if ok_r else 'NOT met'}); at 100 % seeds {a['ratio100']:.0f}x; against the exact "
              f"(`spanning_sample='all'`) fast mode at 10 %: {a['ratio10_exact']:.0f}x.",
              f"- fast all-r 100 %-seed analysis with one thread: median {np.median(a['t_fast100']):.3g} s per state "
              f"(acceptance <= 0.5 s: {'met' if ok_t else 'NOT met'} with one thread)"
              + (f"; CPU time {np.median(a['cpu_t_fast100']):.3g} s with one thread, wall "
                 f"{np.median(a['t_fast100_jobs2']):.3g} s with the default `n_jobs='auto'` (2 threads, same bits); with `spanning_sample=0` "
                 f"(no full search of spanning clusters) still {np.median(a['cpu_t_fast100_nospan']):.3g} s CPU, "
                 "i.e. the pruned searches of the non-spanning levels alone cost that much."
                 if a.get("cpu_t_fast100") else "."),
              f"- The naive cluster search was run on {a['naive_seeds']} seeds drawn at random from the fast "
              "path's 10 % seeds, on the full grid; its time per seed is multiplied by the seed counts "
              "(a full naive run at 10 % would take the extrapolated time above). The naive percolation "
              "runs in full.",
              f"- Check of the extrapolation: the naive search with all {a['n_seeds10']} seeds of the 10 % set at "
              f"r = {', '.join(f'{x:g}' for x in a.get('naive_full_r', []))} took {a.get('t_naive_full_r', float('nan')):.4g} s, "
              f"against {a.get('t_naive_full_r_predicted', float('nan')):.4g} s predicted from the {a['naive_seeds']}-seed subset.",
              "", "Agreement on shared seeds and every r:", "",
              (lambda t: f"- triplet graph: {t['n_fast']} edges from `TripletGraph`, {t['n_naive']} from the "
               f"independent Python build (`naive.naive_triplets`); {t['missing']} missing, {t['extra']} extra, "
               f"max |weight difference| {t['max_weight_diff']:.2g}")(a["triplets"]) if a.get("triplets") else "",
              f"- P(r): {a['P_mismatch']} mismatches over {a['n_r']} r values; r_span fast "
              f"{a['r_span']:.12g}, naive (bisection) {a['r_span_naive']:.12g}, |difference| {a['r_span_absdiff']:.3g}",
              f"- cluster sizes (exact mode): max |difference| {a['sizes_maxdiff']} over {a['pairs_compared']} "
              f"(seed, r) pairs; spanning flags: {a['spanning_mismatch']} mismatches",
              f"- all 10 % seeds at those r values against the exact fast mode: max |size difference| "
              f"{a.get('sizes_maxdiff_full_r')} over {a.get('pairs_compared_full_r')} (seed, r) pairs, spanning "
              f"flags {a.get('spanning_mismatch_full_r')} mismatches, max |difference| of S "
              f"{a.get('S_full_r_maxdiff', float('nan')):.3g}, Fbar_n {a.get('Fbar_full_r_maxdiff', float('nan')):.3g}, "
              f"N {a.get('N_full_r_maxdiff', float('nan')):.3g}",
              f"- cluster sizes (default mode, where known): max |difference| {a['sizes_maxdiff_default']} over "
              f"{a['pairs_compared_default']} pairs",
              f"- S(r) of the shared seeds: max |difference| {a['S_subset_maxdiff']:.3g} "
              f"(undefined at the same r: {a['S_subset_nan_equal']})",
              f"- 10 % seeds, default vs exact spanning sampling: max |Fbar difference| "
              f"{a['fbar_stratified_maxdiff10']:.3g} (the stratified estimate of the spanning part), "
              f"max |S difference| {a['S_10_vs_exact_maxdiff']:.3g}",
              "", f"![S(r), Fbar(r), P(r)](figures/{a['figure']})", ""]
    b = (analysis or {}).get("b")
    if b:
        gib = b["peak_rss_kib"] / 2**20
        ok = b["t_total"] <= 60 and gib <= 8
        pk = b.get("packing", {})
        L += [f"## (b) 3D state of {b['n_grains']} grains", ""] + _stamp(b) + [
              f"State: `jammed_packing(n={b['n_grains']}, dim=3, seed=0)` ({b['n_particles']} particles, "
              f"{b['n_contacts']} contacts, {b['n_directed']} directed contacts, {b['n_edges']} triplet edges; "
              f"Z = {b['z_mean']:.3f}, {b['z_nonrattler']:.3f} without {b['n_rattlers']} rattlers; "
              f"made in {b['packing_time_s']:.0f} s, {pk.get('iterations')} FIRE steps, residual "
              f"{pk.get('residual', float('nan')):.2g}, cached in `benchmarks/cache/`).", "",
              "| step | time |", "|---|---|",
              f"| load state (.npz) | {b['t_load']:.3g} s |",
              f"| graph build | {b['t_graph']:.3g} s |",
              f"| exact P, r_span | {b['t_perc']:.3g} s |",
              f"| S etc. with 100 % seeds ({b['n_seeds']}) | {b['t_clusters']:.3g} s |",
              f"| **build + P + S** | **{b['t_total']:.3g} s** (CPU {b.get('cpu_total', float('nan')):.3g} s) |", ""]
        if b.get("t_clusters_nospan") is not None:
            L += [f"Of the cluster time, the full searches of the {b.get('spanning_sample_default')} sampled spanning clusters (default "
                  f"`spanning_sample`) cost about {b['t_clusters'] - b['t_clusters_nospan']:.3g} s: the same call with "
                  f"`spanning_sample=0` takes {b['t_clusters_nospan']:.3g} s.", ""]
        L += [
              f"Peak memory (ru_maxrss of the child process): **{gib:.2f} GiB** (after imports and warm-up "
              f"{b['rss_after_warmup_kib'] / 2**20:.2f} GiB, after loading the state "
              f"{b['rss_after_load_kib'] / 2**20:.2f} GiB). Acceptance (<= 60 s and <= 8 GiB): "
              f"{'met' if ok else 'NOT met'}. r_span = {b['r_span']}, peak S = {b['S_max']} at r = {b['r_at_S_max']}.", ""]
    cs = (analysis or {}).get("c")
    if cs:
        cs = cs if isinstance(cs, list) else [cs]
        L += ["## (c) random geometric graphs: time per configuration for r_span", ""] + _stamp(cs) + [
              "`granperc.generators.rgg.random_geometric_graph(L, seed)`, L in units of the connection distance R "
              "(B's convention, N = round(6 L^2 / pi)); the issue's \"L = 160, about 19,000 points\" does "
              "not fit it (L = 160 gives 48,892 points; about 19,000 points is L = 100), so both are timed. "
              "Time = `Percolation().compute(state)`: graph build + exact r_span on both axes.", "",
              "| L | graphs | points | links | generation | graph + r_span, median | max | r_span (mean +- sd) |",
              "|---|---|---|---|---|---|---|---|"]
        for c in cs:
            L.append(f"| {c['L']:g} | {c['count']} | {c['n_points']:.0f} | {c['n_links']:.0f} | "
                     f"{np.median(c['t_generate']) * 1e3:.0f} ms | **{c['t_rspan_median'] * 1e3:.0f} ms** | "
                     f"{c['t_rspan_max'] * 1e3:.0f} ms | {c['r_span_mean']:.4f} +- {c['r_span_sd'] or 0:.4f} |")
        if cs[0].get("t_graph_median") is not None:
            L += ["", "Separately timed halves (medians): " + "; ".join(
                f"L = {c['L']:g}: `TripletGraph().compute` {c['t_graph_median'] * 1e3:.0f} ms, then "
                f"`Percolation().compute(graph)` {c['t_perc_median'] * 1e3:.0f} ms" for c in cs) + "."]
        ok = all(c["t_rspan_median"] <= 0.05 for c in cs)
        L += ["", "Process CPU time of the same calls (median): " + "; ".join(
            f"L = {c['L']:g}: {c.get('cpu_rspan_median', float('nan')) * 1e3:.0f} ms" for c in cs) + ".",
            "", f"Acceptance (<= 50 ms per configuration): {'met' if ok else 'NOT met'}.", ""]
    d = (analysis or {}).get("d")
    if d:
        L += ["## (d) speed against accuracy of the seed fraction", ""] + _stamp(d) + [
              f"{d['n_states']} 2D packings of {d['n_grains']} grains, {d['n_seed_numbers']} seed numbers per "
              "fraction. Reference: 100 % seeds with `spanning_sample='all'` (exact), "
              f"{np.mean(d['ref_time']):.3g} s per state. Tested settings use the default "
              f"`spanning_sample={d.get('spanning_sample_default')}`. Error = mean over the r grid of |x(r) - x_ref(r)| / x_ref(r) "
              "(where x_ref is defined; an undefined estimate counts as error 1), and relative error of the "
              "peak of S; mean +- standard error over states x seed numbers.", "",
              "| seed fraction | time (s) | err S(r) | err Fbar_n(r) | err peak S |", "|---|---|---|---|---|"]
        for s in d["summary"]:
            L.append(f"| {s['fraction'] * 100:g} % | {s['time'][0]:.3g} | {s['err_S'][0]:.3g} +- {s['err_S'][1]:.2g} | "
                     f"{s['err_Fbar'][0]:.3g} +- {s['err_Fbar'][1]:.2g} | {s['err_Smax'][0]:.3g} +- {s['err_Smax'][1]:.2g} |")
        if d.get("span_summary"):
            L += ["", "Exact versus sampled spanning clusters (100 % seeds): `spanning_sample` spanning "
                  "clusters are searched in full and the spanning part of Fbar_n and N is estimated from them "
                  "(stratified); 'all' is exact. Errors against the exact reference as above.", "",
                  "| spanning_sample | time (s) | err Fbar_n(r) | err N(r) | r values with Fbar undefined |",
                  "|---|---|---|---|---|"]
            for s in d["span_summary"]:
                L.append(f"| {s['spanning_sample']} | {s['time'][0]:.3g} | {s['err_Fbar'][0]:.3g} +- {s['err_Fbar'][1]:.2g} | "
                         f"{s['err_N'][0]:.3g} +- {s['err_N'][1]:.2g} | {s['undefined_Fbar']} |")
            L.append(f"| all (reference) | {np.mean(d['ref_time']):.3g} | 0 | 0 | 0 |")
        L += ["", f"![speed vs accuracy](figures/{d['figure']})", ""]
    if fss:
        L += fss_section(fss)
    L += foreign_sections(path_md, {x for x in L if x.startswith("## ")})
    with open(path_md, "w") as f:
        f.write("\n".join(L) + "\n")


def foreign_sections(path_md, own):
    """The lines of the ``## ... (issue N)`` sections of the existing ``path_md`` whose heading is not in
    ``own``: those other benchmarks write there (benchmarks/rgg_speed.py, campaign_overhead.py, speed33.py), kept
    as they are after this script's own sections. Empty when the file does not exist."""
    if not os.path.exists(path_md):
        return []
    with open(path_md) as f:
        text = f.read()
    out, keep = [], False
    for line in text.splitlines():
        if line.startswith("## "):
            keep = "(issue " in line and line not in own
        elif line.startswith("# "):
            keep = False
        if keep:
            out.append(line)
    while out and not out[-1].strip():
        out.pop()
    return (["", *out, ""] if out else [])


def _num(x, fmt=".4g"):
    return "unbounded" if x is None else format(float(x), fmt)


def _ci(v):
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        return "n/a"
    return f"[{_num(v[0])}, {_num(v[1])}]"


def fss_section(fss):
    """Markdown lines of the RGG finite-size-scaling benchmark (benchmarks/rgg_fss.py)."""
    sizes = ", ".join(f"{x:g}" for x in fss["sizes"])
    L = ["## RGG finite-size scaling through the CLI", "",
         f"`granperc rgg --size L --count {fss['count']} --seed {fss['seed']} -o DIR --jobs {fss['jobs']}`"
         + ("" if fss.get("clusters", True) else " --no-clusters")
         + f" for L = {sizes} (L in units of the connection distance R, B's `granperc.generators.rgg` convention), "
         "then `granperc fss DIR... -o DIR`; each command a separate process started by "
         "`benchmarks/rgg_fss.py`, default 10 % seeds and r grid step 0.01. Run on "
         f"{fss.get('machine', {}).get('date')}, load average at start "
         f"{tuple(round(x, 2) for x in fss.get('machine', {}).get('loadavg_start', ()))}, at end "
         f"{tuple(round(x, 2) for x in fss.get('machine', {}).get('loadavg_end', ()))}.", "",
         "| step | time |", "|---|---|"]
    for step, t in fss["times"].items():
        L.append(f"| {step} | {t:.1f} s |")
    tot = fss["total_time"]
    L += [f"| **total, end to end** | **{tot:.1f} s ({tot / 60:.1f} min)** |", "",
          f"Acceptance (< 15 min on this 2-core machine): {'met' if tot < 900 else 'NOT met'}.", ""]
    res = fss.get("fss", {})
    L += ["| quantity | value | 95 % CI (regression) | 95 % CI (bootstrap) |", "|---|---|---|---|",
          f"| r_c | {_num(res.get('r_c'))} | {_ci(res.get('r_c_ci'))} | {_ci(res.get('r_c_ci_bootstrap'))} |",
          f"| nu | {_num(res.get('nu'))} | {_ci(res.get('nu_ci'))} | {_ci(res.get('nu_ci_bootstrap'))} |",
          f"| gamma/nu | {_num(res.get('gamma_over_nu'))} | {_ci(res.get('gamma_over_nu_ci'))} | |", "",
          f"Estimator: {res.get('estimator', '')}. With three sizes the regression has "
          f"{res.get('dof', '?')} degree(s) of freedom, so its intervals are wide. 2D percolation has "
          "nu = 4/3 and gamma/nu = 43/24 = 1.79.", ""]
    per = res.get("per_L") or []
    if per:
        L += ["| L | n | r_c_eff | Delta | S_max (at r) |", "|---|---|---|---|---|"]
        for p in per:
            smax = p.get("S_max")
            L.append(f"| {p['L']:g} | {p['n']} | {p['r_c_eff']:.4f} +- {p['r_c_eff_se']:.4f} | "
                     f"{p['Delta']:.4f} +- {p['Delta_se']:.4f} | "
                     + (f"{smax:.1f} ({p.get('r_S_max')})" if smax is not None else "n/a") + " |")
        L.append("")
    for fig in fss.get("figures", []):
        L.append(f"![{fig}](figures/{fig})")
    L.append("")
    return L
