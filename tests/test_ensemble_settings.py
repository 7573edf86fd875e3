"""The analysis settings written once (granperc.analysis.settings), the ensembles' executor, and one analyze way down
(granperc.analysis.analyze_run): the same numbers and files as the command."""

import json
import os

import numpy as np
import pytest

from granperc import cli
from granperc.analysis.analyze_run import AnalyzeRun
from granperc.analysis.ensemble import EnsembleAnalysis, Executor, ForcePercolationEnsemble, PackingEnsemble
from granperc.analysis.settings import DEFAULTS, AnalysisSettings
from granperc.errors import GranpercError
from granperc.generators.rgg import random_geometric_graph


def test_the_defaults_are_those_of_the_command_and_the_constructors():
    import inspect

    d = DEFAULTS.as_dict()
    assert d == dict(r_step=0.01, seed_fraction=0.1, seed=0, clusters=True, spanning_sample=64, weight="fn")
    args = cli.build_parser().parse_args(["analyze", "s.npz", "-o", "x"])
    assert cli._settings(args) == DEFAULTS
    params = inspect.signature(EnsembleAnalysis.__init__).parameters
    for k in ("seed_fraction", "seed", "clusters", "spanning_sample", "weight"):
        assert params[k].default == d[k], k
    rgg = cli.build_parser().parse_args(["rgg", "--size", "6", "--count", "1", "-o", "x"])
    assert cli._settings(rgg) == DEFAULTS
    np.testing.assert_array_equal(DEFAULTS.r_grid(), np.round(np.arange(101) * 0.01, 10))


@pytest.mark.parametrize("given, message", [
    ({"r_step": "x"}, "analysis settings: could not convert string to float: 'x'"),
    ({"r_step": 2}, "analysis settings: r_step must be a number in (0, 1], got 2.0"),
    ({"seed": "a"}, "analysis settings: invalid literal for int() with base 10: 'a'"),
    ({"seed_fraction": 0}, "analysis settings: seed_fraction must lie in (0, 1] or be 'all'"),
    ({"spanning_sample": "x"}, "analysis settings: invalid literal for int() with base 10: 'x'"),
    ({"weight": "q"}, "analysis settings: weight must be fn or dfn"),
    ({"seeds": 1}, "analysis settings: unknown key 'seeds' (known: r_step, seed_fraction, seed, clusters, "
                   "spanning_sample, weight)"),
])
def test_from_mapping_refuses_in_one_line(given, message):
    with pytest.raises(GranpercError) as exc:
        AnalysisSettings.from_mapping(given)
    assert str(exc.value) == message


def test_from_mapping_converts_as_the_command_reads():
    s = AnalysisSettings.from_mapping({"r_step": "0.05", "seed": "3", "seed_fraction": "all", "spanning_sample": 8.0,
                                       "clusters": 0})
    assert s == AnalysisSettings(r_step=0.05, seed=3, seed_fraction="all", spanning_sample=8, clusters=False)
    assert len(s.r_grid()) == 21 and AnalysisSettings.from_mapping(s.as_dict()) == s


def test_executor_and_the_old_keywords():
    ens = EnsembleAnalysis(jobs=3, cluster="local", cluster_options={"memory": "1GB"})
    assert (ens.jobs, ens.cluster, ens.cluster_options) == (3, "local", {"memory": "1GB"})
    ex = Executor(2)
    for e in (EnsembleAnalysis(executor=ex), ForcePercolationEnsemble([0.0, 1.0], executor=ex),
              PackingEnsemble(executor=ex)):
        assert e.executor is ex and e.jobs == 2 and e.cluster is None
    assert not Executor(1).parallel(10) and not Executor(4).parallel(1) and Executor(4).parallel(2)
    assert Executor(1, "local").parallel(1) and Executor(2).chunk(800) == 50
    with pytest.raises(GranpercError, match="jobs: must be >= 1, got 0"):
        EnsembleAnalysis(jobs=0)
    with pytest.raises(GranpercError, match="executor must be a granperc Executor"):
        EnsembleAnalysis(executor=4)
    with pytest.raises(GranpercError, match="--cluster must be local, slurm, pbs"):
        Executor(1, "nowhere").check()


def test_from_settings_equals_the_constructor():
    states = [random_geometric_graph(8, seed=s) for s in range(3)]
    s = AnalysisSettings(r_step=0.05, seed=2, spanning_sample="all")
    a = EnsembleAnalysis.from_settings(s, progress=False).compute(states)
    b = EnsembleAnalysis(r=np.round(np.arange(21) * 0.05, 10), seed=2, spanning_sample="all",
                         progress=False).compute(states)
    assert a.curves.equals(b.curves) and a.rspan.equals(b.rspan)
    with pytest.raises(GranpercError, match=r"--r-step must be a number in \(0, 1\], got 0.0"):
        EnsembleAnalysis.from_settings(AnalysisSettings(r_step=0.0), r_name="--r-step")


def test_analyze_run_writes_what_the_command_writes(tmp_path):
    paths = [random_geometric_graph(8, seed=s).save(str(tmp_path / f"g{s}.npz")) for s in range(3)]
    paths.append(paths[0])
    assert cli.main(["analyze", *paths, "-o", str(tmp_path / "cmd"), "--quiet", "--r-step", "0.05", "--L", "8"]) == 0
    lines = []
    res = AnalyzeRun(paths, AnalysisSettings(r_step=0.05), L=8.0, progress=False).run(
        str(tmp_path / "lib"), warn=lines.append)
    assert res.ensemble.n_used == 4 and res.path == str(tmp_path / "lib") and "P.png" in res.figures
    assert len(lines) == 1 and lines[0].startswith("the same state is given 2 times")
    for name in ("rspan.csv", "curves.csv"):
        assert (tmp_path / "cmd" / name).read_bytes() == (tmp_path / "lib" / name).read_bytes()
    run = json.load(open(tmp_path / "lib" / "run.json"))
    assert run["L"] == 8.0 and run["r_step"] == 0.05 and run["n_states"] == 4
    with pytest.raises(GranpercError, match="no such state file"):
        AnalyzeRun([str(tmp_path / "none.npz")]).run(str(tmp_path / "x"))
    assert not os.path.exists(tmp_path / "x")
