"""Issue 30's additions to the reproduction (studies/reproduction_dem.py, studies/reproduction.py): the
size series of the anisotropic systems (growth by r*'s interval, r*(L) fits, the estimate of their cost, the
report block), the stiffness test's trend, and a kept seed's records made again only when r* moves."""

import math
import os
import sys

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "studies"))

import reproduction_fits as rfits  # noqa: E402
import reproduction_systems as rsys  # noqa: E402


def _peaked_records(n, width, noise, seed=0, r0=0.55):
    """Records of ``n`` configurations whose Fbar_n(r) is a parabola peaked at ``r0`` (curvature 1/width^2)
    plus independent noise of sd ``noise`` per r."""
    rng = np.random.default_rng(seed)
    r = np.round(np.linspace(0, 1, 101), 10)
    fbar = 1.1 - ((r - r0) / width) ** 2 * 0.01 + rng.normal(0, noise, (n, len(r)))
    return dict(r=r, fbar=fbar, groups=[f"j{i}" for i in range(n)], configs=[], jammed=[])


def test_a_size_series_system_grows_until_its_peak_is_known_to_two_hundredths():
    import reproduction_dem as dem
    assert set(dem.SIZES4) >= {"silo2d-W20", "silo2d-W30", "silo2d-W40", "pointforce2d-W40", "pointforce2d-W80",
                               "uniaxial2d-L30", "uniaxial2d-L40", "uniaxial2d-L50"}
    # each keeps its geometry's shape: the silo's H = 2 x 2W, the bed's 2W = 2 H, the box's aspect 1
    for name, spec in dem.SIZES4.items():
        p = dem.params_of(name)
        if spec["series"] == "silo2d":
            assert p["height"] == 2 * p["width"] == 2 * spec["size"]
        if spec["series"] == "pointforce2d":
            assert p["W2"] == 2 * p["H"] == spec["size"]
        assert spec["scene"] == spec["series"] and spec["part"] == 4 and spec["peak_grow"]
    # a sharp peak: the first n suffice
    sharp = _peaked_records(20, 0.05, 0.001)
    n, hw = dem.peak_interval(sharp)
    assert n == 20 and hw <= dem.PEAK_HW_TARGET
    assert dem.configurations_needed("silo2d-W40", sharp) == 20
    # a flat, noisy peak: n (hw / 0.02)^2, capped at 3 x the first n
    flat = _peaked_records(30, 0.4, 0.01, seed=3)
    n, hw = dem.peak_interval(flat)
    assert hw > dem.PEAK_HW_TARGET
    want = min(int(np.ceil(30 * (hw / dem.PEAK_HW_TARGET) ** 2)), 90)
    assert dem.configurations_needed("silo2d-W20", flat) == want > 30
    assert dem.configurations_needed("silo2d", flat) == want   # the small default grows by the same rule


def test_an_interval_of_exactly_two_hundredths_is_enough(monkeypatch):
    """r*'s bootstrap limits are grid points: [0.62, 0.66] is +-0.02 although 0.5 (0.66 - 0.62) > 0.02 in floats
    (which grew silo2d-W40 one configuration at a time)."""
    hw = 0.5 * (0.66 - 0.62)
    assert hw > rsys.PEAK_HW_TARGET
    monkeypatch.setattr(rfits, "peak_interval", lambda rec: (21, hw))
    assert rfits.configurations_needed("silo2d-W40", {}) == 21
    monkeypatch.setattr(rfits, "peak_interval", lambda rec: (21, 0.5 * (0.67 - 0.62)))
    assert rfits.configurations_needed("silo2d-W40", {}) == 33   # ceil(21 x 1.25^2)


