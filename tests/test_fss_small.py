"""Finite-size scaling on tiny ensembles: bounded time and memory, degenerate bootstrap resamples.

``granperc fss`` on sizes with a handful of configurations used to loop
forever: a bootstrap resample with zero width warned (log of 0) inside the
``catch_warnings(record=True)`` block of ``cmd_fss``, which re-emitted the
warning into the list it was iterating. These tests run the command as a
subprocess under a time limit and an address-space limit, and check the
explicit handling of degenerate resamples in
:class:`granperc.stats.fss.FiniteSizeScaling`.
"""

import json
import os
import resource
import subprocess
import sys
import time
import warnings

import numpy as np
import pandas as pd
import pytest

from granperc.analysis.ensemble import EnsembleAnalysis
from granperc.stats.ensemble_size import EnsembleSizeWarning, min_configurations, size_warnings
from granperc.errors import GranpercError
from granperc.stats.fss import FiniteSizeScaling
from granperc.generators.rgg import random_geometric_graph
from granperc.generators.synthetic import jammed_packing

PY = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
GRID = np.round(np.arange(0, 1.0001, 0.01), 2)
TIMEOUT_S = 60
MEMORY_BYTES = 3 * 1024 ** 3  # address-space cap of the subprocess (the bug passed 2 GB in 20 s)


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))


def granperc_bounded(*args):
    """Run ``granperc ARGS`` with a time limit and an address-space cap; return (CompletedProcess, seconds)."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
               MPLBACKEND="Agg")
    env.pop("GRANPERC_DEBUG", None)
    t0 = time.perf_counter()
    try:
        p = subprocess.run([PY, "-m", "granperc.cli", *map(str, args)], capture_output=True, text=True,
                           env=env, timeout=TIMEOUT_S, preexec_fn=_limit_memory)
    except subprocess.TimeoutExpired as exc:
        err = (exc.stderr or b"")[-2000:]
        pytest.fail(f"granperc {' '.join(map(str, args))} ran past {TIMEOUT_S} s (stderr tail: {err!r})")
    return p, time.perf_counter() - t0


def check_outcome(p, out):
    """Exit 0 with fss.json, or exit 2 with one 'error:' line; never 1, no traceback, each line once."""
    assert p.returncode in (0, 2), (p.returncode, p.stderr[-3000:])
    assert "Traceback" not in p.stderr and "internal error" not in p.stderr, p.stderr[-3000:]
    assert "MemoryError" not in p.stderr, p.stderr[-3000:]
    lines = p.stderr.splitlines()
    assert len(lines) == len(set(lines)), f"a warning printed more than once:\n{p.stderr[-3000:]}"
    assert len(lines) < 50, p.stderr[-3000:]
    if p.returncode == 0:
        res = json.loads((out / "fss.json").read_text())
        assert not [ln for ln in lines if ": error:" in ln]
        return res
    errors = [ln for ln in lines if ln.startswith("granperc fss: error: ")]
    assert len(errors) == 1, p.stderr
    assert not (out / "fss.json").exists()
    return errors[0]


def write_size_dir(path, L, rspan, curves):
    """An ``rgg``-style output directory (run.json, rspan.csv, curves.csv) without the figures."""
    os.makedirs(path, exist_ok=True)
    with open(os.path.join(path, "run.json"), "w") as fh:
        json.dump({"L": float(L)}, fh)
    rspan.to_csv(os.path.join(path, "rspan.csv"), index=False)
    curves.to_csv(os.path.join(path, "curves.csv"), index=False)
    return path


def write_spans(path, L, spans, S=None):
    """A size directory from per-configuration r_span values (NaN: not percolating) and an S curve."""
    spans = np.asarray(spans, dtype=np.float64)
    rspan = pd.DataFrame({"state": [f"c{i}" for i in range(len(spans))], "axis": "x", "r_span": spans,
                          "note": "", "status": np.where(np.isfinite(spans), "ok", "nonperc")})
    P = np.count_nonzero(spans[None, :] >= GRID[:, None] - 1e-9, axis=1) / float(len(spans))
    curves = pd.DataFrame({"r": GRID, "P": P})
    if S is not None:
        curves["S"] = S
    return write_size_dir(path, L, rspan, curves)


@pytest.fixture(scope="module")
def rgg_ensembles():
    """Real RGG ensembles (8 graphs each, clusters on) at L = 6, 8, 10, 14, 20: {L: EnsembleAnalysis}.

    Below L = 10 the width of r_span grows with L in these graphs (side
    effects), so ``fss`` of those sizes is refused; L = 10, 14, 20 scale.
    """
    out = {}
    for L in (6, 8, 10, 14, 20):
        states = [random_geometric_graph(L, seed=s) for s in range(1, 9)]
        out[L] = EnsembleAnalysis(seed=1, progress=False).compute(states, names=[f"rgg_L{L}_s{s}" for s in
                                                                                 range(1, 9)])
    return out


def rgg_dir(tmp_path, ens, L, count):
    """The first ``count`` graphs of one RGG ensemble, re-analysed, as an output directory."""
    names = [f"rgg_L{L}_s{s}" for s in range(1, count + 1)]
    states = [random_geometric_graph(L, seed=s) for s in range(1, count + 1)]
    e = ens if count == ens.n_states else EnsembleAnalysis(seed=1, progress=False).compute(states, names=names)
    return write_size_dir(str(tmp_path / f"L{L}_n{count}"), L, e.rspan, e.curves)


def test_fss_cli_tiny_rgg_ensembles_finish_bounded(tmp_path, rgg_ensembles):
    """The issue's case: 8, 8 and 3 graphs at L = 10, 14, 20. Finishes in bounded time and memory, warnings once."""
    dirs = [rgg_dir(tmp_path, rgg_ensembles[10], 10, 8), rgg_dir(tmp_path, rgg_ensembles[14], 14, 8),
            rgg_dir(tmp_path, rgg_ensembles[20], 20, 3)]
    out = tmp_path / "fss"
    p, dt = granperc_bounded("fss", *dirs, "-o", out)
    res = check_outcome(p, out)
    assert dt < TIMEOUT_S
    assert isinstance(res, dict), res  # these sizes scale: a result, not a refusal
    lines = p.stderr.splitlines()
    # one 'warning:' line per size below its minimum, and no numpy warning (no log of zero)
    assert sum("configurations, fewer than the minimum" in ln for ln in lines) == 3, p.stderr
    assert "RuntimeWarning" not in p.stderr and "divide by zero" not in p.stderr, p.stderr
    # 3 draws from 3 distinct values are all equal with probability 1/9; other resamples fail the fit
    by = res["n_boot_degenerate_by_reason"]
    assert res["n_boot"] == 1000 and 111 - 35 < by["width_0"] < 111 + 35, by
    assert res["n_boot_degenerate"] == by["width_0"] + by["regression"]
    assert sum("degenerate" in ln for ln in lines) == 1, p.stderr
    assert f"warning: {res['bootstrap_note']}" in p.stderr


