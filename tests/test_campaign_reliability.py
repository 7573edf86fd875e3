"""Campaign reliability (issue 29): one result per system, paths with blanks, a truthful status, refusals that
write nothing, truthful counts, and the demo's progress.

Real YADE jobs on a real Dask LocalCluster, no mocks. Every job is the tiny iso2d row of
``conftest.CAMPAIGN_ROW`` (L = 6 or 7, a few seconds on one core). The command runs as
``python3 -m granperc.campaign`` in a subprocess, so signals hit a real driver.
"""

import json
import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import time

import pandas as pd
import pytest

from conftest import CAMPAIGN_HEADER, CAMPAIGN_ROW, REPO, campaign_ledger as ledger, needs_yade
from conftest import campaign_table, wait_for

SCRIPT = os.path.join(REPO, "scenarios", "iso2d.py")
PY = "/usr/bin/python3"


def campaign(*args, cwd, timeout=300, wait=True):
    """``python3 -m granperc.campaign ARGS`` in ``cwd``: the CompletedProcess, or the Popen with ``wait=False``
    (a new session, so the test can signal its whole process group)."""
    env = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""), MPLBACKEND="Agg")
    cmd = [PY, "-m", "granperc.campaign", *map(str, args)]
    if not wait:
        return subprocess.Popen(cmd, cwd=str(cwd), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, start_new_session=True)
    return subprocess.run(cmd, cwd=str(cwd), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          timeout=timeout)


def analyze(paths, out, cwd):
    """``granperc analyze PATHS -o OUT``."""
    return subprocess.run([PY, "-m", "granperc.cli", "analyze", *map(str, paths), "-o", str(out)], cwd=str(cwd),
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=REPO, MPLBACKEND="Agg"))


def sized_table(path, rows):
    """A table of the tiny iso2d row with (L, seed) per row; returns it as str."""
    head, *vals = CAMPAIGN_ROW.split(" ")
    path.write_text("# tiny iso2d rows of two sizes\n" + CAMPAIGN_HEADER + "\n"
                    + "".join(" ".join([f"{L:.1f}"] + vals).format(seed=s) + "\n" for L, s in rows))
    return str(path)


def states_of(outdir, job):
    """The absolute state paths a ledger row records."""
    return [os.path.join(str(outdir), s["path"]) for s in json.loads(job["states"])]


