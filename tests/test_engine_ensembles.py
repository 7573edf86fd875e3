"""Ensembles on the campaign engine: `granperc rgg` / `analyze` with --jobs > 1 run their states as chunked
Dask tasks (granperc.analysis.ensemble.Ensemble.compute, granperc.parallel.map_tasks) with the results of one
process; `granperc rgg` keeps each graph's result in OUT.resume.sqlite and an interrupted run continues."""

import os
import signal
import subprocess
import time

import pytest

from conftest import REPO

PY = "/usr/bin/python3"
ENV = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _default_sigint():
    """In the child before exec: SIGINT to its default, so that the test's SIGINT is a Ctrl-C whatever this
    test process inherited (a harness started with ``&`` from a non-interactive shell ignores SIGINT, and
    an ignored signal stays ignored across exec)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def rgg(*args, cwd, wait=True, timeout=300):
    cmd = [PY, "-m", "granperc.cli", "rgg", *map(str, args)]
    if not wait:
        return subprocess.Popen(cmd, cwd=str(cwd), env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, start_new_session=True,
                                preexec_fn=_default_sigint)
    return subprocess.run(cmd, cwd=str(cwd), env=ENV, capture_output=True, text=True, timeout=timeout)


def same_results(a, b):
    for name in ("rspan.csv", "curves.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_chunk_size():
    from granperc.analysis.ensemble import chunk_size

    assert chunk_size(10, 2) == 1 and chunk_size(10_000, 2) == 64 and chunk_size(800, 2) == 50
    assert chunk_size(1, 100) == 1


def test_rgg_on_two_local_workers_equals_one_process(tmp_path):
    args = ("--size", 14, "--count", 60, "--seed", 3, "--quiet")
    r1 = rgg(*args, "-o", tmp_path / "one", cwd=tmp_path)
    r2 = rgg(*args, "-o", tmp_path / "two", "--jobs", 2, cwd=tmp_path)
    assert r1.returncode == 0 and r2.returncode == 0, r1.stderr + r2.stderr
    same_results(tmp_path / "one", tmp_path / "two")
    assert not list(tmp_path.glob("*.resume.sqlite*"))   # a finished run leaves no store


@pytest.mark.slow   # the default run keeps the campaign's test_interrupted_campaign_resumes
def test_rgg_interrupted_continues_with_the_same_result(tmp_path):
    args = ("--size", 20, "--count", 300, "--seed", 11, "--jobs", 2)
    out = tmp_path / "rgg"
    p = rgg(*args, "-o", out, cwd=tmp_path, wait=False)
    store = tmp_path / "rgg.resume.sqlite"
    t0 = time.time()
    try:
        import sqlite3
        while time.time() - t0 < 120 and p.poll() is None:   # a run that failed is not waited on
            time.sleep(0.1)
            if store.exists():
                try:
                    n = sqlite3.connect(str(store)).execute("SELECT count(*) FROM results").fetchone()[0]
                except sqlite3.OperationalError:
                    continue
                if n >= 40:   # interrupted with 260 of the 300 graphs left (over a second of work at 200 graphs/s)
                    break
        assert p.poll() is None, "finished before it could be interrupted"
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert "the same command again continues" in err and "Traceback" not in err
    assert not out.exists() and store.exists()
    r = rgg(*args, "-o", out, "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "continuing:" in r.stderr and " of 300 graph(s) done earlier" in r.stderr
    assert not store.exists()
    whole = rgg(*args, "-o", tmp_path / "whole", "--quiet", cwd=tmp_path)
    assert whole.returncode == 0, whole.stderr
    same_results(out, tmp_path / "whole")


def test_store_of_other_settings_is_discarded(tmp_path):
    from granperc.campaign.ledger import ResultStore

    s = ResultStore(tmp_path / "x.sqlite", dict(size=10, seeds=[0, 9]))
    s.put([(0, "a", {"status": "ok", "v": 1.5}), (1, "b", {"status": "ok", "v": 2.5})])
    assert ResultStore(tmp_path / "x.sqlite", dict(size=10, seeds=[0, 9])).load(["a", "b"])[1]["v"] == 2.5
    assert ResultStore(tmp_path / "x.sqlite", dict(size=10, seeds=[0, 9])).load(["a", "c"]).keys() == {0}
    other = ResultStore(tmp_path / "x.sqlite", dict(size=12, seeds=[0, 9]))
    assert "2 stored result(s) of other settings discarded" in other.note and other.load(["a", "b"]) == {}


def test_analyze_on_the_engine_equals_one_process(tmp_path):
    """`granperc analyze --jobs 2` (Dask tasks) writes the files `--jobs 1` writes, byte for byte."""
    from granperc.generators.rgg import random_geometric_graph

    paths = [random_geometric_graph(10, seed=s).save(str(tmp_path / f"g{s}.npz")) for s in range(6)]
    outs = []
    for jobs in (1, 2):
        out = tmp_path / f"a{jobs}"
        r = subprocess.run([PY, "-m", "granperc.cli", "analyze", *paths, "-o", str(out), "--jobs", str(jobs),
                            "--quiet", "--L", "10"], cwd=str(tmp_path), env=ENV, capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0, r.stderr
        outs.append(out)
    same_results(*outs)


@pytest.mark.parametrize("bad", ["--cluster=nowhere", "--jobs=0"])
def test_bad_engine_options_one_line(tmp_path, bad):
    r = rgg("--size", 10, "--count", 3, "-o", tmp_path / "x", bad, cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


FAULTS = """
import resource
import numpy as np


