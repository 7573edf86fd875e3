"""The campaign engine (granperc.campaign) with real YADE jobs on a real Dask LocalCluster; no mocks.

Every job is a tiny iso2d compression (L = 6, 37 grains, a 3-time-unit ramp,
KE of the load-bearing grains below 1e-4: about 5 s on one core) that ends
in a final state; the failing job is the stability test's blow-up (dt =
t_coll/1 with dtCheck = 0: exit 3 within a few hundred steps). The command
runs as ``python3 -m granperc.campaign`` (the ``granperc campaign``
subcommand on its own), in a subprocess, so SIGINT and SIGKILL hit a real
driver.
"""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from conftest import CAMPAIGN_HEADER as HEADER, REPO, YADE, campaign_ledger as ledger, needs_yade
from conftest import campaign_table as fast_table, wait_for

from granperc.campaign.table import Row, evaluate, read_table
from granperc.errors import GranpercError


SCRIPT = os.path.join(REPO, "scenarios", "iso2d.py")
FAIL_HEADER = "L tRamp tMax reportDt maxOverlap dtDiv dtCheck maxSteps seed"
FAIL = "6.0 10.0 200.0 2.0 0.05 1.0 0 3000 {seed}"


def _default_sigint():
    """In the child before exec: SIGINT to its default, so that the test's SIGINT is a Ctrl-C whatever this
    test process inherited (a harness started with ``&`` from a non-interactive shell ignores SIGINT, and
    an ignored signal stays ignored across exec)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def campaign(*args, cwd, timeout=240, wait=True):
    env = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = ["/usr/bin/python3", "-m", "granperc.campaign", *map(str, args)]
    if not wait:
        return subprocess.Popen(cmd, cwd=str(cwd), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, start_new_session=True,
                                preexec_fn=_default_sigint)
    return subprocess.run(cmd, cwd=str(cwd), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          timeout=timeout)


def n_done(outdir):
    return sum(r["status"] == "done" for r in ledger(outdir).values())


# ------------------------------------------------------------------ the table reader
TRICKY = """# a table with everything YADE's reader knows
  # an indented comment

L! seed! sigma tag   # trailing comment
6.0 1 2*pi 'a'
= 2 = =        # '=' repeats the previous row
4.0 = sqrt(2) "b"

6.0 1 2*pi 'a'
"""


@needs_yade
def test_table_reader_matches_yade(tmp_path):
    """read_table gives YADE's own TableParamReader rows, and readParamsFromTable the same values."""
    table = tmp_path / "tricky.table"
    table.write_text(TRICKY)
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import json, sys\nfrom yade import utils\nimport yade.params\n"
        f"t = {str(table)!r}\nd = utils.TableParamReader(t).paramDict()\nout = {{}}\n"
        "for line in d:\n"
        "    utils.readParamsFromTable(tableFileLine=f'{t}:{line}', unknownOk=True)\n"
        "    out[line] = dict(raw=d[line], table={k: repr(v) for k, v in vars(yade.params.table).items()})\n"
        "print('JSON' + json.dumps(out))\nsys.stdout.flush()\n")
    r = subprocess.run([YADE, "-n", "-x", "-j1", str(probe)], cwd=str(tmp_path), stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, timeout=120)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("JSON")]
    assert line, r.stdout[-2000:]
    theirs = {int(k): v for k, v in json.loads(line[0][4:]).items()}
    ours = read_table(str(table))
    assert [row.line for row in ours] == sorted(theirs) == [5, 6, 7, 9]
    for row in ours:
        assert row.values == theirs[row.line]["raw"]            # descriptions (with __line=9__) included
        for k, v in row.params.items():
            assert repr(evaluate(v)) == theirs[row.line]["table"][k]
    assert ours[3].description == "L=6.0,seed=1__line=9__"


