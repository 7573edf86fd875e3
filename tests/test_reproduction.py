"""The reproduction campaign's tooling (benchmarks/reproduction.py, docs/reproduction.md): the stored RGG
records are made again bit for bit by the same code, and the report's generated blocks are what the stored
records give."""

import os
import subprocess
import sys

import pytest

from conftest import REPO

PY = "/usr/bin/python3"
ENV = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
sys.path.insert(0, os.path.join(REPO, "benchmarks"))

import reproduction  # noqa: E402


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


@pytest.mark.slow
def test_make_reproduce_quick():
    """`make reproduce-quick` in this checkout (on CI: a fresh clone): every stored size's first graphs made
    again equal the records, and the report's blocks regenerate byte for byte (exit 0, PASSED)."""
    p = subprocess.run(["make", "reproduce-quick"], cwd=REPO, env=ENV, capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "quick: PASSED" in p.stdout
    for L in reproduction.RGG_SIZES:
        assert f"quick: L = {L}:" in p.stdout
    assert "DIFFER" not in p.stdout


@pytest.mark.yade
def test_part4_records_of_a_small_campaign(tmp_path):
    """Part 4 on two configurations of pointforce2d (YADE, a campaign on 2 workers): the records hold one row
    per state; each stored Fbar_n(r) equals the cluster curve computed here from the state itself (every
    contact a seed, Delta F_n weighting), r* is the argmax of their mean, and the stored records are made
    again bit for bit by a second campaign; one changed digit in a copy is found with its seed."""
    import numpy as np
    import reproduction_dem as p4
    from granperc.clusters import SeededClusters
    from granperc.graph import TripletGraph
    from granperc.state import load_state

    out = p4.run("pointforce2d", workers=2, count=2, cache=str(tmp_path / "c1"), results=str(tmp_path / "r1"))
    rec = p4.load("pointforce2d", str(tmp_path / "r1"))
    assert len(rec["configs"]) == 2 and rec["fbar"].shape == (2, 101)
    for row, fb in zip(rec["configs"], rec["fbar"]):
        st = load_state(os.path.join(tmp_path, "c1", "pointforce2d", row["state"]))
        c = SeededClusters(r=rec["r"], seed_fraction="all", spanning_sample="all", n_jobs=1).compute(
            TripletGraph(weight="dfn").compute(st))
        np.testing.assert_allclose(fb, np.asarray(c.Fbar), rtol=1e-5)
    s = p4.summarize("pointforce2d", rec, n_boot=200)
    mean = rec["fbar"].mean(axis=0)
    assert mean[np.isclose(rec["r"], s["r_peak"])][0] == pytest.approx(mean.max())
    assert s["r_peak_ci"][0] <= s["r_peak"] <= s["r_peak_ci"][1]
    assert rec["pcl"].shape == (2, 36) and np.allclose(rec["pcl"].sum(axis=1), 1.0, atol=1e-4)
    again = p4.run("pointforce2d", workers=2, count=2, cache=str(tmp_path / "c2"), results=str(tmp_path / "r2"))
    assert reproduction.compare_part4(again, out) == []
    text = open(os.path.join(out, "fbar.csv")).read().splitlines(True)
    cells = text[1].split(",")
    cells[40] = repr(float(cells[40]) + 1e-3)
    text[1] = ",".join(cells)
    open(os.path.join(out, "fbar.csv"), "w").write("".join(text))
    bad = reproduction.compare_part4(again, out)
    assert len(bad) == 1 and "fbar.csv" in bad[0] and f"seed {rec['configs'][0]['seed']}" in bad[0], bad
