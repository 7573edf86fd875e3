# -*- coding: utf-8 -*-
"""The reproduction campaign of issue 11 (docs/reproduction.md): run it, report it, check it.

    /usr/bin/python3 studies/reproduction.py run      # the missing parts, resumable (make reproduce)
    /usr/bin/python3 studies/reproduction.py report   # the report's generated blocks from the stored records
    /usr/bin/python3 studies/reproduction.py quick    # about 5-10 minutes (make reproduce-quick)

The records (``studies/results/reproduction/``) and what each command does: docs/reproduction.md.
``report --check`` writes nothing and exits 1 when a block differs, or fss.json by more than
``reproduction_rgg.FSS_TOL``; ``quick`` requires its subset (:data:`QUICK_GRAPHS`, :data:`QUICK_PART4`,
:data:`QUICK_CHAINS`) to equal the stored records bit for bit, then runs ``report --check``.
"""

from __future__ import annotations

import argparse
import difflib
import functools
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path[:0] = [p for p in (REPO, HERE) if p not in sys.path]

from granperc.outputs import (atomic_write_text, read_json as _read_json, replace_block,  # noqa: E402
                             write_json as _write_json)
import pointforce_noise  # noqa: E402
import reproduction_dem  # noqa: E402
from reproduction_figures import figure_part3, figure_sizes, figures, figures_part2  # noqa: E402
from reproduction_fits import (compute, compute_part2, compute_part3_fss, kn_trend, superseded_kn,  # noqa: E402
                               target_of)
from reproduction_records import _read_csv, compare_records, record_rows  # noqa: E402
from reproduction_systems import (KN_L30, KN_PUBLISHED_CHECK, KN_SERIES, PART2, PART3, PART3_ALL, PART3_FSS, RESULTS_OF, SIZES4,  # noqa: E402
                                  SYSTEMS, campaign_dir, cpu_s_per_config, read_text)
from reproduction_rgg import compare_rspan, read_rspan  # noqa: E402
from reproduction_tables import (CORES, ISO2D_AFTER_L30, ISO2D_VALIDATED, PAPER_CONFIG_H,  # noqa: E402,F401
                                 VALIDATION, VALIDATION_CPU_S, VALIDATION_EARLIER, VALIDATION_L50,
                                 VALIDATION_POINTS, VALIDATIONS, _ci, _fmt_h, _paper_designs, _wall_h,
                                 block_exponents, block_part2, block_part3, block_part4, block_part4_sizes,
                                 block_part6, part2_sizes_of, validation_of, validation_sentence)

PY = "/usr/bin/python3"
RESULTS = os.path.join(HERE, "results", "reproduction")
RGG = os.path.join(RESULTS, "rgg")
DOC = os.path.join(REPO, "docs", "reproduction.md")
QUICK_DIR = os.path.join(HERE, "cache", "reproduction-quick")

#: Part 1: L -> (graphs, cluster curves). The issue: >= 10^4 graphs at each L <= 80, 5000 at 160, 1000 at
#: 320; the cluster curves (3.2 CPU-s per graph at L = 80) only where affordable.
RGG_SIZES = {20: (10000, True), 40: (10000, True), 80: (10000, False), 160: (5000, False), 320: (1000, False),
             640: (5000, False), 1280: (2000, False)}
RGG_SEED = 1000000
#: Part 1's S(r) at L >= 80 (docs/reproduction.md, part 1): L -> (graphs with the cluster curves, seed fraction),
#: the first graphs of the same seeds, in rgg/S/L<L>/; the seed fraction falls as (80/L)^2 (measured: 1.8 CPU-s
#: per graph at L = 80, about 52 at L = 160 with 10 % seeds).
RGG_S_SIZES = {80: (1000, 0.1), 160: (200, 0.025), 320: (30, 0.00625)}
#: The S(r) ensembles on the fine grid (:data:`RGG_S_FINE_STEP`), in rgg/S/L<L>-fine/, for gamma/nu at L >= 320.
RGG_S_FINE = {320: (300, 0.00625), 640: (50, 0.0015625)}
RGG_S_FINE_STEP = 0.0025
#: The graphs ``quick`` makes again per size (the first ones of the stored seeds).
QUICK_GRAPHS = {20: 400, 40: 200, 80: 200, 160: 50, 320: 10, 640: 3, 1280: 2}
#: The fine-grid S(r) ensembles' subset: L -> the first graphs whose curves ``run`` stores apart (rgg/S/L<L>-fine-
#: first<k>/) and ``quick`` makes again and compares byte for byte (the ensemble keeps its means only).
QUICK_S_FINE = {320: 2, 640: 1}
#: Parts 3-4: the configurations ``quick`` runs again with YADE (the cheapest systems, about 10 CPU-s each; of
#: issue 30's series the cheapest larger size, uniaxial2d-L20, and the first of the stiffness test's kn0.3, ~40).
QUICK_PART4 = {"pointforce2d": 2, "silo2d": 2, "silo2d-W20": 2, "uniaxial2d-L20": 2, "kn0.3": 1}
#: Part 6: the systems whose first states ``quick`` compares again (:func:`quick_chains`).
QUICK_CHAINS = {"silo2d": 2}
N_BOOT = 1000


# ----------------------------------------------------------------------------- part 1 records
def rgg_dir(L, root=RGG):
    return os.path.join(root, f"L{L:g}")


def rgg_args(L, count, clusters, out, jobs=2, seed_fraction=None, r_step=None):
    """The ``granperc rgg`` arguments of part 1 for size ``L``."""
    args = ["rgg", "--size", f"{L:g}", "--count", str(count), "--seed", str(RGG_SEED), "--jobs", str(jobs),
            "--quiet", "-o", out]
    return args + ([] if seed_fraction is None else ["--seed-fraction", f"{seed_fraction:g}"]) \
        + ([] if r_step is None else ["--r-step", f"{r_step:g}"]) + ([] if clusters else ["--no-clusters"])


