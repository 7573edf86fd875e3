#!/usr/bin/python3
"""RGG finite-size-scaling benchmark through the CLI, timed end to end.

    /usr/bin/python3 benchmarks/rgg_fss.py [--count 200] [--sizes 20 40 80] [--jobs 2] [--no-clusters]

Runs ``granperc rgg --size L --count N --seed S -o DIR --jobs J`` for every L
and then ``granperc fss DIR... -o DIR`` (the installed console script, as a
user would), each in its own process, timing every step with
``time.perf_counter``. Outputs go to ``benchmarks/cache/rgg_fss/``
(git-ignored); the P(r) and collapse figures are copied to ``docs/figures/``
as ``rgg_fss_*.png``; the numbers and the command lines to
``benchmarks/results/rgg_fss.json``; and ``docs/benchmarks.md`` is rendered
again (with the results of ``benchmarks/analysis_speed.py`` where present).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)


def granperc_cmd():
    """The ``granperc`` console script, else ``python -m granperc.cli``."""
    exe = shutil.which("granperc")
    return [exe] if exe else [sys.executable, "-m", "granperc.cli"]


def run(cmd, env):
    print("$", " ".join(cmd), flush=True)
    t = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True)
    dt = time.perf_counter() - t
    tail = (proc.stdout + proc.stderr).strip().splitlines()[-3:]
    for line in tail:
        print("   ", line[-200:])
    if proc.returncode != 0:
        raise SystemExit(f"rgg_fss: command failed (exit {proc.returncode}): {' '.join(cmd)}\n"
                         f"{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return dt, proc.stdout


def main(argv=None):
    ap = argparse.ArgumentParser(description="RGG ensemble + FSS through the granperc CLI, timed.")
    ap.add_argument("--sizes", type=float, nargs="+", default=[20, 40, 80])
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-clusters", action="store_true", help="pass --no-clusters to rgg (no S, no gamma/nu)")
    ap.add_argument("--out", default=os.path.join(HERE, "cache", "rgg_fss"))
    args = ap.parse_args(argv)
    if args.count < 2:
        raise SystemExit("rgg_fss: --count must be at least 2")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    gp = granperc_cmd()
    if os.path.isdir(args.out):
        shutil.rmtree(args.out)
    os.makedirs(args.out)
    times, cmds, dirs = {}, [], []
    t0 = time.perf_counter()
    load0 = os.getloadavg()
    for L in args.sizes:
        d = os.path.join(args.out, f"L{L:g}")
        cmd = gp + ["rgg", "--size", f"{L:g}", "--count", str(args.count), "--seed", str(args.seed),
                    "-o", d, "--jobs", str(args.jobs)] + (["--no-clusters"] if args.no_clusters else [])
        times[f"rgg L = {L:g} ({args.count} graphs)"], _ = run(cmd, env)
        cmds.append(" ".join(cmd[len(gp) - 1:]).replace(gp[-1], "granperc"))
        dirs.append(d)
    fss_dir = os.path.join(args.out, "fss")
    cmd = gp + ["fss"] + dirs + ["-o", fss_dir]
    times["fss"], _ = run(cmd, env)
    cmds.append(" ".join(cmd[len(gp) - 1:]).replace(gp[-1], "granperc"))
    total = time.perf_counter() - t0
    with open(os.path.join(fss_dir, "fss.json")) as f:
        res = json.load(f)
    figs = []
    os.makedirs(os.path.join(REPO, "docs", "figures"), exist_ok=True)
    for name in ("P_vs_r.png", "collapse_P.png", "collapse_S.png"):
        src = os.path.join(fss_dir, name)
        if os.path.exists(src):
            dst = "rgg_fss_" + name
            shutil.copyfile(src, os.path.join(REPO, "docs", "figures", dst))
            figs.append(dst)
    from analysis_report import render_doc
    from analysis_speed import machine_info

    info = machine_info()
    info["loadavg_start"] = load0
    info["loadavg_end"] = os.getloadavg()
    out = dict(machine=info, sizes=args.sizes, count=args.count, seed=args.seed, jobs=args.jobs,
               clusters=not args.no_clusters, commands=[c.replace(REPO + os.sep, "") for c in cmds],
               times=times, total_time=total, figures=figs, fss=res)
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    with open(os.path.join(HERE, "results", "rgg_fss.json"), "w") as f:
        json.dump(out, f, indent=1)
    ana = None
    aj = os.path.join(HERE, "results", "analysis.json")
    if os.path.exists(aj):
        with open(aj) as f:
            ana = json.load(f)
    render_doc(os.path.join(REPO, "docs", "benchmarks.md"), ana, out)
    print(f"total {total:.1f} s; r_c = {res.get('r_c')}, nu = {res.get('nu')}, gamma/nu = {res.get('gamma_over_nu')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
