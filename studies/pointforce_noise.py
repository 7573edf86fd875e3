# -*- coding: utf-8 -*-
"""Is the point-force bed's Delta F_n the bed's response to the force, or creep? (issue 30, A)

The point-force analysis (SPEC section 4; docs/reproduction.md, part 4) keeps the contacts whose normal force
grew, Delta F_n = F_n(after the force) - F_n(before) > 0, weighted by Delta F_n. A bed called static once its
KE per grain is below ``keStop`` still creeps, and what it creeps between the two states is in Delta F_n too.
This study measures the two apart on one seed per bed size: the same settled bed with the published force
(``pointForce`` = 1 m_p g) and with a force 1000 times smaller (the null: its Delta F_n is the creep alone),
at several ``keStop``. Per state (:func:`measure`):

* ``near``: the mean Delta F_n of the contacts within H/4 of the force point (the response's near field);
* ``far``: the mean |Delta F_n| of the contacts farther than H/2 from it;
* ``grew``: the share of contacts with Delta F_n > 0 (the analysed network);

the force point is the middle of the free surface (x = W, the highest contact), mean F_n for scale. The
response is resolved at a keStop when the null's ``far`` is well below the force's (:data:`NOISE_MAX`).

    /usr/bin/python3 studies/pointforce_noise.py run      # resumable campaign (studies/cache/pointforce_noise)
                                                          # of the cases not in the records yet
    /usr/bin/python3 studies/pointforce_noise.py records  # the records of the jobs done so far (an interrupted run)
    /usr/bin/python3 studies/pointforce_noise.py report   # prints the table; reproduction.py report puts it in
                                                          # docs/reproduction.md (block part4-noise)

The records keep every case measured before (the campaign's cache is not kept between sessions): ``run``
leaves them out of its table and ``records`` merges the campaign's jobs with them. The 2W = 80 beds write a
restart checkpoint every :data:`CHECKPOINT_EVERY` time units (an hour of CPU a job), carried to the next session
in :data:`CARRIED` (:mod:`granperc.campaign.carry`).

Cost (2026-12-24, 2 cores under load 3): bed 2W = 40, H = 20: 16 CPU-s per job at keStop 1e-6, 36 at 1e-9,
85 at 1e-11, 98 at 1e-12; 2W = 20: 3 CPU-s at 1e-6.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, REPO)

from granperc.outputs import atomic_write_text, read_json, write_json  # noqa: E402

CACHE = os.path.join(HERE, "cache", "pointforce_noise")
RECORDS = os.path.join(HERE, "results", "reproduction", "part4", "pointforce_noise.json")
#: (2W, H, keStop, extra parameters) of the beds measured; seed 1, the part 4 protocol otherwise (scene defaults, phi0 0.1;
#: tMax raised; 2W = 80 filled from 2W = 40's height, as its size series, reproduction_systems.SIZES4; one bed
#: static on the load-bearing grains' KE alone, keGrains = 'bearing', as uniaxial2d's series). 1e-13, past the
#: published stop: whether a stricter stop resolves the 2W = 80 bed, whose null is 0.44 of its response at 1e-12.
CASES = ([(20.0, 10.0, ke, {}) for ke in (1e-6, 1e-9, 1e-12)]
         + [(40.0, 20.0, ke, {}) for ke in (1e-6, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13)]
         + [(40.0, 20.0, 1e-12, dict(keGrains="bearing"))]
         + [(80.0, 40.0, ke, dict(phi0=0.2)) for ke in (1e-12, 1e-13)])
#: The force and the null (in m_p g).
FORCES = (1.0, 1e-3)
#: ``checkpointEvery`` of the 2W = 80 beds' jobs not recorded yet (an hour of CPU each; about 10 checkpoints a run)
CHECKPOINT_EVERY = 50.0
#: the restart checkpoints of the unfinished jobs, carried to the next session (committed)
CARRIED = os.path.join(HERE, "results", "reproduction", "part4", "checkpoints", "pointforce_noise")
#: Resolved: the null's far-field |Delta F_n| at most this share of the force's.
NOISE_MAX = 1.0 / 3.0


def case_key(w, ke, grains, force):
    """The key of one job: (2W, keStop, keGrains ('all' for the scene's default), pointForce), as floats."""
    return (float(w), float(ke), grains, float(force))


def recorded(records=None):
    """{:func:`case_key`: row} of the stored records (``records``: their dict, default :data:`RECORDS`)."""
    records = records if records is not None else (read_json(RECORDS) or {})
    return {case_key(r["W2"], r["keStop"], r["keGrains"], r["pointForce"]): r for r in records.get("cases", [])}


def table_text(skip=()):
    """The campaign's yade-batch table: every case with each of :data:`FORCES`, less the jobs whose
    :func:`case_key` is in ``skip`` (those recorded before); the 2W = 80 beds with :data:`CHECKPOINT_EVERY`."""
    rows = ["W2 H keStop pointForce phi0 keGrains checkpointEvery tMax seed description"]
    rows += [f"{w:g} {h:g} {ke:g} {f:g} {x.get('phi0', 0.1):g} {repr(x['keGrains']) if 'keGrains' in x else '*'} "
             f"{CHECKPOINT_EVERY if w >= 80 else '*'} "
             f"6000.0 1 pf-W{w:g}-ke{ke:g}{'-' + x['keGrains'] if 'keGrains' in x else ''}-F{f:g}"
             for w, h, ke, x in CASES for f in FORCES
             if case_key(w, ke, x.get("keGrains", "all"), f) not in skip]
    return "\n".join(rows) + "\n"


def measure(state):
    """``near``, ``far``, ``grew`` and the mean F_n of a point-force state (a :class:`granperc.state.State`)."""
    cp, dfn = np.asarray(state.cpoint), np.asarray(state.dfn)
    x, y = cp[:, 0], cp[:, 1]
    top = y.max()
    d = np.hypot(x - 0.5 * (x.max() + x.min()), y - top)
    h = top - y.min()
    return dict(near=float(dfn[d < h / 4].mean()), far=float(np.abs(dfn[d > h / 2]).mean()),
                grew=float(np.mean(dfn > 0)), fn=float(np.mean(state.fn)))


def _campaign():
    from granperc.campaign.engine import Campaign
    os.makedirs(CACHE, exist_ok=True)
    tab, text = os.path.join(CACHE, "cases.table"), table_text(skip=set(recorded()))
    if text.count("\n") < 2:   # every case recorded: no campaign
        return None
    atomic_write_text(tab, text)
    c = Campaign(CACHE, [(tab, os.path.join(REPO, "scenarios", "pointforce2d.py"))])
    c.prepare()
    return c


def run(workers=2):
    """The campaign of the cases not recorded yet (resumable; carried checkpoints restored first), then
    :func:`records`. SIGTERM stops it as Ctrl-C does: the checkpoints are saved and the records written."""
    from granperc.campaign.command import stop_on_sigterm
    from granperc.parallel import close_client, make_cluster
    os.environ["PYTHONPATH"] = REPO + os.pathsep + os.environ.get("PYTHONPATH", "")
    c = _campaign()
    if c is None:
        return records(c)
    from granperc.campaign import carry
    carry.restore_noted(CARRIED, CACHE, "pointforce_noise")
    stop_on_sigterm()
    try:
        c.run(lambda: make_cluster("local", workers))
    except KeyboardInterrupt:
        print("pointforce_noise: interrupted; `run` continues", flush=True)
    finally:
        if c.client is not None:
            close_client(c.client)
        carry.save_noted(CACHE, CARRIED, "pointforce_noise")
    return records(c)


def records(c=None):
    """:data:`RECORDS`: the campaign's finished jobs and the stored rows of the jobs it does not have, in
    :data:`CASES` order (a case shows in the report once both of its runs are)."""
    from granperc.campaign.ledger import Ledger
    from granperc.campaign.table import evaluate
    from granperc.state import load_state
    c = c or _campaign()
    done = Ledger(CACHE).jobs() if os.path.exists(os.path.join(CACHE, "campaign.sqlite")) else {}
    rows = []
    for job in c.jobs if c else ():
        p = job.row.params
        state = [f for f in glob.glob(os.path.join(job.outdir, "*.npz")) if not f.endswith("-before.npz")]
        if done.get(job.id, {}).get("status") != "done" or len(state) != 1:
            continue
        rows.append(dict(W2=float(p["W2"]), H=float(p["H"]), keStop=float(p["keStop"]),
                         keGrains="all" if p["keGrains"] == "*" else evaluate(p["keGrains"]),
                         pointForce=float(p["pointForce"]), cpu_s=round(float(done[job.id]["cpu_s"] or 0.0), 1),
                         **{k: round(v, 6) for k, v in measure(load_state(state[0])).items()}))
    rows = _merged(rows, recorded())
    write_json(RECORDS, dict(cases=rows, noise_max=NOISE_MAX, seed=1))
    return rows


def _merged(new, stored):
    """Rows ``new`` and those of ``stored`` ({case_key: row}) whose key ``new`` lacks, in :data:`CASES` x
    :data:`FORCES` order (a row of a case no longer in CASES goes last)."""
    by = dict(stored)
    by.update(recorded(dict(cases=new)))
    order = [case_key(w, ke, x.get("keGrains", "all"), f) for w, h, ke, x in CASES for f in FORCES]
    return [by[k] for k in order if k in by] + [r for k, r in by.items() if k not in order]


def block_lines(records=None):
    """The report's table (markdown lines) from :data:`RECORDS` (``records``: its dict); [] when not run."""
    records = records if records is not None else read_json(RECORDS)
    if not records:
        return []
    lines = ["Delta F_n: the response to the force or creep (`studies/pointforce_noise.py`; seed 1; "
             "near: mean Delta F_n within H/4 of the force point; far: mean |Delta F_n| beyond H/2; "
             "null: a force of 1e-3 m_p g instead of 1, its Delta F_n the creep alone; resolved: the null's far "
             f"at most {records['noise_max']:.2g} of the force's)", "",
             "| 2W x H | keStop | near, force | near, null | far, force | far, null | null / force (far) | "
             "Delta F_n > 0, force | mean F_n | CPU-s (force) | resolved |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    by = {(r["W2"], r["keStop"], r["keGrains"], r["pointForce"]): r for r in records["cases"]}
    for w, h, ke, grains in sorted({(r["W2"], r["H"], r["keStop"], r["keGrains"]) for r in records["cases"]},
                                   key=lambda k: (k[0], -k[2], k[3])):
        f, z = by.get((w, ke, grains, 1.0)), by.get((w, ke, grains, 1e-3))
        if f is None or z is None:
            continue
        ratio = z["far"] / f["far"]
        lines.append(f"| {w:g} x {h:g} | {ke:g}{'' if grains == 'all' else ' (load-bearing grains)'} | "
                     f"{f['near']:+.4f} | {z['near']:+.4f} | {f['far']:.4f} | {z['far']:.4f} | {ratio:.2f} | "
                     f"{f['grew']:.2f} | {f['fn']:.2f} | {f['cpu_s']:.0f} | "
                     f"{'yes' if ratio <= records['noise_max'] else 'no'} |")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=("run", "records", "report"),
                    help="run: the campaign, then the records; records: from the jobs done so far; report: print")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    if a.what == "run":
        run(a.workers)
    elif a.what == "records":
        from granperc.campaign import carry
        carry.save_noted(CACHE, CARRIED, "pointforce_noise")
        records()
    print("\n".join(block_lines()) or "pointforce_noise: no records yet (run first)")


if __name__ == "__main__":
    main()