def rgg_done(L):
    """Graphs stored for size ``L`` with part 1's settings (0 when none, or other settings)."""
    run = _read_json(os.path.join(rgg_dir(L), "run.json")) or {}
    ok = run.get("seed") == RGG_SEED and float(run.get("L", -1)) == float(L) and bool(run.get("clusters")) == RGG_SIZES[L][1]
    return int(run.get("n_states", 0)) if ok else 0


def _granperc(args, show=False):
    """``python -m granperc.cli ARGS``: (CPU seconds, exit code); ``show``: its output here, else stderr's end on failure."""
    env = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = os.times()
    p = subprocess.run([PY, "-m", "granperc.cli", *args], cwd=REPO, env=env, capture_output=not show, text=True)
    t1 = os.times()
    cpu = (t1.children_user - t0.children_user) + (t1.children_system - t0.children_system)
    if p.returncode != 0 and not show:
        sys.stderr.write(p.stderr[-2000:])
    return cpu, p.returncode


def _run_rgg_ensemble(L, count, clusters, out, key, what, seed_fraction=None, r_step=None):
    """One ``granperc rgg`` ensemble of part 1 (resumable), its measured CPU into rgg/cost.json[key]."""
    cost_path = os.path.join(RGG, "cost.json")
    t0 = time.time()
    cpu, rc = _granperc(rgg_args(L, count, clusters, os.path.relpath(out, REPO), seed_fraction=seed_fraction,
                                 r_step=r_step), show=True)
    if rc != 0:
        raise SystemExit(f"reproduction: part 1, {what}: granperc rgg failed (exit {rc})")
    cost = _read_json(cost_path) or {}
    cost[key] = dict(cpu_h=round(cpu / 3600, 4), wall_s=round(time.time() - t0, 1), graphs=count,
                     date=time.strftime("%Y-%m-%d", time.gmtime()), how="children's rusage of granperc rgg")
    _write_json(cost_path, cost)


def run_rgg():
    """Part 1: every size short of its target, resumable; the measured CPU into rgg/cost.json."""
    for L, (count, clusters) in RGG_SIZES.items():
        done = rgg_done(L)
        if done >= count:
            print(f"part 1: L = {L}: {done} graphs stored (target {count})")
            continue
        print(f"part 1: L = {L}: {done} of {count} graphs stored; running granperc rgg (resumable) ...", flush=True)
        _run_rgg_ensemble(L, count, clusters, rgg_dir(L), str(L), f"L = {L}")


def rgg_s_dir(L, root=RGG):
    return os.path.join(root, "S", f"L{L:g}")


def s_ensembles():
    """Part 1's S(r) ensembles: (cost key, L, graphs, seed fraction, r step, directory), :data:`RGG_S_SIZES`
    on the default grid, then :data:`RGG_S_FINE`."""
    out = [(f"S{L}", L, n, frac, 0.01, rgg_s_dir(L)) for L, (n, frac) in RGG_S_SIZES.items()]
    return out + [(f"S{L}-fine", L, n, frac, RGG_S_FINE_STEP, rgg_s_dir(L) + "-fine")
                  for L, (n, frac) in RGG_S_FINE.items()]


def s_done(d, frac, r_step):
    """Graphs stored in the S(r) ensemble ``d`` with part 1's seed, the cluster curves, ``frac`` and ``r_step``."""
    run = _read_json(os.path.join(d, "run.json")) or {}
    ok = run.get("seed") == RGG_SEED and run.get("clusters") and float(run.get("seed_fraction", -1)) == frac \
        and float(run.get("r_step", 0.01)) == r_step
    return int(run.get("n_states", 0)) if ok else 0


def run_rgg_s():
    """Part 1's S(r) ensembles (:func:`s_ensembles`; resumable), their CPU into rgg/cost.json[key]."""
    for key, L, count, frac, step, d in s_ensembles():
        if s_done(d, frac, step) >= count:
            print(f"part 1, S(r): L = {L}, r step {step:g}: {count} graphs stored (target {count})")
            continue
        print(f"part 1, S(r): L = {L}: {count} graphs with cluster curves, seed fraction {frac:g}, r step {step:g} "
              "(granperc rgg, resumable) ...", flush=True)
        _run_rgg_ensemble(L, count, True, d, key, f"S(r) at L = {L}", seed_fraction=frac,
                          r_step=None if step == 0.01 else step)
    for L, k in QUICK_S_FINE.items():
        if L in RGG_S_FINE and not s_done(s_first_dir(L, k), RGG_S_FINE[L][1], RGG_S_FINE_STEP):
            print(f"part 1, S(r): L = {L}: the first {k} graph(s) apart, for quick ...", flush=True)
            s_first(L, k, s_first_dir(L, k))
    fit_rgg.cache_clear()


def s_first_dir(L, k, root=RGG):
    return rgg_s_dir(L, root) + f"-fine-first{k}"


def s_first(L, k, out):
    """The first ``k`` graphs of the fine-grid S(r) ensemble at ``L`` into ``out`` (one worker); the exit code."""
    return _granperc(rgg_args(L, k, True, os.path.relpath(out, REPO), jobs=1, seed_fraction=RGG_S_FINE[L][1],
                              r_step=RGG_S_FINE_STEP))[1]


def quick_s_fine(L, k):
    """True if the first ``k`` graphs of the fine S(r) ensemble at ``L`` give the stored subset's curves.csv byte
    for byte and the main records' r_span rows (skipped, True, without stored records)."""
    ref = s_first_dir(L, k)
    if not os.path.isfile(os.path.join(ref, "curves.csv")):
        print(f"quick: S(r) at L = {L}: no stored subset, skipped")
        return True
    out = os.path.join(QUICK_DIR, "S", f"L{L:g}-fine-first{k}")
    t0 = time.time()
    if s_first(L, k, out) != 0:
        print(f"quick: S(r) at L = {L}: granperc rgg failed")
        return False
    same = read_text(os.path.join(out, "curves.csv")) == read_text(os.path.join(ref, "curves.csv"))
    bad = compare_rspan(os.path.join(out, "rspan.csv"), os.path.join(rgg_dir(L), "rspan.csv"))
    print(f"quick: S(r) at L = {L}, r step {RGG_S_FINE_STEP:g}: {k} graph(s) made again ({time.time() - t0:.0f} s): "
          f"curves.csv {'byte-identical to' if same else 'DIFFERS from'} {os.path.relpath(ref, REPO)}; r_span rows "
          + ("equal to the main records'" if not bad else f"{len(bad)} DIFFER"))
    return same and not bad


