"""The reproduction campaign's tooling (studies/reproduction.py, docs/reproduction.md): the stored RGG
records are made again bit for bit by the same code, and the report's generated blocks are what the stored
records give."""

import os
import subprocess
import sys

import pytest

from conftest import REPO

PY = "/usr/bin/python3"
ENV = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
sys.path.insert(0, os.path.join(REPO, "studies"))

import reproduction  # noqa: E402
import reproduction_figures as rfig  # noqa: E402
import reproduction_fits as rfits  # noqa: E402
import reproduction_records as rrec  # noqa: E402
import reproduction_systems as rsys  # noqa: E402


def test_first_graphs_made_again_equal_the_stored_records(tmp_path):
    """Five graphs of the stored L = 20 ensemble (its seeds and settings) made again: the same r_span rows;
    one row changed in a copy of the stored file: found, with its state and axis."""
    out = tmp_path / "L20"
    cpu, rc = reproduction._granperc(reproduction.rgg_args(20, 5, True, str(out), jobs=1))
    assert rc == 0
    stored = os.path.join(reproduction.rgg_dir(20), "rspan.csv")
    new = str(out / "rspan.csv")
    assert len(reproduction.read_rspan(new)) == 10  # 5 graphs x 2 axes
    assert reproduction.compare_rspan(new, stored) == []
    lines = open(stored).read().splitlines(True)
    head, first = lines[0], lines[1].split(",")
    first[2] = repr(float(first[2]) + 1e-12)
    tampered = tmp_path / "stored.csv"
    tampered.write_text(head + ",".join(first) + "".join(lines[2:]))
    bad = reproduction.compare_rspan(new, str(tampered))
    assert len(bad) == 1 and first[0] in bad[0] and f"axis {first[1]}" in bad[0], bad


def test_report_blocks_follow_the_records(tmp_path):
    """The generated blocks of a copy of docs/reproduction.md, emptied, are filled in again from the stored
    records to exactly the committed text; a changed number in a block is reported by --check."""
    doc = tmp_path / "reproduction.md"
    text = open(reproduction.DOC).read()
    emptied = text
    for name in reproduction.BLOCKS:
        b, e = reproduction._marks(name)
        emptied = emptied[:emptied.index(b)] + b + "\n" + emptied[emptied.index(e):]
    doc.write_text(emptied)
    fss_before = open(os.path.join(reproduction.RGG, "fss.json")).read()
    assert set(reproduction.report(check=True, doc=str(doc))) == set(reproduction.BLOCKS)
    assert doc.read_text() == emptied  # --check writes nothing
    reproduction.report(doc=str(doc))
    assert doc.read_text() == text
    assert open(os.path.join(reproduction.RGG, "fss.json")).read() == fss_before
    k = text.index("| 80 | 10^4 |")
    doc.write_text(text[:k] + text[k:].replace("0.6606", "0.6607", 1))
    assert reproduction.report(check=True, doc=str(doc)) == ["part1-records"]


def test_fss_json_is_compared_within_the_cpu_tolerance():
    """fss.json's fits equal a recomputation on another CPU to FSS_TOL, not bit for bit: a number moved by
    a tenth of the tolerance is the same fit, one moved by ten times it, a changed key, a NaN for a number
    or a string for a number is not."""
    import json
    import reproduction_rgg as rr
    text = open(os.path.join(reproduction.RGG, "fss.json")).read()
    assert rr.same_fits(text, text)
    d = json.loads(text)
    om = d["correction_free"]["omega"]

    def moved(by):
        e = json.loads(text)
        e["correction_free"]["omega"] = om + by * max(1.0, abs(om))
        return json.dumps(e)
    assert rr.same_fits(text, moved(0.1 * rr.FSS_TOL))
    assert not rr.same_fits(text, moved(10 * rr.FSS_TOL))
    e = json.loads(text)
    e["correction_free"]["omega_"] = e["correction_free"].pop("omega")
    assert not rr.same_fits(text, json.dumps(e))
    for bad in (float("nan"), "1.97"):
        e = json.loads(text)
        e["correction_free"]["omega"] = bad
        assert not rr.same_fits(text, json.dumps(e))
    assert not rr.same_fits(text, text[:-5])


