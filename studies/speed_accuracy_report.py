# -*- coding: utf-8 -*-
"""Statistics, charts and document of the speed/accuracy sweep (``speed_accuracy.py report``).

Input: the records of ``studies/results/speed_accuracy/runs.jsonl`` (one per analysed configuration, see
:mod:`speed_accuracy`; read with :func:`speed_accuracy_config.load_records`). Nothing here needs YADE or
the states. Unit of resampling: the SEED. A seed's block holds its configuration(s) (one for iso2d,
``nStates`` sampled states for shear2d); scalar metrics are averaged within a block first.

Metrics of an ensemble of blocks (:func:`ensemble_stats`):

* ``phi``: mean area fraction; ``z``: mean coordination number, rattlers excluded
  (granperc.analysis.packing.PackingStats); ``wall``: mean wall stress (iso2d) or effective friction
  tau/sigma_yy (shear2d); ``pc``: mean Love-Weber pressure of the contact network over the imposed sigma
  (granperc.analysis.stress; an independent check of the stress the walls impose, which the iso2d
  controller holds at sigma by construction); ``r_span``: mean of r_span over configurations;
* ``P``: P(r), the fraction of configurations percolating at r;
* ``S``: pooled S(r) = sum s^2 n(s) / sum s n(s) over all configurations; its peak height and position;
* ``Fbar``: mean over configurations of Fbar_n(r).

Error of a point against the reference (:func:`error_stats`): the signed difference of the means for the
scalars (reported as absolute values), the largest |Delta P(r)| over r for P, the relative difference of
the peak of S(r), the largest |Delta Fbar_n(r)| over r for Fbar. Error bar: bootstrap standard error
(blocks of each ensemble resampled with replacement, B = 2000). Noise floor: the 95th percentile of the
same statistic when the blocks of the point and of the reference are pooled and randomly split into two
groups of the same sizes (permutation test, B = 2000); p-value = the fraction of splits at least as large
as the observed error. An error above its noise floor (p < 0.05) is a real effect of the shortcut at this
number of seeds; one below it is not distinguishable from seed-to-seed scatter.
Cost: O(B x blocks x 101) per metric.
"""

from __future__ import annotations

import json
import math
import warnings
import zlib
import os
from collections import OrderedDict

import numpy as np

from granperc.analysis.stress import NOT_A_PACKING
from granperc.outputs import atomic_write_text
from granperc.plot import pyplot as _pyplot
# the sweep's definition and records (not speed_accuracy, which imports this module for its report command)
import speed_accuracy_config as cfg

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: What the report writes: the document, its figures, and the fast-protocol table rows.
DOC = os.path.join(REPO, "docs", "speed-accuracy.md")
FIGDIR = os.path.join(REPO, "docs", "figures")
TABLE_DIR = os.path.join(REPO, "scenarios")

B_BOOT = 2000
B_PERM = 2000
METRICS = OrderedDict([("phi", "area fraction"), ("z", "Z (rattlers excl.)"), ("wall", "wall stress / mu_eff"),
                       ("pc", "contact pressure / sigma"), ("r_span", "mean r_span"), ("P", "max abs dP(r)"),
                       ("S", "S(r) peak (rel.)"), ("Fbar", "max abs dFbar_n(r)")])


# ----------------------------------------------------------------------------- blocks
#: The boxed scenes, whose runs with a contact network carrying less than NOT_A_PACKING of sigma
#: (granperc.analysis.stress: walls held apart by grains wedged at a corner) are failed configurations.
BOXED = ("iso2d",)


def failure(r):
    """Why record ``r`` is not a configuration of its point (a message), or None."""
    if r["status"] != "ok":
        return r.get("message") or r["status"]
    pc = r.get("p_contact")
    if r["scene"] in BOXED and pc is not None and pc < NOT_A_PACKING:
        return (f"walls jammed at a corner: the contact network carries {100 * pc:.0f}% of sigma "
                f"(< {100 * NOT_A_PACKING:.0f}%), {r.get('n_contacts', '?')} contacts")
    return None


def blocks_of(records, scene, point):
    """Seed blocks of one point: list of dicts of arrays (see module docstring); runs with a
    :func:`failure` are left out."""
    by_seed = {}
    for r in records:
        if r["scene"] == scene and r["point"] == point and failure(r) is None:
            by_seed.setdefault(r["seed"], []).append(r)
    out = []
    for seed in sorted(by_seed):
        rs = sorted(by_seed[seed], key=lambda r: r.get("sample", 0))
        out.append(dict(
            seed=seed, n=len(rs),
            phi=np.mean([_num(r["phi"]) for r in rs]), z=np.nanmean([_num(r["z"]) for r in rs]),
            wall=np.mean([_num(r["mu_eff"] if scene == "shear2d" else r["wall_stress"]) for r in rs]),
            pc=np.mean([r.get("p_contact", np.nan) for r in rs]), r_span=np.array([_num(r["r_span"]) for r in rs]),
            perc=np.array([[c == "1" for c in r["percolates"]] for r in rs], dtype=float),
            S_num=np.array([_arr(r["S_num"]) for r in rs]), S_den=np.array([_arr(r["S_den"]) for r in rs]),
            Fbar=np.array([_arr(r["Fbar"]) for r in rs]),
            cpu=max(r["cpu_s"] for r in rs), steps=max(r["steps"] for r in rs),
            time=max(r["time"] for r in rs), n_grains=rs[0]["n_grains"],
            ke_rattler=np.mean([_num(r.get("ke_rattler_fraction")) for r in rs])))
    return out


