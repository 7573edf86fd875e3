# -*- coding: utf-8 -*-
"""Where a scene's DEM time goes: YADE's engine timing and a Python profile of the stage runner.

Run (one scene after the other, one thread each; writes benchmarks/results/dem_profile.json, which
``benchmarks/dem.py`` renders into docs/dem-benchmark.md)::

    /usr/bin/python3 benchmarks/dem_profile.py                      # every case of CASES
    /usr/bin/python3 benchmarks/dem_profile.py --cases iso2d,iso2d-pub330 --json /tmp/p.json
    /usr/bin/python3 benchmarks/dem_profile.py --code DIR            # profile the scenes of another checkout

What is measured. Each case is one fresh ``yade -n -x -j1`` process that runs the scene file itself
(``scenarios/NAME.py`` with the case's one-row table) inside this file's worker, which changes nothing
in the scene and only wraps two methods of :class:`yadescripts.scene.Stage`:

* ``Stage.start``: after the engines are set, ``O.timingEnabled = True`` (YADE's own engine timing:
  ``Engine.execTime`` in ns and ``execCount`` of every engine, and the engines' ``timingDeltas``,
  as ``yade.timing.stats()`` prints them);
* ``Stage.__call__`` (the ONE PyRunner of the scene): every call runs under one ``cProfile.Profile``
  (pure-Python frames only: YADE's Boost.Python methods are not traced, so the profiler costs a few
  microseconds per call), and its CPU time is summed.

At the end the worker prints one line ``DEMPROFILE {json}``: steps, bodies (grains, wall spheres),
contacts at the end, CPU seconds of the process before the first step (start-up: imports, the dilute
pack, the walls), of the run, and of every engine (us per step and share of the run), the collider's
number of runs, the stage runner's calls and its CPU per call, and the Python functions of the runner
with the largest own time (``tottime``) and their cumulative time, grouped by what they do
(:data:`GROUPS`: kinetic energy, guard, load-bearing KE, wall forces and controller, export).

Cost: the scenes' own (CASES gives each case's parameters; the whole set takes about 10 CPU minutes).
"""

from __future__ import annotations

import json
import os
import sys

JOB_ENV = "GRANPERC_PROFILE_JOB"

#: The profiled cases: name -> (scene, table parameters, note). ``table`` entries name a scene table
#: file and its first data row instead (``{"table": "scenarios/iso2d-fast.table"}``).
PUB330 = dict(L=17.9, kn=1.336e5, gammaN=87.82, dtDiv=50.0, tRamp=50.0, keStop=1e-11, keGrains="bearing")
CASES = {
    "iso2d": ("iso2d", {}, "small default"),
    "iso2d-pub330": ("iso2d", PUB330, "330 grains, published protocol, ramp 50 (the LAMMPS comparison)"),
    "iso2d-fast-row": ("iso2d", {"table": "scenarios/iso2d-fast.table"}, "table row s1 (L = 20)"),
    "uniaxial2d": ("uniaxial2d", {}, "small default"),
    "pointforce2d": ("pointforce2d", {}, "small default"),
    "shear2d": ("shear2d", {}, "small default"),
    "shear2d-fast-row": ("shear2d", {"table": "scenarios/shear2d-fast.table", "maxSteps": 200000},
                         "table row s1 (L = 20), first 200000 steps"),
    "silo2d": ("silo2d", {}, "small default"),
    "shear3d": ("shear3d", {}, "small default"),
    "silo3d": ("silo3d", {}, "small default"),
    "column3d": ("column3d", {}, "small default"),
}
#: The paper-size rows (``scenarios/SCENE.table``: L = 100, about 10^4 grains, or the paper's box), their
#: first 20000 steps only (a whole run is CPU-hours): the per-step split at the size the publication ran.
#: scene -> what the row is.
PAPER_ROWS = {"iso2d": "L = 100", "uniaxial2d": "L = 100", "pointforce2d": "100 x 50", "shear2d": "L = 100",
              "silo2d": "40 x 490", "shear3d": "30 x 20 x 21", "silo3d": "20 x 25 x 265", "column3d": "20 x 25 x 265"}