@pytest.mark.slow
def test_make_reproduce_quick():
    """`make reproduce-quick` in this checkout (on CI: a fresh clone): every stored size's first graphs made
    again equal the records, and the report's blocks regenerate byte for byte (exit 0, PASSED)."""
    p = subprocess.run(["make", "reproduce-quick"], cwd=REPO, env=ENV, capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "quick: PASSED" in p.stdout
    for L in reproduction.RGG_SIZES:
        assert f"quick: L = {L}:" in p.stdout
    for L in reproduction.QUICK_S_FINE:
        assert f"quick: S(r) at L = {L}, r step" in p.stdout
    assert "DIFFER" not in p.stdout


@pytest.mark.slow   # make reproduce-quick runs the same comparison on the stored records
def test_quick_remakes_the_fine_s_subset_byte_for_byte(tmp_path, monkeypatch, capsys):
    """The fine-grid S(r) subset (real granperc rgg): ``run --parts 1s`` stores the first graphs apart, quick makes
    them again and passes; a changed stored curve, or a stored r_span row that differs, fails it."""
    monkeypatch.setattr(reproduction, "RGG", str(tmp_path))
    monkeypatch.setattr(reproduction, "QUICK_DIR", str(tmp_path / "quick"))
    monkeypatch.setattr(reproduction, "RGG_S_SIZES", {})
    monkeypatch.setattr(reproduction, "RGG_S_FINE", {10: (4, 0.5)})
    monkeypatch.setattr(reproduction, "QUICK_S_FINE", {10: 2})
    monkeypatch.setattr(reproduction, "rgg_s_dir", lambda L, root=None: str(tmp_path / "S" / f"L{L:g}"))
    monkeypatch.setattr(reproduction, "rgg_dir", lambda L, root=None: str(tmp_path / "S" / f"L{L:g}-fine"))
    reproduction.run_rgg_s()
    ref = tmp_path / "S" / "L10-fine-first2"
    assert (ref / "curves.csv").is_file() and reproduction.s_done(str(ref), 0.5, reproduction.RGG_S_FINE_STEP) == 2
    assert reproduction.quick_s_fine(10, 2)
    assert "curves.csv byte-identical" in capsys.readouterr().out
    curves = (ref / "curves.csv").read_text().splitlines()
    (ref / "curves.csv").write_text("\n".join(curves[:-1] + [curves[-1].replace(",", ",1", 1)]) + "\n")
    assert not reproduction.quick_s_fine(10, 2)
    assert "DIFFERS" in capsys.readouterr().out


def _light_pointforce(monkeypatch, dem):
    """pointforce2d at the scene's KE/grain < 1e-6 (3 CPU-s a bed, not 15 at the records' 1e-12): the tests of
    the campaign's mechanics need states, not a static bed."""
    monkeypatch.setitem(dem.SYSTEMS, "pointforce2d", dict(dem.SYSTEMS["pointforce2d"], params=dict(keStop=1e-6)))


@pytest.fixture(scope="module")
def pointforce_campaign(tmp_path_factory):
    """One part 4 campaign of two light pointforce2d beds (2 workers), shared by the part 4 tests: its cache and
    results directories. A test that changes them works on a copy (``_copy_of``)."""
    import reproduction_dem as p4
    root = tmp_path_factory.mktemp("pointforce")
    with pytest.MonkeyPatch.context() as mp:
        _light_pointforce(mp, p4)
        out = p4.run("pointforce2d", workers=2, count=2, cache=str(root / "c1"), results=str(root / "r1"))
    return str(root / "c1"), str(root / "r1"), out


def _copy_of(src, dst):
    import shutil
    shutil.copytree(src, dst)
    return str(dst)


@pytest.mark.yade
def test_part4_records_of_a_small_campaign(pointforce_campaign, tmp_path, monkeypatch):
    """Part 4 on two configurations of pointforce2d (YADE, a campaign on 2 workers): the records hold one row
    per state; each stored Fbar_n(r) equals the cluster curve computed here from the state itself (every
    contact a seed, Delta F_n weighting), r* is the argmax of their mean, and the stored records are made
    again bit for bit by a second campaign; one changed digit in a copy is found with its seed."""
    import numpy as np
    import reproduction_dem as p4
    from granperc.analysis.clusters import SeededClusters
    from granperc.analysis.graph import TripletGraph
    from granperc.state import load_state

    _light_pointforce(monkeypatch, p4)
    c1, r1, out = pointforce_campaign
    rec = p4.load("pointforce2d", r1)
    assert len(rec["configs"]) == 2 and rec["fbar"].shape == (2, 101)
    for row, fb in zip(rec["configs"], rec["fbar"]):
        st = load_state(os.path.join(c1, "pointforce2d", row["state"]))
        c = SeededClusters(r=rec["r"], seed_fraction="all", spanning_sample="all", n_jobs=1).compute(
            TripletGraph(weight="dfn").compute(st))
        np.testing.assert_allclose(fb, np.asarray(c.Fbar), rtol=1e-5)
    s = rfits.summarize("pointforce2d", rec, n_boot=200)
    mean = rec["fbar"].mean(axis=0)
    assert mean[np.isclose(rec["r"], s["r_peak"])][0] == pytest.approx(mean.max())
    assert s["r_peak_ci"][0] <= s["r_peak"] <= s["r_peak_ci"][1]
    assert rec["pcl"].shape == (2, 36) and np.allclose(rec["pcl"].sum(axis=1), 1.0, atol=1e-4)
    again = p4.run("pointforce2d", workers=2, count=2, cache=str(tmp_path / "c2"), results=str(tmp_path / "r2"))
    assert rrec.compare_records(again, out) == []
    # the same campaign again: nothing to run, and its records are current (not made again)
    meta = open(os.path.join(out, "run.json")).read()
    assert p4.records_current("pointforce2d", os.path.join(c1, "pointforce2d"), out)
    p4.run("pointforce2d", workers=2, count=2, cache=c1, results=r1)
    assert open(os.path.join(out, "run.json")).read() == meta
    p4.RECORDS_VERSION += 1   # records of another version of records() are not current
    try:
        assert not p4.records_current("pointforce2d", os.path.join(c1, "pointforce2d"), out)
    finally:
        p4.RECORDS_VERSION -= 1
    out = _copy_of(out, tmp_path / "tampered")   # the shared records stay as made
    text = open(os.path.join(out, "fbar.csv")).read().splitlines(True)
    cells = text[1].split(",")
    cells[40] = repr(float(cells[40]) + 1e-3)
    text[1] = ",".join(cells)
    open(os.path.join(out, "fbar.csv"), "w").write("".join(text))
    bad = rrec.compare_records(again, out)
    assert len(bad) == 1 and "fbar.csv" in bad[0] and f"seed {rec['configs'][0]['seed']}" in bad[0], bad


@pytest.mark.yade
def test_part4_pcl_window_lets_kept_records_merge_while_r_star_stays_inside(pointforce_campaign, tmp_path,
                                                                          monkeypatch):
    """P_cl(theta, r) is stored at each r of peak_window about r* (the first pass's whole-grid P_cl, equal to a
    search at that r alone). A fresh checkout's kept seeds (their campaign gone) merge with a new seed when r*
    moves inside their window, their rows trimmed to the new window; a kept file from before the window (one
    r only) reads as that r; when r* leaves the kept window the records refuse to merge."""
    import csv
    import shutil
    import numpy as np
    import reproduction_dem as p4
    import granperc.stats.fss as fss
    from granperc.analysis.clusters import SeededClusters
    from granperc.analysis.graph import TripletGraph
    from granperc.state import load_state

    _light_pointforce(monkeypatch, p4)
    c1, r1, out1 = pointforce_campaign
    cache = _copy_of(c1, tmp_path / "c")
    results = _copy_of(r1, tmp_path / "r")
    out = os.path.join(results, os.path.relpath(out1, r1))
    rec = p4.load("pointforce2d", results)
    r0 = rec["pcl_r"]
    assert r0 == pytest.approx(rec["meta"]["r_star_records"], abs=1e-9)
    rows = list(csv.DictReader(open(os.path.join(out, "pcl.csv"))))
    want = [f"{x:.2f}" for x in rrec.peak_window(rec["r"], r0)]
    assert len(want) == 11 and [row["r"] for row in rows] == want * 2
    st = load_state(os.path.join(cache, "pointforce2d", rec["configs"][0]["state"]))
    g = TripletGraph(weight="dfn").compute(st)
    theta = [c for c in rows[0] if c not in ("state", "job", "r")]
    for k in (0, 5, 10):   # a search at that r alone gives the stored row (6 digits)
        one = SeededClusters(r=[float(want[k])], seed_fraction="all", spanning_sample="all", weight="dfn",
                             n_jobs=1).compute(g).P_cl[0]
        assert [float(rows[k][c]) for c in theta] == [float(rrec._g(v)) for v in one]
    assert np.array_equal(rec["pcl"][0], [float(rows[5][c]) for c in theta])   # load: the rows at r*

    # a file from before the window (the rows at r* alone) reads as that r
    with open(os.path.join(out, "pcl.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(row for row in rows if row["r"] == f"{r0:.2f}")
    assert rrec.kept_window(rrec.carried("pointforce2d", str(tmp_path / "none"), out)) == {f"{r0:.2f}"}
    with open(os.path.join(out, "pcl.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)

    # fresh checkout, one more seed, r* (forced) 0.03 higher: seeds 1 and 2 kept, not run again
    real = fss.peak_linearity
    r1 = round(r0 + 0.03, 2)
    monkeypatch.setattr(fss, "peak_linearity", lambda *a, **k: dict(real(*a, **k), r_peak=r1))
    shutil.rmtree(cache)
    p4.run("pointforce2d", workers=2, count=3, cache=cache, results=results)
    assert [j["params"]["seed"] for j in p4._jobs(os.path.join(cache, "pointforce2d")).values()] == ["3"]
    rows1 = list(csv.DictReader(open(os.path.join(out, "pcl.csv"))))
    win1 = [f"{x:.2f}" for x in rrec.peak_window(rec["r"], r1)]
    kept = [x for x in want if x in win1]
    assert [row["r"] for row in rows1] == kept * 2 + win1 and len(kept) == 8
    assert rows1[:len(kept)] == [row for row in rows[:11] if row["r"] in win1]
    rec1 = p4.load("pointforce2d", results)
    assert rec1["pcl_r"] == r1 and rec1["pcl"].shape == (3, 36) and len(rec1["configs"]) == 3

    # r* outside the kept seeds' common window: records() refuses to merge (RStarMoved, on which run() makes
    # every seed again: test_kept_seeds_are_made_again_only_when_r_star_moves), and leaves the records as they are
    r2 = round(r0 + 0.09, 2)
    monkeypatch.setattr(fss, "peak_linearity", lambda *a, **k: dict(real(*a, **k), r_peak=r2))
    text = {f: open(os.path.join(out, f)).read() for f in os.listdir(out)}
    with pytest.raises(rrec.RStarMoved, match=f"{r0 - 0.02:.2f}, .*{r0 + 0.05:.2f} only"):
        rrec.records("pointforce2d", os.path.join(cache, "pointforce2d"), out)
    assert {f: open(os.path.join(out, f)).read() for f in os.listdir(out)} == text


def test_kept_window_is_the_r_every_kept_state_has():
    """kept_window: the r at which every kept state has rows in each window file (pcl.csv, profiles.csv)."""
    import numpy as np
    def rows(job, rs):
        return [dict(job=job, r=r) for r in rs]
    car = dict(jobs={"a", "b"}, files={"pcl.csv": (["state", "job", "r"], rows("a", ["0.50", "0.51", "0.52"])
                                                    + rows("b", ["0.51", "0.52", "0.53"])),
                                        "configs.csv": (["job"], [dict(job="a"), dict(job="b")])})
    assert rrec.kept_window(car) == {"0.51", "0.52"}
    car["files"]["profiles.csv"] = (["state", "job", "r"], rows("a", ["0.52"]) * 3 + rows("b", ["0.52", "0.51"]))
    assert rrec.kept_window(car) == {"0.52"}
    car["files"]["profiles.csv"] = (["state", "job", "r"], rows("a", ["0.52"]))   # b has no profile rows
    assert rrec.kept_window(car) == set()
    assert rrec.kept_window(dict(jobs={"a"}, files={"configs.csv": (["job"], [])})) is None
    # the stored silo2d records (profiles.csv and pcl.csv; a profiles.csv from before the window has no r column
    # and reads as at the records' r*): every seed is kept, with rows at r*, the columns of today's records
    out = os.path.join(rsys.RESULTS_OF[4], "silo2d")
    car = rrec.carried("silo2d", os.path.join(REPO, "no-campaign"), out)
    r_star = f"{car['meta']['r_star_records']:.2f}"
    assert r_star in rrec.kept_window(car) and len(car["seeds"]) >= 30
    assert car["files"]["profiles.csv"][0] == ["state", "job", "r", "z", "theta", "sigma_yz", "counts", "n_wall"]
    assert car["files"]["pcl.csv"][0][:3] == ["state", "job", "r"]
    rec = rrec.load("silo2d")
    assert rec["profiles"] and all(row.get("r", r_star) == r_star for row in rec["profiles"])
    assert len(rec["pcl"]) == len(rec["configs"]) == len(car["seeds"])
    assert rrec.peak_window(np.round(np.arange(0, 1.0001, 0.01), 2), 0.98) == [0.93, 0.94, 0.95, 0.96, 0.97,
                                                                              0.98, 0.99, 1.0]


def _synthetic_part2(root, L, n, rng, r_c=0.62, a=0.4, inv_nu=0.75, name=None, jammed=()):
    """Records of one part 2 size (or of system ``name``) written as reproduction_dem writes them, with
    r_span ~ normal(r_c + a L^(-1/nu), 0.3 L^(-1/nu)), area fraction 0.83 - 0.3/L (+ noise), Fbar_n peaked
    at 0.55 and S at 0.6; the configurations ``jammed`` (indices) with p_contact 0.2, the others 0.98."""
    import csv
    import numpy as np
    d = os.path.join(root, name or f"iso2d-L{L}")
    os.makedirs(d)
    r = np.round(np.arange(0, 1.0001, 0.01), 2)
    w = L ** -inv_nu
    rs = rng.normal(r_c + a * w, 0.3 * w, n)
    cols = [f"{x:.2f}" for x in r]
    with open(os.path.join(d, "configs.csv"), "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(["state", "job", "seed", "grains", "contacts", "r_span", "phi", "Z", "F_span", "p_contact", "note"])
        for i in range(n):
            wr.writerow([f"s{i}.npz", f"j{i}", i + 1, L * L, 2 * L * L, rs[i], 0.83 - 0.3 / L + 1e-4 * rng.normal(),
                         3.2 - 1.0 / L, 1.2 + 0.01 * i, 0.2 if i in jammed else 0.98, ""])
    for curve, peak in (("fbar", 0.55), ("s_num", 0.6), ("s_den", None), ("rg", 0.6), ("n", 0.6), ("r_m", None)):
        grid = cols if curve != "r_m" else [f"{x:.2f}" for x in np.round(np.linspace(0, 3, 61), 10)]
        with open(os.path.join(d, f"{curve}.csv"), "w", newline="") as f:
            wr = csv.writer(f)
            wr.writerow(["state", "job"] + grid)
            for i in range(n):
                v = np.ones(len(grid)) if peak is None else 1 + np.exp(-(r - peak) ** 2 / 0.002) * L ** 0.5
                wr.writerow([f"s{i}.npz", f"j{i}"] + list(v))
    import json
    import reproduction_dem as dem
    with open(os.path.join(d, "run.json"), "w") as f:
        json.dump({"scene": name or f"iso2d-L{L}", "cpu_h": 0.5, "protocol": dem.params_of(name or f"iso2d-L{L}")}, f)


def test_part2_summaries_and_fss_from_records(tmp_path):
    """Part 2's numbers from records with known answers: per size the peaks of Fbar_n and S, F_c (the median
    of the largest spanning cut); over four sizes the FSS recovers r_c and 1/nu within its intervals and the
    a + b/L extrapolation of the area fraction gives 0.83."""
    import numpy as np
    import reproduction_dem as dem
    rng = np.random.default_rng(5)
    for L in (10, 20, 30, 40):
        _synthetic_part2(str(tmp_path), L, 400, rng)
    summaries, recs, fss = rfits.compute_part2(root=str(tmp_path), n_boot=200)
    assert list(summaries) == ["iso2d-L10", "iso2d-L20", "iso2d-L30", "iso2d-L40"]
    s = summaries["iso2d-L20"]
    assert s["r_peak"] == pytest.approx(0.55) and s["r_S_peak"] == pytest.approx(0.60)
    assert s["F_c"] == pytest.approx(np.median(1.2 + 0.01 * np.arange(400)))
    assert s["n_configs"] == 400 and s["Delta"] == pytest.approx(0.3 * 20 ** -0.75, rel=0.15)
    assert fss["r_c_ci"][0] < 0.62 < fss["r_c_ci"][1] and abs(fss["r_c"] - 0.62) < 0.01
    assert fss["nu_ci"][0] < 1 / 0.75 < fss["nu_ci"][1]
    assert fss["phi_inf"] == pytest.approx(0.83, abs=2e-4)
    assert fss["Z_inf"] == pytest.approx(3.2) and fss["Z_b"] == pytest.approx(-1.0)
    block = "\n".join(reproduction.block_part2((summaries, recs, fss)))
    assert f"r_c = {fss['r_c']:.4f}" in block and "| 20 | 400 (52) |" in block
    # the peaks against r_c (Fbar_n at 0.55, S at 0.6) and the slope a of r_c_eff = r_c + a L^(-1/nu)
    for name, L in (("iso2d-L10", 10), ("iso2d-L40", 40)):
        assert fss["r_c"] + fss["a"] * L ** (-1 / fss["nu"]) == pytest.approx(0.62 + 0.4 * L ** -0.75, abs=0.003)
    assert f"L = 20: r* - r_c = {0.55 - fss['r_c']:+.3f}, S peak - r_c = {0.60 - fss['r_c']:+.3f}" in block
    paths = rfig.figures_part2(summaries, recs, fss, outdir=str(tmp_path / "fig"))
    assert [os.path.basename(p) for p in paths] == ["reproduction_part2_curves.png", "reproduction_part2_fss.png"]
    assert "figures/reproduction_part2_fss.png" in block


def test_paper_table_is_the_paper_row_with_seeds(tmp_path):
    """paper-table: N rows, each the paper row of scenarios/SCENE.table with its own seed and no outdir."""
    import reproduction_dem as dem
    from granperc.campaign.table import read_table
    out = dem.paper_table("iso2d", 4, str(tmp_path / "t.table"))
    paper = read_table(os.path.join(REPO, "scenarios", "iso2d.table"))[0].params
    rows = read_table(out)
    assert [r.params["seed"] for r in rows] == ["1", "2", "3", "4"]
    for r in rows:
        assert "outdir" not in r.params
        assert {k: v for k, v in r.params.items() if k != "seed"} == {k: v for k, v in paper.items()
                                                                      if k not in ("seed", "outdir")}


def test_every_part_s_systems_are_accepted_by_the_command_line(capsys, tmp_path):
    """reproduction_dem.py refuses an unknown system naming those of every part (2, 3 and 4), and each part's
    names resolve to a protocol whose table is written."""
    import reproduction_dem as dem
    with pytest.raises(SystemExit) as e:
        dem.main(["run", "--systems", "iso2d-L20x"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "part 2: iso2d-L10" in err and "part 3: sigma0.8" in err and "part 4: uniaxial2d" in err
    for name in ("iso2d-L20", "mu0.1", "silo2d"):
        assert dem.spec_of(name)["part"] in (2, 3, 4)
        assert dem.table(name, 1, cache=str(tmp_path)).endswith(f"{name}.table")


def _validation_record(point, seed, phi, n_r=101):
    """A speed-accuracy record of iso2d ``point`` (what speed_accuracy_report.blocks_of reads)."""
    return dict(scene="iso2d", point=point, job_point=point, seed=seed, sample=0, status="ok", phi=phi, z=3.1,
                wall_stress=2.45, p_contact=1.0, r_span=0.62, percolates="1" * 62 + "0" * (n_r - 62),
                S_num=[2.0] * n_r, S_den=[1.0] * n_r, Fbar=[1.0] * n_r, cpu_s=60.0, steps=1, time=1.0,
                n_grains=927, ke_rattler_fraction=0.1)


def test_l30_validation_decides_part2_s_sizes():
    """Part 2 step 1: L = 30 and 40 join part 2 only once the table row's 10 seeds and the reference's 6 are
    there and no metric differs beyond the seed-to-seed scatter; a shifted area fraction is found and named."""
    import numpy as np
    import speed_accuracy_report as sar
    v = reproduction.VALIDATION
    same = [_validation_record(v["point"], s, 0.80) for s in range(1, 11)] + \
           [_validation_record("refL30", s, 0.80) for s in range(1, 7)]
    ok = sar.validation(same, v["scene"], v["point"], v["n_min"], v["n_ref_min"])
    assert ok["passed"] and ok["n"] == 10 and ok["n_ref"] == 6 and abs(ok["err"]["phi"]["err"]) < 1e-12
    assert reproduction.part2_sizes({30: ok}) == (10, 20, 30, 40)
    assert "**passed**" in reproduction.validation_sentence(ok)

    short = sar.validation(same[:-1], v["scene"], v["point"], v["n_min"], v["n_ref_min"])
    assert not short["complete"] and not short["passed"] and short["n_ref"] == 5
    assert reproduction.part2_sizes({30: short}) == (10, 20)
    assert "5 of 6 seeds" in reproduction.validation_sentence(short)

    rng = np.random.default_rng(3)
    shifted = [_validation_record(v["point"], s, 0.85 + 0.002 * rng.normal()) for s in range(1, 11)] + \
              [_validation_record("refL30", s, 0.80 + 0.002 * rng.normal()) for s in range(1, 7)]
    bad = sar.validation(shifted, v["scene"], v["point"], v["n_min"], v["n_ref_min"])
    assert bad["complete"] and not bad["passed"] and bad["flagged"] == ["area fraction"]
    assert bad["err"]["phi"]["err"] == pytest.approx(0.05, abs=0.004)
    assert reproduction.part2_sizes({30: bad}) == ()
    assert "**failed**" in reproduction.validation_sentence(bad)


def _checks_l50(n50=10, n_ref50=6, phi50=0.80, l30=True):
    """{L: validation dict} of part 2's validations from fabricated records: L = 30 passed (``l30``) or one
    reference seed short; L = 50 with ``n50`` / ``n_ref50`` seeds, its row's area fraction ``phi50`` (the
    reference's 0.80; both with a little scatter)."""
    import numpy as np
    import speed_accuracy_report as sar
    rng = np.random.default_rng(7)
    recs = [_validation_record("fast300kn05L30", s, 0.80) for s in range(1, 11)] + \
           [_validation_record("refL30", s, 0.80) for s in range(1, 7 if l30 else 6)]
    recs += [_validation_record("fast300kn05L50", s, phi50 + 0.002 * rng.normal()) for s in range(1, n50 + 1)] + \
            [_validation_record("refL50", s, 0.80 + 0.002 * rng.normal()) for s in range(1, n_ref50 + 1)]
    return {L: sar.validation(recs, spec["check"]["scene"], spec["check"]["point"], spec["check"]["n_min"],
                              spec["check"]["n_ref_min"]) for L, spec in reproduction.VALIDATIONS.items()}


def test_l50_validation_adds_l50_to_part2_only_once_it_passed():
    """Part 2 step 1b: L = 50 joins part 2 only once the table row's 10 seeds at L = 50 and refL50's 6 are there
    within the scatter, after step 1 passed; not run, short, failed (L = 10-40 kept), or with step 1 not passed,
    it does not, and part 2's table lists L = 50 without records only once it may run."""
    v = reproduction.VALIDATION_L50
    assert (v["point"], v["n_min"], v["n_ref_min"]) == ("fast300kn05L50", 10, 6)
    ok = _checks_l50()
    assert ok[50]["passed"] and ok[50]["ref"] == "refL50" and (ok[50]["n"], ok[50]["n_ref"]) == (10, 6)
    assert reproduction.part2_sizes(ok) == (10, 20, 30, 40, 50)
    assert reproduction.validation_sentence(ok[50]).startswith(
        "Step 1b, the table row at L = 50 (fast300kn05L50, 10 of 10 seeds) against the published protocol "
        "(refL50, 6 of 6 seeds): **passed**")
    assert reproduction.validation_sentence(ok[50]).endswith("part 2 runs L = 10, 20, 30, 40, 50.")
    assert reproduction.validation_sentence(ok[30]).endswith("part 2 runs L = 10, 20, 30, 40.")
    assert reproduction.part2_sizes({30: ok[30]}) == (10, 20, 30, 40)   # one not given has not passed
    none = _checks_l50(0, 0)
    assert reproduction.part2_sizes(none) == (10, 20, 30, 40)
    assert "not run yet" in reproduction.validation_sentence(none[50])
    short = _checks_l50(10, 5)
    assert not short[50]["complete"] and reproduction.part2_sizes(short) == (10, 20, 30, 40)
    assert "in progress; until it passes part 2 runs L = 10, 20, 30, 40." in reproduction.validation_sentence(short[50])
    bad = _checks_l50(phi50=0.85)
    assert bad[50]["complete"] and bad[50]["flagged"] == ["area fraction"]
    assert reproduction.part2_sizes(bad) == (10, 20, 30, 40)
    assert "**failed**" in reproduction.validation_sentence(bad[50]) and \
        "(part 2 keeps L = 10, 20, 30, 40)" in reproduction.validation_sentence(bad[50])
    early = _checks_l50(l30=False)
    assert early[50]["passed"] and not early[30]["passed"] and reproduction.part2_sizes(early) == (10, 20)
    for checks, listed in ((none, False), (short, False), (ok, True)):
        lines = reproduction.block_part2(({}, {}, None), checks)
        assert lines[0].startswith("Step 1, ") and lines[1] == "" and lines[2].startswith("Step 1b, ")
        assert "| 40 | 0 (50) |" + " |" * 10 in lines
        assert ("| 50 | 0 (50) |" + " |" * 10 in lines) == listed


def test_run_orders_part2_step_1b_after_part3_and_gates_l50(monkeypatch):
    """``run``'s default order puts part 2 step 1b (the L = 50 validation, then L = 50) after part 3 (issue 30:
    C after B) and before the 3D size series; it waits for step 1, and runs L = 50 only once it passed."""
    import functools
    calls = []

    def stub(name):
        return lambda *a, **k: calls.append(name) or []
    for fn, name in (("run_rgg", "1"), ("run_part2_validation", "2v"), ("run_part2", "2"), ("run_part3", "3"),
                     ("run_rgg_s", "1s"), ("run_part2_later", "2b")):
        monkeypatch.setattr(reproduction, fn, stub(name))
    monkeypatch.setattr(reproduction, "run_part4_sizes", lambda which="2d", **k: calls.append(
        "4s" if which == "2d" else "4t") or [])
    monkeypatch.setattr(reproduction.reproduction_dem, "run_all", stub("4"))
    monkeypatch.setattr(reproduction, "report", lambda *a, **k: [])
    assert reproduction.main(["run"]) == 0
    assert calls == ["1", "2v", "2", "4", "4s", "3", "2b", "4t", "1s"]
    monkeypatch.undo()

    ran = []
    monkeypatch.setattr(reproduction, "run_part2_validation", lambda L=30: ran.append(("validation", L)))
    monkeypatch.setattr(reproduction, "run_part2", lambda sizes=None, workers=2, **k: ran.append(("part 2", list(sizes))) or [])
    for checks, want in ((_checks_l50(l30=False), []), (_checks_l50(10, 5), [("validation", 50), ("part 2", [])]),
                         (_checks_l50(), [("validation", 50), ("part 2", [50])])):
        monkeypatch.setattr(reproduction, "validations", functools.partial(dict, checks))
        ran.clear()
        assert reproduction.run_part2_later() == [] and ran == want


def test_part3_fss_of_r_c_mu_from_records(tmp_path):
    """Part 3's r_c(mu): the FSS over L = 10, 20, 30 of each friction coefficient (mu = 0.5 from part 2's
    records, the others from part 3's) recovers the r_c each was made with; a missing size leaves its FSS
    out; the table and the r_c-against-Z figure follow."""
    import numpy as np
    import reproduction_dem as dem
    from matplotlib.image import imread
    rng = np.random.default_rng(7)
    p2, p3 = str(tmp_path / "p2"), str(tmp_path / "p3")
    true = {0.1: 0.58, 0.5: 0.62, 1.0: 0.66}
    for mu, rc in true.items():
        for L, name in rsys.MU_FSS[mu].items():
            _synthetic_part2(p2 if mu == 0.5 else p3, L, 300, rng, r_c=rc, name=name)
    fss = rfits.compute_part3_fss(roots={2: p2, 3: p3}, n_boot=200)
    assert list(fss) == [0.1, 0.5, 1.0]
    for mu, rc in true.items():
        v = fss[mu]
        assert v["r_c_ci"][0] < rc < v["r_c_ci"][1] and abs(v["r_c"] - rc) < 0.01, (mu, v["r_c"], v["r_c_ci"])
        assert v["per_L"][20]["r_c_eff"] == pytest.approx(rc + 0.4 * 20 ** -0.75, abs=0.01)
    s3 = rfits.compute(root=p3, systems=dem.PART3_ALL, n_boot=50)
    block = "\n".join(reproduction.block_part3(s3, fss))
    assert "| 0.1 | 300 (90), 300 (30), 300 (30) |" in block and f"{fss[1.0]['r_c']:.3f}" in block
    n_var = len(rsys.PART3)
    assert f"0 of {n_var} variants" not in block and f"2 of {n_var} variants and 4 of 4 FSS sizes" in block
    path = rfig.figure_part3(s3, fss, {}, outdir=str(tmp_path), root=p3)
    w = 20 ** -0.75   # P(r) of r_span ~ normal(r_c + 0.4 w, 0.3 w): 1/2 at the mean, 0.159 one sd above
    for rec, rc in ((dem.load("mu0.1", p3), 0.58), (dem.load("iso2d-L20", p2), 0.62)):
        r = np.array([0.3, rc + 0.4 * w, rc + 0.7 * w, 1.0])
        assert list(rfits.p_of_r(rec["configs"], r)) == pytest.approx([1.0, 0.5, 0.159, 0.0], abs=0.08)
    assert imread(path).shape[0] > 100

    import shutil
    shutil.rmtree(os.path.join(p3, "mu1.0-L30"))
    fss = rfits.compute_part3_fss(roots={2: p2, 3: p3}, n_boot=0)
    assert "r_c" not in fss[1.0] and sorted(fss[1.0]["per_L"]) == [10, 20] and fss[1.0]["sizes"][30] == (0, 30)
    assert "needs all three sizes" in "\n".join(reproduction.block_part3(s3, fss))
    assert rfits.rc_against_z(s3, fss) is None   # one Z for every synthetic ensemble: no slope, no line
    assert "against Z over" not in "\n".join(reproduction.block_part3(s3, fss))


def test_corner_jammed_boxes_are_left_out_and_named(tmp_path):
    """A box state whose walls rest on grains wedged at a corner (p_contact < 0.5) is not a configuration of
    the ensemble: its r_span, packing and curves leave every number, and the report names its seed."""
    import numpy as np
    import reproduction_dem as dem
    _synthetic_part2(str(tmp_path), 20, 40, np.random.default_rng(2), jammed=(3, 17))
    rec = dem.load("iso2d-L20", str(tmp_path))
    assert len(rec["configs"]) == 38 and rec["fbar"].shape[0] == 38 and rec["s_num"].shape[0] == 38
    assert [c["seed"] for c in rec["configs"]].count("4") == 0 and rec["jammed"] == [("4", 0.2), ("18", 0.2)]
    s = rfits.summarize_part2("iso2d-L20", rec, n_boot=20)
    assert s["n_configs"] == 38
    block = "\n".join(reproduction.block_part2(({"iso2d-L20": s}, {"iso2d-L20": rec}, None)))
    assert "| 20 | 38 (52) |" in block and "iso2d-L20: seeds 4 (0.20), 18 (0.20)." in block


def test_gamma_over_nu_from_the_s_ensembles_of_the_same_graphs(tmp_path):
    """Part 1's gamma/nu: S(r) of the sizes whose main records have no cluster curves comes from the smaller
    S ensembles of the same seeds (real granperc rgg runs); the slope of log S_max against log L is the one
    of the stored curves, and an S ensemble whose graphs are not the main records' is found."""
    import numpy as np
    import pandas as pd
    import reproduction_rgg as rr

    def rgg(L, n, out, clusters):
        args = ["rgg", "--size", str(L), "--count", str(n), "--seed", "1000000", "--jobs", "1", "--quiet",
                "-o", str(out)] + ([] if clusters else ["--no-clusters"])
        p = subprocess.run([PY, "-m", "granperc.cli", *args], env=ENV, capture_output=True, text=True)
        assert p.returncode == 0, p.stderr

    rgg(8, 40, tmp_path / "L8", True)
    for L in (12, 16):
        rgg(L, 40, tmp_path / f"L{L}", False)
        rgg(L, 25, tmp_path / "S" / f"L{L}", True)
    g = rr.gamma_fit(str(tmp_path))
    assert g["sizes"] == [8.0, 12.0, 16.0] and g["graphs_S"] == [40, 25, 25]
    assert g["n_rspan_mismatches"] == 0 and g["rspan_rows_checked"] == 2 * 25 * 2   # 2 axes per graph
    smax = [pd.read_csv(tmp_path / d / "curves.csv")["S"].max() for d in ("L8", "S/L12", "S/L16")]
    slope = np.polyfit(np.log([8, 12, 16]), np.log(smax), 1)[0]
    assert g["all"]["S_max"] == pytest.approx(smax) and g["all"]["gamma_over_nu"] == pytest.approx(slope)
    assert g["all"]["gamma_over_nu_ci"][0] < slope < g["all"]["gamma_over_nu_ci"][1]
    r = np.linspace(0, 1, 11)   # the refined peak: exact for a parabola, the grid maximum at the grid's end
    assert rr.parabola_peak(r, 5 - (r - 0.537) ** 2) == pytest.approx(5.0)
    assert rr.parabola_peak(r, r) == 1.0 and g["refined"]["S_max"][0] >= g["all"]["S_max"][0]

    p = tmp_path / "S" / "L16" / "rspan.csv"
    lines = p.read_text().splitlines()
    lines[1] = lines[1].replace(lines[1].split(",")[2], "0.123456", 1)
    p.write_text("\n".join(lines) + "\n")
    assert rr.gamma_fit(str(tmp_path))["n_rspan_mismatches"] == 1

    # a fine-grid S ensemble (S/L<L>-fine) is preferred to the size's other S records, on its own grid
    out = tmp_path / "S" / "L16-fine"
    p = subprocess.run([PY, "-m", "granperc.cli", "rgg", "--size", "16", "--count", "10", "--seed", "1000000",
                        "--r-step", "0.0025", "--quiet", "-o", str(out)], env=ENV, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    g = rr.gamma_fit(str(tmp_path))
    cv = pd.read_csv(out / "curves.csv")
    assert g["graphs_S"] == [40, 25, 10] and g["r_steps"] == [0.01, 0.01, 0.0025] and len(cv) == 401
    assert g["all"]["S_max"][-1] == cv["S"].max() and g["S_max_se"][-1] == cv["S_se"][cv["S"].idxmax()]


def test_exponent_verdicts_on_known_widths():
    """Part 1's exponents: the width fits recover nu of exact widths Delta = c L^(-1/nu) (1 + d L^(-3/2)), and
    the verdict excludes a candidate exactly when the corrected fits' intervals leave it out."""
    import numpy as np
    import reproduction_rgg as rr
    L = np.array([20.0, 40, 80, 160, 320, 640, 1280])

    def verdict(nu, rel_se):
        D = 0.5 * L ** (-1 / nu) * (1 + 0.8 * L ** -1.5)
        rng = np.random.default_rng(3)
        t = dict(L=list(L), Delta=list(D * (1 + rel_se * rng.normal(size=L.size))), Delta_se=list(rel_se * D))
        return rr.exponents({"fits": {"all": {"table": t}}}, None)["nu"]

    true = verdict(4 / 3, 0.005)
    held = [f for f in true["fits"] if f["correction"] == "omega = 3/2"][0]
    assert held["value"] == pytest.approx(4 / 3, abs=0.03) and held["ci"][0] < 4 / 3 < held["ci"][1]
    assert not true["verdict"]["4/3"]["excluded"]
    assert [x["sizes"] for x in true["local"]][-1] == [640.0, 1280.0]
    other = verdict(1.5, 0.002)
    assert other["verdict"]["4/3"]["excluded"] and other["verdict"]["4/3"]["excluded_by"] >= 3


def test_s_ensembles_run_once_and_record_their_cost(tmp_path, monkeypatch, capsys):
    """run --parts 1s: each S(r) ensemble short of its target is run with the cluster curves (real granperc
    rgg), its CPU goes into cost.json; a second run finds it stored and runs nothing."""
    import json
    monkeypatch.setattr(reproduction, "RGG", str(tmp_path))
    monkeypatch.setattr(reproduction, "RGG_S_SIZES", {10: (6, 0.5)})
    monkeypatch.setattr(reproduction, "RGG_S_FINE", {10: (3, 0.5)})
    monkeypatch.setattr(reproduction, "rgg_s_dir", lambda L: str(tmp_path / "S" / f"L{L:g}"))
    reproduction.run_rgg_s()
    run = json.loads((tmp_path / "S" / "L10" / "run.json").read_text())
    assert run["n_states"] == 6 and run["clusters"] and run["seed"] == reproduction.RGG_SEED and run["seed_fraction"] == 0.5
    fine = json.loads((tmp_path / "S" / "L10-fine" / "run.json").read_text())
    assert fine["n_states"] == 3 and fine["r_step"] == reproduction.RGG_S_FINE_STEP
    cost = json.loads((tmp_path / "cost.json").read_text())
    assert sorted(cost) == ["S10", "S10-fine"] and cost["S10"]["graphs"] == 6 and cost["S10"]["cpu_h"] > 0
    capsys.readouterr()
    reproduction.run_rgg_s()
    assert "6 graphs stored (target 6)" in capsys.readouterr().out
    assert json.loads((tmp_path / "cost.json").read_text()) == cost



def test_status_block_says_what_ran_and_when(monkeypatch):
    """The status block: one row per RGG size, S ensemble, the validation and every DEM system, with done
    against the target, the seeds that failed and the CPU-hours left to run (a system's own measured cost per
    configuration, else part 2's at its L, else the plan's, times the k_n variants' step factor); a system's
    run period from its ledger's first start and last end."""
    import reproduction_dem as dem_mod
    meta = {"iso2d-L20": dict(jobs_started="2026-12-18 00:10", jobs_ended="2026-12-18 00:51", failed_seeds=["3", "9"],
                              n_jobs_done=17, cpu_h=0.42)}
    monkeypatch.setattr(dem_mod, "load_meta", lambda name, root=None, **kw: meta.get(name, {}))
    # records moved aside: counted as spent, nothing left to run for them
    old = dict(n_jobs_done=65, cpu_h=1.83, jobs_started="2026-12-18 00:03", jobs_ended="2026-12-18 02:06")
    monkeypatch.setattr(dem_mod, "superseded", lambda: [(2, "iso2d-L20", "iso2d-L20-438dcd13", old,
                                                         {"kn": 40080.0, "gammaN": 48.10099500010368})])
    pt = reproduction.VALIDATION["point"]
    v = dict(point=pt, ref="refL30", n=10, n_ref=3, complete=False, passed=False, flagged=[])
    dem = {"part2": ({"iso2d-L20": dict(n_configs=17, cpu_h=0.42)}, {}, None), "part3": {}, "part4": {},
           "validations": {30: v}, "validation_cost": {30: (13, 1.25, {pt: 250.0})},
           "validation_earlier": {"fast300L30": ("the first row", 10, 0.70)}}
    import reproduction_chains
    monkeypatch.setattr(reproduction_chains, "load", lambda name, root=None: None)   # no part 6 records
    lines = reproduction.block_status({}, dem)
    n_rows = (len(reproduction.RGG_SIZES) + len(reproduction.RGG_S_SIZES) + len(reproduction.RGG_S_FINE) + 1 + 1 + len(reproduction_dem_all())
              + len(reproduction_chains.SYSTEMS) + 1 + 1)
    assert len(lines) == 2 + n_rows
    per20 = 0.42 * 3600 / 17   # CPU-s per configuration measured at L = 20
    assert (f"| 2 | iso2d-L20 | 17 (52); failed: seeds 3, 9 | 0.42 | {(52 - 17) * per20 / 3600:.2f} | "
            "2026-12-18 00:10 - 00:51 |") in lines
    # 3 reference seeds to go at the sweep's estimate of 48 CPU-minutes each
    assert "| 10 / 3 (10 / 6) | 1.25 | 2.40 | running |" in "\n".join(lines)
    assert f"| 3 | mu1.0-L30 | 0 (30) | 0.00 | {30 * rsys.PLAN_CPU_S[30] / 3600:.2f} |  |" in lines
    assert f"| 3 | kn3 | 0 (100) | 0.00 | {100 * per20 * 3 ** 0.5 / 3600:.2f} |  |" in lines
    assert "| 4 | silo2d | 0 (30) | 0.00 |  |  |" in lines
    assert (f"| 6 | iso2d-L30, force chains (its first 20 seeds made again) | 0 (20) | 0.00 | "
            f"{20 * rsys.PLAN_CPU_S[30] / 3600:.2f} |  |") in lines
    assert ("| 2 | iso2d-L20, superseded (kn = 40080, gammaN = 48.101; superseded/iso2d-L20-438dcd13) | "
            "65 (replaced) | 1.83 |  | 2026-12-18 00:03 - 02:06 |") in lines
    # step 1's points before the row changed: spent, nothing left
    assert "| 2, step 1 | the first row (fast300L30) | 10 (done) | 0.70 |  | speed-accuracy records |" in lines
    assert lines[-1].startswith(f"| all | | | {1.67 + 1.83 + 0.70:.2f} | ")
    p5 = reproduction.block_part5({}, {}, {}, {30: (0, 0.0, {})}, {"fast300L30": ("the first row", 10, 0.70)})
    # the superseded records' CPU and the earlier rows' in part 5's total
    assert "| 2 | records of an earlier protocol (superseded, replaced) | 65 | 1.83 |" in p5
    assert "| 2, step 1 | table rows checked before the switch (fast300L30) | 10 | 0.70 |" in p5
    p1 = float(p5[2].split("|")[-2])
    assert next(x for x in p5 if x.startswith("| all")) == f"| all | | | {p1 + 1.83 + 0.70:.2f} |"
    assert reproduction._ran(dict(jobs_started="2026-12-17 20:52", jobs_ended="2026-12-17 22:31")) == \
        "2026-12-17 20:52 - 22:31"
    assert reproduction._ran(dict(jobs_started="2026-12-17 20:52", jobs_ended="2026-12-18 01:05")) == \
        "2026-12-17 20:52 - 2026-12-18 01:05"


def test_published_kn_check_is_not_needed_once_the_series_is_complete_without_the_trend():
    """The status's published-protocol stiffness rows (KN_PUBLISHED_CHECK): not needed, with the ends' distance
    in SE, once every k_n of the fast series is at its target and its ends are less than KN_CHECK_SE apart;
    undecided ('') while a member is short of its target or the ends are that far apart."""
    from reproduction_fits import compute, kn_trend
    s3 = compute(systems={k: None for k in rsys.KN_SERIES if k != "iso2d-L20"})
    dem = {"part3": s3, "part2": (compute(systems={"iso2d-L20": None}),)}
    t = kn_trend(s3, dem["part2"][0])
    target = {k: (s3.get(k) or dem["part2"][0][k])["target"] for k in rsys.KN_SERIES}
    full = lambda name, **kw: dict(n_jobs_done=target[name])   # noqa: E731
    why = reproduction.kn_check_not_needed(dem, full)
    assert t["diff_in_se"] < reproduction.KN_CHECK_SE and not reproduction.kn_check_asked(t)
    assert why == (f"not needed: the fast protocol's ends, kn0.3 minus kn10, differ by {t['diff_in_se']:+.1f} SE "
                   f"(< {reproduction.KN_CHECK_SE:g})")
    short = lambda name, **kw: dict(n_jobs_done=target[name] - (name == "kn10"))   # noqa: E731
    assert reproduction.kn_check_not_needed(dem, short) == ""
    assert reproduction.kn_check_asked(dict(t, diff_in_se=reproduction.KN_CHECK_SE))


def test_status_lists_step_1b_and_l50_with_their_estimates_then_measured_means(monkeypatch):
    """The status block's step 1b row and iso2d-L50, listed from the start: before anything ran at L = 50, the
    estimates (10 x 600 + 6 x 16,000 CPU-s; 50 configurations x 600); with seeds and configurations done, the
    measured means for the rest. Part 5 counts step 1b only once it has configurations."""
    import reproduction_chains
    import reproduction_dem as dem_mod
    meta = {}
    monkeypatch.setattr(dem_mod, "load_meta", lambda name, root=None, **kw: meta.get(name, {}))
    monkeypatch.setattr(dem_mod, "superseded", lambda: [])
    monkeypatch.setattr(reproduction_chains, "load", lambda name, root=None: None)
    assert reproduction.VALIDATIONS[50]["cpu_s"] == {"fast300kn05L50": 600.0, "refL50": 16000.0}
    assert rsys.PART2_SIZES[50] == 50 and rsys.PLAN_CPU_S[50] == 600.0

    def status(checks, cost, s2):
        dem = {"part2": (s2, {}, None), "part3": {}, "part4": {}, "validations": checks, "validation_cost": cost}
        return reproduction.block_status({}, dem)
    none = _checks_l50(0, 0)
    cost = {30: (16, 6.25, {"fast300kn05L30": 296.0, "refL30": 3258.0}), 50: (0, 0.0, {})}
    lines = status(none, cost, {})
    assert "| 2, step 1b | validation at L = 50: fast300kn05L50 / refL50 | 0 / 0 (10 / 6) | 0.00 | 28.33 |  |" in lines
    assert "| 2 | iso2d-L50 | 0 (50) | 0.00 | 8.33 |  |" in lines
    assert lines.index("| 2 | iso2d-L50 | 0 (50) | 0.00 | 8.33 |  |") == \
        next(i for i, x in enumerate(lines) if x.startswith("| 2 | iso2d-L40 |")) + 1
    # 4 of the row's seeds and 2 of the reference's done; 10 configurations at L = 50 at 720 CPU-s each
    part = _checks_l50(4, 2)
    meta["iso2d-L50"] = dict(jobs_started="2027-01-02 10:00", jobs_ended="2027-01-02 12:00", n_jobs_done=10, cpu_h=2.0)
    cost[50] = (6, 4.0, {"fast300kn05L50": 700.0, "refL50": 15000.0})
    lines = status(part, cost, {"iso2d-L50": dict(n_configs=10, cpu_h=2.0)})
    assert (f"| 2, step 1b | validation at L = 50: fast300kn05L50 / refL50 | 4 / 2 (10 / 6) | 4.00 | "
            f"{(6 * 700 + 4 * 15000) / 3600:.2f} | running |") in lines
    assert "| 2 | iso2d-L50 | 10 (50) | 2.00 | 8.00 | 2027-01-02 10:00 - 12:00 |" in lines
    p5 = reproduction.block_part5({}, {}, {}, {30: cost[30], 50: (0, 0.0, {})})
    assert not any("L = 50 validation" in x for x in p5)
    p5 = reproduction.block_part5({}, {}, {}, cost)
    assert "| 2, step 1b | the L = 50 validation (refL50, fast300kn05L50) | 6 | 4.00 |" in p5
    assert "| 2, step 1 | the L = 30 validation (refL30, fast300kn05L30) | 16 | 6.25 |" in p5


def reproduction_dem_all():
    import reproduction_dem as dem
    return {**dem.PART2, **dem.PART3_ALL, **dem.SYSTEMS, **dem.SIZES4}


def test_a_failed_system_does_not_stop_the_others(tmp_path, monkeypatch):
    """run_all (the loop of every part): a system whose every job fails (YADE refuses its table) is reported
    and the next system still runs and writes its records (real campaigns)."""
    import reproduction_dem as dem
    _light_pointforce(monkeypatch, dem)
    monkeypatch.setitem(dem.SYSTEMS, "bogus2d", dict(scene="pointforce2d", params={"noSuchParameter": 1.0},
                                                     weight="dfn", dim=2, profiles=None, part=4,
                                                     what="a protocol the scene refuses"))
    failed = dem.run_all(["bogus2d", "pointforce2d"], workers=1, count=1, cache=str(tmp_path / "c"),
                         results=str(tmp_path / "r"))
    assert len(failed) == 1 and "bogus2d" in failed[0] and "no analysed state" in failed[0]
    assert len(dem.load("pointforce2d", str(tmp_path / "r"))["configs"]) == 1
    assert not os.path.exists(tmp_path / "r" / "bogus2d")


def test_configurations_needed_for_the_standard_error(tmp_path):
    """A part 2 size needs (sd / 0.005)^2 percolating packings plus those that are not, never fewer than
    planned, at most three times as many."""
    import numpy as np
    import reproduction_dem as dem
    _synthetic_part2(str(tmp_path), 20, 60, np.random.default_rng(4), jammed=(5,))
    rec = dem.load("iso2d-L20", str(tmp_path))
    sd = np.std([float(c["r_span"]) for c in rec["configs"]], ddof=1)
    assert dem.configurations_needed("iso2d-L20", rec) == 52          # sd ~ 0.032: 41 + 1 jammed < 52 planned
    rec["configs"] = [dict(c, r_span=str(0.64 + 1.5 * (float(c["r_span"]) - 0.64))) for c in rec["configs"]]
    want = int(np.ceil((1.5 * sd / 0.005) ** 2)) + 1
    assert 52 < want < 156 and dem.configurations_needed("iso2d-L20", rec) == want
    rec["configs"] = [dict(c, r_span=str(0.64 + 4.0 * (float(c["r_span"]) - 0.64))) for c in rec["configs"]]
    assert dem.configurations_needed("iso2d-L20", rec) == 156          # capped at 3 x 52


def test_a_part3_system_replaces_its_corner_jammed_states():
    """A part 3 system runs one more seed for each corner-jammed state, so that it keeps its planned packings
    (a never percolating packing counts); capped at three times its plan. A part 4 system grows by its r*
    interval instead (tests/test_reproduction_sizes.py)."""
    import reproduction_dem as dem
    rec = {"configs": [dict(r_span=str(0.6 + 0.001 * i)) for i in range(28)] + [dict(r_span="nan")],
           "jammed": [(10, 0.07)]}
    assert dem.configurations_needed("sigma0.8", rec) == 31
    assert rfits.target_of("sigma0.8", rec) == 31 and rfits.target_of("sigma0.8", None) == 30
    assert dem.configurations_needed("mu0.1-L10", rec) == 91
    rec["jammed"] = [(s, 0.1) for s in range(100)]
    assert dem.configurations_needed("sigma0.8", rec) == 90
    assert not dem.spec_of("sigma0.8").get("peak_grow") and dem.spec_of("silo2d")["peak_grow"]


def test_a_part3_system_grows_on_its_campaign(tmp_path, monkeypatch, capfd):
    """A part 3 system whose records ask for more configurations (real iso2d runs, at L = 6 and a ramp of 50
    instead of 20 and 300 to be cheap: 37 grains, about 2 CPU-s a run) runs the seeds after its plan on the
    same campaign; the done job is not run again."""
    import reproduction_dem as dem
    monkeypatch.setitem(rsys.PART3, "sigma0.8", dict(rsys.PART3["sigma0.8"], n=1,
                                                    params=rsys._iso2d_row_L20(L=6.0, sigma=0.8, tRamp=50.0)))
    monkeypatch.setattr(dem, "configurations_needed", lambda scene, rec: 2)
    out = dem.run("sigma0.8", workers=2, cache=str(tmp_path / "c"), results=str(tmp_path / "r"))
    assert "sigma0.8: 0 of its 1 configurations left out as corner-jammed; growing to 2" in capfd.readouterr().out
    rec = dem.load("sigma0.8", os.path.dirname(out))
    assert sorted(c["seed"] for c in rec["configs"]) == ["1", "2"]
    jobs = dem._jobs(str(tmp_path / "c" / "sigma0.8"))
    assert len(jobs) == 2 and all(j["status"] == "done" and j["runs"] == 1 for j in jobs.values())


def test_part2_records_of_real_iso2d_runs_and_growth(tmp_path, monkeypatch, capfd):
    """Part 2 on real iso2d configurations at L = 10 with the table row's protocol but a ramp of 30 instead
    of 300 (YADE, a campaign; a few CPU-s a run instead of 20: the records are what is checked here, and the
    row itself runs to its state in tests/test_speed_accuracy.py, `make test-slow`).

    Growth: a size whose records ask for more configurations runs seeds n+1.. on the same campaign (the done
    jobs are not run again) and writes the records of all of them. Without its campaign (a fresh checkout:
    studies/cache/ is not in the repository) the recorded seeds are kept, not run again.

    Records: the packing, the box's p_contact (a packing at sigma carries the wall stress: about 1) and force
    percolation, consistent with the exact percolation: at the cut F = 0 the subnetwork is the whole network,
    so r_m(0), the best bottleneck linearity of a spanning path, is r_span; the contacts of the largest
    spanning cut F_span still span, so r_m(F_span) is defined, and above every cut it is not; the S sums give
    S(r) >= 1 where defined."""
    import numpy as np
    import reproduction_dem as dem
    monkeypatch.setitem(dem.PART2, "iso2d-L10", dict(dem.PART2["iso2d-L10"], n=1,
                                                     params=rsys._iso2d_row_L20(L=10.0, tRamp=30.0)))
    monkeypatch.setattr(dem, "configurations_needed", lambda scene, rec: 2)
    out = dem.run("iso2d-L10", workers=2, cache=str(tmp_path / "c"), results=str(tmp_path / "r"))
    rec = dem.load("iso2d-L10", os.path.dirname(out))
    assert sorted(c["seed"] for c in rec["configs"]) == ["1", "2"]
    jobs = dem._jobs(str(tmp_path / "c" / "iso2d-L10"))
    assert len(jobs) == 2 and all(j["status"] == "done" and j["runs"] == 1 for j in jobs.values())
    assert rec["jammed"] == [] and rec["r_m"].shape[0] == 2
    c = rec["configs"][0]
    assert 0.75 < float(c["phi"]) < 0.86 and 2.9 < float(c["Z"]) < 4.2
    assert 0.8 < float(c["p_contact"]) < 1.2
    r_span, f_span = float(c["r_span"]), float(c["F_span"])
    r_m, F = rec["r_m"][0], rec["F"]
    assert F[0] == 0.0 and r_m[0] == pytest.approx(r_span, abs=2e-6)   # both exact, stored to 6 digits
    k = int(np.argmin(np.abs(F - f_span)))
    assert np.isfinite(r_m[k]) and not np.isfinite(r_m[k + 1:]).any()
    with np.errstate(all="ignore"):
        S = rec["s_num"][0] / rec["s_den"][0]
    assert np.all(S[np.isfinite(S)] >= 1.0) and np.isfinite(S).sum() > 10

    # a size whose need fell after it grew keeps the seeds it ran in its table (no rows lost, so no warning
    # from the engine about done jobs that are no longer rows of it)
    monkeypatch.setattr(dem, "configurations_needed", lambda scene, rec: 1)
    capfd.readouterr()
    dem.run("iso2d-L10", workers=2, cache=str(tmp_path / "c"), results=str(tmp_path / "r"))
    seen = capfd.readouterr()
    assert "no longer rows" not in seen.out + seen.err
    assert "iso2d-L10-p2-s2 " in open(os.path.join(tmp_path, "c", "tables", "iso2d-L10.table")).read()

    # a fresh checkout: the records are in the repository, the campaign (studies/cache/) is not. Growing
    # to 3 runs seed 3 only; the records of seeds 1 and 2 are kept as stored, the new row after them
    import json
    import shutil
    stored = {f: open(os.path.join(out, f)).read().splitlines() for f in os.listdir(out) if f.endswith(".csv")}
    cpu_before = json.load(open(os.path.join(out, "run.json")))["cpu_s"]
    shutil.rmtree(tmp_path / "c")
    camp = str(tmp_path / "c" / "iso2d-L10")
    assert dem.carried("iso2d-L10", camp, out)["seeds"] == {1, 2} and dem.records_current("iso2d-L10", camp, out)
    assert dem.second_pass("iso2d-L10") is False and dem.second_pass("pointforce2d") is True
    assert not any(dem.second_pass(s) for s in dem.PART3_ALL)   # nothing reads a part 3 P_cl: kept seeds always merge
    monkeypatch.setattr(dem, "configurations_needed", lambda scene, rec: 3)
    out = dem.run("iso2d-L10", workers=2, cache=str(tmp_path / "c"), results=str(tmp_path / "r"))
    jobs = dem._jobs(camp)
    assert [j["params"]["seed"] for j in jobs.values()] == ["3"]
    rec = dem.load("iso2d-L10", os.path.dirname(out))
    assert [c["seed"] for c in rec["configs"]] == ["1", "2", "3"]
    for f, lines in stored.items():
        now = open(os.path.join(out, f)).read().splitlines()
        assert now[:3] == lines and len(now) == 4, f
    meta = json.load(open(os.path.join(out, "run.json")))
    assert meta["kept_from_earlier_campaign"] == 2 and meta["n_jobs_done"] == 3
    assert {k: meta["cpu_s"][k] for k in cpu_before} == cpu_before and len(meta["cpu_s"]) == 3
    assert dem.carried("iso2d-L10", camp, out)["seeds"] == {1, 2} and dem.records_current("iso2d-L10", camp, out)
    # with no campaign at all every seed is recorded: nothing runs and the records stay as they are
    text = {f: open(os.path.join(out, f)).read() for f in os.listdir(out)}
    shutil.rmtree(tmp_path / "c")
    dem.run("iso2d-L10", workers=2, cache=str(tmp_path / "c"), results=str(tmp_path / "r"))
    assert not os.path.exists(os.path.join(camp, "campaign.sqlite"))
    assert {f: open(os.path.join(out, f)).read() for f in os.listdir(out)} == text


def test_corrections_to_scaling_recover_known_exponents():
    """The corrected fits of part 1 on exact data with known parameters: r_c and the free second exponent of
    r_c + a L^(-1/nu) + b L^(-omega); nu of Delta = c L^(-1/nu) (1 + d L^(-omega)) with omega fixed at its
    true value and free (the plain power law, fitted to the same widths, misses nu)."""
    import numpy as np
    import reproduction_rgg as rr
    L = np.array([20.0, 40, 80, 160, 320, 640])
    nu = 4.0 / 3
    x = L ** (-1 / nu)
    r_c_eff = 0.65 + 0.3 * x + 4.0 * L ** -1.8
    delta = 0.5 * x * (1 + 3.0 * L ** -1.5)
    t = dict(L=list(L), r_c_eff=list(r_c_eff), r_c_eff_se=list(1e-5 * np.ones(6)),
             Delta=list(delta), Delta_se=list(1e-3 * delta))
    c = rr.free_correction_fit(t, nu)
    assert c["r_c"] == pytest.approx(0.65, abs=1e-6) and c["omega"] == pytest.approx(1.8, abs=1e-3)
    assert c["dof"] == 2 and c["r_c_ci"][0] <= 0.65 <= c["r_c_ci"][1]
    fixed, free = rr.width_correction_fit(t, 1.5), rr.width_correction_fit(t, None)
    assert fixed["nu"] == pytest.approx(nu, rel=1e-6) and fixed["d"] == pytest.approx(3.0, rel=1e-4)
    assert free["nu"] == pytest.approx(nu, rel=1e-3) and free["omega"] == pytest.approx(1.5, rel=1e-2)
    plain = -np.polyfit(np.log(L), np.log(delta), 1)[0]
    assert abs(1 / plain - nu) > 0.01   # the correction matters at these sizes


def _ledger_of(camp, cache, name, n):
    """A campaign ledger at ``camp`` holding seeds 1..n of system ``name``'s table (reproduction_dem.table) as
    the engine registers them (Campaign.prepare, Ledger.register), marked done."""
    import reproduction_dem as dem
    from granperc.campaign.engine import Campaign
    from granperc.campaign.ledger import Ledger
    c = Campaign(str(camp), [(dem.table(name, n, str(cache)), os.path.join(REPO, "scenarios", "iso2d.py"))])
    jobs = c.prepare()
    led = Ledger(str(camp), create=True)
    try:
        led.register(jobs)
        led.mark([j.id for j in jobs], "done")
    finally:
        led.close()


def test_records_of_another_protocol_are_moved_aside_not_mixed(tmp_path, monkeypatch, capsys):
    """A system whose protocol changed (part 2's table row did): its old records are neither read as the
    system's (load, load_meta) nor overwritten, and its campaign, whose jobs ran the old parameters, is moved
    aside so that none of its states joins the new records; a campaign of the current protocol stays."""
    import json
    import numpy as np
    import reproduction_dem as dem
    res, cache = tmp_path / "r", tmp_path / "c"
    _synthetic_part2(str(res), 20, 5, np.random.default_rng(1))
    assert dem.load("iso2d-L20", str(res)) is not None
    meta = json.loads((res / "iso2d-L20" / "run.json").read_text())
    old = dict(meta["protocol"], kn=40080.0, gammaN=48.10099500010368)     # the first row's contacts
    meta["protocol"] = old
    (res / "iso2d-L20" / "run.json").write_text(json.dumps(meta))
    assert dem.load("iso2d-L20", str(res)) is None and dem.load_meta("iso2d-L20", str(res)) == {}
    assert dem.load_meta("iso2d-L20", str(res), any_protocol=True)["protocol"]["kn"] == 40080.0
    camp = cache / "iso2d-L20"
    with monkeypatch.context() as m:   # the campaign of the old protocol: 2 jobs done
        m.setitem(dem.PART2, "iso2d-L20", dict(dem.PART2["iso2d-L20"], params=old))
        _ledger_of(camp, cache, "iso2d-L20", 2)
    moves = dem.supersede("iso2d-L20", str(camp), str(res / "iso2d-L20"))
    tag = dem._protocol_tag(old)
    assert [os.path.relpath(b, tmp_path) for _, b in moves] == [f"r/superseded/iso2d-L20-{tag}",
                                                                f"c/superseded/iso2d-L20-{tag}"]
    assert not (res / "iso2d-L20").exists() and not camp.exists()
    assert json.loads((res / "superseded" / f"iso2d-L20-{tag}" / "run.json").read_text()) == meta
    assert (cache / "superseded" / f"iso2d-L20-{tag}" / "campaign.sqlite").exists()
    assert "moved to" in capsys.readouterr().out
    # the status block's superseded rows: the old protocol's parameters that differ from the system's now
    [(part, scene, dname, smeta, diff)] = dem.superseded(roots={2: str(res)})
    assert (part, scene, dname, smeta) == (2, "iso2d-L20", f"iso2d-L20-{tag}", meta)
    assert diff == {k: old[k] for k in ("kn", "gammaN", "checkEvery") if old[k] != dem.params_of("iso2d-L20")[k]}
    assert set(diff) >= {"kn", "gammaN"}
    # a campaign of the current protocol is left where it is
    _ledger_of(camp, cache, "iso2d-L20", 2)
    assert dem.supersede("iso2d-L20", str(camp), str(res / "iso2d-L20")) == [] and camp.exists()


def test_a_part2_size_starts_at_its_seeds_of_this_protocol(tmp_path, monkeypatch):
    """run()'s first table of a part 2 size: the planned n, or more when the campaign already ran more seeds
    of the protocol now (its table never shrinks); the seeds of a campaign of another protocol do not count
    (it is moved aside first)."""
    import reproduction_dem as dem
    res, cache = tmp_path / "r", tmp_path / "c"
    asked = []
    monkeypatch.setattr(dem, "_run_n", lambda scene, n, workers, c, r: asked.append(n) or str(res / scene))
    monkeypatch.setattr(dem, "load", lambda scene, root=None: None)
    monkeypatch.setattr(dem, "configurations_needed", lambda scene, rec: 0)
    camp = cache / "iso2d-L20"
    old = dict(dem.params_of("iso2d-L20"), kn=40080.0)
    with monkeypatch.context() as m:   # 60 seeds done with another protocol
        m.setitem(dem.PART2, "iso2d-L20", dict(dem.PART2["iso2d-L20"], params=old))
        _ledger_of(camp, cache, "iso2d-L20", 60)
    dem.run("iso2d-L20", cache=str(cache), results=str(res))
    assert asked == [52] and not camp.exists()
    _ledger_of(camp, cache, "iso2d-L20", 70)   # 70 seeds of this protocol
    dem.run("iso2d-L20", cache=str(cache), results=str(res))
    assert asked == [52, 70] and camp.exists()


def test_part3_rc_against_z_fit():
    """r_c_eff(L = 20) against Z over part 3's ensembles: points on a line give its slope and intercept with
    chi^2 = 0; scatter beyond the errors raises chi^2, lowers its p and widens the slope's SE by
    (chi^2 / dof)^(1/2); the baseline comes from the mu = 0.5 FSS row; under three ensembles, no fit."""
    import numpy as np
    import reproduction_dem as dem
    zs = dict(zip(rsys.PART3, [3.0, 3.1, 3.2, 3.3, 3.4, 3.5, 3.6]))
    s3 = {n: dict(Z=z, Z_se=0.005, r_span=0.3 + 0.1 * z, r_span_se=0.01, n_configs=30, jammed=[], target=30,
                  phi=0.8, phi_se=0.001, r_peak=0.55, r_peak_ci=[0.5, 0.6], cpu_h=0.5) for n, z in zs.items()}
    fss = {0.5: dict(per_L={20: dict(Z=3.05, r_c_eff=0.3 + 0.1 * 3.05, r_c_eff_se=0.005)})}
    fit = rfits.rc_against_z(s3, fss)
    assert fit["n"] == 8 and fit["names"][-1] == "baseline" and fit["dof"] == 6
    assert fit["slope"] == pytest.approx(0.1, abs=1e-9) and fit["intercept"] == pytest.approx(0.3, abs=1e-9)
    assert fit["chi2"] == pytest.approx(0.0, abs=1e-12) and fit["p_chi2"] == pytest.approx(1.0)
    # the unscaled slope SE: 0.01 / sqrt(sum (z - zbar)^2) for equal weights (baseline's weight 4x)
    assert 0.01 / np.sqrt(0.28 + 0.2) < fit["slope_se"] < 0.01 / np.sqrt(0.28)
    # alternate +-0.03 (3 SE): chi^2 ~ 9 per point, the slope's SE scaled by sqrt(chi^2/dof)
    bumped = {n: dict(a, r_span=a["r_span"] + (0.03 if k % 2 else -0.03)) for k, (n, a) in enumerate(s3.items())}
    bad = rfits.rc_against_z(bumped, {})
    assert bad["n"] == 7 and bad["chi2"] > 40 and bad["p_chi2"] < 1e-6
    assert bad["slope_se"] > 2.5 * 0.01 / np.sqrt(0.28) and bad["slope_ci"][0] < bad["slope"] < bad["slope_ci"][1]
    assert rfits.rc_against_z({n: s3[n] for n in list(s3)[:2]}, {}) is None
    block = "\n".join(reproduction.block_part3(s3, {}))
    assert "against Z over the 7 L = 20 ensembles" in block and "slope 0.100 +- 0.0" in block
    assert "p = 1: the line is consistent with their errors" in block
