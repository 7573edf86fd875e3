"""RGG generation + r_span per graph: today's generator against the fast one.

    /usr/bin/python3 benchmarks/rgg_speed.py            # L = 80, 160 (12 graphs each) and 320 (4 graphs)
    /usr/bin/python3 benchmarks/rgg_speed.py --quick    # small sizes, output under benchmarks/cache/quick/

Goal: ``random_geometric_graph(160, seed)`` plus ``Percolation().compute(state)``
(the r_span analysis of ``granperc rgg --no-clusters``) at most 30 ms per graph
on one core.

In one process, back to back, for every graph (seed) of every size: the old
generator (:func:`old_random_geometric_graph`, a faithful copy of
``granperc.generators.rgg.random_geometric_graph`` at git 42f204b, the baseline), the new
``granperc.generators.rgg.random_geometric_graph``, and the analysis of the new state;
the order old/new alternates from seed to seed. Every new state is compared
with the old one array by array (bit for bit). Medians over the graphs of the
wall time (``time.perf_counter``) and of the process CPU time
(``time.process_time``). Then a profile of the parts of both generators and of
the analysis (medians over the same seeds), and, for comparison only, a
compiled cell-list pair finder (same links, another order: not used by
granperc, see the doc).

Issue 33 replaced the pair search by a compiled cell list
(``random_geometric_graph(..., finder="cells")``, the default, contacts in
another order) and r_span's search: that is timed against this benchmark's
generator by ``benchmarks/speed33.py``; here the generator is issue 11's
(``finder="kdtree"``).

Writes ``benchmarks/results/rgg_speed.json`` and ``docs/rgg-speed.md``, and
(re)appends the short section "RGG generation speed" at the end of
``docs/benchmarks.md`` (that file is rewritten by ``benchmarks/analysis_speed.py``;
rerun this script afterwards to put the section back).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from granperc.errors import GranpercError  # noqa: E402
from granperc.outputs import write_block  # noqa: E402
from granperc.provenance import cpu_model, git_commit  # noqa: E402
from granperc.analysis.graph import TripletGraph  # noqa: E402
from granperc.analysis.percolation import Percolation, axis_status  # noqa: E402
from granperc.generators.rgg import _pairs_closer_than, rgg_radius  # noqa: E402
from granperc.generators.rgg import random_geometric_graph as _rgg  # noqa: E402


def random_geometric_graph(L, seed=0, **kw):
    """Issue 11's generator: today's, with the k-d tree pair finder (``finder="kdtree"``), whose states are
    bit-identical to the baseline's; issue 33's cell list (the default now) is timed by benchmarks/speed33.py."""
    return _rgg(L, seed, finder="kdtree", **kw)
from granperc.state import State  # noqa: E402

RESULTS = os.path.join(REPO, "benchmarks", "results")
CACHE = os.path.join(REPO, "benchmarks", "cache")
DOC = os.path.join(REPO, "docs", "rgg-speed.md")
BENCH_DOC = os.path.join(REPO, "docs", "benchmarks.md")
SECTION = "## RGG generation speed (issue 11)"
GOAL_MS = 30.0
GOAL_L = 160
NOTE_33 = ('**Since issue 33** the default generator finds the pairs with a compiled cell list (`random_geometric_graph(..., finder="cells")`: the same points, links and per-link arrays, the contacts in the order of a row-major sweep of cells; 4-5 ms at L = 160 against about 20 ms for the k-d tree) and r_span is searched without building the directed-contact arrays; generation + r_span at L = 160 is timed against this page\'s code by `benchmarks/speed33.py` ([benchmarks.md](benchmarks.md), "Speed of the analysis (issue 33)"). This page times issue 11\'s generator (`finder="kdtree"`, whose states are bit-identical to the baseline\'s) and the r_span analysis of today\'s code.')


# ------------------------------------------------------------------ baseline
def old_random_geometric_graph(L, seed=0, rho=0.6363, k_mean=6.0, poisson=False) -> State:
    """``granperc.generators.rgg.random_geometric_graph`` as of git 42f204b (before the fast path), verbatim."""
    import math
    try:
        L = float(L)
        rho = float(rho)
        k_mean = float(k_mean)
    except (TypeError, ValueError):
        raise GranpercError("rgg: L, rho and k_mean must be numbers") from None
    if not (math.isfinite(L) and L > 2):
        raise GranpercError(f"rgg: size L must be a number > 2 (in units of R), got {L}")
    if not (rho > 0 and k_mean > 0 and math.isfinite(rho) and math.isfinite(k_mean)):
        raise GranpercError(f"rgg: rho and k_mean must be > 0, got rho={rho}, k_mean={k_mean}")
    rng = np.random.default_rng(seed)
    R = rgg_radius(rho, k_mean)
    side = L * R
    n_mean = rho * side * side
    n = int(rng.poisson(n_mean)) if poisson else int(round(n_mean))
    if n < 2:
        raise GranpercError(f"rgg: only {n} point(s) for L={L}; use a larger L")
    xy = rng.uniform(0.0, side, size=(n, 2))
    pairs = cKDTree(xy).query_pairs(R, output_type="ndarray").astype(np.int64)
    if len(pairs):
        d = np.linalg.norm(xy[pairs[:, 1]] - xy[pairs[:, 0]], axis=1)
        pairs = pairs[d < R]  # "closer than R": query_pairs includes d == R
    m = len(pairs)
    return State.from_arrays(
        xy, np.full(n, 0.5 * R), pairs, np.ones(m), dim=2,
        box_lo=(0.0, 0.0, 0.0), box_hi=(side, side, 0.0), periodic=(False, False, False),
        perc_axes=(0, 1), boundary_width=R,
        meta={"scene": "rgg", "L": L, "R": R, "rho": rho, "k_mean": k_mean, "seed": seed,
              "N": n, "poisson": bool(poisson)},
    )


ARRAYS = ("ids", "pos", "radius", "mass", "wall", "contacts", "fn", "ft", "cpoint",
          "box_lo", "box_hi", "periodic", "gravity")


def identical(a: State, b: State) -> bool:
    """Bit-identical states (arrays: dtype, shape, bytes; scalars; meta)."""
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        if x.dtype != y.dtype or x.shape != y.shape or x.tobytes() != y.tobytes():
            return False
    return (a.walls == b.walls and a.dim == b.dim and a.perc_axes == b.perc_axes
            and a.boundary_width == b.boundary_width and a.meta == b.meta
            and a.dfn is None and b.dfn is None and a.force is None and b.force is None)


# ------------------------------------------------------------ cell list (comparison only)
def _cell_pairs_kernel():
    from numba import njit

    @njit(cache=False)
    def cell_pairs(x, y, R, side):
        """Pairs (i < j) at distance < R, sorted by (i, j): cell list of side >= R, half stencil."""
        n = len(x)
        nc = max(int(side / R), 1)
        inv = nc / side
        cnt = np.zeros(nc * nc + 1, np.int64)
        cell = np.empty(n, np.int64)
        for k in range(n):
            c = min(int(y[k] * inv), nc - 1) * nc + min(int(x[k] * inv), nc - 1)
            cell[k] = c
            cnt[c + 1] += 1
        for c in range(nc * nc):
            cnt[c + 1] += cnt[c]
        fill = cnt[:-1].copy()
        member = np.empty(n, np.int64)
        xs = np.empty(n)
        ys = np.empty(n)
        for k in range(n):
            c = cell[k]
            f = fill[c]
            member[f] = k
            xs[f] = x[k]
            ys[f] = y[k]
            fill[c] = f + 1
        cap = 4 * n + 16
        lo = np.empty(cap, np.int64)
        hi = np.empty(cap, np.int64)
        m = 0
        for cy in range(nc):
            for cx in range(nc):
                c = cy * nc + cx
                for s in range(cnt[c], cnt[c + 1]):
                    xi = xs[s]
                    yi = ys[s]
                    i = member[s]
                    for k in range(5):  # own cell (later slots), right, the three above
                        if k == 0:
                            cc, t0 = c, s + 1
                        else:
                            xx = cx + 1 if k == 1 else cx + k - 3
                            yy = cy if k == 1 else cy + 1
                            if xx < 0 or xx >= nc or yy >= nc:
                                continue
                            cc = yy * nc + xx
                            t0 = cnt[cc]
                        for t in range(t0, cnt[cc + 1]):
                            dx = xs[t] - xi
                            dy = ys[t] - yi
                            if np.sqrt(dx * dx + dy * dy) < R:
                                if m == cap:
                                    cap *= 2
                                    a2 = np.empty(cap, np.int64)
                                    a2[:m] = lo[:m]
                                    lo = a2
                                    b2 = np.empty(cap, np.int64)
                                    b2[:m] = hi[:m]
                                    hi = b2
                                j = member[t]
                                lo[m] = min(i, j)
                                hi[m] = max(i, j)
                                m += 1
        # (i, j) order: counting sort by j, then stable counting sort by i
        c1 = np.zeros(n + 1, np.int64)
        for k in range(m):
            c1[hi[k] + 1] += 1
        for k in range(n):
            c1[k + 1] += c1[k]
        o1 = np.empty(m, np.int64)
        for k in range(m):
            o1[c1[hi[k]]] = k
            c1[hi[k]] += 1
        c2 = np.zeros(n + 1, np.int64)
        for k in range(m):
            c2[lo[k] + 1] += 1
        for k in range(n):
            c2[k + 1] += c2[k]
        out = np.empty((m, 2), np.int64)
        for q in range(m):
            k = o1[q]
            p = c2[lo[k]]
            out[p, 0] = lo[k]
            out[p, 1] = hi[k]
            c2[lo[k]] = p + 1
        return out

    return cell_pairs


# ------------------------------------------------------------------ helpers
def machine_info():
    import scipy

    cpu = cpu_model()
    commit = git_commit()
    nproc = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
    return dict(date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                commit=commit, cpu=cpu, nproc=int(nproc) if nproc.isdigit() else os.cpu_count(),
                platform=platform.platform(), python=platform.python_version(),
                numpy=np.__version__, scipy=scipy.__version__, loadavg_start=list(os.getloadavg()))


def timed(fn, *a):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn(*a)
    return out, 1e3 * (time.perf_counter() - w0), 1e3 * (time.process_time() - c0)


def med(v):
    return float(np.median(v)) if len(v) else float("nan")


def rspan(st):
    return Percolation().compute(st)


# ------------------------------------------------------------------ parts
def main_timing(L, seeds):
    """Old, new (alternating order) and analysis of every seed; medians of wall and CPU ms."""
    rec = {k: [] for k in ("old", "new", "rspan", "old_cpu", "new_cpu", "rspan_cpu")}
    same, n_pts, n_links, spans = True, [], [], []
    for k, seed in enumerate(seeds):
        order = ("old", "new") if k % 2 == 0 else ("new", "old")
        states = {}
        for which in order:
            fn = old_random_geometric_graph if which == "old" else random_geometric_graph
            states[which], w, c = timed(fn, L, seed)
            rec[which].append(w)
            rec[which + "_cpu"].append(c)
        p, w, c = timed(rspan, states["new"])
        rec["rspan"].append(w)
        rec["rspan_cpu"].append(c)
        same &= identical(states["new"], states["old"])
        n_pts.append(states["new"].n_particles)
        n_links.append(states["new"].n_contacts)
        spans.append(p.r_span_max)
        del states, p
    tot = [a + b for a, b in zip(rec["new"], rec["rspan"])]
    tot_cpu = [a + b for a, b in zip(rec["new_cpu"], rec["rspan_cpu"])]
    old_tot = [a + b for a, b in zip(rec["old"], rec["rspan"])]
    ratio = [n / o for n, o in zip(rec["new"], rec["old"])]
    return dict(L=L, graphs=len(seeds), seeds=list(seeds), points=int(np.median(n_pts)),
                links=int(np.median(n_links)), identical=bool(same),
                r_span_mean=float(np.mean(spans)), r_span_sd=float(np.std(spans, ddof=1)) if len(spans) > 1 else 0.0,
                ms={k: med(v) for k, v in rec.items()},
                ms_max={k: float(np.max(v)) for k, v in rec.items()},
                total_new_ms=med(tot), total_new_cpu_ms=med(tot_cpu), total_old_ms=med(old_tot),
                ratio_new_old=med(ratio), ratio_new_old_of_medians=med(rec["new"]) / med(rec["old"]),
                raw=rec)


def profile_parts(L, seeds, cell_pairs=None):
    """Median ms of the parts of the old and new generators and of the analysis: {part: [wall, CPU]}."""
    parts = {}

    def add(name, span):
        parts.setdefault(name, []).append(span)

    def t():
        return np.array([time.perf_counter(), time.process_time()])

    R = rgg_radius()
    side = L * R
    n = int(round(0.6363 * side * side))
    for seed in seeds:
        t0 = t()
        rng = np.random.default_rng(seed)
        xy = rng.uniform(0.0, side, size=(n, 2))
        t1 = t()
        tree = cKDTree(xy)
        t2 = t()
        raw = tree.query_pairs(R, output_type="ndarray")
        t3 = t()
        add("draw points (rng.uniform)", 1e3 * (t1 - t0))
        add("cKDTree build", 1e3 * (t2 - t1))
        add("query_pairs (ndarray)", 1e3 * (t3 - t2))
        # old tail
        t0 = t()
        pairs = raw.astype(np.int64)
        d = np.linalg.norm(xy[pairs[:, 1]] - xy[pairs[:, 0]], axis=1)
        pairs = pairs[d < R]
        t1 = t()
        st = State.from_arrays(xy, np.full(n, 0.5 * R), pairs, np.ones(len(pairs)), dim=2,
                               box_lo=(0.0, 0.0, 0.0), box_hi=(side, side, 0.0), perc_axes=(0, 1),
                               boundary_width=R, validate=False)
        t2 = t()
        ci = st.contact_index()
        t3 = t()
        np.unique(np.sort(ci, axis=1), axis=0)
        t4 = t()
        st.validate()
        t5 = t()
        add("old: astype + d < R cut (np.linalg.norm, fancy rows)", 1e3 * (t1 - t0))
        add("old: State.from_arrays without validate (cpoint via contact_index)", 1e3 * (t2 - t1))
        add("old:   of which contact_index (argsort + searchsorted)", 1e3 * (t3 - t2))
        add("old: State.validate (full)", 1e3 * (t5 - t4))
        add("old:   of which np.unique(axis=0) of the sorted pairs", 1e3 * (t4 - t3))
        # new tail: everything of random_geometric_graph after query_pairs (see granperc/generators/rgg.py)
        t0 = t()
        _pairs_closer_than(xy, R)
        t1 = t()
        random_geometric_graph(L, seed)
        t2 = t()
        add("new: cKDTree + query_pairs + cut d < R on contiguous columns (_pairs_closer_than)", 1e3 * (t1 - t0))
        add("new: whole random_geometric_graph", 1e3 * (t2 - t1))
        if cell_pairs is not None:
            x, y = np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])
            t0 = t()
            pc = cell_pairs(x, y, R, side)
            t1 = t()
            add("alternative: compiled cell list, pairs sorted by (i, j)", 1e3 * (t1 - t0))
            new_pairs = _pairs_closer_than(xy, R)[0]
            key = np.lexsort((new_pairs[:, 1], new_pairs[:, 0]))
            parts.setdefault("_cell_list_same_links", []).append(bool(np.array_equal(new_pairs[key], pc)))
        # analysis
        st = random_geometric_graph(L, seed)
        t0 = t()
        g = TripletGraph(order="state").compute(st)
        t1 = t()
        g.slot_layout()
        t2 = t()
        for ax in (0, 1):
            g.touches(ax, -1), g.touches(ax, 1)
        t3 = t()
        for ax in (0, 1):
            axis_status(g, ax)
        t4 = t()
        Percolation().compute(st)
        t5 = t()
        add("analysis: TripletGraph(order='state').compute (directed contacts, unit vectors)", 1e3 * (t1 - t0))
        add("analysis: slot_layout (cache-friendly layout of the directed contacts)", 1e3 * (t2 - t1))
        add("analysis: touches (4 boundaries)", 1e3 * (t3 - t2))
        add("analysis: 2 early-stopped widest-path searches (widest_span_slots)", 1e3 * (t4 - t3))
        add("analysis: whole Percolation().compute(state)", 1e3 * (t5 - t4))
    same_links = parts.pop("_cell_list_same_links", None)
    out = {k: [float(x) for x in np.median(np.array(v), axis=0)] for k, v in parts.items()}
    if same_links is not None:
        out["_cell_list_same_links"] = bool(all(same_links))
    return out


def warm_up():
    st = random_geometric_graph(10, 0)
    Percolation().compute(st)
    old_random_geometric_graph(10, 0)


# ------------------------------------------------------------------ report
def fmt(x):
    return f"{x:.1f}" if x >= 10 else f"{x:.2f}"


def render(res):
    m = res["machine"]
    la, lb = tuple(round(v, 2) for v in m["loadavg_start"]), tuple(round(v, 2) for v in m["loadavg_end"])
    goal = res["goal"]
    L = ["# RGG generation speed (issue 11, part 1)", "",
         "Made by `/usr/bin/python3 benchmarks/rgg_speed.py` (raw numbers: `benchmarks/results/rgg_speed.json`). "
         "Goal: `granperc.generators.rgg.random_geometric_graph(160, seed)` plus the r_span analysis "
         "`granperc.analysis.percolation.Percolation().compute(state)` (what `granperc rgg --no-clusters` does per graph) "
         f"at most {GOAL_MS:g} ms per graph on one core. L is in units of the connection distance R "
         "(L = 160: 48,892 points).", "",
         NOTE_33, "",
         "**The machine is shared** (2 cores, other engineers' tests run at the same time): absolute times are "
         "pessimistic and noisy; the old/new ratio is measured in one process, back to back, on the same graphs "
         "(the order old/new alternating from graph to graph), and is the robust number. "
         "'CPU' is the process CPU time of the same call (`time.process_time`); the code is single-threaded, "
         "so it is close to the wall time on an idle core.", "",
         "## Machine", "",
         f"- date: {m['date']}; git {m['commit']}",
         f"- CPU: {m['cpu']}, `nproc` = {m['nproc']}; {m['platform']}",
         f"- Python {m['python']}, numpy {m['numpy']}, scipy {m['scipy']}",
         f"- load average (1, 5, 15 min) at start {la}, at end {lb}", "",
         "## Per graph (medians over the graphs)", "",
         "Old = `random_geometric_graph` as of git 42f204b (copied verbatim into the benchmark as the baseline); "
         "new = today's `granperc.generators.rgg.random_geometric_graph`; r_span = `Percolation().compute(state)` on the new "
         "state. 'identical' = every new state equals the old one bit for bit (points, pairs in the same order, "
         "every State array, meta).", "",
         "| L | graphs | points | links | old gen (ms) | new gen (ms) | new/old | r_span (ms) | **new gen + r_span (ms)** | "
         "CPU: new gen + r_span | old gen + r_span | identical |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["sizes"]:
        ms = r["ms"]
        L.append(f"| {r['L']:g} | {r['graphs']} | {r['points']} | {r['links']} | {fmt(ms['old'])} | {fmt(ms['new'])} | "
                 f"{r['ratio_new_old']:.3f} | {fmt(ms['rspan'])} | **{fmt(r['total_new_ms'])}** | "
                 f"{fmt(r['total_new_cpu_ms'])} | {fmt(r['total_old_ms'])} | {'yes' if r['identical'] else '**NO**'} |")
    L += ["", "new/old = median over the graphs of the per-graph ratio. CPU medians of the generators: " +
          "; ".join(f"L = {r['L']:g}: old {fmt(r['ms']['old_cpu'])} ms, new {fmt(r['ms']['new_cpu'])} ms, "
                    f"r_span {fmt(r['ms']['rspan_cpu'])} ms" for r in res["sizes"]) + ".", ""]
    L += [f"**Goal (new generation + r_span <= {GOAL_MS:g} ms at L = {goal['L']:g}): "
          f"{'met' if goal['met'] else 'NOT met'}** - median {fmt(goal['total_ms'])} ms wall "
          f"({fmt(goal['total_cpu_ms'])} ms CPU): generation {fmt(goal['gen_ms'])} ms "
          f"(was {fmt(goal['old_gen_ms'])} ms, ratio {goal['ratio']:.3f}), r_span {fmt(goal['rspan_ms'])} ms.", ""]
    L += ["## Where the time goes (medians over the graphs: wall ms, CPU ms)", "",
          "Each part timed on its own (so the parts of one row group need not add up exactly).", ""]
    for r in res["profiles"]:
        L += [f"L = {r['L']:g} ({r['graphs']} graphs):", "", "| part | wall ms | CPU ms |", "|---|---|---|"]
        for k, v in r["parts"].items():
            if not k.startswith("_"):
                L.append(f"| {k} | {fmt(v[0])} | {fmt(v[1])} |")
        if "_cell_list_same_links" in r["parts"]:
            L.append(f"| (cell list gives the same links as cKDTree + cut: {'yes' if r['parts']['_cell_list_same_links'] else 'NO'}) | |")
        L.append("")
    L += ["## What changed, what is left", "",
          "- The old generator spent most of its time after the pair search: `State.from_arrays` looked every "
          "contact's ids up (`contact_index`: argsort + searchsorted) to place the contact points, and "
          "`State.validate` sorted the pairs and ran `np.unique(axis=0)` on them (a lexicographic sort of "
          "146,000 rows) to prove them distinct, plus the id search again. For the generator's pairs none of "
          "this can fail: `cKDTree.query_pairs` returns each pair once with i < j, ids are the row numbers, "
          "points are finite and in z = 0, the cell is fixed. The new generator builds the `State` directly, "
          "computes the midpoints from the same differences as the d < R cut (the same floating-point "
          "operations as before, hence the same bits), and keeps the one check a generated graph can fail "
          "(two linked points closer than 1e-9 R/2, `State.validate`'s coincident-particle rule); "
          "`random_geometric_graph(..., validate=True)` runs the full `State.validate` as well. The d < R cut "
          "gathers from contiguous coordinate columns instead of fancy-indexing rows of `xy`.",
          "- What is left of the generation is the pair search itself: `cKDTree` build plus `query_pairs`. Keeping "
          "the states bit-identical (the pairs in `query_pairs`' order, which is the order of its tree "
          "traversal) rules out another pair finder. For comparison, a compiled cell list (numba, cells of "
          "side >= R, half stencil, pairs then counting-sorted by (i, j)) finds the same links in the time given "
          "in the profile above; it would change the order of the contacts (not the graph, nor r_span, whose "
          "value does not depend on the order), so it is not used.",
          f"- The analysis alone (`Percolation().compute`) takes {fmt(goal['rspan_ms'])} ms at L = {goal['L']:g} "
          f"({goal['rspan_ms'] / GOAL_MS * 100:.0f} % of the {GOAL_MS:g} ms budget); "
          + (f"that leaves {fmt(GOAL_MS - goal['rspan_ms'])} ms" if goal['rspan_ms'] < GOAL_MS
             else "so the budget is spent before any generation")
          + f" for a generation that takes {fmt(goal['gen_ms'])} ms, of which cKDTree build + query_pairs "
          f"alone {fmt(goal['tree_pairs_ms'])} ms ({fmt(goal['tree_pairs_cpu_ms'])} ms CPU; the cell list: "
          f"{fmt(goal['cell_list_ms'])} ms, {fmt(goal['cell_list_cpu_ms'])} ms CPU). The analysis' parts are in "
          "the profile above (granperc/analysis/graph.py, granperc/analysis/kernels/, granperc/analysis/percolation.py; not changed here): "
          "most of it is the two early-stopped widest-path searches, then building the directed contacts and "
          "the slot layout.", ""]
    prev = res.get("previous_c")
    if prev:
        L += [f"- For scale: `benchmarks/analysis_speed.py` part (c) ([benchmarks.md](benchmarks.md)) measured r_span at "
              f"L = 160 as {prev['rspan_ms']:.0f} ms ({prev['rspan_cpu_ms']:.0f} ms CPU) on {prev['cpu']} "
              f"({prev['date']}, load {prev['load']}), with a generation of about 150 ms. This run is on "
              f"{m['cpu']}, with the load given above. If the new/old ratio measured here ({goal['ratio']:.3f}) "
              f"holds there, the generation would take about {150 * goal['ratio']:.0f} ms there and generation + "
              f"r_span about {150 * goal['ratio'] + prev['rspan_ms']:.0f} ms: an estimate, not a measurement; "
              "either way r_span alone is at the 30 ms budget.", ""]
    return "\n".join(L) + "\n"


def bench_section(res):
    g = res["goal"]
    m = res["machine"]
    return "\n".join([
        SECTION, "",
        f"_Run {m['date']}, git {m['commit']}, load average {tuple(round(v, 2) for v in m['loadavg_start'])} at start, "
        f"{tuple(round(v, 2) for v in m['loadavg_end'])} at end._", "",
        f"`/usr/bin/python3 benchmarks/rgg_speed.py`: details in [rgg-speed.md](rgg-speed.md). RGG generation at "
        f"L = {g['L']:g} ({g['points']} points), median of {g['graphs']} graphs, old (git 42f204b) and new in one run: "
        f"{fmt(g['old_gen_ms'])} ms -> {fmt(g['gen_ms'])} ms (new/old {g['ratio']:.3f}, states bit-identical: "
        f"{'yes' if g['identical'] else 'NO'}); r_span {fmt(g['rspan_ms'])} ms; generation + r_span "
        f"{fmt(g['total_ms'])} ms ({fmt(g['total_cpu_ms'])} ms CPU) against the goal of {GOAL_MS:g} ms: "
        f"{'met' if g['met'] else 'NOT met'}.", ""]) + "\n"


def update_bench_doc(res):
    """Put the section at the end of docs/benchmarks.md (replacing an earlier copy of it)."""
    write_block(BENCH_DOC, bench_section(res), SECTION)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes; output under benchmarks/cache/quick/")
    ap.add_argument("--count", type=int, default=12, help="graphs per size (default 12)")
    ap.add_argument("--no-320", action="store_true", help="skip L = 320")
    args = ap.parse_args(argv)
    q = args.quick
    machine = machine_info()
    warm_up()
    cell_pairs = _cell_pairs_kernel()
    cell_pairs(np.array([0.1, 0.2]), np.array([0.1, 0.2]), 1.0, 3.0)  # compile
    sizes = [(20, 4), (40, 4)] if q else [(80, args.count), (160, args.count)]
    if not q and not args.no_320:
        sizes.append((320, 4))
    res = {"machine": machine, "goal_ms": GOAL_MS, "sizes": [], "profiles": []}
    for L, count in sizes:
        seeds = list(range(1000, 1000 + count))
        print(f"L = {L}: {count} graphs ...", flush=True)
        r = main_timing(L, seeds)
        res["sizes"].append(r)
        print(json.dumps({k: v for k, v in r.items() if k not in ("raw", "seeds")}), flush=True)
    for L, count in sizes:
        seeds = list(range(2000, 2000 + min(count, 6)))
        print(f"profile L = {L} ...", flush=True)
        res["profiles"].append({"L": L, "graphs": len(seeds), "parts": profile_parts(L, seeds, cell_pairs)})
        print(json.dumps(res["profiles"][-1]), flush=True)
    machine["loadavg_end"] = list(os.getloadavg())
    at = [r for r in res["sizes"] if r["L"] == GOAL_L] or res["sizes"][-1:]
    r = at[0]
    res["goal"] = dict(L=r["L"], graphs=r["graphs"], points=r["points"], gen_ms=r["ms"]["new"], old_gen_ms=r["ms"]["old"],
                       rspan_ms=r["ms"]["rspan"], total_ms=r["total_new_ms"], total_cpu_ms=r["total_new_cpu_ms"],
                       ratio=r["ratio_new_old"], identical=r["identical"], met=bool(r["total_new_ms"] <= GOAL_MS))
    prof = [p["parts"] for p in res["profiles"] if p["L"] == r["L"]][0]
    res["goal"]["tree_pairs_ms"] = prof["cKDTree build"][0] + prof["query_pairs (ndarray)"][0]
    res["goal"]["tree_pairs_cpu_ms"] = prof["cKDTree build"][1] + prof["query_pairs (ndarray)"][1]
    cl = prof.get("alternative: compiled cell list, pairs sorted by (i, j)")
    res["goal"]["cell_list_ms"], res["goal"]["cell_list_cpu_ms"] = cl if cl else (None, None)
    try:
        with open(os.path.join(RESULTS, "analysis.json")) as f:
            a = json.load(f)
        c = [x for x in a.get("c", []) if x.get("L") == 160][0]
        res["previous_c"] = dict(rspan_ms=1e3 * c["t_rspan_median"], rspan_cpu_ms=1e3 * c["cpu_rspan_median"],
                                 cpu=a["machine"]["cpu"], date=a["machine"]["date"],
                                 load=tuple(round(v, 2) for v in a["machine"]["loadavg_start"]))
    except (OSError, KeyError, IndexError, ValueError):
        pass
    if q:
        out_dir = os.path.join(CACHE, "quick")
        os.makedirs(out_dir, exist_ok=True)
        out_json, out_md = os.path.join(out_dir, "rgg_speed.json"), os.path.join(out_dir, "rgg-speed.md")
    else:
        os.makedirs(RESULTS, exist_ok=True)
        out_json, out_md = os.path.join(RESULTS, "rgg_speed.json"), DOC
    with open(out_json, "w") as f:
        json.dump(res, f, indent=1)
    with open(out_md, "w") as f:
        f.write(render(res))
    if not q:
        update_bench_doc(res)
    print("wrote", out_json, "and", out_md, flush=True)
    print(json.dumps(res["goal"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
