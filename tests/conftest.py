"""Shared pytest helpers.

``run_scene`` runs a real YADE scenario (``yade -n -x scenarios/NAME.py``)
with parameters passed exactly as ``yade-batch`` passes them: a one-line
parameter table named by the ``YADE_BATCH=table:line`` environment variable.
"""

import os
import shutil
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
YADE = shutil.which("yade")

#: mark for tests that need the yade executable (installed by `bash install.sh`).
#: They are never skipped in CI: a missing yade is a failed install, so the
#: test fails loudly instead.
needs_yade = pytest.mark.yade


def write_table(path, params):
    """Write a one-line yade-batch table of ``params`` (values as Python literals)."""
    names = list(params)
    with open(path, "w") as f:
        f.write(" ".join(names) + "\n")
        f.write(" ".join(repr(params[n]).replace(" ", "") for n in names) + "\n")
    return f"{path}:2"


def run_yade(script, params=None, cwd=None, timeout=600, table_dir=None, extra_env=None):
    """Run ``yade -n -x script`` with ``params`` through a table; return CompletedProcess.

    stdout and stderr are captured as text (stderr folded into stdout).
    """
    if YADE is None:
        pytest.fail("yade executable not found: run `bash install.sh` first")
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    env["PYTHONPATH"] = REPO + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("YADE_BATCH", None)
    if params:
        table_dir = table_dir or cwd or REPO
        env["YADE_BATCH"] = write_table(os.path.join(table_dir, "params.table"), params)
    if extra_env:
        env.update(extra_env)
    script = os.path.join(REPO, script) if not os.path.isabs(script) else script
    return subprocess.run(
        [YADE, "-n", "-x", "-j1", script], cwd=cwd or REPO, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout,
    )


def run_scene(name, params, tmp_path, timeout=600):
    """Run ``scenarios/NAME.py`` with ``params`` (``outdir`` defaults to tmp_path)."""
    params = dict(params)
    params.setdefault("outdir", str(tmp_path))
    return run_yade(os.path.join("scenarios", name + ".py"), params, cwd=str(tmp_path), timeout=timeout)


@pytest.fixture
def yade_run():
    """The :func:`run_yade` helper, as a fixture."""
    return run_yade


@pytest.fixture
def scene_run():
    """The :func:`run_scene` helper, as a fixture."""
    return run_scene


#: A tiny iso2d row that runs to its final state in a few seconds (campaign tests: local and Slurm).
CAMPAIGN_HEADER = "L tRamp tMax reportDt maxOverlap keStop keGrains seed"
CAMPAIGN_ROW = "6.0 3.0 200.0 2.0 0.05 1e-4 'bearing' {seed}"


def campaign_table(path, seeds):
    """Write a yade-batch table of :data:`CAMPAIGN_ROW` for ``seeds`` at ``path`` (a pathlib.Path); return it as str."""
    path.write_text("# tiny iso2d rows\n" + CAMPAIGN_HEADER + "\n"
                    + "".join(CAMPAIGN_ROW.format(seed=s) + "\n" for s in seeds))
    return str(path)


def campaign_ledger(outdir):
    """The rows of a campaign's ledger table ``jobs`` read straight from DIR/campaign.sqlite: {job: row}."""
    import sqlite3

    db = sqlite3.connect(os.path.join(str(outdir), "campaign.sqlite"))
    db.row_factory = sqlite3.Row
    try:
        return {r["job"]: dict(r) for r in db.execute("SELECT * FROM jobs")}
    finally:
        db.close()


def wait_for(pred, timeout=120, what="condition"):
    """Poll ``pred()`` every 0.2 s until it is true (a ledger being written, sqlite3.OperationalError, counts
    as not yet); AssertionError naming ``what`` after ``timeout`` seconds."""
    import sqlite3
    import time
    t0 = time.time()
    while time.time() - t0 < timeout:
        try:
            if pred():
                return
        except sqlite3.OperationalError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def pip_unreachable(text):
    """Whether pip's output says the package registry could not be reached (the one reason to skip)."""
    t = text.lower()
    return any(s in t for s in ("no matching distribution", "could not find a version", "connection",
                                "temporary failure in name resolution", "network is unreachable",
                                "max retries exceeded", "read timed out", "proxyerror"))


def ovito_venv():
    """OVITO's virtual environment, as install.sh makes it (granperc.render.ovito_venv, ovito at
    granperc.render.OVITO_VERSION), made here once per machine if missing (under a file lock: test files
    may ask for it at once); the test is skipped only when pip cannot reach the package registry. Returns
    the venv's directory."""
    import fcntl
    from granperc import render as R
    venv = R.ovito_venv()
    py = os.path.join(venv, "bin", "python")
    ok = os.path.join(venv, ".granperc-ok")
    os.makedirs(os.path.dirname(venv), exist_ok=True)
    with open(venv + ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (os.path.exists(ok) and os.path.exists(py)):
            if not os.path.exists(py):
                subprocess.run(["/usr/bin/python3", "-m", "venv", venv], check=True, capture_output=True,
                               timeout=300)
            res = subprocess.run([py, "-m", "pip", "install", "-q", "--disable-pip-version-check",
                                  f"ovito=={R.OVITO_VERSION}"], capture_output=True, text=True, timeout=1800)
            if res.returncode != 0:
                text = res.stdout + res.stderr
                if pip_unreachable(text):
                    pytest.skip(f"pip could not reach the package registry to install ovito into {venv}: "
                                f"{text.strip().splitlines()[-1][:200]}")
                pytest.fail(f"pip install ovito into {venv} failed:\n{text[-2000:]}")
            chk = subprocess.run([py, "-c", "import ovito, ovito.io; print(ovito.version)"], capture_output=True,
                                 text=True, timeout=300, env=R._ovito_env())
            assert chk.returncode == 0, chk.stderr
            with open(ok, "w") as fh:
                fh.write(chk.stdout)
    return venv


def small_wall_scene(seed):
    """YADE script lines shared by the stage-runner tests: 40 seeded grains above one particle wall under
    gravity, the model's engines and time step (``cp``, ``rng``, ``ids``, ``W`` defined; nothing run)."""
    return f"""import numpy as np
from yade import O
from yadescripts import packers, walls, stop, guard
from yadescripts.model import ContactParams, engines
cp = ContactParams(kn=2e4, gamma_n=30.0)
rng = np.random.default_rng({int(seed)})
pos = packers.dilute_positions(40, (0.6, 0.6, 0.0), (9.4, 12.0, 0.0), rng, 1.3, 2)
diam = packers.diameters(40, rng)
ids = packers.add_grains(cp, pos, diam, 2)
W = walls.line_wall(cp, "y-", 1, -1, -0.5, 0, -0.5, 10.5)
O.engines = engines(gravity=(0, -1, 0))
O.dt = cp.dt(25.0)
"""


def yade_printed(tmp_path, script, tag, timeout=300):
    """Run the YADE ``script`` text in ``tmp_path`` and return the Python literal it printed after ``TAG ``
    (its last such line); assert that there is one."""
    import ast
    path = tmp_path / f"{tag.lower()}.py"
    path.write_text(script)
    p = run_yade(str(path), cwd=str(tmp_path), timeout=timeout)
    line = [x for x in p.stdout.splitlines() if x.startswith(tag + " ")]
    assert line, p.stdout[-3000:]
    return ast.literal_eval(line[-1][len(tag) + 1:])
