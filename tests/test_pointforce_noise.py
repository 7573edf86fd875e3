"""studies/pointforce_noise.py: the near/far measures of Delta F_n, its campaign table, its report table."""
import os
import sys
from types import SimpleNamespace

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "studies"))

import pointforce_noise as pn  # noqa: E402


def _bed(value_of_distance):
    """Contact points on a 0.5-spaced grid of a 20 x 10 bed, Delta F_n from the distance to the top middle."""
    x, y = np.meshgrid(np.arange(0.0, 20.01, 0.5), np.arange(0.0, 10.01, 0.5))
    cp = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    d = np.hypot(cp[:, 0] - 10.0, cp[:, 1] - 10.0)
    return SimpleNamespace(cpoint=cp, dfn=value_of_distance(d), fn=np.full(len(d), 4.0)), d


def test_measure_separates_the_near_field_from_the_far_field():
    st, d = _bed(lambda d: np.where(d < 2.5, 1.0, np.where(d > 5.0, -2.0, 0.5)))
    m = pn.measure(st)
    assert m["near"] == 1.0 and m["far"] == 2.0 and m["fn"] == 4.0   # H = 10: near < 2.5, far > 5
    assert np.isclose(m["grew"], np.mean(d <= 5.0))
    st, _ = _bed(lambda d: np.where(d < 2.5, 3.0, 0.0) + np.where(d > 5.0, np.sign(np.sin(d)) * 0.1, 0.0))
    m = pn.measure(st)
    assert m["near"] == 3.0 and np.isclose(m["far"], 0.1)


def test_the_table_has_every_case_with_the_force_and_the_null(tmp_path):
    from granperc.campaign.table import read_table
    path = tmp_path / "cases.table"
    path.write_text(pn.table_text())
    rows = read_table(str(path))
    assert len(rows) == 2 * len(pn.CASES)
    forces = sorted({float(r.params["pointForce"]) for r in rows})
    assert forces == sorted(pn.FORCES)
    w80 = [r for r in rows if float(r.params["W2"]) == 80.0]
    assert w80 and all(float(r.params["phi0"]) == 0.2 for r in w80)
    assert all(float(r.params["phi0"]) == 0.1 for r in rows if float(r.params["W2"]) != 80.0)   # the scene default


def test_block_says_resolved_only_when_the_null_is_small():
    def row(ke, f, far):
        return dict(W2=40.0, H=20.0, keStop=ke, keGrains="all", pointForce=f, cpu_s=10.0, near=0.1, far=far, grew=0.7,
                    fn=10.0)
    rec = dict(noise_max=1.0 / 3.0, seed=1, cases=[row(1e-6, 1.0, 0.45), row(1e-6, 1e-3, 0.43),
                                                   row(1e-12, 1.0, 0.020), row(1e-12, 1e-3, 0.005)])
    lines = pn.block_lines(rec)
    body = [ln for ln in lines if ln.startswith("| 40 x 20")]
    assert [ln.split("|")[2].strip() for ln in body] == ["1e-06", "1e-12"]   # loosest first
    assert body[0].rstrip(" |").endswith("no") and "0.96" in body[0]
    assert body[1].rstrip(" |").endswith("yes") and "0.25" in body[1]
    assert pn.block_lines(dict(rec, cases=[])) == lines[:4]


def test_recorded_cases_are_left_out_of_the_campaign_and_kept_in_the_records(tmp_path):
    """A fresh machine (no campaign cache): the table holds only the jobs not in the records, the 2W = 80 beds
    with restart checkpoints; the records merge the new jobs with the stored rows, in CASES order."""
    from granperc.campaign.table import read_table
    stored = pn.recorded()
    assert len(stored) >= 20   # the committed records
    path = tmp_path / "cases.table"
    path.write_text(pn.table_text(skip=set(stored)))
    rows = read_table(str(path))
    keys = [pn.case_key(r.params["W2"], r.params["keStop"], "all" if r.params["keGrains"] == "*"
                        else r.params["keGrains"].strip("'"), r.params["pointForce"]) for r in rows]
    assert not set(keys) & set(stored) and len(rows) == 2 * len(pn.CASES) - len(stored)
    path.write_text(pn.table_text())
    full = read_table(str(path))
    assert all((r.params["checkpointEvery"] != "*") == (float(r.params["W2"]) >= 80) for r in full)
    new = dict(next(iter(stored.values())), near=9.0)
    merged = pn._merged([new], stored)
    assert len(merged) == len(stored) and merged[0]["near"] == 9.0 and merged[1:] == list(stored.values())[1:]
