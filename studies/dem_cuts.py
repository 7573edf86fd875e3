# -*- coding: utf-8 -*-
"""Do a DEM cut's states agree with today's? The noise-floor test of docs/speed-accuracy.md, per cut (issue 15).

Run (resumable: finished runs are reused from the work directory)::

    /usr/bin/python3 studies/dem_cuts.py --cut walls --before 2d82ffc --seeds 1-5 [--jobs 2]
    /usr/bin/python3 studies/dem_cuts.py --cut walls --before-records fast300L20 --seeds 1-5
    /usr/bin/python3 studies/dem_cuts.py --report          # the document section from the JSON only

A cut that changes the trajectory (the walls sized to the box, the collider's Verlet distance, ...) is
kept only if its states are indistinguishable from today's over the same seeds. For each seed the case
(``--case``, default the iso2d table row, ``benchmarks/dem_profile.py`` CASES) runs with the code
"before" (a commit, as ``git archive`` of its scenarios/, yadescripts/ and granperc/; or the sweep's
records of the same protocol, ``--before-records POINT``, checked against one fresh run of the first
seed) and "after" (this checkout, or the variant of :data:`VARIANTS` named by ``--cut``, or
``--after-patch``: this checkout with one text change, for cuts measured before they are made). Every
final state is analysed as the sweep analyses its states (:func:`speed_accuracy.analyse_state`) and
the two ensembles are compared with :func:`speed_accuracy_report.error_stats` (bootstrap SE,
permutation noise floor = 95th percentile of the null, p-value; unpaired: seeds are independent
realisations of a chaotic dynamics). A cut passes when every metric's error is below its noise floor.
Runs of an iso2d box whose contact network carries less than half of sigma (walls jammed at a corner)
are failed configurations and left out, as in the sweep.

Results: studies/results/dem_cuts.json (one entry per cut: seeds, CPU s per configuration before and
after, the statistics per metric, the verdict) and the section "Cuts: do the states agree?" of
docs/dem-benchmark.md (written by ``--report``; ``benchmarks/dem.py`` keeps it when it rewrites the
document).
"""

from __future__ import annotations

import json
import os
import shutil
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
# the runs are the scene profiler's (benchmarks/dem_profile.py: run_case, baseline_code, CASES)
sys.path[:0] = [HERE, REPO, os.path.join(REPO, "benchmarks")]

CUTS_JSON = os.path.join(HERE, "results", "dem_cuts.json")
SECTION = "## Cuts: do the states agree? (issue 15)"
DOC = os.path.join(REPO, "docs", "dem-benchmark.md")

#: Cuts measured as a text change of this checkout (file, old text, new text), before making them.
VARIANTS = {
    "verlet0.3": ("yadescripts/model.py", "    if verlet is not None:\n        coll.verletDist = verlet\n",
                  "    coll.verletDist = -0.75 if verlet is None else verlet\n"),
}
#: What each cut is (the document's words).
WHAT = {
    "walls": "walls sized to the box: iso2d's wall spheres more than 2 d_p beyond the centre lines of the walls "
             "across are deleted as the box shrinks (yadescripts.compression.Compression.trim_walls; each wall "
             "keeps its mass)",
    "verlet0.3": "collider Verlet distance 0.75 x the smallest radius (0.3 d_p) instead of YADE's default 0.5 x "
                 "(0.2 d_p)",
}


