"""granperc.stats.fits.power_law_fit and local_exponents against known power laws (with and without a
correction to scaling) and against their own stated intervals."""

import numpy as np
import pytest

from granperc.stats.fits import local_exponents, power_law_fit

L = np.array([20.0, 40, 80, 160, 320, 640, 1280])


def test_pure_power_law_recovered_exactly():
    y = 2.5 * L ** (-0.75)
    f = power_law_fit(L, y, 1e-3 * y)
    assert f["p"] == pytest.approx(-0.75, abs=1e-8) and f["c"] == pytest.approx(2.5, rel=1e-7)
    assert f["dof"] == 5 and f["chi2"] < 1e-10 and f["form"] == "c L^p"
    for pair in local_exponents(L, y, 1e-3 * y):
        assert pair["p"] == pytest.approx(-0.75, abs=1e-12)
        assert pair["p_se"] == pytest.approx(np.hypot(1e-3, 1e-3) / np.log(2.0), rel=1e-12)


def test_correction_fixed_and_free_recover_the_exponents():
    y = 3.0 * L ** 1.8 * (1.0 + 0.8 * L ** (-1.5))
    held = power_law_fit(L, y, 1e-4 * y, omega=1.5)
    assert held["p"] == pytest.approx(1.8, abs=1e-6) and held["d"] == pytest.approx(0.8, rel=1e-4)
    # the pure power law is biased by the correction: its chi^2 says so
    pure = power_law_fit(L, y, 1e-4 * y)
    assert abs(pure["p"] - 1.8) > 1e-3 and pure["p_chi2"] < 1e-6
    free = power_law_fit(L, y, 1e-4 * y, omega=None)
    assert free["p"] == pytest.approx(1.8, abs=1e-4) and free["omega"] == pytest.approx(1.5, abs=1e-2)
    assert free["dof"] == 3 and free["omega_ci"][0] < 1.5 < free["omega_ci"][1]


def test_intervals_cover_the_truth_at_about_their_level():
    """Noisy power laws: the 95 % interval of p holds the true exponent in about 95 % of 400 draws."""
    rng = np.random.default_rng(7)
    y0 = 1.2 * L ** (-1 / 1.35)
    se = 0.01 * y0
    hits = 0
    for _ in range(400):
        f = power_law_fit(L, y0 + rng.normal(0, se), se)
        hits += f["p_ci"][0] <= -1 / 1.35 <= f["p_ci"][1]
    assert 0.91 <= hits / 400 <= 0.99
