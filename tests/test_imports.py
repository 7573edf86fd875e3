"""Import structure: no import cycles, the layers' rules, and light package ``__init__`` files.

* The graph is parsed (``ast``, nothing is imported) from every module of ``granperc`` and
  ``yadescripts``, their subpackages at any depth, and every script of ``benchmarks``, ``studies``,
  ``scenarios`` and ``scripts`` (a script's imports of its sibling scripts included). An edge is an
  import of a known module: relative imports are resolved at any depth, ``from P import sub`` imports
  ``P.sub``, and importing ``P.sub`` also runs ``P``'s ``__init__``. A package that contains the
  importing module is already being imported, so it is an edge only when names that are not its
  submodules are taken from it (``from granperc import State`` inside ``granperc.cli``); an implicit
  import of a package's ``__init__`` by its own submodules is not an edge.
* Three cycle checks: (1) everything, with the imports run when a module is imported (module-level and
  class-body statements, ``if``/``try`` blocks included); (2) the two packages, with every import,
  those inside functions too; (3) everything, with every import.
* The layer rules of docs/design.md, one test each (:data:`FORBIDDEN`): e.g. ``granperc.analysis``
  never imports the campaign, the command line, the exporters or the renderer, and imports
  ``granperc.plot`` only inside functions (the figures of a result directory).
* ``granperc.analysis.stress`` and ``granperc.analysis.packing`` run inside YADE's interpreter (the iso2d
  scene calls ContactStress at export), so they must import and compute with numpy alone: a subprocess
  makes ``import numba`` fail and uses them on a small state. ``import granperc`` and the subpackages'
  ``__init__`` files load no numba, Dask or matplotlib (a subprocess blocks the three).
"""

import ast
import os
import subprocess
import sys
import textwrap

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("granperc", "yadescripts")
SCRIPT_DIRS = ("benchmarks", "studies", "scenarios", "scripts")
#: directories that hold records, caches or data, not the code of the graph
SKIP_DIRS = {"__pycache__", "cache", "results", "data"}


def _modules():
    """{module name: path} of the packages' modules (any depth) and the script directories' scripts."""
    mods = {}
    for top in PACKAGES + SCRIPT_DIRS:
        root = os.path.join(REPO, top)
        if not os.path.isdir(root):
            continue
        for dirpath, dirnames, filenames in os.walk(root):
            rel = os.path.relpath(dirpath, REPO).split(os.sep)
            if top in PACKAGES and dirpath != root and "__init__.py" not in filenames:
                dirnames[:] = []  # not a subpackage: nothing below it is importable as granperc.X
                continue
            dirnames[:] = sorted(d for d in dirnames if d not in SKIP_DIRS and not d.startswith("."))
            for fn in sorted(filenames):
                if fn.endswith(".py"):
                    parts = rel if fn == "__init__.py" else rel + [fn[:-3]]
                    mods[".".join(parts)] = os.path.join(dirpath, fn)
    return mods


def _packages(mods):
    """The names in ``mods`` that are packages (their file is an ``__init__.py``)."""
    return {m for m, p in mods.items() if os.path.basename(p) == "__init__.py"}


def _ancestors(name):
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


def _targets(node, module, mods, packages):
    """Known modules that one Import/ImportFrom node of ``module`` imports (see the module docstring)."""
    top = module.split(".")[0]
    here = module if module in packages else module.rsplit(".", 1)[0]  # the package of a relative import
    own = set(_ancestors(module)) | ({module} if module in packages else set())
    out = []

    def add(name, names=()):
        """``name`` (imported, names from it taken) and its packages; ``names`` that are submodules."""
        subs = [f"{name}.{n}" for n in names if f"{name}.{n}" in mods]
        for anc in _ancestors(name):
            if anc in mods and anc not in own:
                out.append(anc)
        if name in mods and (name not in own or len(subs) < len(names) or not names):
            out.append(name)
        out.extend(subs)

    def sibling(name):  # a script's sibling on sys.path: the script's own directory
        return f"{module.rsplit('.', 1)[0]}.{name}"

    if isinstance(node, ast.Import):
        for a in node.names:
            add(a.name)
            if top in SCRIPT_DIRS:
                add(sibling(a.name))
        return out
    names = [a.name for a in node.names]
    if node.level:
        base = here.split(".")
        base = base[:len(base) - (node.level - 1)]
        add(".".join(base + ([node.module] if node.module else [])), names)
    else:
        add(node.module, names)
        if top in SCRIPT_DIRS:
            add(sibling(node.module), names)
    return out


