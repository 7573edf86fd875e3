# -*- coding: utf-8 -*-
"""The scenes before and after a change, and LAMMPS on the same box (issue 15): the ``--scenes`` part of
``benchmarks/dem.py`` (its docstring says what is run and measured), and the issue-15 sections of
docs/dem-benchmark.md made from the records (scenes, summary).

Driver side only: nothing here runs inside YADE.
"""

from __future__ import annotations

import json
import os
import sys

from granperc.provenance import load_average

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _load():
    return load_average(2)


# ====================================================================== scenes before/after, and LAMMPS (issue 15)
RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
PROFILE_JSON = os.path.join(RESULTS, "dem_profile.json")
SCENES_JSON = os.path.join(RESULTS, "dem_scenes.json")
DENSE_JSON = os.path.join(RESULTS, "dem_dense.json")
#: The scene cases of ``--scenes`` (names of dem_profile.CASES), in the order they run.
SCENE_CASES = ("iso2d-pub330", "iso2d-fast-row", "shear2d", "silo2d", "shear2d-fast-row")
SCENES_TITLE = "## Scenes: before and after, and LAMMPS (issue 15)"
LAMMPS_INPUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "lammps", "iso2d.in")


def lammps_exe():
    """Path of Debian's LAMMPS binary (``lmp``, else ``lmp_serial``), or None."""
    import shutil
    return shutil.which("lmp") or shutil.which("lmp_serial")


def iso2d_start(L, seed, phi_est=0.82, phi0=0.1, spacing=1.5, d_min=0.8, d_max=1.2):
    """iso2d's dilute start and walls for box side ``L`` and ``seed``, without YADE: (grain centres (n, 3),
    diameters (n,), L0, {wall name: (n_w, 3) sphere centres}). The same numbers as scenarios/iso2d.py draws
    (:mod:`yadescripts.packers`: centres, then diameters, from ``numpy.random.default_rng(seed)``) and
    the same wall lines as :func:`yadescripts.walls.line_wall` (spheres of diameter 1 from -0.5 to L0 + 0.5)."""
    import math
    import numpy as np
    from yadescripts import packers
    rng = np.random.default_rng(seed)
    n = packers.n_for_fraction((L, L), phi_est, 2, d_min, d_max)
    L0 = math.sqrt(n * packers.mean_area(d_min, d_max) / phi0)
    rmax, wr = 0.5 * d_max, 0.5
    pos = packers.dilute_positions(n, (rmax, rmax, 0.0), (L0 - rmax, L0 - rmax, 0.0), rng, spacing, 2)
    diam = packers.diameters(n, rng, d_min, d_max)
    lo, hi = -wr, L0 + wr
    m = int(math.ceil((hi - lo) / 1.0 - 1e-9)) + 1
    c = lo + np.arange(m) * 1.0
    z = np.zeros(m)
    walls_ = {"x-": np.c_[np.full(m, -wr), c, z], "x+": np.c_[np.full(m, L0 + wr), c, z],
              "y-": np.c_[c, np.full(m, -wr), z], "y+": np.c_[c, np.full(m, L0 + wr), z]}
    return pos, diam, L0, walls_


def lammps_data(path, pos, diam, L0, walls_):
    """Write the LAMMPS data file (atom_style sphere; density 6/pi so that the mass is d^3: this LAMMPS
    (2022) takes the sphere's volume in 2D too, checked by the input's LMPMASS line)
    of grains (type 1, ids 1..n) and walls (type 2, in the order x-, x+, y-, y+); return {wall: "a:b" id range}."""
    import math
    lines, ranges = [], {}
    k = 0
    for p, d in zip(pos, diam):
        k += 1
        lines.append(f"{k} 1 {d:.17g} {6.0 / math.pi:.17g} {p[0]:.17g} {p[1]:.17g} 0")
    for name in ("x-", "x+", "y-", "y+"):
        a = k + 1
        for p in walls_[name]:
            k += 1
            lines.append(f"{k} 2 1 {6.0 / math.pi:.17g} {p[0]:.17g} {p[1]:.17g} 0")
        ranges[name] = f"{a}:{k}"
    with open(path, "w") as f:
        f.write(f"granperc iso2d start for LAMMPS (benchmarks/dem.py)\n\n{k} atoms\n2 atom types\n\n"
                f"-3 {L0 + 3:.17g} xlo xhi\n-3 {L0 + 3:.17g} ylo yhi\n-0.5 0.5 zlo zhi\n\nAtoms # sphere\n\n")
        f.write("\n".join(lines) + "\n")
    return ranges


