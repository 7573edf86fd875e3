"""Bad scene parameters fail fast, exit non-zero and name the problem (real YADE).

Every bad-parameter case must stop at set-up (before any time step), so each
run costs only YADE's start-up (about a second). The file-name and overwrite
tests make their states with a check run of a 6 d_p iso2d box
(2000 steps, a few seconds): the -partial state is a state like any other.
"""

import os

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
    # integer parameters (int defaults) take integer values only; seed >= 0 (numpy's default_rng)
    ("iso2d", dict(seed=1.5, maxSteps=500), ["parameter seed = 1.5 is invalid: must be an integer"]),
    ("iso2d", dict(seed=-1), ["parameter seed = -1 is invalid", ">= 0"]),
    ("iso2d", dict(maxSteps=2.5), ["parameter maxSteps = 2.5 is invalid: must be an integer"]),
    ("shear2d", dict(nStates=1.5, maxSteps=500), ["parameter nStates = 1.5 is invalid: must be an integer"]),
    # geometry that cannot make a packing: too few grains, or a box under two grain diameters across
    ("iso2d", dict(phiEst=0.001, maxSteps=2000), ["phiEst", "1 grain", "at least 10"]),
    ("uniaxial2d", dict(aspect=0.05, maxSteps=500), ["aspect", "two grain diameters"]),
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


# ------------------------------------------------------------------ output directory and file names
@needs_yade
@pytest.mark.parametrize("below", [False, True], ids=["outdir-is-a-file", "outdir-below-a-file"])
def test_outdir_that_is_not_a_directory(tmp_path, below):
    """An outdir that is a file, or lies below one, is refused at set-up: exit 2, one line naming it."""
    blocker = tmp_path / "afile"
    blocker.write_text("not a directory\n")
    outdir = str(blocker / "sub") if below else str(blocker)
    r = run_scene("iso2d", dict(outdir=outdir), tmp_path, timeout=60)
    assert r.returncode == 2, r.stdout[-2000:]
    errs = [ln for ln in r.stdout.splitlines() if ln.startswith("granperc: error:")]
    assert len(errs) == 1 and "outdir" in errs[0] and outdir in errs[0], r.stdout[-2000:]
    assert "Traceback" not in r.stdout
    assert blocker.read_text() == "not a directory\n"


#: a check run of iso2d that writes its -partial state in a few seconds
QUICK = dict(L=6.0, tRamp=10.0, tMax=200.0, maxSteps=2000)


def _errors(r):
    return [ln for ln in r.stdout.splitlines() if ln.startswith("granperc: error:")]


@pytest.fixture(scope="module")
def quick_state(tmp_path_factory):
    """(outdir, path) of the -partial state of a QUICK run at sigma = 3.0 (made once per module)."""
    out = tmp_path_factory.mktemp("quick")
    r = run_scene("iso2d", dict(QUICK, sigma=3.0), out, timeout=120)
    assert r.returncode == 0, r.stdout[-3000:]
    (path,) = out.glob("*.npz")
    return out, path


def _expected_name(meta, suffix):
    """The documented file name of a state from its metadata: base tag, -p + 8 hex digits of the SHA-1
    of the sorted-key JSON of the parameters without outdir, suffix."""
    import hashlib
    import json
    p = {k: v for k, v in meta["params"].items() if k != "outdir"}
    h = hashlib.sha1(json.dumps(p, sort_keys=True).encode()).hexdigest()[:8]
    return f"iso2d-L{p['L']:g}-seed{p['seed']}-p{h}{suffix}.npz"


@needs_yade
def test_rows_differing_only_in_sigma_write_two_files(tmp_path, quick_state):
    """Two table rows that differ only in sigma (same L, seed and outdir) leave two states, each with its
    own sigma, named by the documented rule (parameters off their defaults: hashed name)."""
    import shutil
    from granperc import load_state
    _, first = quick_state
    shutil.copy(first, tmp_path / first.name)
    r = run_scene("iso2d", dict(QUICK, sigma=2.45), tmp_path, timeout=120)
    assert r.returncode == 0, r.stdout[-3000:]
    files = sorted(tmp_path.glob("*.npz"))
    assert len(files) == 2, files
    sigmas = set()
    for f in files:
        meta = load_state(str(f)).meta
        assert f.name == _expected_name(meta, "-partial")
        sigmas.add(meta["params"]["sigma"])
    assert sigmas == {2.45, 3.0}


