"""The old import paths of moved modules and names: they work, warn, and nothing here uses them.

The old module paths are ``granperc._moved.MOVED`` and ``yadescripts.MOVED`` (old -> new module); the
names that moved out of a module that stays are its ``MOVED_NAMES`` (``granperc.campaign.engine``:
name -> (module, name) now).

* A user's script that imports an old path (``from granperc.clusters import SeededClusters``,
  ``from granperc.lammps import read_lammps``, ``granperc.fss`` as an attribute) gets the objects of the
  new path and one :class:`DeprecationWarning` naming the new path, attributed to the script's own line.
* Every entry of the ``MOVED`` tables imports, as the same module object as its new path, with that
  warning.
* Nothing in the repository imports an old path or a moved name from its old module (``ast``: imports,
  relative ones resolved; dotted strings such as ``monkeypatch.setattr("granperc.clusters.X", ...)``;
  ``engine.make_cluster`` and ``setattr(engine, "make_cluster", ...)`` on an imported old module): the
  tests run with the warnings, and the old paths go in the next release.
"""

import ast
import json
import os
import re
import subprocess
import sys
import textwrap

import pytest

import yadescripts
from granperc._moved import MOVED as GRANPERC_MOVED

MOVED = {**GRANPERC_MOVED, **yadescripts.MOVED}
#: modules that keep serving names that moved out of them: module -> {name: (module, name) now}
NAME_HOLDERS = ("granperc.campaign.engine",)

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


def test_every_moved_name_is_the_object_at_its_new_place():
    import importlib
    import warnings

    for holder in NAME_HOLDERS:
        mod = importlib.import_module(holder)
        for name, (module, new) in sorted(mod.MOVED_NAMES.items()):
            with warnings.catch_warnings(record=True) as seen:
                warnings.simplefilter("always")
                obj = getattr(mod, name)
            assert obj is getattr(importlib.import_module(module), new), f"{holder}.{name}"
            assert any(issubclass(w.category, DeprecationWarning) and f"{module}.{new}" in str(w.message)
                       for w in seen), f"{holder}.{name}: no warning naming {module}.{new}"


def _moved_names():
    """{old module: {moved name: its place now}} of :data:`NAME_HOLDERS`."""
    import importlib

    return {h: {n: f"{m}.{new}" for n, (m, new) in importlib.import_module(h).MOVED_NAMES.items()}
            for h in NAME_HOLDERS}


def _files():
    """The repository's Python files to scan (this one, which names the old paths, left out)."""
    for top in SCANNED:
        for dirpath, dirnames, filenames in os.walk(os.path.join(REPO, top)):
            dirnames[:] = sorted(d for d in dirnames if d not in SKIP_DIRS and not d.startswith("."))
            for fn in sorted(filenames):
                if fn.endswith(".py"):
                    rel = os.path.relpath(os.path.join(dirpath, fn), REPO)
                    if rel != THIS:
                        yield rel


def _package_of(rel):
    """The package a relative import in the file ``rel`` starts from."""
    parts = rel[:-3].split(os.sep)
    return ".".join(parts[:-1])  # for a package's __init__ this is the package itself


def _dotted(table):
    return re.compile(r"^(%s)(\.[A-Za-z_]\w*)*$" % "|".join(re.escape(k) for k in sorted(table, key=len, reverse=True)))


def _tables(tree):
    """The nodes of the module's own ``MOVED`` / ``MOVED_NAMES`` tables (they name the old paths)."""
    skip = set()
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(x, ast.Name) and x.id in ("MOVED", "MOVED_NAMES") for x in targets):
                skip.update(id(n) for n in ast.walk(node))
    return skip