def _num(v):
    """float of a record value; None (a non-finite value as stored) is NaN."""
    return np.nan if v is None else float(v)


def _arr(x):
    """float array of a record list; None is NaN."""
    return np.array([np.nan if v is None else v for v in x], dtype=float)


def ensemble_stats(blocks):
    """Metrics of an ensemble of blocks: dict of scalars and curves (see module docstring; a metric no
    block recorded is NaN)."""
    perc = np.concatenate([b["perc"] for b in blocks])
    num = np.nansum(np.concatenate([b["S_num"] for b in blocks]), axis=0)
    den = np.nansum(np.concatenate([b["S_den"] for b in blocks]), axis=0)
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        S = np.where(den > 0, num / den, np.nan)
        Fb = np.nanmean(np.concatenate([b["Fbar"] for b in blocks]), axis=0)
        rs = np.concatenate([b["r_span"] for b in blocks])
        i = int(np.nanargmax(S)) if np.isfinite(S).any() else 0
        return dict(phi=np.mean([b["phi"] for b in blocks]), z=np.mean([b["z"] for b in blocks]),
                    wall=np.nanmean([b["wall"] for b in blocks]), pc=np.nanmean([b["pc"] for b in blocks]),
                    r_span=np.nanmean(rs), P=perc.mean(axis=0), S=S, S_peak=S[i], S_r=cfg.R_GRID[i], Fbar=Fb)


def error_stat(a, b):
    """Error statistics of ensemble stats ``a`` (point) against ``b`` (reference): dict metric -> float."""
    out = {k: a[k] - b[k] for k in ("phi", "z", "wall", "pc", "r_span")}
    out["P"] = float(np.max(np.abs(a["P"] - b["P"])))
    out["S"] = (a["S_peak"] - b["S_peak"]) / b["S_peak"] if b["S_peak"] else np.nan
    d = np.abs(a["Fbar"] - b["Fbar"])
    out["Fbar"] = float(np.nanmax(d)) if np.isfinite(d).any() else np.nan
    return out


def error_stats(pb, rb, seed=0, paired=False):
    """Observed error, bootstrap SE, permutation noise floor and p-value per metric.

    Returns dict metric -> dict(err, se, floor, p) (signed err for the scalars
    and S; |.| is used for the SE, floor and p of every metric).

    ``paired=True`` (states of the SAME runs, e.g. the KE snapshots of the
    reference runs): only the seeds present in both are used; the bootstrap
    resamples seeds jointly and the null swaps point and reference within a
    seed at random (paired permutation test).
    """
    rng = np.random.default_rng(seed)
    if paired:
        common = sorted({b["seed"] for b in pb} & {b["seed"] for b in rb})
        pb = [next(b for b in pb if b["seed"] == s) for s in common]
        rb = [next(b for b in rb if b["seed"] == s) for s in common]
    def err(a, b):
        return error_stat(ensemble_stats(a), ensemble_stats(b))

    def boot():   # blocks resampled with replacement (paired: the same seeds on both sides)
        if paired:
            i = rng.integers(0, len(pb), len(pb))
            return err([pb[k] for k in i], [rb[k] for k in i])
        a = [pb[i] for i in rng.integers(0, len(pb), len(pb))]
        return err(a, [rb[i] for i in rng.integers(0, len(rb), len(rb))])

    def perm():   # the null: blocks pooled and split at random (paired: swapped within a seed)
        if paired:
            sw = rng.random(len(pb)) < 0.5
            return err([rb[k] if sw[k] else pb[k] for k in range(len(pb))],
                       [pb[k] if sw[k] else rb[k] for k in range(len(pb))])
        idx = rng.permutation(len(pool))
        return err([pool[i] for i in idx[:len(pb)]], [pool[i] for i in idx[len(pb):]])

    obs = err(pb, rb)
    boots = [boot() for _ in range(B_BOOT)]
    pool = list(pb) + list(rb)
    perms = [perm() for _ in range(B_PERM)]
    out = {}
    for k in obs:
        if not np.isfinite(obs[k]):   # not recorded for this point (e.g. a metric added after its states went)
            out[k] = dict(err=np.nan, se=np.nan, floor=np.nan, p=np.nan, paired=bool(paired))
            continue
        bt = np.asarray([e[k] for e in boots], dtype=float)
        pm = np.abs(np.asarray([e[k] for e in perms], dtype=float))
        pm = pm[np.isfinite(pm)]
        out[k] = dict(err=float(obs[k]), se=float(np.nanstd(bt, ddof=1)),
                      floor=float(np.quantile(pm, 0.95)) if len(pm) else np.nan,
                      p=float((np.sum(pm >= abs(obs[k]) - 1e-12) + 1) / (len(pm) + 1)) if len(pm) else np.nan,
                      paired=bool(paired))
    return out