CASES.update({f"{scene}-paper-row": (scene, {"table": f"scenarios/{scene}.table", "maxSteps": 20000},
                                     f"paper row ({box}), first 20000 steps" + (" of the pour" if "silo" in scene
                                                                                or scene == "column3d" else ""))
              for scene, box in PAPER_ROWS.items()})
DEFAULT_CASES = list(CASES)

#: Profile groups: label -> names of Python functions (``module:function``, suffix match) whose
#: CUMULATIVE time is the group's (the first of them that is on the stack counts; see _groups).
GROUPS = {
    "kinetic energy (stop.ke_per_grain)": ("stop.py:ke_per_grain",),
    "guard (Guard.check)": ("guard.py:check",),
    "load-bearing KE (stop.ke_bearing)": ("stop.py:ke_bearing", "stop.py:bearing_ids"),
    "wall forces and controller": ("controllers.py:apply", "controllers.py:stress", "walls.py:contact_force",
                                   "walls.py:normal_load", "controllers.py:loaded_extent"),
    "export (states, checkpoints)": ("export.py:export_state", "export.py:save_state", "export.py:checkpoint"),
    "rain / pour (silo)": ("rain.py:",),
}


# ====================================================================== worker (inside YADE)
def _worker(job):
    import cProfile
    import io
    import pstats
    import time
    from contextlib import redirect_stdout

    from yade import O
    import yadescripts.scene as scene_mod

    t_proc0 = time.process_time()
    prof = cProfile.Profile(builtins=False)   # Python frames only: builtins traced would cost more than they take
    acc = dict(calls=0, cpu=0.0, start_cpu=None, start_iter=None)

    orig_start, orig_call = scene_mod.Stage.start, scene_mod.Stage.__call__

    profile = job.get("mode", "profile") == "profile"   # "cost": no timing, no profiler (plain cost)

    def start(self):
        orig_start(self)
        O.timingEnabled = profile
        acc["start_cpu"] = time.process_time()
        acc["start_wall"] = time.perf_counter()
        acc["start_iter"] = O.iter

    def call(self):
        c0 = time.process_time()
        if profile:
            prof.enable()
        try:
            orig_call(self)
        finally:
            if profile:
                prof.disable()
            acc["calls"] += 1
            acc["cpu"] += time.process_time() - c0

    scene_mod.Stage.start, scene_mod.Stage.__call__ = start, call
    path = job["scene"]
    code = compile(open(path).read(), path, "exec")
    g = {"__name__": "__main__", "__file__": path}
    status = 0
    try:
        exec(code, g)
    except SystemExit as exc:
        status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    t_end = time.process_time()
    w_end = time.perf_counter()
    steps = int(O.iter) - int(acc["start_iter"] or 0)
    run_cpu = t_end - (acc["start_cpu"] if acc["start_cpu"] is not None else t_proc0)
    engines = []
    for e in O.engines:
        d = dict(name=type(e).__name__, label=str(getattr(e, "label", "")), exec_s=e.execTime * 1e-9,
                 count=int(e.execCount))
        try:
            d["deltas"] = [[str(lab), ns * 1e-9, int(cnt)] for lab, ns, cnt in e.timingDeltas.data]
        except Exception:   # engines without timing deltas
            d["deltas"] = []
        engines.append(d)
    eng_total = sum(e["exec_s"] for e in engines)
    for e in engines:
        e["us_per_step"] = 1e6 * e["exec_s"] / max(steps, 1)
        e["share"] = e["exec_s"] / eng_total if eng_total > 0 else float("nan")
    coll = [e for e in O.engines if type(e).__name__ == "InsertionSortCollider"]
    from yadescripts.model import GRAIN_MASK
    grains = walls = clumps = 0
    for b in O.bodies:
        if b is None:
            continue
        if b.isClump:
            clumps += 1
        elif b.groupMask == GRAIN_MASK:
            grains += 1
        else:
            walls += 1
    rows = []
    st = pstats.Stats(prof) if profile and acc["calls"] else None
    for (fn, line, name), (cc, nc, tt, ct, _callers) in (st.stats.items() if st else ()):
        rows.append(dict(func=f"{os.path.basename(fn)}:{name}", where=f"{_short(fn)}:{line}", ncalls=int(nc),
                         tottime=float(tt), cumtime=float(ct)))
    rows.sort(key=lambda r: -r["tottime"])
    groups = {}
    for label, keys in GROUPS.items():
        groups[label] = max([r["cumtime"] for r in rows if any(r["func"].startswith(k) if k.endswith(":")
                                                                 else r["func"] == k for k in keys)] or [0.0])
    buf = io.StringIO()
    if profile:
        try:
            import yade.timing
            with redirect_stdout(buf):
                yade.timing.stats()
        except Exception as exc:  # pragma: no cover - timing module missing
            buf.write(f"yade.timing.stats() failed: {exc}")
    import yade.config
    out = dict(case=job["case"], scene=job["scene_name"], status=status, steps=steps, time=float(O.time),
               dt=float(O.dt), grains=grains, wall_spheres=walls, clumps=clumps, bodies=grains + walls,
               contacts_end=int(O.interactions.countReal()), interactions_end=len(O.interactions),
               cpu_total=t_end, cpu_setup=(acc["start_cpu"] - 0.0) if acc["start_cpu"] is not None else None,
               cpu_run=run_cpu, wall_run=w_end - acc.get("start_wall", w_end), engines=engines, engines_s=eng_total,
               collider_runs=int(coll[0].numAction) if coll else None,
               runner=dict(calls=acc["calls"], cpu_s=acc["cpu"], us_per_call=1e6 * acc["cpu"] / max(acc["calls"], 1),
                           us_per_step=1e6 * acc["cpu"] / max(steps, 1)),
               python_top=rows[:25], python_groups=groups, timing_stats=buf.getvalue(),
               yade=str(yade.config.version))
    sys.stdout.flush()
    print("DEMPROFILE " + json.dumps(out))
    sys.stdout.flush()
    os._exit(0)


