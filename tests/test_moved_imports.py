"""The old import paths of moved modules (``granperc._moved.MOVED``): they work, warn, and nothing here uses them.

* A user's script that imports an old path (``from granperc.clusters import SeededClusters``,
  ``from granperc.lammps import read_lammps``, ``granperc.fss`` as an attribute) gets the objects of the
  new path and one :class:`DeprecationWarning` naming the new path, attributed to the script's own line.
* Every entry of ``MOVED`` imports, as the same module object as its new path, with that warning.
* Nothing in the repository imports an old path (``ast``: imports, relative ones resolved, and dotted
  strings such as ``monkeypatch.setattr("granperc.clusters.X", ...)``): the tests run with the
  warnings, and the old paths go in the next release.
"""

import ast
import json
import os
import re
import subprocess
import sys
import textwrap

import pytest

from granperc._moved import MOVED

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCANNED = ("granperc", "yadescripts", "scenarios", "benchmarks", "studies", "scripts", "tests")
SKIP_DIRS = {"__pycache__", "cache", "results"}
THIS = os.path.relpath(os.path.abspath(__file__), REPO)


def _run_script(tmp_path, body):
    """Run ``body`` as the user's script ``tmp_path/user.py``; its warnings come back as a list of dicts."""
    script = tmp_path / "user.py"
    script.write_text(textwrap.dedent("""\
        import json, sys, warnings
        warnings.simplefilter("always")
        _caught = warnings.catch_warnings(record=True)
        _seen = _caught.__enter__()
        warnings.simplefilter("always")
        """) + textwrap.dedent(body) + textwrap.dedent("""\
        _caught.__exit__(None, None, None)
        print("WARNINGS", json.dumps([dict(category=w.category.__name__, message=str(w.message),
                                           filename=w.filename, lineno=w.lineno) for w in _seen]))
        """))
    env = dict(os.environ)
    env["PYTHONPATH"] = REPO + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, "-W", "always", str(script)], cwd=str(tmp_path), env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = [x for x in proc.stdout.splitlines() if x.startswith("WARNINGS ")][-1]
    return str(script), script.read_text().splitlines(), json.loads(line[len("WARNINGS "):])


def _moved_warnings(warns, old):
    return [w for w in warns if w["category"] == "DeprecationWarning" and w["message"].startswith(f"{old} has moved")]


def _line_of(lines, text):
    return next(i for i, x in enumerate(lines, 1) if x.strip().startswith(text))


@pytest.mark.parametrize("old, new, statement, check", [
    ("granperc.clusters", "granperc.analysis.clusters", "from granperc.clusters import SeededClusters",
     "import granperc.analysis.clusters as m; assert SeededClusters is m.SeededClusters"),
    ("granperc.lammps", "granperc.io.lammps", "from granperc.lammps import read_lammps",
     "import granperc.io.lammps as m; assert read_lammps is m.read_lammps"),
    ("granperc.fss", "granperc.stats.fss", "import granperc; fss = granperc.fss",
     "import granperc.stats.fss as m; assert fss is m; assert fss.FiniteSizeScaling is m.FiniteSizeScaling"),
])
def test_a_users_old_import_works_and_warns_at_its_line(tmp_path, old, new, statement, check):
    path, lines, warns = _run_script(tmp_path, f"{statement}\n{check}\n")
    mine = _moved_warnings(warns, old)
    assert len(mine) == 1, warns
    assert new in mine[0]["message"], mine[0]["message"]
    assert mine[0]["filename"] == path, mine[0]  # the user's script, not the import machinery
    assert mine[0]["lineno"] == _line_of(lines, statement), (mine[0], lines)


def test_every_moved_path_is_the_module_at_its_new_path(tmp_path):
    _, _, warns = _run_script(tmp_path, f"""\
        import importlib
        MOVED = {dict(MOVED)!r}
        for old, new in sorted(MOVED.items()):
            new_mod = importlib.import_module(new)
            assert importlib.import_module(old) is new_mod, old
            assert sys.modules[old] is new_mod, old
        """)
    missing = [old for old, new in sorted(MOVED.items())
               if not any(new in w["message"] for w in _moved_warnings(warns, old))]
    assert not missing, "old paths imported without a warning naming the new path: " + ", ".join(missing)


def _files():
    for top in SCANNED:
        for dirpath, dirnames, filenames in os.walk(os.path.join(REPO, top)):
            dirnames[:] = sorted(d for d in dirnames if d not in SKIP_DIRS and not d.startswith("."))
            for fn in sorted(filenames):
                if fn.endswith(".py"):
                    rel = os.path.relpath(os.path.join(dirpath, fn), REPO)
                    if rel != THIS and rel != os.path.join("granperc", "_moved.py"):
                        yield rel


def _package_of(rel):
    """The package a relative import in the file ``rel`` starts from."""
    parts = rel[:-3].split(os.sep)
    return ".".join(parts[:-1])  # for a package's __init__ this is the package itself


_OLD = re.compile(r"^(%s)(\.[A-Za-z_]\w*)*$" % "|".join(re.escape(k) for k in sorted(MOVED, key=len, reverse=True)))


def _old_paths(tree, rel):
    """(line, old path) of every import of a moved module's old path in one parsed file."""
    hits = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = _package_of(rel).split(".")
                base = base[:len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            names = [module] + [f"{module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            names = [node.value]  # importlib.import_module("granperc.x"), monkeypatch.setattr("granperc.x.f", ...)
        for name in names:
            m = _OLD.match(name or "")
            if m:
                hits.append((node.lineno, m.group(1)))
    return sorted(set(hits))


def test_the_scan_sees_old_imports():
    src = ("import granperc.clusters\nfrom granperc.lammps import read_lammps\nfrom granperc import fss\n"
           "from .graph import TripletGraph\nx = 'granperc.kernels.widest_from'\nfrom granperc.io import lammps\n")
    assert _old_paths(ast.parse(src), os.path.join("granperc", "cli.py")) == [
        (1, "granperc.clusters"), (2, "granperc.lammps"), (3, "granperc.fss"), (4, "granperc.graph"),
        (5, "granperc.kernels")]
    assert _old_paths(ast.parse("from .graph import TripletGraph\n"),
                      os.path.join("granperc", "analysis", "percolation.py")) == []


def test_nothing_in_the_repository_imports_an_old_path():
    bad = []
    for rel in _files():
        with open(os.path.join(REPO, rel), encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), filename=rel)
        bad += [f"{rel}:{line}: {old} (now {MOVED[old]})" for line, old in _old_paths(tree, rel)]
    assert not bad, "imports of old paths:\n  " + "\n  ".join(bad)
