"""The speed/accuracy sweep (studies/speed_accuracy.py): parameters and statistics.

The sweep itself is hours of YADE; here: one tiny job through the campaign engine, every point's parameters are
accepted by its scene (names and checks, without running it), and the
statistics (bootstrap error bars, permutation noise floor) detect a shift
they should detect and do not flag two samples of the same distribution.
"""

import importlib
import os
import sys

import numpy as np
import pytest

from conftest import needs_yade

HERE = os.path.dirname(os.path.abspath(__file__))
STUDIES = os.path.join(os.path.dirname(HERE), "studies")
sys.path.insert(0, STUDIES)
sa = importlib.import_module("speed_accuracy")
rep = importlib.import_module("speed_accuracy_report")
cfg = importlib.import_module("speed_accuracy_config")


def scene_defaults(scene):
    """{name: default} of the DEFAULTS literal of scenarios/SCENE.py, read without YADE."""
    import ast
    tree = ast.parse(open(os.path.join(os.path.dirname(HERE), "scenarios", scene + ".py")).read())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "DEFAULTS":
            return {kw.arg: ast.literal_eval(kw.value) for kw in node.value.keywords}
    raise ValueError(f"scenarios/{scene}.py has no DEFAULTS")


@pytest.mark.parametrize("scene", list(sa.POINTS))
def test_every_point_uses_only_scene_parameters(scene):
    from yadescripts.model import MODEL_DEFAULTS
    from yadescripts.params import RUN_DEFAULTS
    # every scene's own parameters, the contact model's, and the run-wide ones every scene takes (checkpointEvery)
    names = set(scene_defaults(scene)) | set(MODEL_DEFAULTS) | set(RUN_DEFAULTS)
    for point, (_, over, _) in sa.POINTS[scene].items():
        if over is None:
            assert point in sa.SNAPSHOTS
            continue
        p = sa.point_params(scene, point)
        unknown = set(p) - names
        assert not unknown, f"{scene}/{point}: parameters the scene does not have: {unknown}"
        assert p["checkEvery"] >= 20


def test_shear_points_keep_the_inertial_number():
    # I = gammadot sqrt(rho/sigma) with gammadot = 2 Vw / gap (gap ~ L aspect)
    p = sa.point_params("shear2d", "ref")
    gdot = 2 * p["Vw"] / (p["L"] * p["aspect"])
    assert gdot * np.sqrt((4 / np.pi) / 0.75) == pytest.approx(1e-3, rel=1e-9)
    q = sa.point_params("shear2d", "I1e-2")
    assert q["Vw"] / p["Vw"] == pytest.approx(10.0)
    # the states lie after the ramp: steady window starts half a strain after the ramp's strain
    assert p["strainSteady"] == pytest.approx(gdot * p["tRamp"] + 0.5, rel=1e-6)


def test_stiffness_points_keep_the_restitution():
    from yadescripts.model import restitution
    ref = sa.point_params("iso2d", "ref")
    for pt in ("kn0.1", "kn0.3"):
        p = sa.point_params("iso2d", pt)
        assert restitution(p["kn"], p["gammaN"]) == pytest.approx(restitution(ref["kn"], ref["gammaN"]), abs=1e-12)


def _records(point, n, shift=0.0, seed=0, scene="iso2d"):
    """Synthetic records: phi ~ N(0.8 + shift, 0.005); r_span ~ N(0.6 + shift, 0.05)."""
    rng = np.random.default_rng(seed)
    out = []
    for s in range(n):
        rspan = 0.6 + shift + 0.05 * rng.standard_normal()
        perc = "".join("1" if r <= rspan else "0" for r in sa.R_GRID)
        num = 10 * np.exp(-((sa.R_GRID - 0.6 - shift) / 0.1) ** 2) * (1 + 0.1 * rng.standard_normal())
        out.append(dict(status="ok", scene=scene, point=point, job_point=point, group="dt", seed=s + 1, sample=0,
                        phi=0.8 + shift + 0.005 * rng.standard_normal(), z=3.1 + 0.03 * rng.standard_normal(),
                        wall_stress=2.45, mu_eff=None, r_span=rspan, percolates=perc,
                        S_num=list(num + 1.0), S_den=[1.0] * len(sa.R_GRID), Fbar=list(1 + 0.1 * sa.R_GRID),
                        cpu_s=10.0, steps=100, time=1.0, n_grains=100, ke_rattler_fraction=0.99))
    return out