def _seeds(text):
    """[seeds] of "1-5", "1,3,7" or "1-3,7"."""
    out = []
    for part in (p for p in str(text).split(",") if p.strip()):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def variant_code(name, work, patch=None):
    """This checkout's scenarios/, yadescripts/, granperc/ copied to ``work/variant-NAME`` with the text change
    of :data:`VARIANTS` (or, with ``patch``, that unified diff applied by ``patch -p1``); returns the directory."""
    d = os.path.join(work, f"variant-{name}")
    shutil.rmtree(d, ignore_errors=True)
    for sub in ("scenarios", "yadescripts", "granperc"):
        shutil.copytree(os.path.join(REPO, sub), os.path.join(d, sub),
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.log"))
    if patch is not None:
        import subprocess
        subprocess.run(["patch", "-s", "-p1", "-d", d, "-i", os.path.abspath(patch)], check=True)
        return d
    f, old, new = VARIANTS[name]
    p = os.path.join(d, f)
    text = open(p).read()
    if old not in text:
        raise RuntimeError(f"variant {name}: the text to change is not in {f}")
    with open(p, "w") as fh:
        fh.write(text.replace(old, new, 1))
    return d


def run_one(case, code, seed, work, label):
    """One run of ``case`` with ``seed`` and the code ``code``; returns (record dict of its final state, run dict).
    Reuses a finished run in the same directory (its final state and summary)."""
    import glob
    import dem_profile
    import speed_accuracy
    from granperc.outputs import read_json
    d = os.path.join(work, f"{case}-{label}-s{seed}")
    done = os.path.join(d, "run.json")
    run = read_json(done)
    if run is None:
        run = dem_profile.run_case(case, code, work, extra={"seed": str(seed)}, mode="cost", tag=f"-{label}-s{seed}")
        with open(done, "w") as f:
            json.dump(run, f)
    fin = [s for s in run["states"] if s["status"] == "final"]
    if not fin:
        return dict(status="failed", message=" | ".join(run.get("log_tail", [])), seed=seed), run
    rec = speed_accuracy.analyse_state(glob.glob(os.path.join(d, fin[0]["file"] + ".npz"))[0])
    rec.update(scene=run["scene"], point=label, seed=seed, sample=0)
    return rec, run


def compare(before, after, scene):
    """error_stats of the 'after' records against the 'before' records: dict metric -> err/se/floor/p."""
    import speed_accuracy_report as rep
    pb, rb = rep.blocks_of(after, scene, "after"), rep.blocks_of(before, scene, "before")
    return rep.error_stats(pb, rb, seed=0), len(pb), len(rb)


def main(argv=None):
    import argparse
    import datetime
    from concurrent.futures import ThreadPoolExecutor
    from granperc.outputs import write_json
    from granperc.provenance import git_commit, load_average, machine_line
    ap = argparse.ArgumentParser(description="State agreement of a DEM cut (noise-floor test over seeds).")
    ap.add_argument("--cut", default="walls", help="name of the cut (a VARIANTS entry, or the change made in this checkout)")
    ap.add_argument("--case", default="iso2d-fast-row", help="dem_profile case (default: the iso2d table row)")
    ap.add_argument("--before", default=None, metavar="COMMIT", help="code of 'before' (git archive of a commit)")
    ap.add_argument("--before-records", default=None, metavar="POINT",
                    help="'before' from the sweep's records of this point (runs.jsonl), checked against a fresh run of "
                         "the first seed with --before")
    ap.add_argument("--after-patch", default=None, metavar="DIFF",
                    help="'after' = this checkout with this unified diff applied (a cut not yet in the checkout)")
    ap.add_argument("--seeds", default="1-5", help="seeds, e.g. 1-5 or 1,3,7 (default 1-5)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at once (default 1)")
    ap.add_argument("--work", default=os.path.join(HERE, "cache", "dem_cuts"), help="run directory (reused)")
    ap.add_argument("--report", action="store_true", help="only write the document section from the JSON")
    a = ap.parse_args(argv)
    if a.report:
        write_section()
        return 0
    import dem_profile
    seeds = _seeds(a.seeds)
    os.makedirs(a.work, exist_ok=True)
    after_code = (variant_code(a.cut, a.work, a.after_patch) if a.after_patch
                  else variant_code(a.cut, a.work) if a.cut in VARIANTS else REPO)
    before_code = dem_profile.baseline_code(a.before) if a.before else None
    scene = dem_profile.CASES[a.case][0]
    info = dict(date=datetime.datetime.utcnow().strftime("%Y-%m-%d %H:%M"), machine=machine_line(),
                load_before=load_average(2), commit=git_commit(), before=a.before, before_records=a.before_records,
                command="/usr/bin/python3 studies/dem_cuts.py " + " ".join(sys.argv[1:] if argv is None else argv))
    jobs = [(s, "after", after_code) for s in seeds]
    before_recs, check = [], None
    if a.before_records:
        from speed_accuracy_config import load_records
        before_recs = [dict(r, point="before") for r in load_records() if r["scene"] == scene
                       and r["point"] == a.before_records and r["seed"] in seeds]   # the same seeds
        if before_code is not None:
            jobs.insert(0, (seeds[0], "before", before_code))
    elif before_code is not None:
        jobs = [j for s in seeds for j in ((s, "before", before_code), (s, "after", after_code))]
    else:
        sys.stderr.write("dem_cuts.py: error: give --before and/or --before-records\n")
        return 2
    with ThreadPoolExecutor(max(1, a.jobs)) as ex:
        out = list(ex.map(lambda j: (j, run_one(a.case, j[2], j[0], a.work, j[1])), jobs))
    after_recs, runs = [], []
    for (seed, label, _code), (rec, run) in out:
        runs.append(dict(seed=seed, label=label, steps=run["steps"], cpu_run=run["cpu_run"], cpu_setup=run["cpu_setup"],
                         final=[s for s in run["states"] if s["status"] == "final"], bodies=run["bodies"],
                         wall_spheres=run["wall_spheres"]))
        if label == "after":
            after_recs.append(rec)
        elif a.before_records:
            old = [r for r in before_recs if r["seed"] == seed]
            keys = ("phi", "z", "r_span", "n_contacts", "steps", "percolates")
            check = dict(seed=seed, identical=bool(old) and all(old[0].get(k) == rec.get(k) for k in keys),
                         fresh={k: rec.get(k) for k in keys}, record={k: old[0].get(k) for k in keys} if old else None)
        else:
            before_recs.append(rec)
    stats, n_after, n_before = compare(before_recs, after_recs, scene)
    passed = all(not (v["err"] == v["err"]) or abs(v["err"]) < v["floor"] for v in stats.values())
    import speed_accuracy_report as rep
    fails = {r["seed"]: rep.failure(r) for r in after_recs + before_recs if rep.failure(r)}
    cpu = {lab: [x["final"][0]["cpu_s"] for x in runs if x["label"] == lab and x["final"]] for lab in ("before", "after")}
    if a.before_records:
        cpu["before (records)"] = [r["cpu_s"] for r in before_recs if r["seed"] in seeds]
    entry = dict(cut=a.cut, what=WHAT.get(a.cut, a.cut), case=a.case, seeds=seeds, n_after=n_after, n_before=n_before,
                 stats=stats, passed=passed, failed_configs={str(k): v for k, v in fails.items()}, runs=runs,
                 cpu_final=cpu, record_check=check, info=dict(info, load_after=load_average(2)),
                 metrics=dict(rep.METRICS))
    data = json.load(open(CUTS_JSON)) if os.path.exists(CUTS_JSON) else {}
    data[a.cut] = entry
    os.makedirs(os.path.dirname(CUTS_JSON), exist_ok=True)
    write_json(CUTS_JSON, data, end="", sort_keys=False, default=float)
    for k, v in stats.items():
        sys.stderr.write(f"dem_cuts.py: {a.cut} {k}: {v['err']:+.4g} +- {v['se']:.2g} (floor {v['floor']:.3g}, p {v['p']:.3g})\n")
    sys.stderr.write(f"dem_cuts.py: {a.cut}: {'PASS' if passed else 'FAIL'} ({n_after} after / {n_before} before); "
                     f"record check {check}\n")
    write_section()
    return 0


def cuts_section(path=CUTS_JSON):
    """Markdown lines of the cuts section (empty when there is no JSON)."""
    from granperc.outputs import read_json
    if not (data := read_json(path)):
        return []
    L = [SECTION, "",
         "Generated by `/usr/bin/python3 studies/dem_cuts.py` (its docstring: the method) from "
         "`studies/results/dem_cuts.json`. A cut that changes the trajectory is kept only if, over the same "
         "seeds, no metric of its states differs from today's by more than the noise floor (95th percentile of "
         "the permutation null, docs/speed-accuracy.md). Cells: error after - before ± bootstrap SE (noise "
         "floor); **\\*** above the floor.", ""]
    for name, e in data.items():
        m = e["metrics"]
        cpu_b = e["cpu_final"].get("before (records)") or e["cpu_final"].get("before") or []
        cpu_a = e["cpu_final"].get("after") or []
        mean = lambda v: sum(v) / len(v) if v else float("nan")  # noqa: E731
        L.append(f"**{name}**: {e['what']}. Case `{e['case']}`, seeds {e['seeds']}; {e['n_after']} states after, "
                 f"{e['n_before']} before. Verdict: **{'kept (every metric within the noise floor)' if e['passed'] else 'above the noise floor: reverted'}**. "
                 f"CPU s per configuration (to the final state): before {mean(cpu_b):.1f}, after {mean(cpu_a):.1f} (NOT a speed "
                 "comparison: the records and these runs come from different sessions and machine loads, the "
                 "runs ran two at a time; the one-run cost is in the scenes section).")
        if e.get("reverted"):
            L += ["", f"**{e['reverted']}**"]
        L += ["", "| " + " | ".join(m.values()) + " |", "|---" * len(m) + "|"]
        cells = []
        for k in m:
            v = e["stats"][k]
            if v["err"] != v["err"]:
                cells.append("-")
                continue
            fmt = (lambda x: f"{100 * x:+.1f}%") if k == "S" else (lambda x: f"{x:+.4f}")
            flag = " **\\***" if abs(v["err"]) >= v["floor"] else ""
            cells.append(f"{fmt(v['err'])} ± {fmt(v['se']).lstrip('+')} ({fmt(v['floor']).lstrip('+')}){flag}")
        L += ["| " + " | ".join(cells) + " |", ""]
        if e.get("record_check"):
            c = e["record_check"]
            L += [f"'Before' = the sweep's records ({e['info'].get('before_records')}); a fresh run of seed {c['seed']} "
                  f"with commit {e['info'].get('before')} gives {'the identical' if c['identical'] else 'a DIFFERENT'} "
                  "state (area fraction, Z, r_span, contacts, steps, P(r)).", ""]
        if e.get("failed_configs"):
            L += ["Failed configurations (left out): "
                  + "; ".join(f"seed {k}: {v}" for k, v in e["failed_configs"].items()), ""]
        inf = e["info"]
        # the command with this script's present path (a record made before it moved names benchmarks/)
        cmd = inf["command"].replace("benchmarks/dem_cuts.py", "studies/dem_cuts.py")
        L += [f"Measured {inf['date']} UTC, {inf['machine']}, load {inf['load_before']} before, {inf.get('load_after')} "
              f"after; commit {inf['commit']}; command `{cmd}`.", ""]
    return L


def write_section():
    """Put the cuts section into docs/dem-benchmark.md."""
    from granperc.outputs import write_block
    if lines := cuts_section():
        write_block(DOC, "\n".join(lines), SECTION)


if __name__ == "__main__":
    sys.exit(main())
