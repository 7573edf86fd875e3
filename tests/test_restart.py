"""Restart checkpoints (yadescripts/restart.py): a scene killed halfway and run again ends bit for bit where an
uninterrupted run ends. Real YADE runs, killed with SIGKILL; every array of every state compared."""

import glob
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import REPO, YADE, needs_yade, write_table
from granperc.state import load_state

COMMON = dict(kn=2e4, dtDiv=25.0, checkEvery=100, reportDt=5.0)
#: scene -> (tiny parameters, checkpointEvery): 3 to 5 checkpoints in a run of 3 to 7 s
CASES = {
    "iso2d": (dict(COMMON, L=8.0, tRamp=20.0, keStop=1e-5, tMax=300.0, seed=3), 8.0),
    "shear2d": (dict(COMMON, L=10, aspect=0.6, tRamp=10.0, Vw=0.2, strainSteady=0.2, strainEnd=0.5, nStates=2,
                     seed=1), 4.0),
    "pointforce2d": (dict(COMMON, W2=8.0, H=5.0, keStop=1e-6, tSettleMin=3.0, tMax=300.0, seed=4), 5.0),
    "silo2d": (dict(width=6.0, height=8.0, pourHeight=0.5, pourFraction=0.15, keStop=1e-7, reportDt=50.0, seed=2),
               6.0),
    "uniaxial2d": (dict(COMMON, L=10, tRamp=20.0, keStop=1e-5, tMax=300.0, seed=2), 10.0),
    "silo3d": (dict(width=4.0, length=4.0, height=5.0, pourHeight=0.6, pourFraction=0.15, keStop=1e-7,
                    reportDt=50.0, seed=3), 5.0),
    "shear3d": (dict(Lx=4.0, Ly=4.0, Lz=4.0, Vw=0.5, strainSteady=0.5, strainEvery=0.5, strainEnd=1.0,
                     reportDt=50.0, seed=4), 4.0),
    "column3d": (dict(width=4.0, length=4.0, height=6.0, pourHeight=0.6, pourFraction=0.15, keSettle=1e-4, Vw=0.5,
                      strainSteady=0.25, strainEvery=0.25, strainEnd=0.5, reportDt=50.0, seed=5), 8.0),
}
#: in the default run: the compression stage, plane shear (several states), the point force (a permanent force
#: on a grain) and the raining inserter (its random generator and grain factory); the rest under -m slow
DEFAULT = ("iso2d", "pointforce2d")


