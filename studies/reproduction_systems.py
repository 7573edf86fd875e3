# -*- coding: utf-8 -*-
"""The systems of the reproduction's DEM parts (docs/reproduction.md; run by ``reproduction_dem.py``): the
protocols of parts 2 (:data:`PART2`), 3 (:data:`PART3`, :data:`PART3_FSS`) and 4 (:data:`SYSTEMS`, :data:`SIZES4`),
where they live, their yade-batch tables (:func:`table`, :func:`paper_table`), their cost (:func:`cpu_s_per_config`).
"""

from __future__ import annotations

import os

import numpy as np

import pointforce_noise
from granperc.outputs import atomic_write_text, read_json

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)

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
#: The version of what :func:`~reproduction_records.records` writes (run.json's ``records_version``); change it
#: when that changes.
RECORDS_VERSION = 2
#: Part 2: the standard error of r_c_eff each size must reach (the issue), and the most a campaign grows beyond its
#: plan to reach it (the plan's sd(r_span) came from 10-20 seeds: L = 20 measured 0.058 against the plan's 0.032).
SE_TARGET = 0.005
SE_GROW_MAX = 3.0
BOOT_SEED = 11


def _shear2d_fast(**over):
    """The validated fast shear2d protocol (speed-accuracy point ``fast``) with ``over`` (e.g. another L)."""
    def params():
        import speed_accuracy_config as cfg
        return cfg.point_params("shear2d", "fast", **over)
    return params


#: Part 4: system -> protocol. ``scene``: scenarios/SCENE.py; ``params``: the table's parameters but the seed (a
#: callable: computed when the table is written); ``weight``: the analysis' contact force; ``profiles``: the
#: wall-profile bin width or None; ``what``: the report's description; ``part``: the report's part.
SYSTEMS = {
    "uniaxial2d": dict(params={}, weight="fn", dim=2, profiles=None,
                       what="uniaxial compression 2D, L = 20 (small default: ramp 100, KE/grain 1e-6)"),
    "shear2d": dict(params=_shear2d_fast(), weight="fn", dim=2, profiles=None,
                    what="plane shear 2D, L = 10, the validated fast protocol (docs/speed-accuracy.md, I = 1e-3), "
                         "5 steady-state states per run"),
    "silo2d": dict(params={}, weight="fn", dim=2, profiles=2.0,
                   what="silo 2D, 2W = 10, H = 20 (small default, KE/grain 1e-6)"),
    "silo3d": dict(params={}, weight="fn", dim=3, profiles=2.0,
                   what="silo 3D, 2W = 6, L = 6, H = 12 (small default)"),
    "column3d": dict(params={}, weight="fn", dim=3, profiles=2.0,
                     what="sheared column 3D, 2W = 6, D = 6, H = 12 (small default, 3 states at strain 1-2 in "
                          "steady state; profiles along the stationary wall)"),
    # every point-force bed is static at the published KE/grain < 1e-12: at the small default's 1e-6 the bed's
    # creep between the two states is larger than its response to the force (studies/pointforce_noise.py)
    "pointforce2d": dict(params=dict(keStop=1e-12), weight="dfn", dim=2, profiles=None,
                         what="point force 2D, 2W = 20, H = 10 (small default, KE/grain < 1e-12), Delta F_n > 0 "
                              "weighting"),
}
#: The campaign's per-state analysis besides the defaults and the weight: every directed contact a seed.
ANALYSIS = dict(seed_fraction="all")


def _iso2d_row_L20(L=20.0, **over):
    """The iso2d table row's protocol at size ``L`` with ``over`` changed (``kn_factor``: k_n x f, gamma_n x f^(1/2)).

    With ``kn_factor`` the changed stiffness goes through ``point_params``, which derives the stage runner's
    period in steps from the time step (dt ~ t_coll ~ k_n^(-1/2)): the period in time units stays the row's."""
    def params():
        import speed_accuracy_config as cfg
        point = cfg.FAST_TABLE_POINT["iso2d"]
        p = cfg.point_params("iso2d", point, L=float(L))
        if "kn_factor" in over:
            f = over["kn_factor"]
            p = cfg.point_params("iso2d", point, L=float(L), kn=p["kn"] * f,
                                 gammaN=p["gammaN"] * f ** 0.5)   # the restitution kept
        p.update({k: v for k, v in over.items() if k != "kn_factor"})
        return p
    return params


