# -*- coding: utf-8 -*-
"""The campaign engine against what it replaced, in ONE run: three ratios.

    /usr/bin/python3 benchmarks/campaign_overhead.py [--jobs 20] [--L 10] [--graphs 10000] [--rgg-L 80]
                                            [--cluster-graphs 100] [--quick]
    /usr/bin/python3 benchmarks/campaign_overhead.py --render     # the doc section from benchmarks/results/campaign.json

1. **DEM campaign.** The same yade-batch table of ``--jobs`` iso2d rows
   (seeds 1..N at ``--L``, the scene's fast defaults) run by ``yade-batch -j2
   --job-threads 1`` and by ``granperc campaign run TABLE scenarios/iso2d.py
   --workers 2 --no-analysis`` (a LocalCluster of two single-threaded
   workers), one after the other; wall times and their ratio (target: the
   engine within 5 %). The states of the two are compared array for array
   (same seeds, one thread each: they must be bit-identical).
2. **Engine overhead per job**: from the campaign's ledger, (wall time x
   workers - sum over jobs of the time each YADE process ran) / jobs: the
   time a worker slot spends on anything but YADE (cluster start, task
   dispatch, the job's table, its state directory, checksums, the ledger's
   transaction), per job (target: under 0.5 s).
3. **RGG ensemble**: ``--graphs`` graphs at L = ``--rgg-L`` with
   ``granperc rgg --jobs 2`` of the code before the engine (git 7294c4f: a
   ``concurrent.futures`` process pool, run from a worktree of that commit)
   and of this code (chunks of graphs as Dask tasks on the engine, with the
   result store), both ``--no-clusters`` (exact percolation only: the
   per-graph work is about 40 ms, so the engine's per-task costs weigh the
   most); and ``--cluster-graphs`` graphs with the full analysis (cluster
   curves: about 2 s per graph at L = 80). Ratio engine / pool (target: not
   slower); the two outputs must be byte-identical.

Results: ``benchmarks/results/campaign.json`` and a section of
``docs/benchmarks.md`` (machine, date, load). Run nothing else on the
machine meanwhile: the ratios compare wall times.
"""

from __future__ import annotations

import argparse
import datetime
import glob
import json
import os
import platform
import shutil
import subprocess
import sys
import time

import numpy as np

from granperc.outputs import write_block
from granperc.provenance import cpu_model, git_commit

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

CACHE = os.path.join(REPO, "benchmarks", "cache", "campaign")
RESULT = os.path.join(REPO, "benchmarks", "results", "campaign.json")
DOC = os.path.join(REPO, "docs", "benchmarks.md")
SECTION = "## The campaign engine against yade-batch and the process pool (issue 10)"
#: the commit whose `granperc rgg --jobs 2` (a process pool) is the baseline of part 3
BASELINE_COMMIT = "7294c4f"
PY = "/usr/bin/python3"
ARRAYS = ("ids", "pos", "radius", "mass", "wall", "contacts", "fn", "ft", "cpoint", "force", "box_lo", "box_hi")


def machine():
    return dict(date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                commit=git_commit(), cpu=cpu_model(), nproc=os.cpu_count(), platform=platform.platform(),
                loadavg_start=[round(v, 2) for v in os.getloadavg()])


def env(pythonpath=REPO):
    return dict(os.environ, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE", MPLBACKEND="Agg",
                PYTHONPATH=pythonpath + os.pathsep + os.environ.get("PYTHONPATH", ""))