def test_r_star_fits_recover_a_known_limit():
    """r*(L) = 0.60 - 0.5 L^(-1/nu) exactly at four sizes: the fit at that nu gives 0.60 with chi^2 ~ 0, the
    free fit finds nu, the other fixed nu misses and the union holds both."""
    import reproduction_dem as dem
    nu = 1.4
    rows = [(L, f"s{L}", dict(r_peak=0.60 - 0.5 * L ** (-1 / nu), r_peak_ci=(0.6 - 0.5 * L ** (-1 / nu) - 0.01,
                                                                           0.6 - 0.5 * L ** (-1 / nu) + 0.01)))
            for L in (10, 20, 40, 80)]
    f = rfits.peak_fits(rows, {"a": nu, "b": 4 / 3})
    a = f["fixed"]["a"]
    assert a["r_inf"] == pytest.approx(0.60, abs=1e-6) and a["chi2"] < 1e-8 and a["dof"] == 2
    assert a["r_inf_ci"][0] < 0.60 < a["r_inf_ci"][1]
    b = f["fixed"]["b"]
    assert abs(b["r_inf"] - 0.60) > 1e-3
    assert f["free"]["nu"] == pytest.approx(nu, rel=1e-3) and f["free"]["r_inf"] == pytest.approx(0.60, abs=1e-5)
    lo, hi = f["union"]
    assert lo <= min(a["r_inf_ci"][0], b["r_inf_ci"][0]) + 1e-12 and hi >= max(a["r_inf_ci"][1], b["r_inf_ci"][1]) - 1e-12
    assert f["free"]["at_bound"] is False
    # r*(L) falling by equal steps per doubling (a + b log L): 1/nu runs to its lower bound, reported, not in the union
    flat = [(L, f"s{L}", dict(r_peak=0.50 + 0.02 * np.log2(L / 10), r_peak_ci=(0.49 + 0.02 * np.log2(L / 10),
                                                                              0.51 + 0.02 * np.log2(L / 10))))
            for L in (10, 20, 40, 80)]
    g = rfits.peak_fits(flat, {"a": nu})
    assert g["free"]["at_bound"] and g["free"]["nu"] == pytest.approx(1 / rfits.FREE_EXPONENT_BOUNDS[0], rel=1e-2)
    assert g["free"]["r_inf"] > g["union"][1] and g["union"] == pytest.approx(g["fixed"]["a"]["r_inf_ci"])
    # three sizes: no free fit, a union; two sizes: no union
    f3 = rfits.peak_fits(rows[:3], {"a": nu})
    assert f3["free"] is None and f3["union"] is not None
    assert rfits.peak_fits(rows[:2], {"a": nu})["union"] is None
    # a peak known only to its grid point: its SE is the grid's rounding error, not zero
    assert rfits.peak_se((0.55, 0.55)) == pytest.approx(0.01 / 12 ** 0.5)


def test_a_size_series_cost_is_estimated_from_its_measured_smaller_size():
    import reproduction_dem as dem
    metas = {"silo2d": dict(n_jobs_done=30, cpu_h=30 * 10.0 / 3600)}
    est = rsys.cpu_s_per_config("silo2d-W40", meta_of=lambda n: metas.get(n, {}))
    assert est == pytest.approx(10.0 * 4 ** 3)      # 2D: grains ~ L^2, filling time ~ L
    metas["silo2d-W20"] = dict(n_jobs_done=10, cpu_h=10 * 25.0 / 3600)
    assert rsys.cpu_s_per_config("silo2d-W40", meta_of=lambda n: metas.get(n, {})) == pytest.approx(25.0 * 2 ** 3)
    assert rsys.cpu_s_per_config("silo2d-W20", meta_of=lambda n: metas.get(n, {})) == pytest.approx(25.0)
    assert rsys.cpu_s_per_config("shear2d-L20", meta_of=lambda n: {"shear2d": metas["silo2d"]}.get(n, {})) \
        == pytest.approx(10.0 * 2 ** 2)             # the same strain window at the same shear rate
    assert rsys.cpu_s_per_config("uniaxial2d-L40", meta_of=lambda n: {}) is None


