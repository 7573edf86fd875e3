# -*- coding: utf-8 -*-
"""Speed against accuracy of the DEM shortcuts: a resumable sweep.

For iso2d and shear2d each shortcut is varied on its own, all else at the reference
(:data:`speed_accuracy_config.REFERENCE`), over several seeds; each point's CPU time and its error
against the reference are measured (method, metrics and results: docs/speed-accuracy.md; statistics:
:mod:`speed_accuracy_report`).

Commands (all resumable; finished work is never redone)::

    /usr/bin/python3 studies/speed_accuracy.py status            # what is done, what is left, est. CPU
    /usr/bin/python3 studies/speed_accuracy.py run [--seeds 5] [--scene iso2d] [--points ref,dt10]
                                                     [--max-cpu-h 2] [-j 2]
    /usr/bin/python3 studies/speed_accuracy.py collect           # analyse finished states -> records
    /usr/bin/python3 studies/speed_accuracy.py report            # charts + docs/speed-accuracy.md
    /usr/bin/python3 studies/speed_accuracy.py speedup           # one-run CPU ratio

``run`` collects what is finished, writes a one-row ``yade-batch`` table per missing (point, seed) job
(seed rounds 1..n, the costliest first within a round) and runs them as ONE campaign
(:class:`granperc.campaign.engine.Campaign` on ``-j`` local workers; ledger
``studies/cache/speed_accuracy/campaign/campaign.sqlite``), then collects again from the ledger.
Interrupted, the next ``run`` continues. ``report`` (``make speed-accuracy``) needs the committed
records only (no YADE, no states).

Storage: the states in ``studies/cache/speed_accuracy/`` (ignored by git); each analysed configuration
is ONE line of ``studies/results/speed_accuracy/runs.jsonl`` (committed), what makes the sweep
resumable across machines and what the report is made from. A failed run (the stability guard,
non-convergence) is recorded with its message and not retried. Cost: one YADE run per (point, seed);
the analysis of a state is O(M) contacts (exact r_span, all seeds for S and Fbar).
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time

import numpy as np

from granperc.campaign.summaries import run_failure, state_summary
from granperc.outputs import append_lines, atomic_write_text, json_ready, write_json
from granperc.state import load_state
from speed_accuracy_config import CACHE, CARRIED, HERE, POINTS, R_GRID, RESULTS, RUNS, SNAPSHOTS, SPEEDUP, point_params
import speed_accuracy_config as _config

REPO = os.path.dirname(HERE)

#: Points run after every other missing job (the most expensive, beyond the ~15 CPU-hour plan if the
#: estimates hold: a session that runs out of time has done the rest first).
LAST = {"shear2d": ("refL20", "fastL30"), "iso2d": ("refL50",)}
#: Seeds per point (the issue: at least 5, 10 or more where affordable, within about 15 CPU-hours
#: for the whole sweep; "many" is the ensemble-size data set). Every point has 5; the references and
#: the fast protocols, which every comparison and the recommendation rest on, get 10 (noise floors
#: shrink as 1/sqrt(seeds)). Ten seeds of every iso2d point would add ~2 CPU-hours beyond the budget.
DEFAULT_SEEDS = 5
SEEDS_OF = {"ref": 10, "fast": 10, "many": 40, "fast01": 40}
SEEDS_OF_SCENE = {"shear2d": {"fast01": 5},
                  # iso2d 'many' runs the fast protocol for seeds 1-40 (merged in the report); the reference at
                  # L = 20 and the two fast protocols measured against it get 10 as well
                  "iso2d": {"fast": 5, "refL20": 10, "fast300L20": 10, "fastL20": 10,
                            # issue 11, part 2: the table row's protocol at L = 30 against the reference
                            "refL30": 6, "fast300L30": 10, "fast300kn05L30": 10, "fast300kn05L20": 10,
                            # issue 30, C (part 2 step 1b): the table row at L = 50 against the reference there
                            "refL50": 6, "fast300kn05L50": 10}}


def n_seeds(scene, point):
    """Seeds a point is run for (see :data:`DEFAULT_SEEDS`)."""
    per = SEEDS_OF_SCENE.get(scene, {})
    return per.get(point, SEEDS_OF.get(point, per.get("_default", DEFAULT_SEEDS)))


def job_name(scene, point, seed):
    """yade-batch description (also the log name) of one job."""
    return f"{scene}-{point}-s{seed}"


def campaign_dir():
    """The sweep's campaign directory on the campaign engine (ledger, states/, logs/, tables/): CACHE/campaign."""
    return os.path.join(CACHE, "campaign")


