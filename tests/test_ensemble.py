"""Ensemble averages and standard errors (granperc.analysis.ensemble)."""

import functools
import math

import numpy as np
import pytest

from granperc.analysis.clusters import SeededClusters
from granperc.analysis.ensemble import EnsembleAnalysis, analyze_one, _mean_se
from granperc.errors import StateError, UndefinedError
from granperc.generators.rgg import random_geometric_graph
from granperc.state import State, Wall


def bent_chain(cos_a, wall_contacts=True, broken=False):
    """Bottom wall particle, three grains, top wall particle; bent by angle a at grain 2.

    Triplet linearities along the chain are 1, cos a, cos a, so r_span = cos a.
    ``broken`` removes the middle contact (both walls touched, no path).
    """
    s = math.sqrt(1 - cos_a ** 2)
    g3 = np.array([s, 2 + cos_a])
    pos = np.array([[0, 0], [0, 1], [0, 2], g3, g3 + [0, 1]])
    contacts = [[0, 1], [1, 2], [2, 3], [3, 4]]
    if not wall_contacts:
        contacts = [[1, 2], [2, 3]]
    if broken:
        contacts = [[0, 1], [1, 2], [3, 4]]
    return State.from_arrays(
        pos, np.full(5, 0.5), contacts, np.arange(1.0, len(contacts) + 1), dim=2,
        wall=[0, -1, -1, -1, 1], walls=[Wall("bottom", 1, -1), Wall("top", 1, 1)],
        box_lo=(-2, -0.5, 0), box_hi=(3, g3[1] + 1.5, 0), perc_axes=(1,))


def test_mean_se_by_hand():
    stack = np.array([[1.0, 2.0, np.nan], [3.0, np.nan, np.nan], [5.0, 4.0, 1.0]])
    mean, se, n = _mean_se(stack)
    assert np.allclose(mean, [3, 3, 1])
    assert se[0] == pytest.approx(2 / math.sqrt(3))  # std([1,3,5], ddof=1) = 2
    assert se[1] == pytest.approx(1.0)                # std([2,4], ddof=1) = sqrt 2, / sqrt 2
    assert np.isnan(se[2]) and list(n) == [3, 2, 1]


def test_P_and_its_binomial_error_on_hand_made_states():
    states = [bent_chain(0.5), bent_chain(0.8), bent_chain(0.8, broken=True), bent_chain(0.5, wall_contacts=False)]
    e = EnsembleAnalysis(r=[0.0, 0.3, 0.6, 0.9], seed_fraction="all").compute(
        states, names=["c05", "c08", "broken", "nowall"])
    # the broken chain is defined (counts as not percolating); the wall-less one is skipped
    assert e.n_states == 4 and e.n_used == 3 and e.n_nonperc == 1
    assert e.skipped[0][0] == "nowall" and "no contact touches" in e.skipped[0][1]
    assert np.allclose(e.curves["P"], [2 / 3, 2 / 3, 1 / 3, 0])
    expected_se = np.sqrt(e.curves["P"] * (1 - e.curves["P"]) / 3)
    assert np.allclose(e.curves["P_se"], expected_se) and e.curves["P_se"][2] == pytest.approx(math.sqrt(2 / 27))
    rs = e.rspan.set_index("state")
    assert rs.loc["c05", "r_span"] == pytest.approx(0.5) and rs.loc["c08", "r_span"] == pytest.approx(0.8)
    assert np.isnan(rs.loc["broken", "r_span"]) and rs.loc["broken", "status"] == "nonperc"
    assert rs.loc["nowall", "status"] == "skipped"
    assert sorted(np.round(e.r_span_config[np.isfinite(e.r_span_config)], 12)) == [0.5, 0.8]
    # the same through analyze_one, with and without clusters (percolation-only fast path)
    for clusters in (True, False):
        res = analyze_one(bent_chain(0.8, broken=True), r=[0.0, 0.5], seed_fraction="all", clusters=clusters)
        assert res["status"] == "nonperc" and all(res["defined"].values())
        assert not res["percolates"].any() and "no spanning path at r >= 0" in res["notes"].values()
        ok = analyze_one(bent_chain(0.5), r=[0.0, 0.5, 0.6], clusters=clusters)
        assert ok["status"] == "ok" and list(ok["percolates"]) == [True, True, False]