def test_a_point_force_bed_measured_by_the_noise_study_is_costed_by_that_job(tmp_path, monkeypatch):
    """pointforce2d-W80 with no records of its own: the noise study's force run of the same bed (2W = 80, H = 40,
    all grains' KE) at its keStop is its cost per configuration, not its smaller size's x 2^3; without one, the run
    at the strictest looser keStop (a lower bound); a null run, a stricter keStop, the load-bearing criterion or
    another bed is not the same job; its own records win once it has some."""
    from granperc.outputs import write_json
    ke = rsys.params_of("pointforce2d-W80")["keStop"]
    case = dict(W2=80.0, H=40.0, keStop=ke, keGrains="all", pointForce=1.0, cpu_s=3900.0)
    looser = [dict(case, keStop=ke * 10, cpu_s=3204.4), dict(case, keStop=ke * 1e6, cpu_s=150.0)]
    others = [dict(case, pointForce=0.001, cpu_s=1.0), dict(case, keStop=ke / 10, cpu_s=2.0),
              dict(case, keGrains="bearing", cpu_s=3.0), dict(case, W2=40.0, H=20.0, cpu_s=115.0)]
    monkeypatch.setattr(rsys, "NOISE_RECORDS", str(tmp_path / "noise.json"))
    metas = {"pointforce2d-W40": dict(n_jobs_done=30, cpu_h=30 * 160.0 / 3600)}

    def est(cases):
        write_json(tmp_path / "noise.json", dict(cases=cases))
        return rsys.cpu_s_per_config("pointforce2d-W80", meta_of=lambda n: metas.get(n, {}))
    assert est(others + looser + [case]) == pytest.approx(3900.0)
    assert est(others + looser) == pytest.approx(3204.4)
    assert est(others) == pytest.approx(160.0 * 8)
    metas["pointforce2d-W80"] = dict(n_jobs_done=2, cpu_h=2 * 3000.0 / 3600)
    assert est(others + looser + [case]) == pytest.approx(3000.0)
    assert rsys.probe_cpu_s("silo2d-W40") is None


def test_the_sizes_block_lists_every_size_and_fits_a_series():
    import reproduction
    import reproduction_dem as dem

    def a(r, n=30):
        return dict(n_configs=n, target=n, grains=100.0, r_peak=r, r_peak_ci=(r - 0.01, r + 0.01), fbar_max=1.05,
                    r_span=0.6, r_span_se=0.01, cpu_h=0.1)
    s4 = {"silo2d": a(0.50)}
    sz = {"silo2d-W20": a(0.55), "silo2d-W40": a(0.57, 20)}
    lines, series, fits, nu2 = reproduction.block_part4_sizes(s4, sz, ({}, {}, None))
    text = "\n".join(lines)
    assert [t[1] for t in series["silo2d"]] == ["silo2d", "silo2d-W20", "silo2d-W40"]
    assert "| silo2d-W40 | 40 | 20 (20) | 100 | 0.57 | [0.56, 0.58] | 1.050 | 0.600 +- 0.010 |  | 0.10 |" in text
    assert nu2 == pytest.approx(4 / 3)
    row = [ln for ln in lines if ln.startswith("| silo2d | 10, 20, 40 |")]
    assert len(row) == 1 and "(needs 4 sizes)" in row[0]
    f = fits["silo2d"]["fixed"]["nu = part 2"]
    assert f["dof"] == 1 and f["r_inf"] > 0.57
    assert "Not run yet: pointforce2d-W40" in text or "Not run yet: " in text


