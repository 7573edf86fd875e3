#!/usr/bin/python3
"""Minimum ensemble sizes for stable P(r), S(r) and r_c_eff: one command.

    /usr/bin/python3 studies/ensemble_size_study.py            # full run (~5 min the first time)
    /usr/bin/python3 studies/ensemble_size_study.py --quick    # small RGG ensembles, output in studies/cache/

Data: the DEM records of the speed/accuracy sweep (``studies/results/speed_accuracy/runs.jsonl``, read
only; every (scene, point, L) with at least ``--min-units`` seeds is one data set, the shear states of one
seed resampled together), DEM state directories (``--states``), and ``granperc.generators.rgg`` ensembles
(per-configuration results cached in ``studies/cache/ensemble_size/``, git-ignored). Method
(subsamples without replacement, ``granperc.stats.ensemble_size``; spreads over the finite-population
factor sqrt((N - n)/(N - 1)) against the binomial / CLT expectation and the tolerances; the seed-fraction
part): docs/ensemble-size.md.

Outputs: ``studies/results/ensemble_size.json``, ``docs/figures/ensemble_size.png`` and the results block
of ``docs/ensemble-size.md`` (between its markers; the prose around it is written by hand). The minimum
sizes in the code (``granperc/stats/ensemble_size.py``: MIN_CONFIGURATIONS, TOLERANCES, MIN_SEEDS) are set
by hand from these numbers; the script says whether the code's values still cover the measured ones.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
import warnings  # noqa: E402

import numpy as np  # noqa: E402

# erf fits of tiny subsamples (P_n a step function) make scipy complain; failures are counted instead
warnings.filterwarnings("ignore", module="scipy.optimize")
warnings.filterwarnings("ignore", category=RuntimeWarning)

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path[:0] = [REPO, HERE]
from granperc.outputs import json_ready, read_jsonl, write_block, write_json  # noqa: E402
from granperc.provenance import git_commit  # noqa: E402

from granperc.stats.ensemble_size import (MIN_CONFIGURATIONS, MIN_SEEDS, TOLERANCES,  # noqa: E402
                                    binomial_sd, fpc, min_configurations, n_for_tolerance, resample)
from granperc.errors import GranpercError, StateError  # noqa: E402
from granperc.stats.fss import erf_fit  # noqa: E402
from granperc.analysis.graph import TripletGraph, default_r_grid  # noqa: E402
from granperc.state import load_state  # noqa: E402

RUNS = os.path.join(HERE, "results", "speed_accuracy", "runs.jsonl")
CACHE = os.path.join(HERE, "cache", "ensemble_size")
OUT_JSON = os.path.join(HERE, "results", "ensemble_size.json")
OUT_PNG = os.path.join(REPO, "docs", "figures", "ensemble_size.png")
NS = (2, 3, 5, 10, 20, 30, 50, 100, 200)
#: extra criteria reported (not in the code's minimum): peak position of S, Delta, erf midpoint
EXTRA_TOL = {"S_peak_pos": 0.02, "Delta_rel": 0.15, "r_c_erf": 0.01}
R = default_r_grid()


# ------------------------------------------------------------------ data
def _arr(v):
    return np.array([np.nan if x is None else x for x in v], dtype=np.float64)


def load_dem(path, min_units):
    """Data sets from the sweep's runs.jsonl: {(scene, point, L): dataset}."""
    if not os.path.exists(path):
        return [], {"path": os.path.relpath(path, REPO), "records": 0, "note": "absent"}
    rows, bad = read_jsonl(path)   # bad: lines being written while we read
    recs = [r for _, r in rows if r.get("status") == "ok" and r.get("percolates") and len(r["percolates"]) == len(R)]
    groups = {}
    for r in recs:
        groups.setdefault((r["scene"], r["point"], float(r["L"])), []).append(r)
    sets, counts = [], {}
    for (scene, point, L), rs in sorted(groups.items()):
        uniq = {(int(r["seed"]), int(r.get("sample", 0))): r for r in rs}   # per (seed, sample): the last one wins
        by_seed = {}
        for (s, _), r in sorted(uniq.items()):
            by_seed.setdefault(s, []).append(r)
        rsp = np.array([np.nan if r.get("r_span") is None else float(r["r_span"]) for r in uniq.values()])
        ok = rsp[np.isfinite(rsp)]
        counts[f"{scene}/{point}/L{L:g}"] = {
            "seeds": len(by_seed), "configurations": len(uniq), "n_nonperc": int(len(rsp) - len(ok)),
            "r_c_eff": float(np.mean(ok)) if len(ok) else None,
            "Delta": float(np.std(ok, ddof=1)) if len(ok) > 1 else None,
            "min_configurations": min_configurations(float(np.std(ok, ddof=1))) if len(ok) > 2 else None}
        if not by_seed:
            continue
        m = int(np.bincount([len(v) for v in by_seed.values()]).argmax())
        keep = {s: v for s, v in by_seed.items() if len(v) == m}
        if len(keep) < min_units:
            continue
        flat = [r for s in sorted(keep) for r in keep[s]]
        sets.append(_dataset(
            name=f"DEM {scene} {point} L={L:g}", kind="dem", L=L,
            percolates=np.array([[c == "1" for c in r["percolates"]] for r in flat]),
            S_num=np.array([_arr(r["S_num"]) for r in flat]), S_den=np.array([_arr(r["S_den"]) for r in flat]),
            r_span=np.array([np.nan if r.get("r_span") is None else float(r["r_span"]) for r in flat]),
            groups=np.array([int(r["seed"]) for r in flat]) if m > 1 else None,
            n_contacts=float(np.mean([r.get("n_contacts", np.nan) for r in flat])),
            extra={"samples_per_seed": m, "seeds_dropped_unequal_samples": len(by_seed) - len(keep)}))
    return sets, {"path": os.path.relpath(path, REPO), "records_ok": len(recs), "unreadable_lines": len(bad),
                  "groups": counts}