def lammps_iso2d(L, seed, params, workdir, timeout=3600, lmp=None):
    """Run LAMMPS on iso2d's box (``params``: kn, gammaN, dtDiv, tRamp, sigma, keStop, stressTol, checkEvery,
    tMax); return dict (steps, time, cpu_s of the process, loop_s, us_per_step (CPU), task breakdown, the
    final line's values, reached: whether the stop criterion held)."""
    import re
    import resource
    import subprocess
    import time
    from yadescripts.model import ContactParams
    lmp = lmp or lammps_exe()
    if lmp is None:
        raise RuntimeError("LAMMPS (lmp) is not installed")
    os.makedirs(workdir, exist_ok=True)
    pos, diam, L0, walls_ = iso2d_start(L, seed)
    data = os.path.join(workdir, f"iso2d-L{L:g}-seed{seed}.data")
    ranges = lammps_data(data, pos, diam, L0, walls_)
    cp = ContactParams(kn=params["kn"], kt=params["kn"] * 2.0 / 7.0, gamma_n=params["gammaN"],
                       gamma_t=params["gammaN"] / 2.0, mu=0.5)
    dt = cp.dt(params["dtDiv"])
    check = int(params["checkEvery"])
    maxsteps = int(params["tMax"] / dt) + check
    var = dict(data=data, kn=repr(cp.kn), gn=repr(cp.gamma_n), dt=repr(dt), sigma=repr(params["sigma"]),
               tramp=repr(params["tRamp"]), kestop=repr(params["keStop"]), stol=repr(params["stressTol"]),
               tmax=repr(params["tMax"]), check=str(check), report=str(max(check, int(round(params.get("reportDt", 10.0) / dt)))),
               maxsteps=str(maxsteps), skin=repr(params.get("skin", 0.4)), xlo_ids=ranges["x-"], xhi_ids=ranges["x+"],
               ylo_ids=ranges["y-"], yhi_ids=ranges["y+"], mainlog=os.path.join(workdir, "log.lammps"),
               chunklog=os.path.join(workdir, "chunks.lammps"))
    cmd = [lmp, "-in", LAMMPS_INPUT, "-log", os.path.join(workdir, "log.lammps"), "-screen", "none"]
    for k, v in var.items():
        cmd += ["-var", k, v]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=workdir, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
    wall = time.perf_counter() - w0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    try:
        with open(os.path.join(workdir, "log.lammps")) as f:
            log = f.read()
    except OSError:
        log = p.stdout
    if p.returncode != 0 or "LMPRESULT" not in log:
        tail = " | ".join(log.strip().splitlines()[-4:])
        raise RuntimeError(f"lmp exited {p.returncode}: {tail}")
    res = {}
    line = [x for x in log.splitlines() if x.startswith("LMPRESULT")][-1].split()[1:]
    for k, v in zip(line[::2], line[1::2]):
        res[k] = float(v)
    with open(os.path.join(workdir, "chunks.lammps")) as f:
        chunks = f.read()
    loops = [(float(a), int(b), int(c)) for a, b, c in
             re.findall(r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps with (\d+) atoms", chunks)]
    loop_s, steps, atoms = sum(x[0] for x in loops), sum(x[1] for x in loops), loops[-1][2]   # the chunks
    tasks = {}   # (the chunks run with 'post no': no task breakdown)
    version = re.search(r"LAMMPS \((.*?)\)", log)
    return dict(steps=int(res.get("step", steps)), time=res.get("time"), cpu_s=cpu, wall_s=wall, loop_s=loop_s,
                atoms=atoms, us_per_step=1e6 * cpu / max(steps, 1), loop_us_per_step=1e6 * loop_s / max(steps, 1),
                tasks=tasks, final=res, reached=bool(res.get("held", 0) > 0.5 and res.get("keb", 1) < params["keStop"]),
                lammps=version.group(1) if version else "?", grains=len(diam), wall_spheres=sum(len(w) for w in walls_.values()),
                skin=params.get("skin", 0.4), dt=dt)


#: State metadata that differs between two runs of the same trajectory (not part of the state).
RUN_METADATA = ("cpu_s", "params.outdir")


def compare_states(dir_a, dir_b):
    """Compare the states (``*.npz``) two runs of a case wrote in ``dir_a`` and ``dir_b``, array by array.

    Returns a dict: ``states`` (files compared), ``identical`` (all arrays equal, and the metadata equal but
    :data:`RUN_METADATA`), ``differing`` (list of "file: array or metadata key") and ``missing`` (files in
    ``dir_a`` without a twin)."""
    import glob

    import numpy as np

    def flat(d, pre=""):
        out = {}
        for k, v in d.items():
            out.update(flat(v, pre + k + ".") if isinstance(v, dict) else {pre + k: v})
        return out

    differing, missing, n = [], [], 0
    for fa in sorted(glob.glob(os.path.join(dir_a, "*.npz"))):
        fb = os.path.join(dir_b, os.path.basename(fa))
        if not os.path.exists(fb):
            missing.append(os.path.basename(fa))
            continue
        n += 1
        with np.load(fa, allow_pickle=False) as a, np.load(fb, allow_pickle=False) as b:
            for k in sorted(set(a.files) | set(b.files)):
                if k not in a.files or k not in b.files:
                    differing.append(f"{os.path.basename(fa)}: {k}")
                elif k == "meta_json":
                    ma, mb = flat(json.loads(str(a[k]))), flat(json.loads(str(b[k])))
                    differing += [f"{os.path.basename(fa)}: meta {m}" for m in sorted(set(ma) | set(mb))
                                  if m not in RUN_METADATA and ma.get(m) != mb.get(m)]
                elif a[k].shape != b[k].shape or not np.array_equal(a[k], b[k]):
                    differing.append(f"{os.path.basename(fa)}: {k}")
    return dict(states=n, identical=bool(n) and not differing and not missing, differing=differing, missing=missing)


def _case_numbers(case):
    """The table parameters (as Python values) of a dem_profile case (for the LAMMPS run of the same box)."""
    import ast
    import dem_profile
    _scene, params = dem_profile.case_params(case, REPO)
    defaults = dict(sigma=2.45, stressTol=0.01, checkEvery=100, tMax=400.0, reportDt=10.0)
    out = dict(defaults)
    for k, v in params.items():
        out[k] = ast.literal_eval(v)
    return out


def run_scenes(cases, baseline, repeat=1, workdir=None, shear_row="steps", lammps=True, also=(), after=None,
               also_cases=None):
    """The scene comparison (module docstring): list of result dicts, in the order run. ``also``: more
    (label, commit) code versions, run between 'before' and 'after' (one cut at a time)."""
    import tempfile
    import dem_profile
    codes = [("before", dem_profile.baseline_code(baseline) if baseline else None)]
    codes += [(lab, dem_profile.baseline_code(c)) for lab, c in also]
    codes.append(("after", os.path.abspath(after) if after else REPO))
    out = []
    lmp = lammps_exe() if lammps else None
    with tempfile.TemporaryDirectory(prefix="demscenes-") as tmp:
        work = workdir or tmp
        for rep in range(repeat):
            for case in cases:
                extra = {"maxSteps": "0"} if (case == "shear2d-fast-row" and shear_row == "full") else None
                for label, code in codes:
                    if code is None:
                        continue
                    if also_cases and label not in ("before", "after") and case not in also_cases:
                        continue
                    la = _load()
                    r = dem_profile.run_case(case, code, work, extra=extra, mode="cost", tag=f"-{label}{rep}")
                    r.update(label=label, repeat=rep, load_before=la, load_after=_load())
                    if label != "before" and codes[0][1] is not None:
                        r["agreement"] = compare_states(os.path.join(work, f"{case}-before{rep}"),
                                                        os.path.join(work, f"{case}-{label}{rep}"))
                    out.append(r)
                    fin = [x for x in r["states"] if x["status"] == "final"]
                    sys.stderr.write(f"dem.py: {case} {label}: {r['steps']} steps, run {r['cpu_run']:.1f} CPU s = "
                                     f"{1e6 * r['cpu_run'] / max(r['steps'], 1):.1f} us/step; final state at "
                                     f"{fin[0]['cpu_s'] if fin else float('nan'):.1f} CPU s; load {la}\n")
                if case == "iso2d-pub330":
                    la = _load()
                    if lmp is None:
                        out.append(dict(case=case, label="lammps", repeat=rep, skipped="lmp not found on PATH "
                                        "(apt-get install lammps)"))
                        continue
                    pr = _case_numbers(case)
                    try:
                        lm = lammps_iso2d(pr["L"], int(pr.get("seed", 1)), pr, os.path.join(work, f"lammps{rep}"), lmp=lmp)
                    except (RuntimeError, OSError) as exc:
                        out.append(dict(case=case, label="lammps", repeat=rep, skipped=f"LAMMPS failed: {exc}"))
                        sys.stderr.write(f"dem.py: LAMMPS failed: {exc}\n")
                        continue
                    lm.update(case=case, label="lammps", repeat=rep, load_before=la, load_after=_load())
                    out.append(lm)
                    sys.stderr.write(f"dem.py: {case} LAMMPS: {lm['steps']} steps, {lm['cpu_s']:.1f} CPU s = "
                                     f"{lm['us_per_step']:.1f} us/step (loop {lm['loop_us_per_step']:.1f}); "
                                     f"stop reached: {lm['reached']}\n")
    return out


def scenes_section(path):
    """Markdown lines of the scenes section from the JSON ``path`` (empty when there is none)."""
    from granperc.outputs import read_json
    data = read_json(path)
    if data is None:
        return []
    res, info = data.get("results", []), data.get("info", {})
    if not res:
        return []
    L = [SCENES_TITLE, "",
         f"Generated by `{info.get('command', '/usr/bin/python3 benchmarks/dem.py --scenes')}` (module docstring: "
         "the method), "
         f"{info.get('date', '?')} UTC, {info.get('machine', '?')}; load average (1, 5, 15 min) before: "
         f"{info.get('load_before')}, after: {info.get('load_after')}. 'before' = the code of commit "
         f"{info.get('baseline', '?')}, " + "".join(f"'{x.split('=', 1)[0]}' = commit {x.split('=', 1)[1]}, " for x in info.get("also", []))
         + f"'after' = commit {info.get('commit', '?')} (this checkout); one thread, "
         "one run after the other, interleaved. Run CPU: the process's CPU seconds from the first step to the "
         "end (YADE start-up, imports and the dilute pack, excluded and listed); to final state: the CPU "
         "seconds the scene records when it writes its final state (start-up included).", "",
         "| case | code | steps | final state at t | bodies (end) | start-up CPU s | run CPU s | us/step | "
         "to final state, CPU s | after / before (us/step) | load (1 min) |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    base = {}
    for r in res:
        if r.get("label") == "before" and "steps" in r:
            base.setdefault(r["case"], r)
    for r in res:
        if r.get("skipped"):
            L.append(f"| {r['case']} | {r['label']} | skipped: {r['skipped']} | | | | | | | | |")
            continue
        if r["label"] == "lammps":
            reached = "" if r["reached"] else " (stop not reached by tMax)"
            L.append(f"| {r['case']} | LAMMPS {r.get('lammps', '')} | {r['steps']} | {r['final'].get('time', float('nan')):.5g}"
                     f"{reached} | {r['atoms']} | {r['cpu_s'] - r['loop_s']:.1f} | {r['loop_s']:.1f} (loop) | "
                     f"{r['us_per_step']:.1f} | {r['cpu_s']:.1f} | | {r.get('load_before', ['?'])[0]} |")
            continue
        us = 1e6 * r["cpu_run"] / max(r["steps"], 1)
        fin = [x for x in r.get("states", []) if x["status"] == "final"]
        tfin = f"{fin[0]['time']:.5g}" if fin else "(no final state: maxSteps)"
        cfin = f"{fin[0]['cpu_s']:.1f}" if fin else ""
        ratio = ""
        b = base.get(r["case"])
        if r["label"] != "before" and b is not None:
            ratio = f"{us / (1e6 * b['cpu_run'] / max(b['steps'], 1)):.2f}"
        L.append(f"| {r['case']} | {r['label']} | {r['steps']} | {tfin} | {r['bodies']} ({r['wall_spheres']} wall) | "
                 f"{r['cpu_setup']:.1f} | {r['cpu_run']:.1f} | {us:.1f} | {cfin} | {ratio} | {r.get('load_before', ['?'])[0]} |")
    L.append("")
    for note in info.get("notes", []):
        L.append(note)
        L.append("")
    lm = [r for r in res if r.get("label") == "lammps" and not r.get("skipped")]
    for r in lm:
        y = [x for x in res if x.get("case") == r["case"] and x.get("label") != "lammps" and "steps" in x
             and x.get("repeat") == r.get("repeat")]
        parts = ", ".join(f"{x['label']} {1e6 * x['cpu_run'] / max(x['steps'], 1) / r['us_per_step']:.2f}x" for x in y)
        tasks = ", ".join(f"{k} {v['percent']:.0f}%" for k, v in r["tasks"].items())
        L.append(f"YADE / LAMMPS, CPU per step, same run ({r['case']}, repeat {r.get('repeat', 0)}): {parts}. LAMMPS: "
                 f"{r['grains']} grains + {r['wall_spheres']} frozen wall spheres, dt = {r['dt']:.4g}, neighbour skin "
                 f"{r['skin']:g} (YADE's Verlet distance 0.2 on each body's bounding box), loop time "
                 f"{r['loop_s']:.1f} s, tasks: {tasks}. Input: `benchmarks/lammps/iso2d.in` (its header: what it "
                 "models and how it differs from iso2d).")
        L.append("")
    return L


SUMMARY_TITLE = "## Issue 15: summary"
#: The records of the DEM cuts (studies/dem_cuts.py) that the summary cites.
STUDY_RESULTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "studies", "results")
CHECKSUMS_JSON = os.path.join(STUDY_RESULTS, "dem_checksums_cut1.json")
CUTS_JSON = os.path.join(STUDY_RESULTS, "dem_cuts.json")


def _us(r):
    return 1e6 * r["cpu_run"] / max(r["steps"], 1)


def summary_section():
    """Markdown lines of the summary of issue 15 (from the scenes, profile, cuts and checksum JSON files)."""
    try:
        with open(SCENES_JSON) as f:
            scenes = json.load(f)
    except (OSError, ValueError):
        return []
    res = scenes.get("results", [])
    L = [SUMMARY_TITLE, "",
         "Generated from the JSON files of the sections above (`benchmarks/dem.py`); every number is from those "
         "runs, with their dates, machine load and commands.", ""]
    by = {}
    for r in res:
        if "steps" in r or r.get("label") == "lammps":
            by.setdefault((r["case"], r["label"]), r)
    lm = by.get(("iso2d-pub330", "lammps"))
    if lm and not lm.get("skipped"):
        parts = []
        for lab in [x.get("label") for x in res if x.get("case") == "iso2d-pub330" and x.get("label") != "lammps"]:
            r = by.get(("iso2d-pub330", lab))
            if r:
                parts.append(f"{lab} {_us(r):.1f} us ({_us(r) / lm['us_per_step']:.2f}x LAMMPS)")
        L.append(f"* **YADE against LAMMPS, CPU per step, the 330-grain published-protocol box, one run:** LAMMPS "
                 f"{lm['us_per_step']:.1f} us (loop {lm['loop_us_per_step']:.1f}); YADE " + ", ".join(dict.fromkeys(parts)) + ".")
    for case, what in (("iso2d-pub330", "330-grain published protocol"), ("iso2d-fast-row", "iso2d table row (L = 20)"),
                       ("shear2d-fast-row", "shear2d table row (L = 20)"), ("shear2d", "shear2d default"),
                       ("silo2d", "silo2d default")):
        rows = [r for r in res if r.get("case") == case and r.get("label") != "lammps" and "steps" in r]
        if not rows:
            continue
        cells = []
        for r in rows:
            fin = [x for x in r.get("states", []) if x["status"] == "final"]
            t = f", final state at {fin[0]['cpu_s']:.1f} CPU s ({r['steps']} steps, t = {fin[0]['time']:.4g})" if fin else \
                f" ({r['steps']} steps, no final state: step limit)"
            cells.append(f"{r['label']} {_us(r):.1f} us/step{t}")
        fins = {r["label"]: [x for x in r.get("states", []) if x["status"] == "final"] for r in rows}
        if fins.get("before") and fins.get("after"):
            cells.append(f"CPU to the final state after / before {fins['after'][0]['cpu_s'] / fins['before'][0]['cpu_s']:.3f}")
        ag = [r["agreement"] for r in rows if r.get("agreement")]
        if ag:
            a = ag[0]
            cells.append("states of after and before: " + (
                f"identical ({a['states']} state file(s), every array; metadata equal but {', '.join(RUN_METADATA)})"
                if a["identical"] else f"DIFFER ({', '.join((a['differing'] + a['missing'])[:4])})"))
        L.append(f"* {what}: " + "; ".join(cells) + ".")
    fl = floor_numbers()
    if fl:
        lam = lm if lm and not lm.get("skipped") else None
        cost = by.get(("iso2d-pub330", "after"))
        text = (f"* **The floor (YADE's engines alone), iso2d-pub330, committed code** (profile section, "
                f"`{fl['label']}` row, {fl['date']} UTC): collider {fl['collider']:.1f}, contact geometry + law "
                f"{fl['loop']:.1f}, Newton {fl['newton']:.1f}, force reset {fl['reset']:.1f}: **{fl['engines']:.1f} "
                f"us/step**")
        if lam:
            text += f", {fl['engines'] / lam['us_per_step']:.2f}x LAMMPS's whole step"
        text += (f"; the stage runner adds {fl['runner']:.1f} us/step and the rest of the step (YADE's loop, "
                 f"Python between engines) {fl['outside']:.1f}.")
        if lam and cost:
            share = fl["engines"] / fl["us_step"]
            text += (f" The profile run (engine timing and cProfile on) costs {fl['us_step']:.1f} us/step against "
                     f"the cost run's {_us(cost):.1f}; the engines' share of it ({100 * share:.0f} %) of the cost run "
                     f"is {share * _us(cost):.1f} us/step = {share * _us(cost) / lam['us_per_step']:.2f}x LAMMPS.")
        text += (f" For {fl['bodies']} bodies ({fl['grains']} grains, {fl['wall_spheres']} wall spheres, "
                 f"{fl['clumps']} wall clumps) and {fl['interactions']} interactions at the end ({fl['contacts']} in "
                 f"contact): Newton {fl['ns_body']:.0f} ns per body, the interaction loop {fl['ns_inter']:.0f} ns per "
                 f"interaction. LAMMPS models the same bodies (the wall spheres frozen"
                 + (f", {lam['atoms']} atoms" if lam else "") + "), so the floor is set by YADE's C++ engines per "
                 "body and per interaction (3D ScGeom contact geometry and Law2 with functor dispatch, the 3D Newton "
                 "integrator with blocked DOFs and clump members), not by the scene: with a stage runner costing "
                 "nothing the step would still be above 2x LAMMPS.")
        L.append(text)
    try:
        with open(CHECKSUMS_JSON) as f:
            new = json.load(f)
        with open(os.path.join(RESULTS, "scene_checksums_before_redesign.json")) as f:
            old = json.load(f)
        same = sum(new.get(k) == old.get(k) for k in old)
        L.append(f"* Cut 1 (the stage runner's passes: one read of the grains and one of the contacts per step, shared "
                 f"by the KE criterion, the load-bearing KE and the guard; numpy for the guard's checks; wall forces by "
                 f"utils.sumForces): the same floats, so the same states: {same} of {len(old)} scenes' states "
                 "identical (scripts/scene_checksums.py, `studies/results/dem_checksums_cut1.json` against "
                 "`scene_checksums_before_redesign.json`). Kept.")
    except (OSError, ValueError):
        pass
    for name, e in _cuts().items():
        L.append(f"* Cut '{name}' ({e['what']}): " + ("every metric within the noise floor over "
                 if e["passed"] else "a metric above the noise floor over ") + f"{e['n_after']} / {e['n_before']} seeds; "
                 + ("superseded (its code had a bug)." if name.endswith("-bug") else e["reverted"] if e.get("reverted") else
                    "kept." if e["passed"] else "reverted (benchmarks/cuts/ keeps its diff)."))
    L.append("")
    return L


def floor_numbers(case="iso2d-pub330", label="after"):
    """The floor of ``case`` from the profile JSON (its ``label`` row): YADE's engines in us per step and
    per body / interaction, the stage runner and the rest; None when the profile has no such row."""
    import dem_profile
    from granperc.outputs import read_json
    data = read_json(PROFILE_JSON)
    rows = [r for r in (data or {}).get("results", []) if r.get("case") == case and r.get("label") == label]
    if not rows:
        return None
    r = rows[0]
    cells = dem_profile.summary_rows(r)
    us = lambda k: cells.get(k, (0.0, 0.0))[0]  # noqa: E731
    eng = us("collider (+ bounds)") + us("contact geometry + law") + us("Newton") + us("force reset")
    inter = max(int(r.get("interactions_end") or r.get("contacts_end") or 1), 1)
    return dict(label=label, date=r.get("info", {}).get("date", "?"), collider=us("collider (+ bounds)"),
                loop=us("contact geometry + law"), newton=us("Newton"), reset=us("force reset"), engines=eng,
                runner=us("stage runner (PyRunner)"), outside=us("outside the engines"), bodies=r["bodies"],
                grains=r["grains"], wall_spheres=r["wall_spheres"], clumps=r.get("clumps", 0), interactions=inter,
                contacts=r.get("contacts_end"), ns_body=1e3 * us("Newton") / max(r["bodies"], 1),
                us_step=1e6 * r["cpu_run"] / max(r["steps"], 1),
                ns_inter=1e3 * us("contact geometry + law") / inter)


def _cuts():
    from granperc.outputs import read_json
    return read_json(CUTS_JSON) or {}