def test_the_stiffness_trend_finds_a_planted_slope():
    import reproduction_dem as dem

    def a(r, se, n=100):
        return dict(n_configs=n, r_span=r, r_span_se=se, Z=3.1, Z_se=0.005, phi=0.797, phi_se=0.001)
    # r_c_eff = 0.65 - 0.02 log10(k_n / k_n,pub) at the four stiffnesses, SE 0.004
    f = {k: v * rsys.KN_ROW_OF_PUBLISHED for k, v in rsys.KN_SERIES.items()}
    s3 = {k: a(0.65 - 0.02 * np.log10(f[k]), 0.004) for k in ("kn0.3", "kn3", "kn10")}
    s2 = {"iso2d-L20": a(0.65 - 0.02 * np.log10(f["iso2d-L20"]), 0.004, 131)}
    rng = np.random.default_rng(1)
    t = rfits.kn_trend(s3, s2, r_span_of=lambda name: rng.normal(s3.get(name, s2.get(name))["r_span"], 0.04, 100))
    assert [row[0] for row in t["rows"]] == ["kn0.3", "iso2d-L20", "kn3", "kn10"]
    g = t["r_span"]
    from scipy import stats
    x = np.log10(list(f.values()))
    se = 0.004 / np.sqrt(np.sum((x - x.mean()) ** 2))      # equal weights: the textbook slope SE (chi^2 = 0)
    assert g["slope"] == pytest.approx(-0.02, abs=1e-9) and g["dof"] == 2
    assert g["slope_se"] == pytest.approx(se, rel=1e-6)
    assert g["p_slope"] == pytest.approx(2 * stats.t.sf(0.02 / se, 2), rel=1e-6) and g["p_slope"] < 0.05
    assert t["ends"] == ("kn0.3", "kn10") and t["diff"] == pytest.approx(0.02 * np.log10(10 / 0.3) * 1.0, rel=1e-6)
    assert t["diff_in_se"] == pytest.approx(t["diff"] / (0.004 * 2 ** 0.5))
    assert 0 <= t["p_welch"] < 0.05
    assert "published" not in t
    # pooled over configurations: the slope of the four groups' values by the normal equations, written out here
    rng2 = np.random.default_rng(7)
    groups = {k: rng2.normal(s3.get(k, s2.get(k))["r_span"], 0.04, 100) for k in rsys.KN_SERIES}
    tg = rfits.kn_trend(s3, s2, r_span_of=groups.__getitem__)
    xs = np.concatenate([np.full(100, np.log10(f[k])) for k in rsys.KN_SERIES])
    ys = np.concatenate([groups[k] for k in rsys.KN_SERIES])
    sxx = np.sum((xs - xs.mean()) ** 2)
    b = np.sum((xs - xs.mean()) * (ys - ys.mean())) / sxx
    resid = ys - ys.mean() - b * (xs - xs.mean())
    b_se = np.sqrt(np.sum(resid ** 2) / (400 - 2) / sxx)
    gp = tg["pooled"]
    assert gp["n"] == 400 and gp["slope"] == pytest.approx(b, rel=1e-9) and gp["slope_se"] == pytest.approx(b_se, rel=1e-9)
    assert gp["p_slope"] == pytest.approx(2 * stats.t.sf(abs(b / b_se), 398), rel=1e-6)
    assert gp["slope_ci"][0] < -0.02 < gp["slope_ci"][1] and gp["rho"] < 0 and gp["p_rho"] < 0.01
    # the published protocol's end points: their difference against the fast protocol's same pair
    s3p = dict(s3, **{"kn0.3-pub": a(0.70, 0.01, 10), "kn3-pub": a(0.66, 0.01, 10)})
    tp = rfits.kn_trend(s3p, s2, r_span_of=lambda name: rng.normal(s3p.get(name, s2.get(name))["r_span"], 0.04, 100))
    pub = tp["published"]
    fast = s3["kn0.3"]["r_span"] - s3["kn3"]["r_span"]
    assert pub["diff"] == pytest.approx(0.04) and pub["fast_diff"] == pytest.approx(fast)
    assert pub["protocol_diff_in_se"] == pytest.approx((0.04 - fast) / np.hypot(0.01 * 2 ** 0.5, 0.004 * 2 ** 0.5))
    assert [r[0] for r in tp["rows"]] == ["kn0.3", "iso2d-L20", "kn3", "kn10"]   # the check is not in the trend
    # no trend: the slope's p is large
    flat = {k: a(0.65, 0.004) for k in s3}
    t0 = rfits.kn_trend(flat, {"iso2d-L20": a(0.65, 0.004)}, r_span_of=lambda name: rng.normal(0.65, 0.04, 100))
    assert abs(t0["r_span"]["slope"]) < 1e-9 and t0["r_span"]["p_slope"] > 0.5
    assert t0["pooled"]["slope_ci"][0] < 0 < t0["pooled"]["slope_ci"][1]
    assert rfits.kn_trend({"kn0.3": a(0.6, 0.01)}, {}) is None