@pytest.fixture(scope="module")
def dem_states():
    """Three small jammed 2D packings (DEM-like states with walls)."""
    return [jammed_packing(60, seed=s) for s in range(3)]


def test_fss_cli_mixed_dem_and_rgg_bounded(tmp_path, rgg_ensembles, dem_states):
    """One DEM-like directory with 3 states (recorded as L = 5) plus RGG at L = 14, 20: bounded, warnings once."""
    e = EnsembleAnalysis(seed=1, progress=False).compute(dem_states)
    dem = write_size_dir(str(tmp_path / "dem"), 5, e.rspan, e.curves)
    dirs = [dem, rgg_dir(tmp_path, rgg_ensembles[14], 14, 8), rgg_dir(tmp_path, rgg_ensembles[20], 20, 8)]
    out = tmp_path / "fss"
    p, _ = granperc_bounded("fss", *dirs, "-o", out, "--n-boot", 300)
    check_outcome(p, out)
    assert "RuntimeWarning" not in p.stderr, p.stderr


def test_zero_width_resamples_are_counted_not_logged():
    """Resamples of a size with all-equal r_span are counted in n_boot_degenerate, without a log of 0."""
    rng = np.random.default_rng(5)
    spans = [rng.normal(0.7, 0.1, 40), rng.normal(0.68, 0.06, 40), np.array([0.65, 0.65, 0.70])]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any RuntimeWarning (divide by zero in log) fails the test
        warnings.simplefilter("ignore", EnsembleSizeWarning)
        with pytest.warns(UserWarning, match=r"of 400 bootstrap resamples .*degenerate") as rec:
            f = FiniteSizeScaling(n_boot=400, seed=3).compute([10, 20, 40], spans)
    # all 3 draws equal: P = (2/3)^3 + (1/3)^3 = 1/3 of the resamples
    assert 400 / 3 - 40 < f.n_boot_degenerate < 400 / 3 + 40
    assert len([w for w in rec if "degenerate" in str(w.message)]) == 1
    assert np.all(np.isfinite(f.nu_ci_boot)) and np.all(np.isfinite(f.r_c_ci_boot))
    d = f.to_dict()
    assert d["n_boot_degenerate"] == f.n_boot_degenerate and d["n_boot"] == 400
    assert f"{f.n_boot_degenerate} of 400" in d["bootstrap_note"]


def test_mostly_degenerate_bootstrap_gives_nan_intervals_with_reason():
    """Two configurations per size: a resample is degenerate when any size draws one value twice (7/8)."""
    spans = [np.array([0.60, 0.80]), np.array([0.62, 0.74]), np.array([0.64, 0.70])]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", EnsembleSizeWarning)
        with pytest.warns(UserWarning, match="more than half"):
            f = FiniteSizeScaling(n_boot=200, seed=0).compute([10, 20, 40], spans)
    assert f.n_boot_degenerate > 100
    assert np.all(np.isnan(f.nu_ci_boot)) and np.all(np.isnan(f.r_c_ci_boot))
    assert np.isfinite(f.nu) and np.isfinite(f.r_c)  # the point estimates are still given
    d = f.to_dict()
    assert d["nu_ci_bootstrap"] == [None, None] and "more than half" in d["bootstrap_note"]