# ----------------------------------------------------------------------------- table of the sweep
def sweep_table(records):
    """Rows (dicts) of every point with data: cost, speed-up and the error stats against 'ref'."""
    rows = []
    for scene in cfg.POINTS:
        rb = blocks_of(records, scene, "ref")
        for point, (group, _, label) in cfg.POINTS[scene].items():
            pb = blocks_of(records, scene, point)
            if point == "fast" and "many" in cfg.POINTS[scene] and \
                    cfg.point_params(scene, "many") == cfg.point_params(scene, "fast"):
                # 'many' runs the same protocol for more seeds (YADE is deterministic: seeds 1-5 are the same runs)
                more = blocks_of(records, scene, "many")
                have = {b["seed"] for b in pb}
                pb = pb + [b for b in more if b["seed"] not in have]
                if more:
                    label = f"{label} (seeds of 'many' included)"
            if not pb:
                continue
            bad = [r for r in records if r["scene"] == scene and r["point"] == point and failure(r)]
            n_failed = len({r["seed"] for r in bad})
            fails = sorted({f"seed {r['seed']}: {failure(r)[:160]}" for r in bad})
            st = ensemble_stats(pb)
            cpu = float(np.mean([b["cpu"] for b in pb]))
            cpu_se = float(np.std([b["cpu"] for b in pb], ddof=1) / math.sqrt(len(pb))) if len(pb) > 1 else np.nan
            row = dict(scene=scene, point=point, group=group, label=label, n=len(pb), n_failed=n_failed,
                       failures=fails, cpu=cpu, cpu_se=cpu_se, L=pb[0].get("n_grains"),
                       n_grains=float(np.mean([b["n_grains"] for b in pb])),
                       steps=float(np.mean([b["steps"] for b in pb])), time=float(np.mean([b["time"] for b in pb])),
                       ke_rattler=float(np.nanmean([b["ke_rattler"] for b in pb])) if scene == "iso2d" else np.nan,
                       stats=st)
            comparable = group not in ("size", "size-single", "size-ref", "ensemble") and point != "ref"
            if rb and comparable and len(rb) >= 2 and len(pb) >= 2:
                row["err"] = error_stats(pb, rb, seed=zlib.crc32(f"{scene}-{point}".encode()),
                                         paired=point in cfg.SNAPSHOTS)
                row["speedup"] = float(np.mean([b["cpu"] for b in rb])) / cpu
            ref_L = _size_reference(scene, point, group)
            if ref_L:   # a larger-L point with a reference run at its own L: its error AT that L ("err_L")
                rbl = blocks_of(records, scene, ref_L)
                if len(rbl) >= 2 and len(pb) >= 2:
                    row["err_L"] = error_stats(pb, rbl, seed=zlib.crc32(f"{scene}-{point}-L".encode()))
                    row["ref_L"], row["n_ref_L"] = ref_L, len(rbl)
                    row["speedup_L"] = float(np.mean([b["cpu"] for b in rbl])) / cpu
            rows.append(row)
    return rows


def _size_reference(scene, point, group):
    """The 'size-ref' point (reference protocol) at the L of the 'size' or 'size-single' point ``point``,
    or None."""
    if group not in ("size", "size-single"):
        return None
    L = float(cfg.point_params(scene, point)["L"])
    for p, (g, over, _) in cfg.POINTS[scene].items():
        if g == "size-ref" and over is not None and float(cfg.point_params(scene, p)["L"]) == L:
            return p
    return None


def validation(records, scene, point, n_min, n_ref_min):
    """The check of a larger-L table row ``point`` against the reference protocol run at its own L.

    The same comparison, with the same resampling seed, as the report's "The table row ... against the
    reference protocol at its own L" sentence (:func:`sweep_table`'s ``err_L``): every metric of
    :data:`METRICS` is tested; one with p < 0.05 is a difference beyond the seed-to-seed scatter.

    Parameters
    ----------
    records : list of dict
        Records of the sweep (``speed_accuracy_config.current`` ones).
    scene, point : str
        The table row's point, of group 'size' or 'size-single', with a 'size-ref' point at its L.
    n_min, n_ref_min : int
        Seeds the check needs of the point and of the reference before it can pass.

    Returns
    -------
    dict
        ``point``, ``ref`` (the reference point), ``n``, ``n_ref`` (seeds with a configuration), ``err``
        (:func:`error_stats`' dict, None while either side has fewer than 2 seeds), ``flagged`` (labels
        of the metrics with p < 0.05), ``complete`` (both seed counts reached) and ``passed`` (complete
        and nothing flagged). Cost: one :func:`error_stats`, O(B x seeds x 101).
    """
    ref = _size_reference(scene, point, cfg.POINTS[scene][point][0])
    if ref is None:
        raise ValueError(f"{scene}/{point}: no reference point at its L")
    pb, rb = blocks_of(records, scene, point), blocks_of(records, scene, ref)
    err = (error_stats(pb, rb, seed=zlib.crc32(f"{scene}-{point}-L".encode()))
           if len(pb) >= 2 and len(rb) >= 2 else None)
    flagged = [METRICS[m] for m in METRICS if err and np.isfinite(err[m]["p"]) and err[m]["p"] < 0.05]
    complete = len(pb) >= n_min and len(rb) >= n_ref_min
    return dict(point=point, ref=ref, n=len(pb), n_ref=len(rb), err=err, flagged=flagged, complete=complete,
                passed=bool(complete and err is not None and not flagged))


