# -*- coding: utf-8 -*-
"""What the speed/accuracy sweep IS: its points (:data:`POINTS`, :func:`point_params`), the reference,
the fast protocols ``FAST_*`` and their table rows (:func:`fast_table_text`), the paths of its records
(:data:`RUNS`, :data:`SPEEDUP`, :data:`CACHE`) and their reader (:func:`load_records`).

Shared by the sweep (:mod:`speed_accuracy`) and its report (:mod:`speed_accuracy_report`), which import
this module and not each other. No YADE; importing it runs nothing. The choices: docs/speed-accuracy.md.
"""

from __future__ import annotations

import json
import math
import os
import sys

import numpy as np

from granperc.outputs import atomic_write_text, read_jsonl

HERE = os.path.dirname(os.path.abspath(__file__))
CACHE = os.path.join(HERE, "cache", "speed_accuracy")
RESULTS = os.path.join(HERE, "results", "speed_accuracy")
RUNS = os.path.join(RESULTS, "runs.jsonl")
SPEEDUP = os.path.join(RESULTS, "speedup.json")
#: the restart checkpoints of the sweep's unfinished jobs, carried to the next session (committed; `run` saves
#: them when it ends, ``granperc campaign checkpoints save`` while it runs; :mod:`granperc.campaign.carry`)
CARRIED = os.path.join(RESULTS, "checkpoints")

KN_PUB, GN_PUB = 1.336e5, 87.82
#: r grid of every record (SPEC: 101 points over [0, 1]).
R_GRID = np.round(np.linspace(0.0, 1.0, 101), 10)

#: Reference settings: the published protocol (SPEC sections 1-2) at L = 10, with the departures of
#: docs/speed-accuracy.md ("Design"): iso2d stops at KE < 1e-11 per LOAD-BEARING grain, holds on 500
#: time units and snapshots the all-grain thresholds; shear2d at I = 1e-3 with a ramp of 300 and five
#: states over the strain window (0.5, 1.0] after the ramp.
REFERENCE = {
    "iso2d": dict(L=10.0, kn=KN_PUB, gammaN=GN_PUB, dtDiv=50.0, tRamp=940.0, keStop=1e-11,
                  keGrains="bearing", keSnapshots="1e-7,1e-9,1e-11", keContinue=500.0, stressTol=0.01,
                  checkEvery=1000, reportDt=200.0, maxOverlap=0.05),
    "shear2d": dict(L=10, aspect=1.0, kn=KN_PUB, gammaN=GN_PUB, dtDiv=50.0, tRamp=300.0, inertial=1e-3,
                    window=1.0, nStates=5, checkEvery=1000, reportDt=200.0, maxOverlap=0.05),
}


def _kn(f):
    """Stiffness shortcut: k_n = f x published, gamma_n scaled by sqrt(f) (same restitution)."""
    return dict(kn=KN_PUB * f, gammaN=GN_PUB * math.sqrt(f))


#: The fast protocols and their rejected candidates: docs/speed-accuracy.md ("The fast protocols" and
#: the findings it comes from). FAST_ISO: every shortcut without an effect above the noise floor, combined.
FAST_ISO = dict(kn=KN_PUB * 0.3, gammaN=GN_PUB * math.sqrt(0.3), dtDiv=20.0, tRamp=100.0, keStop=1e-9,
                keGrains="bearing", keSnapshots="", vMax=0.5)