def import_graph(module_level_only):
    """{module: set of imported known modules}; with ``module_level_only``, function bodies are skipped."""
    mods = _modules()
    packages = _packages(mods)
    graph = {}
    for name, path in mods.items():
        with open(path, encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), filename=path)
        edges = set()
        stack = list(tree.body)
        while stack:
            node = stack.pop()
            if module_level_only and isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                continue
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                edges.update(t for t in _targets(node, name, mods, packages) if t != name)
            stack.extend(ast.iter_child_nodes(node))
        graph[name] = edges
    return graph


def find_cycle(graph):
    """One import cycle as a list of modules (first == last), or None. Depth-first search, O(V + E)."""
    colour = dict.fromkeys(graph, 0)  # 0 new, 1 on the stack, 2 done
    for root in sorted(graph):
        if colour[root]:
            continue
        path, iters = [root], [iter(sorted(graph[root]))]
        colour[root] = 1
        while path:
            nxt = next(iters[-1], None)
            if nxt is None:
                colour[path.pop()] = 2
                iters.pop()
            elif colour.get(nxt, 2) == 1:
                return path[path.index(nxt):] + [nxt]
            elif colour.get(nxt, 2) == 0:
                colour[nxt] = 1
                path.append(nxt)
                iters.append(iter(sorted(graph[nxt])))
    return None


@pytest.fixture(scope="module")
def eager():
    return import_graph(module_level_only=True)


@pytest.fixture(scope="module")
def lazy():
    return import_graph(module_level_only=False)


def test_the_graph_walks_the_subpackages():
    mods = _modules()
    for name in ("granperc", "granperc.analysis", "granperc.analysis.kernels", "granperc.io.lammps",
                 "granperc.stats.fss", "granperc.generators.rgg", "granperc.campaign.engine",
                 "granperc.campaign.command", "yadescripts.snapshot", "benchmarks.naive", "studies.reproduction",
                 "scenarios.iso2d", "scripts.scene_checksums"):
        assert any(m == name or m.startswith(name + ".") for m in mods), name
    assert not any(".cache." in m or ".results." in m for m in mods)


def test_relative_imports_resolve_at_any_depth():
    mods = {m: f"/{m}.py" for m in ("p.a.b", "p.a.c", "p.d", "p.e.f")}
    mods.update({m: f"/{m}/__init__.py" for m in ("p", "p.a", "p.e")})
    pk = _packages(mods)

    def targets(src, module):
        return sorted(_targets(ast.parse(src).body[0], module, mods, pk))

    assert targets("from . import c", "p.a.b") == ["p.a.c"]
    assert targets("from .. import d", "p.a.b") == ["p.d"]
    assert targets("from ..e import f", "p.a.b") == ["p.e", "p.e.f"]  # p.e's __init__ runs
    assert targets("from ..e.f import x", "p.a.b") == ["p.e", "p.e.f"]
    assert targets("from .b import x", "p.a") == ["p.a.b"]  # in a package's __init__, '.' is the package
    assert targets("from .. import d", "p.a") == ["p.d"]
    assert targets("import p.e.f", "p.a.b") == ["p.e", "p.e.f"]  # p: an ancestor, already imported
    assert targets("from p import Thing", "p.a.b") == ["p"]  # a name taken from the package's __init__
    assert targets("from p.a import c, Thing", "p.d") == ["p.a", "p.a.c"]


def test_the_import_graph_sees_known_edges(eager, lazy):
    g = eager
    assert "granperc.analysis.kernels" in g["granperc.analysis.graph"]
    assert "granperc.analysis._compute" in g["granperc.analysis.stress"]
    assert "granperc.analysis.packing" in g["granperc.analysis.stress"]
    assert "granperc.state" in g["yadescripts.snapshot"]
    assert "granperc.analysis.graph" not in g["granperc.analysis.packing"]
    assert "granperc.analysis.graph" not in g["granperc.analysis.stress"]
    assert "granperc.io._readers" in g["granperc.io.lammps"] and "granperc.state" in g["granperc.io.lammps"]
    assert "granperc.campaign.table" in g["granperc.campaign"]
    assert "granperc.analysis._compute" in g["granperc"]
    for m in ("granperc.cli", "granperc.stats.fss"):  # imported inside functions only
        assert "granperc.analysis.ensemble" in lazy[m] and "granperc.analysis.ensemble" not in g[m], m
    assert "granperc.plot" in lazy["granperc.analysis.chaincompare"]  # "from .. import plot" in a method
    assert "granperc.plot" not in g["granperc.analysis.chaincompare"]
    assert "granperc.analysis.ensemble_analysis" in lazy["granperc.analysis.ensemble"]  # a re-export
    assert "benchmarks.naive" in lazy["benchmarks.analysis_speed"]  # a sibling script


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def _restrict(graph, prefixes):
    return {m: {t for t in e if t.split(".")[0] in prefixes} for m, e in graph.items()
            if m.split(".")[0] in prefixes}