@functools.lru_cache(maxsize=1)
def fit_rgg():
    """The FSS fits of the stored records (``reproduction_rgg.compute``): (dict, fss.json's text), once per process."""
    import reproduction_rgg
    out = reproduction_rgg.compute(N_BOOT)
    return out, reproduction_rgg.dumps(out)


@functools.lru_cache(maxsize=1)
def validations():
    """Part 2's validations, {L: ``speed_accuracy_report.validation``'s dict} of :data:`VALIDATIONS`, from one read
    of the stored speed-accuracy records, once per process."""
    import speed_accuracy_config as cfg
    import speed_accuracy_report as sar
    records = cfg.current(cfg.load_records())
    out = {}
    for L, spec in VALIDATIONS.items():
        v = dict(spec["check"])
        out[L] = sar.validation(records, v.pop("scene"), v.pop("point"), **v)
    return out


def validation_l30():
    """Part 2 step 1 (:func:`validations`' L = 30)."""
    return validations()[30]


def part2_sizes(checks=None):
    """Part 2's sizes from its validations ``checks`` ({L: validation dict}, default :func:`validations`;
    ``reproduction_tables.part2_sizes_of``): :data:`ISO2D_VALIDATED` while the L = 30 one runs, with
    :data:`ISO2D_AFTER_L30` once it passed, none once it failed; L = 50 once the L = 50 one passed too."""
    return part2_sizes_of(validations() if checks is None else checks)


def run_part2(sizes=None, workers=2, count=None):
    """Part 2: each size (default :func:`part2_sizes`) with ``reproduction_dem.run_all`` (``count`` per size)."""
    if sizes is None:
        for v in validations().values():
            print("part 2: " + validation_sentence(v), flush=True)
        sizes = part2_sizes()
    return reproduction_dem.run_all([f"iso2d-L{L:g}" for L in sizes], workers, count)


def run_part2_later(workers=2):
    """Part 2's validations after the first (step 1b at L = 50), each once the one before passed: its points
    (:func:`run_part2_validation`), then its sizes once it passed (:func:`run_part2`); the failed systems."""
    failed = []
    Ls = sorted(VALIDATIONS)
    for prev, L in zip(Ls, Ls[1:]):
        if not validations()[prev]["passed"]:
            print(f"part 2: step {VALIDATIONS[L]['step']} (L = {L}) waits for step {VALIDATIONS[prev]['step']} "
                  f"(L = {prev}) to pass", flush=True)
            break
        run_part2_validation(L)
        print("part 2: " + validation_sentence(validations()[L]), flush=True)
        failed += run_part2([x for x in VALIDATIONS[L]["sizes"] if x in part2_sizes()], workers)
    return failed


def run_part2_validation(L=30):
    """Part 2's validation at ``L`` (:data:`VALIDATIONS`): the speed-accuracy sweep's points (resumable), then its report."""
    spec = VALIDATIONS[L]
    print(f"part 2: the fast protocol's validation at L = {L} (studies/speed_accuracy.py run) ...", flush=True)
    p = subprocess.run([PY, os.path.join(HERE, "speed_accuracy.py"), "run", "--scene", spec["check"]["scene"],
                        "--points", ",".join(spec["cpu_s"])], cwd=REPO)
    if p.returncode != 0:
        raise SystemExit(f"reproduction: part 2 validation: speed_accuracy.py run failed (exit {p.returncode})")
    validations.cache_clear()   # the records just grew
    # docs/speed-accuracy.md's table-row comparison at L from the grown records
    p = subprocess.run([PY, os.path.join(HERE, "speed_accuracy.py"), "report"], cwd=REPO)
    if p.returncode != 0:
        print(f"part 2: speed_accuracy.py report failed (exit {p.returncode}); the validation's state is "
              "still decided from the records", flush=True)


def run_part4_sizes(workers=2, which="2d"):
    """Part 4's size series: ``which`` "2d" (the cheap 2D systems) or "rest" (3D and shear2d); the failures."""
    cheap = [k for k, s in SIZES4.items() if s["dim"] == 2 and s["series"] != "shear2d"]
    return reproduction_dem.run_all(cheap if which == "2d" else [k for k in SIZES4 if k not in cheap], workers)


def run_part3(workers=2):
    """Part 3: the variants (the published protocol's check once the trend shows), the FSS sizes (L = 30 once
    part 2's L = 30 validation passed)."""
    sizes = part2_sizes()
    if not sizes:   # the table row failed at L = 30: part 3 is that row with one parameter changed
        print("part 3: waits for part 2's table row (it failed its L = 30 validation and must change)", flush=True)
        return []
    ok30 = 30 in sizes
    names = [k for k in PART3 if k not in KN_PUBLISHED_CHECK]
    # the published protocol's check of the stiffness trend runs once the fast protocol's ensembles show it:
    # the softest minus the stiffest r_c_eff at least 2 SE (issue 30, B)
    t = kn_trend(compute(systems=PART3), compute(systems={"iso2d-L20": None}))
    if kn_check_asked(t):
        names += list(KN_PUBLISHED_CHECK)
    else:
        print("part 3: the published protocol's stiffness check waits for the fast protocol's four k_n to show "
              "the trend (kn0.3 minus kn10 >= 2 SE)" + (f"; now {t['ends'][0]} minus {t['ends'][1]}: "
                                                        f"{t['diff_in_se']:+.1f} SE" if t else ""), flush=True)
    for name, spec in {**PART3_FSS, **KN_L30}.items():   # the stiffness pair at L = 30 last (budget permitting)
        if spec["L"] == 30 and not ok30:
            print(f"part 3: {name}: waits for part 2's L = 30 validation", flush=True)
        else:
            names.append(name)
    return reproduction_dem.run_all(names, workers)


#: The published protocol's stiffness check runs when the fast protocol's softest and stiffest r_c_eff differ by
#: at least this many combined SE (issue 30, B).
KN_CHECK_SE = 2.0