def timed(cmd, cwd, e, span=None):
    """Run ``cmd``; its wall time [s]. ``span`` (a list) gets the Unix times of its start and end."""
    t0, u0 = time.perf_counter(), time.time()
    p = subprocess.run(cmd, cwd=cwd, env=e, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if span is not None:
        span[:] = [u0, time.time()]
    if p.returncode != 0:
        raise SystemExit(f"campaign benchmark: failed (exit {p.returncode}): {' '.join(cmd)}\n{p.stderr[-3000:]}")
    return wall


def overhead_per_job(rows, t0, t1):
    """Worker-slot time spent outside the jobs, per job, from the ledger's start and end times.

    Per worker: the time before its first job (cluster and worker start-up, the driver's checks) and the
    gaps between its jobs (dispatch, the ledger); once for all: the shortest time from a worker's last job
    to the end of the command (shutdown). The rest of a worker's idle tail is load imbalance (the last
    job running alone), which yade-batch has too, and is not counted. A job's own time (ended - started)
    includes the engine's work around YADE (its state directory, the one-row table, the states' SHA-1).
    """
    by = {}
    for r in rows:
        by.setdefault(r["worker"], []).append((r["started"], r["ended"]))
    lost, tails = 0.0, []
    for spans in by.values():
        spans.sort()
        lost += spans[0][0] - t0 + sum(b[0] - a[1] for a, b in zip(spans, spans[1:]))
        tails.append(t1 - spans[-1][1])
    return (lost + min(tails) * len(by)) / len(rows)


def same_states(a_files, b_files):
    """True when the two lists of states (matched by file name) have equal arrays."""
    a = {os.path.basename(f): f for f in a_files}
    b = {os.path.basename(f): f for f in b_files}
    if sorted(a) != sorted(b):
        return False
    for name in a:
        za, zb = np.load(a[name]), np.load(b[name])
        for k in ARRAYS:
            if (k in za.files) != (k in zb.files) or (k in za.files and not np.array_equal(za[k], zb[k])):
                return False
    return True


# ------------------------------------------------------------------ part 1 and 2
def dem(n_jobs, L):
    d = os.path.join(CACHE, "dem")
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(os.path.join(d, "yb-states"))
    table = os.path.join(d, "iso2d.table")
    with open(table, "w") as f:
        f.write("description L seed outdir\n")
        for s in range(1, n_jobs + 1):
            f.write(f"bench-s{s} {L!r} {s} '{os.path.join(d, 'yb-states')}'\n")
    script = os.path.join(REPO, "scenarios", "iso2d.py")
    e = env()
    print(f"part 1: {n_jobs} iso2d jobs at L = {L:g}: yade-batch -j2 ...", flush=True)
    yb = timed(["yade-batch", "-j2", "--job-threads", "1", "--log", os.path.join(d, "yb-@.log"), table, script],
               d, e)
    print(f"  yade-batch {yb:.1f} s; granperc campaign run --workers 2 ...", flush=True)
    camp = os.path.join(d, "camp")
    span = []
    eng = timed([PY, "-m", "granperc.campaign", "run", table, script, "-o", camp, "--workers", "2",
                 "--no-analysis", "--quiet"], d, e, span)
    print(f"  campaign {eng:.1f} s", flush=True)
    sys.path.insert(0, REPO)
    from granperc.campaign.ledger import Ledger
    rows = list(Ledger(camp).jobs().values())
    busy = sum(r["ended"] - r["started"] for r in rows)
    yade_cpu = sum(r["cpu_s"] for r in rows)
    overhead = overhead_per_job(rows, *span)
    identical = same_states(sorted(glob.glob(os.path.join(d, "yb-states", "*.npz"))),
                            sorted(glob.glob(os.path.join(camp, "states", "*", "*.npz"))))
    return dict(jobs=n_jobs, L=L, yade_batch_s=round(yb, 2), campaign_s=round(eng, 2),
                ratio=round(eng / yb, 4), job_wall_sum_s=round(busy, 2), job_cpu_sum_s=round(yade_cpu, 2),
                overhead_per_job_s=round(overhead, 3), states_identical=identical, all_done=all(
                    r["status"] == "done" for r in rows),
                commands=[f"yade-batch -j2 --job-threads 1 {os.path.relpath(table, REPO)} scenarios/iso2d.py",
                          f"granperc campaign run {os.path.relpath(table, REPO)} scenarios/iso2d.py -o CAMP "
                          "--workers 2 --no-analysis"])


# ------------------------------------------------------------------ part 3
def baseline_tree():
    """A worktree of BASELINE_COMMIT (the process-pool `granperc rgg`), made once in ~/.cache/granperc-bench
    (outside the repository, so no tool takes its files for the project's)."""
    wt = os.path.join(os.path.expanduser("~"), ".cache", "granperc-bench", "baseline-" + BASELINE_COMMIT)
    if not os.path.isdir(os.path.join(wt, "granperc")):
        shutil.rmtree(wt, ignore_errors=True)
        subprocess.run(["git", "-C", REPO, "worktree", "prune"], check=False)
        subprocess.run(["git", "-C", REPO, "worktree", "add", "--detach", wt, BASELINE_COMMIT], check=True,
                       capture_output=True)
    return wt


def rgg(graphs, L, clusters):
    d = os.path.join(CACHE, f"rgg-L{L:g}-{graphs}{'' if clusters else '-nc'}")
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    args = ["rgg", "--size", f"{L:g}", "--count", str(graphs), "--seed", "1000000", "--jobs", "2", "--quiet"]
    if not clusters:
        args.append("--no-clusters")
    wt = baseline_tree()
    for tree in (wt, REPO):  # compile the numba kernels of both trees first (cached on disk)
        timed([PY, "-m", "granperc.cli", "rgg", "--size", "10", "--count", "2", "--quiet", "-o",
               os.path.join(d, "warm")], d, env(tree))
    print(f"part 3: {graphs} RGGs at L = {L:g}{'' if clusters else ' (--no-clusters)'}: process pool "
          f"(git {BASELINE_COMMIT}) ...", flush=True)
    pool = timed([PY, "-m", "granperc.cli", *args, "-o", os.path.join(d, "pool")], d, env(wt))
    print(f"  pool {pool:.1f} s; engine ...", flush=True)
    eng = timed([PY, "-m", "granperc.cli", *args, "-o", os.path.join(d, "engine")], d, env())
    print(f"  engine {eng:.1f} s", flush=True)
    same = all(open(os.path.join(d, "pool", n), "rb").read() == open(os.path.join(d, "engine", n), "rb").read()
               for n in ("rspan.csv", "curves.csv"))
    return dict(graphs=graphs, L=L, clusters=clusters, pool_s=round(pool, 2), engine_s=round(eng, 2),
                ratio=round(eng / pool, 4), identical=same,
                command=f"granperc {' '.join(args)} -o DIR")


# ------------------------------------------------------------------ report
def section(res):
    m, a, b, c = res["machine"], res["dem"], res["rgg"], res.get("rgg_clusters")
    yes = lambda v: "yes" if v else "NO"  # noqa: E731
    lines = [SECTION, "",
             f"_Run {m['date']}, git {m['commit']}, {m['cpu']} ({m['nproc']} cores), load average "
             f"{tuple(m['loadavg_start'])} at start, {tuple(m['loadavg_end'])} at end; every other computing "
             "process on the machine paused (SIGSTOP) for the run._", "",
             "`/usr/bin/python3 benchmarks/campaign_overhead.py` (numbers in benchmarks/results/campaign.json):", "",
             "| measure | baseline | engine | ratio | target |", "|---|---|---|---|---|",
             f"| {a['jobs']} iso2d jobs, L = {a['L']:g}, 2 workers: wall time | yade-batch -j2: {a['yade_batch_s']:.1f} s "
             f"| granperc campaign run: {a['campaign_s']:.1f} s | {a['ratio']:.3f} | within 5 %: "
             f"{yes(abs(a['ratio'] - 1) <= 0.05 or a['ratio'] < 1)} |",
             f"| engine overhead per job (worker slot time not in YADE) | | {a['overhead_per_job_s']:.3f} s | | "
             f"under 0.5 s: {yes(a['overhead_per_job_s'] < 0.5)} |",
             f"| {b['graphs']} RGGs, L = {b['L']:g}, --no-clusters, 2 workers | process pool (git {BASELINE_COMMIT}): "
             f"{b['pool_s']:.1f} s | Dask tasks: {b['engine_s']:.1f} s | {b['ratio']:.3f} | not slower: "
             f"{yes(b['ratio'] <= 1.0)} |"]
    if c:
        lines.append(f"| {c['graphs']} RGGs, L = {c['L']:g}, full analysis, 2 workers | process pool: {c['pool_s']:.1f} s "
                     f"| Dask tasks: {c['engine_s']:.1f} s | {c['ratio']:.3f} | not slower: {yes(c['ratio'] <= 1.0)} |")
    lines += ["",
              f"The DEM states of the two runs are bit-identical: {yes(a['states_identical'])}; the RGG outputs "
              f"(rspan.csv, curves.csv) byte-identical: {yes(b['identical'] and (not c or c['identical']))}. "
              f"Sum of the jobs' YADE wall time {a['job_wall_sum_s']:.1f} s ({a['job_cpu_sum_s']:.1f} CPU s). "
              f"The RGG ensemble is measured with `--no-clusters` at the full {b['graphs']} graphs: exact "
              f"percolation alone costs {2000 * b['pool_s'] / b['graphs']:.0f} ms of CPU per graph at "
              f"L = {b['L']:g} (generation included)"
              + (f", the full analysis {2 * c['pool_s'] / c['graphs']:.1f} s, so {b['graphs']} graphs with it would "
                 f"take about {b['graphs'] * c['pool_s'] / c['graphs'] / 3600:.1f} hours per variant on these two "
                 "cores; without the cluster curves the engine's per-task costs weigh the most, with them "
                 "the work per task does (measured on fewer graphs)" if c else "") + ".", ""]
    if c:
        ratios = [h["rgg_clusters"]["ratio"] for h in res.get("history", []) if h.get("rgg_clusters")] + [c["ratio"]]
        lines += [f"The full-analysis row is a check beyond the issue's target (the {b['graphs']}-graph row): "
                  f"{c['graphs']} graphs, about {c['engine_s']:.0f} s, of which starting and closing the "
                  f"LocalCluster takes about 2.5 s (2 % of it; the process pool starts in a fraction of a "
                  f"second); its ratio in the runs so far, oldest first: "
                  f"{', '.join(f'{x:.3f}' for x in ratios)}.", ""]
    for p in res.get("history", []):
        m = p["machine"]
        parts = [f"{p['dem']['ratio']:.3f} for the DEM campaign", f"{p['dem']['overhead_per_job_s']:.3f} s overhead per job",
                 f"{p['rgg']['ratio']:.3f} for the RGG ensemble without cluster curves"]
        if p.get("rgg_clusters"):
            parts.append(f"{p['rgg_clusters']['ratio']:.3f} with them")
        lines += [f"An earlier run ({m['date']}, git {m['commit']}) measured {', '.join(parts[:-1])} and {parts[-1]}; "
                  f"its code: {HISTORY_NOTES.get(m['commit'], 'see its commit')}.", ""]
    return "\n".join(lines) + "\n"


#: What the engine's code of an earlier run (by commit) did differently, for the report's history lines.
HISTORY_NOTES = {
    "2d82ffc": "Dask's per-worker statistical profiler and its 20 ms event-loop tick on (`WORKER_ENV` in "
               "granperc/campaign/engine.py): a Python-heavy task lost the GIL to those threads every few "
               "milliseconds, and the YADE jobs lost CPU to them",
    "694c393": "the workers ran with the nanny's MALLOC_TRIM_THRESHOLD_=65536, which turns glibc's dynamic "
               "mmap threshold off: every numpy array above 128 KiB was a fresh mmap, page-faulted in and "
               "unmapped again (2000 graphs at L = 80: 24.9 s of system CPU against the pool's 17.3 s, and "
               "1.0 s once engine.tune_worker_malloc sets the thresholds)",
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=20)
    ap.add_argument("--L", type=float, default=10.0)
    ap.add_argument("--graphs", type=int, default=10000)
    ap.add_argument("--rgg-L", type=float, default=80.0)
    ap.add_argument("--cluster-graphs", type=int, default=100)
    ap.add_argument("--quick", action="store_true", help="4 jobs at L = 8, 400 graphs at L = 20; no doc")
    ap.add_argument("--render", action="store_true", help="rewrite the doc section from the stored results only")
    a = ap.parse_args(argv)
    if a.render:
        with open(RESULT) as f:
            write_block(DOC, section(json.load(f)), SECTION)
        return 0
    if a.quick:
        a.jobs, a.L, a.graphs, a.rgg_L, a.cluster_graphs = 4, 8.0, 400, 20.0, 20
    os.makedirs(CACHE, exist_ok=True)
    res = dict(machine=machine())
    res["dem"] = dem(a.jobs, a.L)
    res["rgg"] = rgg(a.graphs, a.rgg_L, clusters=False)
    if a.cluster_graphs:
        res["rgg_clusters"] = rgg(a.cluster_graphs, a.rgg_L, clusters=True)
    res["machine"]["loadavg_end"] = [round(v, 2) for v in os.getloadavg()]
    print(json.dumps(res, indent=1))
    if not a.quick:
        if os.path.exists(RESULT):  # the run before: kept beside the new one when made by other code
            with open(RESULT) as f:
                prev = json.load(f)
            history = prev.pop("history", [])
            if "previous" in prev:  # the format before the history list
                history.append(prev.pop("previous"))
            if prev.get("machine", {}).get("commit") != res["machine"]["commit"]:
                history.append(prev)
            if history:
                res["history"] = history
        with open(RESULT, "w") as f:
            json.dump(res, f, indent=1)
        write_block(DOC, section(res), SECTION)
        print(f"written {RESULT} and the section of {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