#: Part 4's size series (issue 30, A; docs/reproduction.md): each anisotropic system at larger sizes with its
#: geometry's shape kept. ``series``: the part 4 system that is its smallest size; ``size``: the linear size of
#: the fits of r*(L) (2W for the silos, the bed and the column, L for the boxes); ``n``: the first campaign's
#: size; ``tMax`` (a failure cutoff only: it changes no state) grows with the fill.
SIZES4 = {
    "silo2d-W20": dict(series="silo2d", size=20, n=30, params=dict(width=20.0, height=40.0, tMax=4000.0),
                       what="silo 2D, 2W = 20, H = 40 (KE/grain 1e-6)"),
    # 2W = 30: the series' fourth size (a free exponent and two residual dof in the r*(L) fit)
    "silo2d-W30": dict(series="silo2d", size=30, n=30, params=dict(width=30.0, height=60.0, tMax=6000.0),
                       what="silo 2D, 2W = 30, H = 60 (KE/grain 1e-6)"),
    "silo2d-W40": dict(series="silo2d", size=40, n=20, params=dict(width=40.0, height=80.0, tMax=8000.0),
                       what="silo 2D, 2W = 40, H = 80 (KE/grain 1e-6)"),
    "pointforce2d-W40": dict(series="pointforce2d", size=40, n=30,
                             params=dict(W2=40.0, H=20.0, keStop=1e-12, tMax=1000.0),
                             what="point force 2D, 2W = 40, H = 20, KE/grain < 1e-12, Delta F_n > 0 weighting"),
    # the bed at 2W = 80 fills from the height of 2W = 40's (phi0 0.2, not 0.1): falling from twice as high, every
    # grain reached the floor at about 22 d_p per unit time, and all 9 finished jobs failed on the overlap guard
    # (0.102-0.119 d_p > 0.1; 2W = 40's largest was 0.051); it stops at KE/grain < 1e-13, past the published 1e-12:
    # at 1e-12 the null's far-field |Delta F_n| is 0.44 of the response's (studies/pointforce_noise.py); at 2W = 40
    # 1e-13 takes it from 0.26 to 0.03 and leaves the response as it is (near 0.0919, far 0.0196 at both)
    # (an hour of CPU a bed: a restart checkpoint every 50 time units, about 10 a run, carried across sessions)
    "pointforce2d-W80": dict(series="pointforce2d", size=80, n=20,
                             params=dict(W2=80.0, H=40.0, phi0=0.2, keStop=1e-13, tMax=3000.0, checkpointEvery=50.0),
                             what="point force 2D, 2W = 80, H = 40 (filled from 2W = 40's height: phi0 0.2), KE/grain < "
                                  "1e-13 (past the published 1e-12: its creep), Delta F_n > 0 weighting"),
    # uniaxial compression stops on the load-bearing grains' KE at every size (docs: spinning rattlers at L = 30);
    # L = 50 is the series' fourth size (L = 40's states were final at t <= 178 of tMax = 800)
    **{f"uniaxial2d-L{L}": dict(series="uniaxial2d", size=L, n=n, params=dict(L=L, keGrains="bearing", tMax=800.0),
                                what=f"uniaxial compression 2D, L = {L} (ramp 100, load-bearing KE/grain 1e-6)")
       for L, n in ((20, 30), (30, 30), (40, 20), (50, 20))},
    "silo3d-W12": dict(series="silo3d", size=12, n=20, params=dict(width=12.0, length=12.0, height=24.0, tMax=4000.0),
                       what="silo 3D, 2W = 12, L = 12, H = 24"),
    "column3d-W12": dict(series="column3d", size=12, n=20, params=dict(width=12.0, length=12.0, height=24.0),
                         what="sheared column 3D, 2W = 12, D = 12, H = 24 (3 states at strain 1-2)"),
    "shear2d-L20": dict(series="shear2d", size=20, n=30, params=_shear2d_fast(L=20),
                        what="plane shear 2D, L = 20, the validated fast protocol at I = 1e-3, 5 steady-state states"),
}
#: The half-width of r*'s 95 % bootstrap interval a part 4 system grows to (issue 30), and the most it grows.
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
}
PART3.update({f"kn{f:g}": dict(params=_iso2d_row_L20(kn_factor=f), what=f"k_n x {f:g}, gamma_n x {f:g}^(1/2)",
                               cost=f ** 0.5, n=100) for f in (0.3, 3.0, 10.0)})