#: The first candidate, k_n x 0.1: its first wall contacts overlap by more than 5 % d_p from L = 20 up.
FAST_ISO_SOFT = dict(FAST_ISO, kn=KN_PUB * 0.1, gammaN=GN_PUB * math.sqrt(0.1))
#: The first table row for L >= 20: FAST_ISO with the ramp of 300 (the ramp of 100 moves Fbar_n(r) at L = 20).
FAST_ISO_L20 = dict(FAST_ISO, tRamp=300.0)
#: The iso2d table row: FAST_ISO_L20 with k_n x 0.5 (gamma_n x 0.5^(1/2)); FAST_ISO_L20 raises Z above the
#: noise floor at L = 30 (softer contacts' larger overlaps, ~1/k_n, close more near-contacts). Overlap
#: excess 1/0.5 - 1 = 1 against 1/0.3 - 1 = 2.3, at 0.5^(-1/2) / 0.3^(-1/2) = 1.29 times the steps.
FAST_ISO_KN05 = dict(FAST_ISO_L20, kn=KN_PUB * 0.5, gammaN=GN_PUB * math.sqrt(0.5))
FAST_SHEAR = dict(dtDiv=20.0, tRamp=100.0, inertial=1e-3, vMax=0.5)
#: The first shear candidates, k_n x 0.1 and x 0.3: a flow at fixed I then holds more (longer) contacts,
#: Z above the noise floor; the shear fast protocol keeps the published stiffness.
FAST_SHEAR_SOFT = dict(FAST_SHEAR, kn=KN_PUB * 0.1, gammaN=GN_PUB * math.sqrt(0.1))
FAST_SHEAR_03 = dict(FAST_SHEAR, kn=KN_PUB * 0.3, gammaN=GN_PUB * math.sqrt(0.3))

#: Sweep points: name -> (group, overrides of the reference, label). "ref" is the reference itself.
#: KE-threshold points of iso2d are snapshots of the reference runs (no run of their own).
POINTS = {
    "iso2d": {
        "ref": ("ref", {}, "reference"),
        "dt10": ("dt", dict(dtDiv=10.0), "dt = t_coll/10"),
        "dt20": ("dt", dict(dtDiv=20.0), "dt = t_coll/20"),
        "dt100": ("dt", dict(dtDiv=100.0), "dt = t_coll/100"),
        "kn0.1": ("kn", _kn(0.1), "k_n x 0.1"),
        "kn0.3": ("kn", _kn(0.3), "k_n x 0.3"),
        "ramp300": ("ramp", dict(tRamp=300.0), "ramp 300"),
        "ramp100": ("ramp", dict(tRamp=100.0), "ramp 100"),
        "ramp30": ("ramp", dict(tRamp=30.0), "ramp 30"),
        "ramp100cap": ("cap", dict(tRamp=100.0, vMax=0.5), "ramp 100, walls <= 0.5"),
        "ke1e-7": ("ke", None, "KE < 1e-7 (all grains)"),
        "ke1e-9": ("ke", None, "KE < 1e-9 (all grains)"),
        "ke1e-11": ("ke", None, "KE < 1e-11 (all grains)"),
        "keb1e-7": ("keb", None, "KE < 1e-7 (load-bearing)"),
        "keb1e-9": ("keb", None, "KE < 1e-9 (load-bearing)"),
        "fast": ("combo", FAST_ISO, "fast protocol"),
        "fast01": ("combo", FAST_ISO_SOFT, "fast, k_n x 0.1 (L = 10 only)"),
        "fastL20": ("size", dict(FAST_ISO, L=20.0), "fast, L = 20"),
        "fastL30": ("size", dict(FAST_ISO, L=30.0), "fast, L = 30"),
        "fastL50": ("size", dict(FAST_ISO, L=50.0), "fast, L = 50"),
        "refL20": ("size-ref", dict(L=20.0), "reference, L = 20"),
        # the fast protocol's parts one at a time at L = 20 (against refL20)
        "kn0.3L20": ("size-single", dict(_kn(0.3), L=20.0), "k_n x 0.3, L = 20"),
        "dt20L20": ("size-single", dict(dtDiv=20.0, L=20.0), "dt = t_coll/20, L = 20"),
        "ramp100capL20": ("size-single", dict(tRamp=100.0, vMax=0.5, L=20.0), "ramp 100, walls <= 0.5, L = 20"),
        "fast300L20": ("size", dict(FAST_ISO_L20, L=20.0), "fast with ramp 300, L = 20"),
        # the table row's protocol validated at L = 30 (issue 11, part 2); the reference runs (~50 CPU-minutes
        # each) write restart checkpoints every 100 time units, which an interrupted sweep continues
        "refL30": ("size-ref", dict(L=30.0, checkpointEvery=100.0), "reference, L = 30"),
        "fast300L30": ("size", dict(FAST_ISO_L20, L=30.0), "fast with ramp 300, L = 30 (the first table row)"),
        # the table row after fast300L30's Z flag (FAST_ISO_KN05), against refL30 and refL20
        "fast300kn05L30": ("size", dict(FAST_ISO_KN05, L=30.0), "fast with ramp 300, k_n x 0.5, L = 30"),
        "fast300kn05L20": ("size", dict(FAST_ISO_KN05, L=20.0), "fast with ramp 300, k_n x 0.5, L = 20 (the table row's protocol)"),
        # the table row checked again at L = 50 (issue 30, C; docs/reproduction.md, part 2 step 1b), against the
        # reference there (~4.4 CPU-hours each, estimated; restart checkpoints as refL30's)
        "fast300kn05L50": ("size", dict(FAST_ISO_KN05, L=50.0), "fast with ramp 300, k_n x 0.5, L = 50"),
        "refL50": ("size-ref", dict(L=50.0, checkpointEvery=100.0), "reference, L = 50"),
        "many": ("ensemble", dict(FAST_ISO), "fast protocol, many seeds (item 5)"),
    },
    "shear2d": {
        "ref": ("ref", {}, "reference"),
        "dt10": ("dt", dict(dtDiv=10.0), "dt = t_coll/10"),
        "dt20": ("dt", dict(dtDiv=20.0), "dt = t_coll/20"),
        "dt100": ("dt", dict(dtDiv=100.0), "dt = t_coll/100"),
        "kn0.1": ("kn", _kn(0.1), "k_n x 0.1"),
        "kn0.3": ("kn", _kn(0.3), "k_n x 0.3"),
        "ramp940": ("ramp", dict(tRamp=940.0), "ramp 940"),
        "ramp100": ("ramp", dict(tRamp=100.0), "ramp 100"),
        "ramp30": ("ramp", dict(tRamp=30.0), "ramp 30"),
        "I1e-2": ("inertial", dict(inertial=1e-2), "I = 1e-2"),
        "I3e-2": ("inertial", dict(inertial=3e-2), "I = 3e-2"),
        "fast": ("combo", FAST_SHEAR, "fast protocol"),
        "fast01": ("combo", FAST_SHEAR_SOFT, "fast, k_n x 0.1"),
        "fast03": ("combo", FAST_SHEAR_03, "fast, k_n x 0.3"),
        "fastL20": ("size", dict(FAST_SHEAR, L=20), "fast, L = 20"),
        "fastL30": ("size", dict(FAST_SHEAR, L=30), "fast, L = 30"),
        "refL20": ("size-ref", dict(L=20), "reference, L = 20"),
    },
}