def kn_check_asked(t):
    """Whether :func:`kn_trend`'s ``t`` asks for the published protocol's check: its ends are the series' ends
    (kn0.3, kn10) and differ by at least :data:`KN_CHECK_SE`."""
    return t is not None and t["ends"] == ("kn0.3", "kn10") and t["diff_in_se"] >= KN_CHECK_SE


def kn_check_not_needed(dem, meta_of):
    """Why the published protocol's check is not needed ('' while it may be): every member of the stiffness
    series at its target and the ends less than :data:`KN_CHECK_SE` apart."""
    s3, s2 = dem["part3"], dem["part2"][0]
    for name in KN_SERIES:
        a = (s2 if name in PART2 else s3).get(name)
        if not a or int(meta_of(name).get("n_jobs_done") or 0) < ((a.get("target") or target_of(name, None))):
            return ""
    t = kn_trend(s3, s2)
    if t is None or kn_check_asked(t):
        return ""
    return (f"not needed: the fast protocol's ends, {t['ends'][0]} minus {t['ends'][1]}, differ by "
            f"{t['diff_in_se']:+.1f} SE (< {KN_CHECK_SE:g})")


# ----------------------------------------------------------------------------- report
BLOCKS = ("status", "part1-records", "part1-fits", "part2", "part3", "part4", "part4-sizes", "part4-noise", "part5", "part6")


def _marks(name):
    return f"<!-- generated: {name} (studies/reproduction.py report; do not edit) -->", f"<!-- end: {name} -->"


def _fmt_n(n):
    return "10^4" if n == 10000 else f"{n}"


def _ran(meta):
    """When a DEM system's jobs ran (its run.json): "first start - last end" (UTC), else the records' date."""
    a, b = meta.get("jobs_started"), meta.get("jobs_ended")
    return f"{a} - {b[11:] if a[:10] == b[:10] else b}" if a and b else f"records of {meta.get('date', '?')}"


def block_status(cost, dem):
    """What has run per part and system (``cost``: rgg/cost.json; ``dem``: :func:`dem_summaries`)."""
    meta_of = functools.lru_cache(maxsize=None)(reproduction_dem.load_meta)
    lines = ["| part | what | done (target) | CPU-hours | left to run, CPU-hours (est.) | ran (UTC) |",
             "|---|---|---|---|---|---|"]
    spent, left = [], []

    def row(part, what, done, h, to_go, when):
        spent.append(h)
        left.append(to_go or 0.0)
        lines.append(f"| {part} | {what} | {done} | {h:.2f} | {'' if not to_go else f'{to_go:.2f}'} | {when} |")

    ens = [(str(L), f"RGG, L = {L}{'' if cl else ', r_span only'}", rgg_done(L), count, _fmt_n)
           for L, (count, cl) in RGG_SIZES.items()]
    ens += [(key, f"RGG S(r), L = {L}" + ("" if step == 0.01 else f", r step {step:g}"), s_done(d, frac, step),
             count, str) for key, L, count, frac, step, d in s_ensembles()]
    for key, what, n, count, fmt in ens:
        c = cost.get(key, {})
        h = float(c.get("cpu_h", 0.0))
        row(1, what, f"{fmt(n)} ({fmt(count)})", h, h / n * (count - n) if 0 < n < count else None, c.get("date", ""))
    for L, v in sorted(dem.get("validations", {}).items()):   # part 2's validations, each with its spent points
        spec, cost = VALIDATIONS[L], dem["validation_cost"][L]
        row(f"2, step {spec['step']}", f"validation at L = {L}: {v['point']} / {v['ref']}",
            f"{v['n']} / {v['n_ref']} ({spec['check']['n_min']} / {spec['check']['n_ref_min']})", cost[1],
            _left_h(v, cost), "passed" if v["passed"] else "failed" if v["complete"] else
            "running" if v["n"] or v["n_ref"] else "")
        for pt, (what, n, h) in dem.get("validation_earlier", {}).items():
            if pt in spec["earlier"]:
                row(f"2, step {spec['step']}", f"{what} ({pt})", f"{n} (done)", h, None, "speed-accuracy records")
    groups = ((2, PART2, dem["part2"][0]), (3, PART3_ALL, dem["part3"]), (4, SYSTEMS, dem["part4"]),
              (4, SIZES4, dem.get("part4_sizes", {})))
    for part, systems, summaries in groups:
        for name, spec in systems.items():
            a = summaries.get(name)
            target = (a or {}).get("target") or target_of(name, None)
            meta = meta_of(name) if a else {}
            done_jobs = int(meta.get("n_jobs_done") or 0)
            rate = cpu_s_per_config(name, meta_of) if done_jobs < target else None
            why_not = kn_check_not_needed(dem, meta_of) if name in KN_PUBLISHED_CHECK and not a else ""
            to_go = rate * (target - done_jobs) / 3600.0 if rate and not why_not else None
            bad = meta.get("failed_seeds") or []   # none without records (meta {})
            row(part, name, f"{a['n_configs'] if a else 0} ({target})" + (f"; {why_not}" if why_not else "")
                + (f"; failed: seed{'s' if len(bad) > 1 else ''} {', '.join(bad)}" if bad else ""),
                a["cpu_h"] if a else 0.0, to_go, _ran(meta) if a else "")
    import reproduction_chains as ch   # part 6: the seeds made again for the force-chain comparison
    for name, n in ch.SYSTEMS.items():
        rec = ch.load(name)
        done = len(rec[0]["cpu_s_jobs"]) if rec else 0
        h = sum(rec[0]["cpu_s_jobs"].values()) / 3600.0 if rec else 0.0
        rate = cpu_s_per_config(name, meta_of)
        row(6, f"{name}, force chains (its first {n} seeds made again)", f"{done} ({n})", h,
            rate * (n - done) / 3600.0 if rate and done < n else None, rec[0]["date"] if rec else "")
    old = dem.get("superseded")
    for part, scene, dname, meta, diff in reproduction_dem.superseded() if old is None else old:   # spent, replaced
        what = ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}" for k, v in diff.items())
        row(part, f"{scene}, superseded ({what}; superseded/{dname})",
            f"{int(meta.get('n_jobs_done') or 0)} (replaced)", float(meta.get("cpu_h") or 0.0), None, _ran(meta))
    lines.append(f"| all | | | {sum(spent):.2f} | {sum(left):.2f} | |")
    return lines


