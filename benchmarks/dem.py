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