def job_row(scene, point, seed) -> dict:
    """The table row of one job: the point's parameters and the seed (the campaign sets outdir)."""
    return dict(point_params(scene, point), seed=seed)


def _row_text(params) -> dict:
    """{column: value text} of a row as the table holds it (and the ledger's ``params`` records it)."""
    return {k: repr(v).replace(" ", "") for k, v in params.items()}


def _ledger_rows():
    """The job rows of the sweep's campaign ledger ([] before the first campaign)."""
    if not os.path.exists(os.path.join(campaign_dir(), "campaign.sqlite")):
        return []
    from granperc.campaign.ledger import Ledger
    led = Ledger(campaign_dir())
    try:
        return list(led.jobs().values())
    finally:
        led.close()


def ledger_job(scene, point, seed):
    """The campaign ledger's row of the job with the point's CURRENT parameters, or None."""
    want = _row_text(job_row(scene, point, seed))
    rows = [r for r in _ledger_rows() if r["description"] == job_name(scene, point, seed)
            and {k: v for k, v in r["params"].items() if k != "description"} == want]
    return max(rows, key=lambda r: r["ended"] or 0.0) if rows else None


def outdir(scene, point, seed):
    """The job's state directory in the campaign (DIR/states/JOB; the ledger must have the job)."""
    return os.path.join(campaign_dir(), "states", ledger_job(scene, point, seed)["job"])


def est_cost(scene, point):
    """Rough CPU seconds of one run (for ordering and `status`): steps x grains x 0.33 us."""
    p = point_params(scene, point)
    from yadescripts.model import t_coll
    dt = t_coll(p["kn"], p["gammaN"]) / p["dtDiv"]
    if scene == "iso2d":
        t_run = p["tRamp"] + (200.0 if p["keStop"] < 1e-10 else 100.0) + p.get("keContinue", 0.0)
        n = 0.82 * p["L"] ** 2 / (math.pi * 1.0133 / 4)
    else:
        gdot = 2 * p["Vw"] / (p["L"] * p["aspect"])
        t_run = p["strainEnd"] / gdot
        n = 0.8 * p["L"] ** 2 * p["aspect"] / (math.pi * 1.0133 / 4)
    return t_run / dt * n * 0.33e-6


# ----------------------------------------------------------------------------- records
def load_records(path=None):
    """:func:`speed_accuracy_config.load_records` of ``path``, default :data:`RUNS` of this module."""
    return _config.load_records(path or RUNS)


def append_records(recs, path=None):
    """Append ``recs`` as JSON lines to ``path`` (default :data:`RUNS`; a torn last line, from a kill during
    a write, is ended first); a non-finite float (e.g. Z of a state whose grains all rattle) is stored as
    null."""
    path = path or RUNS
    os.makedirs(os.path.dirname(path), exist_ok=True)
    append_lines(path, [json.dumps(json_ready(r), sort_keys=True, allow_nan=False) for r in recs])


def _clean(a, digits=6):
    """List of floats rounded to ``digits`` significant digits, NaN/inf as None (valid JSON)."""
    return [float(f"{v:.{digits}g}") if np.isfinite(v) else None for v in np.asarray(a, dtype=float).ravel()]