def _old_paths(tree, rel, moved=None, names=None):
    """(line, old path, its place now) of every use of an old module path or of a moved name at its old
    place in one parsed file; ``moved``: old module -> new module, ``names``: :func:`_moved_names`."""
    moved = MOVED if moved is None else moved
    names = _moved_names() if names is None else names
    old_module, old_name = _dotted(moved), _dotted([f"{h}.{n}" for h, ns in names.items() for n in ns])
    now = {**moved, **{f"{h}.{n}": new for h, ns in names.items() for n, new in ns.items()}}
    skip = _tables(tree)
    aliases = {}  # a local name bound to a module of ``names``
    hits = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        dotted = []
        if isinstance(node, ast.Import):
            dotted = [a.name for a in node.names]
            aliases.update({a.asname: a.name for a in node.names if a.asname and a.name in names})
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = _package_of(rel).split(".")
                base = base[:len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            dotted = [module] + [f"{module}.{a.name}" for a in node.names]
            aliases.update({a.asname or a.name: f"{module}.{a.name}" for a in node.names
                            if f"{module}.{a.name}" in names})
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            dotted = [node.value]  # importlib.import_module("granperc.x"), monkeypatch.setattr("granperc.x.f", ...)
        for name in dotted:
            for pattern in (old_module, old_name):
                m = pattern.match(name or "")
                if m:
                    hits.append((node.lineno, m.group(1)))
    for node in ast.walk(tree):  # engine.make_cluster, setattr(engine, "make_cluster", ...)
        if id(node) in skip:
            continue
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases:
            if node.attr in names[aliases[node.value.id]]:
                hits.append((node.lineno, f"{aliases[node.value.id]}.{node.attr}"))
        elif isinstance(node, ast.Call) and len(node.args) >= 2 and isinstance(node.args[0], ast.Name):
            arg, attr = node.args[0].id, node.args[1]
            if arg in aliases and isinstance(attr, ast.Constant) and attr.value in names[aliases[arg]]:
                hits.append((node.lineno, f"{aliases[arg]}.{attr.value}"))
    return sorted({(line, old, now[old]) for line, old in hits})


def test_the_scan_sees_old_imports():
    moved = {"granperc.clusters": "granperc.analysis.clusters", "granperc.lammps": "granperc.io.lammps",
             "granperc.fss": "granperc.stats.fss", "granperc.graph": "granperc.analysis.graph",
             "granperc.kernels": "granperc.analysis.kernels"}
    names = {"granperc.campaign.engine": {"make_cluster": "granperc.parallel.make_cluster"}}

    def scan(src, rel=os.path.join("granperc", "cli.py")):
        return [(line, old) for line, old, _ in _old_paths(ast.parse(textwrap.dedent(src)), rel, moved, names)]

    assert scan("""\
        import granperc.clusters
        from granperc.lammps import read_lammps
        from granperc import fss
        from .graph import TripletGraph
        x = 'granperc.kernels.widest_from'
        from granperc.io import lammps
        from granperc.campaign.engine import Campaign, make_cluster
        from granperc.campaign import engine
        engine.make_cluster(); engine.Campaign
        monkeypatch.setattr(engine, "make_cluster", None)
        import granperc.campaign.engine as eng
        eng.make_cluster
        MOVED = {"granperc.fss": "granperc.stats.fss"}
        """) == [(1, "granperc.clusters"), (2, "granperc.lammps"), (3, "granperc.fss"), (4, "granperc.graph"),
                 (5, "granperc.kernels"), (7, "granperc.campaign.engine.make_cluster"),
                 (9, "granperc.campaign.engine.make_cluster"), (10, "granperc.campaign.engine.make_cluster"),
                 (12, "granperc.campaign.engine.make_cluster")]
    assert scan("from .graph import TripletGraph\n", os.path.join("granperc", "analysis", "percolation.py")) == []


def test_nothing_in_the_repository_imports_an_old_path():
    bad = []
    names = _moved_names()
    for rel in _files():
        with open(os.path.join(REPO, rel), encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), filename=rel)
        bad += [f"{rel}:{line}: {old} (now {new})" for line, old, new in _old_paths(tree, rel, names=names)]
    assert not bad, "uses of old paths:\n  " + "\n  ".join(bad)