def _dataset(name, kind, L, percolates, S_num, S_den, r_span, groups=None, n_contacts=float("nan"), extra=None):
    units = len(np.unique(groups)) if groups is not None else len(r_span)
    return dict(name=name, kind=kind, L=L, percolates=np.asarray(percolates, dtype=bool), S_num=S_num, S_den=S_den,
                r_span=r_span, groups=groups, n_units=int(units), n_configurations=int(len(r_span)),
                n_contacts=n_contacts, extra=extra or {})


def _stack(results):
    """{percolates, S_num, S_den, r_span (the largest finite one; NaN if none), n_contacts}: arrays over the
    configurations of ``analyze_one`` results."""
    rs = [[v for v in res["r_span"].values() if np.isfinite(v)] for res in results]
    return dict(percolates=np.array([res["percolates"] for res in results]),
                **{k: np.array([res.get(k) for res in results]) for k in ("S_num", "S_den")},
                r_span=np.array([max(r) if r else np.nan for r in rs]),
                n_contacts=np.array([res["n_contacts"] for res in results], dtype=np.float64))


def rgg_dataset(L, count, seed0=5000, seed_fraction=0.1):
    """RGG ensemble with clusters; per-configuration arrays cached as .npz."""
    from granperc.analysis.ensemble import analyze_one
    from granperc.generators.rgg import random_geometric_graph
    os.makedirs(CACHE, exist_ok=True)
    path = os.path.join(CACHE, f"rgg_L{L:g}_n{count}_s{seed0}_f{seed_fraction:g}.npz")
    if os.path.exists(path):
        z = np.load(path)
        print(f"  RGG L = {L:g}: {count} graphs from the cache ({os.path.relpath(path, REPO)})", flush=True)
        arrs = {k: z[k] for k in z.files}
    else:
        t = time.perf_counter()
        arrs = _stack([analyze_one(random_geometric_graph(L, seed=seed0 + i), seed_fraction=seed_fraction,
                                   seed=seed0 + i, threads=1) for i in range(count)])
        arrs["wall_s"] = np.array(time.perf_counter() - t)
        np.savez_compressed(path, **arrs)
        print(f"  RGG L = {L:g}: {count} graphs in {float(arrs['wall_s']):.1f} s", flush=True)
    return _dataset(f"RGG L={L:g}", "rgg", float(L), arrs["percolates"], arrs["S_num"], arrs["S_den"],
                    arrs["r_span"], n_contacts=float(np.mean(arrs["n_contacts"])),
                    extra={"seeds": [seed0, seed0 + count - 1], "seed_fraction": seed_fraction})


def state_files(where):
    """State files of one ensemble: a directory (its *.npz) or a glob pattern; only the final
    ``...-seedN.npz`` states when there are such (not snapshots or checkpoints)."""
    import glob
    import re
    files = sorted(glob.glob(where if any(c in where for c in "*?[") else os.path.join(where, "*.npz")))
    return [f for f in files if re.search(r"-seed\d+\.npz$", f)] or files


def states_dataset(where):
    """A DEM ensemble of saved states (one per seed), analysed here with 100 % seeds (as the sweep does)."""
    from granperc.analysis.ensemble import analyze_one
    directory = os.path.dirname(where.split("*")[0]) if "*" in where else where
    files = state_files(where)
    if len(files) < 3:
        return None
    results, scene, L = [], None, None
    for f in files:
        try:
            st = load_state(f)
        except StateError as exc:  # a state being written right now
            print(f"  skipped {os.path.relpath(f, REPO)}: {exc}", flush=True)
            continue
        scene = st.meta.get("scene", scene)
        L = (st.meta.get("params") or {}).get("L", L)
        res = analyze_one(st, seed_fraction="all", spanning_sample="all" if st.n_contacts < 5000 else 64, threads=1)
        if res["status"] != "skipped":
            results.append(res)
    rel, a = os.path.relpath(directory, REPO), _stack(results)
    return _dataset(f"DEM {scene} L={float(L):g} [{rel}]", "dem", float(L), a["percolates"], a["S_num"], a["S_den"],
                    a["r_span"], n_contacts=float(np.mean(a["n_contacts"])),
                    extra={"directory": rel, "files": len(files), "seed_fraction": "all"})