def analyse_state(path):
    """Metrics of one state file: dict (no scene/point/seed keys)."""
    from granperc.analysis.ensemble import analyze_one
    from granperc.analysis.packing import PackingStats
    st = load_state(path)
    meta = st.meta
    pk = PackingStats().compute(st)
    cs = contact_stress(st)
    res = analyze_one(st, r=R_GRID, seed_fraction="all", seed=0, threads=1,
                      spanning_sample="all" if st.n_contacts < 5000 else 64)
    rs = [v for v in res["r_span"].values() if v is not None and np.isfinite(v)]
    ws = meta.get("wall_stress")
    return dict(
        status="ok", state=os.path.relpath(path, CACHE), n_grains=int(st.n_grains), n_contacts=int(st.n_contacts),
        cpu_s=float(meta.get("cpu_s", float("nan"))), steps=int(meta["step"]), time=float(meta["time"]),
        phi=float(pk.fraction), z=float(pk.z), rattler_fraction=float(pk.rattler_fraction),
        wall_stress=float(np.mean(ws)) if ws is not None else None, **cs,
        **{k: meta.get(k) for k in ("mu_eff", "strain", "inertial", "inertial_max", "ke_per_grain", "ke_bearing",
                                    "ke_rattler_fraction")},
        r_span=float(max(rs)) if rs else None,
        percolates="".join("1" if b else "0" for b in res["percolates"]),
        **{k: _clean(res.get(k, np.full(len(R_GRID), np.nan))) for k in ("S_num", "S_den", "Fbar")},
        analysis_status=res["status"], analysis_note=res["note"],
    )


def contact_stress(st):
    """Love-Weber stress of the grains (granperc.analysis.stress): ``p_contact`` (mean pressure / the imposed sigma)
    and ``s_contact`` (the tensor, row-major, compression positive, not normalised)."""
    from granperc.analysis.stress import ContactStress
    c = ContactStress().compute(st)
    sigma = float(st.meta.get("params", {}).get("sigma", float("nan")))
    return dict(p_contact=c.pressure / sigma, s_contact=_clean(c.tensor))


def _globs(d, base, rest):
    """Files ``base + rest`` and ``base-p<8 hex> + rest`` in ``d`` (readable or hashed state names,
    docs/scenes.md); ``-partial`` and other suffixes are not matched unless ``rest`` names them."""
    hashed = "-p" + "[0-9a-f]" * 8
    return glob.glob(os.path.join(d, base + rest)) + glob.glob(os.path.join(d, base + hashed + rest))


def _states_of(scene, point, seed):
    """[(point, sample, path)] of the finished states of one job (iso2d ref: also its snapshots)."""
    d = outdir(scene, point, seed)
    if scene == "iso2d":
        main = _globs(d, f"iso2d-L*-seed{seed}", ".npz")
        snaps = [(sp, _globs(d, f"iso2d-L*-seed{seed}", f"{suf}.npz")) for sp, suf in SNAPSHOTS.items()
                 if main and point == "ref"]
        return ([(point, 0, main[0])] if main else []) + [(sp, 0, f[0]) for sp, f in snaps if f]
    files = sorted(_globs(d, f"shear2d-L*-seed{seed}", "-strain*.npz"),
                   key=lambda f: float(re.search(r"strain([0-9.]+)\.npz$", f).group(1)))
    return [(point, k, f) for k, f in enumerate(files)] if len(files) >= point_params(scene, point)["nStates"] else []


def _params_match(made, params):
    """True when the scene parameters ``made`` (a state's metadata) agree with ``params`` on every key of
    ``params`` (floats to 1e-9 relative)."""
    def same(v, w):
        if not (isinstance(v, float) or isinstance(w, float)):
            return v == w
        try:
            return math.isclose(float(v), float(w), rel_tol=1e-9, abs_tol=0.0)
        except (TypeError, ValueError):
            return False
    return all(same(v, made.get(k)) for k, v in params.items())