def one_error_line(r, prog="granperc campaign run"):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"{prog}: error: "), \
        (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stdout + r.stderr
    return lines[0]


# ------------------------------------------------------------------ 1, 9: one result per system
@needs_yade
def test_report_makes_one_result_per_system(tmp_path):
    """Rows of two sizes, one of them edited in place after it ran: the report writes one result per system
    (its own subdirectory, run.json of one L), each equal to 'granperc analyze' on that system's states in
    campaign order; one ensemble of both sizes is refused as analyze refuses it, unless --L names the size;
    the campaign TOML's group_by names how rows group. The rerun after the edit counts only the table's jobs."""
    table = sized_table(tmp_path / "sizes.table", [(6.0, 1), (7.0, 1)])
    out = tmp_path / "camp"
    r = campaign("run", table, SCRIPT, "-o", out, "--workers", 2, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    sized_table(tmp_path / "sizes.table", [(6.0, 1), (6.0, 2)])      # line 4 edited in place: L = 7 -> 6, seed 2
    r = campaign("run", table, SCRIPT, "-o", out, "--workers", 1, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "WARNING: 1 job(s) done earlier" in r.stdout
    summary = next(ln for ln in r.stdout.splitlines() if ln.startswith(f"campaign {out}:"))
    assert ": 2 of 2 job(s) done (1 run now, 1 earlier;" in summary, summary          # item 9: not "3 of 2"
    assert "1 more done earlier from rows no longer in the tables" in summary, summary
    jobs = sorted(ledger(out).values(), key=lambda j: (j["line"], j["job"]))
    assert len(jobs) == 3 and all(j["status"] == "done" for j in jobs)
    by_L = {}
    for j in sorted(jobs, key=lambda j: (j["line"], j["job"])):
        by_L.setdefault(json.loads(j["params"])["L"], []).extend(states_of(out, j))
    assert sorted(by_L) == ["6.0", "7.0"] and len(by_L["6.0"]) == 2 and len(by_L["7.0"]) == 1

    rep = tmp_path / "rep"
    r = campaign("report", out, "-o", rep, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert sorted(os.listdir(rep)) == ["iso2d-L6", "iso2d-L7", "run.json"], r.stdout
    top = json.loads((rep / "run.json").read_text())
    assert [(s["dir"], s["n_states"], s["params"]["L"], s["L"]) for s in top["systems"]] == \
        [("iso2d-L6", 2, "6.0", 6.0), ("iso2d-L7", 1, "7.0", 7.0)]
    assert "seed" not in top["systems"][0]["params"] and top["systems"][0]["params"]["keGrains"] == "'bearing'"
    assert "L" not in top          # not a result of one size: 'granperc fss' refuses it
    for L, name in (("6.0", "iso2d-L6"), ("7.0", "iso2d-L7")):
        run = json.loads((rep / name / "run.json").read_text())
        assert run["L"] == float(L) and run["L_values"] == [float(L)] and run["n_states"] == len(by_L[L])
        assert [i["path"] for i in run["inputs"]] == by_L[L]
        a = analyze(by_L[L], tmp_path / f"ana{L}", tmp_path)
        assert a.returncode == 0, a.stderr
        for f in ("rspan.csv", "curves.csv"):
            pd.testing.assert_frame_equal(pd.read_csv(rep / name / f), pd.read_csv(tmp_path / f"ana{L}" / f))
        assert sorted(os.listdir(rep / name)) == sorted(os.listdir(tmp_path / f"ana{L}"))

    # one ensemble of both sizes: refused as 'granperc analyze' refuses it, nothing written; --L overrides
    line = one_error_line(campaign("report", out, "-o", tmp_path / "one", "--group-by", "", cwd=tmp_path),
                          "granperc campaign report")
    assert "2 different system sizes" in line and "--L" in line, line
    assert not (tmp_path / "one").exists()
    r = campaign("report", out, "-o", tmp_path / "one", "--group-by", "", "--L", 6.5, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    run = json.loads((tmp_path / "one" / "run.json").read_text())
    assert run["L"] == 6.5 and run["n_states"] == 3 and (tmp_path / "one" / "rspan.csv").is_file()

    # the TOML names the grouping: group_by = [] is one ensemble per script (so the report refuses the mix)
    toml = tmp_path / "c.toml"
    toml.write_text(f'outdir = "camp"\nworkers = 1\ngroup_by = []\n[[batch]]\ntable = "sizes.table"\n'
                    f'script = "{SCRIPT}"\n')
    r = campaign("run", toml, cwd=tmp_path)
    assert r.returncode == 0 and "2 done earlier (skipped)" in r.stdout, r.stdout + r.stderr
    line = one_error_line(campaign("report", out, "-o", tmp_path / "two", cwd=tmp_path), "granperc campaign report")
    assert "2 different system sizes" in line, line
    r = campaign("report", out, "-o", tmp_path / "two", "--group-by", "L", cwd=tmp_path)
    assert r.returncode == 0 and sorted(os.listdir(tmp_path / "two")) == ["iso2d-L6", "iso2d-L7", "run.json"]


# ------------------------------------------------------------------ 2: blanks, '#' and ':' in paths
@needs_yade
def test_blanks_and_hashes_in_the_paths(tmp_path):
    """A campaign directory and a script whose paths hold spaces, '#' and ':' (YADE's table reader splits a
    row on blanks and cuts it at '#', YADE_BATCH is split at ':'): the job runs, its state is recorded, the
    report reads it."""
    d = tmp_path / "my runs #1"
    d.mkdir()
    script = d / "iso 2d#a.py"
    shutil.copy(SCRIPT, script)
    table = campaign_table(d / "a table.table", [1])
    out = d / "camp: one #2"
    r = campaign("run", table, script, "-o", out, "--workers", 1, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    (job,) = ledger(out).values()
    assert job["status"] == "done", job["message"]
    (state,) = states_of(out, job)
    assert os.path.isfile(state) and os.path.dirname(state) == str(out / "states" / job["job"])
    r = campaign("report", out, "-o", d / "report 1", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert json.loads((d / "report 1" / "run.json").read_text())["inputs"][0]["path"] == state


# ------------------------------------------------------------------ 3: status of a dead driver, of lost states
def status(out, *extra):
    r = campaign("status", out, *extra, cwd=os.path.dirname(str(out)))
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


@needs_yade
def test_status_names_a_dead_drivers_jobs_interrupted_and_checks_states(tmp_path):
    """The ledger records the driver (pid, host); while it lives its jobs are running; after SIGTERM or
    SIGKILL of the driver they are interrupted, not 'running ... since'. A done job whose state was deleted
    is not counted done; one whose state changed in place is found by --verify."""
    table = campaign_table(tmp_path / "iso.table", [1, 2, 3, 4])
    out = tmp_path / "camp"
    args = ("run", table, SCRIPT, "-o", out, "--workers", 1, "--no-analysis")

    def running():
        return [j for j in ledger(out).values() if j["status"] == "running"]

    def n_done():
        return sum(j["status"] == "done" for j in ledger(out).values())

    for sig in (signal.SIGTERM, signal.SIGKILL):
        proc = campaign(*args, cwd=tmp_path, wait=False)
        try:
            k = n_done() if (out / "campaign.sqlite").exists() else 0
            wait_for(lambda: (out / "campaign.sqlite").exists() and n_done() > k and running(), timeout=180,
                     what="a job done and the next one running")
            s = status(out)
            assert "interrupted" not in s, s
            os.kill(proc.pid, sig)                       # the driver alone
            proc.wait(timeout=60)
        finally:
            if proc.poll() is None or sig == signal.SIGKILL:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)  # what the driver left (its workers, their YADE jobs)
                except ProcessLookupError:
                    pass
            proc.communicate(timeout=60)
        assert proc.returncode == (143 if sig == signal.SIGTERM else -9)
        (job,) = running()                               # the ledger still says running ...
        s = status(out)
        assert f"interrupted {job['job']}" in s and f"running {job['job']}" not in s, s   # ... status does not
        assert ", 0 running, 1 interrupted" in s and "driver" in s, s
        db = sqlite3.connect(str(out / "campaign.sqlite"))
        driver = json.loads(db.execute("SELECT value FROM meta WHERE key = 'driver'").fetchone()[0])
        db.close()
        assert driver["pid"] == proc.pid and driver["host"] == socket.gethostname()
        assert bool(driver["ended"]) == (sig == signal.SIGTERM)   # SIGKILL: no end recorded
    done = sorted((j for j in ledger(out).values() if j["status"] == "done"), key=lambda j: j["line"])
    assert len(done) >= 2
    s = status(out)
    assert f": {len(done)} done," in s, s
    lost, changed = states_of(out, done[0])[0], states_of(out, done[1])[0]
    os.remove(lost)
    with open(changed, "r+b") as fh:                    # one byte changed in place: the same size
        fh.seek(200)
        b = fh.read(1)
        fh.seek(200)
        fh.write(bytes([b[0] ^ 0xFF]))
    s = status(out)
    assert f": {len(done) - 1} done," in s and f"{done[0]['job']}" in s and "missing" in s, s
    s = status(out, "--verify")
    assert f": {len(done) - 2} done," in s and f"{done[1]['job']}" in s and "changed" in s, s


# ------------------------------------------------------------------ the lock ends with the run
@needs_yade
def test_a_second_campaign_of_the_directory_runs_in_the_same_process(tmp_path):
    """Campaign.run gives the directory's lock up when it ends: a second Campaign of the same directory in the
    same process (reproduction_dem's re-run when r* moves) runs, while one that holds it refuses others."""
    import fcntl

    from granperc.campaign.engine import Campaign
    from granperc.errors import GranpercError
    from granperc.parallel import close_client, make_cluster
    table = campaign_table(tmp_path / "iso.table", [1])
    out = tmp_path / "camp"
    for k in range(2):
        c = Campaign(str(out), [(table, SCRIPT)])
        c.prepare()
        try:
            summary = c.run(lambda: make_cluster("local", 1))
        finally:
            if c.client is not None:
                close_client(c.client)
        assert summary["done"] == 1 and summary["failed"] == 0, summary
        assert summary["skipped"] == k, summary   # the second run finds the first's job done
        with open(out / "campaign.lock", "a+") as fh:   # free: another open file takes it at once
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    with open(out / "campaign.lock", "a+") as fh:       # held: a run refuses with the holder named
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fh.write(f"pid {os.getpid()} on test\n")
        fh.flush()
        c = Campaign(str(out), [(table, SCRIPT)])
        c.prepare()
        with pytest.raises(GranpercError, match="another 'granperc campaign run' is using it"):
            c.run(lambda: make_cluster("local", 1))


# ------------------------------------------------------------------ 6: refusals write nothing
@pytest.mark.parametrize("case", ["min free", "workers -3", "workers text", "retry text", "group_by text",
                                  "group_by unknown", "cluster number"])
def test_refused_runs_write_nothing(tmp_path, case):
    """Every check before anything is written: one line, exit 2, no campaign directory, nothing printed on
    stdout (no "1 job(s): 1 to run")."""
    table = campaign_table(tmp_path / "iso.table", [1])
    out = tmp_path / "camp"
    toml = {"workers -3": "workers = -3", "workers text": 'workers = "2"', "retry text": 'retry_failed = "yes"',
            "group_by text": 'group_by = "L"', "group_by unknown": 'group_by = ["Lx"]',
            "cluster number": "cluster = 5"}.get(case)
    words = {"min free": "MiB free on its filesystem (needs 1e+08 MiB)", "workers -3": "workers must be",
             "workers text": "workers must be", "retry text": "retry_failed must be true or false",
             "group_by text": "group_by must be a list", "group_by unknown": "'Lx'",
             "cluster number": "cluster must be"}[case]
    if toml is None:
        args = ["run", table, SCRIPT, "-o", out, "--min-free-mb", "100000000"]
    else:
        (tmp_path / "c.toml").write_text(f'outdir = "camp"\n{toml}\n[[batch]]\ntable = "iso.table"\n'
                                         f'script = "{SCRIPT}"\n')
        args = ["run", tmp_path / "c.toml"]
    r = campaign(*args, cwd=tmp_path, timeout=120)
    line = one_error_line(r)
    assert words in line, line
    assert r.stdout == "" and not out.exists()


# ------------------------------------------------------------------ 11: the demo shows its progress
@needs_yade
def test_demo_shows_the_campaigns_progress(tmp_path):
    """scripts/demo.sh (one seed of a small size here) shows the campaign's progress on stderr: plain lines
    when stderr is not a terminal (the 'jobs' bar of granperc.progress)."""
    env = dict(os.environ, DEMO_SEEDS="1", DEMO_L="6", MPLBACKEND="Agg",
               PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run(["bash", os.path.join(REPO, "scripts", "demo.sh"), str(tmp_path / "demo")], env=env,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    bars = [ln for ln in r.stderr.splitlines() if ln.startswith("jobs:")]
    assert bars and "1/1" in bars[-1] and "done 1" in bars[-1], r.stderr
    assert (tmp_path / "demo" / "analysis" / "packing.png").is_file()
