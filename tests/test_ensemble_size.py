"""Minimum ensemble sizes (granperc.stats.ensemble_size) and the fss warning below them."""

import json
import os
import subprocess
import warnings

import numpy as np
import pytest

from granperc.stats.ensemble_size import (MIN_CONFIGURATIONS, TOLERANCES, EnsembleSizeWarning, binomial_sd, fpc,
                                    min_configurations, n_for_tolerance, resample, size_warnings,
                                    subsample_indices)
from granperc.errors import GranpercError
from granperc.stats.fss import FiniteSizeScaling
from granperc.analysis.graph import default_r_grid
from granperc.analysis.percolation import Percolation
from granperc.generators.rgg import random_geometric_graph

PY = "/usr/bin/python3"
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
R = default_r_grid()
MIN = min_configurations()


def synthetic_ensemble(N=400, seed=0):
    """N configurations with r_span ~ Normal(0.6, 0.08): percolates[i, k] = r_k <= r_span_i (bool)."""
    rs = np.random.default_rng(seed).normal(0.6, 0.08, N)
    return rs, R[None, :] <= rs[:, None]


def test_resampling_reproduces_binomial_sd():
    """sd of P_n(r) over subsamples = sqrt(P (1 - P) / n) sqrt((N - n)/(N - 1)) (without replacement)."""
    rs, perc = synthetic_ensemble()
    N = len(rs)
    P = perc.mean(axis=0)
    mid = P * (1 - P) > 0.1  # r where P is well inside (0, 1)
    assert mid.sum() >= 10
    repeats = 3000
    out = resample(perc, lambda sub: sub.mean(axis=1), [5, 20, 200], repeats=repeats, seed=1)
    for n, Pn in out.items():
        sd = Pn.std(axis=0)
        expect = binomial_sd(P, n, N)
        rel = np.abs(sd[mid] / expect[mid] - 1)
        # 3000 repeats: relative sd of an sd estimate ~ 1.3 %; 6 % is > 4.5 sigma
        assert rel.max() < 0.06, (n, rel.max())
        assert np.allclose(Pn.mean(axis=0), P, atol=5 * expect.max() / np.sqrt(repeats) + 1e-12)
    # the finite-population factor matters and is detected: at n = N/2 the plain binomial sd is 41 % too large
    sd200 = out[200].std(axis=0)[mid]
    assert np.all(np.abs(sd200 / binomial_sd(P, 200)[mid] - 1) > 0.2)
    assert fpc(200, 400) == pytest.approx(np.sqrt(200 / 399))


def test_resampling_reproduces_clt_for_r_c_eff():
    rs, _ = synthetic_ensemble(N=600, seed=2)
    out = resample(rs, lambda sub: sub.mean(axis=1), [4, 30], repeats=4000, seed=3)
    for n, m in out.items():
        expect = rs.std() / np.sqrt(n) * fpc(n, len(rs))
        assert m.std() == pytest.approx(expect, rel=0.05)


def test_group_resampling_draws_whole_seeds():
    """Three identical samples per seed: the spread over n seeds equals that of n single configurations."""
    rs, _ = synthetic_ensemble(N=300, seed=4)
    tripled = np.repeat(rs, 3)
    groups = np.repeat(np.arange(300), 3)
    a = resample(tripled, lambda s: s.mean(axis=1), [10], repeats=3000, seed=5, groups=groups)[10]
    b = resample(rs, lambda s: s.mean(axis=1), [10], repeats=3000, seed=5)[10]
    assert a.shape == (3000,)
    assert a.std() == pytest.approx(b.std(), rel=0.06)
    with pytest.raises(GranpercError, match="unequal size"):
        resample(tripled[:-1], lambda s: s.mean(axis=1), [2], groups=groups[:-1])


def test_subsample_indices_without_replacement():
    idx = subsample_indices(50, 20, 500, np.random.default_rng(0))
    assert idx.shape == (500, 20)
    assert all(len(set(row)) == 20 for row in idx)
    counts = np.bincount(idx.ravel(), minlength=50)  # each index drawn with probability 20/50
    assert np.all(np.abs(counts - 200) < 6 * np.sqrt(200 * 0.6))
    with pytest.raises(GranpercError, match="subsample size"):
        subsample_indices(5, 6, 1, np.random.default_rng(0))


def test_n_for_tolerance():
    assert n_for_tolerance([10, 20, 40], [0.2, 0.14, 0.0707], 0.1) == (29, "measured")
    assert n_for_tolerance([10, 20], [0.4, 0.2], 0.1) == (80, "extrapolated")
    assert n_for_tolerance([10, 20], [0.05, 0.04], 0.1) == (10, "measured")
    # a spread that dips below and comes back is not "within" yet
    assert n_for_tolerance([10, 20, 40], [0.2, 0.09, 0.11], 0.1)[1] == "extrapolated"