def _short(fn):
    for key in ("yadescripts/", "granperc/", "scenarios/"):
        if key in fn:
            return key + fn.split(key, 1)[1]
    return os.path.basename(fn)


# ====================================================================== driver
def baseline_code(commit, cache=None):
    """A directory holding ``scenarios/``, ``yadescripts/`` and ``granperc/`` of ``commit`` (``git archive``
    into ``benchmarks/cache/dem-baseline-<commit>``; made once, the repository's work tree and index are not
    touched). Returns its path."""
    import subprocess
    import tarfile
    import io
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    sha = subprocess.run(["git", "-C", repo, "rev-parse", "--short", commit], capture_output=True, text=True,
                         check=True).stdout.strip()
    d = os.path.join(cache or os.path.join(repo, "benchmarks", "cache"), f"dem-baseline-{sha}")
    if not os.path.isdir(os.path.join(d, "yadescripts")):
        tar = subprocess.run(["git", "-C", repo, "archive", "--format=tar", sha, "scenarios", "yadescripts", "granperc"],
                             capture_output=True, check=True).stdout
        os.makedirs(d, exist_ok=True)
        with tarfile.open(fileobj=io.BytesIO(tar)) as t:
            t.extractall(d)
    return d


def table_row(path):
    """(header names, first data row values as text, its 1-based line number) of a yade-batch table."""
    with open(path) as f:
        lines = f.read().splitlines()
    header = None
    for k, line in enumerate(lines, 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if header is None:
            header = s.split()
            continue
        return header, s.split(), k
    raise ValueError(f"{path}: no data row")


def case_params(case, code):
    """Parameters (dict of Python literals as text) of one case: the scene defaults overridden by the case's
    own; a ``table`` case reads the first row of that table (``description`` dropped)."""
    scene, params, _note = CASES[case]
    params = dict(params)
    out = {}
    if "table" in params:
        names, values, _ = table_row(os.path.join(code, params.pop("table")))
        for n, v in zip(names, values):
            if n != "description":
                out[n] = v
    for k, v in params.items():
        out[k] = repr(v)
    return scene, out


def run_case(case, code, workdir, timeout=3600, extra=None, mode="profile", tag=""):
    """Run one case; return the worker's dict plus the driver's view of the process (wall seconds, the
    child's CPU seconds) and the summaries of the states it wrote (``states``: file name, status, steps,
    time, cpu_s at the write).

    ``mode``: "profile" (engine timing and the runner's Python profile) or "cost" (neither: the plain
    cost, the CPU split into start-up and run). ``code``: the checkout whose scene runs. ``extra``: table
    values (text) overriding the case's."""
    import resource
    import shutil
    import subprocess
    import time
    yade = shutil.which("yade")
    if yade is None:
        raise RuntimeError("yade executable not found (run `bash install.sh`)")
    scene, params = case_params(case, code)
    params.update(extra or {})
    d = os.path.join(workdir, case + tag)
    os.makedirs(d, exist_ok=True)
    params["outdir"] = repr(d)
    table = os.path.join(d, "profile.table")
    with open(table, "w") as f:
        f.write(" ".join(params) + "\n" + " ".join(v.replace(" ", "") for v in params.values()) + "\n")
    env = dict(os.environ, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE", YADE_BATCH=f"{table}:2",
               PYTHONPATH=code + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env[JOB_ENV] = json.dumps(dict(case=case, scene_name=scene, scene=os.path.join(code, "scenarios", scene + ".py"),
                                   mode=mode))
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    p = subprocess.run([yade, "-n", "-x", "-j1", os.path.abspath(__file__)], cwd=d, env=env,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout)
    wall = time.perf_counter() - w0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    for line in p.stdout.splitlines():
        if line.startswith("DEMPROFILE "):
            out = json.loads(line[len("DEMPROFILE "):])
            out.update(wall_s=wall, child_cpu_s=(r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime),
                       note=CASES[case][2], params=params, log_tail=p.stdout.strip().splitlines()[-4:],
                       mode=mode, code=code, states=_states(d))
            return out
    tail = " | ".join(p.stdout.strip().splitlines()[-5:])
    raise RuntimeError(f"case {case}: yade exited {p.returncode} without a profile: {tail}")


def _states(d):
    """Summaries of the states a run wrote in ``d`` (its ``*.summary.json``), sorted by name."""
    import glob
    out = []
    for f in sorted(glob.glob(os.path.join(d, "*.summary.json"))):
        try:
            with open(f) as fh:
                s = json.load(fh)
        except (OSError, ValueError):
            continue
        out.append(dict(file=os.path.basename(f)[:-len(".summary.json")], status=s.get("status"),
                        steps=s.get("steps"), time=s.get("time"), cpu_s=s.get("cpu_s"), n_bodies=s.get("n_bodies"),
                        n_grains=s.get("n_grains")))
    return out


def summary_rows(prof):
    """The per-scene table's cells of one profile: dict label -> (us per step, share of the run).

    YADE's engine timing is wall-clock time, so the shares are of the run's WALL time (first step to the
    end); the CPU share of the run (CPU / wall) says how much of a core it had."""
    steps = max(prof["steps"], 1)
    run = max(prof.get("wall_run", prof["cpu_run"]), 1e-12)
    cells = {}
    runner_s = 0.0
    for e in prof["engines"]:
        key = {"ForceResetter": "force reset", "InsertionSortCollider": "collider (+ bounds)",
               "InteractionLoop": "contact geometry + law", "NewtonIntegrator": "Newton"}.get(e["name"])
        if e["name"] == "PyRunner":
            runner_s += e["exec_s"]
            continue
        if key is None:
            key = e["name"]
        s = e["exec_s"]
        cells[key] = (1e6 * s / steps, s / run)
    cells["stage runner (PyRunner)"] = (1e6 * runner_s / steps, runner_s / run)
    other = run - prof["engines_s"]
    cells["outside the engines"] = (1e6 * other / steps, other / run)
    return cells


DOC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "dem-benchmark.md")
SECTION = "## Profile of the scenes (issue 15)"
#: Columns of the per-scene table, in order (labels of :func:`summary_rows`).
COLUMNS = ("collider (+ bounds)", "contact geometry + law", "Newton", "force reset", "stage runner (PyRunner)",
           "outside the engines")


def profile_section(path):
    """The Markdown lines of the profile section from the JSON ``path`` (empty when there is none)."""
    from granperc.outputs import read_json
    data = read_json(path)
    if data is None:
        return []
    res = data.get("results", [])
    if not res:
        return []
    L = [SECTION, "",
         "Generated by `/usr/bin/python3 benchmarks/dem_profile.py` (its docstring gives the method) from "
         f"`{os.path.relpath(path, os.path.dirname(os.path.dirname(DOC)))}`; one fresh `yade -n -x -j1` process "
         "per case, one case after the other. Engine columns: YADE's own timing (`O.timingEnabled`, "
         "`Engine.execTime`, wall-clock) in microseconds per step and (in brackets) share of the run's wall "
         "time (first step to the end); 'outside the engines' is the rest of the run (YADE's loop, the "
         "Python interpreter between engines); 'CPU share' = the run's CPU seconds / its wall seconds (below "
         "1: other jobs had part of the core). The stage runner is the scene's ONE "
         "PyRunner; its Python work is profiled with cProfile (pure-Python frames: YADE's Boost.Python "
         "methods are not traced, so the profiler adds little) and split below the table.", ""]
    L.append("| case | code | steps | bodies (grains + wall spheres) | contacts (end) | start-up CPU s | run CPU s | "
             "us/step (CPU) | " + " | ".join(COLUMNS) + " | collider runs | runner calls | runner us/call (CPU) | "
             "CPU share | load (1 min) |")
    L.append("|---" * (13 + len(COLUMNS)) + "|")
    for r in res:
        cells = summary_rows(r)
        c = " | ".join(f"{cells[k][0]:.1f} ({100 * cells[k][1]:.0f}%)" if k in cells else "" for k in COLUMNS)
        info = r.get("info", {})
        L.append(f"| {r['case']} | {r.get('label') or info.get('commit', '?')} | {r['steps']} | {r['bodies']} ({r['grains']} + "
                 f"{r['wall_spheres']}) | {r['contacts_end']} | {r['cpu_setup']:.1f} | {r['cpu_run']:.1f} | "
                 f"{1e6 * r['cpu_run'] / max(r['steps'], 1):.1f} | {c} | {r.get('collider_runs')} | "
                 f"{r['runner']['calls']} | {r['runner']['us_per_call']:.0f} | "
                 f"{r['cpu_run'] / max(r.get('wall_run', r['cpu_run']), 1e-12):.2f} | {r.get('load_before', ['?'])[0]} |")
    L.append("")
    L.append("Cases: " + "; ".join(f"`{r['case']}`: {r.get('note', '')}" for r in res) + ". Parameters: "
             "`benchmarks/dem_profile.py` CASES (`iso2d-pub330`: " + ", ".join(f"{k} = {v}" for k, v in PUB330.items())
             + ", everything else the scene's default).")
    L.append("")
    L.append("Stage runner, by what its Python time is spent on (cumulative seconds of the group's functions "
             "over the run, and us per runner call):")
    L.append("")
    labels = list(GROUPS)
    L.append("| case | runner CPU s | " + " | ".join(labels) + " | top own-time functions |")
    L.append("|---" * (3 + len(labels)) + "|")
    for r in res:
        calls = max(r["runner"]["calls"], 1)
        g = " | ".join(f"{r['python_groups'].get(k, 0.0):.2f} ({1e6 * r['python_groups'].get(k, 0.0) / calls:.0f})"
                       for k in labels)
        top = ", ".join(f"{t['func']} {t['tottime']:.2f}" for t in r["python_top"][:4])
        L.append(f"| {r['case']} {r.get('label', '')} | {r['runner']['cpu_s']:.2f} | {g} | {top} |")
    L.append("")
    dates = sorted({r.get("info", {}).get("date", "?") for r in res})
    loads = sorted({str(r.get("load_before")) for r in res})
    L.append(f"Measured {', '.join(dates)} UTC on {res[0].get('info', {}).get('machine', '?')}; load average "
             f"(1, 5, 15 min) before each case: {', '.join(loads)}; YADE {res[0].get('yade', '?')}. Command: "
             f"`{res[0].get('info', {}).get('command', '')}`.")
    L.append("")
    return L


def write_section(doc, path):
    """Put the profile section of ``path`` into the document ``doc`` (replacing an older one)."""
    from granperc.outputs import write_block
    lines = profile_section(path)
    if lines:
        write_block(doc, "\n".join(lines), SECTION)


def main(argv=None):
    """Driver: run the cases one after the other and write the JSON (and, unless --no-doc, the document)."""
    import argparse
    import datetime
    import tempfile
    here = os.path.dirname(os.path.abspath(__file__))
    repo = os.path.dirname(here)
    from granperc.provenance import git_commit, load_average, machine_line
    ap = argparse.ArgumentParser(description="Profile the scenes (YADE engine timing + Python profile of the runner).")
    ap.add_argument("--cases", default=",".join(DEFAULT_CASES), help="comma-separated cases (default: all of CASES)")
    ap.add_argument("--code", default=repo, help="checkout whose scenarios/ and yadescripts/ are profiled (default: this one)")
    ap.add_argument("--json", default=os.path.join(here, "results", "dem_profile.json"))
    ap.add_argument("--workdir", default=None, help="where the runs write their states (default: a temporary directory)")
    ap.add_argument("--no-doc", action="store_true", help="do not rewrite docs/dem-benchmark.md")
    ap.add_argument("--label", default="", help="a name for the code profiled (e.g. 'before'); its cases are kept "
                                                "apart from those of other labels in the JSON")
    a = ap.parse_args(argv)
    cases = [c for c in a.cases.split(",") if c]
    bad = [c for c in cases if c not in CASES]
    if bad:
        sys.stderr.write(f"dem_profile.py: error: unknown case(s) {bad}; known: {list(CASES)}\n")
        return 2
    info = dict(date=datetime.datetime.utcnow().strftime("%Y-%m-%d %H:%M"), machine=machine_line(),
                load_before=load_average(2), commit=git_commit(), code=os.path.abspath(a.code),
                command="/usr/bin/python3 benchmarks/dem_profile.py " + " ".join(sys.argv[1:] if argv is None else argv))
    results = []
    with tempfile.TemporaryDirectory(prefix="demprofile-") as tmp:
        work = a.workdir or tmp
        for c in cases:
            la = load_average(2)
            r = run_case(c, os.path.abspath(a.code), work, tag=f"-{a.label}" if a.label else "")
            r["load_before"] = la
            r["label"] = a.label
            results.append(r)
            run = r["cpu_run"]
            sys.stderr.write(f"dem_profile.py: {c}: {r['steps']} steps, {r['bodies']} bodies, run {run:.1f} CPU s "
                             f"({1e6 * run / max(r['steps'], 1):.1f} us/step), runner {r['runner']['us_per_step']:.1f} "
                             f"us/step, load {la}\n")
    info["load_after"] = load_average(2)
    os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
    old = {}
    if os.path.exists(a.json):
        try:
            with open(a.json) as f:
                old = {(r["case"], r.get("label", "")): r for r in json.load(f).get("results", [])}
        except (OSError, ValueError):
            old = {}
    for r in results:   # a partial rerun replaces its cases (of its label) and keeps the others
        old[(r["case"], a.label)] = dict(r, info=info)
    merged = sorted(old.values(), key=lambda r: (list(CASES).index(r["case"]) if r["case"] in CASES else 99,
                                                 r.get("label", "")))
    with open(a.json, "w") as f:
        json.dump(dict(info=info, results=merged), f, indent=1)
    sys.stderr.write(f"dem_profile.py: wrote {a.json}\n")
    if not a.no_doc:
        write_section(DOC, a.json)
        sys.stderr.write(f"dem_profile.py: wrote the profile section of {DOC}\n")
    return 0


if os.environ.get(JOB_ENV):
    _worker(json.loads(os.environ[JOB_ENV]))
elif __name__ == "__main__":
    sys.exit(main())
