"""Bad scene parameters fail fast, exit non-zero and name the problem (real YADE).

Every case must stop at set-up (before any time step), so each run costs
only YADE's start-up (about a second).
"""

import pytest

from conftest import needs_yade, run_scene

CASES = [
    # (scene, params, words the one-line message must contain)
    ("iso2d", dict(nosuchParam=3), ["unknown parameter", "nosuchParam"]),
    ("iso2d", dict(kn=-1.0), ["kn", "-1.0", "stiffness must be > 0"]),
    ("iso2d", dict(dtDiv=2.0), ["dtDiv", "too large for the stiffness", "t_coll/2"]),
    ("uniaxial2d", dict(mu=-0.1), ["mu", "friction"]),
    ("shear2d", dict(strainEnd=0.5, strainSteady=1.0), ["strainEnd", "strainSteady"]),
    ("pointforce2d", dict(dMin=1.2, dMax=0.8), ["dMax", "dMin"]),
    ("iso2d", dict(spacing=1.0), ["spacing", "dMax"]),
    ("uniaxial2d", dict(gammaN=1e4), ["gammaN", "overdamped"]),
]


@needs_yade
@pytest.mark.parametrize("scene,params,words", CASES,
                         ids=[f"{c[0]}-{'-'.join(c[1])}" for c in CASES])
def test_bad_parameter_fails_fast(tmp_path, scene, params, words):
    r = run_scene(scene, params, tmp_path, timeout=60)
    assert r.returncode == 2, r.stdout[-2000:]
    errs = [ln for ln in r.stdout.splitlines() if ln.startswith("granperc: error:")]
    assert len(errs) == 1, r.stdout[-2000:]
    for w in words:
        assert w in errs[0], errs[0]
    assert "Traceback" not in r.stdout
    assert not list(tmp_path.glob("*.npz"))  # nothing was simulated or written


@needs_yade
def test_impossible_geometry(tmp_path):
    """A pack that cannot hold its grains at the requested spacing is reported, not attempted."""
    r = run_scene("iso2d", dict(phi0=0.3, spacing=2.0), tmp_path, timeout=60)
    assert r.returncode == 2, r.stdout[-2000:]
    assert "impossible geometry" in r.stdout and "spacing 2.0" in r.stdout
    assert "Traceback" not in r.stdout


@needs_yade
def test_guard_stops_overlap(tmp_path):
    """A load far too large for a soft k_n trips the overlap guard: exit 3, cause named."""
    r = run_scene("iso2d", dict(L=6.0, kn=2e3, sigma=500.0, tRamp=2.0, tMax=50.0, maxOverlap=0.05),
                  tmp_path, timeout=120)
    assert r.returncode == 3, r.stdout[-2000:]
    assert "granperc: FAILED: overlap too large" in r.stdout
    assert not list(tmp_path.glob("*.npz"))


@needs_yade
def test_unquoted_string_value(tmp_path):
    """A string value without quotes is a parse error naming the cause, not a NameError traceback."""
    from conftest import run_yade
    table = tmp_path / "raw.table"
    table.write_text("outdir\nout/x\n")
    r = run_yade("scenarios/iso2d.py", cwd=str(tmp_path), extra_env={"YADE_BATCH": f"{table}:2"}, timeout=60)
    assert r.returncode == 2, r.stdout[-2000:]
    assert "cannot parse a value in the parameter table" in r.stdout and "quotes" in r.stdout
    assert "Traceback" not in r.stdout