def test_no_import_cycle_at_import_time(eager):
    """Every module and script, the imports that run when it is imported."""
    cycle = find_cycle(eager)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_import_cycle_in_the_packages_lazy_imports_included(lazy):
    """granperc and yadescripts, every import (those inside functions too)."""
    cycle = find_cycle(_restrict(lazy, PACKAGES))
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_import_cycle_anywhere_lazy_imports_included(lazy):
    """Everything (granperc, yadescripts, benchmarks, studies, scenarios, scripts), every import."""
    cycle = find_cycle(lazy)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


# -- layer rules (docs/design.md, "What each package may import") --------------------------------------

def _under(name, prefix):
    return name == prefix or name.startswith(prefix + ".")


#: importer -> the modules it never imports, lazily or not. A prefix names a module and everything below it.
FORBIDDEN = {
    "granperc.analysis": ("granperc.campaign", "granperc.cli", "granperc.export", "granperc.render",
                          "granperc._render3d", "granperc.stats"),
    "granperc.io": ("granperc.analysis", "granperc.stats", "granperc.generators", "granperc.campaign",
                    "granperc.cli", "granperc.export", "granperc.plot", "granperc.render", "granperc.parallel"),
    "granperc.generators": ("granperc.campaign", "granperc.cli", "granperc.export", "granperc.render",
                            "granperc.stats"),
    "granperc.parallel": ("granperc.analysis", "granperc.stats", "granperc.io", "granperc.generators",
                          "granperc.campaign", "granperc.cli", "granperc.export", "granperc.plot",
                          "granperc.render"),
    "granperc.stats": ("granperc.campaign", "granperc.cli", "granperc.export", "granperc.render"),
    "granperc.plot": ("granperc.analysis", "granperc.stats", "granperc.campaign", "granperc.cli",
                      "granperc.export", "granperc.render"),
    "granperc.state": ("granperc.analysis", "granperc.io", "granperc.stats", "granperc.generators",
                       "granperc.campaign", "granperc.cli", "granperc.export", "granperc.plot",
                       "granperc.render", "granperc.parallel"),
    "granperc": ("benchmarks", "studies", "scenarios", "scripts", "yadescripts"),
    "benchmarks": ("studies",),
}

#: importer -> modules it may import only inside functions (never when it is imported)
LAZY_ONLY = {
    "granperc.analysis": ("granperc.plot",),  # the figures of a result directory: matplotlib when drawn
}


def _offences(graph, importer, forbidden):
    return sorted(f"{m} imports {t}" for m, edges in graph.items() if _under(m, importer)
                  for t in edges if any(_under(t, f) for f in forbidden))


@pytest.mark.parametrize("importer", sorted(FORBIDDEN))
def test_layer_rule(lazy, importer):
    if importer == "granperc":  # the package as a whole: its modules, not the repository's scripts
        graph = {m: e for m, e in lazy.items() if _under(m, "granperc")}
    else:
        graph = lazy
    bad = _offences(graph, importer, FORBIDDEN[importer])
    assert not bad, f"{importer} must not import {', '.join(FORBIDDEN[importer])}:\n  " + "\n  ".join(bad)


@pytest.mark.parametrize("importer", sorted(LAZY_ONLY))
def test_layer_rule_lazy_only(eager, importer):
    bad = _offences(eager, importer, LAZY_ONLY[importer])
    assert not bad, (f"{importer} imports {', '.join(LAZY_ONLY[importer])} only inside functions:\n  "
                     + "\n  ".join(bad))


