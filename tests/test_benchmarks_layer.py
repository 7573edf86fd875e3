"""The benchmarks/ and studies/ layers: no import cycle among their modules, no benchmark importing a study,
every entry point imports and answers --help, and the library pieces they share (machine facts, generated
blocks, run summaries) do what the copies they replaced did.

* Import graph: every ``import``/``from ... import`` of every benchmarks/*.py and studies/*.py (inside
  functions too), parsed with ``ast`` (nothing is imported), restricted to the scripts' own modules (a
  script imports its siblings by their bare names, its directory being the script directory); it must be
  acyclic, no benchmark imports a study, and the sweep and its report share speed_accuracy_config instead
  of importing each other.
* Entry points: each script with an argparse ``main`` run as ``/usr/bin/python3 DIR/X.py --help`` in a
  subprocess (exit 0, usage printed); the other modules import in a fresh interpreter.
* The library pieces: :func:`granperc.outputs.replace_block` against the two writers it replaced
  (ensemble_size's marker block, rgg_speed's section at the end), the run summary of
  :mod:`granperc.campaign.summaries` (the scene's JSON when there is one, else the YADE log) and its log
  fallback against the regular expressions the studies used before.
"""

import ast
import json
import os
import re
import subprocess
import sys

import pytest

from granperc import outputs, provenance
from granperc.campaign import summaries

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH = os.path.join(REPO, "benchmarks")
STUDIES = os.path.join(REPO, "studies")
DIRS = {"benchmarks": BENCH, "studies": STUDIES}
sys.path.insert(0, STUDIES)

PY = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable


def _modules(folder):
    return sorted(fn[:-3] for fn in os.listdir(DIRS[folder]) if fn.endswith(".py"))


def import_graph(folder):
    """{module of ``folder``: set of its sibling modules (and, as ``studies.X``, the studies) it imports
    anywhere in its text}."""
    mods = set(_modules(folder))
    studies = set(_modules("studies"))
    graph = {}
    for name in mods:
        with open(os.path.join(DIRS[folder], name + ".py"), encoding="utf-8") as fh:
            tree = ast.parse(fh.read())
        edges = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                edges.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                edges.add(node.module.split(".")[0])
        graph[name] = (edges & mods) - {name}
        if folder != "studies":
            graph[name] |= {"studies." + m for m in edges & (studies | {"studies"})}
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


@pytest.mark.parametrize("folder", sorted(DIRS))
def test_import_graph_is_acyclic(folder):
    g = import_graph(folder)
    cycle = find_cycle({k: {m for m in v if not m.startswith("studies.")} for k, v in g.items()})
    assert cycle is None, f"import cycle among {folder}/: " + " -> ".join(cycle)


def test_no_benchmark_imports_a_study():
    bad = {k: sorted(v) for k, v in import_graph("benchmarks").items() if any(m.startswith("studies.") for m in v)}
    assert not bad, f"benchmarks importing studies: {bad}"


def test_the_sweep_and_its_report_share_the_config():
    g = import_graph("studies")
    assert "speed_accuracy_config" in g["speed_accuracy"] and "speed_accuracy_config" in g["speed_accuracy_report"]
    assert "speed_accuracy" not in g["speed_accuracy_report"] and "speed_accuracy" not in g["speed_accuracy_config"]
    assert "speed_accuracy_report" not in g["speed_accuracy_config"]


def _scripts_with_argparse(folder):
    out = []
    for name in _modules(folder):
        with open(os.path.join(DIRS[folder], name + ".py"), encoding="utf-8") as fh:
            text = fh.read()
        if "argparse" in text and "def main(" in text and '__name__ == "__main__"' in text:
            out.append(name)
    return out


def test_the_entry_points_are_found():
    assert {"analysis_speed", "dem", "rgg_speed", "rgg_fss", "export_speed", "campaign_overhead"} <= set(_scripts_with_argparse("benchmarks"))
    assert {"speed_accuracy", "stability_map", "ensemble_size_study", "dem_cuts"} <= set(_scripts_with_argparse("studies"))