@needs_yade
def test_a_star_leaves_the_scripts_default(tmp_path):
    """'*' in a campaign row: the job's one-row table leaves the column out, so readParamsFromTable in YADE gives
    the script's default (a '*' written through failed every job: YADE evaluates it)."""
    from granperc.campaign.table import write_row_table
    table = tmp_path / "star.table"
    table.write_text("a b c\n7 * 'x'\n")
    row = read_table(str(table))[0]
    spec = write_row_table(tmp_path / "job.table", row, {"outdir": repr(str(tmp_path))})
    assert (tmp_path / "job.table").read_text().split()[:3] == ["a", "c", "outdir"] and row.params["b"] == "*"
    from granperc.campaign.jobs import job_id
    (tmp_path / "without.table").write_text("a c\n7 'x'\n")
    (tmp_path / "other.table").write_text("a b c\n7 2.5 'x'\n")
    ids = [job_id(str(tmp_path / "s.py"), read_table(str(tmp_path / t))[0])
           for t in ("star.table", "without.table", "other.table")]
    assert ids[0] == ids[1] != ids[2]   # '*' is the job without the column
    probe = tmp_path / "probe.py"
    probe.write_text("import sys\nfrom yade import utils\nimport yade.params\n"
                     f"utils.readParamsFromTable(tableFileLine={spec!r}, a=1, b=2.5, c='y', outdir='.')\n"
                     "t = yade.params.table\nprint('GOT', t.a, t.b, t.c)\nsys.stdout.flush()\n")
    r = subprocess.run([YADE, "-n", "-x", "-j1", str(probe)], cwd=str(tmp_path), stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, timeout=120)
    assert "GOT 7 2.5 x" in r.stdout, r.stdout[-2000:]


@pytest.mark.parametrize("text, words", [
    ("", "empty parameter table"),
    ("a b\n", "a header line and no parameter row"),
    ("a b\n1 2 3\n", ":2: 3 value(s) for the 2 column(s)"),
    ("a b\n= 2\n", "'=' in column 'a' refers to no previous row"),
    ("a b\n1 out/x\n", "column 'b': cannot evaluate 'out/x'"),
    ("a a\n1 2\n", "column 'a' named twice"),
])
def test_table_errors(tmp_path, text, words):
    p = tmp_path / "bad.table"
    p.write_text(text)
    with pytest.raises(GranpercError, match=None) as exc:
        read_table(str(p))
    assert words in str(exc.value)


def test_result_codec_roundtrip():
    import numpy as np

    from granperc.campaign.analysis import decode_result, encode_result

    res = {"status": "ok", "r_span": {0: 0.5, 1: float("nan")}, "notes": {0: "", 1: "x"},
           "percolates": np.array([True, False]), "S": np.array([1.0, np.nan]), "n_grains": np.int64(3),
           "box": [1.0, 2.0], "p_contact": None}
    back = decode_result(json.loads(json.dumps(encode_result(res))))
    assert back["r_span"][0] == 0.5 and np.isnan(back["r_span"][1]) and back["notes"] == {0: "", 1: "x"}
    assert back["percolates"].dtype == bool and back["percolates"].tolist() == [True, False]
    assert np.isnan(back["S"][1]) and back["n_grains"] == 3 and back["p_contact"] is None