def test_minimum_is_one_place():
    assert MIN == max(MIN_CONFIGURATIONS.values()) and MIN >= 10
    # the r_c_eff part: (Delta / 0.01)^2 once it exceeds the P/S minimum
    assert TOLERANCES["r_c_eff"] == 0.01
    assert min_configurations(0.12) == 144 and min_configurations(0.03) == MIN
    assert min_configurations(float("nan")) == MIN
    msgs = size_warnings([10, 20], [MIN - 1, MIN])
    assert len(msgs) == 1 and msgs[0].startswith(f"L = 10: {MIN - 1} configurations, fewer than the minimum {MIN} ")
    msgs = size_warnings([10, 20, 40], [143, 144, 10], deltas=[0.12, 0.12, 0.03])
    assert [m.split(":")[0] for m in msgs] == ["L = 10", "L = 40"]
    assert "minimum 144" in msgs[0] and "Delta = 0.12" in msgs[0] and f"minimum {MIN} " in msgs[1]
    assert size_warnings([10], [5], minimum=0) == [] and len(size_warnings([10], [5], minimum=6)) == 1


def rgg_spans(L, count, seed0):
    """r_span (largest over axes) of real random geometric graphs, exact percolation."""
    out = []
    for s in range(count):
        p = Percolation().compute(random_geometric_graph(L, seed=seed0 + s))
        out.append(p.r_span_max)
    return np.array(out)


#: sizes whose RGG width Delta is below 0.01 sqrt(MIN), so that MIN configurations are enough there
#: (Delta = 0.058 at L = 32, 0.038 at L = 48, docs/fss.md); L = 12 has Delta ~ 0.1
BIG = (32, 48)


def test_fss_api_warns_once_per_small_size():
    small = rgg_spans(12, 8, 100)
    big = [rgg_spans(L, MIN, 200 + 1000 * k) for k, L in enumerate(BIG)]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        f = FiniteSizeScaling().compute([12, *BIG], [small, *big], r=R)
    ours = [w for w in rec if issubclass(w.category, EnsembleSizeWarning)]
    assert len(ours) == 1 and f.size_warnings == [str(ours[0].message)]
    d12 = f.table["Delta"][0]
    need = max(MIN, int(np.ceil((d12 / 0.01) ** 2)))
    assert str(ours[0].message).startswith(f"L = 12: 8 configurations, fewer than the minimum {need} ")
    assert np.isfinite(f.nu)  # still computed
    # the big sizes really are above their minimum (their widths are small enough)
    assert all(min_configurations(d) == MIN for d in f.table["Delta"][1:])
    with warnings.catch_warnings():
        warnings.simplefilter("error", EnsembleSizeWarning)
        g = FiniteSizeScaling().compute(list(BIG), big, r=R)
    assert g.size_warnings == [] and g.to_dict()["min_configurations"] == [MIN, MIN]
    # one configuration short of the minimum at a big size: warned
    with pytest.warns(EnsembleSizeWarning, match=f"L = 48: {MIN - 1} configurations, fewer than the minimum {MIN} "):
        FiniteSizeScaling().compute(list(BIG), [big[0], big[1][:-1]])
    # an explicit minimum; 0 disables
    with pytest.warns(EnsembleSizeWarning, match=f"fewer than the minimum {MIN + 1}"):
        assert len(FiniteSizeScaling(min_configurations=MIN + 1).compute(list(BIG), big).size_warnings) == 2
    assert FiniteSizeScaling(min_configurations=0).compute([12, 32], [small, big[0]]).size_warnings == []
    with pytest.raises(GranpercError, match="min_configurations"):
        FiniteSizeScaling(min_configurations=-1)


def granperc(*args):
    env = dict(os.environ, OMP_NUM_THREADS="1", MPLBACKEND="Agg",
               PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([PY, "-m", "granperc.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=300, cwd=REPO)


@pytest.mark.slow
def test_cli_fss_warns_below_minimum_only(tmp_path):
    dirs = []
    for L, count in ((12, 7), (BIG[0], MIN), (BIG[1], MIN)):
        d = tmp_path / f"L{L}"
        p = granperc("rgg", "--size", L, "--count", count, "--no-clusters", "--seed", 10 * L, "-o", d)
        assert p.returncode == 0, p.stderr
        dirs.append(d)
    p = granperc("fss", *dirs, "-o", tmp_path / "fss", "--n-boot", 0)
    assert p.returncode == 0, p.stderr
    lines = [x for x in p.stderr.splitlines() if "warning:" in x]
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("granperc fss: warning: L = 12: 7 configurations, fewer than the minimum ")
    assert lines[0].endswith("; docs/ensemble-size.md); results are computed but noisy")
    res = json.loads((tmp_path / "fss" / "fss.json").read_text())
    assert res["size_warnings"] == [lines[0].split("warning: ", 1)[1]] and res["nu"] is not None
    assert f"minimum {res['min_configurations'][0]} " in lines[0] and res["min_configurations"][1:] == [MIN, MIN]
    # above the minimum: silent
    p = granperc("fss", dirs[1], dirs[2], "-o", tmp_path / "fss2", "--n-boot", 0)
    assert p.returncode == 0 and "warning" not in p.stderr, p.stderr
    # --min-configurations: 0 silences, a bad value is a one-line usage error
    p = granperc("fss", *dirs, "-o", tmp_path / "fss3", "--n-boot", 0, "--min-configurations", 0)
    assert p.returncode == 0 and "warning" not in p.stderr, p.stderr
    p = granperc("fss", *dirs, "-o", tmp_path / "fss4", "--min-configurations", "-3")
    assert p.returncode != 0 and "--min-configurations" in p.stderr and "Traceback" not in p.stderr