def _env():
    env = dict(os.environ)
    env.pop("GRANPERC_DEM_JOB", None)
    return env


def _entries(scripts):
    return [(f, n) for f in sorted(DIRS) for n in (_scripts_with_argparse(f) if scripts else
                                                      sorted(set(_modules(f)) - set(_scripts_with_argparse(f))))]


@pytest.mark.parametrize("folder, name", _entries(True))
def test_entry_point_help(folder, name):
    p = subprocess.run([PY, os.path.join(folder, name + ".py"), "--help"], cwd=REPO, env=_env(),
                       capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.startswith("usage:") and "--help" in p.stdout


@pytest.mark.parametrize("folder, name", _entries(False))
def test_other_modules_import(folder, name):
    p = subprocess.run([PY, "-c", f"import sys; sys.path[:0] = [{DIRS[folder]!r}, {REPO!r}]; import {name}"], cwd="/",
                       env=_env(), capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr[-2000:]


def test_speed_accuracy_names_stay_importable_from_the_sweep():
    import speed_accuracy as sa
    import speed_accuracy_config as cfg
    import speed_accuracy_report as rep
    for n in ("POINTS", "REFERENCE", "SNAPSHOTS", "FAST_TABLE_POINT", "FAST_ISO_L20", "FAST_ISO_KN05", "FAST_SHEAR", "R_GRID",
              "RUNS", "CACHE", "point_params", "fast_table_text"):
        assert hasattr(cfg, n), n
    for n in ("POINTS", "SNAPSHOTS", "R_GRID", "RUNS", "CACHE", "point_params"):   # the sweep's own uses
        assert getattr(sa, n) is getattr(cfg, n), n
    # the report's outputs are the report's names (a test points them elsewhere there), not the sweep's
    for n in ("DOC", "FIGDIR", "TABLE_DIR"):
        assert hasattr(rep, n) and not hasattr(sa, n) and not hasattr(cfg, n)


# ----------------------------------------------------------------------------- machine information
def test_machine_information():
    assert isinstance(provenance.cpu_model(), str) and provenance.cpu_model()
    assert provenance.SOURCE_TREE == REPO
    la = provenance.load_average(2)
    assert len(la) == 3 and all(round(x, 2) == x for x in la)
    assert "logical CPUs" in provenance.machine_line()
    c = provenance.git_commit()
    assert isinstance(c, str)
    assert provenance.git_commit(repo=REPO) == c


# ----------------------------------------------------------------------------- generated blocks
def _old_marker_block(text, block, begin, end):
    """studies/ensemble_size_study.py's writer before granperc.outputs.replace_block (text of an existing document)."""
    if begin in text and end in text:
        a, b = text.index(begin), text.index(end) + len(end)
        return text[:a] + block + text[b:]
    return text.rstrip("\n") + "\n\n" + block + "\n"


def _old_section(text, section, block):
    """benchmarks/rgg_speed.py's writer before granperc.outputs.replace_block."""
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
    assert outputs.replace_block(text, block, B, E) == _old_marker_block(text, block, B, E)


@pytest.mark.parametrize("text", ["# T\n\nprose\n", "# T\n\n## S\n\nold\n\n## Later\n\nkept\n",
                                  "# T\n\n## S\n\nold\n", "# T\n\n## S\nold\n\n\n"])
def test_section_at_the_end_as_before(text):
    block = "## S\n\nnew numbers\n\n"
    assert outputs.replace_block(text, block, "## S") == _old_section(text, "## S", block)


def test_write_block_missing_document(tmp_path):
    p = str(tmp_path / "doc.md")
    assert outputs.write_block(p, "## S\n\nx\n", "## S") is False and not os.path.exists(p)
    assert outputs.write_block(p, f"{B}\nx\n{E}", B, E, new="# Ensemble size\n\n") is True
    assert open(p).read() == f"# Ensemble size\n\n{B}\nx\n{E}\n"
    outputs.write_block(p, f"{B}\ny\n{E}", B, E, new="# Ensemble size\n\n")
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
    s = summaries.state_summary(None, log_text=text)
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
    assert summaries.state_summary(state, log=str(log))["status"] == "failed"        # no JSON yet: the log
    assert summaries.state_summary(state, log=str(tmp_path / "none.log")) == {}      # neither
    summ = dict(scene="iso2d", params={"L": 10.0}, steps=120000, time=1200.0, cpu_s=12.5, wall_s=13.0,
                n_bodies=150, n_grains=103, status="ok",
                progress=[dict(stage="hold", t=1000.0, step=100000, ke=1e-9, max_overlap=0.01)])
    with open(summaries.summary_path(state), "w") as fh:
        json.dump(summ, fh)
    assert summaries.summary_path(state) == str(tmp_path / "iso2d-L10-seed1.summary.json")
    got = summaries.state_summary(state, log=str(log))
    # the JSON wins, but the log's progress reports, which run past the state (iso2d's hold), replace
    # the shorter list written with the state
    assert {k: v for k, v in got.items() if k != "progress"} == {k: v for k, v in summ.items() if k != "progress"}
    assert got["progress"] == summaries.log_summary(_log())["progress"] and len(got["progress"]) > 1
    assert summaries.state_summary(state) == summ                                        # no log: the JSON alone
    assert summaries.run_summaries(str(tmp_path)) == [(summaries.summary_path(state), summ)]
    # a status 'ok' summary tells of no failure: the log still does (a run that failed after this state)
    assert summaries.run_failure(str(tmp_path), log=str(log)) == ("failed", "not converged: KE/grain = 1e-3")
    # the scenes' own statuses of written states ('final', 'partial', 'snapshot') are no failures
    for status in ("final", "partial", "snapshot"):
        with open(summaries.summary_path(state), "w") as fh:
            json.dump(dict(summ, status=status), fh)
        assert summaries.run_failure(str(tmp_path), log_text="") is None
    bad = dict(summ, status="refused", message="iso2d: bad parameter")
    with open(str(tmp_path / "iso2d-L10-seed1-x.summary.json"), "w") as fh:
        json.dump(bad, fh)
    assert summaries.run_failure(str(tmp_path), log=str(log)) == ("refused", "iso2d: bad parameter")
    assert summaries.run_failure(str(tmp_path / "empty")) is None


def test_summary_keys_are_the_ones_read():
    assert set(summaries.SUMMARY_KEYS) == {"status", "message", "progress"}


def test_json_records(tmp_path):
    p = str(tmp_path / "r.json")
    assert outputs.read_json(p) is None
    outputs.write_json(p, {"b": 1, "a": [1.5, None]})
    assert open(p).read() == json.dumps({"b": 1, "a": [1.5, None]}, indent=1, sort_keys=True) + "\n"
    assert outputs.read_json(p) == {"a": [1.5, None], "b": 1} and os.listdir(tmp_path) == ["r.json"]
    (tmp_path / "bad.json").write_text("{")
    assert outputs.read_json(str(tmp_path / "bad.json")) is None


def test_json_ready_and_json_lines(tmp_path):
    import numpy as np
    v = {"a": np.array([1.0, np.nan]), "b": np.int64(3), "c": (np.float32(0.5), float("inf")), 4: [True, None]}
    assert outputs.json_ready(v) == {"a": [1.0, None], "b": 3, "c": [0.5, None], "4": [True, None]}
    p = str(tmp_path / "r.jsonl")
    assert outputs.read_jsonl(p) == ([], [])
    with open(p, "w") as fh:
        fh.write('{"a": 1}\n\n{"b": 2}\n{"torn')
    outputs.append_lines(p, ['{"c": 3}'])      # the torn last line is ended first, not glued to the new one
    assert outputs.read_jsonl(p) == ([(1, {"a": 1}), (3, {"b": 2}), (5, {"c": 3})], [4])
    outputs.append_lines(p, [])
    assert open(p).read().endswith('{"torn\n{"c": 3}\n')