# ------------------------------------------------------------------ a 4-job campaign
@needs_yade
def test_local_campaign_ledger_report_resume(tmp_path):
    """4 jobs on 2 workers: ledger rows, states, the report equal to 'granperc analyze'; resume skips, a
    changed state is run again, the TOML form finds the same jobs."""
    import pandas as pd

    table = fast_table(tmp_path / "iso.table", [1, 2, 3, 4])
    out = tmp_path / "camp"
    r = campaign("run", table, SCRIPT, "-o", out, "--workers", 2, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "4 job(s): 4 to run" in r.stdout
    rows = ledger(out)
    assert len(rows) == 4
    rows_by_line = sorted(rows.values(), key=lambda x: x["line"])
    assert [x["line"] for x in rows_by_line] == [3, 4, 5, 6]
    from granperc.provenance import sha1_file
    for x in rows_by_line:
        assert x["status"] == "done" and x["exit_code"] == 0 and x["message"] == "" and x["runs"] == 1
        assert x["cpu_s"] > 0.5 and x["host"] and x["worker"].startswith("tcp://") and x["started"] < x["ended"]
        states = json.loads(x["states"])
        assert len(states) == 1 and states[0]["status"] == "final"
        p = out / states[0]["path"]
        assert p.parent == out / "states" / x["job"] and sha1_file(str(p)) == states[0]["sha1"]
        assert (out / "logs" / (x["job"] + ".log")).is_file()
        assert json.loads(x["params"])["seed"] == str(rows_by_line.index(x) + 1)
    # every state analysed by a task on the workers
    db = sqlite3.connect(str(out / "campaign.sqlite"))
    assert db.execute("SELECT count(*) FROM analysis").fetchone()[0] == 4
    db.close()
    # the report is 'granperc analyze' on the same states
    r = campaign("report", out, "-o", tmp_path / "rep", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "computed here" not in r.stderr
    paths = [str(out / json.loads(x["states"])[0]["path"]) for x in rows_by_line]
    a = subprocess.run(["/usr/bin/python3", "-m", "granperc.cli", "analyze", *paths, "-o", str(tmp_path / "ana")],
                       cwd=str(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=120,
                       env=dict(os.environ, PYTHONPATH=REPO))
    assert a.returncode == 0, a.stderr
    for name in ("rspan.csv", "curves.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "rep" / name), pd.read_csv(tmp_path / "ana" / name))
    assert sorted(os.listdir(tmp_path / "rep")) == sorted(os.listdir(tmp_path / "ana"))
    # status
    s = campaign("status", out, cwd=tmp_path)
    assert s.returncode == 0 and "4 job(s): 4 done, 0 partial, 0 failed, 0 running, 0 pending" in s.stdout
    # resume: a truncated state is not a result; only its job runs again (through the TOML form)
    p3 = out / json.loads(rows_by_line[2]["states"])[0]["path"]
    with open(p3, "r+b") as fh:
        fh.truncate(100)
    toml = tmp_path / "c.toml"
    toml.write_text(f'outdir = "camp"\nworkers = 1\n[[batch]]\ntable = "iso.table"\nscript = {SCRIPT!r}\n'
                    .replace("'", '"'))
    r = campaign("run", toml, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "1 to run, 3 done earlier (skipped), 1 done earlier whose states changed" in r.stdout
    after = ledger(out)
    assert set(after) == set(rows)
    assert [after[x["job"]]["runs"] for x in rows_by_line] == [1, 1, 2, 1]
    assert sha1_file(str(p3)) == json.loads(after[rows_by_line[2]["job"]]["states"])[0]["sha1"]


@needs_yade
def test_an_edited_table_is_named_when_its_old_jobs_stay(tmp_path):
    """A row edited after it ran is a new job; the old job's state stays in the directory's results, and the
    rerun says so, naming the table and the row (a state made with other parameters is never counted
    silently). An unedited table gives no such line."""
    table = fast_table(tmp_path / "iso.table", [1])
    out = tmp_path / "camp"
    r = campaign("run", table, SCRIPT, "-o", out, "--workers", 1, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    r = campaign("run", table, SCRIPT, "-o", out, "--workers", 1, cwd=tmp_path)
    assert r.returncode == 0 and "1 done earlier (skipped)" in r.stdout and "WARNING" not in r.stdout
    old = next(iter(ledger(out).values()))
    fast_table(tmp_path / "iso.table", [2])            # the same line, another seed: an edited row
    r = campaign("run", table, SCRIPT, "-o", out, "--workers", 1, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    line = next(x for x in r.stdout.splitlines() if "WARNING" in x)
    assert f"1 job(s) done earlier from {table} are no longer rows of it" in line
    assert old["description"] in line and str(out) in line
    assert len(ledger(out)) == 2


# ------------------------------------------------------------------ faults
@needs_yade
def test_failed_job_recorded_not_retried(tmp_path):
    """A job that exits 3 (unstable time step) is failed with the guard's line, reported, not rerun."""
    table = tmp_path / "fail.table"
    table.write_text(FAIL_HEADER + "\n" + FAIL.format(seed=1) + "\n")
    out = tmp_path / "camp"
    r = campaign("run", table, SCRIPT, "-o", out, "--workers", 1, "--no-analysis", cwd=tmp_path)
    assert r.returncode == 3, r.stdout + r.stderr
    (row,) = ledger(out).values()
    assert row["status"] == "failed" and row["exit_code"] == 3 and row["runs"] == 1
    assert row["message"].startswith("granperc: FAILED:") and "instability" in row["message"]
    assert row["message"] in r.stderr
    s = campaign("status", out, cwd=tmp_path)
    assert "1 failed" in s.stdout and row["message"] in s.stdout
    r = campaign("run", table, SCRIPT, "-o", out, "--workers", 1, "--no-analysis", cwd=tmp_path)
    assert r.returncode == 3 and "0 to run" in r.stdout and "1 failed earlier (not retried" in r.stdout
    assert ledger(out)[row["job"]]["runs"] == 1


@needs_yade
def test_worker_killed_during_a_job(tmp_path):
    """The worker process running a job is SIGKILLed: Dask runs the job again, the campaign finishes, every
    job is recorded once."""
    table = fast_table(tmp_path / "iso.table", [1, 2])
    out = tmp_path / "camp"
    proc = campaign("run", table, SCRIPT, "-o", out, "--workers", 2, "--no-analysis", cwd=tmp_path, wait=False)
    try:
        markers = out / "running"
        wait_for(lambda: markers.is_dir() and list(markers.glob("*.json")), what="a running job")
        m = json.loads(sorted(markers.glob("*.json"))[0].read_text())
        os.kill(m["pid"], signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, stdout + stderr
    rows = ledger(out)
    assert len(rows) == 2 and all(x["status"] == "done" and x["runs"] == 1 for x in rows.values())
    assert all(x["pid"] != m["pid"] for x in rows.values())


def _signal_after_one_job(tmp_path, seeds, sig, group=False, workers=1):
    """A campaign of ``seeds`` on ``workers`` sent ``sig`` once a job is done, to the driver alone or, with
    ``group``, to its whole process group (workers and YADE jobs too: ``kill -- -PGID``, a batch system's
    walltime): (campaign dir, run arguments, the process, its stdout and stderr)."""
    table = fast_table(tmp_path / "iso.table", seeds)
    out = tmp_path / "camp"
    args = ("run", table, SCRIPT, "-o", out, "--workers", workers, "--no-analysis")
    proc = campaign(*args, cwd=tmp_path, wait=False)
    try:
        wait_for(lambda: (out / "campaign.sqlite").exists() and n_done(out) >= 1, what="one job done")
        if group:
            os.killpg(proc.pid, sig)
        else:
            os.kill(proc.pid, sig)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    return out, args, proc, stdout, stderr


@needs_yade
def test_interrupted_campaign_resumes(tmp_path):
    """SIGINT stops cleanly and the rerun runs only the rest; after SIGKILL the rerun finishes, nothing is
    duplicated and the killed job's leftovers never count."""
    out, args, proc, stdout, stderr = _signal_after_one_job(tmp_path, [1, 2, 3, 4], signal.SIGINT)
    assert proc.returncode == 130, stdout + stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    k = n_done(out)
    assert 1 <= k < 4
    assert all(x["status"] in ("done", "pending", "running") for x in ledger(out).values())
    # the rerun runs only the rest; SIGKILL it after one more job
    proc = campaign(*args, cwd=tmp_path, wait=False)
    try:
        wait_for(lambda: n_done(out) >= k + 1, what="one more job done")
        os.killpg(proc.pid, signal.SIGKILL)      # the driver and its workers, as a node failure would
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    k2 = n_done(out)
    r = campaign(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{4 - k2} to run, {k2} done earlier (skipped)" in r.stdout
    rows = ledger(out)
    assert len(rows) == 4 and all(x["status"] == "done" and x["runs"] == 1 for x in rows.values())
    for x in rows.values():   # only the recorded state in each job's directory
        assert [f for f in os.listdir(out / "states" / x["job"]) if f.endswith(".npz")] == \
            [os.path.basename(json.loads(x["states"])[0]["path"])]


# ------------------------------------------------------------------ bad input: one line, nothing started
@pytest.mark.parametrize("case", ["missing script", "malformed table", "malformed toml", "unwritable dir",
                                  "full dir", "bad cluster"])
def test_bad_input_one_line(tmp_path, case):
    table = fast_table(tmp_path / "iso.table", [1])
    out = tmp_path / "camp"
    args = ["run", table, SCRIPT, "-o", out]
    if case == "missing script":
        args[2], words = str(tmp_path / "nope.py"), "nope.py: no such script"
    elif case == "malformed table":
        (tmp_path / "iso.table").write_text(HEADER + "\n6.0 3.0\n")
        words = "iso.table:2: 2 value(s) for the 8 column(s)"
    elif case == "malformed toml":
        (tmp_path / "c.toml").write_text("[[batch]\ntable = 1\n")
        args, words = ["run", tmp_path / "c.toml", "-o", out], "c.toml: not valid TOML"
    elif case == "unwritable dir":
        (tmp_path / "afile").write_text("x")
        out = tmp_path / "afile" / "camp"
        args[-1], words = out, "cannot write the campaign directory"
    elif case == "full dir":
        args += ["--min-free-mb", "1e12"]
        words = "MiB free on its filesystem (needs 1e+12 MiB)"
    else:
        args += ["--cluster", "condor"]
        words = "--cluster must be local, slurm, pbs or tcp://HOST:PORT, got 'condor'"
    r = campaign(*args, cwd=tmp_path, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("granperc campaign run: error: ") and words in lines[0], r.stderr
    assert not (out / "campaign.sqlite").exists()
    assert not list(tmp_path.rglob("*.log"))


def test_row_type_is_public():
    assert Row("t", 2, {"a": "1"}).params == {"a": "1"} and sys.version_info >= (3, 11)


@needs_yade
def test_sigterm_stops_like_an_interrupt(tmp_path):
    """SIGTERM to `campaign run` (a batch system's walltime, scancel): it stops as on Ctrl-C, one line, exit
    143, no traceback; the done jobs stay done and the rerun runs only the rest, each job once."""
    out, args, proc, stdout, stderr = _signal_after_one_job(tmp_path, [1, 2, 3], signal.SIGTERM)
    assert proc.returncode == 143, stdout + stderr
    assert "terminated (SIGTERM)" in stderr and "Traceback" not in stderr
    k = n_done(out)
    assert 1 <= k < 3
    r = campaign(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{3 - k} to run, {k} done earlier (skipped)" in r.stdout
    assert all(x["status"] == "done" and x["runs"] == 1 for x in ledger(out).values())


def _processes_in(directory):
    """Pids of the processes whose working directory is under ``directory`` (the YADE jobs run in theirs)."""
    d = os.path.realpath(directory)
    out = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            if os.path.realpath(os.readlink(f"/proc/{pid}/cwd")).startswith(d + os.sep):
                out.append(int(pid))
        except OSError:
            pass
    return out


@needs_yade
@pytest.mark.slow   # the default run keeps test_sigterm_stops_like_an_interrupt
def test_sigterm_to_the_whole_process_group(tmp_path):
    """SIGTERM to every process of the campaign at once (``kill -TERM -- -PGID``; Slurm's walltime signals
    the whole job step): exit 143 with one line and no worker's teardown traceback, no job recorded as
    failed by the signal, no YADE job left running; the rerun runs each remaining job once."""
    out, args, proc, stdout, stderr = _signal_after_one_job(tmp_path, [1, 2, 3, 4], signal.SIGTERM, group=True,
                                                            workers=2)
    assert proc.returncode == 143, stdout + stderr
    assert "terminated (SIGTERM)" in stderr and "Traceback" not in stdout + stderr, stdout + stderr
    assert all(x["status"] in ("done", "pending", "running") for x in ledger(out).values())
    wait_for(lambda: not _processes_in(out), what="the YADE jobs gone")
    k = n_done(out)
    r = campaign(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{4 - k} to run, {k} done earlier (skipped)" in r.stdout
    assert all(x["status"] == "done" and x["runs"] == 1 for x in ledger(out).values())


def test_two_local_clusters_side_by_side_start_quietly():
    """A local cluster started while another one (another campaign on the same machine) holds the
    scheduler's default HTTP port 8787 starts without a warning and runs a task: no dashboard, the HTTP
    routes on a free port."""
    import socket
    import warnings

    from granperc.parallel import close_client, make_cluster
    holder = socket.socket()
    try:
        try:
            holder.bind(("0.0.0.0", 8787))
            holder.listen(1)
        except OSError:   # in use already: the case itself
            pass
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            client = make_cluster("local", 1)
        assert [str(w.message) for w in seen if "in use" in str(w.message)] == []
        try:
            assert client.submit(sum, [40, 2]).result() == 42
        finally:
            close_client(client)
    finally:
        holder.close()


# ------------------------------------------------------------------ the modules
def test_engine_serves_the_names_that_moved_with_a_warning():
    """A name of granperc.campaign.engine before the split (make_cluster, analyze_state, System, ...) is the
    object at its new place, with one DeprecationWarning naming it; an unknown name is an AttributeError."""
    import warnings

    import granperc.campaign.engine as engine
    from granperc import parallel
    from granperc.campaign import analysis, systems

    for old, new, obj in (("make_cluster", "granperc.parallel.make_cluster", parallel.make_cluster),
                          ("analyze_state", "granperc.campaign.analysis.state_task", analysis.state_task),
                          ("System", "granperc.campaign.systems.System", systems.System)):
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            assert getattr(engine, old) is obj
        assert [str(w.message).split(";")[0] for w in seen] == [f"granperc.campaign.engine.{old} has moved to {new}"]
        assert seen[0].category is DeprecationWarning
    with pytest.raises(AttributeError):
        engine.no_such_name


def test_importing_the_dask_plumbing_or_the_campaign_imports_no_dask():
    code = ("import sys, granperc.parallel, granperc.campaign.engine, granperc.campaign.command; "
            "print(sorted(m for m in ('dask', 'distributed', 'dask_jobqueue') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                       cwd=REPO, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stderr


def test_check_analysis_settings_reads_the_analysis_settings():
    """The campaign's analysis settings are AnalysisSettings': its defaults, its checks and messages."""
    from granperc.analysis.settings import AnalysisSettings
    from granperc.campaign.analysis import ANALYSIS_DEFAULTS, check_analysis_settings

    assert ANALYSIS_DEFAULTS == AnalysisSettings().as_dict()
    assert check_analysis_settings({"r_step": "0.02", "seed": 3.0}) == dict(ANALYSIS_DEFAULTS, r_step=0.02, seed=3)
    for bad, words in (({"seed_fraction": 2}, "seed_fraction must lie in (0, 1]"), ({"weight": "x"}, "weight"),
                       ({"r_stpe": 0.1}, "unknown key 'r_stpe'")):
        with pytest.raises(GranpercError, match="^analysis settings: ") as e:
            check_analysis_settings(bad)
        assert words in str(e.value)