def _hold_ke(scene, point, seed, t_final, state=None):
    """[(t, KE/grain over all grains)] of the progress reports after the final state (the keContinue hold),
    from the run summary of the final state ``state`` (``summaries.state_summary``: the scene's summary
    JSON, else the job's YADE log)."""
    s = state_summary(state, log=_log_of(scene, point, seed))
    return [(p["t"], p["ke"]) for p in s.get("progress", [])
            if p["stage"] == "hold" and all(x is not None and math.isfinite(x) for x in (p["t"], p["ke"]))
            and p["t"] >= t_final - 1e-9]   # a summary's progress value may be null, a log's nan or inf


def _log_of(scene, point, seed):
    """The YADE log of a job in the ledger (its path, relative to the campaign directory or absolute)."""
    return os.path.join(campaign_dir(), ledger_job(scene, point, seed)["log"])


def _seeds_finished(scene, point):
    """Seeds of (scene, point) whose job in the campaign ledger, with the point's current parameters, has ended
    (done, partial or failed; a job still running, or never started, may not have all its states yet)."""
    pre = f"{scene}-{point}-s"
    seeds = {int(r["description"][len(pre):]) for r in _ledger_rows()
             if (r["description"] or "").startswith(pre) and r["description"][len(pre):].isdigit()}
    return [s for s in sorted(seeds) if (ledger_job(scene, point, s) or {}).get("status") in ("done", "partial", "failed")]


def _failure_of(scene, point, seed):
    """(status, message) of a finished-but-failed job ("failed": stopped by the guard or not converged;
    "refused": rejected at set-up, retried by every `run`), or None: from the run summaries in its output
    directory, else from its YADE log (``summaries.run_failure``)."""
    return run_failure(outdir(scene, point, seed), log=_log_of(scene, point, seed), pattern=f"{scene}-*")


def collect(verbose=True):
    """Analyse every finished state without a record; record failed jobs. Returns the number added."""
    say = print if verbose else (lambda *a, **k: None)
    cur = current_records()
    have = {(r["scene"], r["point"], r["seed"], r.get("sample", 0)) for r in cur}
    done_jobs = {(r["scene"], r["job_point"], r["seed"]) for r in cur if r["status"] != "refused"}
    added = 0
    for scene in POINTS:
        for point, (group, over, _) in POINTS[scene].items():
            if over is None:
                continue
            for seed in _seeds_finished(scene, point):
                states, pp = _states_of(scene, point, seed), point_params(scene, point)
                job = dict(scene=scene, job_point=point, seed=seed, L=float(pp["L"]), params=pp)
                recs = []
                if states and not _params_match(load_state(states[0][2]).meta.get("params", {}), pp):
                    say(f"  stale state (made with other parameters), ignored until rerun: {states[0][2]}")
                    continue
                for sp, k, f in states:
                    if (scene, sp, seed, k) in have:
                        continue
                    t0 = time.time()
                    try:
                        rec = analyse_state(f)
                    except Exception as exc:  # a state the analysis rejects is a result too
                        rec = dict(status="failed", message=f"analysis: {exc}")
                    if sp == "ref" and scene == "iso2d" and rec.get("status") == "ok":
                        rec["ke_all_hold"] = _hold_ke(scene, point, seed, rec["time"], f)
                    rec.update(job, point=sp, group=POINTS[scene][sp][0], sample=k)
                    recs.append(rec)
                    say(f"  collected {scene} {sp} seed {seed} sample {k}: phi = {rec.get('phi', float('nan')):.4f}, "
                        f"r_span = {rec.get('r_span')}, cpu = {rec.get('cpu_s', float('nan')):.1f} s "
                        f"(analysis {time.time() - t0:.2f} s)", flush=True)
                if not states and (scene, point, seed) not in done_jobs:
                    fl = _failure_of(scene, point, seed)
                    if fl and not any(r["scene"] == scene and r["job_point"] == point and r["seed"] == seed
                                      and r["status"] == fl[0] and r.get("message") == fl[1] for r in cur):
                        kind, msg = fl
                        recs.append(dict(job, status=kind, message=msg, point=point, group=group, sample=0))
                        say(f"  {kind.upper()} {scene} {point} seed {seed}: {msg}", flush=True)
                append_records(recs)
                added += len(recs)
    return added


