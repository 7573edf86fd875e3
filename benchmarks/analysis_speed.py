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

from analysis_report import render_doc  # noqa: E402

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