def block_part1_records(fss, cost):
    t = fss["fits"]["all"]["table"]
    lines = ["| L | graphs (target) | done | in the fits (spanning) | cluster curves | r_c_eff(L) = mean r_span | SE | "
             "Delta(L) = sd | CPU-hours | measured |", "|---|---|---|---|---|---|---|---|---|---|"]
    for i, L in enumerate(t["L"]):
        count, clusters = RGG_SIZES.get(int(L), (None, None))
        c = cost.get(f"{L:g}", {})
        run = _read_json(os.path.join(rgg_dir(L), "run.json")) or {}
        lines.append(f"| {L:g} | {_fmt_n(count) if count else '?'} | {_fmt_n(int(run.get('n_states', 0)))} | "
                     f"{int(t['n'][i])} | {'yes' if clusters else 'no'} | {t['r_c_eff'][i]:.4f} | "
                     f"{t['r_c_eff_se'][i]:.4f} | {t['Delta'][i]:.4f} | {c.get('cpu_h', float('nan')):.2f} | "
                     f"{c.get('date', '?')} |")
    total = sum(float(c.get("cpu_h", 0.0)) for c in cost.values())
    lines += ["", f"Part 1 in all: {total:.1f} CPU-hours (`rgg/cost.json`: {'; '.join(sorted({c.get('how', '?') for c in cost.values()}))})."]
    return lines


def block_part1_fits(fss):
    lines = ["| fit | sizes | r_c | 95 % (regression) | 95 % (bootstrap) | nu | 95 % (regression) | 95 % (bootstrap) |",
             "|---|---|---|---|---|---|---|---|"]
    for name, r in fss["fits"].items():
        lines.append(f"| {name} | {', '.join(f'{x:g}' for x in r['sizes'])} | {r['r_c']:.4f} | "
                     f"[{r['r_c_ci'][0]:.4f}, {r['r_c_ci'][1]:.4f}] | [{r['r_c_ci_boot'][0]:.4f}, "
                     f"{r['r_c_ci_boot'][1]:.4f}] | {r['nu']:.3f} | [{r['nu_ci'][0]:.3f}, {r['nu_ci'][1]:.3f}] | "
                     f"[{r['nu_ci_boot'][0]:.3f}, {r['nu_ci_boot'][1]:.3f}] |")
    n_all = len(fss["fits"]["all"]["sizes"])
    for key, label in (("correction", None), ("correction_free", "free exponent: r_c + a L^(-1/nu) + b L^(-omega)")):
        c = fss.get(key)
        if not c:
            continue
        what = f"{c['form']} (nu = {c['nu']:.3f})" if label is None else \
            f"{label} (nu = {c['nu']:.3f}; omega = {c['omega']:.2f} {_ci(c['omega_ci'], '%.2f')})"
        lines.append(f"| second correction, {what} | all {n_all} | {c['r_c']:.4f} | {_ci(c['r_c_ci'], '%.4f')} "
                     f"(t, {c['dof']} dof, chi^2/dof {c['chi2_per_dof']:.2f}) | | | | |")
    for w in fss.get("width_correction", []):
        om = (f"omega = {w['omega']:.2f} {_ci(w['omega_ci'], '%.2f')}, free" if w["omega_ci"] else
              f"omega = {w['omega']:g} fixed")
        lines.append(f"| nu with a correction to the width: Delta = c L^(-1/nu) (1 + d L^(-omega)), {om} | all "
                     f"{len(w['sizes'])} | | | | {w['nu']:.3f} | {_ci(w['nu_ci'])} (t, {w['dof']} dof, chi^2/dof "
                     f"{w['chi2_per_dof']:.2f}) | |")
    for m in fss.get("means_free", []):
        lines.append(f"| the means r_c_eff(L) = r_c + a L^(-x), x free ({'weighted, 1/SE^2' if m['weighted'] else 'unweighted'}; "
                     f"x = {m['x']:.3f}) | all {len(m['sizes'])} | {m['r_c']:.4f} | "
                     + (_ci(m["r_c_ci"], "%.4f") if m["r_c_ci"] else "(no dof)")
                     + f" (t, {m['dof']} dof, chi^2 = {m['chi2']:.1f} against the SEs) | | | | |")
    lines += ["", "Weighting: the FSS rows (granperc.stats.fss.FiniteSizeScaling) fit r_c_eff(L) = r_c + a L^(-1/nu) and the "
              "width by UNWEIGHTED least squares; the second-correction, width-correction and free-exponent rows are "
              "weighted by 1/SE^2 unless marked (`granperc.stats.fits.weighted_fit`, `means_fit`).", "",
              f"Bootstrap: {fss.get('n_boot')} resamples of the configurations within each size (seeded: the same "
              "records give the same intervals)."]
    g = fss.get("gamma")
    if not g or "all" not in g:
        lines += ["", "gamma/nu: needs S(r) at 3 or more sizes (S(r) so far at L = "
                  + (", ".join(f"{x:g}" for x in g["sizes"]) if g else "20, 40") + ")."]
        return lines
    lines += ["", "| gamma/nu fit (log S_max against log L) | sizes (graphs with S) | gamma/nu | 95 % (regression) | "
              "S_max per size | r of the S peak per size |", "|---|---|---|---|---|---|"]
    for name in ("all", "without smallest"):
        if name in g:
            x = g[name]
            n_of = dict(zip(g["sizes"], g["graphs_S"]))
            lines.append(f"| {name} | {', '.join(f'{L:g} ({_fmt_n(n_of[L])})' for L in x['sizes'])} | "
                         f"{x['gamma_over_nu']:.3f} | {_ci(x['gamma_over_nu_ci'])} | "
                         f"{', '.join(f'{v:.4g}' for v in x['S_max'])} | {', '.join(f'{v:.2f}' for v in x['r_S_max'])} |")
    if g.get("refined"):
        x = g["refined"]
        lines.append(f"| all, the peak between grid points (parabola through the grid maximum and its neighbours) | "
                     f"{', '.join(f'{L:g}' for L in x['sizes'])} | {x['gamma_over_nu']:.3f} | "
                     f"{_ci(x['gamma_over_nu_ci'])} | {', '.join(f'{v:.4g}' for v in x['S_max'])} | |")
    lines += ["", f"The S(r) ensembles at L >= 80 are the first graphs of the same seeds as the main records: "
              f"{g['rspan_rows_checked']} of their r_span rows checked against the main records, "
              f"{g['n_rspan_mismatches']} differ. S per size from: "
              + ", ".join(f"{L:g}: `{os.path.relpath(src, 'studies/results/reproduction/rgg')}` (r step {st:g})"
                          for L, src, st in zip(g["sizes"], g["sources"], g["r_steps"])) + "."]
    return lines + block_exponents(fss)


