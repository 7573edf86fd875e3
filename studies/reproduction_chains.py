# -*- coding: utf-8 -*-
"""Force chains three ways on the reproduction's ensembles (issue 34, item 4; docs/reproduction.md, part 6).

Each system's first seeds (:data:`SYSTEMS`) made again, checked against the stored records, and every state
compared with :func:`granperc.analysis.chaincompare.compare_one` at :data:`R_C`; stored in
``studies/results/reproduction/chains/<system>/`` (chains.csv, run.json).

    /usr/bin/python3 studies/reproduction_chains.py run [--systems iso2d-L30,iso2d-L40,silo2d] [--workers 1]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path[:0] = [p for p in (REPO, HERE) if p not in sys.path]

import numpy as np  # noqa: E402

import reproduction_dem as dem  # noqa: E402
from granperc.outputs import read_json, write_json  # noqa: E402
from reproduction_records import _jobs, _read_csv, compare_records, record_rows, write_csv  # noqa: E402
from reproduction_systems import RESULTS_OF, campaign_dir, params_of, spec_of  # noqa: E402

RESULTS = os.path.join(HERE, "results", "reproduction", "chains")
CACHE = os.path.join(HERE, "cache", "reproduction", "chains")
#: system -> configurations (the first seeds of the stored ensemble; the issue: at least 20 of each of part
#: 2's L = 30 and 40, and an anisotropic system).
SYSTEMS = {"iso2d-L30": 20, "iso2d-L40": 20, "silo2d": 30}
#: The critical linearity each system is compared at: part 2's FSS r_c over L = 10-40 (docs/reproduction.md,
#: part 2: 0.5938) for the boxes, silo2d's r* = argmax Fbar_n at its small default (part 4: 0.55). Fixed
#: here (not read from the records, which grow) so that the stored comparison stays what it was.
R_C = {"iso2d-L30": 0.5938, "iso2d-L40": 0.5938, "silo2d": 0.55}
#: The comparison's settings (granperc.analysis.chaincompare.ChainComparison's defaults: Peters et al.'s threshold of
#: the mean major stress, 45 degrees, chains of 3 or more grains).
SETTINGS = dict(threshold=1.0, angle=45.0, min_length=3)
#: The version of chains.csv; change it when what :func:`compare` writes changes.
RECORDS_VERSION = 1
#: The report's numbers (docs/reproduction.md, part 6): compare_one's key -> what it is.
REPORT_KEYS = {
    "frac_chains_in_rc_path": "chains' contacts in the spanning paths at r_c",
    "frac_rc_path_in_chains": "spanning paths' contacts at r_c in chains",
    "frac_chains_in_rc": "chains' contacts in the spanning clusters at r_c",
    "frac_chains_in_span_path": "chains' contacts in the spanning paths at r_span",
    "frac_chains_in_strong": "chains' contacts in the strong network at F_c",
    "frac_strong_in_chains": "strong network's contacts in chains",
    "jaccard_rc_path_chains": "Jaccard: spanning paths at r_c, chains",
    "jaccard_rc_path_strong": "Jaccard: spanning paths at r_c, strong network",
    "jaccard_strong_chains": "Jaccard: strong network, chains",
    "chain_grain_fraction": "grains in chains",
    "lift_rc_path_chains": "spanning paths at r_c and chains: shared contacts over chance",
}
#: Numbers of the report computed from a chains.csv row: the shared contacts of the spanning paths at r_c (A)
#: and the chains (B) over their number if A were |A| contacts drawn at random, |A and B| N / (|A| |B|)
#: (1: no more overlap than chance), N the state's contacts.
DERIVED = {"lift_rc_path_chains": lambda r: (r["frac_chains_in_rc_path"] * r["n_contacts"] / r["n_contacts_rc_path"]
                                             if r["n_contacts_rc_path"] > 0 else float("nan"))}


def _states(camp):
    """(job, seed, state path) of the done jobs' final states of campaign ``camp``, in seed order."""
    out = [(jid, int(str(row["params"].get("seed"))), os.path.join(camp, s["path"]))
           for jid, row in _jobs(camp).items() if row["status"] == "done" for s in row["states"]]
    return sorted(out, key=lambda t: (t[1], t[2]))


