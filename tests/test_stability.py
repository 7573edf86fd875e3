"""Stability guard, set-up refusal and inertial number (docs/stability.md), with real YADE runs.

Every YADE run is a tiny 2D isotropic compression (L = 6, 37 grains) that
stops within a few thousand steps, so the whole file takes well under a
minute. The failing and safe points are taken from the stability map
(studies/results/stability_map.json), where both seeds agree.
"""

import importlib.util
import math
import os
import re

import pytest

from conftest import REPO, needs_yade, run_scene

from yadescripts import guard, inertial
from yadescripts.model import MODEL_DEFAULTS, t_coll

TINY = dict(L=6.0, tRamp=10.0, tMax=200.0, reportDt=2.0, maxOverlap=0.05)


def gamma(kn):
    """gamma_n keeping the published restitution at stiffness kn (as the map does)."""
    return MODEL_DEFAULTS["gammaN"] * math.sqrt(kn / MODEL_DEFAULTS["kn"])


def failed_line(out):
    lines = [ln for ln in out.splitlines() if ln.startswith("granperc: FAILED:")]
    assert len(lines) == 1, out[-2000:]
    return lines[0]


def load_map_module():
    spec = importlib.util.spec_from_file_location("stability_map", os.path.join(REPO, "studies", "stability_map.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ------------------------------------------------------------------ inertial number: formulas
def test_inertial_number_hand_values():
    # 2D: I = gammadot d sqrt(rho/P), rho = 4/pi: 0.02 * sqrt(1.2732395/0.75) = 0.0260588
    assert inertial.inertial_number(0.02, 0.75, 2) == pytest.approx(0.0260588, rel=1e-6)
    assert inertial.savage(0.02, 0.75, 2) == pytest.approx(6.790611e-4, rel=1e-6)  # Sa = rho gammadot^2 / sigma
    # 3D: rho = 6/pi: 0.1 * sqrt(1.9098593/2) = 0.0977205
    assert inertial.inertial_number(0.1, 2.0, 3) == pytest.approx(0.0977205, rel=1e-5)
    # a negative rate (compression) counts by its magnitude; no confinement: infinite
    assert inertial.inertial_number(-0.02, 0.75, 2) == pytest.approx(0.0260588, rel=1e-6)
    assert math.isinf(inertial.inertial_number(0.02, 0.0, 2))
    # hydrostatic mid-depth pressure phi rho g h/2: 0.8 * 1.2732395 * 10 / 2 = 5.092958
    assert inertial.gravity_pressure(10.0, 0.8, 2) == pytest.approx(5.092958, rel=1e-6)
    assert inertial.shear_rate_plane(0.1, 10.0) == pytest.approx(0.02)
    with pytest.raises(ValueError, match="dim must be 2 or 3"):
        inertial.density(4)


def test_strain_rate_smoothing_and_median_pressure():
    r = inertial.StrainRate(window=2.0)
    assert r.add(0.0, 10.0, 0.0) == 0.0
    r.add(1.0, 9.5, 50.0)           # a single wall impact: the median ignores it
    rate = r.add(2.0, 9.0, 1.0)
    assert rate == pytest.approx(math.log(10.0 / 9.0) / 2.0, rel=1e-12)   # 0.0526803
    assert r.pressure == 1.0
    # the oldest record leaves the window: rate over t = 1..3 only
    assert r.add(3.0, 9.0, 2.0) == pytest.approx(math.log(9.5 / 9.0) / 2.0, rel=1e-12)
    assert r.inertial(2) == pytest.approx(inertial.inertial_number(math.log(9.5 / 9.0) / 2.0, 2.0, 2))


def test_monitor_warns_once_per_loaded_stage(capsys):
    m = inertial.Monitor("demo")
    m.update("ramp", 0.5, 1.0, loaded=False)        # no load yet: reported, not warned
    m.update("ramp", 2e-3, 2.0)
    m.update("ramp", 5e-3, 3.0)
    m.update("hold", 5e-4, 4.0)                     # below the limit
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("granperc: warning: [demo] stage 'ramp'")
    assert "I = 0.002 > 0.001" in err[0] and "not quasistatic" in err[0]
    assert m.largest == {"ramp": 5e-3, "hold": 5e-4}


def test_refusal_threshold_from_map():
    """The refusal sits at dtDiv 4.9 (mean pair): above the map's failures (<= 2), below t_coll/10."""
    thr = guard.refusal_dt_div()
    assert 4.8 < thr < 5.0
    assert thr >= 2.0 * 2.0 and thr < 10.0
    # Verlet limit of the lightest pair (dt = 2/omega) lies where the map starts failing
    lim = (math.pi / 2) * t_coll(1.0, gamma(1.0), 0.5) / t_coll(1.0, gamma(1.0), 0.256)
    assert 2.0 < lim < 2.5


def test_map_classifier():
    sm = load_map_module()
    assert sm.classify(0, "") == ("ok", "")
    assert sm.classify(2, "granperc: error: iso2d: bad")[0] == "refused"
    assert sm.classify(3, "granperc: FAILED: instability: kinetic energy")[0] == "energy"
    assert sm.classify(3, "granperc: FAILED: particle lost: grain 3")[0] == "lost"
    assert sm.classify(3, "granperc: FAILED: overlap too large: 0.1")[0] == "overlap"
    assert sm.classify(3, "granperc: FAILED: not converged")[0] == "other"
    assert sm.progress_maxima("KE/grain=1.0e-02 max overlap=3.0e-03\nKE/grain=2.0e-01 max overlap=1e-3") == (0.2, 3e-3)


def test_stored_map_shows_both_boundaries():
    """The committed map: dtDiv <= 2 fails at every kn, dtDiv >= 2.5 runs for kn >= 3e3, kn = 100 overlaps."""
    sm = load_map_module()
    data = sm.load()
    pts = list(data["points"].values())
    assert len(pts) >= 100
    assert all(p["outcome"] != "ok" for p in pts if p["dtDiv"] <= 2.0 and p["kn"] >= 3e4)
    assert all(p["outcome"] == "ok" for p in pts if p["dtDiv"] >= 2.5 and p["kn"] >= 1e4)
    assert all(p["outcome"] in ("overlap", "lost") for p in pts if p["kn"] == 100.0)
    assert all(p["outcome"] == "ok" for p in pts if p["dtDiv"] >= guard.refusal_dt_div() and p["kn"] >= 1e4)


# ------------------------------------------------------------------ real runs
@needs_yade
def test_setup_refusal_beyond_threshold(tmp_path):
    """dtDiv = 4 (dt = t_coll/4, beyond t_coll(lightest)/3.5) is refused at set-up: exit 2, threshold named."""
    r = run_scene("iso2d", dict(TINY, dtDiv=4.0), tmp_path, timeout=60)
    assert r.returncode == 2, r.stdout[-2000:]
    err = [ln for ln in r.stdout.splitlines() if ln.startswith("granperc: error:")]
    assert len(err) == 1
    assert "t_coll(lightest pair)/3.5" in err[0] and "t_coll/4" in err[0]
    assert "Traceback" not in r.stdout and not list(tmp_path.glob("*.npz"))


@needs_yade
def test_coarse_step_accepted_with_warning(tmp_path):
    """dt = t_coll/10 (the accuracy sweep's coarsest) is accepted, with the accuracy warning."""
    r = run_scene("iso2d", dict(TINY, dtDiv=10.0, maxSteps=500), tmp_path, timeout=60)
    assert r.returncode == 0, r.stdout[-2000:]
    warn = [ln for ln in r.stdout.splitlines() if ln.startswith("granperc: warning: dtDiv")]
    assert len(warn) == 1 and "t_coll/10" in warn[0] and "t_coll/20" in warn[0]


@needs_yade
def test_energy_growth_stops_run(tmp_path):
    """dt = t_coll/1 with the refusal disabled: the guard stops the blow-up, exit 3, energy named."""
    r = run_scene("iso2d", dict(TINY, dtDiv=1.0, dtCheck=0, maxSteps=3000), tmp_path, timeout=60)
    assert r.returncode == 3, r.stdout[-2000:]
    assert "NOT refused because dtCheck = 0" in r.stdout
    line = failed_line(r.stdout)
    assert "instability" in line and "kinetic energy" in line
    ke = float(re.search(r"kinetic energy per grain ([0-9.e+]+)", line).group(1))
    assert ke > 1e3
    assert not [f for f in tmp_path.glob("iso2d-L6-seed1*.npz") if not f.name.endswith("-partial.npz")]


@needs_yade
def test_lost_particle_named(tmp_path):
    """dt = t_coll/2 at kn = 4e4 (both map seeds): a grain passes through a wall, exit 3, loss named."""
    r = run_scene("iso2d", dict(TINY, kn=4e4, gammaN=gamma(4e4), dtDiv=2.0, dtCheck=0, maxSteps=6000),
                  tmp_path, timeout=60)
    assert r.returncode == 3, r.stdout[-2000:]
    line = failed_line(r.stdout)
    assert "particle lost" in line and "time step is too large" in line


@needs_yade
def test_soft_kn_overlap_stops_run(tmp_path):
    """kn = 100 (same restitution) under sigma = 2.45: overlap above 5 % of d_p, exit 3, value named."""
    r = run_scene("iso2d", dict(TINY, kn=100.0, gammaN=gamma(100.0), dtDiv=25.0, maxSteps=5000), tmp_path, timeout=60)
    assert r.returncode == 3, r.stdout[-2000:]
    line = failed_line(r.stdout)
    assert "overlap too large" in line and "exceeds 0.05 d_p" in line
    ov = float(re.search(r"largest overlap ([0-9.e+-]+) d_p", line).group(1))
    assert ov > 0.05


@needs_yade
def test_safe_run_finishes_and_reports_inertial_number(tmp_path):
    """The safe region (kn = 2e4, dt = t_coll/25) finishes (exit 0); I is in the progress lines, and the
    fast 10-time-unit ramp of a 6 d_p box is not quasistatic: one warning for each stage, none before load."""
    r = run_scene("iso2d", dict(TINY), tmp_path, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:]
    from test_scenes_2d import state_file
    path = state_file(tmp_path, "iso2d-L6-seed1")     # parameters off their defaults: hashed name
    prog = [ln for ln in r.stdout.splitlines() if ln.startswith("[iso2d] ramp") or ln.startswith("[iso2d] hold")]
    vals = [float(re.search(r"I=\s*(\S+)", ln).group(1)) for ln in prog]
    assert len(vals) == len(prog) > 5
    assert math.isinf(vals[0])                     # no wall stress at the start
    assert 0 < vals[-1] < 1e-3                     # relaxed at the end
    warns = [ln for ln in r.stdout.splitlines() if ln.startswith("granperc: warning: [iso2d]")]
    assert [w.split("stage ")[1].split(":")[0] for w in warns] == ["'ramp'", "'hold'"]
    t_warn = float(re.search(r"at t = ([0-9.]+)", warns[0]).group(1))
    assert t_warn > 5.0                            # only once the pack carries load (about t = 8.6)
    from granperc.state import load_state
    meta = load_state(path).meta
    assert meta["inertial_max"]["ramp"] > 1e-3


@needs_yade
def test_map_is_resumable_and_plots(tmp_path):
    """One map point runs, is stored, and is not rerun; the figure is drawn from the JSON alone."""
    sm = load_map_module()
    js, png = str(tmp_path / "map.json"), str(tmp_path / "map.png")
    d1 = sm.run_map([1.0], [2e4], [1], t_end=5.0, jobs=1, timeout=60, path=js)
    rec = d1["points"][sm.key(1.0, 2e4, 1)]
    assert rec["outcome"] == "energy" and rec["exit_status"] == 3
    d2 = sm.run_map([1.0], [2e4], [1], t_end=5.0, jobs=1, timeout=60, path=js)
    assert d2["points"][sm.key(1.0, 2e4, 1)]["wall_s"] == rec["wall_s"]   # kept, not rerun
    assert sm.main(["--plot", "--json", js, "--out", png]) == 0
    assert os.path.getsize(png) > 5000
