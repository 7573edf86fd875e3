#!/usr/bin/python3
"""Run every YADE scene at a small size and draw its final packing (docs/figures/scene-NAME.png).

Usage (from the repository root; about 5 minutes of CPU for all eight at their small defaults)::

    /usr/bin/python3 scripts/scene_figures.py                  # all eight scenes, small defaults
    /usr/bin/python3 scripts/scene_figures.py --tiny           # the test suite's tiny sizes (faster)
    /usr/bin/python3 scripts/scene_figures.py iso2d silo3d     # some scenes only
    /usr/bin/python3 scripts/scene_figures.py --set iso2d:L=30 # override a scene parameter

For each scene ``scenarios/NAME.py`` is run as ``yade -n -x -j1`` with its
parameters passed the way ``yade-batch`` passes them (a one-line table named
by ``YADE_BATCH=table:2``; an empty table line keeps the scene's defaults
except ``outdir``), ``OMP_NUM_THREADS=1``. Its final state (the ``.npz`` of
its output directory with the latest simulated time, ``-partial`` states
excluded) is loaded with :func:`granperc.load_state` and drawn with
:func:`granperc.plot.plot_state`: lines between contacting centres, width and
colour by normal force, wall particles grey. 3D scenes get two panels: the
projection of the whole packing and a slab of thickness ``--slab`` (3 d_p)
about the middle of the third axis. The point-force scene gets a second
panel of the force change Delta F_n > 0.

Each run's wall time, CPU time (of the YADE child process), step count (from
the scene's ``done:`` line), grain and contact counts go to
``docs/figures/scene-costs.json`` (merged with the entries already there, so
a partial rerun keeps the others). A scene that fails is recorded with its
exit code and the last lines of its output, and the script goes on; it exits
1 at the end if any scene failed.

Cost: the YADE runs (see scene-costs.json) plus O(N + M) per figure.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

#: The eight scenes of SPEC section 2, in the order of docs/scenes-*.md.
SCENES = ("iso2d", "uniaxial2d", "shear2d", "pointforce2d", "shear3d", "silo2d", "silo3d", "column3d")

#: Tiny sizes (those of tests/test_scenes_2d.py, test_scenes_3d.py, test_silos.py) for --tiny.
TINY = {
    "iso2d": dict(kn=2e4, dtDiv=25.0, L=8.0, tRamp=20.0, keStop=1e-5, tMax=300.0, seed=3),
    "uniaxial2d": dict(kn=2e4, dtDiv=25.0, L=10, tRamp=20.0, keStop=1e-5, tMax=300.0, seed=2),
    "shear2d": dict(kn=2e4, dtDiv=25.0, L=10, aspect=0.6, tRamp=10.0, Vw=0.1, strainSteady=0.2,
                    strainEnd=0.5, seed=1),
    "pointforce2d": dict(kn=2e4, dtDiv=25.0, W2=8.0, H=5.0, keStop=1e-6, tSettleMin=3.0, tMax=300.0, seed=4),
    "shear3d": dict(Lx=4.0, Ly=4.0, Lz=4.0, Vw=0.5, strainSteady=0.5, strainEvery=0.5, strainEnd=1.0, seed=4),
    "silo2d": dict(width=6.0, height=8.0, pourHeight=0.5, pourFraction=0.15, keStop=1e-7, seed=2),
    "silo3d": dict(width=4.0, length=4.0, height=5.0, pourHeight=0.6, pourFraction=0.15, keStop=1e-7, seed=3),
    "column3d": dict(width=4.0, length=4.0, height=6.0, pourHeight=0.6, pourFraction=0.15, keSettle=1e-4,
                     Vw=0.5, strainSteady=0.25, strainEvery=0.25, strainEnd=0.5, seed=5),
}


def _die(msg, code=2):
    """Print ``scene_figures.py: error: msg`` on stderr and exit with ``code`` (bad input)."""
    sys.stderr.write(f"scene_figures.py: error: {msg}\n")
    raise SystemExit(code)


def write_table(path, params):
    """Write a one-line yade-batch parameter table of ``params``; return ``'path:2'``."""
    names = list(params)
    with open(path, "w") as f:
        f.write(" ".join(names) + "\n")
        f.write(" ".join(repr(params[n]).replace(" ", "") for n in names) + "\n")
    return f"{path}:2"


def run_scene(name, params, outdir, timeout):
    """Run ``scenarios/NAME.py`` with ``params`` into ``outdir``; return a result dict.

    Keys: returncode, wall_s, cpu_s (user + system time of the YADE child),
    output (stdout and stderr, text).
    """
    yade = shutil.which("yade")
    if yade is None:
        _die("yade executable not found (run `bash install.sh`)")
    os.makedirs(outdir, exist_ok=True)
    p = dict(params)
    p["outdir"] = os.path.abspath(outdir)
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    env["PYTHONPATH"] = REPO + os.pathsep + env.get("PYTHONPATH", "")
    env["YADE_BATCH"] = write_table(os.path.join(outdir, "params.table"), p)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([yade, "-n", "-x", "-j1", os.path.join(REPO, "scenarios", name + ".py")],
                              cwd=outdir, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, timeout=timeout)
        rc, out = proc.returncode, proc.stdout
    except subprocess.TimeoutExpired as exc:
        rc = "timeout"
        out = (exc.stdout or b"").decode(errors="replace") if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        out += f"\nscene_figures.py: {name} ran past --timeout {timeout} s and was stopped"
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return dict(returncode=rc, wall_s=wall, cpu_s=cpu, output=out)


def final_state_path(outdir):
    """Path of the non-partial ``.npz`` state in ``outdir`` with the latest simulated time (None if none)."""
    from granperc.state import load_state
    best, key = None, None
    for f in os.listdir(outdir):
        if not f.endswith(".npz") or "partial" in f:
            continue
        path = os.path.join(outdir, f)
        try:
            t = float(load_state(path, validate=False).meta.get("time", 0.0))
        except Exception:  # noqa: BLE001 - an unreadable file is not a candidate
            continue
        k = (t, os.stat(path).st_mtime_ns)
        if key is None or k > key:
            best, key = path, k
    return best


def subset(state, sel):
    """Sub-state of the particles selected by the (N,) bool mask ``sel``; contacts among them. O(N + M)."""
    import numpy as np
    from granperc.state import State
    keep_ids = state.ids[sel]
    cm = np.isin(state.contacts[:, 0], keep_ids) & np.isin(state.contacts[:, 1], keep_ids)
    return State.from_arrays(
        state.pos[sel], state.radius[sel], state.contacts[cm], state.fn[cm], dim=state.dim,
        box_lo=state.box_lo, box_hi=state.box_hi, periodic=state.periodic, perc_axes=state.perc_axes,
        ids=keep_ids, mass=state.mass[sel], wall=state.wall[sel], walls=state.walls, ft=state.ft[cm],
        cpoint=state.cpoint[cm], gravity=state.gravity, boundary_width=state.boundary_width,
        dfn=None if state.dfn is None else state.dfn[cm], meta=state.meta, validate=False)


def facing_walls(state, axis):
    """(N,) bool: particles of the walls whose normal is ``axis`` (parallel to a projection plane)."""
    import numpy as np
    idx = [k for k, w in enumerate(state.walls) if int(w.axis) == int(axis)]
    return np.isin(state.wall, idx)


def slab(state, axis, thickness):
    """Sub-state of the particles whose centre lies within ``thickness/2`` of the middle along ``axis``."""
    import numpy as np
    mid = 0.5 * (state.box_lo[axis] + state.box_hi[axis])
    return subset(state, np.abs(state.pos[:, axis] - mid) <= 0.5 * thickness)


def view_limits(state, proj, margin=1.5):
    """((x0, x1), (y0, y1)) of the view: the box, cropped to the grains' extent plus ``margin``.

    Silo and point-force walls reach far above the grains; the view keeps the
    walls next to the grains and drops the empty rest.
    """
    import numpy as np
    g = state.wall < 0
    if not np.any(g):
        g = np.ones(state.n_particles, dtype=bool)
    out = []
    for a in proj:
        glo = float(np.min(state.pos[g, a] - state.radius[g]))
        ghi = float(np.max(state.pos[g, a] + state.radius[g]))
        pad = float(np.max(state.radius))
        lo = min(float(state.box_lo[a]), float(np.min(state.pos[:, a]))) - pad
        hi = max(float(state.box_hi[a]), float(np.max(state.pos[:, a]))) + pad
        out.append((max(lo, glo - margin), min(hi, ghi + margin)))
    return tuple(out)


def draw(state, name, path, slab_width=3.0):
    """Draw ``state`` into ``path`` (PNG): one panel in 2D (+ Delta F_n when present), two in 3D."""
    import numpy as np
    from granperc.plot import _plt, plot_state
    import numpy as np
    plt = _plt()
    panels = [("fn", state, "")]
    if state.dfn is not None:
        panels.append(("dfn", state, r"force change $\Delta F_n > 0$"))
    proj = None
    if state.dim == 3:
        p = state.perc_axes[0] if state.perc_axes else 1
        proj = (0, 1) if p in (0, 1) else (0, p)
        third = 3 - proj[0] - proj[1]
        # walls with normal `third` lie in front of / behind the view plane and would hide everything
        front = facing_walls(state, third)
        if front.any():
            panels[0] = ("fn", subset(state, ~front), f"projection, walls {'xyz'[third]}-/+ hidden")
        panels.append(("fn", slab(subset(state, ~front), third, slab_width),
                       f"slab |{'xyz'[third]} - mid| < {slab_width / 2:g}"))
    i0, i1 = (0, 1) if proj is None else proj
    lim = view_limits(state, (i0, i1))
    dw, dh = lim[0][1] - lim[0][0], lim[1][1] - lim[1][0]
    if dh > dw:
        ph, pw = 5.0, max(5.0 * dw / dh, 1.6) + 1.4
    else:
        pw, ph = 6.0, max(4.6 * dh / dw, 1.2) + 0.9
    fig, axes = plt.subplots(1, len(panels), figsize=(pw * len(panels), ph), constrained_layout=True,
                             squeeze=False)
    for ax, (weight, st, extra) in zip(axes[0], panels):
        plot_state(st, ax=ax, proj=proj, weight=weight)
        ax.set_xlim(*lim[0])
        ax.set_ylim(*lim[1])
        if state.dim == 3 and not extra:
            extra = "projection"
        nc = int(np.count_nonzero(st.dfn > 0)) if weight == "dfn" else st.n_contacts
        ax.set_title(f"{name}: {st.n_grains} grains, {nc} contacts" + (f"\n{extra}" if extra else ""),
                     fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _parse_set(items):
    out = {}
    for it in items:
        m = re.fullmatch(r"(\w+):(\w+)=(.+)", it)
        if not m or m.group(1) not in SCENES:
            _die(f"--set wants SCENE:NAME=VALUE with SCENE in "
                             f"{', '.join(SCENES)}, got {it!r}")
        import ast
        try:
            val = ast.literal_eval(m.group(3))
        except (ValueError, SyntaxError):
            val = m.group(3)
        out.setdefault(m.group(1), {})[m.group(2)] = val
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description="Run the YADE scenes at small sizes and draw their final packings.")
    ap.add_argument("scenes", nargs="*", help=f"scenes to run (default all: {' '.join(SCENES)})")
    ap.add_argument("--tiny", action="store_true", help="use the test suite's tiny sizes instead of the defaults")
    ap.add_argument("--set", action="append", default=[], metavar="SCENE:NAME=VALUE",
                    help="override a scene parameter (repeatable)")
    ap.add_argument("--work", default=os.path.join(REPO, "out", "scene-figures"),
                    help="directory for the runs' outputs (default out/scene-figures)")
    ap.add_argument("--figures", default=os.path.join(REPO, "docs", "figures"),
                    help="where scene-NAME.png and scene-costs.json go (default docs/figures)")
    ap.add_argument("--slab", type=float, default=3.0, help="slab thickness of the 3D second panel [d_p]")
    ap.add_argument("--timeout", type=int, default=900, help="per-scene time limit in seconds (default 900)")
    ap.add_argument("--redraw", action="store_true",
                    help="no YADE runs: redraw the figures from the states recorded in scene-costs.json")
    a = ap.parse_args(argv)
    names = a.scenes or list(SCENES)
    bad = [n for n in names if n not in SCENES]
    if bad:
        _die(f"unknown scene(s) {', '.join(bad)} (known: {', '.join(SCENES)})")
    overrides = _parse_set(a.set)
    os.makedirs(a.figures, exist_ok=True)
    costs_path = os.path.join(a.figures, "scene-costs.json")
    costs = {}
    if os.path.exists(costs_path):
        with open(costs_path) as f:
            costs = json.load(f)
    costs.setdefault("scenes", {})
    if a.redraw:
        from granperc.state import load_state
        for name in names:
            e = costs["scenes"].get(name, {})
            if not e.get("state") or not os.path.exists(os.path.join(REPO, e["state"])):
                sys.stderr.write(f"scene_figures.py: {name}: no recorded state to redraw (run it first)\n")
                continue
            draw(load_state(os.path.join(REPO, e["state"])), name, os.path.join(a.figures, f"scene-{name}.png"),
                 a.slab)
        return 0
    import yadescripts  # noqa: F401  (the repository is importable: fail here, not in YADE)
    from granperc.state import load_state
    failed = []
    for name in names:
        params = dict(TINY[name]) if a.tiny else {}
        params.update(overrides.get(name, {}))
        outdir = os.path.join(a.work, name)
        if os.path.isdir(outdir):
            shutil.rmtree(outdir)
        sys.stderr.write(f"scene_figures.py: {name} {params or '(defaults)'} ...\n")
        r = run_scene(name, params, outdir, a.timeout)
        entry = dict(params=params, size="tiny" if a.tiny else "default", returncode=r["returncode"],
                     wall_s=round(r["wall_s"], 2), cpu_s=round(r["cpu_s"], 2),
                     date=datetime.datetime.utcnow().strftime("%Y-%m-%d %H:%M UTC"),
                     load_average=[round(x, 2) for x in os.getloadavg()])
        m = re.search(r"\] done: .*?steps = (\d+)", r["output"])
        if m:
            entry["steps"] = int(m.group(1))
        state_path = final_state_path(outdir) if r["returncode"] == 0 else None
        if r["returncode"] != 0 or state_path is None:
            lines = [ln for ln in r["output"].strip().splitlines() if ln.strip()]
            msg = next((ln for ln in reversed(lines) if "error" in ln.lower() or "FAILED" in ln), None)
            entry["failure"] = msg or ("no state written" if r["returncode"] == 0 else " | ".join(lines[-3:]))
            entry["output_tail"] = lines[-8:]
            failed.append(name)
            sys.stderr.write(f"scene_figures.py: {name} FAILED (exit {r['returncode']}): {entry['failure']}\n")
        else:
            st = load_state(state_path)
            fig = os.path.join(a.figures, f"scene-{name}.png")
            draw(st, name, fig, a.slab)
            entry.update(state=os.path.relpath(state_path, REPO), figure=os.path.relpath(fig, REPO),
                         grains=int(st.n_grains), wall_particles=int(st.n_particles - st.n_grains),
                         contacts=int(st.n_contacts), time=float(st.meta.get("time", float("nan"))))
            if "steps" in entry and r["wall_s"] > 0:
                entry["particle_steps_per_wall_s"] = float(f"{st.n_particles * entry['steps'] / r['wall_s']:.3g}")
            sys.stderr.write(f"scene_figures.py: {name}: {r['wall_s']:.1f} s wall, {r['cpu_s']:.1f} s CPU, "
                             f"{entry.get('steps', '?')} steps, {st.n_grains} grains -> {fig}\n")
        costs["scenes"][name] = entry
        costs["note"] = ("wall_s: wall time of `yade -n -x -j1 scenarios/NAME.py` (start-up included) on a 2-core "
                         "machine shared with other jobs; cpu_s: user+system CPU time of that process. "
                         "Written by scripts/scene_figures.py.")
        with open(costs_path, "w") as f:
            json.dump(costs, f, indent=1, sort_keys=True)
    if failed:
        sys.stderr.write(f"scene_figures.py: failed: {', '.join(failed)} (see {costs_path})\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