def _iso2d_published_L20(kn_pub_factor):
    """The published protocol at L = 20 (``refL20``), k_n x ``kn_pub_factor``, gamma_n x its root, no KE snapshots."""
    def params():
        import speed_accuracy_config as cfg
        p = cfg.point_params("iso2d", "refL20", **cfg._kn(kn_pub_factor))
        p.update(keSnapshots="", keContinue=0.0)
        return p
    return params


#: The measured cost of the published protocol at L = 20 against the table row's (refL20, fast300kn05L20: CPU-s per seed).
PUBLISHED_L20_COST = 1139.3 / 138.4
#: The stiffness test's check with the published protocol (issue 30, B): the same end points, 10 seeds each.
PART3.update({name: dict(params=_iso2d_published_L20(f), n=10, cost=PUBLISHED_L20_COST * f ** 0.5 / 0.5 ** 0.5,
                         what="the published protocol (dt = t_coll/50, ramp 940, load-bearing KE < 1e-11), "
                              f"k_n x {f:g} of the published, gamma_n x {f:g}^(1/2)")
              for name, f in (("kn0.3-pub", 0.15), ("kn3-pub", 1.5))})
#: The stiffness test (issue 30, B): the L = 20 ensembles at four k_n -> the table row's k_n factor (the row has
#: :data:`KN_ROW_OF_PUBLISHED` x the published k_n); the baseline is part 2's L = 20.
KN_SERIES = {"kn0.3": 0.3, "iso2d-L20": 1.0, "kn3": 3.0, "kn10": 10.0}
KN_ROW_OF_PUBLISHED = 0.5
#: The published protocol's check of the stiffness trend: its system -> the fast protocol's at the same k_n.
KN_PUBLISHED_CHECK = {"kn0.3-pub": "kn0.3", "kn3-pub": "kn3"}
#: The L = 20 ensembles whose wall stress or stiffness differs from the baseline's: the dimensionless pressure
#: sigma / k_n of each is :func:`pressure_of` (issue 30, B: does k_n act through sigma / k_n alone?).
PRESSURE_SERIES = ("sigma0.8", "sigma7.5", *KN_SERIES)


def scene_default(scene, name):
    """The default of parameter ``name`` in scenarios/SCENE.py's ``DEFAULTS = dict(...)``, read without YADE (ast)."""
    import ast
    path = os.path.join(REPO, "scenarios", scene + ".py")
    with open(path) as f:
        tree = ast.parse(f.read(), path)
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "DEFAULTS" for t in node.targets):
            return next(ast.literal_eval(k.value) for k in node.value.keywords if k.arg == name)
    raise KeyError(f"{path}: no DEFAULTS")


def pressure_of(name):
    """sigma / k_n of an iso2d L = 20 ensemble (part 3's or part 2's ``iso2d-L20``), over the baseline's."""
    def ratio(p):
        return float(p.get("sigma", scene_default("iso2d", "sigma"))) / float(p["kn"])
    spec = PART3.get(name) or PART2[name]
    return ratio(spec["params"]()) / ratio(PART2["iso2d-L20"]["params"]())
for _name, _s in SYSTEMS.items():
    # each part 4 system grows until r*'s interval is +-PEAK_HW_TARGET (issue 30: at every size of its series)
    _s.update({k: _s.get(k, v) for k, v in (("part", 4), ("peak_grow", True), ("scene", _name))})
for _s in PART3.values():
    # no second pass at r* (pcl=False, as parts 2 and 3's FSS): nothing in the report reads a variant's P_cl, and
    # without it records kept from an earlier campaign merge with new states whatever r* they move to
    _s.update(scene="iso2d", weight="fn", dim=2, profiles=None, part=3, jam=True, pcl=False)
    _s["what"] = "iso2d, L = 20, " + ("" if _s["what"].startswith("the published") else "table row's protocol, ") \
        + _s["what"]