def test_cluster_curves_are_mean_and_se_of_the_states():
    sources = [functools.partial(random_geometric_graph, 8, seed=s) for s in range(4)]
    e = EnsembleAnalysis(seed_fraction=0.3, seed=10).compute(sources)
    per = [SeededClusters(seed_fraction=0.3, seed=10 + i).compute(src()) for i, src in enumerate(sources)]
    for k in ("S", "Fbar", "Rg", "N"):
        stack = np.array([getattr(c, k) for c in per])
        i = 50
        vals = stack[:, i][np.isfinite(stack[:, i])]
        assert e.curves[k][i] == pytest.approx(vals.mean())
        assert e.curves[k + "_se"][i] == pytest.approx(vals.std(ddof=1) / math.sqrt(len(vals)))
    pooled = sum(c.S_num for c in per) / sum(c.S_den for c in per)
    assert np.allclose(e.curves["S_pooled"], pooled, equal_nan=True)
    assert list(e.curves.columns[:11]) == ["r", "P", "P_se", "S", "S_se", "Fbar", "Fbar_se", "Rg", "Rg_se", "N", "N_se"]


def test_parallel_equals_serial():
    sources = [functools.partial(random_geometric_graph, 8, seed=s) for s in range(4)]
    a = EnsembleAnalysis(seed_fraction=0.2).compute(sources)
    b = EnsembleAnalysis(seed_fraction=0.2, jobs=2).compute(sources)
    assert a.curves.equals(b.curves) and a.rspan.equals(b.rspan)


def test_all_skipped_and_bad_paths(tmp_path):
    with pytest.raises(UndefinedError, match="no state could be analysed"):
        EnsembleAnalysis().compute([bent_chain(0.5, wall_contacts=False)])
    with pytest.raises(StateError, match="no such file"):
        EnsembleAnalysis().compute([str(tmp_path / "missing.npz")])


def test_progress_bar_modes():
    """tqdm on a terminal, plain lines (after a quiet start) elsewhere, nothing when disabled."""
    import io
    import time

    from granperc.progress import progress_bar

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty = Terminal()
    with progress_bar(4, desc="states", stream=tty) as bar:
        for _ in range(4):
            time.sleep(0.15)  # past tqdm's redraw interval (0.1 s)
            bar.update()
    text = tty.getvalue()
    assert "\r" in text and "3/4" in text and "states" in text and "state/s" in text
    log = io.StringIO()  # not a terminal: whole lines, no carriage returns
    with progress_bar(3, desc="graphs", stream=log, interval_s=0, quiet_s=0) as bar:
        for _ in range(3):
            bar.update()
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue() and lines and lines[-1].startswith("graphs") and "3/3" in lines[-1]
    short = io.StringIO()  # a loop shorter than the quiet start prints nothing
    with progress_bar(3, stream=short, quiet_s=60) as bar:
        bar.update(3)
    assert short.getvalue() == ""
    off = io.StringIO()
    with progress_bar(3, stream=off, enabled=False, quiet_s=0) as bar:
        time.sleep(0.01)
        bar.update(3)
    assert off.getvalue() == ""


def test_point_force_variant_uses_positive_dfn_only():
    st = bent_chain(0.6)
    st.dfn = np.array([1.0, 2.0, 0.5, 1.0])
    e = EnsembleAnalysis(r=[0.0, 0.5, 0.7], weight="dfn", seed_fraction="all").compute([st])
    assert e.rspan["r_span"][0] == pytest.approx(0.6) and list(e.curves["P"]) == [1, 1, 0]
    st.dfn = np.array([1.0, -2.0, 0.5, 1.0])  # the force on contact 1-2 fell: the chain is cut
    e = EnsembleAnalysis(r=[0.0, 0.5, 0.7], weight="dfn", seed_fraction="all").compute([st])
    assert e.n_nonperc == 1 and list(e.curves["P"]) == [0, 0, 0]


def test_system_size_from_metadata():
    from granperc.analysis.ensemble import _meta_size

    assert _meta_size({"params": {"L": 20.0}}) == 20.0  # YADE scenes
    assert _meta_size({"L": 40, "params": {"L": 1}}) == 40.0  # RGG and explicit L win
    assert _meta_size({"params": {"L": "big"}}) is None and _meta_size({}) is None
    st = bent_chain(0.5)
    st.meta = {"params": {"L": 7.5}}
    e = EnsembleAnalysis(r=[0.0], clusters=False).compute([st])
    assert e.results[0]["meta_L"] == 7.5