#: Snapshot points of the iso2d reference runs: point -> file suffix.
SNAPSHOTS = {"ke1e-7": "-ke1e-07", "ke1e-9": "-ke1e-09", "ke1e-11": "-ke1e-11",
             "keb1e-7": "-keb1e-07", "keb1e-9": "-keb1e-09"}


# ----------------------------------------------------------------------------- parameters of a job
def point_params(scene, point, **override):
    """Full scene-table parameters (before seed/outdir) of a sweep point (``override``: e.g. another L,
    applied before the derived parameters: shear wall speed, strain window, check period, tMax)."""
    group, over, _ = POINTS[scene][point]
    p = dict(REFERENCE[scene])
    p.update(over or {})
    p.update(override)
    if scene == "iso2d":
        p["tMax"] = p["tRamp"] + (3000.0 if p["keStop"] < 1e-10 else 1500.0)
        if point != "ref":
            p["keSnapshots"], p["keContinue"] = "", 0.0
    scale = math.sqrt(KN_PUB / p["kn"]) * 50.0 / p["dtDiv"]   # dt relative to the reference dt (t_coll ~ kn^-1/2)
    p["checkEvery"] = max(20, int(round(REFERENCE[scene]["checkEvery"] / scale)))
    if scene == "shear2d":
        gap = p["L"] * p["aspect"]
        gdot = p.pop("inertial") * math.sqrt(0.75 / (4.0 / math.pi))   # I = gammadot sqrt(rho/P), sigma = 0.75
        p["Vw"] = gdot * gap / 2.0
        s_ramp = gdot * p["tRamp"]
        window = p.pop("window")
        p["strainSteady"] = round(s_ramp + 0.5 * window, 6)   # nStates states over (ramp + w/2, ramp + w]
        p["strainEnd"] = round(s_ramp + window, 6)
        p["tMax"] = 3.0 * (p["tRamp"] + window / gdot)
    return p


