"""The benchmarks/ layer: no import cycle among its modules, every entry point imports and answers --help,
and the shared module (benchmarks/_common.py) does what the copies it replaced did.

* Import graph: every ``import``/``from ... import`` of every benchmarks/*.py (inside functions too),
  parsed with ``ast`` (nothing is imported), restricted to the benchmarks' own modules (a script imports
  its siblings by their bare names, benchmarks/ being the script directory); it must be acyclic, and the
  sweep and its report share speed_accuracy_config instead of importing each other.
* Entry points: each script with an argparse ``main`` run as ``/usr/bin/python3 benchmarks/X.py --help``
  in a subprocess (exit 0, usage printed); the other modules import in a fresh interpreter.
* _common: the generated-block writer against the two writers it replaced (ensemble_size's marker block,
  rgg_speed's section at the end), the run summary (the scene's JSON when there is one, else the YADE
  log) and its log fallback against the regular expressions the benchmarks used before.
"""

import ast
import json
import os
import re
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH = os.path.join(REPO, "benchmarks")
sys.path.insert(0, BENCH)
import _common  # noqa: E402

PY = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable


def _modules():
    return sorted(fn[:-3] for fn in os.listdir(BENCH) if fn.endswith(".py"))


def import_graph():
    """{benchmarks module: set of benchmarks modules it imports anywhere in its text}."""
    mods = set(_modules())
    graph = {}
    for name in mods:
        with open(os.path.join(BENCH, name + ".py"), encoding="utf-8") as fh:
            tree = ast.parse(fh.read())
        edges = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                edges.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                edges.add(node.module.split(".")[0])
        graph[name] = (edges & mods) - {name}
    return graph


def find_cycle(graph):
    """One cycle (first == last) or None; depth-first search, O(V + E)."""
    state = dict.fromkeys(graph, 0)   # 0 new, 1 on the path, 2 done

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state[nxt] == 1:
                return path[path.index(nxt):] + [nxt]
            if state[nxt] == 0:
                c = visit(nxt, path + [nxt])
                if c:
                    return c
        state[node] = 2
        return None

    for root in sorted(graph):
        if state[root] == 0:
            c = visit(root, [root])
            if c:
                return c
    return None


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_benchmarks_import_graph_is_acyclic():
    g = import_graph()
    cycle = find_cycle(g)
    assert cycle is None, "import cycle among benchmarks/: " + " -> ".join(cycle)
    # the sweep and its report share the config module and do not import each other at module level
    assert "speed_accuracy_config" in g["speed_accuracy"] and "speed_accuracy_config" in g["speed_accuracy_report"]
    assert "speed_accuracy" not in g["speed_accuracy_report"] and "speed_accuracy" not in g["speed_accuracy_config"]
    assert "speed_accuracy_report" not in g["speed_accuracy_config"]
    # one common module, which imports no other benchmark
    assert g["_common"] == set()
    for m in ("analysis", "dem", "ensemble_size", "rgg_speed", "speed_accuracy", "speed_accuracy_config",
              "speed_accuracy_report", "stability_map"):
        assert "_common" in g[m], m


def _scripts_with_argparse():
    out = []
    for name in _modules():
        with open(os.path.join(BENCH, name + ".py"), encoding="utf-8") as fh:
            text = fh.read()
        if "argparse" in text and "def main(" in text and '__name__ == "__main__"' in text:
            out.append(name)
    return out


def test_the_entry_points_are_found():
    assert {"analysis", "dem", "speed_accuracy", "stability_map", "ensemble_size", "rgg_speed",
            "rgg_fss"} <= set(_scripts_with_argparse())


def _env():
    env = dict(os.environ)
    env.pop("GRANPERC_DEM_JOB", None)
    return env