def fdr_family(row, metric):
    """Whether (row, metric) counts in the scene's family of tests (:func:`flag_count`): every unpaired
    comparison of a shortcut or combination with the reference, except the iso2d wall stress (held at
    sigma by the controller: its differences, ~1e-4, are below the controller's 1 % tolerance and
    say nothing about the packing)."""
    return ("err" in row and not row["err"][metric]["paired"] and np.isfinite(row["err"][metric]["p"])
            and not (row["scene"] == "iso2d" and metric == "wall"))


def flag_count(rows):
    """How many of each scene's tests are flagged (p < 0.05) against how many the scatter alone gives.

    With T tests and no effect at all, the number of flags is about Binomial(T, 0.05) (the tests of one
    point are positively correlated, which widens its spread but keeps its mean). A per-cell false
    discovery control (Benjamini-Hochberg) is not used: the permutation p-value of 5 against 5 seeds
    cannot go below 2/C(10,5) = 0.008, and over ~100 tests that control needs p < 0.001 for the first
    discovery, so it could never flag anything here. O(T).

    Returns {scene: (T, flags, expected flags, P(Binomial(T, 0.05) >= flags))}."""
    from scipy.stats import binom
    out = {}
    for scene in cfg.POINTS:
        p = np.array([r["err"][m]["p"] for r in rows if r["scene"] == scene for m in METRICS if fdr_family(r, m)])
        if len(p):
            k = int(np.sum(p < 0.05))
            out[scene] = (len(p), k, 0.05 * len(p), float(binom.sf(k - 1, len(p), 0.05)))
    return out


# ----------------------------------------------------------------------------- charts
def _save(fig, path):
    """Lay out ``fig``, write it to ``path`` (110 dpi) and close it; return ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


GROUP_STYLE = {"ref": ("k", "*"), "dt": ("tab:blue", "o"), "kn": ("tab:orange", "s"), "ramp": ("tab:green", "^"),
               "ke": ("tab:red", "v"), "keb": ("tab:purple", "D"), "inertial": ("tab:brown", "P"),
               "combo": ("tab:cyan", "X"), "cap": ("tab:gray", "h")}


def plot_cost_error(rows, scene, path):
    """Cost (CPU s per configuration) against error, one panel per metric, noise floor drawn."""
    plt = _pyplot()
    rs = [r for r in rows if r["scene"] == scene and ("err" in r or r["point"] == "ref")]
    if not rs:
        return None
    fig, axes = plt.subplots(3, 3, figsize=(16, 12))   # 8 metrics and the legend
    ref = next((r for r in rs if r["point"] == "ref"), None)
    for ax, (m, title) in zip(axes.ravel(), METRICS.items()):
        for r in (r for r in rs if r["point"] != "ref"):
            col, mk = GROUP_STYLE.get(r["group"], ("gray", "o"))
            e = r["err"][m]
            if not np.isfinite(e["err"]):
                continue
            y = abs(e["err"])
            ax.errorbar(r["cpu"], y, yerr=e["se"], color=col, marker=mk, ms=7, capsize=3, ls="none",
                        mfc=col if e["p"] < 0.05 else "white")
            ax.plot([r["cpu"] / 1.25, r["cpu"] * 1.25], [e["floor"]] * 2, color="0.55", lw=3, alpha=0.6,
                    solid_capstyle="butt")
            ax.annotate(r["point"], (r["cpu"], y), textcoords="offset points", xytext=(5, 4), fontsize=7)
        if ref is not None:
            ax.axvline(ref["cpu"], color="k", ls=":", lw=1)
        ax.set(xscale="log", xlabel="CPU s per configuration", ylabel="|error| vs reference", ylim=(0, None))
        ax.set_title(title + (" [rel.]" if m == "S" else ""), fontsize=10)
    ax = axes.ravel()[-1]
    ax.axis("off")
    handles = [plt.Line2D([], [], color=c, marker=m, ls="none", label=g) for g, (c, m) in GROUP_STYLE.items()
               if any(r["group"] == g for r in rs) and g != "ref"]
    handles += [plt.Line2D([], [], color="0.55", lw=3, alpha=0.6, label="noise floor (95% perm.)"),
                plt.Line2D([], [], color="k", ls=":", label="reference cost")]
    ax.legend(handles=handles, loc="center", fontsize=9, title="filled: error > noise floor (p < 0.05)",
              title_fontsize=9)
    fig.suptitle(f"{scene}: cost against error of each shortcut on its own (L = 10, reference: "
                 f"{ref['n'] if ref else 0} seeds; error bars: bootstrap SE)", fontsize=12)
    return _save(fig, path)


def plot_combined(rows, path):
    """Error / noise floor of every metric for the fast protocols (the L = 10 combinations against the
    reference at L = 10, the table rows that differ from them against the reference at their own L), with
    their speed-ups; the candidates that were rejected are hatched."""
    plt = _pyplot()
    bars = []   # (label, err dict, rejected)
    for r in rows:
        if "err" in r and r["group"] == "combo":
            bars.append((f"{r['scene']} {r['label']}: {r['speedup']:.0f}x faster ({r['n']} seeds)"
                         + ("" if r["point"] == "fast" else ", rejected"), r["err"], r["point"] != "fast"))
    for r in rows:
        tp = cfg.FAST_TABLE_POINT.get(r["scene"])
        if tp != "fast" and r["point"] == tp and "err_L" in r:
            bars.append((f"{r['scene']} table row, {r['label']}: {r['speedup_L']:.0f}x faster "
                         f"({r['n']} / {r['n_ref_L']} seeds, against the reference at its L)", r["err_L"], False))
    if not bars:
        return None
    fig, ax = plt.subplots(figsize=(10.5, 6))
    ms = list(METRICS)
    w = 0.8 / len(bars)
    for k, (label, err, rejected) in enumerate(bars):
        ratio = [abs(err[m]["err"]) / err[m]["floor"] if err[m]["floor"] > 0 else np.nan for m in ms]
        ax.bar(np.arange(len(ms)) + (k - (len(bars) - 1) / 2) * w, ratio, w, label=label,
               hatch="//" if rejected else None, alpha=0.6 if rejected else 1.0)
    ax.axhline(1.0, color="k", ls="--", lw=1)
    ax.text(len(ms) - 0.5, 1.02, "noise floor", ha="right", va="bottom", fontsize=8)
    ax.set_xticks(np.arange(len(ms)), [METRICS[m] for m in ms], rotation=20, fontsize=9)
    ax.set_ylabel("|error| / noise floor")
    ax.set_title("Fast protocols against the reference protocol (below 1: within the seed scatter)")
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
    return _save(fig, path)


def plot_size(rows, path):
    """Finite-size dependence of every metric under the fast protocol (L = 10, 20, 30, 50)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 5, figsize=(17, 3.6))
    for scene, mk in (("iso2d", "o"), ("shear2d", "s")):
        pts = [r for r in rows if r["scene"] == scene and r["point"] in ("fast", "fastL20", "fastL30", "fastL50")]
        if not pts:
            continue
        Ls = [float(cfg.point_params(scene, r["point"])["L"]) for r in pts]
        o = np.argsort(Ls)
        for ax, m in zip(axes, ("phi", "z", "pc", "r_span", "S_peak")):
            ax.plot(np.asarray(Ls)[o], [pts[i]["stats"][m] for i in o], marker=mk, label=scene)
            ax.set_xlabel("L [d_p]")
            ax.set_title(dict(METRICS, S_peak="S(r) peak")[m], fontsize=10)
    axes[0].legend()
    fig.suptitle("fast protocol: dependence on the system size", fontsize=11)
    return _save(fig, path)