def test_the_stiffness_variants_keep_the_rows_stage_runner_period_in_time():
    """k_n x f with gamma_n x f^(1/2): dt ~ t_coll ~ k_n^(-1/2), so the stage runner's period in steps grows as
    f^(1/2) and its period in time units (checkEvery x dt) is the row's, within one step's rounding; every other
    parameter is the row's (a period divided by f^(1/2) instead checked k_n x 10 ten times as often in time)."""
    import math
    import speed_accuracy_config as cfg
    row = cfg.point_params("iso2d", cfg.FAST_TABLE_POINT["iso2d"], L=20.0)
    for name, f in (("kn0.3", 0.3), ("kn3", 3.0), ("kn10", 10.0)):
        p = rsys.PART3[name]["params"]()
        assert p["kn"] == pytest.approx(row["kn"] * f) and p["gammaN"] == pytest.approx(row["gammaN"] * f ** 0.5)
        # the period in units of the row's dt: checkEvery x (dt / dt_row) = checkEvery x f^(-1/2)
        assert abs(p["checkEvery"] / math.sqrt(f) - row["checkEvery"]) <= 1.0 / math.sqrt(f), (name, p["checkEvery"])
        assert {k for k in p if p[k] != row.get(k)} == {"kn", "gammaN", "checkEvery"}, name
    assert rsys.PART3["kn10"]["params"]()["checkEvery"] > 3 * row["checkEvery"]


def test_the_pressure_of_each_ensemble_and_its_planted_lines():
    """pressure_of reads sigma and k_n from each ensemble's parameters (sigma from the scene's DEFAULTS where the
    row leaves it); pressure_trend recovers a planted Z = a + b log10 P exactly, finds the two series on one line,
    and predicts the r_c_eff slope from the r_c_eff-Z line's."""
    assert rsys.scene_default("iso2d", "sigma") == 2.45
    assert rsys.pressure_of("iso2d-L20") == pytest.approx(1.0)
    assert rsys.pressure_of("sigma0.8") == pytest.approx(0.8 / 2.45) and rsys.pressure_of("sigma7.5") == pytest.approx(7.5 / 2.45)
    assert rsys.pressure_of("kn3") == pytest.approx(1 / 3) and rsys.pressure_of("kn10") == pytest.approx(0.1)

    def a(P, dz=0.0):
        return dict(n_configs=30, Z=3.1 + 0.07 * np.log10(P) + dz, Z_se=0.005, r_span=0.65 - 0.01 * np.log10(P),
                    r_span_se=0.005, phi=0.797, phi_se=0.001)
    names = [n for n in rsys.PRESSURE_SERIES if n != "iso2d-L20"]
    s3 = {n: a(rsys.pressure_of(n)) for n in names}
    s2 = {"iso2d-L20": a(1.0)}
    t = rfits.pressure_trend(s3, s2, rcz=dict(slope=0.1, slope_se=0.02))
    assert [r[0] for r in t["rows"]] == list(rsys.PRESSURE_SERIES)
    assert t["Z"]["slope"] == pytest.approx(0.07, rel=1e-9) and t["Z"]["chi2"] == pytest.approx(0, abs=1e-12)
    assert t["Z"]["dof"] == 4 and t["r_span"]["slope"] == pytest.approx(-0.01, rel=1e-9)
    assert all(v[0] == pytest.approx(0.07, rel=1e-9) for v in t["Z"]["by_series"].values())
    assert t["Z"]["series_diff_in_se"] == pytest.approx(0, abs=1e-6)
    assert t["predicted"]["slope"] == pytest.approx(0.007, rel=1e-9)
    assert t["predicted"]["slope_se"] == pytest.approx(np.hypot(0.07 * 0.02, 0.1 * t["Z"]["slope_se"]), rel=1e-9)
    # the stiffness series shifted off the stress series' line: chi^2 rises and the series are apart
    s3b = {n: a(rsys.pressure_of(n), 0.03 if n.startswith("kn") else 0.0) for n in names}
    tb = rfits.pressure_trend(s3b, s2)
    assert tb["Z"]["chi2"] > 20 and tb["Z"]["p_chi2"] < 0.01 and tb["predicted"] is None
    assert rfits.pressure_trend({"kn3": a(1 / 3)}, {}) is None