def test_permutation_floor_flags_a_real_shift_only():
    ref = rep.blocks_of(_records("ref", 10, seed=1), "iso2d", "ref")
    same = rep.blocks_of(_records("a", 10, seed=2), "iso2d", "a")
    moved = rep.blocks_of(_records("b", 10, shift=0.02, seed=3), "iso2d", "b")   # 4 sd of phi, 0.4 sd of r_span
    e_same = rep.error_stats(same, ref, seed=0)
    e_moved = rep.error_stats(moved, ref, seed=0)
    assert e_moved["phi"]["p"] < 0.01 and abs(e_moved["phi"]["err"]) > e_moved["phi"]["floor"]
    assert e_same["phi"]["p"] > 0.05 and abs(e_same["phi"]["err"]) < e_same["phi"]["floor"]
    # the noise floor of a mean difference is about 1.96 sqrt(2/n) sd (two samples of n = 10)
    assert e_same["phi"]["floor"] == pytest.approx(1.96 * np.sqrt(2 / 10) * 0.005, rel=0.35)
    # bootstrap SE of the difference of means: sqrt(2/n) sd
    assert e_same["phi"]["se"] == pytest.approx(np.sqrt(2 / 10) * 0.005, rel=0.35)
    # P(r) of 10 configurations: its largest |dP| under the null is of order 0.4-0.6
    assert 0.2 <= e_same["P"]["floor"] <= 0.8


def test_pooled_S_and_the_report_document(tmp_path, monkeypatch):
    recs = _records("ref", 6, seed=4) + _records("dt10", 6, shift=0.05, seed=5)
    for r in recs:
        r["params"] = sa.point_params("iso2d", r["job_point"])
    monkeypatch.setattr(rep, "DOC", str(tmp_path / "doc.md"))     # the report's outputs (its module's names)
    monkeypatch.setattr(rep, "FIGDIR", str(tmp_path))
    monkeypatch.setattr(rep, "TABLE_DIR", str(tmp_path))
    monkeypatch.setattr(rep, "B_BOOT", 200)
    monkeypatch.setattr(rep, "B_PERM", 200)
    st = rep.ensemble_stats(rep.blocks_of(recs, "iso2d", "dt10"))
    assert st["S_r"] == pytest.approx(0.65, abs=0.011)        # the peak of the synthetic S(r)
    assert rep.report(recs) == 0
    doc = (tmp_path / "doc.md").read_text()
    assert "dt = t_coll/10" in doc and "speed-up" in doc
    assert (tmp_path / "speed_accuracy_iso2d.png").stat().st_size > 10000


def test_one_table_per_job_with_stable_job_ids(tmp_path, monkeypatch):
    """Each job is a one-row table of exactly its point's parameters and its seed, so its campaign job id
    does not depend on which other jobs run with it; the campaign runs them in the sweep's order."""
    from granperc.campaign.engine import Campaign

    monkeypatch.setattr(sa, "CACHE", str(tmp_path))
    jobs = [("shear2d", "ref", 1), ("shear2d", "fast", 1), ("iso2d", "ref", 2)]
    pairs = sa.write_tables(str(tmp_path / "t"), jobs)
    head, row = open(pairs[1][0]).read().split("\n")[:2]
    assert head.split() == ["description"] + list(sa.point_params("shear2d", "fast")) + ["seed"]
    assert row.split()[0] == "shear2d-fast-s1" and pairs[2][1].endswith("scenarios/iso2d.py")
    c1 = Campaign(tmp_path / "c", pairs).prepare()
    c2 = Campaign(tmp_path / "c", sa.write_tables(str(tmp_path / "u"), jobs[1:2])).prepare()
    assert [j.id for j in c1][1] == c2[0].id
    assert [j.order for j in c1] == sorted(j.order for j in c1)


