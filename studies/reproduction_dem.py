# -*- coding: utf-8 -*-
"""The DEM parts of the reproduction (docs/reproduction.md, parts 2-4): for each system (protocols in
``reproduction_systems.py``) a resumable campaign of seeds (:class:`granperc.campaign.engine.Campaign`), then
its per-state records (``reproduction_records.py``, which lists the files), grown where a system asks for more
configurations (``reproduction_fits.configurations_needed``). Campaigns under ``studies/cache/`` (ignored).

    /usr/bin/python3 studies/reproduction_dem.py run [--part 2|3|4] [--systems a,b] [--workers 2] [--count n]
    /usr/bin/python3 studies/reproduction_dem.py records [--systems ...]   # records of finished campaigns

A system whose protocol sets ``checkpointEvery`` leaves restart checkpoints of its unfinished jobs; ``run``
copies them to ``RESULTS/checkpoints/SYSTEM/`` when it ends (and ``records`` while it runs), and puts them back
into a fresh campaign before its jobs start (:mod:`granperc.campaign.carry`), so a job longer than a session
continues in the next one from its last checkpoint.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path[:0] = [p for p in (REPO, HERE) if p not in sys.path]

from granperc.campaign import carry  # noqa: E402
from granperc.campaign.command import stop_on_sigterm  # noqa: E402
from granperc.campaign.systems import NOT_SYSTEM  # noqa: E402
from granperc.outputs import read_json  # noqa: E402
from reproduction_fits import configurations_needed, peak_interval  # noqa: E402
from reproduction_records import (RStarMoved, SystemFailed, _jobs, _ledger_seeds, carried, load,  # noqa: E402
                                  records, second_pass)
from reproduction_systems import (ANALYSIS, CACHE_OF, N_CONFIG, PART2, PART3_ALL, PEAK_HW_TARGET,  # noqa: E402
                                  RECORDS_VERSION, RESULTS_OF, SE_TARGET, SIZES4, SYSTEMS, campaign_dir,
                                  load_meta, paper_table, params_of, spec_of, table)


def run(scene, workers=2, count=None, cache=None, results=None):
    """The campaign of system ``scene`` (resumable), then its records (``cache``, ``results``: their roots);
    returns the records directory. It grows to :func:`configurations_needed` unless ``count`` caps it."""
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
    """The first 8 hex digits of the SHA-1 of a protocol's sorted JSON."""
    return hashlib.sha1(json.dumps(protocol, sort_keys=True).encode()).hexdigest()[:8]


def supersede(scene, camp, out):
    """Move records ``out`` of another protocol and campaign ``camp`` with a job of other parameters to
    ``<parent>/superseded/<scene>-<tag>`` (:func:`_protocol_tag` of the old ones). Returns the (from, to) moves."""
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
    """(part, system, directory name, run.json, the old parameters that differ, in name order) of each records directory
    :func:`supersede` moved aside, in order (``roots``: part -> records root)."""
    out = []
    for part, root in sorted((roots or RESULTS_OF).items()):
        d = os.path.join(root, "superseded")
        for name in sorted(os.listdir(d)) if os.path.isdir(d) else []:
            meta = read_json(os.path.join(d, name, "run.json")) or {}
            scene = meta.get("scene")
            if not scene:
                continue
            try:
                now = params_of(scene)
            except SystemExit:   # a system no longer defined
                now = {}
            old = meta.get("protocol") or {}
            # a parameter the new protocol sets and the old one left to the scene: "the scene's default"; those that
            # make no other ensemble (checkpointEvery: NOT_SYSTEM) are not named
            out.append((part, scene, name, meta, {k: old.get(k, "the scene's default") for k in sorted({*old, *now})
                                                  if now.get(k) != old.get(k) and k not in NOT_SYSTEM}))
    return out


def _run_n(scene, n, workers, cache, results):
    """:func:`run`'s campaign of seeds 1..n (after :func:`supersede`), then its records when not current."""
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
              + (" while r* stays inside their P_cl and profiles' window (reproduction_records.PEAK_WINDOW)"
                 if second_pass(scene) and len(skip) < n else ""), flush=True)
    if len(skip) == n:
        return out if records_current(scene, camp, out) else records(scene, camp, out)
    try:
        return _campaign_records(scene, n, workers, cache, camp, out, skip)
    except RStarMoved as exc:
        # the new states moved r* out of the kept seeds' window: their P_cl and profiles cannot be merged, so their
        # states are made again on this campaign (the same seeds and protocol: the same states)
        print(f"part {spec['part']}: {scene}: {exc}; seeds {_seed_ranges(skip)} are made again", flush=True)
        return _campaign_records(scene, n, workers, cache, camp, out, [])