# ----------------------------------------------------------------------------- document
def _fmt(e, m):
    if e is None or not np.isfinite(e["err"]):
        return "-"
    star = " **\\***" if e["p"] < 0.05 else ""
    return f"{100 * e['err']:+.1f}% ± {100 * e['se']:.1f} ({100 * e['floor']:.1f}){star}" if m == "S" else \
        f"{e['err']:+.4f} ± {e['se']:.4f} ({e['floor']:.4f}){star}"


def ke_section(records, rs):
    """Which grains hold the kinetic energy, and how long the all-grain criterion would take."""
    refs = [r for r in records if r["scene"] == "iso2d" and r["point"] == "ref" and r["status"] == "ok"
            and r.get("ke_rattler_fraction") is not None and r.get("ke_bearing") is not None]
    if not refs:
        return []
    lines = ["", "**Kinetic energy at the end.** "]
    fr, kb, ka = ([r[k] for r in refs if r.get(k) is not None] for k in ("ke_rattler_fraction", "ke_bearing", "ke_per_grain"))
    txt = (f"When the reference runs stop (KE < 1e-11 per load-bearing grain; {len(refs)} seeds) the rattlers "
           f"hold {100 * min(fr):.1f}-{100 * max(fr):.1f} % of the kinetic energy: {min(ka):.2g}-{max(ka):.2g} "
           f"m_p g d_p per grain over all grains against {min(kb):.2g}-{max(kb):.2g} per load-bearing grain. ")
    taus, t_need = [], []
    for r in refs:
        h = r.get("ke_all_hold") or []
        if len(h) >= 2 and h[-1][1] < h[0][1]:
            (t0, k0), (t1, k1) = h[0], h[-1]
            tau = (t1 - t0) / math.log(k0 / k1)
            taus.append(tau)
            t_need.append(tau * math.log(k1 / 1e-11) + (t1 - r["time"]))
    reached = {p: len({r["seed"] for r in records if r["scene"] == "iso2d" and r["point"] == p and r["status"] == "ok"})
               for p in ("ke1e-9", "ke1e-11")}
    txt += (f"Holding on {cfg.REFERENCE['iso2d']['keContinue']:g} more time units, the all-grain KE fell below 1e-9 "
            f"in {reached['ke1e-9']} and below 1e-11 in {reached['ke1e-11']} of {len(refs)} seeds. ")
    if taus:
        txt += (f"It decays with an e-folding time of {min(taus):.0f}-{max(taus):.0f} time units (fit of the hold's "
                f"progress lines), so the publication's all-grain 1e-11 would need about "
                f"{min(t_need):.0f}-{max(t_need):.0f} time units more than the load-bearing criterion "
                f"({min(t_need) / cfg.REFERENCE['iso2d']['tRamp']:.0f}-{max(t_need) / cfg.REFERENCE['iso2d']['tRamp']:.0f} "
                f"times the whole ramp). This is an EXTRAPOLATION of the measured decay, not a measurement. "
                f"The load-bearing network does not move meanwhile: the snapshots at 1e-7 and 1e-9 "
                f"(same runs, paired comparison) differ from the final state by the amounts in the table.")
    lines[-1] += txt
    return lines