# ----------------------------------------------------------------------------- jobs
def current_records():
    """Records whose point still has the parameters they were run with (stale ones are ignored;
    :func:`speed_accuracy_config.current`)."""
    return _config.current(load_records(), point_params)


def missing_jobs(scenes, points=None, seeds=None):
    """[(scene, point, seed)] not yet recorded, in run order. ``points`` a list: the points in the order
    named, seed by seed (the user chose what must finish first); otherwise seed rounds, in a round the
    costliest first, so that the last job of a ``yade-batch -j2`` table, which runs alone, is a cheap one,
    and the :data:`LAST` points after everything else."""
    done = {(r["scene"], r["job_point"], r["seed"]) for r in current_records() if r["status"] != "refused"}
    jobs = []
    for scene in scenes:
        for point, (group, over, _) in POINTS[scene].items():
            if over is None or (points and point not in points):
                continue
            n = seeds if seeds is not None else n_seeds(scene, point)
            jobs += [(scene, point, s) for s in range(1, n + 1) if (scene, point, s) not in done]
    if isinstance(points, (list, tuple)):   # points named in an order: run them in that order
        jobs.sort(key=lambda j: (points.index(j[1]), j[2]))
        return jobs
    jobs.sort(key=lambda j: (LAST.get(j[0], ()).count(j[1]), j[2] if j[1] != "many" else 10 + j[2] / 10.0,
                             -est_cost(j[0], j[1])))
    return jobs


def write_tables(directory, jobs):
    """One one-row yade-batch table per job (its point's parameters and seed; the campaign sets outdir),
    in ``directory``: [(table path, script)] in the order of ``jobs``, the campaign's order."""
    os.makedirs(directory, exist_ok=True)
    pairs = []
    for scene, point, seed in jobs:
        tpath = os.path.join(directory, job_name(scene, point, seed) + ".table")
        write_row(tpath, job_row(scene, point, seed), job_name(scene, point, seed))
        pairs.append((tpath, os.path.join(REPO, "scenarios", scene + ".py")))
    return pairs


def write_row(table, params, description=None):
    """Write ``params`` as a one-row yade-batch table (values as :func:`_row_text`; the first column
    ``description`` when given)."""
    row = _row_text(params)
    names, vals = list(row), list(row.values())
    if description is not None:
        names, vals = ["description"] + names, [description] + vals
    with open(table, "w") as f:
        f.write(" ".join(names) + "\n" + " ".join(vals) + "\n")


def run(args):
    print("collecting finished states ...", flush=True)
    collect()
    jobs = missing_jobs([args.scene] if args.scene else list(POINTS), args.points.split(",") if args.points else None,
                        args.seeds)
    if args.max_cpu_h:
        keep, tot = [], 0.0
        for j in jobs:
            c = est_cost(j[0], j[1])
            if tot + c <= args.max_cpu_h * 3600:
                keep.append(j)
                tot += c
        jobs = keep
    if not jobs:
        print("nothing left to run for this selection")
        return 0
    tot = sum(est_cost(j[0], j[1]) for j in jobs)
    print(f"{len(jobs)} jobs to run, estimated {tot / 3600:.2f} CPU-hours ({tot / 3600 / args.jobs:.2f} h wall "
          f"with -j{args.jobs})", flush=True)
    if args.dry_run:
        for j in jobs:
            print("  ", job_name(*j), f"~{est_cost(j[0], j[1]):.0f} s")
        return 0
    from granperc.campaign.engine import Campaign
    from granperc.parallel import close_client, make_cluster
    pairs = write_tables(os.path.join(campaign_dir(), "tables-in"), jobs)
    os.environ["PYTHONPATH"] = REPO + os.pathsep + os.environ.get("PYTHONPATH", "")
    camp = Campaign(campaign_dir(), pairs, analysis=None)
    camp.prepare()
    from granperc.campaign import carry
    from granperc.campaign.command import stop_on_sigterm
    carry.restore_noted(CARRIED, campaign_dir(), "speed_accuracy")
    print(f"campaign engine, {args.jobs} worker(s): {len(pairs)} jobs ({campaign_dir()})", flush=True)
    stop_on_sigterm()   # as Ctrl-C: the campaign stops, the checkpoints are saved
    try:
        camp.run(lambda: make_cluster("local", args.jobs))
    except KeyboardInterrupt:
        print("interrupted: the next `run` continues", flush=True)
        return 130
    finally:
        if camp.client is not None:
            close_client(camp.client)
        collect()
        carry.save_noted(campaign_dir(), CARRIED, "speed_accuracy")   # the next session's run continues them
    return 0