def sweep_cpu_s(points):
    """{point: [CPU-s of each seed]} of the speed-accuracy sweep's finished runs (status ok, sample 0) of ``points``."""
    import speed_accuracy_config as cfg
    out = {}
    for r in cfg.load_records():
        if r.get("point") in points and r.get("status") == "ok" and r.get("sample", 0) == 0:
            out.setdefault(r["point"], []).append(float(r.get("cpu_s") or 0.0))
    return out


def validation_cost(cpu=None, L=30):
    """(configurations, CPU-hours, {point: mean CPU-s per seed}) of part 2's validation at ``L`` so far (``cpu``:
    :func:`sweep_cpu_s`'s)."""
    points = tuple(VALIDATIONS[L]["cpu_s"])
    cpu = sweep_cpu_s(points) if cpu is None else cpu
    val = {pt: cpu[pt] for pt in points if pt in cpu}
    return sum(map(len, val.values())), sum(map(sum, val.values())) / 3600.0, {pt: sum(c) / len(c) for pt, c in val.items()}


def validation_earlier_cost(cpu=None):
    """{point: (what, configurations, CPU-hours)} of :data:`VALIDATION_EARLIER` (``cpu``: :func:`sweep_cpu_s`'s)."""
    cpu = sweep_cpu_s(tuple(VALIDATION_EARLIER)) if cpu is None else cpu
    return {pt: (what, len(cpu[pt]), sum(cpu[pt]) / 3600.0) for pt, what in VALIDATION_EARLIER.items() if pt in cpu}


def _left_h(v, v_cost):
    """Estimated CPU-hours left of a validation (``v``: one of :func:`validations`' dicts; ``v_cost``: its
    :func:`validation_cost`): the seeds short of its counts at their point's measured mean, else its ``cpu_s``."""
    spec = validation_of(v)[1]
    rate = {pt: v_cost[2].get(pt, c) for pt, c in spec["cpu_s"].items()}
    return (max(0, spec["check"]["n_min"] - v["n"]) * rate[v["point"]]
            + max(0, spec["check"]["n_ref_min"] - v["n_ref"]) * rate[v["ref"]]) / 3600.0


def block_part5(s2, s3, s4, v_cost, earlier=None, s4_sizes=None, old=None):
    """CPU-hours per part, measured (``s*``: summaries; ``v_cost``: {L: :func:`validation_cost`} of part 2's
    validations, a row each that has run; ``earlier``: step 1's spent points; ``old``:
    :func:`reproduction_dem.superseded`, read when None), and the projection."""
    earlier = earlier or {}
    n_ear = sum(n for _, n, _ in earlier.values())
    h_ear = sum(h for _, _, h in earlier.values())
    cost = _read_json(os.path.join(RGG, "cost.json")) or {}
    p1 = sum(float(c.get("cpu_h", 0.0)) for c in cost.values())
    p2v = sum(c[1] for c in v_cost.values())
    def nh(s):   # (configurations, CPU-hours) of summaries ``s``
        return sum(a["n_configs"] for a in s.values()), sum(a["cpu_h"] for a in s.values())
    (n2, p2), (n3, p3h), (n4, p4h), (n4s, p4s) = nh(s2), nh(s3), nh(s4), nh(s4_sizes or {})
    import reproduction_chains as ch
    six = [r[0] for r in (ch.load(k) for k in ch.SYSTEMS) if r]
    n6, p6 = sum(len(m["cpu_s_jobs"]) for m in six), sum(sum(m["cpu_s_jobs"].values()) for m in six) / 3600.0
    old = reproduction_dem.superseded() if old is None else old   # :func:`reproduction_dem.superseded`'s rows
    n_old = sum(int(m.get("n_jobs_done") or 0) for *_, m, _ in old)
    h_old = sum(float(m.get("cpu_h") or 0.0) for *_, m, _ in old)
    val = []   # a row per validation that ran, step 1's spent points after its own
    for L, spec in sorted(VALIDATIONS.items()):
        n, h = v_cost.get(L, (0, 0.0))[:2]
        val += [f"| 2, step {spec['step']} | the L = {L} validation ({', '.join(reversed(spec['cpu_s']))}) | {n} | "
                f"{h:.2f} |"] if n else []
        val += [f"| 2, step {spec['step']} | table rows checked before the switch ({', '.join(earlier)}) | {n_ear} | "
                f"{h_ear:.2f} |"] if earlier and L == min(VALIDATIONS) else []
    lines = ["| part | what ran | configurations | CPU-hours (measured) |", "|---|---|---|---|",
             f"| 1 | RGG ensembles (r_span at L = {min(RGG_SIZES)}-{max(RGG_SIZES)}, and the S(r) ensembles) | "
             f"{sum(int(c.get('graphs', 0)) for c in cost.values())} graphs | {p1:.2f} |",
             *val,
             f"| 2, steps 2-3 | the FSS ensembles | {n2} | {p2:.2f} |",
             f"| 3 | iso2d at L = 20, one parameter changed; the FSS of r_c(mu) | {n3} | {p3h:.2f} |",
             f"| 4 | six anisotropic systems, small sizes | {n4} | {p4h:.2f} |",
             *([f"| 4, sizes | the anisotropic systems at larger sizes | {n4s} | {p4s:.2f} |"] if s4_sizes else []),
             *([f"| 6 | force chains: the first seeds of three ensembles made again | {n6} | {p6:.2f} |"] if n6 else []),
             *([f"| {', '.join(sorted({str(x[0]) for x in old}))} | records of an earlier protocol (superseded, "
                f"replaced) | {n_old} | {h_old:.2f} |"] if old else []),
             f"| all | | | {p1 + p2v + h_ear + p2 + p3h + p4h + p4s + p6 + h_old:.2f} |", "",
             "The publication's scale (projected from the measured throughput; a configuration is one single-core "
             "YADE job, so N cores run N at once and the wall time is at least the longest job):", "",
             "| part | design | configurations | CPU-hours | longest job | " + " | ".join(f"wall, {n} core{'s' if n > 1 else ''}" for n in CORES) + " |",
             "|---|---|---|---|---|" + "---|" * len(CORES)]
    for name, design, n, total, longest in _paper_designs():
        lines.append(f"| {name} | {design} | {n} | {total:,.0f} | {_fmt_h(longest)} | "
                     + " | ".join(_fmt_h(_wall_h(total, n, longest, c)) for c in CORES) + " |")
    lines += ["", "Per configuration (CPU-hours, `PAPER_CONFIG_H`): " + ", ".join(f"{k} {v:g}" for k, v in
                                                                               PAPER_CONFIG_H.items()) + "."]
    return lines