def _campaign_records(scene, n, workers, cache, camp, out, skip):
    """:func:`_run_n`'s campaign of seeds 1..n but ``skip`` on ``workers``, then its records when not current."""
    from granperc.campaign.analysis import ANALYSIS_DEFAULTS
    from granperc.campaign.engine import Campaign
    from granperc.errors import GranpercError
    from granperc.parallel import close_client, make_cluster
    spec = spec_of(scene)
    where = f"reproduction part {spec['part']}: {scene}"
    print(f"part {spec['part']}: {scene}: {n} configurations (campaign {os.path.relpath(camp, REPO)}) ...", flush=True)
    if REPO not in os.environ.get("PYTHONPATH", "").split(os.pathsep):   # the jobs import this checkout's granperc
        os.environ["PYTHONPATH"] = REPO + os.pathsep + os.environ.get("PYTHONPATH", "")
    c = None
    try:
        c = Campaign(camp, [(table(scene, n, cache, skip), os.path.join(REPO, "scenarios", f"{spec['scene']}.py"))],
                     analysis=dict(ANALYSIS_DEFAULTS, weight=spec["weight"], **ANALYSIS))
        c.prepare()
        carry.restore_noted(carry_dir(out), camp, scene)
        summary = c.run(lambda: make_cluster("local", workers))
    except Exception as exc:   # the next system still runs (run_all)
        why = str(exc) if isinstance(exc, GranpercError) else f"{type(exc).__name__}: {exc}"
        raise SystemFailed(f"{where}: the campaign failed ({why}); `granperc campaign status "
                           f"{os.path.relpath(camp, REPO)}` says more") from None
    finally:
        if c is not None and c.client is not None:
            close_client(c.client)
        carry.save_noted(camp, carry_dir(out), scene)
    if summary["failed"]:
        # some jobs failed, the others are done: their records are written (run.json counts the failures)
        print(f"part {spec['part']}: {scene}: WARNING: some jobs failed (`granperc campaign status "
              f"{os.path.relpath(camp, REPO)}` lists them); records of the done ones", flush=True)
    if records_current(scene, camp, out):
        print(f"part {spec['part']}: {scene}: records up to date ({os.path.relpath(out, REPO)})", flush=True)
        return out
    return records(scene, camp, out)


def carry_dir(out):
    """Where the restart checkpoints of records directory ``out``'s campaign are carried: ``RESULTS/checkpoints/SYSTEM``."""
    return os.path.join(os.path.dirname(out), "checkpoints", os.path.basename(out))


def records_current(scene, camp, out):
    """Whether the records ``out`` have :data:`RECORDS_VERSION`, the protocol and ``camp``'s done jobs (with :func:`carried`'s)."""
    meta = load_meta(scene, os.path.dirname(out))
    if not meta or meta.get("records_version") != RECORDS_VERSION or meta.get("protocol") != params_of(scene):
        return False
    done = {jid for jid, j in _jobs(camp).items() if j["status"] == "done"}
    car = carried(scene, camp, out)
    return done | (car["jobs"] if car else set()) == set(meta.get("cpu_s", {}))


def _seed_ranges(seeds):
    """"1-30, 41" for [1, ..., 30, 41]."""
    runs = [[s for _, s in g] for _, g in itertools.groupby(enumerate(sorted(seeds)), lambda t: t[1] - t[0])]
    return ", ".join(f"{r[0]}" if len(r) == 1 else f"{r[0]}-{r[-1]}" for r in runs)


def run_all(names, workers=2, count=None, **kw):
    """:func:`run` for each of ``names`` (``kw``: ``cache``, ``results``), going on past a
    :class:`SystemFailed`; returns the failed ones' messages."""
    failed = []
    for name in names:
        try:
            run(name, workers, count, **kw)
        except SystemFailed as exc:
            print(f"{exc}; going on with the next system", flush=True)
            failed.append(str(exc))
    return failed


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
        stop_on_sigterm()   # as Ctrl-C: the campaigns stop, the checkpoints are saved
        try:
            failed = run_all(names, a.workers, a.count)
        except KeyboardInterrupt:
            print("reproduction: interrupted; the same command continues (done jobs are kept)", flush=True)
            return 130
        if failed:
            print(f"reproduction: {len(failed)} system(s) without records:\n  " + "\n  ".join(failed), file=sys.stderr)
        return 1 if failed else 0
    for s in names:
        part = spec_of(s)["part"]
        camp, out = campaign_dir(s, CACHE_OF[part]), os.path.join(RESULTS_OF[part], s)
        carry.save_noted(camp, carry_dir(out), s)
        out = records(s, camp, out)
        print(f"part {part}: {s}: records in {os.path.relpath(out, REPO)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
