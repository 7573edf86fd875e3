# -*- coding: utf-8 -*-
"""Stability map of the DEM integration over the time-step fraction and the stiffness.

Each point of a grid in ``dtDiv`` (dt = t_coll/dtDiv, mean pair, :func:`yadescripts.model.t_coll`) and
``kn`` (gamma_n scaled by sqrt(kn/1.336e5): the published restitution) is one tiny iso2d compression
(:data:`BASE`) run for a fixed physical time (``--t-end``: maxSteps = t_end/dt) with the set-up refusal
off (``dtCheck=0``) and the overlap limit at 5 % of d_p. The scene, the figure and what the map shows:
docs/stability.md. The outcome, from the exit status and the guard's message (:mod:`yadescripts.guard`):

=========  ==========================================================
ok         ran to t_end (exit 0)
energy     ``instability: ...``: NaN/inf, KE per grain above 1e3, or a tenfold KE jump
lost       ``particle lost: ...``: a grain left the box (through a wall)
overlap    ``overlap too large: ...``: largest overlap above 0.05 d_p
refused    exit 2 at set-up (bad parameters)
other      anything else (exit status and message kept)
=========  ==========================================================

Every point also records the wall time, the steps run, and the largest KE per grain and overlap that
its progress lines showed. Commands (``--plot``: the figure from the JSON alone), resumability (each
finished point written at once to studies/results/stability_map.json, keyed by dtDiv, kn and seed) and
the figure (colour: the worst outcome over the seeds; a dot where they disagree; the refusal line
:data:`yadescripts.guard.MIN_DT_DIV`, the advice line :data:`yadescripts.guard.ADVICE_DT_DIV` and the
velocity-Verlet limit dt = 2/omega of the lightest pair): docs/stability.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed

_HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(_HERE)
# loaded by path (tests): the sibling module must be importable
sys.path[:0] = [REPO] + [_HERE] * (_HERE not in sys.path)
from granperc.campaign.summaries import run_summaries, state_summary  # noqa: E402
from granperc.outputs import write_json  # noqa: E402
from speed_accuracy import run_row  # noqa: E402  (one YADE row, as the sweep's one-run speed-up runs it)

from yadescripts.model import MODEL_DEFAULTS, t_coll  # noqa: E402  (pure functions, no YADE)

RESULTS = os.path.join(_HERE, "results", "stability_map.json")
FIGURE = os.path.join(REPO, "docs", "figures", "stability_map.png")
SCRIPT = os.path.join(REPO, "scenarios", "iso2d.py")

DT_DIVS = (1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 10.0, 20.0, 50.0)
KNS = (1e2, 3e2, 1e3, 2e3, 3e3, 1e4, 2e4, 4e4, 1.336e5)
#: the tiny scene every point runs (iso2d parameters; kn, gammaN, dtDiv, maxSteps, seed added per point)
BASE = dict(L=6.0, tRamp=10.0, tMax=1000.0, reportDt=1.0, checkEvery=100, maxOverlap=0.05, dtCheck=0)
#: outcome -> (rank: larger is worse, colour)
OUTCOMES = {"ok": (0, "#4daf4a"), "overlap": (1, "#ff7f00"), "lost": (2, "#984ea3"), "energy": (3, "#e41a1c"),
            "refused": (4, "#999999"), "other": (5, "#000000")}


def gamma_for(kn: float) -> float:
    """gamma_n scaled by sqrt(kn / 1.336e5): the published restitution at any kn."""
    return MODEL_DEFAULTS["gammaN"] * math.sqrt(kn / MODEL_DEFAULTS["kn"])


def key(dt_div, kn, seed) -> str:
    """JSON key of one point."""
    return f"dtDiv={dt_div:g},kn={kn:g},seed={int(seed)}"


def classify(rc: int, out: str):
    """(outcome, message) of a finished run from its exit status and output (see module docstring)."""
    fail = [ln for ln in out.splitlines() if ln.startswith(("granperc: FAILED:", "granperc: error:"))]
    msg = fail[-1] if fail else ""
    if rc == 0:
        return "ok", ""
    if rc == 2:
        return "refused", msg
    body = msg.split(":", 2)[-1].strip()
    for outcome, start in (("energy", "instability"), ("lost", "particle lost"), ("overlap", "overlap too large")):
        if rc == 3 and body.startswith(start):
            return outcome, msg
    return "other", msg or f"exit status {rc}: " + out.strip()[-300:]


def progress_maxima(out: str):
    """(largest KE per grain, largest overlap) in the progress lines of the run's output (None if none)."""
    return _maxima(state_summary(None, log_text=out))


def _maxima(summary):
    """(largest KE per grain, largest overlap) of a run summary's progress reports (None if none)."""
    prog = summary.get("progress", [])
    ke = [p["ke"] for p in prog if p.get("ke") is not None]
    ov = [p["max_overlap"] for p in prog if p.get("max_overlap") is not None]
    return (max(ke) if ke else None), (max(ov) if ov else None)


