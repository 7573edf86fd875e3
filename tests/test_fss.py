"""Finite-size scaling (granperc.stats.fss) on synthetic ensembles with known r_c, nu, gamma/nu."""

import json

import numpy as np
import pytest

from granperc.errors import GranpercError
from granperc.stats.fss import FiniteSizeScaling, erf_fit, linear_fit, load_size_dir

R_C, NU, A, B = 0.62, 4.0 / 3.0, -0.9, 1.1
SIZES = [16, 32, 64, 128, 256]
GRID = np.round(np.arange(0, 1.0001, 0.01), 2)
# the synthetic ensembles are small for their widths on purpose; the warning is tested in test_ensemble_size.py
pytestmark = pytest.mark.filterwarnings("ignore::granperc.stats.ensemble_size.EnsembleSizeWarning")


def synthetic(seed, n=400, sizes=SIZES):
    """r_span ~ Normal(r_c + a L^(-1/nu), b L^(-1/nu)) per size."""
    rng = np.random.default_rng(seed)
    return [rng.normal(R_C + A * L ** (-1 / NU), B * L ** (-1 / NU), n) for L in sizes]


def test_linear_fit_exact_line():
    f = linear_fit([1, 2, 3, 4], [3, 5, 7, 9])
    assert f["slope"] == pytest.approx(2) and f["intercept"] == pytest.approx(1)
    assert f["slope_se"] == pytest.approx(0, abs=1e-12) and f["dof"] == 2


def test_linear_fit_ci_matches_textbook():
    # hand-computed: x = 0..4, y = 0, 1, 1, 3, 5 -> slope 1.2, s^2 = 0.4/... (see below)
    x = np.arange(5.0)
    y = np.array([0.0, 1.0, 1.0, 3.0, 5.0])
    f = linear_fit(x, y)
    slope = np.sum((x - 2) * (y - 2)) / 10.0
    resid = y - (2 - slope * 2 + slope * x)
    se = np.sqrt(np.sum(resid ** 2) / 3 / 10.0)
    assert f["slope"] == pytest.approx(1.2) and f["slope_se"] == pytest.approx(se)
    assert f["slope_ci"][1] - f["slope"] == pytest.approx(3.182446305 * se, rel=1e-6)  # t_0.975(3)


def test_recovers_known_exponents():
    spans = synthetic(0)
    f = FiniteSizeScaling(n_boot=200, seed=1).compute(SIZES, spans, r=GRID)
    assert f.nu_ci[0] < NU < f.nu_ci[1]
    assert f.r_c_ci[0] < R_C < f.r_c_ci[1]
    assert f.nu_ci_boot[0] < NU < f.nu_ci_boot[1]
    assert f.r_c_ci_boot[0] < R_C < f.r_c_ci_boot[1]
    # the intervals are informative: a wrong exponent (nu = 1) and a wrong r_c (+0.05) are excluded
    assert not (f.nu_ci[0] < 1.0 < f.nu_ci[1]) and not (f.r_c_ci[0] < R_C + 0.05 < f.r_c_ci[1])
    assert abs(f.nu - NU) < 0.15 and abs(f.r_c - R_C) < 0.02 and f.a == pytest.approx(A, abs=0.3)
    # per-L estimators: mean and sd of r_span; the erf fit of P agrees
    t = f.table
    assert list(t["L"]) == SIZES and list(t["n"]) == [400] * 5
    exp_mean = R_C + A * np.array(SIZES) ** (-1 / NU)
    exp_sd = B * np.array(SIZES) ** (-1 / NU)
    assert np.all(np.abs(t["r_c_eff"] - exp_mean) < 4 * t["r_c_eff_se"])
    assert np.all(np.abs(t["Delta"] - exp_sd) < 4 * t["Delta_se"])
    big = t["L"] <= 64  # widths >= 4 grid steps: the grid resolves the erf
    assert np.allclose(t["r_c_erf"][big], t["r_c_eff"][big], atol=0.01)
    assert np.allclose(t["Delta_erf"][big], t["Delta"][big], rtol=0.1)


def test_regression_ci_coverage():
    """The 95 % interval of nu covers the true value in most of 60 replicates.

    For a correct interval the count is Binomial(60, 0.95) (mean 57); fewer
    than 48 happens with probability < 1e-4.
    """
    hits_nu = hits_rc = 0
    for rep in range(60):
        f = FiniteSizeScaling().compute(SIZES, synthetic(100 + rep, n=200))
        hits_nu += f.nu_ci[0] < NU < f.nu_ci[1]
        hits_rc += f.r_c_ci[0] < R_C < f.r_c_ci[1]
    assert hits_nu >= 48 and hits_rc >= 48, (hits_nu, hits_rc)