def test_kept_seeds_are_made_again_only_when_r_star_moves(tmp_path, monkeypatch):
    """_run_n keeps the seeds recorded by an earlier campaign (not run again) and, only when the new states
    move r* (RStarMoved), runs the system again with every seed."""
    import reproduction_dem as dem
    calls = []
    monkeypatch.setattr(dem, "supersede", lambda *a: [])
    monkeypatch.setattr(dem, "carried", lambda *a: dict(seeds={1, 2, 3}, jobs=set(), files={}, meta={}, cpu_s={}))

    def campaign(scene, n, workers, cache, camp, out, skip):
        calls.append(list(skip))
        if skip:
            raise dem.RStarMoved("r* moved from 0.55 to 0.56")
        return out
    monkeypatch.setattr(dem, "_campaign_records", campaign)
    out = dem._run_n("silo2d", 5, 1, str(tmp_path / "c"), str(tmp_path / "r"))
    assert calls == [[1, 2, 3], []] and out == str(tmp_path / "r" / "silo2d")
    calls.clear()
    monkeypatch.setattr(dem, "_campaign_records", lambda *a: calls.append(list(a[-1])) or "ok")
    assert dem._run_n("silo2d", 5, 1, str(tmp_path / "c"), str(tmp_path / "r")) == "ok" and calls == [[1, 2, 3]]
    assert issubclass(dem.RStarMoved, dem.SystemFailed)   # elsewhere a clean message, not a traceback


def test_means_fit_recovers_known_forms_and_weights():
    """r_c_eff(L) = 0.6 + 0.2 L^(-0.75) exactly: the shift at nu = 4/3 and the free exponent give 0.6 and x =
    0.75 (weighted or not); at another nu the shift misses with a chi^2 that says so; the weighted fit follows
    the small-SE sizes, the unweighted one does not."""
    from granperc.stats import fits as _common
    L = np.array([10.0, 20.0, 30.0, 40.0, 50.0])
    y = 0.6 + 0.2 * L ** (-0.75)
    se = np.full(5, 0.001)
    for w in (True, False):
        m = _common.means_fit(L, y, se, "shift", nu=4 / 3, weighted=w)
        assert m["r_c"] == pytest.approx(0.6, abs=1e-9) and m["chi2"] < 1e-12 and m["dof"] == 3
        f = _common.means_fit(L, y, se, "free", weighted=w)
        assert f["r_c"] == pytest.approx(0.6, abs=1e-5) and f["x"] == pytest.approx(0.75, rel=1e-3)
    bad = _common.means_fit(L, y, se / 10, "shift", nu=3.0, weighted=True)
    assert bad["p_chi2"] < 1e-6
    # one size off by 0.01 with a large SE there: weighted, the fit hardly moves; unweighted, it does
    y2, se2 = y.copy(), se.copy()
    y2[0] += 0.01
    se2[0] = 0.05
    wt = _common.means_fit(L, y2, se2, "shift", nu=4 / 3, weighted=True)
    un = _common.means_fit(L, y2, se2, "shift", nu=4 / 3, weighted=False)
    assert abs(wt["r_c"] - 0.6) < 1e-4 < abs(un["r_c"] - 0.6)
    with pytest.raises(ValueError):
        _common.means_fit(L, y, se, "cubic")