def dem_summaries():
    """The numbers of parts 2-4 from their stored records, once per report (dict)."""
    # one read of the sweep's records for the validations' points and the spent ones
    cpu = sweep_cpu_s(tuple(pt for spec in VALIDATIONS.values() for pt in spec["cpu_s"]) + tuple(VALIDATION_EARLIER))
    old = reproduction_dem.superseded()   # one read for the status table, part 3 and part 5
    return {"part2": compute_part2(), "part3": compute(systems=PART3_ALL), "superseded": old,
            "part3_old": superseded_kn(old), "part3_fss": compute_part3_fss(), "part4": compute(),
            "part4_sizes": compute(systems=SIZES4), "validations": validations(),
            "validation_cost": {L: validation_cost(cpu, L) for L in VALIDATIONS},
            "validation_earlier": validation_earlier_cost(cpu)}


def render_blocks(fss, dem=None):
    """{block name: its text with markers} from the fits ``fss`` and ``dem`` (default :func:`dem_summaries`)."""
    cost = _read_json(os.path.join(RGG, "cost.json")) or {}
    dem = dem or dem_summaries()
    out = {}
    for name, lines in (("status", block_status(cost, dem)),
                        ("part1-records", block_part1_records(fss, cost)), ("part1-fits", block_part1_fits(fss)),
                        ("part2", block_part2(dem["part2"], dem.get("validations"))), ("part3", block_part3(dem["part3"], dem["part3_fss"], dem["part2"][0], dem.get("part3_old"))),
                        ("part4", block_part4(dem["part4"])),
                        ("part4-sizes", block_part4_sizes(dem["part4"], dem["part4_sizes"], dem["part2"])[0]),
                        ("part4-noise", pointforce_noise.block_lines()
                         or ["Not run yet: `/usr/bin/python3 studies/pointforce_noise.py run`."]),
                        ("part5", block_part5(dem["part2"][0], dem["part3"], dem["part4"], dem["validation_cost"],
                                              dem.get("validation_earlier"), dem.get("part4_sizes"),
                                              dem.get("superseded"))),
                        ("part6", block_part6())):
        b, e = _marks(name)
        out[name] = "\n".join([b, *lines, e])
    return out


def report(check=False, doc=DOC):
    """Recompute fss.json (within ``reproduction_rgg.FSS_TOL``) and ``doc``'s blocks, write them and the figures
    (``check``: only compare); returns the names that differ(ed)."""
    import reproduction_rgg
    fss, fss_text = fit_rgg()
    fss_path = os.path.join(RGG, "fss.json")
    old = read_text(fss_path)
    changed = [] if old is not None and reproduction_rgg.same_fits(old, fss_text) else ["rgg/fss.json"]
    with open(doc) as f:
        text = f.read()
    new = text
    dem = dem_summaries()
    for name, block in render_blocks(fss, dem).items():
        b, e = _marks(name)
        if b not in new or e not in new:
            raise SystemExit(f"reproduction: {doc}: no block '{name}' (markers {b!r} ... {e!r})")
        new = replace_block(new, block, b, e)
    changed += [n for n in BLOCKS if _block(text, n) != _block(new, n)]
    if check:
        if new != text:
            diff = difflib.unified_diff(text.splitlines(), new.splitlines(), doc, "from the records", lineterm="")
            sys.stderr.write("\n".join(list(diff)[:60]) + "\n")
        return changed
    if "rgg/fss.json" in changed:
        atomic_write_text(fss_path, fss_text)
    if new != text:
        atomic_write_text(doc, new)
    reproduction_rgg.figures(fss)
    figures(summaries=dem["part4"])
    _, series, fits, nu2 = block_part4_sizes(dem["part4"], dem["part4_sizes"], dem["part2"])
    fss2 = dem["part2"][2]
    figure_sizes(series, fits, nu2, (fss2["r_c"], fss2["r_c_ci_boot"]) if fss2 and "r_c" in fss2 else None)
    figures_part2(*dem["part2"])
    figure_part3(dem["part3"], dem["part3_fss"], dem["part2"][0])
    return changed


def _block(text, name):
    b, e = _marks(name)
    return text[text.index(b):text.index(e)] if b in text and e in text else None