def test_zero_sample_width_is_a_clear_error():
    """A size whose configurations all have the same r_span has width 0: GranpercError naming L, no log(0)."""
    rng = np.random.default_rng(1)
    spans = [rng.normal(0.7, 0.1, 20), rng.normal(0.68, 0.06, 20), np.array([0.66, 0.66, 0.66, np.nan])]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", EnsembleSizeWarning)
        with pytest.raises(GranpercError, match=r"L=40.*width.*0") as exc:
            FiniteSizeScaling(n_boot=50).compute([10, 20, 40], spans)
    assert exc.value.size == 40.0  # the CLI names the size's directory with it


def test_zero_sample_width_cli_names_the_directory(tmp_path):
    rng = np.random.default_rng(2)
    dirs = [write_spans(tmp_path / "a", 10, rng.normal(0.7, 0.1, 6)),
            write_spans(tmp_path / "b", 20, rng.normal(0.68, 0.06, 6)),
            write_spans(tmp_path / "c", 40, [0.66, 0.66, 0.66])]
    out = tmp_path / "fss"
    p, _ = granperc_bounded("fss", *dirs, "-o", out)
    err = check_outcome(p, out)
    assert isinstance(err, str) and str(dirs[2]) in err and "width" in err, p.stderr


@pytest.mark.parametrize("delta", [0.0, -0.1, float("nan"), float("inf"), 1e-300, None])
def test_min_configurations_degenerate_widths(delta):
    """A width of 0, negative, NaN, inf or tiny gives the base minimum (no huge number, no error)."""
    base = min_configurations()
    assert min_configurations(delta) == base
    msgs = size_warnings([10], [3], [delta])
    assert len(msgs) == 1 and f"minimum {base} " in msgs[0]


def test_min_configurations_large_width_is_a_plain_integer():
    """A large width gives a large minimum, computed as a number (nothing is allocated from it)."""
    assert min_configurations(1e3) == 10 ** 10
    msgs = size_warnings([10], [3], [1e3])
    assert len(msgs) == 1 and "10000000000" in msgs[0]


def _pool(rgg_ensembles):
    """Per-size r_span values (NaN included) and S curves of the RGG fixture."""
    return {L: (e.r_span_config, e.curves["S"].to_numpy()) for L, e in rgg_ensembles.items()}


def _random_case(rng, pool):
    """2-4 sizes with 1-6 configurations each, drawn from the pool (sometimes with repeats or a NaN)."""
    sizes = sorted(rng.choice(sorted(pool), size=int(rng.integers(2, 5)), replace=False).tolist())
    spans, S = [], []
    for L in sizes:
        values, s = pool[L]
        n = int(rng.integers(1, 7))
        v = rng.choice(values, size=n, replace=bool(rng.random() < 0.4))
        if rng.random() < 0.15:
            v = np.append(v, np.nan)
        spans.append(v)
        S.append(s)
    return sizes, spans, S


def test_fuzz_tiny_ensembles(tmp_path, rgg_ensembles):
    """Random tiny ensembles: a result or a GranpercError in-process, exit 0 or 2 through the CLI; bounded.

    120 cases run FiniteSizeScaling in this process (any other exception or a
    numpy RuntimeWarning fails); 4 of them also go through ``granperc fss``.
    """
    pool = _pool(rgg_ensembles)
    rng = np.random.default_rng(20261214)
    t0 = time.perf_counter()
    outcomes = {"ok": 0, "refused": 0}
    cli_cases = []
    for case in range(120):
        sizes, spans, S = _random_case(rng, pool)
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            try:
                f = FiniteSizeScaling(n_boot=100, seed=case).compute(sizes, spans, r=GRID, S=S)
            except GranpercError as exc:
                msg = str(exc)
                assert "\n" not in msg and msg.startswith("fss"), msg
                outcomes["refused"] += 1
            else:
                outcomes["ok"] += 1
                assert 0 <= f.n_boot_degenerate <= 100
                json.dumps(f.to_dict())  # JSON-ready
                f.collapse_P()
        bad = [str(w.message) for w in rec if not issubclass(w.category, UserWarning)]
        assert not bad, (case, sizes, spans, bad)
        degenerate = [w for w in rec if "degenerate" in str(w.message)]
        assert len(degenerate) <= 1
        if case % 30 == 0:
            cli_cases.append((sizes, spans, S))
    assert outcomes["ok"] and outcomes["refused"], outcomes  # both paths were exercised
    for k, (sizes, spans, S) in enumerate(cli_cases):
        dirs = [write_spans(tmp_path / f"case{k}" / f"L{L}", L, v, s) for L, v, s in zip(sizes, spans, S)]
        out = tmp_path / f"case{k}" / "fss"
        p, _ = granperc_bounded("fss", *dirs, "-o", out, "--n-boot", 200)
        res = check_outcome(p, out)
        if isinstance(res, str):  # a refusal names the input directory
            assert any(str(d) in res for d in dirs), res
    assert time.perf_counter() - t0 < 60
