#!/usr/bin/python3
"""Speed of the analysis against the code before issue 33, in one run (issue 33, item 1).

    /usr/bin/python3 benchmarks/speed33.py            # about 4 minutes; JSON + docs/benchmarks.md section
    /usr/bin/python3 benchmarks/speed33.py --quick    # small sizes, output under benchmarks/cache/quick/
    /usr/bin/python3 benchmarks/speed33.py --render   # the docs section again from the stored JSON

The baseline is the ``granperc`` package at git :data:`BASELINE` (the commit
before issue 33's kernels), extracted with ``git archive`` into
``benchmarks/cache/speed33-base-<commit>/granperc_base`` and imported beside
today's package, so old and new run in one process, interleaved (the order
alternates from graph to graph and from repeat to repeat), single-threaded
(``NUMBA_NUM_THREADS=1``, ``n_jobs=1``), after a numba warm-up of both. Peak
memory is measured in child processes (``ru_maxrss``), one per variant.

Parts, each against the baseline on the same graphs / states:

(a) RGG at L = 160 (48,892 points), 12 graphs: ``random_geometric_graph``
    then ``Percolation().compute(state)`` (what ``granperc rgg
    --no-clusters`` does per graph); r_span compared bit for bit, the points
    and links compared (today's generator orders the contacts otherwise);
(b) RGG at L = 1280 (3.1 million points): the same, time per graph and peak
    memory, the baseline on one graph, today's code on three;
(c) the 10^4-grain 2D jammed packing (``granperc.generators.synthetic.jammed_packing(
    10000, dim=2, seed=0)``, that of benchmarks/analysis_speed.py part a): graph,
    exact percolation and the 100 %-seed cluster curves on the default r
    grid (S, Fbar, R_g, N, P_cl; default ``spanning_sample``), today with the
    default ``search="auto"`` (here the per-seed search) and with
    ``search="block"``;
(d) one RGG at L = 320 with the seed fraction of part 1 there
    (studies/reproduction.py ``RGG_S_SIZES``: 0.00625): the same curves
    (``search="auto"``: the bit-parallel block search), two graphs.

Times: process CPU time (``time.process_time``) and wall time; the machine
is shared, so wall times are inflated by the load (given), CPU times less
so; the old/new ratios, measured back to back, are the robust numbers.
Writes ``benchmarks/results/speed33.json`` and the section "Speed of the
analysis (issue 33)" of ``docs/benchmarks.md``.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, REPO)
from granperc.outputs import write_block  # noqa: E402
from granperc.provenance import cpu_model, git_commit  # noqa: E402

#: The commit before issue 33's kernels (granperc as it was: the baseline).
BASELINE = "f696202481315c8988786fffda8fbe05fc2324f9"
CACHE = os.path.join(HERE, "cache")
RESULTS = os.path.join(HERE, "results")
BENCH_DOC = os.path.join(REPO, "docs", "benchmarks.md")
SECTION = "## Speed of the analysis (issue 33)"
#: Part 1's seeds (studies/reproduction.py RGG_SEED) and its seed fraction at L = 320 (RGG_S_SIZES).
RGG_SEED = 1000000
FRAC_320 = 0.00625
CURVES = ("S", "Fbar", "Rg", "N", "P_cl", "sizes")


# ----------------------------------------------------------------------------- the two packages
def baseline_root():
    """Directory holding ``granperc_base`` (the package at :data:`BASELINE`), extracted on first use."""
    root = os.path.join(CACHE, f"speed33-base-{BASELINE[:12]}")
    if not os.path.isdir(os.path.join(root, "granperc_base")):
        tmp = root + ".tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        os.makedirs(tmp)
        arch = subprocess.run(["git", "-C", REPO, "archive", BASELINE, "granperc"], check=True,
                              capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=arch, check=True)
        os.rename(os.path.join(tmp, "granperc"), os.path.join(tmp, "granperc_base"))
        shutil.rmtree(root, ignore_errors=True)
        os.rename(tmp, root)
    return root


def packages():
    """(old, new): namespaces with rgg, Percolation, TripletGraph, SeededClusters, load_state of each."""
    sys.path.insert(0, baseline_root())
    import granperc_base.clusters as c0
    import granperc_base.graph as g0
    import granperc_base.percolation as p0
    import granperc_base.rgg as r0
    import granperc_base.state as s0

    import granperc.analysis.clusters as c1
    import granperc.analysis.graph as g1
    import granperc.analysis.percolation as p1
    import granperc.generators.rgg as r1
    import granperc.state as s1

    def ns(c, g, p, r, s):
        return argparse.Namespace(rgg=r.random_geometric_graph, Percolation=p.Percolation,
                                  TripletGraph=g.TripletGraph, SeededClusters=c.SeededClusters,
                                  load_state=s.load_state)
    return ns(c0, g0, p0, r0, s0), ns(c1, g1, p1, r1, s1)


def timed(fn):
    """(result, cpu s, wall s) of ``fn()``."""
    c, w = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c, time.perf_counter() - w


def med(v):
    return float(np.median(v)) if len(v) else float("nan")


def same_rspan(a, b):
    """Whether two r_span dicts are equal bit for bit (NaN equal to NaN)."""
    return a.keys() == b.keys() and all(np.float64(a[k]).tobytes() == np.float64(b[k]).tobytes() for k in a)


def same_graph_points_links(a, b):
    """Same points (bit for bit) and the same set of links with the same per-link arrays, in any order."""
    if a.pos.tobytes() != b.pos.tobytes() or a.n_contacts != b.n_contacts:
        return False
    oa = np.lexsort((a.contacts[:, 1], a.contacts[:, 0]))
    ob = np.lexsort((b.contacts[:, 1], b.contacts[:, 0]))
    return all(np.array_equal(getattr(a, k)[oa], getattr(b, k)[ob]) for k in ("contacts", "fn", "ft", "cpoint"))


def compare_curves(a, b):
    """{name: (bit-identical, max relative difference)} of two SeededClusters results."""
    out = {}
    for k in CURVES:
        x, y = np.asarray(getattr(a, k), dtype=float), np.asarray(getattr(b, k), dtype=float)
        same = x.shape == y.shape and bool(np.array_equal(x, y, equal_nan=True))
        both = np.isfinite(x) & np.isfinite(y)
        nan_same = bool(np.array_equal(np.isnan(x), np.isnan(y)))
        rel = float(np.max(np.abs(x[both] - y[both]) / np.maximum(np.abs(x[both]), 1e-300))) if both.any() else 0.0
        out[k] = dict(identical=same, max_rel_diff=rel if nan_same else float("inf"))
    return out


def warm_up(old, new):
    """Compile / load the kernels of both packages on small inputs (not timed)."""
    for pk in (old, new):
        st = pk.rgg(20, seed=1)
        pk.Percolation().compute(st)
        g = pk.TripletGraph().compute(st)
        pk.Percolation().compute(g)
        pk.SeededClusters(seed_fraction="all", n_jobs=1).compute(g)
        pk.SeededClusters(seed_fraction=0.1, n_jobs=1).compute(g)
    for search in ("seed", "block"):
        st = new.rgg(20, seed=1)
        g = new.TripletGraph().compute(st)
        new.SeededClusters(seed_fraction="all", n_jobs=1, search=search).compute(g)
        st = new.load_state(_jammed_path(quick=True))
        g = new.TripletGraph().compute(st)
        new.SeededClusters(seed_fraction=0.2, n_jobs=1, search=search).compute(g)


def _jammed_path(quick=False):
    from granperc.generators.synthetic import cached_packing
    n = 300 if quick else 10000
    path = os.path.join(CACHE, f"pack2d_{n}.npz")
    cached_packing(path, n=n, dim=2, seed=0)
    return path


# ----------------------------------------------------------------------------- (a) RGG generation + r_span
def part_rgg(old, new, L, count):
    rows = []
    for k in range(count):
        seed = RGG_SEED + k
        res = {}
        for which in (("old", "new") if k % 2 == 0 else ("new", "old")):
            pk = old if which == "old" else new
            st, cg, wg = timed(lambda: pk.rgg(L, seed=seed))
            p, cr, wr = timed(lambda: pk.Percolation().compute(st))
            res[which] = dict(state=st, r_span=dict(p.r_span), gen_cpu=cg, gen_wall=wg, rspan_cpu=cr, rspan_wall=wr)
        o, n = res["old"], res["new"]
        rows.append(dict(seed=seed, points=int(n["state"].n_particles), links=int(n["state"].n_contacts),
                         same_rspan=same_rspan(o["r_span"], n["r_span"]),
                         same_points_links=same_graph_points_links(o["state"], n["state"]),
                         r_span={str(a): float(v) for a, v in n["r_span"].items()},
                         **{f"{w}_{q}": res[w][q] for w in ("old", "new")
                            for q in ("gen_cpu", "gen_wall", "rspan_cpu", "rspan_wall")}))
    return rows


def summary_rgg(rows):
    out = {}
    for w in ("old", "new"):
        for q in ("gen_cpu", "gen_wall", "rspan_cpu", "rspan_wall"):
            out[f"{w}_{q}_ms"] = 1e3 * med([r[f"{w}_{q}"] for r in rows])
        for u in ("cpu", "wall"):
            out[f"{w}_total_{u}_ms"] = 1e3 * med([r[f"{w}_gen_{u}"] + r[f"{w}_rspan_{u}"] for r in rows])
    out["ratio_cpu"] = med([(r["new_gen_cpu"] + r["new_rspan_cpu"]) / (r["old_gen_cpu"] + r["old_rspan_cpu"])
                            for r in rows])
    out["ratio_wall"] = med([(r["new_gen_wall"] + r["new_rspan_wall"]) / (r["old_gen_wall"] + r["old_rspan_wall"])
                             for r in rows])
    out["same_rspan"] = all(r["same_rspan"] for r in rows)
    out["same_points_links"] = all(r["same_points_links"] for r in rows)
    out["graphs"] = len(rows)
    out["points"] = rows[0]["points"]
    out["links_mean"] = float(np.mean([r["links"] for r in rows]))
    return out


# ----------------------------------------------------------------------------- (b) L = 1280 in children
def child_rspan(variant, L, seeds):
    """Child process: generation + r_span of ``seeds`` with one package; JSON on stdout (times, peak RSS)."""
    old, new = packages()
    pk = old if variant == "old" else new
    pk.Percolation().compute(pk.rgg(20, seed=1))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    out = []
    for seed in seeds:
        st, cg, wg = timed(lambda: pk.rgg(L, seed=seed))
        p, cr, wr = timed(lambda: pk.Percolation().compute(st))
        out.append(dict(seed=seed, points=int(st.n_particles), links=int(st.n_contacts),
                        r_span={str(a): float(v) for a, v in p.r_span.items()},
                        gen_cpu=cg, gen_wall=wg, rspan_cpu=cr, rspan_wall=wr))
        del st, p
    ru = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps(dict(variant=variant, graphs=out, maxrss_gib=ru.ru_maxrss / 2 ** 20,
                          after_warmup_gib=rss0 / 2 ** 20, user_s=ru.ru_utime, sys_s=ru.ru_stime)))


def part_rgg_large(L, n_new, n_old):
    res = {}
    for variant, n in (("old", n_old), ("new", n_new)):
        seeds = [RGG_SEED + k for k in range(n)]
        p = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", variant, "--L", f"{L:g}",
                            "--seeds", ",".join(map(str, seeds))], capture_output=True, text=True,
                           env=dict(os.environ, NUMBA_NUM_THREADS="1"))
        if p.returncode != 0:
            raise SystemExit(f"speed33: child {variant} failed:\n{p.stderr[-3000:]}")
        res[variant] = json.loads(p.stdout.strip().splitlines()[-1])
    o, n = res["old"]["graphs"], res["new"]["graphs"]
    common = [(a, b) for a in o for b in n if a["seed"] == b["seed"]]
    res["same_rspan"] = all(a["r_span"] == b["r_span"] for a, b in common)
    res["compared_graphs"] = len(common)
    for v in ("old", "new"):
        g = res[v]["graphs"]
        res[v]["total_cpu_s"] = [x["gen_cpu"] + x["rspan_cpu"] for x in g]
        res[v]["total_wall_s"] = [x["gen_wall"] + x["rspan_wall"] for x in g]
    res["points"] = n[0]["points"]
    res["links"] = n[0]["links"]
    return res


# ----------------------------------------------------------------------------- (c), (d) cluster curves
def _clusters(pk, st, frac, search=None):
    kw = dict(seed_fraction=frac, n_jobs=1)
    if search is not None:
        kw["search"] = search
    g = pk.TripletGraph().compute(st)
    pk.Percolation().compute(g)
    c = pk.SeededClusters(**kw).compute(g)
    return c


def part_curves(old, new, states, frac, searches, repeats):
    """Old and new (each search of ``searches``) on each (old_state, new_state) pair, interleaved."""
    rows = []
    for k, (s_old, s_new) in enumerate(states):
        for rep in range(repeats):
            variants = [("old", None)] + [("new", s) for s in searches]
            if (k + rep) % 2:
                variants = variants[::-1]
            res = {}
            for which, search in variants:
                pk = old if which == "old" else new
                st = s_old if which == "old" else s_new
                c, cpu, wall = timed(lambda: _clusters(pk, st, frac, search))
                res[search or "old"] = dict(c=c, cpu=cpu, wall=wall)
            row = dict(state=k, repeat=rep, old_cpu=res["old"]["cpu"], old_wall=res["old"]["wall"])
            for s in searches:
                row[f"{s}_cpu"] = res[s]["cpu"]
                row[f"{s}_wall"] = res[s]["wall"]
                row[f"{s}_ran"] = res[s]["c"].search_used
                row[f"{s}_vs_old"] = compare_curves(res["old"]["c"], res[s]["c"])
            c0 = res["old"]["c"]
            row["seeds"] = int(len(c0.seeds))
            row["S_max"] = float(np.nanmax(c0.S))
            # (seed, contact) pairs of the non-spanning clusters at each seed's first non-spanning level: the
            # per-pair work (orientation bin, position sums) no search order avoids
            i_span = np.searchsorted(c0.r, c0.threshold + 1e-9, side="right")
            ok = i_span < len(c0.r)
            row["pairs"] = int(c0.sizes[np.flatnonzero(ok), i_span[ok]].astype(np.int64).sum())
            rows.append(row)
    return rows


def summary_curves(rows, searches):
    out = dict(old_cpu_s=med([r["old_cpu"] for r in rows]), old_wall_s=med([r["old_wall"] for r in rows]))
    for s in searches:
        out[f"{s}_cpu_s"] = med([r[f"{s}_cpu"] for r in rows])
        out[f"{s}_wall_s"] = med([r[f"{s}_wall"] for r in rows])
        out[f"{s}_ratio_cpu"] = med([r["old_cpu"] / r[f"{s}_cpu"] for r in rows])
        out[f"{s}_ran"] = sorted({r[f"{s}_ran"] for r in rows})
        agg = {}
        for k in CURVES:
            agg[k] = dict(identical=all(r[f"{s}_vs_old"][k]["identical"] for r in rows),
                          max_rel_diff=max(r[f"{s}_vs_old"][k]["max_rel_diff"] for r in rows))
        out[f"{s}_vs_old"] = agg
    out["runs"] = len(rows)
    out["seeds"] = rows[0]["seeds"]
    out["pairs"] = rows[0]["pairs"]
    return out


# ----------------------------------------------------------------------------- report
def machine():
    import numba
    import scipy
    return dict(date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                commit=git_commit(), baseline=BASELINE[:7], cpu=cpu_model(), nproc=os.cpu_count(),
                platform=platform.platform(), python=platform.python_version(), numpy=np.__version__,
                scipy=scipy.__version__, numba=numba.__version__, loadavg_start=list(os.getloadavg()),
                numba_threads=os.environ.get("NUMBA_NUM_THREADS"))


def _f(x, d=1):
    return f"{x:.{d}f}"


def _eq(v):
    return "bit-identical" if v["identical"] else f"max rel. diff {v['max_rel_diff']:.1e}"


def section(res):
    m = res["machine"]
    a, b, c, d = res["rgg160"], res["rgg1280"], res["jammed"], res["rgg320"]
    goal_a = a["new_total_cpu_ms"] <= 30.0
    bn, bo = b["new"], b["old"]
    b_new_cpu = med(bn["total_cpu_s"])
    goal_b = b_new_cpu <= 3.0 and bn["maxrss_gib"] <= 4.0 / 1.073741824
    goal_c = c["auto_cpu_s"] <= 0.2
    goal_c_block = c["block_cpu_s"] <= 0.2
    goal_d = d["auto_ratio_cpu"] >= 4.0
    yes = lambda ok: "**met**" if ok else "**NOT met**"  # noqa: E731
    L = [SECTION, "",
         f"_Run {m['date']}, git {m['commit']} against git {m['baseline']} (before issue 33), {m['cpu']} "
         f"({m['nproc']} cores, shared), load average {tuple(round(v, 2) for v in m['loadavg_start'])} at start, "
         f"{tuple(round(v, 2) for v in m['loadavg_end'])} at end; one thread (NUMBA_NUM_THREADS=1, n_jobs=1)._", "",
         "`/usr/bin/python3 benchmarks/speed33.py` (numbers in benchmarks/results/speed33.json). Old and new in one "
         "process, interleaved, on the same graphs and states; CPU = process CPU time (on this loaded machine the "
         "wall time is up to about twice it: the process is descheduled), medians over the runs.", "",
         "| target (issue 33, item 1) | before | after | ratio (old/new CPU) | results | |",
         "|---|---|---|---|---|---|",
         f"| RGG generation + exact r_span, L = 160 ({a['points']:,} points), {a['graphs']} graphs: <= 30 ms on one "
         f"core | {_f(a['old_total_cpu_ms'])} ms CPU ({_f(a['old_total_wall_ms'])} wall) | "
         f"{_f(a['new_total_cpu_ms'])} ms CPU ({_f(a['new_total_wall_ms'])} wall) | {1 / a['ratio_cpu']:.2f} | "
         f"r_span bit-identical: {'yes' if a['same_rspan'] else 'NO'}; same points and links: "
         f"{'yes' if a['same_points_links'] else 'NO'} | {yes(goal_a)} |",
         f"| exact r_span (generation included), L = 1280 ({b['points']:,} points): <= 3 s per graph, peak <= 4 GB "
         f"| {_f(med(bo['total_cpu_s']), 2)} s CPU ({_f(med(bo['total_wall_s']), 2)} wall), peak "
         f"{_f(bo['maxrss_gib'], 2)} GiB | {_f(b_new_cpu, 2)} s CPU ({_f(med(bn['total_wall_s']), 2)} wall, median "
         f"of {len(bn['total_cpu_s'])}), peak {_f(bn['maxrss_gib'], 2)} GiB | "
         f"{med(bo['total_cpu_s']) / b_new_cpu:.2f} | r_span bit-identical ({b['compared_graphs']} graph): "
         f"{'yes' if b['same_rspan'] else 'NO'} | {yes(goal_b)} |",
         f"| 100 %-seed cluster curves of the 10^4-grain 2D jammed state ({c['seeds']:,} seeds): <= 0.2 s on one "
         f"core | {_f(c['old_cpu_s'], 3)} s CPU | {_f(c['auto_cpu_s'], 3)} s (default, {'/'.join(c['auto_ran'])} "
         f"search); {_f(c['block_cpu_s'], 3)} s (search='block') | {c['auto_ratio_cpu']:.2f}; "
         f"{c['block_ratio_cpu']:.2f} | default: "
         + ", ".join(f"{k} {_eq(v)}" for k, v in c["auto_vs_old"].items()) + "; block: "
         + ", ".join(f"{k} {_eq(v)}" for k, v in c["block_vs_old"].items())
         + f" | {yes(goal_c)} ({'met' if goal_c_block else 'not met'} with search='block') |",
         f"| cluster curves of one RGG at L = 320, seed fraction {FRAC_320:g} ({d['seeds']:,} seeds): >= 4x cheaper "
         f"| {_f(d['old_cpu_s'], 2)} s CPU | {_f(d['auto_cpu_s'], 2)} s CPU (default, {'/'.join(d['auto_ran'])} "
         f"search) | {d['auto_ratio_cpu']:.2f} | "
         + ", ".join(f"{k} {_eq(v)}" for k, v in d["auto_vs_old"].items()) + f" | {yes(goal_d)} |",
         ""]
    L += [f"Per part (medians): L = 160 generation {_f(a['old_gen_cpu_ms'])} -> {_f(a['new_gen_cpu_ms'])} ms CPU, "
          f"r_span {_f(a['old_rspan_cpu_ms'])} -> {_f(a['new_rspan_cpu_ms'])} ms CPU; L = 1280 per graph "
          f"(new: {', '.join(_f(x, 2) for x in bn['total_cpu_s'])} s CPU, of which system time for first-touched "
          f"memory {_f(bn['sys_s'] / len(bn['total_cpu_s']), 2)} s per graph; old: {_f(bo['sys_s'], 1)} s of "
          f"system time); cluster curves at L = 320: "
          + ", ".join(f"{_f(r['old_cpu'], 1)} -> {_f(r['auto_cpu'], 2)} s" for r in res['rgg320_runs'])
          + " CPU on the two graphs.", ""]
    if not goal_c:
        L += [f"What sets the jammed state's floor: its {c['seeds']:,} seeds' non-spanning clusters hold "
              f"{c['pairs']:,} (seed, contact) pairs, each of which costs an orientation bin (one division) and "
              f"the position sums of R_g whatever the search, on top of the search itself: "
              f"{1e9 * c['auto_cpu_s'] / c['pairs']:.0f} ns per pair in all for the per-seed search (which keeps "
              f"the float sums, hence Fbar, bit for bit: the default for DEM states, whose records part 4 of the "
              f"reproduction checks bit for bit), {1e9 * c['block_cpu_s'] / c['pairs']:.0f} ns for the block "
              "search. docs/method.md, section 3, has the algorithms.", ""]
    return "\n".join(L) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes; output under benchmarks/cache/quick/")
    ap.add_argument("--render", action="store_true",
                    help="only rewrite the docs/benchmarks.md section from benchmarks/results/speed33.json")
    ap.add_argument("--child", choices=("old", "new"), help=argparse.SUPPRESS)
    ap.add_argument("--L", type=float, help=argparse.SUPPRESS)
    ap.add_argument("--seeds", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child_rspan(args.child, args.L, [int(s) for s in args.seeds.split(",")])
        return 0
    if args.render:
        with open(os.path.join(RESULTS, "speed33.json")) as f:
            write_block(BENCH_DOC, section(json.load(f)), SECTION)
        return 0
    old, new = packages()
    info = machine()
    subprocess.run(["uptime"])
    warm_up(old, new)
    q = args.quick
    res = dict(machine=info)
    t0 = time.time()
    rows = part_rgg(old, new, 40 if q else 160, 4 if q else 12)
    res["rgg160"] = summary_rgg(rows)
    res["rgg160_graphs"] = rows
    print(f"speed33: (a) done ({time.time() - t0:.0f} s)", flush=True)
    res["rgg1280"] = part_rgg_large(80 if q else 1280, 2 if q else 3, 1)
    print(f"speed33: (b) done ({time.time() - t0:.0f} s)", flush=True)
    jam_new = new.load_state(_jammed_path(q))
    jam_old = old.load_state(_jammed_path(q))
    rows = part_curves(old, new, [(jam_old, jam_new)], "all", ("auto", "block"), 2 if q else 3)
    res["jammed"] = summary_curves(rows, ("auto", "block"))
    res["jammed_runs"] = rows
    print(f"speed33: (c) done ({time.time() - t0:.0f} s)", flush=True)
    L320 = 40 if q else 320
    states = [(old.rgg(L320, seed=RGG_SEED + k), new.rgg(L320, seed=RGG_SEED + k, finder="kdtree")) for k in range(2)]
    rows = part_curves(old, new, states, FRAC_320 if not q else 0.1, ("auto",), 1)
    res["rgg320"] = summary_curves(rows, ("auto",))
    res["rgg320_runs"] = rows
    print(f"speed33: (d) done ({time.time() - t0:.0f} s)", flush=True)
    info["loadavg_end"] = list(os.getloadavg())
    subprocess.run(["uptime"])
    out_dir = os.path.join(CACHE, "quick") if q else RESULTS
    os.makedirs(out_dir, exist_ok=True)
    for k in ("rgg160_graphs",):
        for r in res[k]:
            r.pop("state", None)
    with open(os.path.join(out_dir, "speed33.json"), "w") as f:
        json.dump(res, f, indent=1, default=float)
    text = section(res)
    print(text)
    if not q:
        write_block(BENCH_DOC, text, SECTION)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
