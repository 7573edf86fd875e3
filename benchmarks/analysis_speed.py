#!/usr/bin/python3
"""Benchmarks of the granperc analysis: one command.

    /usr/bin/python3 benchmarks/analysis_speed.py            # full run, writes docs/benchmarks.md
    /usr/bin/python3 benchmarks/analysis_speed.py --quick    # small sizes, writes benchmarks/cache/quick/

Parts (``--parts a,b,c,d``):

(a) 2D jammed packing of ~1e4 grains (granperc.generators.synthetic): exact P and r_span
    on the 101-point grid, S(r) with 10 % and 100 % seeds, fast path against
    the naive igraph baseline (benchmarks/naive.py) in the same process:
    times, ratio and agreement on shared seeds;
(b) 3D packing of ~1.5e5 grains: graph build + exact P + S with 100 % seeds,
    time and peak memory (in a child process, so the peak RSS is the
    analysis's own);
(c) random geometric graphs at L = 160: time per configuration for r_span;
(d) speed against accuracy of the seed fraction (1 % ... 100 %): error of
    S(r) and Fbar_n(r) against the exact 100 %-seed result, and the time.

Results go to ``benchmarks/results/analysis.json`` and, rendered together
with ``benchmarks/results/rgg_fss.json`` (benchmarks/rgg_fss.py), to
``docs/benchmarks.md``; figures to ``docs/figures/``. Wall times are
measured, never asserted in tests.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, REPO)

from granperc.provenance import cpu_model, git_commit  # noqa: E402
from granperc.analysis.clusters import SeededClusters  # noqa: E402
from granperc.analysis.graph import TripletGraph, default_r_grid  # noqa: E402
from granperc.analysis.percolation import Percolation  # noqa: E402
from granperc.generators.synthetic import cached_packing, coordination  # noqa: E402

CACHE = os.path.join(HERE, "cache")
#: r values at which the naive baseline runs with every one of the 10 % seeds
NAIVE_FULL_R = (0.2, 0.6, 0.7, 0.8)
RESULTS = os.path.join(HERE, "results")
FIGS = os.path.join(REPO, "docs", "figures")


# ------------------------------------------------------------------ helpers
def machine_info():
    """Machine, load, date and software versions (for the report)."""
    import igraph
    import numba
    import scipy

    cpu = cpu_model()
    commit = git_commit()
    from granperc import __version__

    return dict(
        date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        nproc=os.cpu_count(), cpu=cpu, platform=platform.platform(),
        python=platform.python_version(), numpy=np.__version__, scipy=scipy.__version__,
        igraph=igraph.__version__, numba=numba.__version__, granperc=__version__, commit=commit,
        loadavg_start=os.getloadavg(),
    )


#: process CPU times of every timed() call, keyed by id of its wall-time list
CPU = {}


def timed(fn, repeat=1):
    """(result of the last call, list of wall times) of ``fn()`` called ``repeat`` times.

    The process CPU times (``time.process_time``) of the same calls are kept
    in :data:`CPU` and saved next to the wall times: on a loaded machine the
    CPU time of single-threaded code is close to its wall time on an idle one.
    """
    times, cpu, out = [], [], None
    for _ in range(repeat):
        c = time.process_time()
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    CPU[id(times)] = cpu
    return out, times


def warm_up():
    """Compile / load the numba kernels once on a tiny state (not timed)."""
    st = cached_packing(os.path.join(CACHE, "warm.npz"), n=200, dim=2, seed=99)
    g = TripletGraph().compute(st)
    Percolation().compute(g)
    SeededClusters(seed_fraction="all", spanning_sample="all").compute(g)


def default_spanning_sample():
    """The current default of SeededClusters(spanning_sample=...)."""
    import inspect

    return inspect.signature(SeededClusters.__init__).parameters["spanning_sample"].default


SPAN_DEFAULT = default_spanning_sample()


def fast_all(st, frac, spanning_sample=SPAN_DEFAULT, seed=0, n_jobs=1):
    """The fast path: graph + exact percolation + seeded clusters at every r."""
    g = TripletGraph().compute(st)
    p = Percolation().compute(g)
    c = SeededClusters(seed_fraction=frac, seed=seed, spanning_sample=spanning_sample,
                       n_jobs=n_jobs).compute(g)
    return g, p, c


def _f(x):
    return float(x) if x is not None and np.isfinite(x) else None


# ----------------------------------------------------------------- part (a)
def part_a(n, naive_seeds, repeat, quick):
    from naive import compare_triplets, naive_clusters, naive_percolation

    st = cached_packing(os.path.join(CACHE, f"pack2d_{n}.npz"), n=n, dim=2, seed=0)
    ci = st.contact_index()
    z_all, z_nr, n_ratt = coordination(ci, st.n_grains, st.dim)
    r = default_r_grid()
    res = dict(n_grains=st.n_grains, n_particles=st.n_particles, n_contacts=st.n_contacts,
               z_mean=z_all, z_nonrattler=z_nr, n_rattlers=n_ratt,
               packing_time_s=st.meta["packing"]["time_s"], n_r=len(r))
    # fast path, timed after warm-up
    (g, p, c10), t10 = timed(lambda: fast_all(st, 0.1), repeat)
    (_, _, c100), t100 = timed(lambda: fast_all(st, "all"), repeat)
    _, t100_ns = timed(lambda: fast_all(st, "all", spanning_sample=0), repeat)
    _, t100_j2 = timed(lambda: fast_all(st, "all", n_jobs="auto"), repeat)  # the default: all cores
    _, t_graph = timed(lambda: TripletGraph().compute(st).indptr, repeat)  # CSR is built lazily
    _, t_perc = timed(lambda: Percolation().compute(TripletGraph().compute(st)), repeat)
    res.update({"cpu_" + k: CPU[id(v)] for k, v in (("t_fast10", t10), ("t_fast100", t100), ("t_fast100_nospan", t100_ns),
                                                    ("t_fast100_jobs2", t100_j2), ("t_graph", t_graph),
                                                    ("t_graph_perc", t_perc))})
    res.update(n_directed=g.n_directed, n_edges=g.n_edges, r_span=_f(p.r_span_max),
               t_fast10=t10, t_fast100=t100, t_fast100_nospan=t100_ns, t_fast100_jobs2=t100_j2, t_graph=t_graph, t_graph_perc=t_perc,
               n_seeds10=len(c10.seeds), n_seeds100=len(c100.seeds))
    # work of the pruned searches: each seed's cluster at its first non-spanning level
    from granperc.analysis.graph import R_TOL

    i_span = np.searchsorted(r, c100.threshold + R_TOL, side="right")
    okk = i_span < len(r)
    s_first = c100.sizes[np.flatnonzero(okk), i_span[okk]]
    res["work_first_nonspanning"] = dict(sum=int(s_first.sum()), mean=float(s_first.mean()),
                                         median=float(np.median(s_first)), max=int(s_first.max()),
                                         edges_per_vertex=g.n_edges / g.n_directed)
    # exact mode (every spanning cluster searched in full), 10 % seeds
    (c10x), t10x = timed(lambda: SeededClusters(seed_fraction=0.1, seed=0,
                                                spanning_sample="all").compute(g), 1)
    res["t_fast10_exact_clusters"] = t10x
    # default stratified estimate of Fbar against the exact one
    res["fbar_stratified_maxdiff10"] = float(np.nanmax(np.abs(c10.Fbar - c10x.Fbar)))
    res["S_10_vs_exact_maxdiff"] = float(np.nanmax(np.abs(c10.S - c10x.S)))
    # the triplet graph itself against an independent plain-Python build
    res["triplets"] = compare_triplets(g)
    # naive percolation: full grid and exact r_span by bisection
    npc = naive_percolation(g, r)
    res["t_naive_perc_grid"] = npc["time_grid"]
    res["t_naive_perc_bisect"] = npc["time_span"]
    res["P_mismatch"] = int(sum(np.count_nonzero(p.percolates_axis[ax] != npc["percolates"][ax])
                                for ax in st.perc_axes))
    res["r_span_naive"] = _f(npc["r_span_max"])
    res["r_span_absdiff"] = abs(p.r_span_max - npc["r_span_max"])
    # naive clusters on a random subset of the fast 10 % seeds, all r
    rng = np.random.default_rng(1)
    pick = np.sort(rng.choice(len(c10x.seeds), size=min(naive_seeds, len(c10x.seeds)), replace=False))
    seeds = c10x.seeds[pick]
    nc = naive_clusters(g, seeds, r)
    res["naive_seeds"] = len(seeds)
    res["t_naive_clusters_subset"] = nc["time"]
    per_seed = nc["time"] / len(seeds)
    res["t_naive10_est"] = per_seed * len(c10.seeds) + npc["time_grid"]
    res["t_naive100_est"] = per_seed * len(c100.seeds) + npc["time_grid"]
    # all 10 % seeds on a few r values: checks the per-seed extrapolation and the agreement in full
    r_sub = np.array([x for x in NAIVE_FULL_R if x in set(np.round(r, 2))])
    idx = np.searchsorted(r, r_sub)
    ncf = naive_clusters(g, c10x.seeds, r_sub)
    res["naive_full_r"] = r_sub.tolist()
    res["t_naive_full_r"] = ncf["time"]
    res["t_naive_full_r_predicted"] = float(nc["time_r"][idx].sum() / len(seeds) * len(c10x.seeds))
    res["sizes_maxdiff_full_r"] = int(np.max(np.abs(c10x.sizes[:, idx] - ncf["sizes"])))
    res["spanning_mismatch_full_r"] = int(np.count_nonzero(c10x.spanning[:, idx] != ncf["spanning"]))
    res["pairs_compared_full_r"] = int(ncf["sizes"].size)
    res["S_full_r_maxdiff"] = float(np.nanmax(np.abs(c10x.S[idx] - ncf["S"])))
    res["Fbar_full_r_maxdiff"] = float(np.nanmax(np.abs(c10x.Fbar[idx] - ncf["Fbar"])))
    res["N_full_r_maxdiff"] = float(np.nanmax(np.abs(c10x.N[idx] - ncf["N"])))
    fs = c10x.sizes[pick]
    fsp = c10x.spanning[pick]
    res["sizes_maxdiff"] = int(np.max(np.abs(fs - nc["sizes"])))
    res["spanning_mismatch"] = int(np.count_nonzero(fsp != nc["spanning"]))
    res["pairs_compared"] = int(fs.size)
    # same seeds, default (sampled) mode: sizes where known (-1 = unsampled spanning)
    fd = c10.sizes[pick]
    known = fd >= 0
    res["sizes_maxdiff_default"] = int(np.max(np.abs(fd[known] - nc["sizes"][known]))) if known.any() else 0
    res["pairs_compared_default"] = int(np.count_nonzero(known))
    s = fs.astype(float)
    ns = ~fsp
    num, den = np.sum(np.where(ns, s * s, 0), 0), np.sum(np.where(ns, s, 0), 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        S_sub = np.where(den > 0, num / den, np.nan)
    res["S_subset_maxdiff"] = float(np.nanmax(np.abs(S_sub - nc["S"])))
    res["S_subset_nan_equal"] = bool(np.array_equal(np.isnan(S_sub), np.isnan(nc["S"])))
    res["Fbar_subset_maxdiff_exact"] = None  # Fbar of a seed subset is not exposed by the fast API
    res["ratio10"] = res["t_naive10_est"] / float(np.median(t10))
    res["ratio100"] = res["t_naive100_est"] / float(np.median(t100))
    res["ratio10_exact"] = res["t_naive10_est"] / (float(np.median(t_graph)) + t10x[0])
    # figure: S(r) at 10 %, 100 %, and the naive subset
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    ax[0].semilogy(r, c100.S, "-", label="fast, 100 % seeds")
    ax[0].semilogy(r, c10.S, "--", label="fast, 10 % seeds")
    ax[0].semilogy(r, nc["S"], "o", ms=3, mfc="none", label=f"naive, {len(seeds)} seeds")
    ax[0].semilogy(r, S_sub, "x", ms=3, label=f"fast, same {len(seeds)} seeds")
    ax[0].set_xlabel("network linearity r")
    ax[0].set_ylabel("S(r)")
    ax[0].legend(fontsize=7)
    ax[1].plot(r, c100.Fbar, "-", label="fast, 100 %")
    ax[1].plot(r, c10x.Fbar, "--", label="fast, 10 % (exact spanning)")
    ax[1].plot(r, p.percolates.astype(float), ":", label="P(r) (exact)")
    ax[1].set_xlabel("network linearity r")
    ax[1].set_ylabel("Fbar_n(r), P(r)")
    ax[1].legend(fontsize=7)
    fig.suptitle(f"2D jammed packing, {st.n_grains} grains: fast path vs naive baseline", fontsize=9)
    fig.tight_layout()
    name = "bench_a_quick.png" if quick else "bench_a_S.png"
    fig.savefig(os.path.join(FIGS if not quick else os.path.join(CACHE, "quick"), name), dpi=120)
    plt.close(fig)
    res["figure"] = name
    return res


# ----------------------------------------------------------------- part (b)
def part_b_worker(path):
    """Child process of part (b): load, then time build + P + S(100 %); print JSON."""
    from granperc.state import load_state

    warm_up()
    rss_warm = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    st = load_state(path)
    t_load = time.perf_counter() - t0
    rss_loaded = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    c0 = time.process_time()
    g = TripletGraph().compute(st)
    t1 = time.perf_counter()
    p = Percolation().compute(g)
    t2 = time.perf_counter()
    c = SeededClusters(seed_fraction="all", seed=0).compute(g)
    t3 = time.perf_counter()
    cpu_total = time.process_time() - c0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t4 = time.perf_counter()
    SeededClusters(seed_fraction="all", seed=0, spanning_sample=0).compute(g)
    t_nospan = time.perf_counter() - t4
    out = dict(t_load=t_load, t_graph=t1 - t0, t_perc=t2 - t1, t_clusters=t3 - t2, t_total=t3 - t0,
               t_clusters_nospan=t_nospan, cpu_total=cpu_total,
               peak_rss_kib=rss, rss_after_warmup_kib=rss_warm, rss_after_load_kib=rss_loaded,
               n_grains=st.n_grains, n_particles=st.n_particles, n_contacts=st.n_contacts,
               n_directed=g.n_directed, n_edges=g.n_edges, r_span=_f(p.r_span_max),
               n_seeds=len(c.seeds), S_max=_f(np.nanmax(c.S)),
               r_at_S_max=_f(c.r[int(np.nanargmax(c.S))]))
    print("RESULT " + json.dumps(out))


def part_b(n):
    path = os.path.join(CACHE, f"pack3d_{n}.npz")
    t0 = time.perf_counter()
    st = cached_packing(path, n=n, dim=3, seed=0, verbose=True)
    t_make = time.perf_counter() - t0
    ci = st.contact_index()
    z_all, z_nr, n_ratt = coordination(ci, st.n_grains, st.dim)
    info = dict(st.meta["packing"])
    del st, ci
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--b-worker", path],
                          capture_output=True, text=True)
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
    if proc.returncode != 0 or not line:
        raise RuntimeError(f"part (b) worker failed:\n{proc.stdout}\n{proc.stderr}")
    res = json.loads(line[0][7:])
    res.update(z_mean=z_all, z_nonrattler=z_nr, n_rattlers=n_ratt, packing=info,
               packing_time_s=info.get("time_s"), cache_or_make_time_s=t_make)
    return res


# ----------------------------------------------------------------- part (c)
def part_c(L, count):
    from granperc.generators.rgg import random_geometric_graph

    gen, ana, rsp, npts, nlinks, split, cpus = [], [], [], [], [], [], []
    for i in range(count):
        t = time.perf_counter()
        st = random_geometric_graph(L, seed=1000 + i)
        gen.append(time.perf_counter() - t)
        c = time.process_time()
        t = time.perf_counter()
        p = Percolation().compute(st)
        ana.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
        t = time.perf_counter()
        g = TripletGraph().compute(st)
        t1 = time.perf_counter()
        Percolation().compute(g)
        split.append((t1 - t, time.perf_counter() - t1))
        rsp.append(p.r_span_max)
        npts.append(st.n_particles)
        nlinks.append(st.n_contacts)
    return dict(L=L, count=count, n_points=float(np.mean(npts)), n_links=float(np.mean(nlinks)),
                t_generate=gen, t_rspan=ana, t_rspan_median=float(np.median(ana)),
                cpu_rspan_median=float(np.median(cpus)),
                t_rspan_max=float(np.max(ana)), t_graph_median=float(np.median([x[0] for x in split])),
                t_perc_median=float(np.median([x[1] for x in split])), r_span_mean=float(np.nanmean(rsp)),
                r_span_sd=float(np.nanstd(rsp, ddof=1)) if count > 1 else None)


# ----------------------------------------------------------------- part (d)
FRACTIONS = (0.01, 0.03, 0.1, 0.3, 1.0)
#: spanning_sample values compared with the exact ('all') search, at 100 % seeds
SPAN_SAMPLES = (0, 4, 16, 64, 256)


def _rel_err(x, ref):
    ok = np.isfinite(ref) & (ref != 0)
    bad = ok & ~np.isfinite(x)  # estimate undefined where the reference is defined
    e = np.abs(np.where(np.isfinite(x), x, 0.0)[ok] - ref[ok]) / np.abs(ref[ok])
    return float(np.mean(e)) if ok.any() else np.nan, int(np.count_nonzero(bad))


def part_d(n, n_states, n_seed_numbers, quick):
    rows, span_rows = [], []
    ref_times = []
    for k in range(n_states):
        st = cached_packing(os.path.join(CACHE, f"pack2d_{n}_s{k}.npz"), n=n, dim=2, seed=10 + k)
        g = TripletGraph().compute(st)
        t = time.perf_counter()
        ref = SeededClusters(seed_fraction="all", spanning_sample="all").compute(g)
        ref_times.append(time.perf_counter() - t)
        for f in FRACTIONS:
            for sn in range(n_seed_numbers if f < 1 else max(1, n_seed_numbers)):
                t = time.perf_counter()
                c = SeededClusters(seed_fraction="all" if f == 1.0 else f, seed=sn).compute(g)
                dt = time.perf_counter() - t
                eS, nS = _rel_err(c.S, ref.S)
                eF, nF = _rel_err(c.Fbar, ref.Fbar)
                peak = abs(np.nanmax(c.S) - np.nanmax(ref.S)) / np.nanmax(ref.S)
                rows.append(dict(state=k, fraction=f, seed=sn, time=dt, err_S=eS, err_Fbar=eF,
                                 err_Smax=float(peak), undefined_S=nS, undefined_Fbar=nF))
        # exact versus sampled spanning clusters, 100 % seeds
        for ss in SPAN_SAMPLES:
            for sn in range(n_seed_numbers):
                t = time.perf_counter()
                c = SeededClusters(seed_fraction="all", seed=sn, spanning_sample=ss).compute(g)
                dt = time.perf_counter() - t
                eF, nF = _rel_err(c.Fbar, ref.Fbar)
                eN, _ = _rel_err(c.N, ref.N)
                span_rows.append(dict(state=k, spanning_sample=ss, seed=sn, time=dt, err_Fbar=eF, err_N=eN,
                                      undefined_Fbar=nF))
    span_summary = []
    for ss in SPAN_SAMPLES:
        sel = [x for x in span_rows if x["spanning_sample"] == ss]
        v = {key: np.array([x[key] for x in sel], float) for key in ("time", "err_Fbar", "err_N")}
        span_summary.append(dict(spanning_sample=ss, n=len(sel), **{
            key: (float(np.mean(x)), float(np.std(x, ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0)
            for key, x in v.items()}, undefined_Fbar=int(sum(x["undefined_Fbar"] for x in sel))))
    summary = []
    for f in FRACTIONS:
        sel = [x for x in rows if x["fraction"] == f]
        m = len(sel)

        def ms(key):
            v = np.array([x[key] for x in sel], float)
            return float(np.mean(v)), float(np.std(v, ddof=1) / np.sqrt(m)) if m > 1 else 0.0

        summary.append(dict(fraction=f, n=m, time=ms("time"), err_S=ms("err_S"), err_Fbar=ms("err_Fbar"),
                            err_Smax=ms("err_Smax"),
                            undefined_S=int(sum(x["undefined_S"] for x in sel))))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fr = np.array([s["fraction"] for s in summary]) * 100
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    for key, lab, mk in (("err_S", "S(r), mean rel. error", "o-"), ("err_Fbar", "Fbar_n(r), mean rel. error", "s-"),
                         ("err_Smax", "peak of S, rel. error", "^-")):
        y = np.array([s[key][0] for s in summary])
        e = np.array([s[key][1] for s in summary])
        tt = np.array([s["time"][0] for s in summary])
        pos = y > 0  # an exact result (error 0) cannot be drawn on a log axis: left out, said in the title
        ax[0].errorbar(fr[pos], y[pos], yerr=e[pos], fmt=mk, ms=4, capsize=2, label=lab)
        ax[1].errorbar(tt[pos], y[pos], yerr=e[pos], fmt=mk, ms=4, capsize=2, label=lab)
    for a in ax:
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_ylabel("error vs exact 100 % seeds")
        a.legend(fontsize=7)
    ax[0].set_xlabel("seed fraction (%)")
    ax[1].set_xlabel("time of SeededClusters.compute (s)")
    for s in summary:
        ax[1].annotate(f"{s['fraction'] * 100:g}%", (s["time"][0], s["err_Fbar"][0]), fontsize=7)
    fig.suptitle(f"Speed vs accuracy of seeded clusters: {n_states} 2D packings of {n} grains, "
                 f"{n_seed_numbers} seed numbers\n(100 % seeds: S exact, error 0, not drawn; its Fbar error "
                 f"comes from the {SPAN_DEFAULT}-cluster spanning sample)", fontsize=8)
    fig.tight_layout()
    name = "bench_d_quick.png" if quick else "bench_d_speed_accuracy.png"
    fig.savefig(os.path.join(FIGS if not quick else os.path.join(CACHE, "quick"), name), dpi=120)
    plt.close(fig)
    return dict(n_grains=n, n_states=n_states, n_seed_numbers=n_seed_numbers, rows=rows,
                summary=summary, ref_time=ref_times, figure=name, span_rows=span_rows,
                span_summary=span_summary)


# ------------------------------------------------------------------- report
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


# --------------------------------------------------------------------- main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes; output under benchmarks/cache/quick/")
    ap.add_argument("--parts", default="a,b,c,d", help="comma-separated subset of a,b,c,d")
    ap.add_argument("--b-worker", metavar="STATE", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.b_worker:
        part_b_worker(args.b_worker)
        return 0
    os.makedirs(CACHE, exist_ok=True)
    os.makedirs(RESULTS, exist_ok=True)
    os.makedirs(FIGS, exist_ok=True)
    q = args.quick
    if q:
        os.makedirs(os.path.join(CACHE, "quick"), exist_ok=True)
    out_json = os.path.join(CACHE, "quick", "analysis.json") if q else os.path.join(RESULTS, "analysis.json")
    out_md = os.path.join(CACHE, "quick", "benchmarks.md") if q else os.path.join(REPO, "docs", "benchmarks.md")
    parts = set(p.strip() for p in args.parts.split(",") if p.strip())
    if not parts or not parts <= {"a", "b", "c", "d"}:
        ap.error(f"--parts: give a comma-separated subset of a,b,c,d (got {args.parts!r})")
    results = {}
    if os.path.exists(out_json):
        with open(out_json) as f:
            results = json.load(f)  # keep parts not rerun
    results["machine"] = machine_info()
    warm_up()
    if "a" in parts:
        print("(a) 2D fast vs naive ...", flush=True)
        results["a"] = part_a(n=2000 if q else 10000, naive_seeds=10 if q else 100, repeat=3, quick=q)
        print(json.dumps({k: v for k, v in results["a"].items() if not isinstance(v, list)}, default=str)[:1500])
    if "b" in parts:
        print("(b) 3D build + P + S ...", flush=True)
        results["b"] = part_b(n=20000 if q else 150000)
        print(json.dumps(results["b"], default=str)[:1500])
    if "c" in parts:
        print("(c) RGG L = 160 and 100 ...", flush=True)
        results["c"] = [part_c(L=L, count=3 if q else 10) for L in (160, 100)]
        for c in results["c"]:
            print(json.dumps({k: v for k, v in c.items() if not isinstance(v, list)})[:800])
    if "d" in parts:
        print("(d) speed vs accuracy ...", flush=True)
        results["d"] = part_d(n=500 if q else 2000, n_states=2 if q else 4, n_seed_numbers=2 if q else 4, quick=q)
        print(json.dumps(results["d"]["summary"])[:1500])
    for p in parts:
        if isinstance(results.get(p), dict):
            results[p]["spanning_sample_default"] = SPAN_DEFAULT
    stamp = dict(date=results["machine"]["date"], commit=results["machine"]["commit"],
                 loadavg_start=results["machine"]["loadavg_start"], loadavg_end=os.getloadavg())
    for p in parts:
        if p in results:
            if isinstance(results[p], list):
                for x in results[p]:
                    x["run"] = stamp
            else:
                results[p]["run"] = stamp
    results["machine"]["loadavg_end"] = os.getloadavg()
    with open(out_json, "w") as f:
        json.dump(results, f, indent=1, default=float)
    fss = None
    fss_json = os.path.join(RESULTS, "rgg_fss.json")
    if not q and os.path.exists(fss_json):
        with open(fss_json) as f:
            fss = json.load(f)
    render_doc(out_md, results, fss, quick=q)
    print("wrote", out_json, "and", out_md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