def _part2_like(Ls, rc=0.6, a=0.3, sd=0.05, n=200, seed=0):
    """Part 2-like summaries and records: r_span ~ N(rc + a L^(-0.75), sd L^(-0.75)) per size."""
    import reproduction_dem as dem
    rng = np.random.default_rng(seed)
    summaries, recs = {}, {}
    for L in Ls:
        name = f"iso2d-L{L}"
        v = rng.normal(rc + a * L ** (-0.75), sd * (L / 10.0) ** (-0.75), n)
        recs[name] = dict(configs=[dict(r_span=str(x)) for x in v])
        summaries[name] = dict(r_span=float(v.mean()), r_span_se=float(v.std(ddof=1) / n ** 0.5),
                               phi=0.81 - 0.1 / L, phi_se=0.0005, Z=3.2 - 1.0 / L, Z_se=0.002)
    return summaries, recs


def test_rc_model_error_unions_the_acceptable_fits(monkeypatch):
    import reproduction_dem as dem
    import reproduction_systems
    Ls = (10, 20, 30, 40, 50)
    monkeypatch.setattr(reproduction_systems, "PART2", {f"iso2d-L{L}": dict(L=L, part=2, scene="iso2d", params={}) for L in Ls})
    summaries, recs = _part2_like(Ls)
    me = rfits.rc_model_error(summaries, recs, dict(r_c=0.6, nu=4 / 3), n_boot=50)
    labels = [f["label"] for f in me["fits"]]
    assert labels[:3] == ["FSS, all sizes", "FSS without the smallest size", "FSS without the two smallest sizes"]
    assert sum(1 for f in me["fits"] if f["weighted"]) == 4 and me["sizes"] == [10.0, 20.0, 30.0, 40.0, 50.0]
    ok = [f for f in me["fits"] if f["acceptable"] and f["fixed"]]
    assert ok
    lo, hi = me["union_fixed"]
    assert all(lo <= f["interval"][0] and f["interval"][1] <= hi for f in ok)
    assert lo < 0.6 < hi and me["union_all"][0] <= lo and me["union_all"][1] >= hi
    # a form the data reject is not in the union
    for f in me["fits"]:
        if f["p_chi2"] is not None and f["p_chi2"] < 0.05:
            assert not f["acceptable"]
    ex = rfits.extrapolation_fits(summaries)
    assert ex["phi"]["value"] == pytest.approx(0.81, abs=1e-9) and ex["phi"]["chi2"] < 1e-9
    assert ex["Z"]["value"] == pytest.approx(3.2, abs=1e-9)
    assert rfits.rc_model_error(summaries, recs, None) is None