def faults():
    a = np.ones(1 << 17)  # 1 MiB
    del a
    r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(50):
        a = np.ones(1 << 17)
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0
"""


def _faults_fn():
    ns = {}
    exec(FAULTS, ns)
    return ns["faults"]


def test_workers_allocate_from_the_heap():
    """Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which turns glibc's dynamic mmap
    threshold off: each 1 MiB array is then a fresh mmap, 256 page faults (measured here in a process
    started that way). The engine's workers (granperc.parallel.WorkerSetup, tune_worker_malloc) take such blocks
    from the heap again, and the variable is gone from their environment (the YADE jobs they start)."""
    from granperc.parallel import close_client, make_cluster

    plain = subprocess.run([PY, "-c", FAULTS + "\nprint(faults())"], env=dict(ENV, MALLOC_TRIM_THRESHOLD_="65536"),
                           capture_output=True, text=True, timeout=120)
    assert int(plain.stdout) > 50 * 200, plain  # the nanny's setting: one mmap per array
    client = make_cluster("local", 1)
    try:
        faults = client.submit(_faults_fn(), pure=False).result(timeout=120)
        env = list(client.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_")).values())
    finally:
        close_client(client)
    assert faults < 50 * 20, faults
    assert env == [None]


class _InterruptAt:
    """A sqlite3 connection that raises KeyboardInterrupt right after (``after``) or instead of running one
    statement: Ctrl-C landing at that point of a transaction (ResultStore.put, Ledger._tx)."""

    def __init__(self, db, sql, after):
        self.db, self.sql, self.after = db, sql, after

    def __getattr__(self, name):
        return getattr(self.db, name)

    def _maybe(self, sql, run):
        if sql.strip().upper().startswith(self.sql):
            if self.after:
                run()
            raise KeyboardInterrupt
        return run()

    def execute(self, sql, *a):
        return self._maybe(sql, lambda: self.db.execute(sql, *a))

    def executemany(self, sql, *a):
        return self._maybe(sql, lambda: self.db.executemany(sql, *a))


@pytest.mark.parametrize("sql, after, kept", [("COMMIT", True, {0, 1}), ("INSERT", False, set()),
                                              ("COMMIT", False, set()), ("BEGIN", False, set())])
def test_an_interrupt_inside_a_stores_put_is_raised_as_it_came(tmp_path, sql, after, kept):
    """Ctrl-C after COMMIT used to surface as 'cannot rollback - no transaction is active' (an internal error,
    exit 1, instead of the interrupt's 130): the interrupt is raised, the chunk is all in or all out, and the
    store takes the next chunk."""
    from granperc.campaign.ledger import ResultStore

    s = ResultStore(tmp_path / "x.sqlite", dict(size=10))
    real = s.db
    s.db = _InterruptAt(real, sql, after)
    with pytest.raises(KeyboardInterrupt):
        s.put([(0, "a", {"v": 1.5}), (1, "b", {"v": 2.5})])
    s.db = real
    assert not real.in_transaction
    assert set(ResultStore(tmp_path / "x.sqlite", dict(size=10)).load(["a", "b", "c"])) == kept
    s.put([(2, "c", {"v": 3.5})])
    assert set(ResultStore(tmp_path / "x.sqlite", dict(size=10)).load(["a", "b", "c"])) == kept | {2}


@pytest.mark.parametrize("sql, after, kept", [("COMMIT", True, True), ("INSERT", False, False)])
def test_an_interrupt_inside_a_ledger_write_is_raised_as_it_came(tmp_path, sql, after, kept):
    """The campaign ledger's transactions (Ledger._tx) under the same Ctrl-C as the store's put."""
    from granperc.campaign.ledger import Ledger

    led = Ledger(tmp_path, create=True)
    real = led.db
    led.db = _InterruptAt(real, sql, after)
    with pytest.raises(KeyboardInterrupt):
        led.set_meta(a=1, b=2)
    led.db = real
    assert not real.in_transaction
    assert (led.meta().get("a") == 1) is kept
    led.set_meta(c=3)
    assert led.meta()["c"] == 3