@pytest.mark.parametrize("name", _scripts_with_argparse())
def test_entry_point_help(name):
    p = subprocess.run([PY, os.path.join("benchmarks", name + ".py"), "--help"], cwd=REPO, env=_env(),
                       capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.startswith("usage:") and "--help" in p.stdout


@pytest.mark.parametrize("name", sorted(set(_modules()) - set(_scripts_with_argparse())))
def test_other_modules_import(name):
    p = subprocess.run([PY, "-c", f"import sys; sys.path[:0] = [{BENCH!r}, {REPO!r}]; import {name}"], cwd="/",
                       env=_env(), capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr[-2000:]


def test_speed_accuracy_names_stay_importable_from_the_sweep():
    import speed_accuracy as sa
    import speed_accuracy_config as cfg
    import speed_accuracy_report as rep
    for n in ("POINTS", "REFERENCE", "SNAPSHOTS", "FAST_TABLE_POINT", "FAST_ISO_L20", "FAST_ISO_KN05", "FAST_SHEAR", "R_GRID",
              "RUNS", "CACHE", "point_params", "fast_table_text"):
        assert getattr(sa, n) is getattr(cfg, n), n
    assert set(sa.__all__) <= set(dir(sa))
    # the report's outputs are the report's names (a test points them elsewhere there), not the sweep's
    for n in ("DOC", "FIGDIR", "TABLE_DIR"):
        assert hasattr(rep, n) and not hasattr(sa, n) and not hasattr(cfg, n)


# ----------------------------------------------------------------------------- machine information
def test_machine_information():
    assert isinstance(_common.cpu_model(), str) and _common.cpu_model()
    assert _common.REPO == REPO and _common.BENCH == BENCH
    la = _common.load_average(2)
    assert len(la) == 3 and all(round(x, 2) == x for x in la)
    assert "logical CPUs" in _common.machine_line()
    c = _common.git_commit()
    assert isinstance(c, str)


# ----------------------------------------------------------------------------- generated blocks
def _old_marker_block(text, block, begin, end):
    """studies/ensemble_size_study.py's writer before _common (text of an existing document)."""
    if begin in text and end in text:
        a, b = text.index(begin), text.index(end) + len(end)
        return text[:a] + block + text[b:]
    return text.rstrip("\n") + "\n\n" + block + "\n"


def _old_section(text, section, block):
    """benchmarks/rgg_speed.py's writer before _common."""
    k = text.find(section)
    if k >= 0:
        nxt = text.find("\n## ", k + len(section))
        rest = text[nxt + 1:] if nxt >= 0 else ""
        text = text[:k].rstrip("\n") + "\n\n" + rest
    return text.rstrip("\n") + "\n\n" + block


B, E = "<!-- results:begin (x) -->", "<!-- results:end -->"


@pytest.mark.parametrize("text", ["# T\n\nprose\n", f"# T\n\n{B}\nold\n{E}\n\nafter\n", f"# T\n{B}\nold", ""])
def test_marker_block_as_before(text):
    block = f"{B}\n\nnew numbers\n\n{E}"
    assert _common.replace_block(text, block, B, E) == _old_marker_block(text, block, B, E)


@pytest.mark.parametrize("text", ["# T\n\nprose\n", "# T\n\n## S\n\nold\n\n## Later\n\nkept\n",
                                  "# T\n\n## S\n\nold\n", "# T\n\n## S\nold\n\n\n"])
def test_section_at_the_end_as_before(text):
    block = "## S\n\nnew numbers\n\n"
    assert _common.replace_block(text, block, "## S") == _old_section(text, "## S", block)


def test_write_block_missing_document(tmp_path):
    p = str(tmp_path / "doc.md")
    assert _common.write_block(p, "## S\n\nx\n", "## S") is False and not os.path.exists(p)
    assert _common.write_block(p, f"{B}\nx\n{E}", B, E, new="# Ensemble size\n\n") is True
    assert open(p).read() == f"# Ensemble size\n\n{B}\nx\n{E}\n"
    _common.write_block(p, f"{B}\ny\n{E}", B, E, new="# Ensemble size\n\n")
    assert open(p).read() == f"# Ensemble size\n\n{B}\ny\n{E}\n"


# ----------------------------------------------------------------------------- run summaries
def _log():
    """A YADE log as the iso2d scene writes it (progress lines of yadescripts.progress_lines), with a failure."""
    from yadescripts import progress_lines as progress
    lines = ["[iso2d] N = 103 grains, L0 = 12.00, dt = 1e-3",
             progress.line("iso2d", "ramp", 10.0, 1000, 2.5e-3, stress=1.2, overlap=0.0123, inertial_i=1e-3),
             progress.line("iso2d", "hold", 940.0, 94000, 1.25e-9, stress=2.45, overlap=0.0301, inertial_i=1e-4),
             "[iso2d] snapshot at KE(all) < 1e-07: t = 950, KE/grain = 9e-08, KE/bearing grain = 1e-9",
             progress.line("iso2d", "hold", 1140.0, 114000, 4.5e-10, stress=2.45, overlap=0.0299),
             "granperc: FAILED: not converged: KE/grain = 1e-3",
             "granperc: error: second line"]
    return "\n".join(lines) + "\n"


def test_log_fallback_reads_what_the_old_regular_expressions_read():
    text = _log()
    s = _common.state_summary(None, log_text=text)
    num = r"([-+0-9.eE]+|nan|inf)"
    # speed_accuracy._hold_ke before: the 'hold' progress lines
    old_hold = [(float(m.group(1)), float(m.group(2))) for m in re.finditer(
        r"\] hold\s+t=\s*([0-9.eE+-]+)\s+step=\s*\d+\s+KE/grain=\s*([0-9.eE+-]+)", text)]
    assert [(p["t"], p["ke"]) for p in s["progress"] if p["stage"] == "hold"] == old_hold and len(old_hold) == 2
    # speed_accuracy._failure_of before
    m = re.search(r"granperc: (FAILED|error): (.*)", text)
    assert (s["status"], s["message"]) == ("failed", m.group(2).strip())
    # stability_map before: progress maxima and the last reported step
    ke = [float(x) for x in re.findall(r"KE/grain=\s*" + num, text)]
    ov = [float(x) for x in re.findall(r"max overlap=\s*" + num, text)]
    steps = re.findall(r"step=\s*(\d+)", text)
    assert max(p["ke"] for p in s["progress"] if p["ke"] is not None) == max(ke)
    assert max(p["max_overlap"] for p in s["progress"] if p["max_overlap"] is not None) == max(ov)
    assert [p["step"] for p in s["progress"]][-1] == int(steps[-1])
    import stability_map as sm
    assert sm.progress_maxima(text) == (max(ke), max(ov))


def test_state_summary_prefers_the_scenes_json(tmp_path):
    state = str(tmp_path / "iso2d-L10-seed1.npz")
    log = tmp_path / "job.log"
    log.write_text(_log())
    assert _common.state_summary(state, log=str(log))["status"] == "failed"        # no JSON yet: the log
    assert _common.state_summary(state, log=str(tmp_path / "none.log")) == {}      # neither
    summ = dict(scene="iso2d", params={"L": 10.0}, steps=120000, time=1200.0, cpu_s=12.5, wall_s=13.0,
                n_bodies=150, n_grains=103, status="ok",
                progress=[dict(stage="hold", t=1000.0, step=100000, ke=1e-9, max_overlap=0.01)])
    with open(_common.summary_path(state), "w") as fh:
        json.dump(summ, fh)
    assert _common.summary_path(state) == str(tmp_path / "iso2d-L10-seed1.summary.json")
    got = _common.state_summary(state, log=str(log))
    # the JSON wins, but the log's progress reports, which run past the state (iso2d's hold), replace
    # the shorter list written with the state
    assert {k: v for k, v in got.items() if k != "progress"} == {k: v for k, v in summ.items() if k != "progress"}
    assert got["progress"] == _common.log_summary(_log())["progress"] and len(got["progress"]) > 1
    assert _common.state_summary(state) == summ                                        # no log: the JSON alone
    assert _common.run_summaries(str(tmp_path)) == [(_common.summary_path(state), summ)]
    # a status 'ok' summary tells of no failure: the log still does (a run that failed after this state)
    assert _common.run_failure(str(tmp_path), log=str(log)) == ("failed", "not converged: KE/grain = 1e-3")
    # the scenes' own statuses of written states ('final', 'partial', 'snapshot') are no failures
    for status in ("final", "partial", "snapshot"):
        with open(_common.summary_path(state), "w") as fh:
            json.dump(dict(summ, status=status), fh)
        assert _common.run_failure(str(tmp_path), log_text="") is None
    bad = dict(summ, status="refused", message="iso2d: bad parameter")
    with open(str(tmp_path / "iso2d-L10-seed1-x.summary.json"), "w") as fh:
        json.dump(bad, fh)
    assert _common.run_failure(str(tmp_path), log=str(log)) == ("refused", "iso2d: bad parameter")
    assert _common.run_failure(str(tmp_path / "empty")) is None


def test_summary_keys_are_the_ones_read():
    assert set(_common.SUMMARY_KEYS) == {"status", "message", "progress"}