def test_gamma_over_nu_from_S_peak():
    rng = np.random.default_rng(3)
    g_nu = 43 / 24
    S = []
    for L in SIZES:
        x = (GRID - R_C) * L ** (1 / NU)
        S.append(L ** g_nu * np.exp(-x ** 2) * (1 + 0.02 * rng.normal(size=GRID.size)))
    f = FiniteSizeScaling().compute(SIZES, synthetic(2), r=GRID, S=S)
    assert f.gamma_over_nu_ci[0] < g_nu < f.gamma_over_nu_ci[1]
    assert abs(f.gamma_over_nu - g_nu) < 0.05
    coll = f.collapse_S()
    assert len(coll) == 5
    # collapsed peak heights agree within the noise and the grid resolution
    peaks = [y.max() for _, y in coll]
    assert np.ptp(np.log(peaks)) < 0.15


def test_non_percolating_configurations_count_in_P():
    spans = synthetic(4, n=100)
    spans[0] = np.concatenate([spans[0], [np.nan] * 25])
    f = FiniteSizeScaling().compute(SIZES, spans, r=GRID)
    assert f.table["n_nonperc"][0] == 25 and f.table["n"][0] == 100
    assert f.P[0][0] == pytest.approx(100 / 125)


def test_erf_fit_on_exact_curve():
    from scipy.special import erfc
    P = 0.5 * erfc((GRID - 0.55) / (np.sqrt(2) * 0.07))
    rc, d = erf_fit(GRID, P)
    assert rc == pytest.approx(0.55, abs=1e-6) and d == pytest.approx(0.07, rel=1e-5)


def test_bad_inputs():
    with pytest.raises(GranpercError, match="2 or more system sizes"):
        FiniteSizeScaling().compute([16], synthetic(0, sizes=[16]))
    with pytest.raises(GranpercError, match="distinct"):
        FiniteSizeScaling().compute([16, 16], synthetic(0, sizes=[16, 16]))
    with pytest.raises(GranpercError, match="percolating configuration"):
        FiniteSizeScaling().compute([16, 32], [[0.5], [0.4, 0.5]])
    with pytest.raises(GranpercError, match="does not shrink"):
        FiniteSizeScaling().compute([16, 32, 64], [np.random.default_rng(k).normal(0.5, 0.1 * (k + 1), 500)
                                                   for k in range(3)])
    two = FiniteSizeScaling().compute([16, 32], synthetic(0, sizes=[16, 32]))
    assert np.isfinite(two.nu) and np.isnan(two.nu_ci[0])  # no residual dof: no interval


def test_load_size_dir(tmp_path):
    d = tmp_path / "L20"
    d.mkdir()
    with pytest.raises(GranpercError, match="run.json: missing"):
        load_size_dir(d)
    (d / "run.json").write_text(json.dumps({"L": 20}))
    (d / "rspan.csv").write_text("state,axis,r_span,note\na,x,0.5,\na,y,0.7,\nb,x,,no path\nb,y,,no path\n")
    (d / "curves.csv").write_text("r,P,P_se,S,S_se\n0,1,0,3,0.1\n0.5,0.5,0.1,5,0.2\n")
    out = load_size_dir(d)
    assert out["L"] == 20 and out["n_nonperc"] == 1
    assert out["r_span"][0] == 0.7 and np.isnan(out["r_span"][1])
    assert list(out["S"]) == [3, 5]
    with pytest.raises(GranpercError, match="no such directory"):
        load_size_dir(tmp_path / "nope")


def test_results_before_compute_say_so():
    from granperc.analysis._compute import NotComputedError

    f = FiniteSizeScaling()
    for name in ("r_c", "nu", "table", "size_warnings", "n_boot_degenerate", "r"):
        with pytest.raises(NotComputedError, match=f"FiniteSizeScaling.{name}: call compute"):
            getattr(f, name)
    with pytest.raises(NotComputedError):
        f.to_dict()
    f.compute(SIZES, synthetic(0), r=GRID)
    assert np.isfinite(f.r_c) and set(FiniteSizeScaling.result_names()) >= {"r_c", "nu", "table"}


def test_percolation_probability_counts_every_configuration():
    """P(r) = the fraction of ALL configurations with r_span >= r: a NaN r_span and the extra never-percolating
    ones count in the denominator only; r_span equal to a grid value percolates there."""
    from granperc.stats.fss import percolation_probability
    P = percolation_probability([0.2, 0.5, float("nan"), 0.7], [0.0, 0.5, 0.6, 0.8], n_nonperc=1)
    assert list(P) == [3 / 5, 2 / 5, 1 / 5, 0.0]