@needs_yade
def test_run_goes_through_the_campaign_engine_and_collects_from_its_ledger(tmp_path, monkeypatch):
    """`speed_accuracy.py run` of one (tiny) job: run on the campaign engine, recorded in its ledger,
    collected into runs.jsonl from the ledger's state directory; a second run finds nothing to do."""
    import argparse

    from granperc.campaign.ledger import Ledger

    sys.path.insert(0, os.path.dirname(HERE))
    from yadescripts.model import FAST_DEFAULTS

    tiny = dict(FAST_DEFAULTS, L=6.0, tRamp=3.0, tMax=200.0, reportDt=2.0, maxOverlap=0.05, keStop=1e-4,
                keGrains="bearing")
    monkeypatch.setattr(sa, "CACHE", str(tmp_path))
    monkeypatch.setattr(sa, "RUNS", str(tmp_path / "runs.jsonl"))
    monkeypatch.setattr(sa, "point_params", lambda scene, point: dict(tiny))
    args = argparse.Namespace(scene="iso2d", points="fast", seeds=1, max_cpu_h=None, dry_run=False, jobs=1)
    assert sa.run(args) == 0
    (row,) = Ledger(sa.campaign_dir()).jobs().values()
    assert row["status"] == "done" and row["description"] == "iso2d-fast-s1"
    recs = sa.load_records()
    assert len(recs) == 1 and recs[0]["status"] == "ok" and recs[0]["point"] == "fast" and recs[0]["seed"] == 1
    assert sa.outdir("iso2d", "fast", 1) == os.path.join(sa.campaign_dir(), "states", row["job"])
    assert recs[0]["cpu_s"] > 0 and 0.6 < recs[0]["phi"] < 0.95
    assert sa.missing_jobs(["iso2d"], ["fast"], 1) == []


def test_missing_jobs_run_named_points_in_the_order_named(tmp_path, monkeypatch):
    """``run --points B,A`` runs B's seeds, then A's; without names the seed rounds come first and the
    LAST points (the costly shear ones) after everything else."""
    monkeypatch.setattr(sa, "RUNS", str(tmp_path / "runs.jsonl"))   # nothing recorded
    jobs = sa.missing_jobs(["shear2d"], ["refL20", "dt100"], seeds=2)
    assert jobs == [("shear2d", "refL20", 1), ("shear2d", "refL20", 2), ("shear2d", "dt100", 1),
                    ("shear2d", "dt100", 2)]
    every = sa.missing_jobs(["shear2d"], seeds=2)
    firsts = [p for _, p, s in every if s == 1]
    assert every[-1][1] in sa.LAST["shear2d"] and every[0][2] == 1
    assert "refL20" not in firsts[:len(firsts) - len(sa.LAST["shear2d"])]


def test_a_jammed_box_is_a_failed_configuration_not_an_average():
    """An iso2d run whose contact network carries less than half of sigma (walls jammed at a corner) is
    counted as failed and left out of its point's seed blocks; the same ratio in a sheared periodic cell
    (no corners: a collisional flow) is kept, and 0.6 (warned by the scene, still a packing) is kept."""
    def rec(scene, seed, pc):
        return dict(scene=scene, point="ref", job_point="ref", seed=seed, sample=0, status="ok", phi=0.8,
                    z=3.1, wall_stress=2.45, mu_eff=0.3, p_contact=pc, r_span=0.6, percolates="11",
                    S_num=[1.0], S_den=[2.0], Fbar=[1.0], cpu_s=10.0, steps=100, time=1.0, n_grains=103,
                    n_contacts=6)
    recs = [rec("iso2d", 1, 0.95), rec("iso2d", 2, 0.06), rec("iso2d", 3, 0.6), rec("shear2d", 1, 0.3)]
    assert "carries 6% of sigma" in rep.failure(recs[1]) and "6 contacts" in rep.failure(recs[1])
    assert rep.failure(recs[0]) is None and rep.failure(recs[2]) is None and rep.failure(recs[3]) is None
    assert [b["seed"] for b in rep.blocks_of(recs, "iso2d", "ref")] == [1, 3]
    assert [b["seed"] for b in rep.blocks_of(recs, "shear2d", "ref")] == [1]
    assert rep.failure(dict(recs[0], status="failed", message="guard: overlap")) == "guard: overlap"