def write_doc(rows, figs, path=None, records_all=(), fdr=None):
    path = path or DOC
    lines = ["# Speed against accuracy of the DEM shortcuts", "",
             "Generated by `make speed-accuracy` (`/usr/bin/python3 studies/speed_accuracy.py report`) "
             "from `studies/results/speed_accuracy/runs.jsonl`; the sweep itself is "
             "`studies/speed_accuracy.py run` (resumable; see its docstring). Statistics: "
             "`studies/speed_accuracy_report.py`.", ""]
    lines += [open(os.path.join(cfg.HERE, "speed_accuracy_notes.md")).read().rstrip(), ""] \
        if os.path.exists(os.path.join(cfg.HERE, "speed_accuracy_notes.md")) else []
    for scene in cfg.POINTS:
        rs = [r for r in rows if r["scene"] == scene]
        if not rs:
            continue
        ref = next((r for r in rs if r["point"] == "ref"), None)
        lines += [f"## {scene}: every shortcut on its own", ""]
        if ref:
            st = ref["stats"]
            lines += [f"Reference ({ref['n']} seeds, L = {cfg.REFERENCE[scene]['L']:g}, {ref['n_grains']:.0f} grains): "
                      f"{ref['cpu']:.0f} ± {ref['cpu_se']:.0f} CPU s, {ref['steps']:.3g} steps per configuration; "
                      f"area fraction {st['phi']:.4f}, Z {st['z']:.3f}, "
                      f"{'wall stress' if scene == 'iso2d' else 'mu_eff'} {st['wall']:.4f}, contact pressure / "
                      f"sigma {st['pc']:.3f}, mean r_span "
                      f"{st['r_span']:.3f}, S peak {st['S_peak']:.2f} at r = {st['S_r']:.2f}.", ""]
        if f"cost_{scene}" in figs:
            lines += [f"![cost against error, {scene}](figures/{os.path.basename(figs['cost_' + scene])})", ""]
        lines += ["Each cell: error against the reference ± bootstrap SE (noise floor: 95th percentile of the "
                  "permutation null); **\\*** marks an error above the noise floor (p < 0.05; how many such "
                  "flags the scatter alone makes: below the table).", "",
                  "| point | seeds | CPU s/config | speed-up | " + " | ".join(METRICS.values()) + " |",
                  "|---|---|---|---|" + "---|" * len(METRICS)]
        for r in rs:
            if r["point"] == "ref" or "err" not in r:
                continue
            fail = f" (+{r['n_failed']} failed)" if r["n_failed"] else ""
            lines.append(f"| {r['label']} | {r['n']}{fail} | {r['cpu']:.1f} | {r['speedup']:.1f}x | "
                         + " | ".join(_fmt(r["err"][m], m) for m in METRICS) + " |")
        if fdr and scene in fdr:
            t, k, expect, pk = fdr[scene]
            lines += ["", f"Multiple comparisons: this table holds {t} tests (every cell"
                      + (" but the controlled wall stress" if scene == "iso2d" else "") + " of the unpaired "
                      f"rows); {k} have p < 0.05, where about {expect:.0f} are expected from seed-to-seed scatter "
                      f"alone if no shortcut changed anything (P(>= {k} by chance) = {pk:.2g} for independent "
                      "tests). " + ("So the flags of this table are, as a whole, more than chance, and those "
                                    "that repeat over one point's metrics or over related points are the "
                                    "real effects; a lone flag may still be scatter." if pk < 0.05 else
                                    "So this table's flags are no more than chance would give: no single "
                                    "flag here is, on its own, evidence of an effect.")]
        for r in (r for r in rs if r["n_failed"]):
            lines.append(f"\nFailed runs of {r['label']}: {r['n_failed']} — " + "; ".join(r["failures"]))
        if scene == "iso2d":
            lines += ke_section(records_all, rs)
            kr = [r for r in rs if r["group"] in ("ref", "ke", "keb")]
            if kr:
                lines += ["", "Kinetic energy left in rattlers (share of the total KE held by grains outside the "
                          "load-bearing network, at the moment each state was written): "
                          + ", ".join(f"{r['label']}: {100 * r['ke_rattler']:.1f}%" for r in kr if np.isfinite(r["ke_rattler"]))
                          + "."]
        lines.append("")
    size = [r for r in rows if r["group"] in ("size", "size-single", "size-ref", "ensemble") or r["point"] == "fast"]
    if size:
        lines += ["## System size and ensembles (absolute values)", "",
                  "| scene | point | seeds | CPU s/config | grains | area fraction | Z | wall stress / mu_eff | "
                  "contact pressure / sigma | mean r_span | S peak (r) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in size:
            st = r["stats"]
            lines.append(f"| {r['scene']} | {r['label']} | {r['n']} | {r['cpu']:.1f} | {r['n_grains']:.0f} | "
                         f"{st['phi']:.4f} | {st['z']:.3f} | {st['wall']:.4f} | {st['pc']:.3f} | {st['r_span']:.3f} | "
                         f"{st['S_peak']:.2f} ({st['S_r']:.2f}) |")
        if "size" in figs:
            lines += ["", f"![size dependence](figures/{os.path.basename(figs['size'])})"]
        lines.append("")
    lines += fast_section(rows, figs)
    return atomic_write_text(path, "\n".join(lines) + "\n")


def _params_table(scene):
    """Parameters of the reference, the fast protocol of the L = 10 sweep and, where it differs, the
    table row's protocol (:data:`speed_accuracy_config.FAST_TABLE_POINT`)."""
    ref = dict(cfg.REFERENCE[scene])
    cols = [("reference", ref), ("fast (L = 10)", cfg.point_params(scene, "fast"))]
    tp = cfg.FAST_TABLE_POINT[scene]
    if tp != "fast":
        cols.append((f"table row (`{tp}`)", cfg.point_params(scene, tp)))
    keys = ["kn", "gammaN", "dtDiv", "tRamp"] + (["keStop", "keGrains", "vMax"] if scene == "iso2d" else ["inertial", "vMax"])
    out = ["| parameter | " + " | ".join(c for c, _ in cols) + " |", "|---|" + "---|" * len(cols)]
    for k in keys:
        out.append(f"| {k} | " + " | ".join(f"{p.get(k, 0.0 if k == 'vMax' else '-')!r}" for _, p in cols).replace("'", "")
                   + " |")
    return out


def _one_run(scene, key, ref_label, fast_label, cmd):
    """The sentence of a one-run speed-up of speedup.json[key], or []."""
    one = json.load(open(cfg.SPEEDUP)).get(key, {}) if os.path.exists(cfg.SPEEDUP) else {}
    if not one:
        return []
    return [f"Speed-up measured in ONE run (`studies/speed_accuracy.py speedup --scene {scene}{cmd}`, "
            f"seed {one['seed']}, {ref_label} then {fast_label} in one invocation, {one['date']}): "
            f"**{one['ratio_cpu']:.1f}x** in CPU time ({one['runs']['ref']['cpu_s']:.0f} s against "
            f"{one['runs']['fast']['cpu_s']:.1f} s; {one['ratio_wall']:.1f}x in wall time, load "
            f"average {one['load_average']:.1f}).", ""]


def _one_run_chained(scene, tp, ref_L):
    """The sentence of a table row's one-run speed-up through an older row ``old``: speedup.json's
    ``scene:tp/old`` (the old row against ``tp`` in one run) times ``scene:old`` (the reference ``ref_L``
    against the old row in one run), or [] when either is missing."""
    allres = json.load(open(cfg.SPEEDUP)) if os.path.exists(cfg.SPEEDUP) else {}
    for key, one in sorted(allres.items()):
        old = key.split("/", 1)[1] if key.startswith(f"{scene}:{tp}/") else None
        base = allres.get(f"{scene}:{old}") if old else None
        if not base:
            continue
        return [f"Speed-up measured in ONE run against the previous row (`studies/speed_accuracy.py speedup "
                f"--scene {scene} --ref {old} --fast {tp}`, seed {one['seed']}, {one['date']}): {tp} takes "
                f"**{1.0 / one['ratio_cpu']:.2f}x** {old}'s CPU time ({one['runs']['ref']['cpu_s']:.1f} s against "
                f"{one['runs']['fast']['cpu_s']:.1f} s; load average {one['load_average']:.1f}); with {old}'s "
                f"own one-run speed-up against {ref_L} ({base['ratio_cpu']:.1f}x, {base['date']}) the table "
                f"row is **{base['ratio_cpu'] * one['ratio_cpu']:.1f}x** faster than the reference protocol "
                f"at its L (two one-run ratios chained).", ""]
    return []


def size_dependence(rows, scene, r10):
    """How the fast protocol's error depends on L: its error against the reference at L = 10 (``r10``)
    beside the errors of the larger-L points (the fast protocol, and its parts one at a time) against a
    reference run at their own L, where one was run."""
    big = [x for x in rows if x["scene"] == scene and "err_L" in x]
    if not big:
        return ["The size dependence of the fast protocol's error is **not measured** for this scene (no "
                "reference run at L > 10): agreement is shown at L = 10 only.", ""]
    out = ["Size dependence of the error (fast protocol against the reference protocol run at the SAME L; "
           "error ± SE (noise floor); **\\*** above the floor):", "",
           "| metric | fast, L = 10 | " + " | ".join(f"{x['label']} ({x['n']} / {x['n_ref_L']} seeds)"
                                                  for x in big) + " |",
           "|---|---|" + "---|" * len(big)]
    for m in METRICS:
        out.append(f"| {METRICS[m]} | {_fmt(r10['err'][m], m)} | "
                   + " | ".join(_fmt(x["err_L"][m], m) for x in big) + " |")
    out.append("| speed-up | " + f"{r10['speedup']:.1f}x | " + " | ".join(f"{x['speedup_L']:.1f}x" for x in big) + " |")
    for x in big:
        above = [METRICS[m] for m in METRICS if np.isfinite(x["err_L"][m]["p"]) and x["err_L"][m]["p"] < 0.05]
        out += ["", f"{x['label']}: "
                + (f"above the noise floor: {', '.join(above)}." if above else
                   "every error is below its noise floor (measured, not extrapolated).")]
    return out + [""]


def fast_section(rows, figs):
    """The fast protocol: parameters, speed-up and agreement (numbers from the rows)."""
    lines = ["## The fast protocol", ""]
    for scene in cfg.POINTS:
        r = next((x for x in rows if x["scene"] == scene and x["point"] == "fast" and "err" in x), None)
        ref = next((x for x in rows if x["scene"] == scene and x["point"] == "ref"), None)
        if r is None or ref is None:
            continue
        above = [rep for rep in METRICS if r["err"][rep]["p"] < 0.05]
        lines += [f"### {scene}", "", f"Table row: `scenarios/{scene}-fast.table` (L = {cfg.FAST_TABLE_L[scene]:g}, "
                  f"seeds 1-{cfg.FAST_TABLE_SEEDS}; `yade-batch -j2 scenarios/{scene}-fast.table scenarios/{scene}.py`).", ""]
        lines += _params_table(scene) + [""]
        se = r["speedup"] * math.hypot(ref["cpu_se"] / ref["cpu"], r["cpu_se"] / r["cpu"])
        lines += _one_run(scene, scene, "reference", "fast protocol", "")
        lines += [f"Over the sweep at L = {cfg.REFERENCE[scene]['L']:g}: **{r['speedup']:.{1 if r['speedup'] < 10 else 0}f}x** ± {se:.{1 if r['speedup'] < 10 else 0}f} "
                  f"({ref['cpu']:.0f} ± {ref['cpu_se']:.0f} CPU s per configuration for the reference, "
                  f"{r['cpu']:.1f} ± {r['cpu_se']:.1f} for the fast protocol; {ref['n']} and {r['n']} seeds, "
                  f"one thread per run, on the same machine). Agreement with the reference (error ± SE, noise floor in "
                  f"brackets): " + "; ".join(f"{METRICS[m]} {_fmt(r['err'][m], m)}" for m in METRICS) + ". "
                  + ("Every error is below its noise floor: the fast protocol agrees with the published protocol "
                     "within the seed-to-seed scatter." if not above else
                     f"Above the noise floor: {', '.join(METRICS[m] for m in above)}."), ""]
        big = [x for x in rows if x["scene"] == scene and x["group"] == "size"]
        if big:
            lines += ["Cost at larger sizes (measured): " + ", ".join(
                f"{x['label']}: {x['cpu']:.0f} CPU s per configuration ({x['n']} seeds"
                + (f", {x['n_failed']} failed" if x["n_failed"] else "") + ")" for x in big) + ".", ""]
        lines += size_dependence(rows, scene, r)
        tp = cfg.FAST_TABLE_POINT[scene]
        t = next((x for x in rows if x["scene"] == scene and x["point"] == tp and "err_L" in x), None)
        if tp != "fast" and t is not None:
            ab = [METRICS[m] for m in METRICS if t["err_L"][m]["p"] < 0.05]
            lines += [f"**The table row** (`{tp}`: {t['label']}) against the reference protocol at its own L "
                      f"({t['n']} / {t['n_ref_L']} seeds): **{t['speedup_L']:.1f}x** over the sweep; "
                      + "; ".join(f"{METRICS[m]} {_fmt(t['err_L'][m], m)}" for m in METRICS) + ". "
                      + (f"Above the noise floor: {', '.join(ab)}." if ab else "Every error is below its noise floor."), ""]
            lines += (_one_run(scene, f"{scene}:{tp}", t["ref_L"], tp, f" --ref {t['ref_L']} --fast {tp}")
                      or _one_run_chained(scene, tp, t["ref_L"]))
    if "combined" in figs:
        lines += [f"![combined](figures/{os.path.basename(figs['combined'])})", ""]
    return lines


def report(records):
    """Charts (docs/figures/speed_accuracy_*.png) and docs/speed-accuracy.md from the records."""
    records = cfg.current(records) if records else []
    if not records:
        print("no records yet: run `studies/speed_accuracy.py run` first")
        return 1
    rows = sweep_table(records)
    os.makedirs(FIGDIR, exist_ok=True)
    figs = {"cost_" + s: plot_cost_error(rows, s, os.path.join(FIGDIR, f"speed_accuracy_{s}.png")) for s in cfg.POINTS}
    figs.update(combined=plot_combined(rows, os.path.join(FIGDIR, "speed_accuracy_combined.png")),
                size=plot_size(rows, os.path.join(FIGDIR, "speed_accuracy_size.png")))
    figs = {k: v for k, v in figs.items() if v}   # a figure without data is not drawn
    doc = write_doc(rows, figs, records_all=records, fdr=flag_count(rows))
    for t in cfg.write_fast_tables(TABLE_DIR):
        print(f"wrote {t}")
    for r in rows:
        if "err" in r:
            flags = [m for m in METRICS if r["err"][m]["p"] < 0.05]
            print(f"{r['scene']:8s} {r['point']:9s} n={r['n']:2d} cpu={r['cpu']:8.1f} s  speed-up {r['speedup']:6.1f}x  "
                  f"above noise: {', '.join(flags) if flags else 'none'}")
    print(f"wrote {doc} and {len(figs)} figures")
    return 0