@needs_yade
def test_rerun_overwrites_but_other_parameters_are_refused(tmp_path, quick_state):
    """The same parameters may rewrite their state (a rerun); a state at the target name made with other
    parameters is refused before the run (exit 2, one line naming the file and the parameter), untouched."""
    import shutil
    from granperc import load_state
    _, first = quick_state
    target = tmp_path / first.name
    shutil.copy(first, target)
    r = run_scene("iso2d", dict(QUICK, sigma=3.0), tmp_path, timeout=120)     # rerun: allowed
    assert r.returncode == 0, r.stdout[-3000:]
    assert [f.name for f in tmp_path.glob("*.npz")] == [first.name]
    st = load_state(str(target))
    st.meta["params"]["sigma"] = 2.45     # the file now says it was made with another sigma
    st.save(str(target))
    before = target.read_bytes()
    r = run_scene("iso2d", dict(QUICK, sigma=3.0), tmp_path, timeout=120)
    assert r.returncode == 2, r.stdout[-3000:]
    errs = _errors(r)
    assert len(errs) == 1, r.stdout[-3000:]
    assert f"refusing to overwrite {target}, made with other parameters (sigma 2.45 there, 3.0 here)" in errs[0]
    assert "[iso2d] N =" not in r.stdout      # refused before the pack was even built
    assert "Traceback" not in r.stdout
    assert target.read_bytes() == before


@needs_yade
@pytest.mark.parametrize("junk", [False, True], ids=["other-params", "not-a-state"])
def test_readable_name_refused_when_taken(tmp_path, quick_state, junk):
    """Only L and seed off their defaults: the readable name iso2d-L6-seed2.npz. A state there made with
    other parameters, or a file that is not a state, is refused (exit 2, one line), not overwritten."""
    import shutil
    _, first = quick_state
    target = tmp_path / "iso2d-L6-seed2.npz"
    if junk:
        target.write_text("not a state\n")
    else:
        shutil.copy(first, target)
    before = target.read_bytes()
    r = run_scene("iso2d", dict(L=6.0, seed=2), tmp_path, timeout=60)
    assert r.returncode == 2, r.stdout[-3000:]
    errs = _errors(r)
    assert len(errs) == 1 and f"refusing to overwrite {target}" in errs[0], r.stdout[-3000:]
    assert ("cannot be read as a state" if junk else "made with other parameters") in errs[0]
    assert "Traceback" not in r.stdout
    assert target.read_bytes() == before


@needs_yade
def test_refusal_at_export(tmp_path, quick_state):
    """A state made with other parameters that appears at the target name during the run (another job) is
    refused when the run comes to write it: exit 2, one line, the other file kept."""
    import shutil
    import subprocess
    from conftest import REPO, YADE, write_table
    _, first = quick_state
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env["YADE_BATCH"] = write_table(str(tmp_path / "params.table"),
                                    dict(QUICK, sigma=2.45, maxSteps=8000, outdir=str(tmp_path)))
    proc = subprocess.Popen([YADE, "-n", "-x", "-j1", os.path.join(REPO, "scenarios", "iso2d.py")],
                            cwd=str(tmp_path), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines, target = [], None
    try:
        for ln in proc.stdout:
            lines.append(ln)
            if ln.startswith("[iso2d] files: "):    # announced before the run starts
                target = ln.split()[2] + "-partial.npz"
                shutil.copy(first, target)
                break
        lines += proc.stdout.readlines()
        rc = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    out = "".join(lines)
    assert target is not None, out[-3000:]
    assert rc == 2, out[-3000:]
    errs = [ln for ln in out.splitlines() if ln.startswith("granperc: error:")]
    assert len(errs) == 1 and f"refusing to overwrite {target}" in errs[0], out[-3000:]
    assert "sigma 3.0 there, 2.45 here" in errs[0]
    assert "Traceback" not in out
    assert open(target, "rb").read() == first.read_bytes()
