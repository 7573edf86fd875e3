# -*- coding: utf-8 -*-
"""YADE throughput benchmark: particle-steps per second of dense 2D and 3D states.

Run (about 2-4 minutes on two cores; writes docs/dem-benchmark.md)::

    /usr/bin/python3 benchmarks/dem.py            # driver: launches the YADE runs
    /usr/bin/python3 benchmarks/dem.py --quick    # smoke run, tiny sizes, no document

What is measured. A dense, jammed, polydisperse packing (diameters uniform
in [0.8, 1.2] d_p) between two particle walls, periodic along the other
axes, is made without YADE by :func:`granperc.generators.synthetic.jammed_packing`
(cached in benchmarks/cache/) and loaded into YADE with the project's
contact model and walls (:mod:`yadescripts.model`, :mod:`yadescripts.walls`):
every grain its own ``ViscElMat`` (published SPEC parameters: k_n = 1.336e5,
gamma_n = 87.82, mu = 0.5, dt = t_coll/50), 2D grains as a monolayer with
``blockedDOFs = 'zXY'``, walls as velocity-driven clumps of touching spheres,
the canonical engine list (:func:`yadescripts.model.engines`: no numerical
damping). So that the collider and the contact list do real work, the
packing is sheared at constant volume: the top wall moves at +Vw and the
bottom wall at -Vw along x (Vw = 0.05 sqrt(g d_p) by default). After a
warm-up (``--warmup`` steps, not timed) ``--steps`` steps are timed with
``time.perf_counter`` around ``O.run(steps, True)``; the process's CPU time
(``time.process_time``, all threads) is recorded too, and CPU seconds over
wall seconds (the "CPU share") shows how much of a core the run got on a
shared machine.

Each (dimension, thread count) is one fresh ``yade -n -x -jT`` process with
``OMP_WAIT_POLICY=PASSIVE`` (the default ACTIVE policy spins idle threads and
made ``-j2`` far slower than ``-j1`` on this machine). The runs are
interleaved (1, 2, 1, 2, ... threads) when ``--repeat`` > 1, and the best
repeat of each is reported, so that the 2-thread/1-thread ratio compares
runs made in the same invocation under similar load.

Throughput = (grains + wall spheres) x steps / wall seconds. The per-step
cost of YADE is O(N + M) (N bodies, M contacts): collider sweep, contact
law, integration.

Scenes, before and after, and LAMMPS (issue 15; ``--scenes``, about 20-30 CPU minutes)::

    /usr/bin/python3 benchmarks/dem.py --scenes --baseline 2d82ffc [--no-dense] [--shear-row full]

runs, one after the other on one thread, each case of :data:`SCENE_CASES` (the cases of
``benchmarks/dem_profile.py``: the 330-grain published-protocol iso2d box, the iso2d table row at
L = 20, the small defaults of shear2d and silo2d, the shear2d table row) with the code of the
``--baseline`` commit ("before": ``git archive`` of its scenarios/, yadescripts/ and granperc/ into
benchmarks/cache/, the repository itself untouched) and with this checkout ("after"), interleaved
(before, after, before, after, ... with ``--repeat``), and LAMMPS (:func:`lammps_iso2d`: Debian's
``lmp``, the input benchmarks/lammps/iso2d.in) on the 330-grain box from the same dilute start right
after its YADE pair. Each YADE run is the scene itself in a fresh ``yade -n -x -j1`` process
(``dem_profile``'s worker in "cost" mode: no timing, no profiler), whose CPU time is split into start-up
(before the first step) and run; cost per step = run CPU / steps, time to the final state = the CPU
seconds the scene records in the final state's summary. LAMMPS: the CPU time of the ``lmp`` process
(``getrusage``), its own loop time and task breakdown; cost per step = process CPU / steps. Results
go to benchmarks/results/dem_scenes.json and the section "Scenes: before and after, and LAMMPS" of
the report. ``lmp`` absent: the LAMMPS row is skipped with that reason.

The worker part of this file runs inside YADE (it is selected by the
``GRANPERC_DEM_JOB`` environment variable, a JSON job description) and
prints one line ``DEMBENCH {json}``.
"""

from __future__ import annotations

import json
import os
import sys