# ----------------------------------------------------------------------------- quick
def quick():
    """Make the first graphs of each stored size again and compare; then ``report --check``. Exit code."""
    ok = True
    for L, (count, clusters) in RGG_SIZES.items():
        if not rgg_done(L):
            print(f"quick: L = {L}: no stored records, skipped")
            continue
        k = min(QUICK_GRAPHS.get(L, 10), rgg_done(L))
        out = os.path.join(QUICK_DIR, f"L{L:g}")
        t0 = time.time()
        cpu, rc = _granperc(rgg_args(L, k, clusters, out))
        if rc != 0:
            print(f"quick: L = {L}: granperc rgg failed (exit {rc})")
            ok = False
            continue
        bad = compare_rspan(os.path.join(out, "rspan.csv"), os.path.join(rgg_dir(L), "rspan.csv"))
        n = len(read_rspan(os.path.join(out, "rspan.csv")))
        print(f"quick: L = {L}: {k} graphs made again ({time.time() - t0:.0f} s, {cpu:.0f} CPU s): "
              + ("all %d r_span rows equal to the stored ones" % n if not bad else f"{len(bad)} of {n} rows DIFFER"),
              *("   " + line for line in bad[:5]), sep="\n")
        ok = ok and not bad
    for check, todo in ((quick_s_fine, QUICK_S_FINE), (quick_part4, QUICK_PART4), (quick_chains, QUICK_CHAINS)):
        ok = all([check(scene, k) for scene, k in todo.items()]) and ok
    t0 = time.time()
    changed = report(check=True)
    print(f"quick: report blocks from the stored records ({time.time() - t0:.0f} s): "
          + ("identical to docs/reproduction.md" if not changed else f"DIFFER: {', '.join(changed)}"))
    ok = ok and not changed
    print("quick: " + ("PASSED" if ok else "FAILED"))
    return 0 if ok else 1


def quick_part4(scene, k):
    """A part 3 or 4 ``scene``: its first ``k`` configurations run again, True if their records equal the stored
    ones."""
    part = reproduction_dem.spec_of(scene)["part"]
    stored = os.path.join(RESULTS_OF[part], scene)
    if not os.path.exists(os.path.join(stored, "run.json")):
        print(f"quick: part {part} {scene}: no stored records, skipped")
        return True
    t0 = time.time()
    out = _run_again(scene, k)
    bad = compare_records(out, stored)
    n = len(record_rows(out))
    print(f"quick: part {part} {scene}: {k} configurations run again ({time.time() - t0:.0f} s): "
          + (f"all {n} states' records equal to the stored ones" if not bad else f"{len(bad)} of {n} DIFFER"),
          *("   " + line for line in bad[:5]), sep="\n")
    return not bad


def _run_again(scene, k):
    """The first ``k`` configurations of ``scene`` on a fresh campaign under :data:`QUICK_DIR` (else the last
    quick's records count as an earlier campaign's and nothing runs); the records directory."""
    cache = os.path.join(QUICK_DIR, "part4")
    shutil.rmtree(campaign_dir(scene, cache), ignore_errors=True)
    shutil.rmtree(os.path.join(QUICK_DIR, "part4-records", scene), ignore_errors=True)
    return reproduction_dem.run(scene, workers=2, count=k, cache=cache,
                                results=os.path.join(QUICK_DIR, "part4-records"))


def quick_chains(scene, k):
    """Part 6: True if the first ``k`` states of ``scene`` (:func:`quick_part4`'s campaign) give the stored chains.csv rows."""
    import reproduction_chains as ch
    stored = ch.load(scene)
    if stored is None:
        print(f"quick: part 6 {scene}: no stored records, skipped")
        return True
    camp = campaign_dir(scene, os.path.join(QUICK_DIR, "part4"))
    if len(ch._states(camp)) < k:
        _run_again(scene, k)
    root = os.path.join(QUICK_DIR, "chains")
    shutil.rmtree(os.path.join(root, scene), ignore_errors=True)
    ch.compare(scene, camp, "quick", regenerated=True, root=root)

    def rows(d):
        return {(r["seed"], r["state"]): {c: v for c, v in r.items() if c != "job"}
                for r in _read_csv(os.path.join(d, scene, "chains.csv"))}
    new, old = rows(root), rows(ch.RESULTS)
    bad = [key for key, row in new.items() if old.get(key) != row]
    print(f"quick: part 6 {scene}: {len(new)} states compared again: "
          + (f"all rows equal to the stored chains.csv" if not bad else f"{len(bad)} DIFFER (seed {bad[0][0]})"))
    return not bad


# ----------------------------------------------------------------------------- helpers
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    q = sub.add_parser("run", help="run the missing parts (resumable), then report")
    q.add_argument("--parts", default="1,2v,2,4,4s,3,2b,4t,1s",
                   help="comma-separated, in this order: 1 (RGG), 2v (part 2's validation), 2, 4, 4s (part 4's "
                        "size series, the 2D systems), 3, 2b (part 2 step 1b: the validation at L = 50, then L = 50 "
                        "once it passed), 4t (the size series of the 3D systems and shear2d), 1s (part 1's S(r) at "
                        "L >= 80) (default: all)")
    r = sub.add_parser("report", help="the generated blocks of docs/reproduction.md from the stored records")
    r.add_argument("--check", action="store_true", help="compare only; exit 1 when a block differs")
    sub.add_parser("quick", help="make a subset again and compare it with the stored records; report --check")
    a = ap.parse_args(argv)
    if a.cmd == "run":
        parts = [s for s in a.parts.split(",") if s]
        steps = {"1": run_rgg, "2v": run_part2_validation, "2": run_part2, "4": functools.partial(reproduction_dem.run_all, list(SYSTEMS)), "3": run_part3,
                 "4s": run_part4_sizes, "2b": run_part2_later, "4t": functools.partial(run_part4_sizes, which="rest"),
                 "1s": run_rgg_s}
        bad = [s for s in parts if s not in steps]
        if bad:
            ap.error(f"--parts: unknown part(s) {', '.join(bad)} (known: {', '.join(steps)})")
        failed = []
        for s in parts:
            failed += steps[s]() or []
        changed = report()
        print(f"report: {', '.join(changed) or 'unchanged'}")
        if failed:
            print(f"reproduction: {len(failed)} system(s) without records (the rest ran):\n  " + "\n  ".join(failed),
                  file=sys.stderr)
        return 1 if failed else 0
    if a.cmd == "report":
        changed = report(check=a.check)
        print(("differ: " if a.check else "rewritten: ") + ", ".join(changed) if changed else "report: unchanged")
        return 1 if (a.check and changed) else 0
    return quick()


if __name__ == "__main__":
    sys.exit(main())