def _summary(directory, out):
    """The run's summary: the last scene summary in its output ``directory`` (``run_summaries``),
    else what its output ``out`` says (``state_summary``: the log fallback)."""
    found = run_summaries(directory)
    return found[-1][1] if found else state_summary(None, log_text=out)


def run_point(dt_div, kn, seed, t_end, timeout):
    """Run one point in a temporary directory; return its JSON record."""
    g = gamma_for(kn)
    dt = t_coll(kn, g, 0.5) / dt_div
    params = dict(BASE, kn=float(kn), gammaN=g, dtDiv=float(dt_div), seed=int(seed),
                  maxSteps=int(math.ceil(t_end / dt)))
    tmp = tempfile.mkdtemp(prefix="stabmap-")
    try:
        params["outdir"] = tmp
        rc, out, wall = run_row(SCRIPT, params, tmp, os.path.join(tmp, "p.table"), timeout=timeout)
        summary = _summary(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    outcome, msg = classify(rc, out)
    steps = [p["step"] for p in summary.get("progress", []) if p.get("step") is not None]
    ke_max, ov_max = _maxima(summary)
    return dict(dtDiv=float(dt_div), kn=float(kn), seed=int(seed), gammaN=g, dt=dt, t_end=t_end,
                max_steps=params["maxSteps"], outcome=outcome, message=msg, exit_status=rc,
                last_reported_step=int(steps[-1]) if steps else 0, ke_max=ke_max, overlap_max=ov_max,
                wall_s=round(wall, 2))


def load(path=RESULTS) -> dict:
    """The JSON results ({'meta': ..., 'points': {key: record}}), empty if none yet."""
    return json.load(open(path)) if os.path.exists(path) else dict(meta={}, points={})


def save(data, path=RESULTS) -> None:
    """Write the results atomically (a crash leaves the previous file intact)."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    write_json(path, data, end="")


def run_map(dt_divs, kns, seeds, t_end, jobs, timeout, redo=False, path=RESULTS) -> dict:
    """Run the missing points (all with ``redo``), ``jobs`` at a time, saving after each."""
    from yadescripts import guard
    data = load(path)
    if redo:
        data["points"] = {}
    data["meta"] = dict(scene="iso2d", base=BASE, t_end=t_end, d_min=0.8, gamma_rule="gammaN = 87.82 sqrt(kn/1.336e5)",
                        refusal_dt_div_lightest=guard.MIN_DT_DIV, refusal_dt_div_mean=guard.refusal_dt_div(),
                        advice_dt_div=guard.ADVICE_DT_DIV,
                        yade="yade -n -x -j1", date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))
    todo = [(d, k, s) for k in kns for d in dt_divs for s in seeds if key(d, k, s) not in data["points"]]
    n_all = len(dt_divs) * len(kns) * len(seeds)
    print(f"stability map: {n_all} points, {n_all - len(todo)} done, {len(todo)} to run ({jobs} at a time)", flush=True)
    save(data, path)
    t0 = time.time()
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futs = {pool.submit(run_point, d, k, s, t_end, timeout): (d, k, s) for d, k, s in todo}
        for i, fut in enumerate(as_completed(futs), 1):
            d, k, s = futs[fut]
            rec = data["points"][key(d, k, s)] = fut.result()
            save(data, path)
            print(f"[{i}/{len(todo)}] dtDiv={d:<5g} kn={k:<8g} seed={s}: {rec['outcome']:8s} "
                  f"({rec['wall_s']:.1f} s, {rec['last_reported_step']} steps) {rec['message'][:110]}", flush=True)
    print(f"stability map: {len(todo)} points run in {time.time() - t0:.0f} s; results in {path}")
    return data


def grid(data):
    """(dtDivs, kns, worst outcome[k][d], mixed[k][d]) over the seeds of the stored points."""
    pts = list(data["points"].values())
    dts = sorted({p["dtDiv"] for p in pts})
    kns = sorted({p["kn"] for p in pts})
    worst = [[None] * len(dts) for _ in kns]
    mixed = [[False] * len(dts) for _ in kns]
    for p in pts:
        i, j = kns.index(p["kn"]), dts.index(p["dtDiv"])
        cur = worst[i][j]
        if cur is not None and cur != p["outcome"]:
            mixed[i][j] = True
        if cur is None or OUTCOMES[p["outcome"]][0] > OUTCOMES[cur][0]:
            worst[i][j] = p["outcome"]
    return dts, kns, worst, mixed


def plot(data, out=FIGURE, ax=None):
    """Draw the categorical map from ``data`` (the JSON) to ``out``; return the axes."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    from granperc.plot import savefig
    dts, kns, worst, mixed = grid(data)
    names = list(OUTCOMES)
    codes = [[names.index(w) if w is not None else math.nan for w in row] for row in worst]
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(7.5, 4.8))
    cmap = ListedColormap([OUTCOMES[n][1] for n in names])
    ax.imshow(codes, origin="lower", cmap=cmap, vmin=-0.5, vmax=len(names) - 0.5, aspect="auto")
    for i, j in ((i, j) for i in range(len(kns)) for j in range(len(dts)) if mixed[i][j]):
        ax.plot(j, i, "o", color="white", ms=5, mec="black")
    ax.set_xticks(range(len(dts)), [f"{d:g}" for d in dts])
    ax.set_yticks(range(len(kns)), [f"{k:.3g}" for k in kns])
    ax.set_xlabel("dtDiv  (dt = t_coll / dtDiv, mean pair)")
    ax.set_ylabel("k_n  [m_p g / d_p]  (gamma_n ~ sqrt(k_n))")

    def xpos(v):  # position of a dtDiv value on the categorical axis (log interpolation)
        lv = [math.log(d) for d in dts]
        x = math.log(v)
        if len(lv) < 2:  # one column: one column width per factor 2
            return (x - lv[0]) / math.log(2.0)
        if x <= lv[0]:
            return (x - lv[0]) / (lv[1] - lv[0])
        for j in range(len(lv) - 1):
            if x <= lv[j + 1]:
                return j + (x - lv[j]) / (lv[j + 1] - lv[j])
        return len(lv) - 1 + (x - lv[-1]) / (lv[-1] - lv[-2])

    meta = data.get("meta", {})
    lines = []
    if meta.get("refusal_dt_div_mean"):
        ax.axvline(xpos(meta["refusal_dt_div_mean"]), color="black", lw=2)
        lines.append(("black", "-", f"set-up refusal: dtDiv < {meta['refusal_dt_div_mean']:.3g}"))
    if meta.get("advice_dt_div"):
        ax.axvline(xpos(meta["advice_dt_div"]), color="black", lw=1.2, ls="--")
        lines.append(("black", "--", f"warning: dtDiv < {meta['advice_dt_div']:g}"))
    # velocity-Verlet limit of one binary collision, lightest pair: dt = 2/omega
    d_min = meta.get("d_min", 0.8)
    lim = (math.pi / 2.0) * t_coll(1.0, gamma_for(1.0), 0.5) / t_coll(1.0, gamma_for(1.0), d_min ** 3 / 2)
    ax.axvline(xpos(lim), color="grey", lw=1.2, ls=":")
    lines.append(("grey", ":", f"Verlet limit, lightest pair: dtDiv = {lim:.2f}"))
    from matplotlib.lines import Line2D
    present = sorted({w for row in worst for w in row if w is not None}, key=lambda n: OUTCOMES[n][0])
    handles = [Patch(color=OUTCOMES[n][1], label=n) for n in present]
    handles += [Line2D([], [], color=c, ls=s, label=t) for c, s, t in lines]
    if any(any(r) for r in mixed):
        handles.append(Line2D([], [], marker="o", color="white", mec="black", ls="", label="seeds disagree"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    base = meta.get("base", {})
    ax.set_title(f"iso2d L = {base.get('L', '?')}, tRamp = {base.get('tRamp', '?')}, run to t = "
                 f"{meta.get('t_end', '?')}; overlap limit {base.get('maxOverlap', '?')} d_p", fontsize=9)
    if own:
        fig.tight_layout()
        os.makedirs(os.path.dirname(out), exist_ok=True)
        print(f"figure: {savefig(ax, out)}")
    return ax


def main(argv=None):
    """Command line: run the missing points (unless --plot) and draw the figure."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plot", action="store_true", help="only redraw the figure from the JSON")
    ap.add_argument("--seeds", default="1,2", help="comma-separated seeds per point (default 1,2)")
    ap.add_argument("--dtdiv", default=",".join(f"{d:g}" for d in DT_DIVS), help="comma-separated dtDiv values")
    ap.add_argument("--kn", default=",".join(f"{k:g}" for k in KNS), help="comma-separated kn values")
    ap.add_argument("--t-end", type=float, default=20.0, help="physical run time of a point (default 20)")
    ap.add_argument("-j", "--jobs", type=int, default=2, help="YADE runs at a time (default 2, at most 2)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per run (default 120)")
    ap.add_argument("--redo", action="store_true", help="discard the stored points and rerun all")
    ap.add_argument("--json", default=RESULTS, help="results file")
    ap.add_argument("--out", default=FIGURE, help="figure file")
    a = ap.parse_args(argv)
    try:
        seeds = [int(s) for s in a.seeds.split(",")]
        dts = [float(s) for s in a.dtdiv.split(",")]
        kns = [float(s) for s in a.kn.split(",")]
    except ValueError as exc:
        ap.error(f"cannot parse a list: {exc}")
    if not 1 <= a.jobs <= 2:
        ap.error("--jobs must be 1 or 2 (the machine has two shared cores)")
    if any(d <= 0 for d in dts) or any(k <= 0 for k in kns):
        ap.error("--dtdiv and --kn values must be > 0")
    if not a.plot and shutil.which("yade") is None:
        ap.error("yade not found on PATH (run install.sh)")
    data = load(a.json) if a.plot else run_map(dts, kns, seeds, a.t_end, a.jobs, a.timeout, a.redo, a.json)
    if a.plot and not data["points"]:
        ap.error(f"{a.json}: no points yet; run without --plot first")
    plot(data, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
