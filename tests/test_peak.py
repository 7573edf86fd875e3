"""peak_linearity: the r of the maximum of an ensemble-mean curve, with a bootstrap interval (fss.py)."""

import numpy as np
import pytest

from granperc.errors import GranpercError
from granperc.stats.fss import peak_linearity

R = np.round(np.arange(0.0, 1.0 + 1e-9, 0.01), 10)


def bump(r0, n, noise, seed=1, width=0.06):
    rng = np.random.default_rng(seed)
    return 1.0 + 0.3 * np.exp(-(R - r0) ** 2 / (2 * width ** 2)) + noise * rng.standard_normal((n, len(R)))


def test_peak_and_interval_of_noisy_bumps():
    out = peak_linearity(R, bump(0.72, 30, 0.05), n_boot=500)
    assert abs(out["r_peak"] - 0.72) <= 0.02
    lo, hi = out["ci"]
    assert lo <= 0.72 <= hi
    assert 0.0 < hi - lo < 0.15
    assert out["n_groups"] == 30 and len(out["boot"]) == 500


def test_interval_narrows_with_more_configurations():
    w = [np.diff(peak_linearity(R, bump(0.6, n, 0.1, seed=n), n_boot=400)["ci"])[0] for n in (10, 160)]
    assert w[1] < w[0]


def test_plateau_gives_its_middle_and_exact_curve_a_zero_width_interval():
    c = np.ones((5, len(R)))
    c[:, 40:51] = 2.0   # plateau r = 0.40 ... 0.50
    out = peak_linearity(R, c, n_boot=50)
    assert out["r_peak"] == pytest.approx(0.45)
    assert out["ci"] == [pytest.approx(0.45), pytest.approx(0.45)]
    assert out["value"] == 2.0


def test_groups_average_first_and_resample_together():
    c = bump(0.5, 8, 0.05)
    rows = np.repeat(c, 3, axis=0)               # each configuration three times
    a = peak_linearity(R, c, n_boot=200, seed=3)
    b = peak_linearity(R, rows, groups=np.repeat(np.arange(8), 3), n_boot=200, seed=3)
    assert b["n_groups"] == 8 and b["n_rows"] == 24
    assert a["r_peak"] == b["r_peak"] and a["ci"] == b["ci"]


def test_nan_columns_are_never_the_peak():
    c = bump(0.3, 6, 0.0)
    c[:, 90:] = np.nan
    c[0, 10] = np.nan
    out = peak_linearity(R, c, n_boot=20)
    assert out["r_peak"] == pytest.approx(0.3)


def test_one_configuration_has_no_interval_and_bad_shapes_say_so():
    out = peak_linearity(R, bump(0.4, 1, 0.0), n_boot=100)
    assert out["r_peak"] == pytest.approx(0.4) and np.isnan(out["ci"]).all()
    with pytest.raises(GranpercError, match="shape"):
        peak_linearity(R[:-1], bump(0.4, 3, 0.0))
    with pytest.raises(GranpercError, match="group labels"):
        peak_linearity(R, bump(0.4, 3, 0.0), groups=[1, 2])
    with pytest.raises(GranpercError, match="no finite"):
        peak_linearity(R, np.full((2, len(R)), np.nan))