def _env():
    env = dict(os.environ, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    env["PYTHONPATH"] = REPO + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _start(scene, params, outdir):
    os.makedirs(outdir, exist_ok=True)
    env = _env()
    env["YADE_BATCH"] = write_table(os.path.join(outdir, "params.table"), dict(params, outdir=str(outdir)))
    log = open(os.path.join(outdir, "run.log"), "a")
    return subprocess.Popen([YADE, "-n", "-x", "-j1", os.path.join(REPO, "scenarios", scene + ".py")], cwd=outdir,
                            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _run(scene, params, outdir, timeout=300):
    p = _start(scene, params, outdir)
    assert p.wait(timeout=timeout) == 0, open(os.path.join(outdir, "run.log")).read()[-3000:]


def _kill_after_checkpoint(scene, params, outdir, nth=2, timeout=120):
    """Start the scene, SIGKILL it (the whole YADE process group) once its nth checkpoint exists."""
    p = _start(scene, params, outdir)
    t0 = time.time()
    seen = set()
    while time.time() - t0 < timeout and p.poll() is None:
        seen.update(glob.glob(os.path.join(outdir, "*.restart-*.yade.gz")))
        if len(seen) >= nth and glob.glob(os.path.join(outdir, "*.restart.pkl")):
            break
        time.sleep(0.02)
    assert p.poll() is None, "the run ended before its checkpoint: make the case longer"
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    return sorted(seen)


def _states(outdir):
    return {os.path.basename(f): f for f in glob.glob(os.path.join(outdir, "*.npz"))}


def _assert_same_states(a_dir, b_dir):
    a, b = _states(a_dir), _states(b_dir)
    assert a and sorted(a) == sorted(b)
    for name in a:
        za, zb = np.load(a[name]), np.load(b[name])
        assert sorted(za.files) == sorted(zb.files)
        for k in za.files:
            if k != "meta_json":   # CPU seconds, outdir
                assert np.array_equal(za[k], zb[k]), (name, k)
        ma, mb = load_state(a[name]).meta, load_state(b[name]).meta
        assert ma["time"] == mb["time"] and ma["step"] == mb["step"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """``uninterrupted(scene)``: the directory of one uninterrupted run of ``CASES[scene]`` with its
    checkpoints on, run once for the module (three tests compare with the iso2d run)."""
    done = {}

    def whole(scene):
        if scene not in done:
            params, every = CASES[scene]
            d = str(tmp_path_factory.mktemp(f"whole-{scene}"))
            _run(scene, dict(params, checkpointEvery=every), d)
            done[scene] = d
        return done[scene]
    return whole


@needs_yade
@pytest.mark.parametrize("scene", [pytest.param(s, marks=() if s in DEFAULT else pytest.mark.slow) for s in CASES])
def test_killed_run_continues_bit_identical(scene, tmp_path, uninterrupted):
    params, every = CASES[scene]
    params = dict(params, checkpointEvery=every)
    whole, killed = uninterrupted(scene), str(tmp_path / "killed")
    assert not glob.glob(os.path.join(whole, "*.restart*")), "checkpoint files left after a finished run"
    _kill_after_checkpoint(scene, params, killed)
    assert glob.glob(os.path.join(killed, "*.restart.pkl"))
    _run(scene, params, killed)
    log = open(os.path.join(killed, "run.log")).read()
    assert "continuing from the restart checkpoint at t = " in log
    assert not glob.glob(os.path.join(killed, "*.restart*"))
    _assert_same_states(whole, killed)
    # the continued run's cost counts the killed segment's CPU seconds too
    fin = [load_state(f) for f in _states(killed).values()]
    assert all(st.meta["cpu_s"] > 0 for st in fin)


@needs_yade
def test_checkpoint_of_other_parameters_or_code_is_not_used(tmp_path, uninterrupted):
    scene = "iso2d"
    params, every = CASES[scene]
    params = dict(params, checkpointEvery=every)
    out = str(tmp_path / "run")
    _kill_after_checkpoint(scene, params, out, nth=1)
    pkl = glob.glob(os.path.join(out, "*.restart.pkl"))[0]
    # damaged record: refused with a note, the run starts from the beginning and ends as a fresh run does
    with open(pkl, "r+b") as fh:
        fh.seek(10)
        fh.write(b"\xff\xff\xff\xff")
    _run(scene, params, out)
    log = open(os.path.join(out, "run.log")).read()
    assert "not used: unreadable" in log and "continuing from" not in log
    _assert_same_states(uninterrupted(scene), out)   # a fresh run's states
    # a checkpoint whose scene file changed is not used either
    out2 = str(tmp_path / "run2")
    _kill_after_checkpoint(scene, params, out2, nth=1)
    yf = glob.glob(os.path.join(out2, "*.restart-*.yade.gz"))[0]
    with open(yf, "ab") as fh:
        fh.write(b"x")
    _run(scene, params, out2)
    assert "is missing or changed; running from the start" in open(os.path.join(out2, "run.log")).read()


def test_checkpoint_every_changes_the_name_only_when_set():
    """checkpointEvery = 0 (default) is left out of the parameters, so names and hashes of runs without
    checkpoints are those they always had; > 0 is a parameter like any other (the run reloads its checkpoints)."""
    sys.path.insert(0, REPO)
    from yadescripts.naming import state_tag
    from yadescripts.params import OMITTED_AT, RUN_DEFAULTS

    assert OMITTED_AT["checkpointEvery"] == RUN_DEFAULTS["checkpointEvery"] == 0.0
    defaults = dict(L=20.0, seed=1, checkpointEvery=0.0)
    assert state_tag("iso2d-L20-seed1", dict(L=20.0, seed=1), defaults, ("L", "seed")) == "iso2d-L20-seed1"
    assert state_tag("iso2d-L20-seed1", dict(L=20.0, seed=1, checkpointEvery=5.0), defaults,
                     ("L", "seed")).startswith("iso2d-L20-seed1-p")


class Thing:
    """A stage part with a random generator and a history (module level: pickled by reference)."""

    def __init__(self):
        self.rng = np.random.default_rng(3)
        self.hist = [1.5, 2.5]


class FakeBody:
    """Stands for a YADE object (its module is YADE's wrapper)."""


FakeBody.__module__ = "yade.wrapper"


def test_stage_state_pickles_by_path_and_refuses_yade_objects():
    sys.path.insert(0, REPO)
    from yadescripts import restart

    def make(x):
        return x + 1

    fresh = dict(thing=Thing(), factory=make, n=0)
    old = dict(thing=Thing(), factory=lambda x: x - 1, n=7)
    old["thing"].rng.random(5)
    old["thing"].hist.append(3.5)
    data = restart.dump_state(old, dict(walls=[old["thing"]]))
    got, extra = restart.load_state(data, fresh, dict(walls=[]))
    assert got["n"] == 7 and got["thing"].hist == [1.5, 2.5, 3.5]
    assert extra["walls"][0] is got["thing"]                       # identity kept within one checkpoint
    assert got["factory"] is make                                  # functions come from the rebuilt stage
    assert got["thing"].rng.random() == old["thing"].rng.random()  # the generator continues where it was

    with pytest.raises(ValueError, match=r"stage\['thing'\]\.body"):
        bad = dict(thing=Thing())
        bad["thing"].body = FakeBody()
        restart.dump_state(bad, {})


@needs_yade
@pytest.mark.slow   # the default run's carried-checkpoint test kills the same campaign and continues it too
def test_campaign_job_killed_with_its_node_continues_from_its_checkpoint(tmp_path, uninterrupted):
    """A campaign killed (driver, worker and YADE: SIGKILL to the process group, as a walltime or a node
    failure does) while a long job runs: the rerun continues that job from its checkpoint and its state equals
    an uninterrupted run's, array for array."""
    from conftest import campaign_ledger

    out = tmp_path / "camp"
    cmd, env = _campaign_cmd(tmp_path, out)
    _kill_campaign_after_checkpoint(cmd, env, tmp_path, out)
    r = subprocess.run(cmd, cwd=str(tmp_path), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    (row,) = campaign_ledger(out).values()
    assert row["status"] == "done" and row["message"].startswith("[iso2d] continuing from the restart checkpoint")
    jobdir = out / "states" / row["job"]
    assert not glob.glob(str(jobdir / "*.restart*"))
    _assert_same_states(uninterrupted("iso2d"), str(jobdir))


def _campaign_cmd(tmp_path, out):
    """(command, env) of a one-job campaign of the iso2d case with checkpoints, into ``out``."""
    params, every = CASES["iso2d"]
    params = dict(params, checkpointEvery=every)
    table = tmp_path / "long.table"
    table.write_text(" ".join(params) + "\n" + " ".join(repr(v).replace(" ", "") for v in params.values()) + "\n")
    env = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return (["/usr/bin/python3", "-m", "granperc.campaign", "run", str(table),
             os.path.join(REPO, "scenarios", "iso2d.py"), "-o", str(out), "--workers", "1", "--no-analysis"], env)


def _kill_campaign_after_checkpoint(cmd, env, cwd, out, nth=2, timeout=120):
    """Start campaign ``cmd`` and SIGKILL its whole process group (driver, worker, YADE: a walltime or a node
    failure) once its job's nth checkpoint exists."""
    proc = subprocess.Popen(cmd, cwd=str(cwd), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        t0, seen = time.time(), set()
        while time.time() - t0 < timeout and proc.poll() is None:
            seen.update(glob.glob(str(out / "states" / "*" / "*.restart-*.yade.gz")))
            if len(seen) >= nth and glob.glob(str(out / "states" / "*" / "*.restart.pkl")):
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the campaign ended before the job's checkpoint"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _cli(*args, env):
    return subprocess.run(["/usr/bin/python3", "-m", "granperc.campaign", *map(str, args)], env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=120)


@needs_yade
def test_checkpoints_carried_to_a_fresh_campaign_directory_continue_bit_identical(tmp_path, uninterrupted):
    """A session's end on a machine whose disk is not kept: the campaign is killed after its job's second
    checkpoint, `campaign checkpoints save` copies the checkpoint out and the campaign directory is deleted; a
    new campaign directory at the same path gets it back (`checkpoints restore`) and its run continues the job
    from there to the uninterrupted run's state, array for array. A carried copy with one changed byte is not
    restored; once the job is done, `save` removes its carried copy."""
    import json
    import shutil
    from conftest import campaign_ledger

    out1, carry = tmp_path / "camp1", tmp_path / "carry"
    cmd, env = _campaign_cmd(tmp_path, out1)
    _kill_campaign_after_checkpoint(cmd, env, tmp_path, out1)
    r = _cli("checkpoints", "save", out1, carry, env=env)
    assert r.returncode == 0 and "1 job checkpoint(s) saved, 0 unchanged" in r.stdout, r.stdout + r.stderr
    (jid,) = os.listdir(carry)
    man = json.load(open(carry / jid / "carry.json"))
    pkl = [n for n in man["files"] if n.endswith(".restart.pkl")]
    gz = [n for n in man["files"] if n.endswith(".yade.gz")]
    assert man["job"] == jid and len(pkl) == 1 and len(gz) == 1 and gz[0].endswith(f".restart-{man['step']}.yade.gz")
    assert man["params"]["checkpointEvery"] == repr(CASES["iso2d"][1])
    assert "0 job checkpoint(s) saved, 1 unchanged" in _cli("checkpoints", "save", out1, carry, env=env).stdout
    shutil.rmtree(out1)

    bad = tmp_path / "carry-bad"
    shutil.copytree(carry, bad)
    f = bad / jid / gz[0]
    data = bytearray(f.read_bytes())
    data[len(data) // 2] ^= 1
    f.write_bytes(bytes(data))
    r = _cli("checkpoints", "restore", bad, tmp_path / "camp-bad", env=env)
    assert r.returncode == 0 and "0 job checkpoint(s) restored" in r.stdout and "not used" in r.stderr, r.stderr
    assert not glob.glob(str(tmp_path / "camp-bad" / "states" / "*" / "*.restart*"))
    assert "no such directory" in _cli("checkpoints", "restore", tmp_path / "none", tmp_path / "x", env=env).stderr

    out2 = out1   # the same checkout path on a fresh machine (a checkpoint's parameters include its outdir)
    assert "1 job checkpoint(s) restored" in _cli("checkpoints", "restore", carry, out2, env=env).stdout
    r = subprocess.run(cmd, cwd=str(tmp_path), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    (row,) = campaign_ledger(out2).values()
    assert row["job"] == jid and row["status"] == "done"
    assert row["message"].startswith("[iso2d] continuing from the restart checkpoint"), row["message"]
    _assert_same_states(uninterrupted("iso2d"), str(out2 / "states" / jid))
    r = _cli("checkpoints", "save", out2, carry, env=env)
    assert "0 job checkpoint(s) saved, 0 unchanged, 1 of jobs now done removed" in r.stdout, r.stdout + r.stderr
    assert os.listdir(carry) == []