def test_flag_count_against_chance():
    """Flags (p < 0.05) counted over a scene's unpaired tests, the controlled iso2d wall stress and the
    paired snapshot rows left out; the chance probability is the binomial tail, computed here by hand."""
    from math import comb

    def row(scene, ps, paired=False):
        return dict(scene=scene, label="x", err={m: dict(p=ps.get(m, 0.5), paired=paired) for m in rep.METRICS})

    rows = [row("iso2d", {"phi": 0.01, "wall": 0.001}),           # wall: controlled, not counted
            row("iso2d", {"z": 0.03, "S": 0.2}),
            row("iso2d", {"phi": 0.001}, paired=True),             # snapshots of the same runs: not counted
            row("shear2d", {"wall": 0.01})]
    out = rep.flag_count(rows)
    n_iso = 2 * (len(rep.METRICS) - 1)
    t, k, expect, pk = out["iso2d"]
    assert (t, k) == (n_iso, 2) and expect == pytest.approx(0.05 * n_iso)
    by_hand = 1 - sum(comb(n_iso, i) * 0.05 ** i * 0.95 ** (n_iso - i) for i in range(2))
    assert pk == pytest.approx(by_hand, rel=1e-9)
    assert out["shear2d"][:2] == (len(rep.METRICS), 1)


@pytest.mark.parametrize("scene", list(sa.POINTS))
def test_fast_tables_are_the_documented_protocol(scene):
    """scenarios/SCENE-fast.table is generated from speed_accuracy_config.FAST_* (no drift by hand edits)."""
    path = os.path.join(os.path.dirname(HERE), "scenarios", f"{scene}-fast.table")
    assert open(path).read() == cfg.fast_table_text(scene)


def _table_row(scene, k=1):
    from conftest import REPO
    rows = [ln.split() for ln in open(os.path.join(REPO, "scenarios", scene + "-fast.table"))
            if ln.strip() and not ln.startswith("#")]
    return {n: eval(v) for n, v in zip(rows[0], rows[k]) if n != "description"}


@pytest.mark.yade
@pytest.mark.slow   # 30-45 s at L = 10, 70 at L = 20: `make test-slow` (part 2's growth test runs the row's protocol on a short ramp)
@pytest.mark.parametrize("L", [10.0, 20.0])
def test_fast_iso2d_table_row_runs_to_its_state(tmp_path, L):
    """The first row of the iso2d fast table (ramp 300, KE 1e-9 of the load-bearing grains, tMax 1800) runs to
    its final state with YADE: at L = 10 (part 2's smallest size, 103 grains: about 20-40 CPU-s) and at the
    row's own L = 20 (412 grains, about 70 CPU-s), both with `make test-slow`. Every other parameter is the row's."""
    from conftest import run_yade
    from granperc.state import load_state
    params = _table_row("iso2d")
    assert params["L"] == 20.0
    params.update(L=L, outdir=str(tmp_path))
    r = run_yade(os.path.join("scenarios", "iso2d.py"), params, cwd=str(tmp_path), timeout=600)
    assert r.returncode == 0, r.stdout[-3000:]
    from test_scenes_2d import state_file
    st = load_state(state_file(tmp_path, f"iso2d-L{L:g}-seed1"))   # parameters off their defaults: hashed name
    assert st.meta["params"]["keGrains"] == cfg.FAST_ISO_KN05["keGrains"]
    assert st.meta["params"]["tRamp"] == cfg.FAST_ISO_KN05["tRamp"] == 300.0
    assert st.meta["params"]["kn"] == pytest.approx(0.5 * cfg.KN_PUB)
    assert st.meta["params"]["L"] == L
    assert st.meta["ke_bearing"] < cfg.FAST_ISO_KN05["keStop"]
    # 412 grains at L = 20 (N ~ L^2), about 1.5 contacts a grain: 350 and 500 at L = 20, a quarter at L = 10
    area = (L / 20.0) ** 2
    assert st.n_grains > 350 * area and st.n_contacts > 500 * area
    assert "rattlers hold" in r.stdout


@pytest.mark.yade
def test_fast_shear2d_table_row_starts(tmp_path):
    """The first row of the shear2d fast table is accepted and runs (3000 steps, partial state)."""
    from conftest import run_yade
    params = _table_row("shear2d")
    params.update(outdir=str(tmp_path), maxSteps=3000)
    r = run_yade(os.path.join("scenarios", "shear2d.py"), params, cwd=str(tmp_path), timeout=300)
    assert r.returncode == 0, r.stdout[-3000:]
    from test_scenes_2d import state_file
    assert os.path.exists(state_file(tmp_path, "shear2d-L20-seed1", "-partial"))