def run(name, workers=1):
    """System ``name``'s first seeds run again (resumable), checked, compared: the records directory."""
    n = SYSTEMS[name]
    camp_root, rec_root = os.path.join(CACHE, "campaigns"), os.path.join(CACHE, "records")
    rec = dem.run(name, workers=workers, count=n, cache=camp_root, results=rec_root)
    bad = compare_records(rec, os.path.join(RESULTS_OF[spec_of(name)["part"]], name))
    check = (f"{len(record_rows(rec))} states' configs.csv and fbar.csv rows equal to the stored ones "
             f"bit for bit" if not bad else f"{len(bad)} state(s) differ from the stored records: {bad[0]}")
    print(f"chains: {name}: {check}", flush=True)
    return compare(name, campaign_dir(name, camp_root), check, regenerated=not bad)


def compare(name, camp, check, regenerated, root=None):
    """Every final state of ``camp`` compared at :data:`R_C` [name], into <root>/<name>/ (chains.csv, run.json)."""
    from granperc.analysis.chaincompare import compare_one
    rows, cpu = [], []
    for jid, seed, path in _states(camp):
        t0 = time.process_time()
        d = compare_one(path, r_c=R_C[name], **SETTINGS)
        cpu.append(time.process_time() - t0)
        rows.append(dict(state=os.path.basename(path), job=jid, seed=seed, **d))
    if not rows:
        raise SystemExit(f"chains: {name}: no final state in {camp}")
    out = os.path.join(root or RESULTS, name)
    os.makedirs(out, exist_ok=True)
    write_csv(os.path.join(out, "chains.csv"), list(rows[0]), rows)   # compare_one's numbers are finite or NaN
    write_json(os.path.join(out, "run.json"), dict(
        system=name, records_version=RECORDS_VERSION, r_c=R_C[name], settings=SETTINGS, n_states=len(rows),
        protocol=params_of(name), check=check, regenerated=bool(regenerated),
        cpu_s_jobs={j: round(float(r["cpu_s"] or 0.0), 2) for j, r in _jobs(camp).items() if r["status"] == "done"},
        cpu_s_compare_per_state=round(float(np.mean(cpu)), 4), date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        command=f"/usr/bin/python3 studies/reproduction_chains.py run --systems {name}"))
    print(f"chains: {name}: {len(rows)} states compared ({np.mean(cpu) * 1e3:.0f} ms CPU each) -> "
          f"{os.path.relpath(out, REPO)}", flush=True)
    return out


def load(name, root=RESULTS):
    """(run.json, chains.csv rows: floats but state and job) of ``name``; None without :data:`RECORDS_VERSION`'s."""
    meta = read_json(os.path.join(root, name, "run.json")) or {}
    if meta.get("records_version") != RECORDS_VERSION or not os.path.exists(os.path.join(root, name, "chains.csv")):
        return None
    return meta, [{k: (v if k in ("state", "job") else float(v)) for k, v in r.items()}
                  for r in _read_csv(os.path.join(root, name, "chains.csv"))]


def summarize(rows, keys=REPORT_KEYS):
    """{key: (mean, SE, configurations)} over the configurations' means (NaN, an empty set's fraction, left out)."""
    from granperc.stats.fss import group_means
    jobs = [r["job"] for r in rows]
    out = {}
    for k in keys:
        v = np.asarray(group_means([DERIVED[k](r) if k in DERIVED else r[k] for r in rows], jobs), dtype=float)
        v = v[np.isfinite(v)]
        out[k] = (float(v.mean()) if len(v) else float("nan"),
                  float(v.std(ddof=1) / len(v) ** 0.5) if len(v) > 1 else float("nan"), int(len(v)))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cmd", choices=("run",))
    ap.add_argument("--systems", default=",".join(SYSTEMS), help=f"comma-separated, of {', '.join(SYSTEMS)}")
    ap.add_argument("--workers", type=int, default=1)
    a = ap.parse_args(argv)
    names = [s for s in a.systems.split(",") if s]
    if bad := [s for s in names if s not in SYSTEMS]:
        ap.error(f"unknown system(s) {', '.join(bad)} (known: {', '.join(SYSTEMS)})")
    for name in names:
        run(name, a.workers)
    return 0


if __name__ == "__main__":
    sys.exit(main())