def test_part6_summaries_are_means_over_configurations():
    """reproduction_chains.summarize: a configuration's value is the mean over its states; NaN (a fraction of
    an empty set) is left out and counted; the part 6 block puts the stored silo2d comparison in its column."""
    import reproduction
    import reproduction_chains as ch
    rows = [dict(job="a", frac_chains_in_rc_path=0.2), dict(job="a", frac_chains_in_rc_path=0.4),
            dict(job="b", frac_chains_in_rc_path=0.9), dict(job="c", frac_chains_in_rc_path=float("nan"))]
    m, se, n = ch.summarize(rows, keys={"frac_chains_in_rc_path": ""})["frac_chains_in_rc_path"]
    assert n == 2 and m == pytest.approx(0.6) and se == pytest.approx(np.std([0.3, 0.9], ddof=1) / 2 ** 0.5)
    stored = ch.load("silo2d")
    assert stored is not None and stored[0]["regenerated"] and stored[0]["r_c"] == ch.R_C["silo2d"]
    v = [r["jaccard_strong_chains"] for r in stored[1]]
    lines = reproduction.block_part6()
    row = [ln for ln in lines if ln.startswith("| Jaccard: strong network, chains |")][0]
    assert row.split("|")[-2].strip() == f"{np.mean(v):.3f} +- {np.std(v, ddof=1) / len(v) ** 0.5:.3f}"


def test_a_superseded_protocol_names_the_parameter_it_left_to_the_scene(tmp_path):
    """pointforce2d's records of the scene's keStop, superseded by keStop = 1e-12: the status row says so."""
    import reproduction_dem as dem
    from granperc.outputs import write_json
    (tmp_path / "superseded" / "pointforce2d-bf21a9e8").mkdir(parents=True)
    write_json(tmp_path / "superseded" / "pointforce2d-bf21a9e8" / "run.json",
               dict(scene="pointforce2d", protocol={}, n_jobs_done=30))
    (part, scene, name, meta, diff), = dem.superseded({4: str(tmp_path)})
    assert (part, scene, name) == (4, "pointforce2d", "pointforce2d-bf21a9e8")
    assert diff == {"keStop": "the scene's default"} and dem.params_of("pointforce2d")["keStop"] == 1e-12


def test_the_period_check_sets_the_series_made_again_beside_its_first(tmp_path):
    """The first stiffness series (superseded: its protocol differs from the variant's now in checkEvery alone)
    is found and summarized from its records; another superseded protocol of the same variant is not taken; the
    check gives new minus old with the combined SE and the block names both periods."""
    import json
    import shutil
    import reproduction_tables as rtab
    src = os.path.join(rsys.RESULTS_OF[3], "superseded")
    first = next(d for d in sorted(os.listdir(src)) if d.startswith("kn10-"))
    root = tmp_path / "p3"
    shutil.copytree(os.path.join(src, first), root / "superseded" / first)
    other = root / "superseded" / "kn10-00000000"   # checkEvery and the ramp differ: not the period's series
    shutil.copytree(os.path.join(src, first), other)
    meta = json.loads((other / "run.json").read_text())
    meta["protocol"]["tRamp"] = 100.0
    (other / "run.json").write_text(json.dumps(meta))
    import reproduction_dem as dem
    old = rfits.superseded_kn(dem.superseded(roots={3: str(root)}), root=str(root), n_boot=50)
    assert list(old) == ["kn10"] and old["kn10"]["dirname"] == first and old["kn10"]["n_configs"] == 10
    assert old["kn10"]["old"] == {"checkEvery": 89}
    a = old["kn10"]
    new = {"kn10": dict(a, Z=a["Z"] + 0.02, Z_se=a["Z_se"], r_span=a["r_span"], n_configs=40)}
    (name, o, n, d), = rfits.period_check(new, old)
    se = float(np.hypot(a["Z_se"], a["Z_se"]))
    assert name == "kn10" and d["Z"][0] == pytest.approx(0.02) and d["Z"][1] == pytest.approx(se)
    assert d["Z"][2] == pytest.approx(2 * (1 - 0.5 * (1 + math.erf(0.02 / se / math.sqrt(2)))))
    assert d["r_span"][0] == 0.0 and d["r_span"][2] == pytest.approx(1.0)
    text = "\n".join(rtab.block_period(new, old))
    assert f"| kn10 | 89 -> {rsys.params_of('kn10')['checkEvery']} | 10 -> 40 | +0.0000 +- " in text
    assert rtab.block_period(new, {}) == [] and rtab.block_period({}, old) == []