# ----------------------------------------------------------------------------- records
def load_records(path=None):
    """All records of runs.jsonl (``path``, default :data:`RUNS`; list of dicts); [] when absent."""
    path = path or RUNS
    rows, torn = read_jsonl(path)   # torn: lines cut by a kill during their write
    out = {}
    for k, r in rows:
        try:   # one record per (scene, point, seed, sample, parameters): the last wins
            key = (r["scene"], r["point"], r["seed"], r.get("sample", 0), r["status"] == "ok",
                   json.dumps(r.get("params"), sort_keys=True))
        except (KeyError, TypeError):
            torn.append(k)  # not a record
            continue
        out.pop(key, None)
        out[key] = r
    torn.sort()
    if torn:
        sys.stderr.write(f"speed_accuracy: warning: {path}: skipped {len(torn)} unreadable line(s) "
                         f"(line {', '.join(map(str, torn[:5]))}{', ...' if len(torn) > 5 else ''}: a torn write "
                         "or not a record); the rest is used\n")
    return list(out.values())


def current(records, params_of=None):
    """The records of ``records`` whose point still exists and has the parameters they were run with (a
    point whose parameters changed since, or that was dropped, leaves its older records out).
    ``params_of``: the points' parameters (default :func:`point_params`)."""
    params_of = params_of or point_params
    return [r for r in records if r["scene"] in POINTS and r["job_point"] in POINTS[r["scene"]]
            and r.get("params") == params_of(r["scene"], r["job_point"])]


# ----------------------------------------------------------------------------- the fast-protocol tables
FAST_TABLE_L = {"iso2d": 20.0, "shear2d": 20}
#: The sweep point whose protocol each table row carries (iso2d: the one measured at the table's L).
FAST_TABLE_POINT = {"iso2d": "fast300kn05L20", "shear2d": "fast"}
FAST_TABLE_SOURCE = {"iso2d": "FAST_ISO_KN05", "shear2d": "FAST_SHEAR"}
FAST_TABLE_SEEDS = 10


def fast_table_text(scene):
    """Text of scenarios/SCENE-fast.table: the fast protocol (:data:`FAST_ISO_KN05` / :data:`FAST_SHEAR`,
    the point :data:`FAST_TABLE_POINT`) at L = 20 for seeds 1..10, every parameter written out (the table
    is what users run)."""
    p = point_params(scene, FAST_TABLE_POINT[scene], L=FAST_TABLE_L[scene])
    p["reportDt"] = 20.0
    names = list(p) + ["seed", "outdir"]
    head = (f"# The FAST protocol of docs/speed-accuracy.md for {scene} (generated by "
            f"`studies/speed_accuracy.py report` from speed_accuracy.{FAST_TABLE_SOURCE[scene]};\n"
            f"# do not edit by hand). Agreement with the published protocol and the measured speed-up: "
            f"docs/speed-accuracy.md.\n# Run: yade-batch -j2 scenarios/{scene}-fast.table scenarios/{scene}.py\n")
    rows = [" ".join([f"{scene}-fast-L{p['L']:g}-s{seed}"]
                     + [repr(v).replace(" ", "") for v in dict(p, seed=seed, outdir=f"out/{scene}-fast").values()])
            for seed in range(1, FAST_TABLE_SEEDS + 1)]
    return head + "description " + " ".join(names) + "\n" + "\n".join(rows) + "\n"


def write_fast_tables(table_dir):
    """Write scenarios/SCENE-fast.table (:func:`fast_table_text`) of every scene into ``table_dir``:
    the paths written."""
    return [atomic_write_text(os.path.join(table_dir, f"{scene}-fast.table"), fast_table_text(scene))
            for scene in POINTS]