def status(args):
    """Print, per point, the seeds done and failed, the CPU time per run and the estimated cost left."""
    ok = {}
    for r in current_records():
        e = ok.setdefault((r["scene"], r["point"]), {"ok": set(), "failed": set(), "cpu": {}})
        e["ok" if r["status"] == "ok" else "failed"].add(r["seed"])
        if r["status"] == "ok":   # a job's cost: its last state (shear2d writes nStates per run)
            e["cpu"][r["seed"]] = max(e["cpu"].get(r["seed"], 0.0), r["cpu_s"])
    left = 0.0
    for scene in POINTS:
        print(f"{scene}:")
        for point, (group, over, label) in POINTS[scene].items():
            e = ok.get((scene, point), {"ok": set(), "failed": set(), "cpu": {}})
            n = n_seeds(scene, point)
            cost = est_cost(scene, point) if over is not None else 0.0
            miss = max(0, n - len(e["ok"]) - len(e["failed"])) if over is not None else 0
            left += miss * cost
            cpu = f"{np.mean(list(e['cpu'].values())):8.1f} s" if e["cpu"] else "       -  "
            print(f"  {point:10s} {label:32s} ok {len(e['ok']):3d}  failed {len(e['failed']):2d}  "
                  f"cpu/run {cpu}  left {miss:3d} (~{miss * cost / 60:.0f} CPU-min)")
    print(f"left at the default seed counts: ~{left / 3600:.2f} CPU-hours")
    return 0


# ----------------------------------------------------------------------------- speed-up in one run