#: Part 2: L -> configurations of the 2D isotropic FSS (docs/reproduction.md, part 2: a standard error of
#: r_c_eff <= 0.005, i.e. (sd(r_span) / 0.005)^2 and at least 50, sd from the sweep's records). L = 50 runs once
#: its own validation passed (``reproduction.part2_sizes``).
PART2_SIZES = {10: 354, 20: 52, 30: 52, 40: 50, 50: 50}
PART2 = {f"iso2d-L{L}": dict(params=_iso2d_row_L20(L=float(L)), scene="iso2d", weight="fn", dim=2, profiles=None,
                             part=2, n=n, L=L, extra=True, pcl=False, jam=True,
                             what=f"iso2d, L = {L}, the table row's protocol (speed-accuracy point fast300kn05L20)")
         for L, n in PART2_SIZES.items()}


#: Part 3's FSS of r_c at L = 10, 20, 30 for three friction coefficients: mu -> {L: system} (mu = 0.5: part 2's;
#: L = 20: the part 3 variants); :data:`PART3_FSS` for a standard error of r_c_eff of about 0.01 per size
#: ((sd(r_span) / 0.01)^2 with part 2's sd, at least 30).
PART3_FSS_N = {10: 90, 30: 30}
MU_FSS = {mu: {10: f"mu{mu}-L10", 20: f"mu{mu}", 30: f"mu{mu}-L30"} for mu in (0.1, 1.0)}
MU_FSS[0.5] = {10: "iso2d-L10", 20: "iso2d-L20", 30: "iso2d-L30"}
MU_FSS = dict(sorted(MU_FSS.items()))
PART3_FSS = {f"mu{mu}-L{L}": dict(params=_iso2d_row_L20(L=float(L), mu=mu), scene="iso2d", weight="fn", dim=2,
                                  profiles=None, part=3, n=n, L=L, pcl=False, jam=True,
                                  what=f"iso2d, L = {L}, table row's protocol, mu = {mu}")
             for mu in (0.1, 1.0) for L, n in PART3_FSS_N.items()}
#: The stiffness test at L = 30 (issue 30, B, budget permitting; after part 4's 3D systems and shear2d): the
#: ends of the factor-10 pair (k_n x 0.3 and x 3 of the row: 0.15 and 1.5 of the published), 60 configurations
#: each, the row's stage-runner period in time; the middle is part 2's iso2d-L30.
KN_L30 = {f"kn{f:g}-L30": dict(params=_iso2d_row_L20(L=30.0, kn_factor=f), scene="iso2d", weight="fn", dim=2,
                               profiles=None, part=3, n=60, L=30, cost=f ** 0.5, pcl=False, jam=True,
                               what=f"iso2d, L = 30, table row's protocol, k_n x {f:g}, gamma_n x {f:g}^(1/2)")
          for f in (0.3, 3.0)}
#: Every campaign of part 3: the variants, the FSS sizes, then the stiffness pair at L = 30.
PART3_ALL = {**PART3, **PART3_FSS, **KN_L30}


#: CPU-seconds per configuration of the table row's protocol at L before a campaign at that L has run
#: (docs/reproduction.md, part 2's plan; L = 40 scaled from 30 as the old row's, x 1.78; L = 50 from part 2's
#: measured costs: iso2d-L40's 375 x (50/40)^2.1, the exponent of the measured step from iso2d-L30's 205).
PLAN_CPU_S = {10: 48.0, 20: 138.0, 30: 296.0, 40: 527.0, 50: 600.0}


#: The point-force noise study's records (studies/pointforce_noise.py): one measured job per bed and keStop.
NOISE_RECORDS = pointforce_noise.RECORDS


