# -*- coding: utf-8 -*-
"""The DEM parts of the reproduction (issue 11, docs/reproduction.md): one pipeline for part 2 (the 2D
isotropic FSS, :data:`PART2`), part 3 (iso2d with one parameter changed, :data:`PART3`, and the FSS of
r_c(mu), :data:`PART3_FSS` / :data:`MU_FSS`) and part 4 (the anisotropic systems, :data:`SYSTEMS`).

For each system a campaign of seeds of one protocol (``granperc campaign run``, resumable; :data:`N_CONFIG`
unless the system says ``n``), its per-state analysis (exact percolation and the cluster curves, every
directed contact a seed), then, per configuration:

* Fbar_n(r) (SPEC section 4; pointforce2d with the Delta F_n > 0 weighting; exact: every directed contact
  a seed and every spanning cluster searched in full), whose maximum over r
  estimates the critical linearity of an anisotropic system (Krishnaraj & Nott, PRL 124, 198002 (2020),
  Fig. 3): r* of the mean curve with a bootstrap interval over configurations
  (:func:`granperc.stats.fss.peak_linearity`; the several steady-state states of one sheared run are one group);
* P_cl(theta, r*) of the 2D systems (:class:`granperc.analysis.clusters.SeededClusters` at r*);
* theta(z) and sigma_yz(z) of the silos and the column at r* (:class:`granperc.analysis.profiles.WallProfiles`);
* the packing: solid fraction and Z with rattlers excluded (:class:`granperc.analysis.packing.PackingStats`);
* part 2: the S sums, R_g(r), N(r)/N_T and force percolation (the largest spanning cut, r_m(F));
* the box (parts 2, 3): p_contact, the network's share of the wall stress (corner-jammed states, p_contact
  < 0.5, are left out when the records are read: :func:`load`).

Stored (the records, small): ``studies/results/reproduction/part<N>/<system>/`` ``configs.csv`` (one row
per state: job, seed, grains, contacts, r_span, phi, Z; part 2: F_span; the box: p_contact), ``fbar.csv``
(Fbar_n(r) per state; part 2 also ``s_num.csv``, ``s_den.csv``, ``rg.csv``, ``n.csv``, ``r_m.csv``), ``pcl.csv``
(P_cl(theta, r*) per state, 2D), ``profiles.csv`` (theta and sigma_yz per state and bin: silos and
column), ``run.json`` (protocol, analysis settings, CPU seconds per job from the campaign's ledger).
:func:`compute` turns the stored records into the numbers of the report; :func:`figures` into its PNGs.

    /usr/bin/python3 studies/reproduction_dem.py run [--part 2|3|4] [--systems a,b] [--workers 2] [--count n]
    /usr/bin/python3 studies/reproduction_dem.py records [--systems ...]   # records of finished campaigns
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
for _p in (HERE, REPO):
    if _p not in sys.path:
        sys.path.insert(0, _p)

import numpy as np  # noqa: E402

from granperc.outputs import read_json as _read_json, write_json as _write_json  # noqa: E402
from granperc.stats.fits import weighted_fit  # noqa: E402
from granperc.analysis.ensemble import mean_se  # noqa: E402
from granperc.stats.fss import group_means, peak_linearity, percolation_probability, plateau_peak  # noqa: E402

PY = "/usr/bin/python3"
RESULTS = os.path.join(HERE, "results", "reproduction", "part4")
CACHE = os.path.join(HERE, "cache", "reproduction", "part4")
#: Where each part's records and campaigns live.
RESULTS_OF = {2: os.path.join(HERE, "results", "reproduction", "part2"),
              3: os.path.join(HERE, "results", "reproduction", "part3"), 4: RESULTS}
CACHE_OF = {2: os.path.join(HERE, "cache", "reproduction", "part2"),
            3: os.path.join(HERE, "cache", "reproduction", "part3"), 4: CACHE}
#: The force cuts of the force percolation (units of <F_n>; part 2).
F_GRID = np.round(np.linspace(0.0, 3.0, 61), 10)
FIGURES = os.path.join(REPO, "docs", "figures")
N_CONFIG = 30
N_BOOT = 1000
#: The version of what :func:`records` writes (run.json's ``records_version``): records of the same version,
#: protocol and done jobs are current and not made again; change it when :func:`records` changes.
RECORDS_VERSION = 2
#: Part 2: the standard error of r_c_eff each size must reach (the issue), and the most a size's campaign may
#: grow beyond its planned configurations to reach it (:func:`configurations_needed`): three times, since
#: the plan's sd(r_span) came from 10-20 seeds of the sweep (L = 20 measured 0.058 on its first 30
#: configurations against the plan's 0.032: 136 configurations for 52 planned).
SE_TARGET = 0.005
SE_GROW_MAX = 3.0
BOOT_SEED = 11


def _shear2d_fast_L10():
    import speed_accuracy_config as cfg
    return cfg.point_params("shear2d", "fast")


#: Part 4: system -> protocol. ``scene``: the script scenarios/SCENE.py; ``params``: the table's parameters
#: besides the seed (a callable: computed when the table is written); ``weight``: the contact force of the
#: analysis; ``profiles``: the wall-profile bin width (silos and column) or None; ``what``: the report's
#: description; ``part``: the part of the report.
SYSTEMS = {
    "uniaxial2d": dict(params={}, weight="fn", dim=2, profiles=None,
                       what="uniaxial compression 2D, L = 20 (small default: ramp 100, KE/grain 1e-6)"),
    "shear2d": dict(params=_shear2d_fast_L10, weight="fn", dim=2, profiles=None,
                    what="plane shear 2D, L = 10, the validated fast protocol (docs/speed-accuracy.md, I = 1e-3), "
                         "5 steady-state states per run"),
    "silo2d": dict(params={}, weight="fn", dim=2, profiles=2.0,
                   what="silo 2D, 2W = 10, H = 20 (small default, KE/grain 1e-6)"),
    "silo3d": dict(params={}, weight="fn", dim=3, profiles=2.0,
                   what="silo 3D, 2W = 6, L = 6, H = 12 (small default)"),
    "column3d": dict(params={}, weight="fn", dim=3, profiles=2.0,
                     what="sheared column 3D, 2W = 6, D = 6, H = 12 (small default, 3 states at strain 1-2 in "
                          "steady state; profiles along the stationary wall)"),
    "pointforce2d": dict(params={}, weight="dfn", dim=2, profiles=None,
                         what="point force 2D, 2W = 20, H = 10 (small default), Delta F_n > 0 weighting"),
}
#: The campaign's per-state analysis: every directed contact a seed (small systems: no seed sampling noise).
ANALYSIS = ["--seed-fraction", "all"]


def _iso2d_row_L20(L=20.0, **over):
    """The iso2d table row's protocol (part 2's, speed-accuracy point
    ``speed_accuracy_config.FAST_TABLE_POINT["iso2d"]``) at size ``L`` (default 20) with the parameters
    ``over`` changed."""
    def params():
        import speed_accuracy_config as cfg
        p = cfg.point_params("iso2d", cfg.FAST_TABLE_POINT["iso2d"], L=float(L))
        if "kn_factor" in over:
            f = over["kn_factor"]
            p["kn"], p["gammaN"] = p["kn"] * f, p["gammaN"] * f ** 0.5   # the restitution kept
            # dt ~ t_coll ~ kn^-1/2: the stage runner's period in steps follows, as point_params does
            p["checkEvery"] = max(20, int(round(p["checkEvery"] / f ** 0.5)))
        p.update({k: v for k, v in over.items() if k != "kn_factor"})
        return p
    return params


def _shear2d_fast(L):
    def params():
        import speed_accuracy_config as cfg
        return cfg.point_params("shear2d", "fast", L=L)
    return params


#: Part 4's size series (issue 30, A): each anisotropic system at larger sizes with its geometry's shape kept
#: (a silo's fill height H = 2 x 2W, the point-force bed's 2W = 2 H, uniaxial compression's aspect 1, the 3D
#: systems' cross-section and fill ratio; shear2d on the validated fast protocol at the same inertial number:
#: the wall speed follows the gap). The smallest size of each series is the part 4 system itself
#: (:data:`SYSTEMS`); ``series`` names it, ``size`` is the linear size the fits of r*(L) use (2W for the
#: silos, the bed and the column, L for the boxes). ``tMax`` (a failure cutoff only: it changes no state)
#: grows with the fill. These systems, like those of :data:`SYSTEMS`, grow until the 95 % bootstrap interval
#: of r* is at most +-:data:`PEAK_HW_TARGET` (:func:`configurations_needed`; ``n`` is the first campaign's size).
SIZES4 = {
    "silo2d-W20": dict(series="silo2d", size=20, n=30, params=dict(width=20.0, height=40.0, tMax=4000.0),
                       what="silo 2D, 2W = 20, H = 40 (KE/grain 1e-6)"),
    "silo2d-W40": dict(series="silo2d", size=40, n=20, params=dict(width=40.0, height=80.0, tMax=8000.0),
                       what="silo 2D, 2W = 40, H = 80 (KE/grain 1e-6)"),
    "pointforce2d-W40": dict(series="pointforce2d", size=40, n=30, params=dict(W2=40.0, H=20.0, tMax=1000.0),
                             what="point force 2D, 2W = 40, H = 20, Delta F_n > 0 weighting"),
    "pointforce2d-W80": dict(series="pointforce2d", size=80, n=20, params=dict(W2=80.0, H=40.0, tMax=2000.0),
                             what="point force 2D, 2W = 80, H = 40, Delta F_n > 0 weighting"),
    # uniaxial compression stops on the LOAD-BEARING grains' KE at every size of its series: from L = 30 on,
    # spinning rattlers (no contact to slow them) kept the all-grain KE above 1e-6 to tMax in 3 of 19 seeds
    # (2026-12-24, superseded/uniaxial2d-L30-*), so the series runs L = 20 again with the same criterion
    "uniaxial2d-L20": dict(series="uniaxial2d", size=20, n=30, params=dict(L=20, keGrains="bearing", tMax=800.0),
                           what="uniaxial compression 2D, L = 20 (ramp 100, load-bearing KE/grain 1e-6)"),
    "uniaxial2d-L30": dict(series="uniaxial2d", size=30, n=30, params=dict(L=30, keGrains="bearing", tMax=800.0),
                           what="uniaxial compression 2D, L = 30 (ramp 100, load-bearing KE/grain 1e-6)"),
    "uniaxial2d-L40": dict(series="uniaxial2d", size=40, n=20, params=dict(L=40, keGrains="bearing", tMax=800.0),
                           what="uniaxial compression 2D, L = 40 (ramp 100, load-bearing KE/grain 1e-6)"),
    "silo3d-W12": dict(series="silo3d", size=12, n=20, params=dict(width=12.0, length=12.0, height=24.0, tMax=4000.0),
                       what="silo 3D, 2W = 12, L = 12, H = 24"),
    "column3d-W12": dict(series="column3d", size=12, n=20, params=dict(width=12.0, length=12.0, height=24.0),
                         what="sheared column 3D, 2W = 12, D = 12, H = 24 (3 states at strain 1-2)"),
    "shear2d-L20": dict(series="shear2d", size=20, n=30, params=_shear2d_fast(20),
                        what="plane shear 2D, L = 20, the validated fast protocol at I = 1e-3, 5 steady-state states"),
}
#: The half-width of r*'s 95 % bootstrap interval a size-series system grows to (issue 30: +-0.02), and the
#: most it grows beyond its first ``n`` (:func:`configurations_needed`).
PEAK_HW_TARGET = 0.02
PEAK_GROW_MAX = 3.0
#: The linear size of each part 4 system at its small default (the first of its size series).
SIZE_OF = {"uniaxial2d": 20, "shear2d": 10, "silo2d": 10, "silo3d": 6, "column3d": 6, "pointforce2d": 20}
for _name, _s in SIZES4.items():
    _b = SYSTEMS[_s["series"]]
    _s.update(scene=_b.get("scene", _s["series"]), weight=_b["weight"], dim=_b["dim"], profiles=_b["profiles"], part=4,
              peak_grow=True)


#: Part 3: iso2d at L = 20 with one parameter of the table row's protocol changed (the baseline,
#: sigma = 2.45, mu = 0.5, the row's k_n, is part 2's L = 20 ensemble).
PART3 = {
    "sigma0.8": dict(params=_iso2d_row_L20(sigma=0.8), what="sigma = 0.8"),
    "sigma7.5": dict(params=_iso2d_row_L20(sigma=7.5), what="sigma = 7.5"),
    "mu0.1": dict(params=_iso2d_row_L20(mu=0.1), what="mu = 0.1"),
    "mu0.3": dict(params=_iso2d_row_L20(mu=0.3), what="mu = 0.3"),
    "mu1.0": dict(params=_iso2d_row_L20(mu=1.0), what="mu = 1.0"),
    "kn0.3": dict(params=_iso2d_row_L20(kn_factor=0.3), what="k_n x 0.3, gamma_n x 0.3^(1/2)", cost=0.3 ** 0.5,
                  n=100),
    "kn3": dict(params=_iso2d_row_L20(kn_factor=3.0), what="k_n x 3, gamma_n x 3^(1/2)", cost=3.0 ** 0.5, n=100),
    "kn10": dict(params=_iso2d_row_L20(kn_factor=10.0), what="k_n x 10, gamma_n x 10^(1/2)", cost=10.0 ** 0.5,
                 n=100),
}
def _iso2d_published_L20(kn_pub_factor):
    """The published protocol at L = 20 (speed-accuracy point ``refL20``: dt = t_coll/50, ramp 940,
    load-bearing KE < 1e-11, restart checkpoints every 100 time units) with k_n = ``kn_pub_factor`` x the
    published and gamma_n x its square root; without the reference's KE snapshots after the final state (the
    final state is the same)."""
    def params():
        import speed_accuracy_config as cfg
        p = cfg.point_params("iso2d", "refL20", **cfg._kn(kn_pub_factor))
        p.update(keSnapshots="", keContinue=0.0)
        return p
    return params


#: The measured cost of the published protocol at L = 20 against the table row's (speed-accuracy records:
#: refL20 1139 CPU-s, fast300kn05L20 138 CPU-s per seed), for the estimate of the check below.
PUBLISHED_L20_COST = 1139.3 / 138.4
#: The stiffness test's check with the published protocol (issue 30, B: if r_c_eff falls with k_n in the fast
#: protocol's ensembles, the same end points with the published protocol, at least 10 seeds each).
PART3.update({
    "kn0.3-pub": dict(params=_iso2d_published_L20(0.15), n=10, cost=PUBLISHED_L20_COST * 0.15 ** 0.5 / 0.5 ** 0.5,
                      what="the published protocol (dt = t_coll/50, ramp 940, load-bearing KE < 1e-11), k_n x 0.15 "
                           "of the published, gamma_n x 0.15^(1/2)"),
    "kn3-pub": dict(params=_iso2d_published_L20(1.5), n=10, cost=PUBLISHED_L20_COST * 1.5 ** 0.5 / 0.5 ** 0.5,
                    what="the published protocol (dt = t_coll/50, ramp 940, load-bearing KE < 1e-11), k_n x 1.5 "
                         "of the published, gamma_n x 1.5^(1/2)"),
})
#: The stiffness test (issue 30, B): the L = 20 ensembles at four k_n, as (the table row's k_n factor, the
#: factor of the published k_n: the row has 0.5 x the published k_n), the baseline part 2's L = 20. At least
#: 100 packings each (the baseline has 131), gamma_n x f^(1/2) (the normal restitution kept).
KN_SERIES = {"kn0.3": 0.3, "iso2d-L20": 1.0, "kn3": 3.0, "kn10": 10.0}
KN_ROW_OF_PUBLISHED = 0.5
#: The published protocol's check of the stiffness trend: its system -> the fast protocol's at the same k_n.
KN_PUBLISHED_CHECK = {"kn0.3-pub": "kn0.3", "kn3-pub": "kn3"}
for _s in SYSTEMS.values():
    # each part 4 system grows until r*'s interval is +-PEAK_HW_TARGET (issue 30: at every size of its series)
    _s.setdefault("part", 4)
    _s.setdefault("peak_grow", True)
for _name, _s in SYSTEMS.items():
    _s.setdefault("scene", _name)
for _s in PART3.values():
    _s.update(scene="iso2d", weight="fn", dim=2, profiles=None, part=3, jam=True)
    _s["what"] = "iso2d, L = 20, " + ("" if _s["what"].startswith("the published") else "table row's protocol, ") \
        + _s["what"]


#: Part 2: L -> configurations of the 2D isotropic FSS (docs/reproduction.md, part 2: a standard error of
#: r_c_eff <= 0.005, i.e. (sd(r_span) / 0.005)^2 and at least 50, sd from the sweep's records).
PART2_SIZES = {10: 354, 20: 52, 30: 52, 40: 50}
PART2 = {f"iso2d-L{L}": dict(params=_iso2d_row_L20(L=float(L)), scene="iso2d", weight="fn", dim=2, profiles=None,
                             part=2, n=n, L=L, extra=True, pcl=False, jam=True,
                             what=f"iso2d, L = {L}, the table row's protocol (speed-accuracy point fast300kn05L20)")
         for L, n in PART2_SIZES.items()}


#: Part 3's FSS of r_c at L = 10, 20 and 30 for three friction coefficients: mu -> {L: system}. mu = 0.5 is
#: part 2's ensembles; L = 20 of mu = 0.1 and 1.0 are the part 3 variants; the others are
#: :data:`PART3_FSS`, with configurations for a standard error of r_c_eff of about 0.01 per size
#: ((sd(r_span) / 0.01)^2 with part 2's sd: 0.094 at L = 10, 0.036 at L = 30; at least 30).
PART3_FSS_N = {10: 90, 30: 30}
MU_FSS = {mu: {10: f"mu{mu}-L10", 20: f"mu{mu}", 30: f"mu{mu}-L30"} for mu in (0.1, 1.0)}
MU_FSS[0.5] = {10: "iso2d-L10", 20: "iso2d-L20", 30: "iso2d-L30"}
MU_FSS = dict(sorted(MU_FSS.items()))
PART3_FSS = {f"mu{mu}-L{L}": dict(params=_iso2d_row_L20(L=float(L), mu=mu), scene="iso2d", weight="fn", dim=2,
                                  profiles=None, part=3, n=n, L=L, pcl=False, jam=True,
                                  what=f"iso2d, L = {L}, table row's protocol, mu = {mu}")
             for mu in (0.1, 1.0) for L, n in PART3_FSS_N.items()}
#: Every campaign of part 3: the variants, then the FSS sizes.
PART3_ALL = {**PART3, **PART3_FSS}


#: CPU-seconds per configuration of the table row's protocol at L before a campaign at that L has run
#: (docs/reproduction.md, part 2's plan: measured in the speed-accuracy sweep at L = 20 and 30, points
#: fast300kn05L20 and fast300kn05L30; L = 10 the old row's 37 CPU-s x 1.29 (its steps with k_n x 0.5 in place
#: of 0.3), L = 40 interpolated as 30 -> 40 of the old row, x 1.78); the estimate of what is left to run
#: (:func:`cpu_s_per_config`).
PLAN_CPU_S = {10: 48.0, 20: 138.0, 30: 296.0, 40: 527.0}


def cpu_s_per_config(name, meta_of=None):
    """CPU-seconds per configuration of system ``name`` for the estimate of what is left to run: its own
    measured mean when jobs of it have run, else the measured mean of part 2's size at its L, else
    :data:`PLAN_CPU_S`; times the spec's ``cost`` factor (k_n x f: the time step ~ f^(-1/2), so the steps
    ~ f^(1/2)). ``meta_of(name)``: a system's run.json dict (default :func:`load_meta`); None when neither
    is known (part 4's systems)."""
    meta_of = meta_of or load_meta
    spec = spec_of(name)

    def measured(n):
        m = meta_of(n) or {}
        k = int(m.get("n_jobs_done") or 0)
        return float(m["cpu_h"]) * 3600.0 / k if k and m.get("cpu_h") else None

    own = measured(name)
    if own is not None:
        return own
    if spec.get("series"):
        # a size series: the largest measured smaller member's cost, times (size ratio)^(dim + 1) (grains ~
        # size^dim, settling or filling time ~ size), shear2d's ^2 (the same strain window at the same shear
        # rate: time fixed)
        members = [(SIZE_OF[spec["series"]], spec["series"])] + [
            (o["size"], k) for k, o in SIZES4.items() if o["series"] == spec["series"] and o["size"] < spec["size"]]
        if spec["size"] == SIZE_OF[spec["series"]]:   # the small default's size again: its own measured cost
            members = [(spec["size"], spec["series"])]
            known = [(sz, measured(k)) for sz, k in members if measured(k) is not None]
            return known[0][1] if known else None
        known = [(sz, measured(k)) for sz, k in sorted(members) if measured(k) is not None]
        if not known:
            return None
        sz, c = known[-1]
        return c * (spec["size"] / sz) ** (2 if spec["series"] == "shear2d" else spec["dim"] + 1)
    if spec["scene"] != "iso2d":
        return None
    L = int(spec.get("L", 20))
    base = measured(f"iso2d-L{L}") if f"iso2d-L{L}" in PART2 else None
    return (base if base is not None else PLAN_CPU_S[L]) * spec.get("cost", 1.0)


def spec_of(name):
    """The protocol of a part 2 size, a part 3 variant or FSS size, or a part 4 system."""
    for group in (SYSTEMS, SIZES4, PART3, PART3_FSS, PART2):
        if name in group:
            return group[name]
    raise SystemExit(f"reproduction: unknown system {name!r} (part 2: {', '.join(PART2)}; part 3: "
                     f"{', '.join(PART3_ALL)}; part 4: {', '.join(SYSTEMS)}; its size series: {', '.join(SIZES4)})")


def params_of(name):
    p = spec_of(name)["params"]
    return dict(p() if callable(p) else p)


def table(name, n, cache=CACHE, skip=()):
    """The yade-batch table of system ``name``: seeds 1..n of its protocol but those in ``skip`` (seeds whose
    records are kept from a campaign no longer cached: :func:`carried`), under ``cache``, rewritten only
    when its text changes. Returns its path."""
    spec = spec_of(name)
    p = params_of(name)
    names = list(p) + ["seed"]
    skip = {int(s) for s in skip}
    seeds = [s for s in range(1, n + 1) if s not in skip]
    rows = [" ".join([f"{name}-p{spec['part']}-s{seed}"] + [repr(dict(p, seed=seed)[k]).replace(" ", "") for k in names])
            for seed in seeds]
    which = f"seeds 1-{n}" + (f" but the {n - len(seeds)} recorded earlier" if len(seeds) < n else "")
    text = (f"# Reproduction part {spec['part']} (studies/reproduction_dem.py): {name}, {which}: "
            f"{spec['what']}\ndescription " + " ".join(names) + "\n" + "\n".join(rows) + "\n")
    path = os.path.join(cache, "tables", f"{name}.table")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    try:
        with open(path) as f:
            if f.read() == text:
                return path
    except OSError:
        pass
    with open(path + ".tmp", "w") as f:
        f.write(text)
    os.replace(path + ".tmp", path)
    return path


def campaign_dir(scene, root=CACHE):
    return os.path.join(root, scene)


def configurations_needed(scene, rec):
    """Configurations a box system (``jam``: parts 2, 3) runs to, from its records ``rec``.

    A part 2 size: (sd(r_span) / :data:`SE_TARGET`)^2 percolating packings, the issue's standard error of
    r_c_eff, plus the configurations that are not (never percolating, corner-jammed), at least the planned
    ``n``. A part 3 system: its planned ``n`` packings, so ``n`` plus its corner-jammed states (left out as
    not packings at sigma; a never percolating packing counts, for P(r)). At most :data:`SE_GROW_MAX` times
    the plan. A size-series system of part 4 (``peak_grow``: :data:`SIZES4`): n (hw / :data:`PEAK_HW_TARGET`)^2
    for the half-width hw of r*'s 95 % bootstrap interval over its n configurations (:func:`peak_interval`),
    at most :data:`PEAK_GROW_MAX` times the plan. Another system: its planned ``n``. Cost: O(configurations);
    the size series' rule a bootstrap of :data:`N_BOOT` resamples."""
    spec = spec_of(scene)
    n0 = spec.get("n", N_CONFIG)
    if spec.get("peak_grow"):
        n, hw = peak_interval(rec)
        if n < 2 or not np.isfinite(hw) or hw <= PEAK_HW_TARGET:
            return max(n0, n)
        return int(min(max(n0, int(np.ceil(n * (hw / PEAK_HW_TARGET) ** 2))), int(PEAK_GROW_MAX * n0)))
    if not spec.get("jam"):
        return n0
    if spec["part"] == 2:
        rs = np.array([float(c["r_span"]) for c in rec["configs"]])
        ok = rs[np.isfinite(rs)]
        if len(ok) < 2:
            return n0
        need = (int(np.ceil((np.std(ok, ddof=1) / SE_TARGET) ** 2)) + int(np.sum(~np.isfinite(rs)))
                + len(rec["jammed"]))
    else:
        need = n0 + len(rec["jammed"])
    return int(min(max(n0, need), int(SE_GROW_MAX * n0)))


def peak_interval(rec, n_boot=N_BOOT):
    """(configurations, half-width of the 95 % bootstrap interval of r* = argmax Fbar_n) of records ``rec``
    (:func:`granperc.stats.fss.peak_linearity`, seeded as the report's)."""
    pk = peak_linearity(rec["r"], rec["fbar"], groups=rec["groups"], n_boot=n_boot, seed=BOOT_SEED)
    lo, hi = pk["ci"]
    return int(pk["n_groups"]), 0.5 * (float(hi) - float(lo))


def run(scene, workers=2, count=None, cache=None, results=None):
    """The campaign of system ``scene`` (resumable), then its records. Returns the records directory.
    ``cache``, ``results``: the roots of the campaign and of the records (default: the part's). A box system
    (parts 2, 3) whose records fall short of :func:`configurations_needed` (a part 2 size's standard error,
    the packings a corner-jammed state left out) grows to it (seeds n+1, ...: the done jobs stay) and runs
    again, until its records reach it or the cap, unless ``count`` caps it."""
    spec = spec_of(scene)
    n = min(spec.get("n", N_CONFIG), count or spec.get("n", N_CONFIG))
    grows = bool(spec.get("jam") or spec.get("peak_grow")) and count is None
    if grows:
        # a system that grew before starts where it stands: its table never loses the seeds its campaign ran
        # (the engine warns about done jobs that are no longer rows of their table)
        camp = campaign_dir(scene, cache or CACHE_OF[spec["part"]])
        res = results or RESULTS_OF[spec["part"]]
        supersede(scene, camp, os.path.join(res, scene))   # another protocol's seeds do not count
        rec = load(scene, res)
        n = max([n, configurations_needed(scene, rec) if rec else n] + list(_ledger_seeds(camp)))
    out = _run_n(scene, n, workers, cache, results)
    while grows:   # ends: configurations_needed is capped
        rec = load(scene, os.path.dirname(out))
        need = configurations_needed(scene, rec)
        if need <= n:
            break
        if spec.get("peak_grow"):
            why = (f"the 95 % bootstrap interval of r* is +-{peak_interval(rec)[1]:.3f} (target "
                   f"+-{PEAK_HW_TARGET}) with {n} configurations")
        elif spec["part"] == 2:
            why = f"the standard error of r_c_eff is above {SE_TARGET} with {n} configurations"
        else:
            why = f"{len(rec['jammed'])} of its {n} configurations left out as corner-jammed"
        print(f"part {spec['part']}: {scene}: {why}; growing to {need} (configurations_needed)", flush=True)
        n = need
        out = _run_n(scene, n, workers, cache, results)
    return out


def _protocol_tag(protocol):
    """A short name of a protocol (its parameters): the first 8 hex digits of the SHA-1 of its sorted JSON."""
    import hashlib
    return hashlib.sha1(json.dumps(protocol, sort_keys=True).encode()).hexdigest()[:8]


def supersede(scene, camp, out):
    """Move aside what system ``scene`` holds from another protocol (its parameters changed: e.g. part 2's
    table row did), so that it is never mixed with, or overwritten by, what the new protocol makes: records
    ``out`` whose run.json has another protocol go to ``<out's parent>/superseded/<scene>-<tag>``, and the
    campaign ``camp`` when one of its jobs ran other parameters to ``<camp's parent>/superseded/<scene>-<tag>``
    (tag: :func:`_protocol_tag` of the old protocol, or of the old jobs' parameters). Returns the moves made
    as ``(from, to)`` pairs. Cost: one read of run.json and of the ledger."""
    now = params_of(scene)
    moves = []
    meta = load_meta(scene, os.path.dirname(out), any_protocol=True)
    if meta and meta.get("protocol") != now:
        moves.append((out, os.path.join(os.path.dirname(out), "superseded",
                                        f"{scene}-{_protocol_tag(meta.get('protocol'))}")))
    if os.path.exists(os.path.join(camp, "campaign.sqlite")):
        from granperc.campaign.table import evaluate   # a ledger row's parameters: the table's cells as YADE reads them
        old = [{k: evaluate(v) for k, v in j["params"].items() if k not in ("description", "seed")}
               for j in _jobs(camp).values()]
        other = [o for o in old if o != now]
        if other:
            moves.append((camp, os.path.join(os.path.dirname(camp), "superseded", f"{scene}-{_protocol_tag(other[0])}")))
    for src, dst in moves:
        if os.path.exists(dst):   # moved before with the same old protocol: keep both
            dst += time.strftime("-%Y%m%dT%H%M%S", time.gmtime())
        os.makedirs(os.path.dirname(dst), exist_ok=True)
        os.replace(src, dst)
        print(f"{scene}: made with other parameters than its protocol now: {os.path.relpath(src, REPO)} moved to "
              f"{os.path.relpath(dst, REPO)}", flush=True)
    return moves


def superseded(roots=None):
    """The records moved aside by :func:`supersede`: (part, system, directory name, run.json, the old
    protocol's parameters that differ from the system's now) for each, in part and name order. ``roots``:
    part -> records root (default :data:`RESULTS_OF`)."""
    out = []
    for part, root in sorted((roots or RESULTS_OF).items()):
        d = os.path.join(root, "superseded")
        for name in sorted(os.listdir(d)) if os.path.isdir(d) else []:
            meta = _read_json(os.path.join(d, name, "run.json")) or {}
            scene = meta.get("scene")
            if not scene:
                continue
            try:
                now = params_of(scene)
            except SystemExit:   # a system no longer defined
                now = {}
            old = meta.get("protocol") or {}
            out.append((part, scene, name, meta, {k: v for k, v in old.items() if now.get(k) != v}))
    return out


def _run_n(scene, n, workers, cache, results):
    """:func:`run`'s campaign of seeds 1..n, then its records (when not current). Records and a campaign
    of another protocol are moved aside first (:func:`supersede`)."""
    spec = spec_of(scene)
    cache = cache or CACHE_OF[spec["part"]]
    results = results or RESULTS_OF[spec["part"]]
    camp = campaign_dir(scene, cache)
    out = os.path.join(results, scene)
    supersede(scene, camp, out)
    car = carried(scene, camp, out)
    skip = sorted(s for s in (car["seeds"] if car else ()) if s <= n)
    if skip:
        print(f"part {spec['part']}: {scene}: seeds {_seed_ranges(skip)} recorded from an earlier campaign (not in "
              f"{os.path.relpath(camp, REPO)}): kept, not run again"
              + (" while r* stays where it was (P_cl or the profiles at r* need every state)" if second_pass(scene)
                 and len(skip) < n else ""), flush=True)
    if len(skip) == n:
        if records_current(scene, camp, out):
            return out
        return records(scene, camp, out)
    try:
        return _campaign_records(scene, n, workers, cache, camp, out, skip)
    except RStarMoved as exc:
        # the new states moved r*: the kept seeds' P_cl and profiles at the old r* cannot be merged, so their
        # states are made again on this campaign (the same seeds and protocol: the same states)
        print(f"part {spec['part']}: {scene}: {exc}; seeds {_seed_ranges(skip)} are made again", flush=True)
        return _campaign_records(scene, n, workers, cache, camp, out, [])


def _campaign_records(scene, n, workers, cache, camp, out, skip):
    """:func:`_run_n`'s campaign of seeds 1..n but ``skip``, then its records (when not current)."""
    spec = spec_of(scene)
    print(f"part {spec['part']}: {scene}: {n} configurations (campaign {os.path.relpath(camp, REPO)}) ...", flush=True)
    env = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    args = [PY, "-m", "granperc.cli", "campaign", "run", table(scene, n, cache, skip),
            os.path.join(REPO, "scenarios", f"{spec['scene']}.py"), "-o", camp, "--workers", str(workers),
            "--weight", spec["weight"], *ANALYSIS]
    p = subprocess.run(args, cwd=REPO, env=env)
    from granperc.campaign.command import EXIT_FAILED
    if p.returncode == EXIT_FAILED:
        # some jobs failed, the others are done: their records are written (run.json counts the failures)
        print(f"part {spec['part']}: {scene}: WARNING: some jobs failed (`granperc campaign status "
              f"{os.path.relpath(camp, REPO)}` lists them); records of the done ones", flush=True)
    elif p.returncode != 0:
        raise SystemFailed(f"reproduction part {spec['part']}: {scene}: granperc campaign run failed (exit "
                           f"{p.returncode}); `granperc campaign status {os.path.relpath(camp, REPO)}` says more")
    if records_current(scene, camp, out):
        print(f"part {spec['part']}: {scene}: records up to date ({os.path.relpath(out, REPO)})", flush=True)
        return out
    return records(scene, camp, out)


def records_current(scene, camp, out):
    """Whether the records in ``out`` are those :func:`records` would write now: the same
    :data:`RECORDS_VERSION`, protocol, and done jobs of campaign ``camp`` with those kept from an earlier
    campaign (:func:`carried`)."""
    meta = load_meta(scene, os.path.dirname(out))
    if not meta or meta.get("records_version") != RECORDS_VERSION or meta.get("protocol") != params_of(scene):
        return False
    done = {jid for jid, j in _jobs(camp).items() if j["status"] == "done"}
    car = carried(scene, camp, out)
    return done | (car["jobs"] if car else set()) == set(meta.get("cpu_s", {}))


def _seed_ranges(seeds):
    """"1-30, 41" for [1, ..., 30, 41]."""
    out, seeds = [], sorted(seeds)
    i = 0
    while i < len(seeds):
        j = i
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        out.append(f"{seeds[i]}" if i == j else f"{seeds[i]}-{seeds[j]}")
        i = j + 1
    return ", ".join(out)


class SystemFailed(SystemExit):
    """One system's campaign or records could not be made (the message says why); a loop over systems
    (:func:`run_all`) goes on with the next one."""


class RStarMoved(SystemFailed):
    """The records kept from an earlier campaign were made at another r* than the new states give
    (:func:`_run_n` then makes their states again)."""


def run_all(names, workers=2, count=None, **kw):
    """:func:`run` for each of ``names`` in order (``kw``: its ``cache`` and ``results``); a system that fails
    (:class:`SystemFailed`) is reported and the others still run. Returns the messages of the failed ones
    (empty: all made their records)."""
    failed = []
    for name in names:
        try:
            run(name, workers, count, **kw)
        except SystemFailed as exc:
            print(f"{exc}; going on with the next system", flush=True)
            failed.append(str(exc))
    return failed


# ----------------------------------------------------------------------------- records
def _jobs(camp):
    """The ledger's job rows of campaign ``camp`` (job id -> row; empty when ``camp`` has no ledger: a fresh
    checkout, whose benchmarks/cache/ is empty)."""
    from granperc.campaign.ledger import LEDGER_NAME, Ledger
    if not os.path.isfile(os.path.join(camp, LEDGER_NAME)):
        return {}
    led = Ledger(camp)
    try:
        return led.jobs()
    finally:
        led.close()


def second_pass(scene):
    """Whether system ``scene``'s records have a second pass at r* (P_cl(theta, r*), wall profiles): those
    need every state's graph, so records kept from an earlier campaign (:func:`carried`) are merged with new
    ones only while r* stays where it was."""
    sysd = spec_of(scene)
    return bool(sysd.get("pcl", sysd["dim"] == 2) or sysd["profiles"])


def carried(scene, camp, out):
    """The records in ``out`` to keep although campaign ``camp`` does not hold their states: those of seeds
    recorded with the system's protocol now and :data:`RECORDS_VERSION` whose job is not done in ``camp``'s
    ledger. A fresh checkout has the records (in the repository) but not the campaigns (benchmarks/cache/ is
    not): these seeds are not run again (:func:`table`'s ``skip``) and :func:`records` writes them back
    beside the new ones. Returns None when there are none, else a dict: ``seeds`` (int), ``jobs`` (their job
    ids in the records), ``files`` (file name -> (its columns, its rows of those jobs, as stored)),
    ``cpu_s`` (job -> CPU seconds, from run.json) and ``meta`` (the records' run.json).
    Cost: one read of the records and of the ledger."""
    meta = load_meta(scene, os.path.dirname(out))
    if not meta or meta.get("records_version") != RECORDS_VERSION or not os.path.isfile(os.path.join(out, "configs.csv")):
        return None
    done = _ledger_seeds(camp, "done")
    cfg = _read_csv(os.path.join(out, "configs.csv"))
    jobs = {c["job"] for c in cfg if int(c["seed"]) not in done}
    if not jobs:
        return None
    files = {}
    for name in sorted(os.listdir(out)):
        if name.endswith(".csv"):
            with open(os.path.join(out, name), newline="") as f:
                rd = csv.DictReader(f)
                files[name] = (list(rd.fieldnames), [row for row in rd if row["job"] in jobs])
    return dict(seeds={int(c["seed"]) for c in cfg if c["job"] in jobs}, jobs=jobs, files=files, meta=meta,
                cpu_s={j: v for j, v in meta.get("cpu_s", {}).items() if j in jobs})


def _ledger_seeds(camp, status=None):
    """The seeds of campaign ``camp``'s ledger jobs (those of ``status`` only, when given); empty without a
    ledger."""
    return {int(str(j["params"].get("seed"))) for j in _jobs(camp).values() if status in (None, j["status"])}


def records(scene, camp, out):
    """Write the per-configuration records of the finished campaign ``camp`` into ``out`` (each file written
    to a temporary name, then renamed), beside those kept from an earlier campaign (:func:`carried`): the
    kept rows first, as stored, then the new ones. Returns ``out``."""
    from granperc.campaign.command import collect_results
    from granperc.campaign.analysis import r_grid
    from granperc.analysis.clusters import SeededClusters
    from granperc.errors import GranpercError
    from granperc.analysis.forceperc import ForcePercolation
    from granperc.analysis.graph import TripletGraph
    from granperc.analysis.packing import PackingStats
    from granperc.analysis.profiles import WallProfiles
    from granperc.state import load_state

    sysd = spec_of(scene)
    car = carried(scene, camp, out)
    if car and not any(j["status"] == "done" for j in _jobs(camp).values()):
        print(f"part {sysd['part']}: {scene}: records of {len(car['seeds'])} seeds kept as they are (their campaign "
              f"is not in {os.path.relpath(camp, REPO)}; none of its jobs is done)", flush=True)
        return out
    try:
        paths, results, settings, _ = collect_results(camp)
    except GranpercError as exc:   # e.g. no job has a final state
        raise SystemFailed(f"reproduction part {sysd['part']}: {scene}: no analysed state ({exc})") from None
    r = np.asarray(r_grid(float(settings["r_step"])))
    jobs = _jobs(camp)
    by_path = {}
    for jid, row in jobs.items():
        for s in row["states"]:
            by_path[os.path.normpath(os.path.join(camp, s["path"]))] = jid
    rows, fbar, groups, graphs, extra = [], [], [], [], {}
    for path, res in zip(paths, results):
        jid = by_path[os.path.normpath(path)]
        st = load_state(path)
        g = TripletGraph(weight=sysd["weight"]).compute(st)
        # the curves exactly, here: every seed, every spanning cluster searched in full (the campaign's
        # per-state analysis samples 64 spanning seeds; it gives r_span, and the curves of states whose
        # percolation is undefined are made here too: pointforce2d with no Delta F_n > 0 contact on the floor)
        try:
            cl = SeededClusters(r=r, seed_fraction="all", spanning_sample="all", weight=sysd["weight"],
                                n_jobs=1).compute(g)
            fb = np.asarray(cl.Fbar, dtype=float)
        except GranpercError as exc:
            print(f"part {sysd['part']}: {scene}: {path}: no cluster curves ({exc})", flush=True)
            continue
        ps = PackingStats().compute(st)
        rs = max([v for v in res["r_span"].values() if np.isfinite(v)], default=float("nan"))
        row = dict(state=os.path.relpath(path, camp), job=jid, seed=jobs[jid]["params"].get("seed"),
                   grains=st.n_grains, contacts=st.n_contacts, r_span=rs, phi=ps.fraction, Z=ps.z)
        if sysd.get("jam"):
            # the box: the contact network's share of the wall stress (the scene's Love-Weber p_contact);
            # load() leaves out the states whose walls are jammed at a corner
            row["p_contact"] = float(st.meta.get("p_contact", float("nan")))
        if sysd.get("extra"):
            # part 2: the other cluster curves (S pooled from its sums), and force percolation: the largest
            # force cut at which the subnetwork F_n >= F <F_n> still spans, and r_m(F) on the grid
            for k in ("S_num", "S_den", "Rg", "N"):
                extra.setdefault(k, []).append(np.asarray(getattr(cl, k), dtype=float))
            fp = ForcePercolation(F=F_GRID, weight=sysd["weight"]).compute(g)
            perc = np.asarray(fp.percolates, dtype=bool)
            row["F_span"] = float(F_GRID[perc].max()) if perc.any() else float("nan")
            extra.setdefault("r_m", []).append(np.asarray(fp.r_m, dtype=float))
        row["note"] = res["note"].replace(",", ";")
        rows.append(row)
        fbar.append(fb)
        groups.append(jid)
        graphs.append(g)
    if not rows:
        raise SystemFailed(f"reproduction part {sysd['part']}: {scene}: no analysed state in {camp}")
    kept_fbar, kept_groups = [], []
    if car:
        if car["meta"].get("analysis") != json.loads(json.dumps(settings)):
            raise SystemFailed(f"reproduction part {sysd['part']}: {scene}: the records kept in "
                               f"{os.path.relpath(out, REPO)} were analysed with other settings than campaign "
                               f"{os.path.relpath(camp, REPO)}; move them aside to make them again")
        fields, kept = car["files"]["fbar.csv"]
        cols = [c for c in fields if c not in ("state", "job")]
        if cols != [f"{x:.2f}" for x in r]:
            raise SystemFailed(f"reproduction part {sysd['part']}: {scene}: the records kept in "
                               f"{os.path.relpath(out, REPO)} have another r grid than campaign {os.path.relpath(camp, REPO)}")
        kept_fbar = [[float(row[c]) for c in cols] for row in kept]
        kept_groups = [row["job"] for row in kept]
        print(f"part {sysd['part']}: {scene}: records of {len(car['seeds'])} seeds kept from an earlier campaign, "
              f"{len(rows)} states of {os.path.relpath(camp, REPO)} added", flush=True)
    pk = peak_linearity(r, np.array(kept_fbar + fbar), groups=kept_groups + groups, n_boot=0)
    r_star = pk["r_peak"]
    if car and second_pass(scene) and r_star != car["meta"].get("r_star_records"):
        raise RStarMoved(f"r* moved from {car['meta'].get('r_star_records')} to {r_star} with the new states, and "
                         f"the {len(car['seeds'])} seeds kept in {os.path.relpath(out, REPO)} have no states here "
                         f"to make P_cl and the profiles at the new r*")
    pcl, prof = [], []
    for row, g in zip(rows, graphs):   # the second pass, at r*: the graphs of the first
        if sysd.get("pcl", sysd["dim"] == 2):
            c = SeededClusters(r=[r_star], seed_fraction="all", spanning_sample="all", weight=sysd["weight"],
                               n_jobs=1).compute(g)
            pcl.append(np.asarray(c.P_cl[0], dtype=float))
        if sysd["profiles"]:
            # the column: the stationary wall (SPEC section 2); the silos: both side walls
            walls = [g.state.meta["stationary_wall"]] if g.state.meta.get("stationary_wall") else None
            w = WallProfiles(r=r_star, bin_width=sysd["profiles"], walls=walls, weight=sysd["weight"]).compute(g)
            for k in range(len(w.z)):
                prof.append(dict(state=row["state"], job=row["job"], z=round(float(w.z[k]), 6),
                                 theta=float(w.theta[k]), sigma_yz=float(w.sigma_yz[k]), counts=int(w.counts[k]),
                                 n_wall=int(w.n_wall[k])))
    os.makedirs(out, exist_ok=True)
    files = {"configs.csv": (list(rows[0]), rows),
             "fbar.csv": (["state", "job"] + [f"{x:.2f}" for x in r],
                          [dict(state=a["state"], job=a["job"], **{f"{x:.2f}": _g(v) for x, v in zip(r, f)})
                           for a, f in zip(rows, fbar)])}
    for k, curves in extra.items():
        grid = F_GRID if k == "r_m" else r
        files[f"{k.lower()}.csv"] = (["state", "job"] + [f"{x:.2f}" for x in grid],
                                     [dict(state=a["state"], job=a["job"], **{f"{x:.2f}": _g(v) for x, v in zip(grid, f)})
                                      for a, f in zip(rows, curves)])
    if pcl:
        edges = np.linspace(0.0, 180.0, len(pcl[0]) + 1)
        cols = [f"{0.5 * (edges[i] + edges[i + 1]):g}" for i in range(len(pcl[0]))]
        files["pcl.csv"] = (["state", "job", "r"] + cols,
                            [dict(state=a["state"], job=a["job"], r=f"{r_star:.2f}", **{c: _g(v) for c, v in zip(cols, p)})
                             for a, p in zip(rows, pcl)])
    if prof:
        files["profiles.csv"] = (list(prof[0]), prof)
    if car:
        if set(car["files"]) != set(files) or any(car["files"][k][0] != files[k][0] for k in files):
            raise SystemFailed(f"reproduction part {sysd['part']}: {scene}: the records kept in "
                               f"{os.path.relpath(out, REPO)} have other files or columns than the new ones")
        files = {k: (fields, car["files"][k][1] + new) for k, (fields, new) in files.items()}
    for name, (fields, frows) in files.items():
        _write_csv(os.path.join(out, name), fields, frows)
    cpu = dict(car["cpu_s"]) if car else {}
    cpu.update({jid: round(float(j["cpu_s"] or 0.0), 2) for jid, j in jobs.items() if j["status"] == "done"})
    failed = sorted(str(j["params"].get("seed")) for j in jobs.values() if j["status"] == "failed")
    done = [j for j in jobs.values() if j["status"] == "done" and j.get("started") and j.get("ended")]
    when = {}
    if done:   # when the jobs ran (the report's status block)
        when = dict(jobs_started=_utc(min(j["started"] for j in done)), jobs_ended=_utc(max(j["ended"] for j in done)))
        if car:   # "%Y-%m-%d %H:%M" strings order as times
            when = {k: f(v for v in (car["meta"].get(k), when[k]) if v)
                    for k, f in (("jobs_started", min), ("jobs_ended", max))}
    meta = dict(scene=scene, records_version=RECORDS_VERSION, protocol=params_of(scene), what=sysd["what"],
                weight=sysd["weight"],
                analysis=settings, r_star_records=r_star, n_jobs_done=len(cpu), cpu_s=cpu, **when,
                **({"failed_seeds": failed} if failed else {}),
                **({"kept_from_earlier_campaign": len(car["jobs"])} if car else {}),
                cpu_h=round(sum(cpu.values()) / 3600.0, 4), date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                command=f"/usr/bin/python3 studies/reproduction_dem.py run --systems {scene}")
    _write_json(os.path.join(out, "run.json"), meta)
    return out


def record_rows(d):
    """{seed: (configs.csv row without its paths, fbar.csv values)} of a part 4 records directory: the
    per-configuration text, compared bit for bit (the campaign's paths name the checkout and are left out)."""
    out = {}
    with open(os.path.join(d, "configs.csv"), newline="") as f:
        configs = list(csv.DictReader(f))
    with open(os.path.join(d, "fbar.csv"), newline="") as f:
        fbar = list(csv.DictReader(f))
    for c, fb in zip(configs, fbar):
        key = (c["seed"], os.path.basename(c["state"]))
        out[key] = ({k: v for k, v in c.items() if k not in ("state", "job")},
                    {k: v for k, v in fb.items() if k not in ("state", "job")})
    return out


def compare_records(new_dir, stored_dir):
    """One-line descriptions of the configurations of ``new_dir`` whose records differ from the stored ones."""
    new, old = record_rows(new_dir), record_rows(stored_dir)
    bad = []
    for key, (c, fb) in new.items():
        if key not in old:
            bad.append(f"seed {key[0]} ({key[1]}): not in {stored_dir}")
            continue
        for what, a, b in (("configs.csv", c, old[key][0]), ("fbar.csv", fb, old[key][1])):
            diff = [k for k in a if a[k] != b.get(k)]
            if diff:
                bad.append(f"seed {key[0]} ({key[1]}): {what} differs in {', '.join(diff[:4])}"
                           f"{' ...' if len(diff) > 4 else ''} ({diff[0]}: {a[diff[0]]} against stored {b.get(diff[0])})")
    return bad


def _utc(t):
    return time.strftime("%Y-%m-%d %H:%M", time.gmtime(float(t)))


def _g(v):
    return "nan" if not np.isfinite(v) else f"{v:.6g}"


def _write_csv(path, fields, rows):
    with open(path + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, lineterminator="\n")
        w.writeheader()
        for row in rows:
            w.writerow({k: (_g(v) if isinstance(v, float) else v) for k, v in row.items()})
    os.replace(path + ".tmp", path)


# ----------------------------------------------------------------------------- from the stored records
def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _mean_se(a):
    """granperc.analysis.ensemble.mean_se over axis 0 of ``a``, for one value per row (1-D) as for curves (2-D)."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        m, se, n = mean_se(a[:, None])
        return m[0], se[0], n[0]
    return mean_se(a)


def _drop_jammed(out):
    """Leave out of the records ``out`` (in place) the states of a box whose walls are jammed at a corner:
    p_contact < NOT_A_PACKING, the speed-accuracy sweep's rule (speed_accuracy_report.failure), under which
    the table row's protocol was validated. Their (seed, p_contact) go to ``out["jammed"]``."""
    from speed_accuracy_report import NOT_A_PACKING
    pc = np.array([float(c.get("p_contact") or "nan") for c in out["configs"]])
    bad = np.isfinite(pc) & (pc < NOT_A_PACKING)
    out["jammed"] = [(out["configs"][i]["seed"], float(pc[i])) for i in np.flatnonzero(bad)]
    if not bad.any():
        return out
    keep = np.flatnonzero(~bad)
    out["configs"] = [out["configs"][i] for i in keep]
    out["groups"] = [out["groups"][i] for i in keep]
    for k in ("fbar", "s_num", "s_den", "rg", "n", "r_m"):
        if k in out:
            out[k] = out[k][keep]
    if "pcl" in out:   # P_cl rows are per state too, in the same order
        out["pcl"] = out["pcl"][keep]
        out["pcl_groups"] = [out["pcl_groups"][i] for i in keep]
    return out


def load_meta(scene, root=None, any_protocol=False):
    """The run.json of system ``scene``'s records ({} when there are none, or when they were made with
    another protocol than the system's now, unless ``any_protocol``: :func:`supersede` moves those aside)."""
    meta = _read_json(os.path.join(root or RESULTS_OF[spec_of(scene)["part"]], scene, "run.json")) or {}
    if meta and not any_protocol and meta.get("protocol") != params_of(scene):
        return {}
    return meta


def load(scene, root=None):
    """The stored records of system ``scene`` (dict), or None when there are none or they were made with
    another protocol (:func:`load_meta`). A box's corner-jammed states are left out (:func:`_drop_jammed`;
    listed in ``["jammed"]``)."""
    d = os.path.join(root or RESULTS_OF[spec_of(scene)["part"]], scene)
    meta = load_meta(scene, root)
    if not meta:
        return None
    fb = _read_csv(os.path.join(d, "fbar.csv"))
    rcols = [c for c in fb[0] if c not in ("state", "job")]
    out = dict(meta=meta, configs=_read_csv(os.path.join(d, "configs.csv")), r=np.array([float(c) for c in rcols]),
               fbar=np.array([[float(row[c]) for c in rcols] for row in fb]), groups=[row["job"] for row in fb])
    if os.path.exists(os.path.join(d, "pcl.csv")):
        pc = _read_csv(os.path.join(d, "pcl.csv"))
        tcols = [c for c in pc[0] if c not in ("state", "job", "r")]
        out["pcl_theta"] = np.array([float(c) for c in tcols])
        out["pcl"] = np.array([[float(row[c]) for c in tcols] for row in pc])
        out["pcl_groups"] = [row["job"] for row in pc]
        out["pcl_r"] = float(pc[0]["r"])
    if os.path.exists(os.path.join(d, "profiles.csv")):
        out["profiles"] = _read_csv(os.path.join(d, "profiles.csv"))
    for k in ("s_num", "s_den", "rg", "n", "r_m"):
        f = os.path.join(d, f"{k}.csv")
        if os.path.exists(f):
            rows = _read_csv(f)
            cols = [c for c in rows[0] if c not in ("state", "job")]
            out[k] = np.array([[float(row[c]) for c in cols] for row in rows])
            if k == "r_m":
                out["F"] = np.array([float(c) for c in cols])
    return _drop_jammed(out)


def _pooled_peak(r, num, den):
    """(r of the peak, the curve) of the pooled S(r) = sum num / sum den over the rows."""
    with np.errstate(all="ignore"):
        S = num.sum(axis=0) / den.sum(axis=0)
    S = np.where(np.isfinite(S), S, np.nan)
    return plateau_peak(r, S)[0], S


def summarize_part2(name, rec, n_boot=N_BOOT):
    """Part 2's numbers of one size: those of :func:`summarize`, the width Delta = sd(r_span), the r of the
    peak of the pooled S(r) = sum s^2 n(s) / sum s n(s) over the configurations, the critical force F_c
    (P_F(F_c) = 1/2: the median over configurations of the largest spanning force cut, a configuration that
    never spans counted below every cut) and r_m(F_c) (the mean over the configurations that span at the
    grid cut nearest F_c); bootstrap intervals over configurations (seeded)."""
    out = summarize(name, rec, n_boot)
    rs = np.array([float(c["r_span"]) for c in rec["configs"]])
    ok = rs[np.isfinite(rs)]
    out["Delta"] = float(np.std(ok, ddof=1)) if len(ok) > 1 else float("nan")
    out["n_nonperc"] = int(np.sum(~np.isfinite(rs)))
    rng = np.random.default_rng(BOOT_SEED)
    n = len(rs)
    if "s_num" in rec:
        out["r_S_peak"], out["S_pooled"] = _pooled_peak(rec["r"], rec["s_num"], rec["s_den"])
        boot = [_pooled_peak(rec["r"], rec["s_num"][i], rec["s_den"][i])[0]
                for i in (rng.integers(0, n, n) for _ in range(n_boot))] if n > 1 else []
        out["r_S_peak_ci"] = list(np.quantile(boot, [0.025, 0.975])) if len(boot) else [float("nan")] * 2
    if "r_m" in rec:
        fs = np.array([float(c["F_span"]) for c in rec["configs"]])
        fs = np.where(np.isfinite(fs), fs, -np.inf)
        out["F_c"] = float(np.median(fs))
        boot = [float(np.median(fs[rng.integers(0, n, n)])) for _ in range(n_boot)] if n > 1 else []
        out["F_c_ci"] = list(np.quantile(boot, [0.025, 0.975])) if len(boot) else [float("nan")] * 2
        k = int(np.argmin(np.abs(rec["F"] - out["F_c"]))) if np.isfinite(out["F_c"]) else None
        if k is not None:
            v = rec["r_m"][:, k]
            m, se, nn = _mean_se(v[np.isfinite(v)])
            out["r_m_Fc"], out["r_m_Fc_se"], out["r_m_Fc_n"] = float(m), float(se), int(nn)
    return out


def part2_fss(summaries, recs, n_boot=N_BOOT):
    """The FSS of the part 2 sizes (:class:`granperc.stats.fss.FiniteSizeScaling`, bootstrap seeded) and the
    extrapolations phi(L), Z(L) = a + b / L; None with fewer than 3 sizes. Returns a dict."""
    from granperc.stats.fss import FiniteSizeScaling, linear_fit
    names = [k for k in summaries if k in recs]
    if len(names) < 3:
        return None
    Ls = [float(spec_of(k)["L"]) for k in names]
    r = recs[names[0]]["r"]
    rspan = [np.array([float(c["r_span"]) for c in recs[k]["configs"]]) for k in names]
    S = [summaries[k]["S_pooled"] for k in names]
    from granperc.errors import GranpercError
    try:
        f = FiniteSizeScaling(n_boot=n_boot, seed=BOOT_SEED, progress=False).compute(Ls, rspan, r=r, S=S)
    except GranpercError as exc:
        return dict(sizes=Ls, error=str(exc))
    out = dict(systems=names, sizes=Ls, r_c=f.r_c, r_c_ci=list(f.r_c_ci), r_c_ci_boot=list(f.r_c_ci_boot), nu=f.nu,
               nu_ci=list(f.nu_ci), nu_ci_boot=list(f.nu_ci_boot), gamma_over_nu=f.gamma_over_nu,
               gamma_over_nu_ci=list(f.gamma_over_nu_ci), a=f.a, P=f.P, r=r, S=S)
    x = [1.0 / L for L in Ls]
    for q in ("phi", "Z"):
        fit = linear_fit(x, [summaries[k][q] for k in names])
        out[q + "_inf"], out[q + "_inf_ci"], out[q + "_b"] = fit["intercept"], fit["intercept_ci"], fit["slope"]
    return out


def extrapolation_fits(summaries):
    """The solid fraction and Z of part 2's sizes extrapolated as a + b/L, weighted by 1/SE^2
    (``_common.weighted_fit``: the interval widened by (chi^2/dof)^(1/2) when the form misses the sizes):
    {"phi": fit, "Z": fit}, each a dict value, ci, chi2, dof, p_chi2; {} with fewer than 3 sizes."""
    from scipy import stats
    names = sorted(summaries, key=lambda k: spec_of(k)["L"])
    if len(names) < 3:
        return {}
    x = np.array([1.0 / float(spec_of(k)["L"]) for k in names])
    out = {}
    for q in ("phi", "Z"):
        y = np.array([summaries[k][q] for k in names])
        se = np.array([summaries[k][q + "_se"] for k in names])
        w = weighted_fit(lambda x, a, b: a + b * x, x, y, se, np.polyfit(x, y, 1)[::-1])
        a, h = float(w["p"][0]), float(w["half"][0])
        out[q] = dict(value=a, ci=[a - h, a + h], chi2=w["chi2"], dof=w["dof"],
                      p_chi2=float(stats.chi2.sf(w["chi2"], w["dof"])))
    return out


def rc_model_error(summaries, recs, fss, n_boot=N_BOOT):
    """Part 2's r_c with its model error (issue 30, C), as part 1 states its own: the FSS (unweighted least
    squares, nu from the width; :class:`granperc.stats.fss.FiniteSizeScaling`) over all sizes and without the
    smallest one and two (while 3 sizes remain), and fits of the means r_c_eff(L) +- SE
    (``_common.means_fit``): r_c + a L^(-1/nu) with nu = the FSS's and 4/3, a correction term
    b L^(-2/nu), and the shift exponent free, each weighted (1/SE^2) and unweighted.

    A fit is acceptable when it has a degree of freedom left and its chi^2 against the SEs has
    p >= 0.05; its interval is the FSS's bootstrap interval (the FSS fits) or the regression interval (the
    fits of the means). Two intervals: ``union_fixed``, the union of the acceptable fixed-form fits'
    intervals (the FSS fits and the shifts at fixed nu); ``union_all``, with the correction-term and
    free-exponent fits too (what the sizes can say once the form is not assumed). Cost: three FSS bootstraps of
    ``n_boot`` resamples, O(n_L) fits.

    Returns
    -------
    dict or None
        fits (list of dicts: label, weighted, sizes, r_c, r_c_ci, r_c_ci_boot (the FSS fits), dof, chi2,
        p_chi2, x, acceptable), union_fixed, union_all, nu; None with fewer than 3 sizes or no FSS.
    """
    from granperc.stats.fits import means_fit
    from granperc.errors import GranpercError
    from granperc.stats.fss import FiniteSizeScaling
    if not fss or "r_c" not in fss:
        return None
    names = [k for k in summaries if k in recs]
    Ls = np.array([float(spec_of(k)["L"]) for k in names])
    order = np.argsort(Ls)
    names, Ls = [names[i] for i in order], Ls[order]
    y = np.array([summaries[k]["r_span"] for k in names])
    se = np.array([summaries[k]["r_span_se"] for k in names])
    nu = float(fss["nu"])
    fits = []
    for label, drop in (("FSS, all sizes", 0), ("FSS without the smallest size", 1),
                        ("FSS without the two smallest sizes", 2)):
        sub = names[drop:]
        if len(sub) < 3:
            continue
        rs = [np.array([float(c["r_span"]) for c in recs[k]["configs"]]) for k in sub]
        try:
            f = FiniteSizeScaling(n_boot=n_boot, seed=BOOT_SEED, progress=False).compute(list(Ls[drop:]), rs)
        except GranpercError:
            continue
        # the FSS's own shift fit is unweighted; its chi^2 against the SEs is that of the same curve
        chi = means_fit(Ls[drop:], y[drop:], se[drop:], "shift", nu=f.nu, weighted=False)
        fits.append(dict(label=label, fixed=True, weighted=False, sizes=list(Ls[drop:]), r_c=float(f.r_c),
                         r_c_ci=[float(v) for v in f.r_c_ci], r_c_ci_boot=[float(v) for v in f.r_c_ci_boot],
                         dof=chi["dof"], chi2=chi["chi2"], p_chi2=chi["p_chi2"], x=1.0 / float(f.nu)))
    for label, form, nu_, fixed in ((f"r_c + a L^(-1/nu), nu = {nu:.3f} (the FSS's)", "shift", nu, True),
                                    ("r_c + a L^(-1/nu), nu = 4/3", "shift", 4.0 / 3.0, True),
                                    (f"r_c + a L^(-1/nu) + b L^(-2/nu), nu = {nu:.3f}", "correction", nu, False),
                                    ("r_c + a L^(-x), x free", "free", None, False)):
        if len(Ls) < 3:
            continue
        for weighted in (True, False):
            try:
                m = means_fit(Ls, y, se, form, nu=nu_, weighted=weighted)
            except (RuntimeError, ValueError):
                continue
            fits.append(dict(m, label=label, fixed=fixed, r_c_ci_boot=None))
    for f in fits:
        # the interval a fit brings to the union: the FSS's bootstrap (its regression interval has t = 12.7
        # with one residual dof), the regression interval of the fits of the means
        f["interval"] = f["r_c_ci_boot"] if f.get("r_c_ci_boot") else f["r_c_ci"]
        f["acceptable"] = bool(f["interval"] is not None and f["dof"] > 0 and (f["p_chi2"] or 0.0) >= 0.05)

    def union(group):
        ends = [v for f in group if f["acceptable"] for v in f["interval"]]
        return [float(min(ends)), float(max(ends))] if ends else None
    return dict(fits=fits, nu=nu, sizes=list(Ls), union_fixed=union([f for f in fits if f["fixed"]]),
                union_all=union(fits), summaries={k: summaries[k] for k in names})


def figures_part2(summaries, recs, fss, outdir=FIGURES):
    """P(r), Fbar_n(r), S(r), R_g(r) and N(r) per size (reproduction_part2_curves.png); when the FSS exists,
    the collapses of P and S, r_c_eff, r* (the Fbar_n peak) and the S peak against L^(-1/nu) with r_c, and the
    area fraction and Z against 1/L with their a + b/L fits (reproduction_part2_fss.png). Returns the paths
    written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    if not summaries:
        return []
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for name, s in summaries.items():
        rec = recs[name]
        r = rec["r"]
        P = p_of_r(rec["configs"], r)
        lab = f"L = {spec_of(name)['L']} ({s['n_configs']})"
        axes[0, 0].plot(r, P, label=lab)
        for ax, key in ((axes[0, 1], "fbar"), (axes[1, 1], "rg"), (axes[1, 2], "n")):
            if key in rec:
                m, se, _ = _mean_se(rec[key])
                ax.plot(r, m, label=lab)
                ax.fill_between(r, m - se, m + se, alpha=0.25)
        if "S_pooled" in s:
            axes[0, 2].plot(r, s["S_pooled"], label=lab)
        axes[1, 0].errorbar([1.0 / spec_of(name)["L"]], [s["phi"]], yerr=[s["phi_se"]], marker="o", color="k")
    for ax, yl in zip(axes.flat, ("P(r)", r"$\bar F_n(r)$", "S(r) (pooled)", "area fraction (mean +- SE)",
                                  r"$R_g(r)$", r"$N(r)/N_T$")):
        ax.set_ylabel(yl)
    axes[1, 0].set_xlabel("1/L")
    axes[1, 0].set_xlim(0.0, 1.15 / min(spec_of(name)["L"] for name in summaries))
    for ax in (axes[0, 0], axes[0, 1], axes[0, 2], axes[1, 1], axes[1, 2]):   # the r panels
        ax.set_xlim(0.0, 1.0)
        ax.set_xlabel("r")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Part 2: 2D isotropic compression per size (mean +- SE over configurations)", fontsize=9)
    fig.tight_layout()
    paths = [_save(fig, os.path.join(outdir, "reproduction_part2_curves.png"))]
    plt.close(fig)
    if fss and "error" not in fss:
        from granperc.stats.fss import collapse
        fig, axes = plt.subplots(1, 5, figsize=(20, 4))
        for (x, y), L in zip(collapse(fss["r"], fss["P"], fss["sizes"], fss["r_c"], fss["nu"]), fss["sizes"]):
            axes[0].plot(x, y, label=f"L = {L:g}")
        for (x, y), L in zip(collapse(fss["r"], fss["S"], fss["sizes"], fss["r_c"], fss["nu"],
                                      fss["gamma_over_nu"]), fss["sizes"]):
            axes[1].plot(x, y, label=f"L = {L:g}")
        axes[0].set_xlabel(r"$(r - r_c) L^{1/\nu}$")
        axes[1].set_xlabel(r"$(r - r_c) L^{1/\nu}$")
        axes[0].set_ylabel("P")
        axes[1].set_ylabel(r"$S L^{-\gamma/\nu}$")
        axes[0].legend(fontsize=7)
        # the linearities of each size against L^(-1/nu): r_c_eff with its FSS line r_c + a L^(-1/nu), the
        # Fbar_n and S peaks with their bootstrap intervals, r_c with its regression interval at 0
        ax = axes[4]
        names = fss["systems"]
        w = np.array([L ** (-1.0 / fss["nu"]) for L in fss["sizes"]])
        ws = np.linspace(0.0, w.max() * 1.05, 50)
        ax.errorbar(w, [summaries[k]["r_span"] for k in names], yerr=[summaries[k]["r_span_se"] for k in names],
                    marker="o", ls="none", color="k", label=r"$r_{c,\mathrm{eff}}$ (mean $r_{span}$ +- SE)")
        ax.plot(ws, fss["r_c"] + fss["a"] * ws, color="k", lw=0.8)
        for key, lab, c, dx in (("r_peak", r"$r^*$: $\bar F_n$ peak", "C0", -0.004), ("r_S_peak", "S peak", "C2", 0.004)):
            y = np.array([summaries[k][key] for k in names])
            ci = np.array([summaries[k][key + "_ci"] for k in names])
            ax.errorbar(w + dx * w.max(), y, yerr=[y - ci[:, 0], ci[:, 1] - y], marker="^", ls="none", color=c,
                        capsize=2, label=lab + " [95 %]")
        lo, hi = fss["r_c_ci"]
        ax.errorbar([0.0], [fss["r_c"]], yerr=[[fss["r_c"] - lo], [hi - fss["r_c"]]], marker="s", color="C3",
                    capsize=3, label=r"$r_c$ (FSS, 95 %)")
        ax.set_xlabel(r"$L^{-1/\nu}$")
        ax.set_ylabel("r")
        ax.legend(fontsize=7)
        # the box averages against 1/L with their a + b/L fit and its extrapolation to L -> infinity
        x = np.array([1.0 / L for L in fss["sizes"]])
        xs = np.linspace(0.0, x.max() * 1.05, 50)
        for ax, q, lab in ((axes[2], "phi", "area fraction"), (axes[3], "Z", "Z (no rattlers)")):
            ax.errorbar(x, [summaries[k][q] for k in names], yerr=[summaries[k][q + "_se"] for k in names],
                        marker="o", ls="none", color="k", label="per size (mean +- SE)")
            ax.plot(xs, fss[q + "_inf"] + fss[q + "_b"] * xs, color="C3", label="a + b/L")
            lo, hi = fss[q + "_inf_ci"]
            ax.errorbar([0.0], [fss[q + "_inf"]], yerr=[[fss[q + "_inf"] - lo], [hi - fss[q + "_inf"]]],
                        marker="s", color="C3", capsize=3, label="L -> infinity (95 %)")
            ax.set_xlabel("1/L")
            ax.set_ylabel(lab)
            ax.legend(fontsize=7)
        fig.tight_layout()
        paths.append(_save(fig, os.path.join(outdir, "reproduction_part2_fss.png")))
        plt.close(fig)
    return paths


def summarize(scene, rec, n_boot=N_BOOT):
    """The report's numbers of one system from its records (dict)."""
    pk = peak_linearity(rec["r"], rec["fbar"], groups=rec["groups"], n_boot=n_boot, seed=BOOT_SEED)
    cfg = rec["configs"]
    jobs = [c["job"] for c in cfg]
    phi = group_means([float(c["phi"]) for c in cfg], jobs)
    Z = group_means([float(c["Z"]) for c in cfg], jobs)
    rs = group_means([float(c["r_span"]) for c in cfg], jobs)
    out = dict(scene=scene, n_configs=pk["n_groups"], n_states=pk["n_rows"], r_peak=pk["r_peak"], r_peak_ci=pk["ci"],
               fbar_max=pk["value"], cpu_h=rec["meta"].get("cpu_h"), grains=float(np.mean([float(c["grains"]) for c in cfg])),
               jammed=list(rec.get("jammed", [])), target=target_of(scene, rec))
    for name, v in (("phi", phi), ("Z", Z), ("r_span", rs)):
        m, se, n = _mean_se(v)
        out[name], out[name + "_se"] = float(m), float(se)
    if "pcl" in rec:
        # the orientation order of the clusters at r*: <cos 2 theta> over P_cl (+1 all horizontal, -1 all
        # vertical, 0 isotropic), per configuration, then mean +- SE over configurations
        g = group_means(rec["pcl"], rec["pcl_groups"])
        c2 = np.nansum(g * np.cos(2.0 * np.radians(rec["pcl_theta"]))[None, :], axis=1)
        m, se, _ = _mean_se(c2)
        out.update(pcl_r=rec["pcl_r"], pcl_cos2=float(m), pcl_cos2_se=float(se))
    return out


def profile_table(rec):
    """(z, theta mean, theta SE, sigma mean, sigma SE, configurations) over configurations, per bin centre
    (a configuration's value: the mean over its states)."""
    pr = rec["profiles"]
    zs = sorted({float(p["z"]) for p in pr})
    jobs = list(dict.fromkeys(p["job"] for p in pr))
    th = np.full((len(jobs), len(zs)), np.nan)
    sg = np.full((len(jobs), len(zs)), np.nan)
    acc = {}
    for p in pr:
        key = (jobs.index(p["job"]), zs.index(float(p["z"])))
        acc.setdefault(key, []).append((float(p["theta"]), float(p["sigma_yz"])))
    for (i, k), vals in acc.items():
        v = np.array(vals)
        with np.errstate(all="ignore"):
            th[i, k] = np.nanmean(v[:, 0]) if np.isfinite(v[:, 0]).any() else np.nan
            sg[i, k] = np.nanmean(v[:, 1]) if np.isfinite(v[:, 1]).any() else np.nan
    tm, tse, tn = _mean_se(th)
    sm, sse, _ = _mean_se(sg)
    keep = tn > 0   # bins with wall clusters in some configuration (not the empty wall above the fill)
    return np.array(zs)[keep], tm[keep], tse[keep], sm[keep], sse[keep], tn[keep]


def compute(root=None, n_boot=N_BOOT, systems=SYSTEMS):
    """{name: summary} of every system of ``systems`` (part 4's, :data:`PART3` or :data:`PART2`) with stored
    records."""
    out = {}
    for scene in systems:
        rec = load(scene, root)
        if rec is not None:
            out[scene] = (summarize_part2 if spec_of(scene)["part"] == 2 else summarize)(scene, rec, n_boot)
    return out


def peak_series(s4, s_sizes, s2=None):
    """The size series of r* = argmax Fbar_n: {system: [(size, name, summary), ...] in size order} for each
    part 4 system (``s4``: its summaries at the small default, ``s_sizes``: those of :data:`SIZES4`) with at
    least one size recorded, and ``iso2d`` from part 2's sizes (``s2``: :func:`compute_part2`'s summaries)."""
    out = {}
    for base in SYSTEMS:
        members = {k: o for k, o in SIZES4.items() if o["series"] == base}
        # the small default is the series' first size unless a member of the series runs that size again
        # (with the series' own protocol: uniaxial2d's load-bearing KE)
        own = base in s4 and not any(o["size"] == SIZE_OF[base] for o in members.values())
        rows = [(SIZE_OF[base], base, s4[base])] if own else []
        rows += [(o["size"], k, s_sizes[k]) for k, o in members.items() if k in s_sizes]
        if rows:
            out[base] = sorted(rows, key=lambda t: t[0])
    if s2:
        out["iso2d"] = sorted(((spec_of(k)["L"], k, a) for k, a in s2.items()), key=lambda t: t[0])
    return out


#: The standard error of r* taken from its 95 % bootstrap interval (half-width / 1.96), never below the
#: r grid's rounding error (step / sqrt(12)): a peak whose resamples all fall on one grid point is still
#: known only to the grid.
R_GRID_STEP = 0.01


def peak_se(ci):
    lo, hi = ci
    return max(0.5 * (float(hi) - float(lo)) / 1.96, R_GRID_STEP / 12 ** 0.5)


def peak_fits(rows, nus):
    """Fits of r*(L) = r*_inf + a L^(-1/nu) over one size series ``rows`` (:func:`peak_series`' list), each
    size weighted by 1/SE^2 (:func:`peak_se`; ``_common.weighted_fit``: the covariance scaled by chi^2/dof
    above 1, Student t).

    Returns a dict: ``fixed`` {label: fit} for each fixed exponent of ``nus`` ({label: nu}) and ``free``
    (nu a parameter too; None with fewer than 4 sizes: no degree of freedom), each fit a dict r_inf,
    r_inf_ci (None without a degree of freedom), a, nu, chi2, dof; ``union``: the smallest interval holding
    every fixed-exponent fit's 95 % interval and the free fit's r_inf (the interval with the fit-choice
    spread), None with fewer than 3 sizes."""
    L = np.array([float(t[0]) for t in rows])
    y = np.array([float(t[2]["r_peak"]) for t in rows])
    se = np.array([peak_se(t[2]["r_peak_ci"]) for t in rows])
    out = dict(sizes=list(L), fixed={}, free=None, union=None)
    if len(L) < 2:
        return out

    def one(f, p0, nu, bounds=(-np.inf, np.inf)):
        fit = weighted_fit(f, L, y, se, p0, bounds=bounds)
        p = fit["p"]
        ok = fit["dof"] > 0
        return dict(r_inf=float(p[0]), a=float(p[1]), nu=float(nu if nu is not None else 1.0 / p[2]),
                    r_inf_ci=[float(p[0] - fit["half"][0]), float(p[0] + fit["half"][0])] if ok else None,
                    chi2=fit["chi2"], dof=fit["dof"])

    for label, nu in nus.items():
        out["fixed"][label] = one(lambda x, r0, a, nu=nu: r0 + a * x ** (-1.0 / nu), [y[-1], 0.0], nu)
    if len(L) >= 4:
        try:
            out["free"] = one(lambda x, r0, a, k: r0 + a * x ** (-k), [y[-1], 0.0, 0.7], None,
                              bounds=([-np.inf, -np.inf, 0.05], [np.inf, np.inf, 5.0]))
        except (RuntimeError, ValueError):
            out["free"] = None
    ends = [v for f in out["fixed"].values() if f["r_inf_ci"] for v in f["r_inf_ci"]]
    if out["free"] is not None:
        ends.append(out["free"]["r_inf"])
    if len(L) >= 3 and ends:
        out["union"] = [float(min(ends)), float(max(ends))]
    return out


def compute_part2(root=None, n_boot=N_BOOT):
    """(summaries, records, fss) of part 2 from the stored records."""
    recs = {k: load(k, root) for k in PART2}
    recs = {k: v for k, v in recs.items() if v is not None}
    summaries = {k: summarize_part2(k, v, n_boot) for k, v in recs.items()}
    return summaries, recs, part2_fss(summaries, recs, n_boot)


def target_of(name, rec):
    """The configurations system ``name`` runs to: :func:`configurations_needed` from its records ``rec``
    (None: the plan's ``n``)."""
    spec = spec_of(name)
    if rec is not None:
        return configurations_needed(name, rec)
    return spec.get("n", N_CONFIG)


def compute_part3_fss(roots=None, n_boot=N_BOOT):
    """Part 3's FSS of r_c for each friction coefficient of :data:`MU_FSS` from the stored records.

    Parameters
    ----------
    roots : dict, optional
        {part: records root} (default :data:`RESULTS_OF`): part 2's for mu = 0.5, part 3's for the others.
    n_boot : int
        Bootstrap resamples of the FSS (seeded).

    Returns
    -------
    dict
        mu -> dict(sizes: {L: (configurations, target)}, per_L: {L: dict(r_c_eff, r_c_eff_se, Delta, phi,
        phi_se, Z, Z_se)}, and once all three sizes have records: r_c, r_c_ci, r_c_ci_boot, nu, nu_ci, or
        error (the FSS is not defined). :class:`granperc.stats.fss.FiniteSizeScaling` over L = 10, 20, 30
        (three sizes: one residual degree of freedom in each regression, hence wide t intervals).
    """
    from granperc.errors import GranpercError
    from granperc.stats.fss import FiniteSizeScaling
    roots = {**RESULTS_OF, **(roots or {})}
    out = {}
    for mu, by_L in MU_FSS.items():
        recs = {L: load(name, roots[spec_of(name)["part"]]) for L, name in by_L.items()}
        row = dict(sizes={L: (0 if recs[L] is None else len(recs[L]["configs"]), target_of(name, recs[L]))
                          for L, name in by_L.items()}, per_L={},
                   jammed={name: recs[L]["jammed"] for L, name in by_L.items() if recs[L] and recs[L]["jammed"]})
        for L, rec in recs.items():
            if rec is None:
                continue
            v = {}
            for q, col in (("r_c_eff", "r_span"), ("phi", "phi"), ("Z", "Z")):
                a = np.array([float(c[col]) for c in rec["configs"]])
                a = a[np.isfinite(a)]
                m, se, _ = _mean_se(a)
                v[q], v[q + "_se"] = float(m), float(se)
                if q == "r_c_eff":
                    v["Delta"] = float(np.std(a, ddof=1)) if len(a) > 1 else float("nan")
            row["per_L"][L] = v
        if len(row["per_L"]) == len(by_L):
            Ls = sorted(by_L)
            rspan = [np.array([float(c["r_span"]) for c in recs[L]["configs"]]) for L in Ls]
            try:
                f = FiniteSizeScaling(n_boot=n_boot, seed=BOOT_SEED, min_configurations=0,
                                      progress=False).compute([float(L) for L in Ls], rspan)
                row.update(r_c=f.r_c, r_c_ci=list(f.r_c_ci), r_c_ci_boot=list(f.r_c_ci_boot), nu=f.nu,
                           nu_ci=list(f.nu_ci))
            except GranpercError as exc:
                row["error"] = str(exc)
        out[mu] = row
    return out


def rc_against_z(s3, fss3):
    """Weighted least squares of r_c_eff(L = 20) on Z over part 3's L = 20 ensembles: the variants of
    :data:`PART3` (of the table row's protocol: not :data:`KN_PUBLISHED_CHECK`) in ``s3`` (:func:`compute`) and the baseline (part 2's L = 20, from ``fss3``'s mu = 0.5).

    The model is r_c_eff = a + b Z with weights 1 / SE(r_c_eff)^2 (Z's own errors, a few 0.001, are
    ignored against its range), fitted by :func:`_common.weighted_fit`, the rule of every fit in the
    reproduction: chi^2 / dof says whether Z alone orders the ensembles within their errors; when it
    exceeds 1 the slope's SE is scaled by (chi^2 / dof)^(1/2); its 95 % interval uses Student's t with
    n - 2 dof. Cost O(n).

    Returns
    -------
    dict or None
        n, names, slope, slope_se, slope_ci, intercept, chi2, dof, p_chi2 (probability of a chi^2 as large
        if Z alone set r_c_eff), pearson; None with fewer than three ensembles or one Z for all.
    """
    from scipy import stats
    pts = [(name, a["Z"], a["r_span"], a["r_span_se"]) for name, a in s3.items()
           if name in PART3 and name not in KN_PUBLISHED_CHECK]
    base = fss3.get(0.5, {}).get("per_L", {}).get(20)
    if base is not None:
        pts.append(("baseline", base["Z"], base["r_c_eff"], base["r_c_eff_se"]))
    pts = [p for p in pts if np.isfinite(p[1:]).all() and p[3] > 0]
    z, r, se = (np.array([p[k] for p in pts], dtype=float) for k in (1, 2, 3))
    if len(pts) < 3 or np.ptp(z) == 0:
        return None
    w = weighted_fit(lambda z, a, b: a + b * z, z, r, se, np.polyfit(z, r, 1)[::-1])
    (a, b), (_, b_se), (_, b_half) = w["p"], w["se"], w["half"]
    return dict(n=len(pts), names=[p[0] for p in pts], slope=float(b), slope_se=float(b_se),
                slope_ci=[float(b - b_half), float(b + b_half)], intercept=float(a), chi2=w["chi2"],
                dof=w["dof"], p_chi2=float(stats.chi2.sf(w["chi2"], w["dof"])),
                pearson=float(np.corrcoef(z, r)[0, 1]))


def kn_trend(s3, s2, r_span_of=None):
    """The stiffness test (issue 30, B) over the L = 20 ensembles of :data:`KN_SERIES` with records: the
    variants in ``s3`` (:func:`compute`), the baseline in ``s2`` (part 2's summaries).

    r_c_eff = a + b log10(k_n / k_n,pub) by weighted least squares (weights 1 / SE^2,
    :func:`_common.weighted_fit`: the SE scaled by (chi^2 / dof)^(1/2) above 1), the slope's two-sided p
    from Student's t with n - 2 dof; and the end points (the softest against the stiffest): their difference
    in combined SE and Welch's t test on the configurations' r_span (``r_span_of(name)``: those values,
    default from the stored records). The same line for Z and the solid fraction. Cost O(configurations).

    Returns
    -------
    dict or None
        rows [(name, k_n / k_n,pub, summary)], and for "r_span", "Z", "phi": slope, slope_se, slope_ci,
        p_slope, chi2, dof; ends (the two names), diff (soft minus stiff), diff_se, diff_in_se, p_welch;
        None with fewer than three ensembles.
    """
    from scipy import stats
    rows = []
    for name, f in KN_SERIES.items():
        a = (s2 if name in PART2 else s3).get(name)
        if a is not None:
            rows.append((name, f * KN_ROW_OF_PUBLISHED, a))
    if len(rows) < 3:
        return None
    x = np.log10([t[1] for t in rows])
    out = dict(rows=rows, n=len(rows))
    for q in ("r_span", "Z", "phi"):
        y = np.array([t[2][q] for t in rows], dtype=float)
        se = np.array([t[2][q + "_se"] for t in rows], dtype=float)
        w = weighted_fit(lambda x, a, b: a + b * x, x, y, se, np.polyfit(x, y, 1)[::-1])
        b, b_se, b_half = w["p"][1], w["se"][1], w["half"][1]
        out[q] = dict(slope=float(b), slope_se=float(b_se), slope_ci=[float(b - b_half), float(b + b_half)],
                      p_slope=float(2.0 * stats.t.sf(abs(b / b_se), w["dof"])), chi2=w["chi2"], dof=w["dof"])
    soft, stiff = rows[0], rows[-1]
    d = soft[2]["r_span"] - stiff[2]["r_span"]
    d_se = float(np.hypot(soft[2]["r_span_se"], stiff[2]["r_span_se"]))

    def rspan(name):
        rec = load(name)
        cfg = rec["configs"]
        v = np.asarray(group_means([float(c["r_span"]) for c in cfg], [c["job"] for c in cfg]), dtype=float)
        return v[np.isfinite(v)]
    r_span_of = r_span_of or rspan
    welch = stats.ttest_ind(r_span_of(soft[0]), r_span_of(stiff[0]), equal_var=False)
    out.update(ends=(soft[0], stiff[0]), diff=float(d), diff_se=d_se, diff_in_se=float(d / d_se),
               p_welch=float(welch.pvalue))
    # the published protocol's end points (KN_PUBLISHED_CHECK), against the fast protocol's same pair
    pub = [s3.get(k) for k in KN_PUBLISHED_CHECK]
    if all(a is not None for a in pub):
        fast = [s3.get(k) for k in KN_PUBLISHED_CHECK.values()]
        dp = pub[0]["r_span"] - pub[1]["r_span"]
        dp_se = float(np.hypot(pub[0]["r_span_se"], pub[1]["r_span_se"]))
        df = fast[0]["r_span"] - fast[1]["r_span"] if all(a is not None for a in fast) else float("nan")
        df_se = float(np.hypot(fast[0]["r_span_se"], fast[1]["r_span_se"])) if np.isfinite(df) else float("nan")
        out["published"] = dict(names=list(KN_PUBLISHED_CHECK), rows=pub, diff=float(dp), diff_se=dp_se,
                                p_welch=float(stats.ttest_ind(r_span_of(list(KN_PUBLISHED_CHECK)[0]),
                                                              r_span_of(list(KN_PUBLISHED_CHECK)[1]),
                                                              equal_var=False).pvalue),
                                fast_diff=float(df), fast_diff_se=df_se,
                                protocol_diff_in_se=float((dp - df) / np.hypot(dp_se, df_se)))
    return out


def p_of_r(configs, r):
    """P(r) of the configurations' records (:func:`granperc.stats.fss.percolation_probability`: the fraction whose
    r_span >= r; one that never percolates counts as below every r)."""
    return percolation_probability([float(c["r_span"]) for c in configs], r)


def figure_part3(s3, fss3, s2, outdir=FIGURES, root=None):
    """P(r) of every part 3 variant and of the baseline at L = 20; r_c against Z over all of part 3 (the
    variants' r_c_eff at L = 20 and the FSS r_c of the three friction coefficients against Z at L = 30);
    and r_c(mu); one PNG, or None without records. ``s3``: :func:`compute` of :data:`PART3_ALL`; ``fss3``:
    :func:`compute_part3_fss`; ``s2``: part 2's summaries (the baseline at L = 20); ``root``: part 3's
    records root (default its :data:`RESULTS_OF`)."""
    pts = [(name, s3[name]) for name in PART3 if name in s3]
    if "iso2d-L20" in s2:
        pts.append(("baseline", s2["iso2d-L20"]))
    if not pts and not any(v["per_L"] for v in fss3.values()):
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ap, a0, a1) = plt.subplots(1, 3, figsize=(15, 5.3))
    rf = np.linspace(0.3, 1.0, 701)
    for name in [n for n, _ in pts]:
        rec = load("iso2d-L20") if name == "baseline" else load(name, root)
        if rec is not None:
            ap.plot(rf, p_of_r(rec["configs"], rf), label=f"{name} ({len(rec['configs'])})",
                    color="k" if name == "baseline" else None, lw=1.6 if name == "baseline" else 1.0)
    ap.set_xlabel("r")
    ap.set_ylabel("P(r), L = 20")
    ap.legend(fontsize=7)
    for name, a in pts:
        a0.errorbar([a["Z"]], [a["r_span"]], xerr=[a["Z_se"]], yerr=[a["r_span_se"]], marker="o", ms=4,
                    color="C0", capsize=2)
        a0.annotate(name, (a["Z"], a["r_span"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    fit = rc_against_z(s3, fss3)
    if fit is not None:
        zz = np.array([min(a["Z"] for _, a in pts), max(a["Z"] for _, a in pts)])
        a0.plot(zz, fit["intercept"] + fit["slope"] * zz, "--", color="C0", lw=0.8,
                label=f"r_c_eff(20) = a + b Z: b = {fit['slope']:.3f} +- {fit['slope_se']:.3f}, "
                      f"chi2/dof = {fit['chi2']:.1f}/{fit['dof']}")
    labelled = set()
    for mu, v in fss3.items():
        if "r_c" in v and 30 in v["per_L"]:
            z = v["per_L"][30]
            a0.errorbar([z["Z"]], [v["r_c"]], xerr=[z["Z_se"]], yerr=[[v["r_c"] - v["r_c_ci"][0]],
                        [v["r_c_ci"][1] - v["r_c"]]], marker="s", mfc="none", color="C3", capsize=2,
                        label=None if "fss" in labelled else "FSS r_c (L = 10-30) against Z at L = 30,\n"
                        "95 %: regression (thin), bootstrap (thick)")
            a1.errorbar([mu], [v["r_c"]], yerr=[[v["r_c"] - v["r_c_ci"][0]], [v["r_c_ci"][1] - v["r_c"]]],
                        marker="s", color="C3", capsize=3, lw=0.8,
                        label=None if "fss" in labelled else "r_c (FSS), 95 %:\nregression (thin), bootstrap (thick)")
            # the bootstrap interval as a thick bar over the regression's (one residual dof: t = 12.7)
            for ax, x in ((a0, z["Z"]), (a1, mu)):
                ax.plot([x, x], v["r_c_ci_boot"], color="C3", lw=4, alpha=0.5, solid_capstyle="butt")
            labelled.add("fss")
        for L, q in sorted(v["per_L"].items()):
            j = sorted(MU_FSS[mu]).index(L)
            a1.errorbar([mu * (1 + 0.04 * (j - 1))], [q["r_c_eff"]], yerr=[q["r_c_eff_se"]], marker=".",
                        color=f"C{j}", lw=0.8, label=None if L in labelled else f"r_c_eff, L = {L}")
            labelled.add(L)
    a0.set_xlabel("Z (rattlers excluded)")
    a0.set_ylabel("r_c_eff (L = 20; circles) or r_c (squares)")
    a1.set_xscale("log")
    # the friction coefficients of the FSS as the only ticks, whichever of them have records yet
    from matplotlib.ticker import FixedLocator, FixedFormatter, NullLocator
    a1.set_xlim(0.7 * min(MU_FSS), 1.4 * max(MU_FSS))
    a1.xaxis.set_major_locator(FixedLocator(sorted(MU_FSS)))
    a1.xaxis.set_major_formatter(FixedFormatter([f"{mu:g}" for mu in sorted(MU_FSS)]))
    a1.xaxis.set_minor_locator(NullLocator())
    a1.set_xlabel(r"$\mu$")
    a1.set_ylabel("critical linearity")
    for ax in (a0, a1):
        if ax.get_legend_handles_labels()[0]:
            # below the axes: the FSS bars span most of the height wherever their mu or Z falls
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=1 if ax is a0 else 2)
        else:
            ax.text(0.03, 0.95, "no FSS yet", ha="left", va="top", transform=ax.transAxes, fontsize=8)
    fig.suptitle("Part 3: P(r) of the variants at L = 20, the critical linearity against Z over all of part 3, and "
                 "r_c(mu) (mean +- SE; FSS 95 %)",
                 fontsize=9)
    fig.tight_layout()
    path = _save(fig, os.path.join(outdir, "reproduction_part3_rc.png"))
    plt.close(fig)
    return path


def figures(root=None, outdir=FIGURES, summaries=None):
    """The part 4 PNGs from the stored records (``summaries``: those of :func:`compute` when already made);
    returns their paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = {s: load(s, root) for s in SYSTEMS}
    recs = {s: r for s, r in recs.items() if r is not None}
    if not recs:
        return []
    paths = []
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True)
    for ax, scene in zip(axes.flat, SYSTEMS):
        ax.set_title(scene)
        if scene not in recs:
            ax.text(0.5, 0.5, "not run", ha="center", transform=ax.transAxes)
            continue
        rec = recs[scene]
        g = group_means(rec["fbar"], rec["groups"])
        m, se, _ = _mean_se(g)
        s = summaries[scene] if summaries and scene in summaries else summarize(scene, rec)
        ax.fill_between(rec["r"], m - se, m + se, alpha=0.3)
        ax.plot(rec["r"], m, lw=1.2)
        ax.axvspan(*s["r_peak_ci"], color="C3", alpha=0.15)
        ax.axvline(s["r_peak"], color="C3", lw=1, label=f"r* = {s['r_peak']:.2f} [{s['r_peak_ci'][0]:.2f}, "
                   f"{s['r_peak_ci'][1]:.2f}]")
        ax.set_ylabel(r"$\bar F_n(r)$" + (r" ($\Delta F_n$)" if SYSTEMS[scene]["weight"] == "dfn" else ""))
        ax.legend(fontsize=7, loc="upper left")
    for ax in axes[-1]:
        ax.set_xlabel("r")
    fig.suptitle(f"Part 4: mean cluster force, {N_CONFIG} configurations per system (mean +- SE; "
                 "peak with its 95 % bootstrap interval)", fontsize=9)
    fig.tight_layout()
    paths.append(_save(fig, os.path.join(outdir, "reproduction_part4_fbar.png")))
    plt.close(fig)

    two_d = [s for s in SYSTEMS if SYSTEMS[s]["dim"] == 2 and s in recs and "pcl" in recs[s]]
    if two_d:
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for scene in two_d:
            rec = recs[scene]
            m, se, _ = _mean_se(group_means(rec["pcl"], rec["pcl_groups"]))
            ax.errorbar(rec["pcl_theta"], m, yerr=se, marker=".", ms=3, lw=1, capsize=0,
                        label=f"{scene} (r* = {rec['pcl_r']:.2f})")
        ax.set_xlabel(r"$\theta$ (degrees, x-y plane, modulo 180)")
        ax.set_ylabel(r"$P_{cl}(\theta, r^*)$")
        ax.legend(fontsize=7)
        fig.tight_layout()
        paths.append(_save(fig, os.path.join(outdir, "reproduction_part4_pcl.png")))
        plt.close(fig)

    walls = [s for s in SYSTEMS if SYSTEMS[s]["profiles"] and s in recs and "profiles" in recs[s]]
    if walls:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.5), sharey=True)
        for scene in walls:
            z, tm, tse, sm, sse, _ = profile_table(recs[scene])
            axes[0].errorbar(tm, z, xerr=tse, marker="o", ms=3, lw=1, label=scene)
            axes[1].errorbar(sm, z, xerr=sse, marker="o", ms=3, lw=1, label=scene)
        axes[0].set_xlabel(r"$\theta(z)$ at r* (degrees to the horizontal)")
        axes[1].set_xlabel(r"$\sigma_{yz}(z)$ ($m_p g / d_p^2$)")
        axes[0].set_ylabel("z (d_p, height of the bin centre)")
        axes[0].legend(fontsize=7)
        fig.tight_layout()
        paths.append(_save(fig, os.path.join(outdir, "reproduction_part4_walls.png")))
        plt.close(fig)
    return paths


def figure_sizes(series, fits, nu, r_c=None, outdir=FIGURES):
    """r*(L) of every size series (:func:`peak_series`) against L^(-1/nu), with the fits at fixed ``nu``
    (``fits``: {system: :func:`peak_fits`}, label "nu = part 2") and part 2's FSS r_c (``r_c``: (value, ci))
    on the axis L^(-1/nu) = 0; returns the PNG's path (None without a series of 2 or more sizes)."""
    if not any(len(rows) > 1 for rows in series.values()):
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    for k, (name, rows) in enumerate(series.items()):
        x = np.array([float(t[0]) ** (-1.0 / nu) for t in rows])
        y = np.array([t[2]["r_peak"] for t in rows])
        lo = y - np.array([t[2]["r_peak_ci"][0] for t in rows])
        hi = np.array([t[2]["r_peak_ci"][1] for t in rows]) - y
        ax.errorbar(x + 0.002 * (k - 3), y, yerr=[lo, hi], fmt="os^vDP*"[k % 7] + "-", ms=4, lw=0.8, capsize=2,
                    color=f"C{k}", label=name)
        f = (fits.get(name) or {}).get("fixed", {}).get("nu = part 2")
        if f and f["dof"] >= 0 and len(rows) > 1:
            xx = np.linspace(0.0, x.max(), 50)
            ax.plot(xx, f["r_inf"] + f["a"] * xx, ls=":", lw=0.8, color=f"C{k}")
    if r_c is not None:
        v, ci = r_c
        ax.errorbar([0.0], [v], yerr=[[v - ci[0]], [ci[1] - v]], fmt="k*", ms=10, capsize=3,
                    label=f"iso2d FSS r_c = {v:.3f}")
    ax.set_xlabel(f"L^(-1/nu), nu = {nu:.3f} (part 2's FSS); L: 2W of the silos, column and bed, the box's L")
    ax.set_ylabel("r* = argmax Fbar_n (95 % bootstrap)")
    ax.set_xlim(left=-0.01)
    ax.legend(fontsize=7, loc="lower left", ncol=2)
    fig.tight_layout()
    path = _save(fig, os.path.join(outdir, "reproduction_part4_sizes.png"))
    plt.close(fig)
    return path


def _save(fig, path):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path[:-4] + ".tmp.png"
    fig.savefig(tmp, dpi=110, metadata={"Software": None})
    os.replace(tmp, path)
    return path


def paper_table(scene, n, out):
    """Write ``out``: seeds 1..n of the paper row of scenarios/SCENE.table (the publication's scale and
    protocol; every other column as in that row; ``outdir`` left to the campaign). Returns ``out``."""
    from granperc.campaign.table import read_table
    from granperc.outputs import atomic_write_text
    rows = read_table(os.path.join(REPO, "scenarios", f"{scene}.table"))
    row = rows[0].values
    names = [k for k in row if k not in ("description", "outdir", "seed")] + ["seed"]
    lines = [f"# Seeds 1-{n} of the paper row of scenarios/{scene}.table (studies/reproduction_dem.py paper-table)",
             "description " + " ".join(names)]
    lines += [" ".join([f"{row.get('description') or scene}-s{s}"] + [row[k] if k != "seed" else str(s) for k in names])
              for s in range(1, n + 1)]
    atomic_write_text(out, "\n".join(lines) + "\n")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cmd", choices=("run", "records", "paper-table"),
                    help="run: campaigns then records; records: records of finished campaigns; paper-table: "
                         "write --count seeds of a scene's paper row to -o (the part 5 cluster runs)")
    ap.add_argument("-o", "--out", default=None, help="paper-table: the table to write")
    ap.add_argument("--systems", "--scenes", default=None,
                    help="comma-separated part 3 variants or part 4 systems (default: all of --part, in order)")
    ap.add_argument("--part", type=int, choices=(2, 3, 4), default=4, help="the part whose systems are the default")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--count", type=int, default=None, help="at most this many configurations (tests)")
    a = ap.parse_args(argv)
    if a.cmd == "paper-table":
        if not (a.systems and a.out and a.count):
            ap.error("paper-table needs --systems SCENE, --count N and -o TABLE")
        print(paper_table(a.systems, a.count, a.out))
        return 0
    groups = {2: PART2, 3: PART3_ALL, 4: {**SYSTEMS, **SIZES4}}
    names = [s for s in (a.systems or ",".join(groups[a.part])).split(",") if s]
    bad = [s for s in names if not any(s in g for g in groups.values())]
    if bad:
        ap.error(f"unknown system(s): {', '.join(bad)} ("
                 + "; ".join(f"part {k}: {', '.join(g)}" for k, g in groups.items()) + ")")
    if a.cmd == "run":
        failed = run_all(names, a.workers, a.count)
        if failed:
            print(f"reproduction: {len(failed)} system(s) without records:\n  " + "\n  ".join(failed), file=sys.stderr)
            return 1
        return 0
    for s in names:
        part = spec_of(s)["part"]
        out = records(s, campaign_dir(s, CACHE_OF[part]), os.path.join(RESULTS_OF[part], s))
        print(f"part {part}: {s}: records in {os.path.relpath(out, REPO)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