def run_row(script, params, cwd, table, description=None, timeout=None):
    """Run ``params`` as a one-row yade-batch ``table`` (first column ``description`` when given):
    ``yade -n -x -j1 script`` in ``cwd``, one thread, this checkout on PYTHONPATH.

    Returns (exit status, output, wall s); a run past ``timeout`` s is killed: status -1, its output so far
    and a last line "timeout after T s"."""
    write_row(table, params, description)
    env = dict(os.environ, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE", YADE_BATCH=table + ":2",
               PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.time()
    try:
        r = subprocess.run(["yade", "-n", "-x", "-j1", script], cwd=cwd, env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, timeout=timeout)
        rc, out = r.returncode, r.stdout
    except subprocess.TimeoutExpired as exc:
        rc, out = -1, (exc.stdout or b"").decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        out += f"\ntimeout after {timeout} s"
    return rc, out, time.time() - t0


def speedup_key(scene, ref, fast):
    """Where :func:`speedup` stores a ratio in speedup.json: ``scene`` (the reference against the fast
    protocol), ``scene:fast`` (a point against a reference protocol run, e.g. refL20), ``scene:fast/ref``
    (a point against another fast point, e.g. a new table row against the old one: the report chains that
    ratio with the old row's own one-run speed-up)."""
    return scene if (ref, fast) == ("ref", "fast") else \
        f"{scene}:{fast}" if POINTS[scene][ref][0] in ("ref", "size-ref") else f"{scene}:{fast}/{ref}"


def speedup(args):
    """Run the reference and the fast protocol (``--ref``/``--fast``: other points) for one seed, one after
    the other in this one invocation (:func:`run_row`), and store the ratio of their CPU times (metadata
    ``cpu_s`` of each final state) in speedup.json under :func:`speedup_key`. The reference's hold-on for
    snapshots is switched off (it comes after the final state and does not change its cost)."""
    out = {}
    for role, point in (("ref", args.ref), ("fast", args.fast)):
        if point not in POINTS[args.scene] or POINTS[args.scene][point][1] is None:
            sys.exit(f"speedup: {args.scene} has no run point {point!r}")
        p = point_params(args.scene, point)
        if args.scene == "iso2d":
            p.update(keSnapshots="", keContinue=0.0)
        d = os.path.join(CACHE, "speedup", args.scene, point)
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
        print(f"speedup: running {args.scene} {point}, seed {args.seed} ...", flush=True)
        rc, log, wall = run_row(os.path.join(REPO, "scenarios", args.scene + ".py"),
                                dict(p, seed=args.seed, outdir=d), d, os.path.join(d, "job.table"), point)
        if rc != 0:
            sys.exit(f"speedup: {point} failed (exit {rc}):\n{log[-2000:]}")
        meta = load_state(sorted(glob.glob(os.path.join(d, "*.npz")))[-1]).meta
        out[role] = dict(point=point, cpu_s=meta["cpu_s"], wall_s=wall, steps=meta["step"], time=meta["time"],
                         n_grains=meta.get("n_grains"))
        print(f"  {point}: {meta['cpu_s']:.1f} CPU s, {wall:.1f} s wall, {meta['step']} steps", flush=True)
    ratio = out["ref"]["cpu_s"] / out["fast"]["cpu_s"]
    res = dict(scene=args.scene, seed=args.seed, date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
               ratio_cpu=ratio, ratio_wall=out["ref"]["wall_s"] / out["fast"]["wall_s"], runs=out,
               load_average=os.getloadavg()[0])
    allres = json.load(open(SPEEDUP)) if os.path.exists(SPEEDUP) else {}
    allres[speedup_key(args.scene, args.ref, args.fast)] = res
    os.makedirs(RESULTS, exist_ok=True)
    write_json(SPEEDUP, allres, end="")
    print(f"speed-up of the fast protocol, {args.scene} seed {args.seed}: {ratio:.1f}x in CPU time "
          f"({res['ratio_wall']:.1f}x wall), written to {SPEEDUP}")
    return 0


# ----------------------------------------------------------------------------- command line
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run the missing jobs on the campaign engine (resumable)")
    r.add_argument("--scene", choices=list(POINTS))
    r.add_argument("--points", help="comma-separated point names, run in the order named, seed by seed "
                   "(default: all, cheapest seed rounds first)")
    r.add_argument("--seeds", type=int, help="seeds per point (default: 5; 'many': 40)")
    r.add_argument("--max-cpu-h", type=float, help="run only jobs fitting this estimated CPU budget")
    r.add_argument("-j", "--jobs", type=int, default=2, help="campaign workers, one job each (default 2)")
    r.add_argument("--dry-run", action="store_true", help="list the jobs, run nothing")
    sp = sub.add_parser("speedup", help="reference and fast protocol for one seed in this one run: CPU ratio")
    sp.add_argument("--scene", choices=list(POINTS), default="iso2d")
    sp.add_argument("--seed", type=int, default=1)
    sp.add_argument("--ref", default="ref", help="the baseline point (default: ref; e.g. refL20)")
    sp.add_argument("--fast", default="fast", help="the point timed against it (default: fast; e.g. fast300L20)")
    sub.add_parser("collect", help="analyse finished states into runs.jsonl")
    sub.add_parser("status", help="done / left per point")
    sub.add_parser("report", help="charts and docs/speed-accuracy.md from runs.jsonl")
    a = ap.parse_args(argv)
    sys.path.insert(0, REPO)
    if a.cmd == "collect":
        print(f"{collect()} records added")
        return 0
    if a.cmd == "report":
        from speed_accuracy_report import report  # the report needs matplotlib: imported for this command only
        return report(load_records())
    return {"run": run, "status": status, "speedup": speedup}[a.cmd](a)


if __name__ == "__main__":
    sys.exit(main())