def probe_cpu_s(name, records=None):
    """CPU-seconds of the noise study's force run of the same bed as point-force size ``name`` (2W, H and the
    all-grain KE criterion the same; seed 1), or None: the run at its keStop, else the one at the strictest looser
    keStop (a lower bound). Settling to KE/grain < 1e-12 grows faster than the bed (2W = 40 -> 80: 23x, not the 8x
    of (size)^3), so one measured job of the bed is the better estimate."""
    spec = spec_of(name)
    if spec.get("series", name) != "pointforce2d":
        return None
    if records is None:
        records = read_json(NOISE_RECORDS) if os.path.exists(NOISE_RECORDS) else {}
    p = params_of(name)
    same = [c for c in records.get("cases", []) if c["pointForce"] == 1.0 and c.get("keGrains", "all") == "all"
            and c["W2"] == p.get("W2", 20.0) and c["H"] == p.get("H", 10.0) and c["keStop"] >= p["keStop"]]
    if not same:
        return None
    return float(min(same, key=lambda c: c["keStop"])["cpu_s"])


def cpu_s_per_config(name, meta_of=None):
    """CPU-seconds per configuration of ``name`` (None when not known): its measured mean, else a point-force bed's
    job measured by the noise study (:func:`probe_cpu_s`), else part 2's at its L or :data:`PLAN_CPU_S` times its
    ``cost``; a size series' from its members. ``meta_of``: run.json by name."""
    meta_of = meta_of or load_meta
    spec = spec_of(name)

    def measured(n):
        m = meta_of(n) or {}
        k = int(m.get("n_jobs_done") or 0)
        return float(m["cpu_h"]) * 3600.0 / k if k and m.get("cpu_h") else None

    own = measured(name)
    if own is not None:
        return own
    probe = probe_cpu_s(name)
    if probe is not None:
        return probe
    if spec.get("series"):
        # a size series: the largest measured smaller member's cost x (size ratio)^(dim + 1) (grains ~ size^dim,
        # settling time ~ size); shear2d's ^2 (the same strain window at the same shear rate)
        if spec["size"] == SIZE_OF[spec["series"]]:   # the small default's size again: its own measured cost
            return measured(spec["series"])
        members = [(SIZE_OF[spec["series"]], spec["series"])] + [
            (o["size"], k) for k, o in SIZES4.items() if o["series"] == spec["series"] and o["size"] < spec["size"]]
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
    for group in (SYSTEMS, SIZES4, PART3, PART3_FSS, KN_L30, PART2):
        if name in group:
            return group[name]
    raise SystemExit(f"reproduction: unknown system {name!r} (part 2: {', '.join(PART2)}; part 3: "
                     f"{', '.join(PART3_ALL)}; part 4: {', '.join(SYSTEMS)}; its size series: {', '.join(SIZES4)})")


def params_of(name):
    p = spec_of(name)["params"]
    return dict(p() if callable(p) else p)


def table(name, n, cache=CACHE, skip=()):
    """The path of system ``name``'s yade-batch table under ``cache``: seeds 1..n but ``skip``, rewritten on change."""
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
    if read_text(path) != text:
        atomic_write_text(path, text)
    return path


def read_text(path):
    """The text of file ``path``, or None when it cannot be read."""
    try:
        with open(path) as f:
            return f.read()
    except OSError:
        return None


def campaign_dir(scene, root=CACHE):
    return os.path.join(root, scene)


def load_meta(scene, root=None, any_protocol=False):
    """The run.json of system ``scene``'s records ({} when none, or of another protocol unless ``any_protocol``)."""
    meta = read_json(os.path.join(root or RESULTS_OF[spec_of(scene)["part"]], scene, "run.json")) or {}
    return {} if meta and not any_protocol and meta.get("protocol") != params_of(scene) else meta


def paper_table(scene, n, out):
    """Write ``out``: seeds 1..n of the paper row of scenarios/SCENE.table (``outdir`` left to the campaign)."""
    from granperc.campaign.table import read_table
    row = read_table(os.path.join(REPO, "scenarios", f"{scene}.table"))[0].values
    names = [k for k in row if k not in ("description", "outdir", "seed")] + ["seed"]
    lines = [f"# Seeds 1-{n} of the paper row of scenarios/{scene}.table (studies/reproduction_dem.py paper-table)",
             "description " + " ".join(names)]
    lines += [" ".join([f"{row.get('description') or scene}-s{s}"] + [row[k] if k != "seed" else str(s) for k in names])
              for s in range(1, n + 1)]
    atomic_write_text(out, "\n".join(lines) + "\n")
    return out