def test_the_rules_see_an_offence():
    g = {"granperc.analysis.x": {"granperc.campaign.engine", "granperc.state"}, "granperc.campaign.engine": set()}
    assert _offences(g, "granperc.analysis", FORBIDDEN["granperc.analysis"]) == [
        "granperc.analysis.x imports granperc.campaign.engine"]
    assert _offences({"granperc.analysisx": {"granperc.cli"}}, "granperc.analysis", ("granperc.cli",)) == []


def test_compute_base_is_numpy_only(lazy):
    assert lazy["granperc.analysis._compute"] <= {"granperc.errors"}


def _run(code):
    env = dict(os.environ)
    env["PYTHONPATH"] = REPO + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=120)


def test_stress_and_packing_import_and_compute_without_numba():
    proc = _run("""
        import importlib.abc, sys

        class NoNumba(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("numba", "llvmlite"):
                    raise ImportError(f"{name} made unavailable by the test")
                return None

        sys.meta_path.insert(0, NoNumba())
        sys.modules["numba"] = None
        try:
            import numba  # noqa: F401
        except ImportError:
            pass
        else:
            raise SystemExit("numba still importable")

        import numpy as np
        import granperc
        import granperc.analysis.packing
        import granperc.analysis.stress
        from granperc import State
        from granperc.analysis._compute import NotComputedError
        from granperc.analysis.packing import PackingStats
        from granperc.analysis.stress import ContactStress

        # a 2x2 square of unit grains in a 2x2 box, periodic along x
        pos = np.array([[0.5, 0.5, 0], [1.5, 0.5, 0], [0.5, 1.5, 0], [1.5, 1.5, 0]], float)
        contacts = np.array([[0, 1], [2, 3], [0, 2], [1, 3]])
        st = State.from_arrays(pos, np.full(4, 0.5), contacts, np.ones(4), dim=2,
                               box_lo=[0, 0, 0], box_hi=[2, 2, 1], periodic=[True, False, False],
                               perc_axes=(1,))
        try:
            ContactStress().pressure
        except NotComputedError:
            pass
        else:
            raise SystemExit("no NotComputedError before compute")
        ps = PackingStats().compute(st)
        cs = ContactStress().compute(st)
        print("RESULT", ps.fraction, ps.z_all, cs.pressure, cs.volume)
        try:
            import granperc.analysis.graph  # needs the kernels, hence numba
        except ImportError:
            print("graph needs numba")
        assert not any(m.split(".")[0] in ("numba", "llvmlite") and sys.modules[m] is not None
                       for m in sys.modules)
    """)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
    frac, z_all, p, vol = map(float, line[0].split()[1:])
    assert frac == pytest.approx(3.14159265 / 4, rel=1e-6)
    assert z_all == pytest.approx(2.0)  # each grain has two listed contacts
    assert vol == pytest.approx(4.0)
    assert p > 0
    assert "graph needs numba" in proc.stdout  # the block works: the numba modules do fail


LIGHT = ("granperc", "granperc.io", "granperc.analysis", "granperc.stats", "granperc.generators",
         "granperc.campaign", "granperc.analysis.stress", "granperc.analysis.packing",
         "granperc.state", "granperc.errors", "granperc.analysis._compute")


def test_package_inits_import_nothing_heavy():
    """The packages' ``__init__`` files (and stress, packing) import with numba, Dask and matplotlib blocked."""
    proc = _run(f"""
        import importlib, importlib.abc, sys

        HEAVY = ("numba", "llvmlite", "dask", "distributed", "dask_jobqueue", "matplotlib")

        class NoHeavy(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in HEAVY:
                    raise ImportError(f"{{name}} made unavailable by the test")
                return None

        sys.meta_path.insert(0, NoHeavy())
        for name in {LIGHT!r}:
            try:
                importlib.import_module(name)
            except ImportError as exc:
                print("HEAVY", name, exc)
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in HEAVY and sys.modules[m] is not None)
        print("LOADED", loaded)
    """)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    heavy = [x for x in proc.stdout.splitlines() if x.startswith("HEAVY ")]
    assert not heavy, "imports that need numba, Dask or matplotlib:\n" + "\n".join(heavy)
    assert "LOADED []" in proc.stdout, proc.stdout


def test_import_granperc_does_not_load_numba():
    proc = _run("""
        import sys
        import granperc
        import granperc.analysis._compute, granperc.analysis.packing, granperc.analysis.stress, granperc.state, granperc.errors
        print("NUMBA", "numba" in sys.modules)
    """)
    assert proc.returncode == 0, proc.stderr
    assert "NUMBA False" in proc.stdout