JOB_ENV = "GRANPERC_DEM_JOB"
if not os.environ.get(JOB_ENV):
    # the driver. (The worker needs none of this, and inside YADE __file__ is the yade executable, so
    # the sibling module could not be found from it.)
    _HERE = os.path.dirname(os.path.abspath(__file__))
    if _HERE not in sys.path:  # loaded by its path (tests): the sibling module must be importable
        sys.path.insert(0, _HERE)
    REPO = os.path.dirname(_HERE)
    from granperc.provenance import load_average, machine_line
    from dem_scenes import (DENSE_JSON, PROFILE_JSON, RESULTS, SCENE_CASES, SCENES_JSON, SCENES_TITLE,  # noqa: F401
                            SUMMARY_TITLE, run_scenes, scenes_section, summary_section)


# ====================================================================== worker (inside YADE)
def _worker(job):
    import math
    import time

    import numpy as np
    from yade import O

    from granperc.state import load_state
    from yadescripts import packers as packing, walls
    from yadescripts.model import PUBLISHED, engines

    st = load_state(job["state"])
    dim = int(st.dim)
    cp = PUBLISHED
    grain = np.asarray(st.wall) < 0
    pos = np.array(st.pos, dtype=float)
    rad = np.asarray(st.radius, dtype=float)
    wallrow = ~grain
    y_lo = float(np.min(pos[wallrow & (np.asarray(st.wall) == 0), 1]))
    y_hi = float(np.max(pos[wallrow & (np.asarray(st.wall) == 1), 1]))
    lx = float(st.box_hi[0] - st.box_lo[0])
    y0 = 2.0  # wall y- centre line in the YADE cell
    shift = y0 - y_lo
    height = y_hi - y_lo
    ly = height + 2 * y0 + 2.0  # taller than the gap: no interaction across the y period
    if dim == 2:
        zc, lz = 2.5, 5.0  # > twice the largest bounding box (2D monolayer in a 3D-periodic cell)
    else:
        zc, lz = 0.0, float(st.box_hi[2] - st.box_lo[2])
    O.periodic = True
    O.cell.setBox(lx, ly, lz)

    gp = pos[grain].copy()
    gp[:, 1] += shift
    if dim == 2:
        gp[:, 2] = zc
    diam = 2.0 * rad[grain]
    packing.add_grains(cp, gp, diam, dim)
    if dim == 2:
        W = [walls.line_wall(cp, "y-", 1, -1, y0, 0, 0.0, lx, periodic=True, z=zc),
             walls.line_wall(cp, "y+", 1, +1, y0 + height, 0, 0.0, lx, periodic=True, z=zc)]
    else:
        W = [walls.lattice_wall(cp, "y-", 1, -1, y0, 0, (0.0, lx), 2, (0.0, lz), periodic1=True, periodic2=True),
             walls.lattice_wall(cp, "y+", 1, +1, y0 + height, 0, (0.0, lx), 2, (0.0, lz),
                                periodic1=True, periodic2=True)]
    vw = float(job["vw"])
    W[0].drive(vel=(-vw, 0.0, 0.0))
    W[1].drive(vel=(vw, 0.0, 0.0))
    n_wall = sum(len(w.members) for w in W)
    n_bodies = int(grain.sum()) + n_wall  # spheres (clump containers not counted)

    O.dt = cp.dt(50.0)
    O.engines = engines()
    coll = O.engines[1]
    O.run(int(job["warmup"]), True)
    c0 = len([i for i in O.interactions if i.isReal])
    a0 = coll.numAction
    t0, p0 = time.perf_counter(), time.process_time()
    O.run(int(job["steps"]), True)
    wall_s = time.perf_counter() - t0
    cpu_s = time.process_time() - p0  # CPU seconds of all threads of this process
    c1 = len([i for i in O.interactions if i.isReal])
    vel = np.array([b.state.vel for b in O.bodies if b is not None and not b.isClump and b.groupMask == 1])
    ok = bool(np.all(np.isfinite(vel)))
    import yade.config
    out = dict(dim=dim, grains=int(grain.sum()), wall_spheres=n_wall, bodies=n_bodies,
               threads=int(O.numThreads), steps=int(job["steps"]), warmup=int(job["warmup"]),
               wall_s=wall_s, cpu_s=cpu_s, cpu_share=cpu_s / wall_s, particle_steps_per_s=n_bodies * int(job["steps"]) / wall_s,
               steps_per_s=int(job["steps"]) / wall_s, contacts_start=c0, contacts_end=c1,
               collider_runs=int(coll.numAction - a0), dt=float(O.dt),
               vmax=float(np.max(np.linalg.norm(vel, axis=1))) if len(vel) else 0.0,
               finite=ok, yade=str(yade.config.version), time_simulated=float(O.dt) * int(job["steps"]))
    print("DEMBENCH " + json.dumps(out))
    sys.stdout.flush()
    if not ok or not math.isfinite(wall_s):
        sys.exit(3)