def test_paired_statistics_of_snapshots_of_the_same_runs():
    """Snapshots of the reference runs: a tiny but systematic shift is resolved by the paired test."""
    ref = _records("ref", 8, seed=6)
    snap = [dict(r, point="keb1e-9", phi=r["phi"] + 1e-4) for r in ref]   # same states, phi + 1e-4
    rb, pb = rep.blocks_of(ref, "iso2d", "ref"), rep.blocks_of(snap, "iso2d", "keb1e-9")
    paired = rep.error_stats(pb, rb, seed=0, paired=True)["phi"]
    unpaired = rep.error_stats(pb, rb, seed=0, paired=False)["phi"]
    assert paired["err"] == pytest.approx(1e-4, rel=1e-6)
    assert paired["se"] < 1e-9 and paired["p"] <= 0.01          # every pair moved the same way: 2^-8 null
    assert unpaired["p"] > 0.5 and unpaired["floor"] > 20 * 1e-4  # lost in the seed scatter when unpaired


def test_records_hold_the_contact_pressure_and_store_non_finite_values_as_null(tmp_path, monkeypatch):
    """contact_stress of one grain pressed between two wall spheres with fn = 2 sigma in a cell of period 1:
    p_contact = sigma (sigma_yy = 2 sigma, sigma_xx = 0, domain 1 x 1); a NaN of a record is written as null."""
    import json

    from granperc import State
    from granperc.state import Wall
    monkeypatch.setattr(sa, "RUNS", str(tmp_path / "runs.jsonl"))
    sigma = 2.45
    st = State.from_arrays(pos=[[0.5, 0.0], [0.5, 1.0], [0.5, 2.0]], radius=[0.5] * 3, wall=[0, -1, 1],
                           walls=[Wall("y-", 1, -1), Wall("y+", 1, 1)], contacts=[[0, 1], [1, 2]],
                           fn=[2 * sigma] * 2, dim=2, box_lo=[0, -0.5, -0.5], box_hi=[1, 2.5, 0.5],
                           periodic=(True, False, False), perc_axes=(1,), meta={"params": dict(sigma=sigma)})
    assert sa.contact_stress(st)["p_contact"] == pytest.approx(1.0)
    sa.append_records([dict(status="ok", scene="iso2d", point="ref", seed=1, z=float("nan"))])
    line = open(sa.RUNS).readline()
    assert '"z": null' in line and "NaN" not in line and json.loads(line)["z"] is None


def test_one_run_speedup_of_a_new_row_is_chained_through_the_old(tmp_path, monkeypatch):
    """A table row measured in one run against the previous row (speedup.json ``scene:new/old``) gets the
    product of that ratio and the previous row's own one-run ratio against the reference; a point measured
    against a reference protocol run keeps ``scene:point``."""
    import json
    cfg = importlib.import_module("speed_accuracy_config")
    assert sa.speedup_key("iso2d", "ref", "fast") == "iso2d"
    assert sa.speedup_key("iso2d", "refL20", "fast300L20") == "iso2d:fast300L20"
    assert sa.speedup_key("iso2d", "fast300L20", "fast300kn05L20") == "iso2d:fast300kn05L20/fast300L20"

    def one(ref_cpu, fast_cpu):
        return dict(seed=1, date="2026-12-18 06:46 UTC", ratio_cpu=ref_cpu / fast_cpu, ratio_wall=1.0,
                    load_average=1.0, runs=dict(ref=dict(cpu_s=ref_cpu), fast=dict(cpu_s=fast_cpu)))
    path = tmp_path / "speedup.json"
    path.write_text(json.dumps({"iso2d:fast300L20": one(1400.0, 100.0),
                                "iso2d:fast300kn05L20/fast300L20": one(100.0, 125.0)}))
    monkeypatch.setattr(cfg, "SPEEDUP", str(path))
    text = " ".join(rep._one_run_chained("iso2d", "fast300kn05L20", "refL20"))
    assert "**1.25x** fast300L20's CPU time" in text and "(14.0x" in text and "**11.2x**" in text
    assert rep._one_run("iso2d", "iso2d:fast300kn05L20", "refL20", "fast300kn05L20", "") == []
    assert rep._one_run_chained("iso2d", "fast300L20", "refL20") == []     # nothing measured against it
