"""`granperc analyze --format F`: other programs' output analysed directly, the same as through convert."""

import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd

from granperc.io.lammps import write_lammps
from granperc.io.liggghts import read_liggghts
from granperc.analysis.percolation import Percolation
from granperc.generators.synthetic import jammed_packing

PY = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "liggghts")


def granperc(*args):
    env = dict(os.environ, OMP_NUM_THREADS="1", MPLBACKEND="Agg")
    return subprocess.run([PY, "-m", "granperc.cli", *map(str, args)], capture_output=True, text=True, env=env,
                          timeout=300)


def test_analyze_liggghts_fixture_directly(tmp_path):
    atoms, pairs = os.path.join(DATA, "atoms.dump"), os.path.join(DATA, "pairs.dump")
    walls = {2: "z-", 3: "z+"}
    p = granperc("analyze", "--format", "liggghts", atoms, pairs, "--wall-type", "2=z-", "--wall-type", "3=z+",
                 "-o", tmp_path / "a", "--no-clusters", "--L", 10)
    assert p.returncode == 0, p.stderr
    rs = pd.read_csv(tmp_path / "a" / "rspan.csv")
    expect = Percolation().compute(read_liggghts(atoms, pairs, wall_types=walls)).r_span_max
    assert rs["state"].tolist() == [atoms] and abs(rs["r_span"].max() - expect) < 1e-12
    assert json.load(open(tmp_path / "a" / "run.json"))["n_used"] == 1


def test_analyze_lammps_pairs_equals_analyze_of_states(tmp_path):
    args, states = [], []
    for seed in (1, 2):
        st = jammed_packing(80, seed=seed)
        states.append(st.save(tmp_path / f"s{seed}.npz"))
        types = write_lammps(st, tmp_path / f"a{seed}.dump", tmp_path / f"c{seed}.dump")
        args += [tmp_path / f"a{seed}.dump", tmp_path / f"c{seed}.dump"]
    walls = [f"--wall-type={t}={spec}" for t, spec in types.items()]
    p = granperc("analyze", "--format", "lammps", *args, *walls, "-o", tmp_path / "lmp", "--no-clusters", "--L", 8)
    assert p.returncode == 0, p.stderr
    q = granperc("analyze", *states, "-o", tmp_path / "npz", "--no-clusters", "--L", 8)
    assert q.returncode == 0, q.stderr
    a = pd.read_csv(tmp_path / "lmp" / "curves.csv")
    b = pd.read_csv(tmp_path / "npz" / "curves.csv")
    np.testing.assert_array_equal(a["P"], b["P"])
    ra = pd.read_csv(tmp_path / "lmp" / "rspan.csv")["r_span"].to_numpy()
    rb = pd.read_csv(tmp_path / "npz" / "rspan.csv")["r_span"].to_numpy()
    np.testing.assert_allclose(ra, rb, rtol=0, atol=1e-12)
    bad = granperc("analyze", "--format", "lammps", *args[:3], *walls, "-o", tmp_path / "odd")
    assert bad.returncode == 2 and "2 files per configuration" in bad.stderr