# ====================================================================== driver
def _fail(msg, code=2):
    sys.stderr.write(f"dem.py: error: {msg}\n")
    sys.exit(code)


def _packing(dim, n, seed, cache):
    from granperc.generators.synthetic import cached_packing
    os.makedirs(cache, exist_ok=True)
    path = os.path.join(cache, f"dem{dim}d_{n}_seed{seed}.npz")
    cached_packing(path, n=n, dim=dim, seed=seed)
    return path


def run_job(state, threads, steps, warmup, vw, timeout=900):
    """Run one YADE process; return the worker's result dict (raises RuntimeError on failure)."""
    import shutil
    import subprocess
    yade = shutil.which("yade")
    if yade is None:
        raise RuntimeError("yade executable not found (run `bash install.sh`)")
    env = dict(os.environ)
    env["OMP_WAIT_POLICY"] = "PASSIVE"
    env["OMP_NUM_THREADS"] = str(threads)
    env["PYTHONPATH"] = REPO + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("YADE_BATCH", None)
    env[JOB_ENV] = json.dumps(dict(state=os.path.abspath(state), steps=steps, warmup=warmup, vw=vw))
    p = subprocess.run([yade, "-n", "-x", f"-j{threads}", os.path.abspath(__file__)], cwd=REPO, env=env,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout)
    for line in p.stdout.splitlines():
        if line.startswith("DEMBENCH "):
            if p.returncode != 0:
                raise RuntimeError(f"yade -j{threads} exited {p.returncode} (non-finite velocities?)")
            return json.loads(line[len("DEMBENCH "):])
    tail = " | ".join(p.stdout.strip().splitlines()[-3:])
    raise RuntimeError(f"yade -j{threads} on {state} exited {p.returncode} without a result: {tail}")


def _machine():
    return machine_line()


def _load():
    return load_average(2)


def projected(throughput, n_bodies, n_steps):
    """Wall seconds of ``n_steps`` steps of ``n_bodies`` bodies at ``throughput`` particle-steps/s.

    Assumes the cost per particle-step measured here (dense packing, constant
    per-grain contact number) holds at the larger size; YADE's per-step work is
    O(N + M), so this is linear extrapolation in N.
    """
    return n_bodies * n_steps / throughput


