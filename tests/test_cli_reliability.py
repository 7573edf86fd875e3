"""The ``granperc`` command on bad input, reused outputs and concurrent runs (issue 29, items 4, 5, 7, 8, 9).

Each case is one a user met: a wall type given twice, system kinds mixed in
one scaling fit, two ``rgg`` runs into one directory, ``convert`` over a
file that is not its own result, and error messages that printed numpy
warnings, a wrapped-around id or a temporary's name. Bad input must end in
exit 2 with one line naming the file and the problem; nothing is
overwritten that the command did not make with the same settings.
"""

import json
import os
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

from granperc import cli
from granperc.io.lammps import write_lammps
from granperc.state import State, Wall, load_state
from granperc.generators.synthetic import jammed_packing

PY = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")
LIGGGHTS = os.path.join(DATA, "liggghts")
MERCURY = os.path.join(DATA, "mercury")

#: The issue's W: the four walls of a 2D box, atom types 2..5.
W = ["--wall-type", "2=x-", "--wall-type", "3=x+", "--wall-type", "4=y-", "--wall-type", "5=y+"]


def granperc(*args, cwd=None, **kw):
    env = dict(os.environ, OMP_NUM_THREADS="1", MPLBACKEND="Agg")
    return subprocess.run([PY, "-m", "granperc.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300, **kw)


def run_cli(capsys, *argv):
    """granperc in this process: (exit status, stdout, stderr)."""
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(p, *needles):
    """Assert ``p`` (CompletedProcess) ended with exit 2 and a single stderr line holding every needle."""
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert len(lines) == 1, p.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    """A 2D packing in a box of four particle walls, as LAMMPS dumps with the types of W (2 x-, 3 x+, 4 y-, 5 y+)."""
    d = tmp_path_factory.mktemp("box")
    a = jammed_packing(60, seed=1)
    wall = np.where(a.wall < 0, -1, a.wall + 2)  # y- and y+ become walls 2 and 3
    grain = a.wall < 0
    x = a.pos[:, 0]
    wall[grain & (x < np.quantile(x[grain], 0.1))] = 0  # the leftmost grains: wall x-
    wall[grain & (x > np.quantile(x[grain], 0.9))] = 1  # the rightmost: wall x+
    st = State.from_arrays(a.pos, a.radius, a.contacts, a.fn, dim=2, ids=a.ids, wall=wall,
                           walls=[Wall("x-", 0, -1), Wall("x+", 0, 1), Wall("y-", 1, -1), Wall("y+", 1, 1)],
                           box_lo=a.box_lo, box_hi=a.box_hi, perc_axes=(0, 1))
    types = write_lammps(st, d / "atoms.dump", d / "pairs.dump")
    assert types == {2: "x-:x-", 3: "x+:x+", 4: "y-:y-", 5: "y+:y+"}
    return {"dir": d, "state": st, "dumps": [d / "atoms.dump", d / "pairs.dump"]}


# ---------------------------------------------------------------- item 4: a wall type given twice
def test_convert_refuses_a_wall_type_given_twice(box, tmp_path):
    out = tmp_path / "t.npz"
    p = granperc("convert", *box["dumps"], "-o", out, *W, "--wall-type", "2=y-")
    line = one_line_error(p, "--wall-type", "2=x-", "2=y-")
    assert "twice" in line
    assert not out.exists()
    # analyze --format reads the same option: the same refusal, nothing written
    p = granperc("analyze", "--format", "lammps", *box["dumps"], "-o", tmp_path / "an", *W, "--wall-type", "4=x-")
    one_line_error(p, "4=y-", "4=x-")
    assert not (tmp_path / "an").exists()
    # W alone: four walls, none lost; the same spec repeated loses nothing and is taken
    p = granperc("convert", *box["dumps"], "-o", out, *W, "--wall-type", "2=x-", "--quiet")
    assert p.returncode == 0, p.stderr
    assert [(w.axis, w.side) for w in load_state(out).walls] == [(0, -1), (0, 1), (1, -1), (1, 1)]


# ---------------------------------------------------------------- item 5: kinds of system mixed in fss
@pytest.fixture(scope="module")
def size_dirs(tmp_path_factory):
    """Two RGG ensembles (L = 10, 20) and one analysis of packings tagged --L 40, whose fit succeeds."""
    d = tmp_path_factory.mktemp("kinds")
    for L in (10, 20):
        p = granperc("rgg", "--size", L, "--count", 30, "--no-clusters", "-o", d / f"rgg{L}", "--quiet")
        assert p.returncode == 0, p.stderr
    # four packings whose r_span agree closely: the width shrinks with "L", so the fit itself succeeds
    states = [jammed_packing(150, seed=s).save(d / f"p{s}.npz") for s in (4, 9, 10, 11)]
    p = granperc("analyze", *states, "--L", 40, "--no-clusters", "-o", d / "dem", "--quiet")
    assert p.returncode == 0, p.stderr
    return d


def test_fss_refuses_mixing_kinds_of_system(size_dirs, tmp_path, capsys):
    d = size_dirs
    rc, out, err = run_cli(capsys, "fss", d / "rgg10", d / "rgg20", d / "dem", "-o", tmp_path / "f",
                           "--n-boot", 20, "--min-configurations", 0, "--quiet")
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, err
    for name in ("rgg10", "rgg20", "dem"):
        assert str(d / name) in lines[0], lines[0]
    assert "random geometric graphs" in lines[0] and "kinds of system" in lines[0]
    assert not (tmp_path / "f").exists()


def test_fss_refuses_rgg_of_other_densities(size_dirs, tmp_path, capsys):
    """RGGs of another density or mean degree are another system: not fitted with the default ones."""
    d = size_dirs
    p = granperc("rgg", "--size", 14, "--count", 10, "--no-clusters", "--k-mean", 5, "-o", tmp_path / "k5",
                 "--quiet")
    assert p.returncode == 0, p.stderr
    rc, out, err = run_cli(capsys, "fss", d / "rgg10", d / "rgg20", tmp_path / "k5", "-o", tmp_path / "f",
                           "--n-boot", 0, "--min-configurations", 0, "--quiet")
    assert rc == 2 and str(tmp_path / "k5") in err and "k_mean 5" in err, err
    assert len(err.strip().splitlines()) == 1


# ---------------------------------------------------------------- item 7: two rgg runs into one -o
def _store_count(path):
    with sqlite3.connect(path) as db:
        return db.execute("SELECT COUNT(*) FROM results").fetchone()[0]


def test_second_rgg_into_the_same_output_is_refused(tmp_path):
    out = tmp_path / "r"
    store = str(out) + ".resume.sqlite"
    env = dict(os.environ, OMP_NUM_THREADS="1", MPLBACKEND="Agg")
    argv = [PY, "-m", "granperc.cli", "rgg", "--size", "40", "--count", "2000", "--no-clusters", "-o", str(out)]
    first = subprocess.Popen(argv + ["--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        t0 = time.time()
        while time.time() - t0 < 120:  # until the first run has stored a few graphs
            if os.path.exists(store):
                try:
                    if _store_count(store) >= 3:
                        break
                except sqlite3.Error:
                    pass
            assert first.poll() is None, first.communicate()
            time.sleep(0.2)
        n = _store_count(store)
        assert n >= 3
        second = granperc("rgg", "--size", 40, "--count", 10, "--seed", 7, "--no-clusters", "-o", out, "--quiet")
        one_line_error(second, str(out), "another 'granperc rgg'", f"pid {first.pid}")
        assert "discarded" not in second.stderr
        assert _store_count(store) >= n  # the first run's results are still there
        assert first.poll() is None
    finally:
        first.kill()
        first.communicate(timeout=120)
    n = _store_count(store)
    # the lock went with the killed run: its command again continues from the store the second left alone
    rerun = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = rerun.stderr.readline()
    finally:
        rerun.kill()
        rerun.communicate(timeout=120)
    assert f"continuing: {n} of 2000 graph(s) done earlier" in line, line
    again = granperc("rgg", "--size", 40, "--count", 10, "--seed", 7, "--no-clusters", "-o", out, "--quiet")
    assert again.returncode == 0, again.stderr
    assert json.load(open(out / "run.json"))["n_states"] == 10
    assert not os.path.exists(store) and not [f for f in os.listdir(tmp_path) if f.endswith(".lock")]


def test_rgg_lock_of_a_dead_run_does_not_block(tmp_path, capsys):
    """A lock file left by a run killed with SIGKILL is no obstacle: the kernel released its lock."""
    out = tmp_path / "r"
    holder = subprocess.Popen([PY, "-c", "import sys, time\nfrom granperc.outputs import DirectoryLock\n"
                               "lock = DirectoryLock(sys.argv[1], 'granperc rgg').acquire()\nprint('held', flush=True)\n"
                               "time.sleep(600)\n", str(out)], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    rc, _, err = run_cli(capsys, "rgg", "--size", 8, "--count", 2, "--no-clusters", "-o", out, "--quiet")
    assert rc == 2 and f"pid {holder.pid}" in err, err
    holder.kill()
    holder.wait()
    rc, _, err = run_cli(capsys, "rgg", "--size", 8, "--count", 2, "--no-clusters", "-o", out, "--quiet")
    assert rc == 0, err
    assert (out / "run.json").exists()


# ---------------------------------------------------------------- item 8: convert over a file not its own
def test_convert_does_not_overwrite_a_file_that_is_not_a_state(box, tmp_path):
    target = tmp_path / "t.npz"
    target.write_text("my notes\n")
    p = granperc("convert", *box["dumps"], "-o", target, *W)
    one_line_error(p, str(target), "refusing to overwrite", "not a state")
    assert target.read_text() == "my notes\n"


def test_convert_does_not_overwrite_a_state_of_other_settings(box, tmp_path):
    # a state that no conversion made (a simulation's result): refused
    scene = jammed_packing(40, seed=5).save(tmp_path / "scene.npz")
    before = open(scene, "rb").read()
    p = granperc("convert", *box["dumps"], "-o", scene, *W)
    one_line_error(p, scene, "refusing to overwrite", "not made by 'granperc convert'")
    assert open(scene, "rb").read() == before
    # the same conversion again: replaced (same inputs, same settings)
    out = tmp_path / "c.npz"
    assert granperc("convert", *box["dumps"], "-o", out, *W, "--quiet").returncode == 0
    p = granperc("convert", *box["dumps"], "-o", out, *W, "--quiet")
    assert p.returncode == 0, p.stderr
    # other settings (perc axes) or other inputs: refused, the difference named
    before = open(out, "rb").read()
    p = granperc("convert", *box["dumps"], "-o", out, *W, "--perc-axes", "y")
    one_line_error(p, str(out), "other settings", "perc_axes")
    other = jammed_packing(60, seed=2)
    write_lammps(other, tmp_path / "a2.dump", tmp_path / "p2.dump")
    p = granperc("convert", tmp_path / "a2.dump", tmp_path / "p2.dump", "-o", out, "--wall-type", "2=y-",
                 "--wall-type", "3=y+")
    one_line_error(p, str(out), "other settings", "inputs")
    assert open(out, "rb").read() == before
    # a directory named like a state: refused
    (tmp_path / "d.npz").mkdir()
    one_line_error(granperc("convert", *box["dumps"], "-o", tmp_path / "d.npz", *W), "d.npz", "directory")


# ---------------------------------------------------------------- item 9: messages
def _edit(src, dst, line_no, col, value):
    """Copy of a text file with column ``col`` of line ``line_no`` (0-based) replaced by ``value``."""
    lines = open(src).read().splitlines()
    parts = lines[line_no].split()
    parts[col] = value
    lines[line_no] = " ".join(parts)
    open(dst, "w").write("\n".join(lines) + "\n")
    return dst


LIG = ["--format", "liggghts", "--wall-type", "2=z-", "--wall-type", "3=z+"]


@pytest.mark.parametrize("which, col, value, needles", [
    ("atoms", 0, "1e30", ["bad.dump", "id", "1e+30"]),  # an atom id beyond any integer type
    ("atoms", 1, "1e30", ["bad.dump", "type", "1e+30"]),  # was taken (as type -2^63, a grain)
    ("atoms", 2, "inf", ["bad.dump", "non-finite"]),  # a position of inf
    ("atoms", 4, "inf", ["bad.dump", "non-finite"]),
    ("pairs", 6, "1e30", ["bad.dump", "id (atom i)", "1e+30"]),
    ("pairs", 7, "-1e30", ["bad.dump", "id (atom j)", "-1e+30"]),
])
def test_liggghts_bad_values_one_line_no_warnings(tmp_path, which, col, value, needles):
    atoms, pairs = os.path.join(LIGGGHTS, "atoms.dump"), os.path.join(LIGGGHTS, "pairs.dump")
    bad = _edit(atoms if which == "atoms" else pairs, tmp_path / "bad.dump", 9, col, value)
    files = (bad, pairs) if which == "atoms" else (atoms, bad)
    p = granperc("convert", *files, "-o", tmp_path / "s.npz", *LIG)
    line = one_line_error(p, *needles)
    assert "Warning" not in p.stderr and "9223372036854775808" not in line
    assert not (tmp_path / "s.npz").exists()


@pytest.mark.parametrize("col, value, needles", [
    (1, "1e30", ["m.fstat", "column i", "1e+30"]),
    (2, "inf", ["m.fstat", "column j", "inf"]),  # was taken: a wall index of -2^63
    (9, "inf", ["m.fstat", "non-finite"]),
])
def test_mercury_bad_values_one_line_no_warnings(tmp_path, col, value, needles):
    data = tmp_path / "m.data"
    data.write_text(open(os.path.join(MERCURY, "hand2d.data")).read())
    _edit(os.path.join(MERCURY, "hand2d.fstat"), tmp_path / "m.fstat", 3, col, value)
    p = granperc("convert", data, tmp_path / "m.fstat", "-o", tmp_path / "s.npz", "--wall-type=-1=floor:y-",
                 "--wall-type=-2=lid:y+")
    line = one_line_error(p, *needles)
    assert "Warning" not in p.stderr and "9223372036854775808" not in line


def test_output_under_a_file_is_named(box, tmp_path, capsys):
    (tmp_path / "af").write_text("a file\n")
    state = box["state"].save(tmp_path / "s.npz")
    for argv in (("export", state, "--format", "csv", "-o", tmp_path / "af" / "sub"),
                 ("analyze", state, "--no-clusters", "-o", tmp_path / "af" / "sub"),
                 ("convert", *box["dumps"], *W, "-o", tmp_path / "af" / "t.npz"),
                 ("demo", "-o", tmp_path / "af" / "sub")):
        rc, out, err = run_cli(capsys, *argv)
        assert rc == 2 and len(err.strip().splitlines()) == 1, (argv, err)
        assert f"{tmp_path / 'af'} is a file, not a directory" in err, (argv, err)
        assert "File exists" not in err and "does not exist" not in err


def test_convert_to_an_unwritable_place_names_the_target(box, tmp_path):
    if not os.path.isdir("/proc/self"):
        pytest.skip("needs /proc")
    p = granperc("convert", *box["dumps"], "-o", "/proc/t.npz", *W)
    line = one_line_error(p, "/proc/t.npz")
    assert ".tmp-" not in line and "Errno" not in line
