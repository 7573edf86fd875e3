"""Slurm: the single-node cluster of ``scripts/slurm_local.sh`` and dask-jobqueue's SLURMCluster on it.

The session fixture ``slurm`` starts a one-node Slurm on this machine (slurm-wlm and munge from
Debian, installed if missing; munged, slurmctld and slurmd run as root without systemd) and stops
it at the end unless it was already running. It needs root: without it the tests are skipped. In CI
(`bash .ci/run`, as root) the cluster is already up, so nothing is skipped there; a start that fails
as root is a failed test, not a skip.
"""

import os
import re
import shutil
import socket
import subprocess

import time

import pytest

from conftest import REPO, YADE, campaign_ledger, campaign_table, needs_yade

SCRIPT = os.path.join(REPO, "scripts", "slurm_local.sh")
PY = "/usr/bin/python3"  # the interpreter granperc and YADE are installed into


def _sh(*args, timeout=300):
    return subprocess.run(["bash", SCRIPT, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="session")
def slurm():
    """A running single-node Slurm; yields its node name."""
    if os.geteuid() != 0:
        pytest.skip("the single-node Slurm (scripts/slurm_local.sh) needs root: it installs slurm-wlm "
                    "and munge and runs munged, slurmctld and slurmd as root")
    if shutil.which("apt-get") is None and shutil.which("slurmctld") is None:
        pytest.skip("no slurmctld and no apt-get to install slurm-wlm (scripts/slurm_local.sh is for Debian)")
    was_running = _sh("status", timeout=60).returncode == 0
    p = _sh("start")
    assert p.returncode == 0, "scripts/slurm_local.sh start failed:\n" + p.stdout + p.stderr
    node = subprocess.run(["sinfo", "-h", "-o", "%n"], capture_output=True, text=True,
                          timeout=30).stdout.split()[0]
    yield node
    if not was_running:
        p = _sh("stop", timeout=120)
        assert p.returncode == 0, p.stdout + p.stderr


def _job_state(jobid):
    out = subprocess.run(["scontrol", "show", "job", str(jobid)], capture_output=True, text=True,
                         timeout=30).stdout
    m = re.search(r"JobState=(\S+)", out)
    return m.group(1) if m else None


def _wait_job(jobid, timeout=90):
    """Wait until the job leaves PENDING/RUNNING/COMPLETING; return its final state."""
    t0 = time.time()
    while True:
        st = _job_state(jobid)
        if st not in ("PENDING", "CONFIGURING", "RUNNING", "COMPLETING"):
            return st
        if time.time() - t0 > timeout:
            subprocess.run(["scancel", str(jobid)], timeout=30)
            pytest.fail(f"Slurm job {jobid} still {st} after {timeout} s")
        time.sleep(0.5)


def test_slurm_local_status_and_idempotent_start(slurm):
    """`start` on a running cluster does nothing; `status` says running and lists the partition."""
    p = _sh("start", timeout=60)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "already running" in p.stdout, p.stdout
    s = _sh("status", timeout=60)
    assert s.returncode == 0 and "running" in s.stdout and "debug" in s.stdout, s.stdout + s.stderr
    conf = open("/etc/slurm/slurm.conf").read()
    for line in ("ProctrackType=proctrack/linuxproc", "TaskPlugin=task/none",
                 "AccountingStorageType=accounting_storage/none", "PartitionName=debug"):
        assert line in conf


def test_sbatch_trivial_job_writes_its_job_id(slurm, tmp_path):
    """sbatch --wrap runs on the node; its output file holds its own SLURM_JOB_ID and the host."""
    out = tmp_path / "job-%j.out"
    p = subprocess.run(["sbatch", "--parsable", "-J", "granperc-test", "-o", str(out), "-t", "00:02:00",
                        "--wrap", 'echo "JOB=$SLURM_JOB_ID"; echo "HOST=$(hostname -s)"'],
                       capture_output=True, text=True, timeout=60, cwd=str(tmp_path))
    assert p.returncode == 0, p.stdout + p.stderr
    jobid = int(p.stdout.strip().split(";")[0])
    assert _wait_job(jobid) == "COMPLETED"
    path = tmp_path / f"job-{jobid}.out"
    for _ in range(50):  # the output file is flushed by slurmstepd as the job completes
        if path.exists() and "HOST=" in path.read_text():
            break
        time.sleep(0.1)
    text = path.read_text()
    assert f"JOB={jobid}" in text, text
    assert f"HOST={slurm}" in text, text


def _slurm_cluster(tmp_path, **kw):
    from dask_jobqueue import SLURMCluster
    opts = dict(cores=1, memory="1GB", processes=1, walltime="00:05:00", queue="debug",
                python=PY, interface="lo", local_directory=str(tmp_path / "dask"),
                log_directory=str(tmp_path / "logs"),
                scheduler_options={"dashboard_address": ":0"},  # on the scheduler's host (lo)
                worker_extra_args=["--no-dashboard"])
    opts.update(kw)
    return SLURMCluster(**opts)


def _where_fn():
    """A function for client.run: a local one, so cloudpickle sends it by value (the workers cannot
    import this test module)."""
    def where():
        import os
        import socket
        import sys
        import granperc
        return (os.environ.get("SLURM_JOB_ID"), socket.gethostname(), sys.executable,
                os.path.dirname(os.path.dirname(os.path.realpath(granperc.__file__))))
    return where


def _job_ids_in_queue():
    out = subprocess.run(["squeue", "-h", "-o", "%i"], capture_output=True, text=True, timeout=30).stdout
    return set(out.split())


def test_dask_jobqueue_slurmcluster_two_workers(slurm, tmp_path):
    """dask-jobqueue's SLURMCluster scales to 2 workers, each a Slurm job running /usr/bin/python3 with
    granperc importable; closing the cluster cancels the jobs."""
    pytest.importorskip("dask_jobqueue", reason="dask-jobqueue missing: run `bash install.sh`")
    from dask.distributed import Client
    cluster = _slurm_cluster(tmp_path)
    script = cluster.job_script()
    assert "#SBATCH -p debug" in script and "#SBATCH -t 00:05:00" in script, script
    assert script.rstrip().splitlines()[-1].startswith(PY + " -m distributed.cli.dask_worker"), script
    try:
        cluster.scale(2)
        with Client(cluster) as client:
            client.wait_for_workers(2, timeout=180)
            where = client.run(_where_fn())
    finally:
        cluster.close()
    assert len(where) == 2, where
    ids = [w[0] for w in where.values()]
    assert all(i is not None and i.isdigit() for i in ids), where
    assert len(set(ids)) == 2, where  # one Slurm job per worker
    for jobid, host, exe, src in where.values():
        assert host == socket.gethostname()
        assert exe == PY
        assert src == REPO
    t0 = time.time()
    while set(ids) & _job_ids_in_queue() and time.time() - t0 < 60:
        time.sleep(0.5)
    assert not set(ids) & _job_ids_in_queue(), "worker jobs still queued after cluster.close()"


# ---------------------------------------------------------------------------------------------
# the campaign engine (granperc/campaign, issue 10) through Slurm


def _make_cluster():
    try:
        from granperc.parallel import make_cluster
    except ImportError as e:
        pytest.skip(f"granperc.parallel.make_cluster cannot be imported: {e}")
    return make_cluster


#: the single-node cluster: scheduler and workers on 127.0.0.1 only
LOCAL_NET = dict(interface="lo", scheduler_options={"dashboard_address": ":0"},
                 worker_extra_args=["--no-dashboard"])


def _close(client):
    cluster = getattr(client, "cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


def test_make_cluster_slurm(slurm, tmp_path):
    """make_cluster("slurm", 2, queue=..., walltime=..., memory=..., cores_per_job=1) gives a Client whose
    two workers are Slurm jobs."""
    make_cluster = _make_cluster()
    pytest.importorskip("dask_jobqueue", reason="dask-jobqueue missing: run `bash install.sh`")
    client = make_cluster("slurm", 2, queue="debug", walltime="00:05:00", memory="1GB", cores_per_job=1,
                          **LOCAL_NET, local_directory=str(tmp_path / "dask"), log_directory=str(tmp_path / "logs"))
    try:
        client.wait_for_workers(2, timeout=180)
        where = client.run(_where_fn())
        malloc_env = client.run(_malloc_env_fn())
    finally:
        _close(client)
    ids = sorted(w[0] for w in where.values())
    assert len(ids) == 2 and all(i and i.isdigit() for i in ids) and ids[0] != ids[1], where
    # the engine's worker setup ran in the batch jobs' workers too (granperc.parallel.tune_worker_malloc)
    assert list(malloc_env.values()) == [None, None], malloc_env


def _malloc_env_fn():
    """A function for client.run (sent by value): the worker's MALLOC_TRIM_THRESHOLD_."""
    def malloc_env():
        import os
        return os.environ.get("MALLOC_TRIM_THRESHOLD_")
    return malloc_env


# the tiny iso2d job of tests/test_campaign.py (L = 6, 37 grains, about 5 s on one core)
SCENE = os.path.join(REPO, "scenarios", "iso2d.py")


def _state_arrays(outdir, row):
    import json

    import numpy as np
    (st,) = json.loads(row["states"])
    with np.load(os.path.join(str(outdir), st["path"]), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def test_campaign_cli_slurm_options():
    """`granperc campaign run --help` offers --cluster slurm with --queue --account --walltime --memory
    --cores-per-job (issue 10)."""
    r = subprocess.run([PY, "-m", "granperc.campaign", "run", "--help"], capture_output=True, text=True,
                       timeout=60, env=dict(os.environ, PYTHONPATH=REPO))
    assert r.returncode == 0, r.stderr
    missing = [o for o in ("--queue", "--account", "--walltime", "--memory", "--cores-per-job")
               if o not in r.stdout]
    assert not missing, f"granperc campaign run has no {' '.join(missing)}"


def _jobqueue_config(tmp_path):
    """A DASK_CONFIG directory with the jobqueue.yaml a user of this machine would write: workers on the
    loopback interface, no dashboards, Dask's files and the batch-job logs under ``tmp_path``."""
    cfg = tmp_path / "dask-config"
    cfg.mkdir()
    (cfg / "jobqueue.yaml").write_text(
        "jobqueue:\n  slurm:\n    interface: lo\n    worker-extra-args: [--no-dashboard]\n"
        f"    local-directory: {tmp_path / 'dask'}\n    log-directory: {tmp_path / 'dask-logs'}\n"
        "    scheduler-options: {dashboard_address: ':0'}\n")
    return cfg


@pytest.fixture(scope="module")
def cli_campaign_on_slurm(slurm, tmp_path_factory):
    """One `granperc campaign run TABLE SCRIPT -o DIR --cluster slurm --workers 2 --queue --walltime --memory
    --cores-per-job` (docs/cluster.md's command) of the 4 tiny iso2d jobs, the network interface from a
    jobqueue.yaml as a user would set it: (its table, its campaign directory, the CompletedProcess). Run once:
    test_campaign_cli_on_slurm checks the run, test_campaign_on_slurm_matches_local its states."""
    if YADE is None:
        pytest.fail("yade executable not found: run `bash install.sh` first")
    tmp_path = tmp_path_factory.mktemp("slurm-cli")
    cfg = _jobqueue_config(tmp_path)
    table = tmp_path / "iso.table"
    campaign_table(table, (1, 2, 3, 4))
    out = tmp_path / "camp"
    r = subprocess.run([PY, "-m", "granperc.campaign", "run", str(table), SCENE, "-o", str(out), "--cluster", "slurm",
                        "--workers", "2", "--queue", "debug", "--walltime", "00:10:00", "--memory", "1GB",
                        "--cores-per-job", "1", "--no-analysis", "--quiet"],
                       capture_output=True, text=True, timeout=300, cwd=str(tmp_path),
                       env=dict(os.environ, PYTHONPATH=REPO, DASK_CONFIG=str(cfg)))
    return table, out, r


@needs_yade
def test_campaign_cli_on_slurm(cli_campaign_on_slurm):
    """`granperc campaign run ... --cluster slurm --workers 2 ...` runs the 4 jobs as Slurm jobs: each done, each
    with the SLURM_JOB_ID of one of at most 2 batch jobs."""
    table, out, r = cli_campaign_on_slurm
    assert r.returncode == 0, r.stdout + r.stderr
    rows = campaign_ledger(out)
    assert len(rows) == 4 and all(x["status"] == "done" for x in rows.values()), rows
    ids = {x["slurm_job_id"] for x in rows.values()}
    assert all(i and str(i).isdigit() for i in ids) and 1 <= len(ids) <= 2, rows


@needs_yade
def test_campaign_on_slurm_matches_local(cli_campaign_on_slurm, tmp_path):
    """The same 4 jobs on 2 local workers (Campaign.run on make_cluster("local", 2)) and on 2 SLURMCluster
    workers (the command's campaign of :func:`cli_campaign_on_slurm`): the Slurm ledger records each job's
    SLURM_JOB_ID and host, and every saved array is bit-identical to the local run's (same seeds)."""
    make_cluster = _make_cluster()
    pytest.importorskip("dask_jobqueue", reason="dask-jobqueue missing: run `bash install.sh`")

    from granperc.campaign.engine import Campaign

    table, slurm_out, r = cli_campaign_on_slurm
    assert r.returncode == 0, r.stdout + r.stderr
    local_out = tmp_path / "local"
    c = Campaign(str(local_out), [(str(table), SCENE)], analysis=None, progress=False, log=lambda m: None)
    c.prepare()
    client = make_cluster("local", 2)
    try:
        summary = c.run(client)
    finally:
        _close(client)
    assert summary["done"] == 4 and summary["failed"] == 0, summary
    local, slurm_rows = campaign_ledger(local_out), campaign_ledger(slurm_out)
    assert sorted(local) == sorted(slurm_rows) and len(local) == 4  # the same job ids (script + params)
    ids = {r["slurm_job_id"] for r in slurm_rows.values()}
    assert all(i and str(i).isdigit() for i in ids), slurm_rows
    assert 1 <= len(ids) <= 2  # one batch job per worker, 2 workers
    for job, row in slurm_rows.items():
        assert row["status"] == "done" and row["host"] == socket.gethostname(), row
        a, b = _state_arrays(local_out, local[job]), _state_arrays(slurm_out, row)
        assert sorted(a) == sorted(b), job
        for k in a:
            if k == "meta" or a[k].dtype.kind in "US":   # text: paths and timings may differ
                continue
            assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, (job, k)
            assert a[k].tobytes() == b[k].tobytes(), f"{job}: array {k!r} differs between local and Slurm"


def test_make_cluster_pbs_job_script(tmp_path):
    """make_cluster("pbs", ...) writes the PBS script from the same options (no PBS here: its qsub fails
    in the background and only the script is checked)."""
    import contextlib

    make_cluster = _make_cluster()
    pytest.importorskip("dask_jobqueue", reason="dask-jobqueue missing: run `bash install.sh`")
    client = make_cluster("pbs", 4, queue="workq", account="proj", walltime="01:00:00", memory="4GB",
                          cores_per_job=2, local_directory=str(tmp_path / "dask"), log_directory=str(tmp_path / "logs"),
                          **LOCAL_NET)
    try:
        script = client.cluster.job_script()
    finally:
        with contextlib.suppress(Exception):
            _close(client)
    for line in ("#PBS -q workq", "#PBS -A proj", "#PBS -l walltime=01:00:00", "export OMP_NUM_THREADS=1"):
        assert line in script, script
    assert "#PBS -l select=1:ncpus=2:mem=3815MB" in script, script  # 4 GB = 3815 MiB
    assert "--nthreads 1" in script and "--nworkers 2" in script, script  # 2 workers of 1 thread per job


def test_rgg_on_slurm_matches_in_process(slurm, tmp_path):
    """`granperc rgg --cluster slurm --jobs 2`: the graphs (generation and analysis) run as Dask tasks in Slurm
    batch jobs, with the same results as in one process."""
    cfg = _jobqueue_config(tmp_path)
    env = dict(os.environ, PYTHONPATH=REPO, DASK_CONFIG=str(cfg))
    base = [PY, "-m", "granperc.cli", "rgg", "--size", "12", "--count", "40", "--seed", "7", "--quiet"]
    r = subprocess.run(base + ["-o", str(tmp_path / "slurm"), "--cluster", "slurm", "--jobs", "2", "--walltime",
                               "00:10:00", "--memory", "1GB"], capture_output=True, text=True, timeout=300,
                       cwd=str(tmp_path), env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    r1 = subprocess.run(base + ["-o", str(tmp_path / "one")], capture_output=True, text=True, timeout=300,
                        cwd=str(tmp_path), env=env)
    assert r1.returncode == 0, r1.stderr
    for name in ("rspan.csv", "curves.csv"):
        assert (tmp_path / "slurm" / name).read_bytes() == (tmp_path / "one" / name).read_bytes()
    assert list((tmp_path / "dask-logs").glob("*.out")) or list((tmp_path / "dask-logs").glob("*.err"))