# ------------------------------------------------------------- statistics
def _mean_S(sub_num, sub_den):
    """Mean over configurations (axis 1) of S = S_num / S_den (NaN where undefined), and pooled S."""
    with np.errstate(invalid="ignore", divide="ignore"):
        per = np.where(sub_den > 0, sub_num / np.where(sub_den > 0, sub_den, 1.0), np.nan)
        mean = np.nanmean(per, axis=1) if per.ndim == 3 else np.nanmean(per, axis=0)
        ax = 1 if sub_num.ndim == 3 else 0
        dsum = np.nansum(sub_den, axis=ax)
        pooled = np.where(dsum > 0, np.nansum(sub_num, axis=ax) / np.where(dsum > 0, dsum, 1.0), np.nan)
    return mean, pooled


def _peak(curves):
    """Peak height and its r position of each row of (k, n_r) curves (NaN rows -> NaN)."""
    curves = np.atleast_2d(curves)
    ok = np.isfinite(curves).any(axis=1)
    filled = np.where(np.isfinite(curves), curves, -np.inf)
    i = np.argmax(filled, axis=1)
    h = np.where(ok, filled[np.arange(len(curves)), i], np.nan)
    return h, np.where(ok, R[i], np.nan)


def analyse(ds, repeats, seed=0, erf_repeats=100):
    """Spreads over subsamples of n units for one data set; min n per criterion."""
    N = ds["n_units"]
    ns = [n for n in NS if n <= N // 2] or [max(2, N // 2)]
    g = ds["groups"]
    Pall = ds["percolates"].mean(axis=0)
    Smean_all, Spool_all = _mean_S(ds["S_num"], ds["S_den"])
    hm_all, pm_all = _peak(Smean_all)
    hp_all, pp_all = _peak(Spool_all)
    rs = ds["r_span"]
    rs_ok = rs[np.isfinite(rs)]
    sd_rs = float(np.std(rs_ok, ddof=0)) if len(rs_ok) > 1 else float("nan")
    rc_erf_all, _ = erf_fit(R, Pall)

    def stat_P(sub):
        return sub.mean(axis=1)

    def stat_S(sub):
        num, den = sub
        m, p = _mean_S(num, den)
        return np.stack([_peak(m)[0], _peak(m)[1], _peak(p)[0], _peak(p)[1]], axis=1)

    def stat_r(sub):  # mean and sd of r_span (non-percolating configurations left out, as in fss)
        with np.errstate(invalid="ignore"):
            return np.stack([np.nanmean(sub, axis=1), np.nanstd(sub, axis=1, ddof=1)], axis=1)

    Pn = resample(ds["percolates"], stat_P, ns, repeats, seed, groups=g)
    Sn = resample((ds["S_num"], ds["S_den"]), stat_S, ns, repeats, seed + 1, groups=g)
    rn = resample(rs, stat_r, ns, repeats, seed + 2, groups=g)
    Pe = resample(ds["percolates"], stat_P, ns, erf_repeats, seed + 3, groups=g)
    rows = []
    per_unit = ds["n_configurations"] / N
    for n in ns:
        c, P = fpc(n, N), Pn[n]
        sdP = np.std(P, axis=0)
        devP = np.max(np.abs(P - Pall[None, :]), axis=1)
        S, r = Sn[n], rn[n]
        erf = np.array([erf_fit(R, p)[0] for p in Pe[n]])
        rows.append(dict(
            n=n, configurations=int(round(n * per_unit)), fpc=c, P_sd_max=float(np.max(sdP) / c),
            P_sd_max_binomial=float(np.max(binomial_sd(Pall, n * per_unit))),
            P_maxdev_q95=float(np.quantile(devP, 0.95) / c), P_maxdev_mean=float(np.mean(devP) / c),
            S_peak_rel_sd=float(np.nanstd(S[:, 0]) / hm_all / c), S_peak_pos_sd=float(np.nanstd(S[:, 1]) / c),
            S_pooled_peak_rel_sd=float(np.nanstd(S[:, 2]) / hp_all / c),
            S_pooled_peak_pos_sd=float(np.nanstd(S[:, 3]) / c),
            r_c_eff_sd=float(np.nanstd(r[:, 0]) / c), r_c_eff_sd_clt=float(sd_rs / math.sqrt(n * per_unit)),
            Delta_rel_sd=float(np.nanstd(r[:, 1]) / np.nanstd(rs_ok, ddof=1) / c) if n > 2 else float("nan"),
            Delta_rel_sd_normal=float(1.0 / math.sqrt(2.0 * (n * per_unit - 1))) if n * per_unit > 1 else float("nan"),
            r_c_erf_sd=float(np.nanstd(erf) / c), r_c_erf_failed=int(np.count_nonzero(~np.isfinite(erf)))))

    def need(key, tol):
        try:
            n, src = n_for_tolerance([x["n"] for x in rows], [x[key] for x in rows], tol)
        except GranpercError:  # no finite spread at any n (too few configurations)
            return {"n_units": None, "configurations": None, "how": "undefined", "tolerance": tol}
        return {"n_units": n, "configurations": int(math.ceil(n * per_unit)), "how": src, "tolerance": tol}

    minimum = {"P": need("P_maxdev_q95", TOLERANCES["P"]), "S_peak": need("S_peak_rel_sd", TOLERANCES["S_peak"]),
               "S_pooled_peak": need("S_pooled_peak_rel_sd", TOLERANCES["S_peak"]),
               "r_c_eff": need("r_c_eff_sd", TOLERANCES["r_c_eff"]),
               "S_peak_pos": need("S_peak_pos_sd", EXTRA_TOL["S_peak_pos"]),
               "Delta_rel": need("Delta_rel_sd", EXTRA_TOL["Delta_rel"]),
               "r_c_erf": need("r_c_erf_sd", EXTRA_TOL["r_c_erf"])}
    return dict(name=ds["name"], kind=ds["kind"], L=ds["L"], n_units=N, n_configurations=ds["n_configurations"],
                n_contacts_mean=ds["n_contacts"], extra=ds["extra"],
                full=dict(r_c_eff=float(np.mean(rs_ok)) if len(rs_ok) else None,
                          r_span_sd=float(np.std(rs_ok, ddof=1)) if len(rs_ok) > 1 else None,
                          n_nonperc=int(np.count_nonzero(~np.isfinite(rs))), r_c_erf=rc_erf_all,
                          S_peak=float(hm_all), S_peak_r=float(pm_all), S_pooled_peak=float(hp_all),
                          S_pooled_peak_r=float(pp_all), P_max_var=float(np.max(Pall * (1 - Pall)))),
                repeats=repeats, erf_repeats=erf_repeats, rows=rows, minimum=minimum)


# --------------------------------------------------------- seed fraction
def dem_states(path, per_scene=2):
    """[(name, factory)] of up to ``per_scene`` DEM states per scene named by runs.jsonl (reference point first)."""
    recs = []
    for _, r in read_jsonl(path)[0]:
        if r.get("status") == "ok" and r.get("state"):
            f = os.path.join(HERE, "cache", "speed_accuracy", r["state"])
            if os.path.exists(f):
                recs.append((r["scene"], r["point"], int(r["seed"]), int(r.get("sample", 0)), float(r["L"]), f))
    pref, out = {"ref": 0, "many": 1, "fast": 2}, []
    for scene in ("iso2d", "shear2d"):
        sel = sorted([x for x in recs if x[0] == scene], key=lambda x: (pref.get(x[1], 9), x[1], x[2], x[3]))
        seen = set()
        for sc, point, seed, sample, L, f in sel:
            if len(seen) >= per_scene or (point, seed) in seen:
                continue
            seen.add((point, seed))
            out.append((f"DEM {sc} {point} L={L:g} seed {seed}", lambda f=f: load_state(f)))
    return out


def _rel_err(x, ref):
    """Mean relative error of the curve values ``x`` against ``ref`` (a non-finite value of ``x`` counts as 0)."""
    return float(np.mean(np.abs(np.where(np.isfinite(x), x, 0) - ref) / ref))


def seed_fraction_part(quick, fractions=(0.03, 0.1, 0.3), n_seed_numbers=5, runs=RUNS, extra_dirs=()):
    """Per-configuration error of S(r), its peak and Fbar_n(r) against 100 % seeds (exact spanning part)."""
    from granperc.analysis.clusters import SeededClusters
    from granperc.generators.rgg import random_geometric_graph
    from granperc.generators.synthetic import cached_packing
    states = [(f"RGG L=20 seed {s}", lambda s=s: random_geometric_graph(20, seed=9000 + s)) for s in range(3)]
    if not quick:
        states += [(f"RGG L=40 seed {s}", lambda s=s: random_geometric_graph(40, seed=9100 + s)) for s in range(2)]
        os.makedirs(CACHE, exist_ok=True)
        states += [(f"jammed 2D packing 400 grains seed {s}",
                    lambda s=s: cached_packing(os.path.join(CACHE, f"pack2d_400_s{s}.npz"), n=400, dim=2, seed=70 + s))
                   for s in range(2)]
    states += dem_states(runs)

    for d in extra_dirs:
        for f in state_files(os.path.join(REPO, d))[:2]:
            states.append((f"DEM {os.path.basename(f)[:-4].replace('-seed', ' seed ')}", lambda f=f: load_state(f)))
    out = []
    for name, make in states:
        st = make()
        g = TripletGraph().compute(st)
        ref = SeededClusters(seed_fraction="all", spanning_sample="all", n_jobs=1).compute(g)
        hr, _ = _peak(ref.S)
        okS = np.isfinite(ref.S) & (ref.S > 0)
        okF = np.isfinite(ref.Fbar) & (ref.Fbar > 0)
        for f in fractions:
            e_peak, e_S, e_F = [], [], []
            for sn in range(n_seed_numbers):
                c = SeededClusters(seed_fraction=f, seed=sn, n_jobs=1).compute(g)
                h, _ = _peak(c.S)
                e_peak.append(abs(h[0] - hr[0]) / hr[0])
                e_S.append(_rel_err(c.S[okS], ref.S[okS]))
                e_F.append(_rel_err(c.Fbar[okF], ref.Fbar[okF]))
            out.append(dict(state=name, n_contacts=int(st.n_contacts), fraction=f, n_seeds=int(len(c.seeds)),
                            err_S_peak=float(np.mean(e_peak)), err_S_peak_max=float(np.max(e_peak)),
                            err_S=float(np.mean(e_S)), err_Fbar=float(np.mean(e_F)), err_Fbar_max=float(np.max(e_F))))
            print(f"  {name}: f = {f:g}: S peak err {np.mean(e_peak):.3f} (max {np.max(e_peak):.3f}), "
                  f"S(r) {np.mean(e_S):.3f}, Fbar {np.mean(e_F):.4f}", flush=True)
    return out


def ensemble_seed_part(quick, extra_dirs=(), fractions=(0.03, 0.1, 0.3), n_seed_numbers=5):
    """Error of the *ensemble* mean-S peak and mean Fbar_n(r) with a seed fraction, against 100 % seeds.

    Ensembles: 50 RGG at L = 20 (20 with --quick) and each DEM state directory. The seed noise of the
    configurations is independent, so it should fall as 1/sqrt(n) and stay below the configuration spread.
    """
    from granperc.analysis.clusters import SeededClusters
    from granperc.generators.rgg import random_geometric_graph
    sets = [("RGG L=20", [lambda s=s: random_geometric_graph(20, seed=7000 + s) for s in range(20 if quick else 50)])]
    for d in extra_dirs:
        if files := state_files(os.path.join(REPO, d)):
            sets.append((f"DEM [{d}]", [lambda f=f: load_state(f) for f in files]))
    out = []
    for name, makers in sets:
        graphs = [TripletGraph().compute(m()) for m in makers]

        def ens(frac, sn):
            S, F = [], []
            for k, g in enumerate(graphs):
                c = SeededClusters(seed_fraction=frac, seed=1000 * sn + k, n_jobs=1,
                                   spanning_sample="all" if frac == "all" else 64).compute(g)
                S.append(c.S)
                F.append(c.Fbar)
            with np.errstate(invalid="ignore"):
                return np.nanmean(np.array(S), axis=0), np.nanmean(np.array(F), axis=0)
        S_ref, F_ref = ens("all", 0)
        h_ref = _peak(S_ref)[0][0]
        okF = np.isfinite(F_ref) & (F_ref > 0)
        for f in fractions:
            eS, eF = [], []
            for sn in range(n_seed_numbers):
                S, F = ens(f, sn + 1)
                eS.append(abs(_peak(S)[0][0] - h_ref) / h_ref)
                eF.append(float(np.mean(np.abs(F[okF] - F_ref[okF]) / F_ref[okF])) if okF.any() else float("nan"))
            out.append(dict(ensemble=name, configurations=len(graphs), fraction=f, err_S_peak=float(np.mean(eS)),
                            err_S_peak_max=float(np.max(eS)), err_Fbar=float(np.mean(eF))))
            print(f"  ensemble {name} ({len(graphs)}): f = {f:g}: mean-S peak err {np.mean(eS):.4f} "
                  f"(max {np.max(eS):.4f}), Fbar {np.mean(eF):.4f}", flush=True)
    return out


# ------------------------------------------------------------------ plot
def plot(results, seedf, path):
    """The figure: spreads against n per data set (three panels) and the seed-fraction errors (fourth)."""
    from granperc.plot import pyplot
    plt = pyplot()
    fig, axs = plt.subplots(2, 2, figsize=(10, 8))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, res in enumerate(results):
        col = colors[k % len(colors)]
        n = np.array([x["configurations"] for x in res["rows"]])
        mk = "o-" if res["kind"] == "dem" else "s--"
        main = (mk, dict(color=col, label=f"{res['name']} (N={res['n_configurations']})", ms=4))
        dot, thin = (mk[0] + ":", dict(color=col, ms=3, alpha=0.7)), ("-", dict(color=col, lw=0.8, alpha=0.5))
        for ax, curves in ((axs[0, 0], (("P_maxdev_q95", main), ("P_sd_max", dot), ("P_sd_max_binomial", thin))),
                           (axs[0, 1], (("S_peak_rel_sd", main), ("S_pooled_peak_rel_sd", dot))),
                           (axs[1, 0], (("r_c_eff_sd", main), ("r_c_eff_sd_clt", thin), ("r_c_erf_sd", dot)))):
            for key, (fmt, kw) in curves:
                ax.plot(n, [x[key] for x in res["rows"]], fmt, **kw)
    nn = np.array([2, 300])
    axs[0, 0].plot(nn, 0.5 / np.sqrt(nn), "k-", lw=1.2, label="binomial max sd 0.5/sqrt(n)")
    for ax, tol, ylabel in ((axs[0, 0], "P", "P(r): 95 % max|P_n - P| (solid), max sd (dotted)"),
                            (axs[0, 1], "S_peak", "S peak height: rel. sd (mean S solid, pooled dotted)"),
                            (axs[1, 0], "r_c_eff", "sd of r_c_eff = mean r_span (erf midpoint dotted)")):
        ax.axhline(TOLERANCES[tol], color="k", ls="--", lw=0.8)
        ax.set(xscale="log", yscale="log", xlabel="configurations n", ylabel=ylabel)
        ax.grid(True, which="both", alpha=0.2)
    axs[0, 0].legend(fontsize=6)
    ax = axs[1, 1]
    names = list(dict.fromkeys(x["state"].rsplit(" seed", 1)[0] for x in seedf))
    for k, nm in enumerate(names):
        sel = [x for x in seedf if x["state"].rsplit(" seed", 1)[0] == nm]
        for key, mk in (("err_S_peak", "o"), ("err_Fbar", "s")):
            pts = [(x["n_seeds"], x[key]) for x in sel if x[key] > 0]
            if not pts:
                continue
            ax.plot(*zip(*pts), mk, color=colors[k % len(colors)], ms=4 if mk == "o" else 3,
                    mfc="none" if mk == "s" else None,
                    label=f"{nm}: {'S peak' if key == 'err_S_peak' else 'Fbar_n(r)'}")
    ax.axhline(TOLERANCES["S_peak"], color="k", ls="--", lw=0.8)
    ax.axvline(MIN_SEEDS, color="grey", ls=":", lw=0.8)
    ax.set(xscale="log", yscale="log", xlabel="seeds per configuration (3, 10, 30 % of directed contacts)",
           ylabel="per-configuration rel. error vs 100 % seeds")
    ax.legend(fontsize=6)
    ax.grid(True, which="both", alpha=0.2)
    fig.suptitle("Spread over subsamples of n configurations (finite-population corrected); "
                 "thin lines: binomial / CLT; dashed: tolerance", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------- doc
DOC = os.path.join(REPO, "docs", "ensemble-size.md")
BEGIN, END = "<!-- results:begin (studies/ensemble_size_study.py writes this block) -->", "<!-- results:end -->"


def _f(v, fmt=".3g"):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def render(doc):
    """Markdown of the measured numbers (the block between BEGIN and END in docs/ensemble-size.md)."""
    run = doc["run"]
    L = [BEGIN, "",
         f"Run {run['date']} at commit {run['commit']}, {run['wall_s']} s wall, load average "
         f"{run['loadavg'][0]:.1f} at the start; {doc['datasets'][0]['repeats']} subsamples per n "
         f"({doc['datasets'][0]['erf_repeats']} for the erf fits).", "",
         "### Minimum configurations per data set", "",
         "Smallest n (configurations) at which each spread is within its tolerance (`*`: not reached "
         "with n <= N/2, continued with the 1/sqrt(n) law from the largest n; `rule`: the code's "
         "minimum at this Delta, max(" + str(max(doc["code_minimum"].values())) + ", (Delta/0.01)^2)).", "",
         "| data set | N | Delta | r_c_eff | P | S peak | r_c_eff | rule | S peak position | Delta (15 %) | erf midpoint | pooled S peak |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in doc["datasets"]:
        m = r["minimum"]

        def c(k):
            return "-" if m[k]["configurations"] is None else f"{m[k]['configurations']}{'*' if m[k]['how'] == 'extrapolated' else ''}"
        rule = next((x["rule"] for x in doc["r_c_eff_rule"] if x["name"] == r["name"]), None)
        L.append(f"| {r['name']} | {r['n_configurations']} | {_f(r['full']['r_span_sd'], '.4f')} | "
                 f"{_f(r['full']['r_c_eff'], '.4f')} | {c('P')} | {c('S_peak')} | {c('r_c_eff')} | {_f(rule, 'd')} | "
                 f"{c('S_peak_pos')} | {c('Delta_rel')} | {c('r_c_erf')} | {c('S_pooled_peak')} |")
    L += ["", f"Largest measured minimum over the data sets: P {doc['measured_minimum']['P']}, "
          f"S peak {doc['measured_minimum']['S_peak']}; in the code (granperc/stats/ensemble_size.py): "
          f"{doc['code_minimum']}, the largest of which, {max(doc['code_minimum'].values())}, is used for every "
          f"size ({'covers' if all(doc['code_covers_measured'].values()) else 'does NOT cover'} the measurement).", "",
          "### Spread against n, with the binomial / CLT expectation", "",
          "Finite-population corrected (divided by sqrt((N - n)/(N - 1))).", "",
          "| data set | n | 95 % max_r abs(P_n - P) | max_r sd(P_n) | binomial max_r sqrt(P(1-P)/n) | "
          "S peak rel. sd | sd(r_c_eff) | CLT sd(r_span)/sqrt(n) | rel. sd(Delta) | normal 1/sqrt(2(n-1)) |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for r in doc["datasets"]:
        for x in r["rows"]:
            if x["n"] in (5, 10, 20, 50, 100):
                L.append(f"| {r['name']} | {x['configurations']} | {_f(x['P_maxdev_q95'])} | {_f(x['P_sd_max'])} | "
                         f"{_f(x['P_sd_max_binomial'])} | {_f(x['S_peak_rel_sd'])} | {_f(x['r_c_eff_sd'])} | "
                         f"{_f(x['r_c_eff_sd_clt'])} | {_f(x['Delta_rel_sd'])} | {_f(x['Delta_rel_sd_normal'])} |")
    allg = (doc["dem_data"] or {}).get("groups") or {}
    groups = {k: v for k, v in allg.items() if v["seeds"] >= 3}
    if allg and not groups:
        L += ["", f"DEM sweep records: {len(allg)} point(s) in {doc['dem_data'].get('path')}, none with 3 or "
              "more seeds yet at the time of this run."]
    if groups:
        L += ["", "### DEM sweep points (runs.jsonl): width and the code's minimum", "",
              "| scene/point/L | seeds | configurations | r_c_eff | Delta | minimum at this Delta |", "|---|---|---|---|---|---|"]
        for k, v in groups.items():
            L.append(f"| {k} | {v['seeds']} | {v['configurations']} | {_f(v['r_c_eff'], '.4f')} | "
                     f"{_f(v['Delta'], '.4f')} | {_f(v['min_configurations'], 'd')} |")
        if len(allg) > len(groups):
            L += ["", f"({len(allg) - len(groups)} more point(s) with fewer than 3 seeds not shown.)"]
    elif not allg:
        L += ["", f"DEM sweep records: none in {doc['dem_data'].get('path')} at the time of this run."]
    L += ["", "### Seed fraction, per configuration", "",
          "Error against 100 % seeds with every spanning cluster searched (`spanning_sample='all'`), mean "
          "(and max) over 5 seed numbers: relative error of the peak height of S(r), and the mean over r of "
          "the relative error of Fbar_n(r) (RGG: every force is 1, so Fbar = 1 exactly and is not shown).", "",
          "| state | contacts | fraction | seeds | S peak rel. error (max) | Fbar_n(r) rel. error (max) |",
          "|---|---|---|---|---|---|"]
    for x in doc["seed_fraction"]:
        fb = "-" if x["state"].startswith("RGG") else f"{x['err_Fbar']:.3f} ({x['err_Fbar_max']:.3f})"
        L.append(f"| {x['state']} | {x['n_contacts']} | {x['fraction']:g} | {x['n_seeds']} | "
                 f"{x['err_S_peak']:.3f} ({x['err_S_peak_max']:.3f}) | {fb} |")
    if doc.get("seed_fraction_ensemble"):
        L += ["", "### Seed fraction, ensemble curves", "",
              "Relative error of the peak of the ensemble's mean S(r) and mean over r of the relative error of "
              "the ensemble's mean Fbar_n(r), against the same ensemble with 100 % seeds; mean (max) over 5 seed "
              "numbers (RGG: Fbar = 1 exactly).", "",
              "| ensemble | configurations | fraction | S peak rel. error (max) | Fbar_n(r) rel. error |",
              "|---|---|---|---|---|"]
        for x in doc["seed_fraction_ensemble"]:
            fb = "-" if x["ensemble"].startswith("RGG") else _f(x["err_Fbar"], ".4f")
            L.append(f"| {x['ensemble']} | {x['configurations']} | {x['fraction']:g} | "
                     f"{x['err_S_peak']:.4f} ({x['err_S_peak_max']:.4f}) | {fb} |")
    L += ["", END]
    return "\n".join(L)


def write_doc(doc, path=DOC):
    """Replace the results block of docs/ensemble-size.md (append it if the markers are missing)."""
    write_block(path, render(doc), BEGIN, END, new="# Ensemble size\n\n")


# ------------------------------------------------------------------ main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small RGG ensembles only; outputs under studies/cache/ensemble_size/quick/")
    ap.add_argument("--runs", default=RUNS, help="runs.jsonl of the DEM sweep (default %(default)s)")
    ap.add_argument("--repeats", type=int, default=400, help="subsamples per n (default 400)")
    ap.add_argument("--min-units", type=int, default=10,
                    help="smallest DEM data set resampled (seeds; default 10; smaller ones only give Delta)")
    ap.add_argument("--states", action="append", default=None, metavar="DIR",
                    help="also a directory of DEM states of one ensemble (repeatable; default: out/iso2d-seeds, "
                    "the 10-seed iso2d L = 20 ensemble of docs/scenes-2d.md, when present)")
    args = ap.parse_args(argv)
    if args.states is None:
        args.states = [d for d in ("out/iso2d-seeds",) if os.path.isdir(os.path.join(REPO, d))]
    t0 = time.perf_counter()
    out_json, out_png = ((os.path.join(CACHE, "quick", "ensemble_size.json"), os.path.join(CACHE, "quick", "ensemble_size.png"))
                         if args.quick else (OUT_JSON, OUT_PNG))
    print("DEM records ...", flush=True)
    dem, dem_info = load_dem(args.runs, args.min_units)
    print(f"  {dem_info['path']}: {dem_info.get('records_ok', 0)} records", flush=True)
    for k, v in dem_info.get("groups", {}).items():
        if v["Delta"] is not None:
            print(f"    {k}: {v['configurations']} configurations, r_c_eff {v['r_c_eff']:.3f}, Delta {v['Delta']:.3f} "
                  f"-> minimum {v['min_configurations']}", flush=True)
    for d in args.states:
        ds = states_dataset(os.path.join(REPO, d) if not os.path.isabs(d) else d)
        if ds is not None and ds["n_units"] < args.min_units:
            print(f"  {ds['name']}: only {ds['n_units']} states (< --min-units {args.min_units}), not resampled",
                  flush=True)
        elif ds is not None:
            dem.append(ds)
            print(f"  {ds['name']}: {ds['n_configurations']} states", flush=True)
    print("RGG ensembles ...", flush=True)
    rgg_plan = [(10, 100), (20, 100)] if args.quick else [(10, 400), (20, 400), (40, 400), (80, 200)]
    rgg = [rgg_dataset(L, c) for L, c in rgg_plan]
    results = []
    for ds in dem + rgg:
        results.append(res := analyse(ds, args.repeats if not args.quick else 100))
        print(f"  {res['name']}: N = {res['n_configurations']}, min configurations: "
              + ", ".join(f"{k} {v['configurations'] or '-'}{'*' if v['how'] == 'extrapolated' else ''}"
                          for k, v in res["minimum"].items()), flush=True)
    print("seed fraction ...", flush=True)
    seedf = seed_fraction_part(args.quick, runs=args.runs, extra_dirs=args.states)
    print("seed fraction, ensembles ...", flush=True)
    seede = ensemble_seed_part(args.quick, extra_dirs=args.states)
    measured = {q: max((r["minimum"][q]["configurations"] or 0) for r in results) for q in MIN_CONFIGURATIONS}
    # the code uses the largest of MIN_CONFIGURATIONS for every size (min_configurations())
    covered = {q: min_configurations() >= measured[q] for q in MIN_CONFIGURATIONS}
    # r_c_eff: the code's rule (Delta / tol)^2 against the resampled minimum, per data set
    rule = [dict(name=r["name"], Delta=r["full"]["r_span_sd"], rule=min_configurations(r["full"]["r_span_sd"]),
                 rule_r_c_eff_only=int(math.ceil((r["full"]["r_span_sd"] / TOLERANCES["r_c_eff"]) ** 2)),
                 resampled=r["minimum"]["r_c_eff"]["configurations"], how=r["minimum"]["r_c_eff"]["how"])
            for r in results if r["full"]["r_span_sd"]]
    doc = dict(
        run=dict(date=datetime.datetime.utcnow().strftime("%Y-%m-%d %H:%M UTC"), commit=git_commit(default=""),
                 loadavg=list(os.getloadavg()), wall_s=None, quick=args.quick),
        tolerances=dict(TOLERANCES, **EXTRA_TOL),
        criteria={"P": "95 % quantile over subsamples of max over r of |P_n(r) - P(r)|",
                  "S_peak": "relative sd of the peak height of S(r), mean of the configurations' curves "
                            "(the S of curves.csv that granperc fss uses)",
                  "S_pooled_peak": "relative sd of the peak height of the pooled S = sum S_num / sum S_den "
                                   "(reported, not in the code minimum)",
                  "r_c_eff": "sd of the mean of r_span",
                  "S_peak_pos": "sd of the r of the peak of S (mean of configurations)",
                  "Delta_rel": "relative sd of Delta = sd of r_span",
                  "r_c_erf": "sd of the midpoint of the erf fit of P_n(r)"},
        dem_data=dem_info, datasets=results, seed_fraction=seedf, seed_fraction_ensemble=seede,
        measured_minimum=measured, code_minimum=dict(MIN_CONFIGURATIONS), code_covers_measured=covered,
        r_c_eff_rule=rule, code_min_seeds=MIN_SEEDS)
    doc["run"]["wall_s"] = round(time.perf_counter() - t0, 1)
    os.makedirs(os.path.dirname(out_json), exist_ok=True)
    write_json(out_json, json_ready(doc), sort_keys=False)
    plot(results, seedf, out_png)
    if not args.quick:
        write_doc(json_ready(doc))
    print(f"measured minimum (largest over the data sets): {measured}; code: {dict(MIN_CONFIGURATIONS)}, "
          f"used for every size: {min_configurations()}"
          f"{'' if all(covered.values()) else '  <-- the code values do NOT cover the measurement'}")
    for x in rule:
        print(f"  r_c_eff {x['name']}: Delta = {x['Delta']:.4f}, (Delta/tol)^2 = {x['rule_r_c_eff_only']}, "
              f"resampled {x['resampled']} ({x['how']}); code minimum there {x['rule']}")
    print(f"-> {os.path.relpath(out_json, REPO)}, {os.path.relpath(out_png, REPO)} ({doc['run']['wall_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