def write_doc(path, results, info):
    """Write the Markdown report of ``results`` (list of worker dicts) to ``path``."""
    from yadescripts.model import PUBLISHED
    dt = PUBLISHED.dt(50.0)
    best = {}
    for r in results:
        k = (r["dim"], r["threads"])
        if k not in best or r["particle_steps_per_s"] > best[k]["particle_steps_per_s"]:
            best[k] = r
    L = []
    L.append("# DEM throughput benchmark (YADE)\n")
    L.append("Generated by `/usr/bin/python3 benchmarks/dem.py` (see its docstring for the method); "
             "do not edit by hand, rerun it.\n")
    L.append(f"- date (UTC): {info['date']}")
    L.append(f"- machine: {info['machine']}")
    L.append(f"- load average (1, 5, 15 min) before: {info['load_before']}, after: {info['load_after']}")
    L.append(f"- versions: YADE {info['yade']}, Python {info['python']}, numpy {info['numpy']}, "
             f"granperc {info['granperc']}")
    L.append(f"- command: `{info['command']}`")
    L.append("")
    share2 = max([r.get("cpu_share", float("nan")) for r in results if r["threads"] > 1] or [float("nan")])
    load1 = float(info["load_before"][0]) if info.get("load_before") else float("nan")
    L.append("Repeats were interleaved (1, 2, 1, 2, ... threads) and the best repeat of each is reported. "
             "The CPU share column (CPU seconds of all threads / wall seconds) tells how many cores a run "
             f"actually got (2-thread runs here: at most {share2:.2f}).")
    if not (share2 >= 1.6) or load1 > 1.0:
        L.append("**The machine was busy with other jobs while this was measured** (1-minute load "
                 f"{load1:.2f} before): the numbers are lower bounds of what an idle machine gives, and a "
                 "2-thread run whose CPU share is well below 2 had its second thread starved, so its ratio "
                 "measures the load of the machine, not YADE's parallel scaling.")
    L.append("")
    L.append("## Set-up\n")
    L.append("Dense jammed packings from `granperc.generators.synthetic.jammed_packing` (polydisperse, d in [0.8, 1.2] d_p, "
             "between two particle walls, periodic along x (and z in 3D)), loaded into YADE with the "
             "project's contact model (`yadescripts.model`: own ViscElMat per grain, published k_n = 1.336e5, "
             "gamma_n = 87.82, mu = 0.5, k_t = 2/7 k_n, dt = t_coll/50 = "
             f"{dt:.4g}) and particle walls (`yadescripts.walls`). 2D: a monolayer with blockedDOFs 'zXY'. "
             f"Constant-volume shear: walls moving at +/-{info['vw']:g} sqrt(g d_p) along x, so the grains "
             "move and the contact forces change every step (a quasi-static dense flow, as in the scenes' "
             "dense stages). At this speed the collider's Verlet margin (half the smallest radius) is not "
             "used up during the timed steps (column 'collider runs'), so the numbers are the cost of the "
             "contact law, the contact geometry and the integration of a dense state; dilute or fast stages "
             "(early compression, raining, pouring) also re-run the collider but have far fewer contacts "
             "(the scenes' whole runs, compared at the end, give more body-steps per second). Warm-up steps are not timed. One fresh `yade -n -x -jT` "
             "process per row, `OMP_WAIT_POLICY=PASSIVE`. Bodies = grains + wall spheres "
             "(clump containers not counted); particle-steps/s = bodies x steps / wall seconds.\n")
    L.append("## Results\n")
    L.append("| dim | grains | wall spheres | contacts | threads | steps | wall s | particle-steps/s | "
             "2 threads / 1 thread | CPU s | CPU share | collider runs |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for (dim, th), r in sorted(best.items()):
        ratio = ""
        if th == 2 and (dim, 1) in best:
            ratio = f"{r['particle_steps_per_s'] / best[(dim, 1)]['particle_steps_per_s']:.2f}"
        L.append(f"| {dim}D | {r['grains']} | {r['wall_spheres']} | {r['contacts_end']} | {th} | {r['steps']} | "
                 f"{r['wall_s']:.2f} | {r['particle_steps_per_s']:.3g} | {ratio} | {r.get('cpu_s', float('nan')):.2f} | "
                 f"{r.get('cpu_share', float('nan')):.2f} | {r['collider_runs']} |")
    L.append("")
    if len(results) > len(best):
        L.append("All repeats (particle-steps/s): " + "; ".join(
            f"{r['dim']}D -j{r['threads']}: {r['particle_steps_per_s']:.3g}" for r in results) + "\n")
    L.append("Contact-steps per second (contacts x steps / wall s, best 1-thread runs): " + ", ".join(
        f"{d}D {r['contacts_end'] * r['steps'] / r['wall_s']:.3g}" for (d, t), r in sorted(best.items()) if t == 1)
        + " (the scenes below have fewer contacts per body and more body-steps per second).\n")
    L.append("Contacts: real interactions at the end of the timed run. CPU share = CPU seconds of the "
             "process (all threads) / wall seconds: below 1 at one thread means other jobs took the core "
             "part of the time. Particle-steps per CPU second (1 thread): " + ", ".join(
                 f"{d}D {r['bodies'] * r['steps'] / r['cpu_s']:.3g}" for (d, t), r in sorted(best.items())
                 if t == 1 and r.get("cpu_s")) + " (less sensitive to the other jobs than the wall-time "
             "numbers).\n")
    L.append("## Projected cost at paper scale\n")
    L.append("Linear extrapolation of the best 1-thread and 2-thread wall-time throughput (YADE's per-step "
             "work is O(N + M) and the contact number per grain of a dense packing does not depend on N). "
             "This is an upper estimate for a whole run: the dilute early stages of a compression or a silo "
             "fill cost less per step (compare the scenes' body-steps per second below). "
             "The "
             "scenes also run a Python stage runner every `checkEvery` steps (guard, kinetic energy, "
             "controllers: one Python pass over the grains, O(N) like a step but once per checkEvery = "
             "100-1000 steps), which is not included here.\n")
    steps_2d = 940.0 / dt
    rows = [
        ("2D isotropic compression, 10^4 grains, 940 time units at t_coll/50", 2, 1.0e4, steps_2d),
        ("2D, 10^4 grains, 10^4 time units (ramp + relaxation to KE 1e-11)", 2, 1.0e4, 1.0e4 / dt),
        ("3D, 10^5 grains, 10^3 time units at t_coll/50", 3, 1.0e5, 1.0e3 / dt),
    ]
    L.append("| run | steps | 1 thread | 2 threads |")
    L.append("|---|---|---|---|")
    for text, dim, nb, ns in rows:
        cells = []
        for th in (1, 2):
            r = best.get((dim, th))
            if r is None:
                cells.append("not measured")
                continue
            s = projected(r["particle_steps_per_s"], nb, ns)
            cells.append(f"{s / 3600:.3g} h ({s / 86400:.2g} days)")
        L.append(f"| {text} | {ns:.3g} | {cells[0]} | {cells[1]} |")
    L.append("")
    L.append(f"dt = t_coll/50 = {dt:.4g} sqrt(d_p/g) with the published k_n and gamma_n, so one time unit is "
             f"{1 / dt:.4g} steps.\n")
    L.extend(_scene_section(os.path.join(REPO, "docs", "figures", "scene-costs.json")))
    L.extend(extra_sections(path))
    with open(path, "w") as f:
        f.write("\n".join(L))
    return best


def extra_sections(doc):
    """The generated sections of issue 15 (profile, scenes before/after and LAMMPS) from their JSON files, then
    the sections of the document ``doc`` that a study writes (:func:`study_sections`), as they stand there."""
    import dem_profile
    L = []
    for lines in (summary_section(), dem_profile.profile_section(PROFILE_JSON), scenes_section(SCENES_JSON),
                  *(lines for _, lines in study_sections(doc))):
        if lines:
            L.append("")
            L.extend(lines)
    return L


#: The sections of docs/dem-benchmark.md that a study writes (``studies/dem_cuts.py --report``), at its end.
STUDY_SECTIONS = ("## Cuts: do the states agree? (issue 15)",)


def study_sections(doc):
    """The sections :data:`STUDY_SECTIONS` of the document ``doc`` as they stand there, [(title, lines up to
    the next ``## `` heading)], so that rewriting the document keeps them; a section (or the document)
    missing is left out (``studies/dem_cuts.py --report`` writes it again)."""
    try:
        with open(doc) as f:
            text = f.read()
    except OSError:
        return []
    out = []
    for title in STUDY_SECTIONS:
        k = text.find("\n" + title + "\n")
        if k >= 0:
            nxt = text.find("\n## ", k + len(title) + 1)
            out.append((title, text[k + 1:nxt + 1 if nxt >= 0 else len(text)].split("\n")))
    return out


def _scene_section(costs_path):
    """Markdown lines comparing with the scenes' default runs (docs/figures/scene-costs.json), if present."""
    if not os.path.exists(costs_path):
        return []
    try:
        with open(costs_path) as f:
            scenes = json.load(f)["scenes"]
    except (OSError, ValueError, KeyError):
        return []
    rows = [(n, e) for n, e in sorted(scenes.items()) if e.get("returncode") == 0 and e.get("steps")]
    if not rows:
        return []
    L = ["## Comparison: the scenes' small default runs\n",
         "From `docs/figures/scene-costs.json` (written by `scripts/scene_figures.py`, one thread, same shared "
         "machine). Bodies and contacts are those of the final state; the runs start dilute and end dense, so "
         "the mean contact number per body over a run is lower than in the jammed benchmark states (which "
         "also have more contacts per grain than frictional packings: frictionless jamming, Z about 2 dim), "
         "and YADE start-up and the Python stage runner are included. Body-steps per CPU second:\n",
         "| scene | grains | wall spheres | contacts (end) | steps | wall s | CPU s | body-steps per CPU s |",
         "|---|---|---|---|---|---|---|---|"]
    for n, e in rows:
        nb = e["grains"] + e.get("wall_particles", 0)
        L.append(f"| {n} | {e['grains']} | {e.get('wall_particles', 0)} | {e.get('contacts', '')} | {e['steps']} | "
                 f"{e['wall_s']:.1f} | {e['cpu_s']:.1f} | {nb * e['steps'] / max(e['cpu_s'], 1e-9):.3g} |")
    L.append("")
    return L


def main(argv=None):
    """Driver: make the packings, run the YADE jobs, print and write the results."""
    import argparse
    import datetime
    import platform
    ap = argparse.ArgumentParser(description="YADE throughput benchmark (particle-steps/s), 2D and 3D, 1 and 2 threads.")
    ap.add_argument("--n2d", type=int, default=2000, help="grains of the 2D state (default 2000)")
    ap.add_argument("--n3d", type=int, default=8000, help="grains of the 3D state (default 8000)")
    ap.add_argument("--steps2d", type=int, default=5000, help="timed steps in 2D (default 5000)")
    ap.add_argument("--steps3d", type=int, default=2000, help="timed steps in 3D (default 2000)")
    ap.add_argument("--warmup", type=int, default=300, help="untimed warm-up steps (default 300)")
    ap.add_argument("--threads", default="1,2", help="comma-separated thread counts (default 1,2)")
    ap.add_argument("--repeat", type=int, default=1, help="repeats of each run, interleaved (default 1)")
    ap.add_argument("--vw", type=float, default=0.05, help="wall speed of the shear (default 0.05)")
    ap.add_argument("--dims", default="2,3", help="dimensions to run (default 2,3)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cache", default=os.path.join(REPO, "benchmarks", "cache"))
    ap.add_argument("-o", "--out", default=os.path.join(REPO, "docs", "dem-benchmark.md"),
                    help="Markdown report (default docs/dem-benchmark.md)")
    ap.add_argument("--json", default=None, help="also write the raw results to this JSON file")
    ap.add_argument("--quick", action="store_true", help="smoke run: 300/500 grains, 200 steps, no report")
    ap.add_argument("--from-json", default=None, metavar="JSON",
                    help="only rewrite the report from a --json file of an earlier run (no YADE runs)")
    ap.add_argument("--scenes", action="store_true",
                    help="also run the scenes before/after and LAMMPS (issue 15; see the module docstring)")
    ap.add_argument("--baseline", default=None, metavar="COMMIT",
                    help="the 'before' code of --scenes (a commit; default: none, 'after' only)")
    ap.add_argument("--also", action="append", default=[], metavar="LABEL=COMMIT",
                    help="another code version of --scenes, run between before and after (repeatable)")
    ap.add_argument("--also-cases", default=None, help="cases the --also versions run (default: all)")
    ap.add_argument("--after-code", default=None, metavar="DIR",
                    help="the 'after' code of --scenes: a directory with scenarios/, yadescripts/, granperc/ (default: "
                         "this checkout)")
    ap.add_argument("--scene-cases", default=",".join(SCENE_CASES), help="cases of --scenes (dem_profile.CASES)")
    ap.add_argument("--scene-repeat", type=int, default=1, help="repeats of --scenes, interleaved (default 1)")
    ap.add_argument("--shear-row", choices=("steps", "full"), default="steps",
                    help="shear2d table row: its first 200000 steps (default) or the whole run (~5-10 CPU min each)")
    ap.add_argument("--no-dense", action="store_true",
                    help="skip the dense-packing runs (the report takes them from benchmarks/results/dem_dense.json)")
    ap.add_argument("--no-lammps", action="store_true", help="--scenes without the LAMMPS run")
    a = ap.parse_args(argv)
    if a.from_json:
        try:
            with open(a.from_json) as f:
                raw = json.load(f)
            write_doc(a.out, raw["results"], raw["info"])
        except (OSError, ValueError, KeyError) as exc:
            _fail(f"cannot rewrite the report from {a.from_json}: {exc}")
        sys.stderr.write(f"dem.py: wrote {a.out}\n")
        return 0
    try:
        threads = [int(x) for x in a.threads.split(",") if x.strip()]
        dims = [int(x) for x in a.dims.split(",") if x.strip()]
    except ValueError:
        _fail(f"--threads/--dims must be comma-separated integers, got {a.threads!r}, {a.dims!r}")
    if not threads or any(t < 1 for t in threads) or not set(dims) <= {2, 3} or not dims:
        _fail("--threads must be >= 1 and --dims a subset of 2,3")
    for name in ("n2d", "n3d", "steps2d", "steps3d", "repeat"):
        if getattr(a, name) < 1:
            _fail(f"--{name} must be >= 1")
    if a.quick:
        a.n2d, a.n3d, a.steps2d, a.steps3d, a.warmup = 300, 500, 200, 200, 50
    command = "/usr/bin/python3 benchmarks/dem.py " + " ".join(sys.argv[1:] if argv is None else argv)
    if a.scenes:
        from granperc.provenance import git_commit
        cases = [c for c in a.scene_cases.split(",") if c]
        sinfo = dict(date=datetime.datetime.utcnow().strftime("%Y-%m-%d %H:%M"), machine=_machine(), load_before=_load(),
                     command=command, baseline=a.baseline, commit=git_commit(), lammps_input="benchmarks/lammps/iso2d.in",
                     also=a.also, after_code=a.after_code)
        try:
            also = [tuple(x.split("=", 1)) for x in a.also]
            sres = run_scenes(cases, a.baseline, a.scene_repeat, shear_row=a.shear_row, lammps=not a.no_lammps,
                              also=also, after=a.after_code,
                              also_cases=a.also_cases.split(",") if a.also_cases else None)
        except (RuntimeError, OSError, KeyError) as exc:
            _fail(str(exc), 3)
        sinfo["load_after"] = _load()
        os.makedirs(RESULTS, exist_ok=True)
        with open(SCENES_JSON, "w") as f:
            json.dump(dict(info=sinfo, results=sres), f, indent=1)
        sys.stderr.write(f"dem.py: wrote {SCENES_JSON}\n")
    if a.no_dense:
        try:
            with open(DENSE_JSON) as f:
                raw = json.load(f)
            write_doc(a.out, raw["results"], raw["info"])
        except (OSError, ValueError, KeyError):
            from granperc.outputs import write_block
            import dem_profile
            for title, lines in ((SUMMARY_TITLE, summary_section()), (dem_profile.SECTION, dem_profile.profile_section(PROFILE_JSON)),
                                 (SCENES_TITLE, scenes_section(SCENES_JSON)),
                                 *study_sections(a.out)):
                if lines:
                    write_block(a.out, "\n".join(lines), title)
        sys.stderr.write(f"dem.py: wrote {a.out}\n")
        return 0
    info = dict(date=datetime.datetime.utcnow().strftime("%Y-%m-%d %H:%M"), machine=_machine(),
                load_before=_load(), python=platform.python_version(), vw=a.vw, command=command)
    import numpy
    import granperc
    info.update(numpy=numpy.__version__, granperc=granperc.__version__)
    states = {}
    for dim in dims:
        n = a.n2d if dim == 2 else a.n3d
        sys.stderr.write(f"dem.py: {dim}D packing of {n} grains (cached in {a.cache})\n")
        states[dim] = _packing(dim, n, a.seed, a.cache)
    results = []
    for dim in dims:
        steps = a.steps2d if dim == 2 else a.steps3d
        for rep in range(a.repeat):
            for th in threads:
                try:
                    r = run_job(states[dim], th, steps, a.warmup, a.vw)
                except (RuntimeError, OSError) as exc:
                    _fail(str(exc), 3)
                results.append(r)
                sys.stderr.write(f"dem.py: {dim}D {r['bodies']} bodies, -j{th}: {steps} steps in {r['wall_s']:.2f} s "
                                 f"= {r['particle_steps_per_s']:.3g} particle-steps/s ({r['contacts_end']} contacts)\n")
    info["load_after"] = _load()
    info["yade"] = results[0]["yade"] if results else "?"
    if a.json:
        with open(a.json, "w") as f:
            json.dump(dict(info=info, results=results), f, indent=1)
    if not a.quick:
        os.makedirs(RESULTS, exist_ok=True)
        with open(DENSE_JSON, "w") as f:
            json.dump(dict(info=info, results=results), f, indent=1)
        write_doc(a.out, results, info)
        sys.stderr.write(f"dem.py: wrote {a.out}\n")
    return 0


if os.environ.get(JOB_ENV):
    _worker(json.loads(os.environ[JOB_ENV]))
elif __name__ == "__main__":
    sys.path.insert(0, REPO)
    sys.exit(main())
