"""Import structure: no import cycles, and the YADE-side modules import without numba.

* The cycle check parses (``ast``, nothing is imported) every module of
  ``granperc`` and ``yadescripts`` and every script of ``benchmarks`` and
  ``scenarios``, keeps the imports between them (relative, absolute, and a
  script's imports of its sibling scripts) and asserts that the graph is
  acyclic: (1) everything, with the imports run when a module is imported
  (module-level and class-body statements, ``if``/``try`` blocks included);
  (2) the two packages, with every import, those inside functions too;
  (3) everything, with every import. An implicit import of a package's
  ``__init__`` by its submodules is not an edge.
* ``granperc.analysis.stress`` and ``granperc.analysis.packing`` run inside YADE's interpreter
  (the iso2d scene calls ContactStress at export), so they must import and
  compute with numpy alone: a subprocess makes ``import numba`` fail and
  uses them on a small state. ``import granperc`` must not load numba.
"""

import ast
import os
import subprocess
import sys
import textwrap

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("granperc", "yadescripts")
SCRIPT_DIRS = ("benchmarks", "scenarios")


def _modules():
    """{module name: path} of the packages' modules and the script directories' scripts."""
    mods = {}
    for pkg in PACKAGES:
        for fn in sorted(os.listdir(os.path.join(REPO, pkg))):
            if fn.endswith(".py"):
                name = pkg if fn == "__init__.py" else f"{pkg}.{fn[:-3]}"
                mods[name] = os.path.join(REPO, pkg, fn)
    for d in SCRIPT_DIRS:
        for fn in sorted(os.listdir(os.path.join(REPO, d))):
            if fn.endswith(".py"):
                mods[f"{d}.{fn[:-3]}"] = os.path.join(REPO, d, fn)
    return mods


def _targets(node, module, mods):
    """Known modules that one Import/ImportFrom node of ``module`` names."""
    pkg, is_pkg = module.split(".")[0], "." not in module
    here = module if (is_pkg and pkg in PACKAGES) else module.rsplit(".", 1)[0]
    out = []

    def add(name, names=()):
        if name in mods:
            out.append(name)
        for n in names:  # "from P import sub" imports module P.sub
            if f"{name}.{n}" in mods:
                out.append(f"{name}.{n}")

    if isinstance(node, ast.Import):
        for a in node.names:
            parts = a.name.split(".")
            for k in range(1, len(parts) + 1):  # import a.b imports a and a.b
                add(".".join(parts[:k]))
            if pkg in SCRIPT_DIRS and len(parts) == 1:
                add(f"{pkg}.{a.name}")  # a script's sibling on sys.path
        return out
    names = [a.name for a in node.names]
    if node.level:
        base = here.split(".")
        base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
        full = ".".join(base + ([node.module] if node.module else []))
        add(full, names)
    else:
        add(node.module, names)
        if pkg in SCRIPT_DIRS and "." not in node.module:
            add(f"{pkg}.{node.module}", names)
    return out


def import_graph(module_level_only):
    """{module: set of imported known modules}; with ``module_level_only``, function bodies are skipped."""
    mods = _modules()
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
                edges.update(t for t in _targets(node, name, mods) if t != name)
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


def test_the_import_graph_sees_known_edges():
    g = import_graph(module_level_only=True)
    assert "granperc.analysis.kernels" in g["granperc.analysis.graph"]
    assert "granperc.analysis._compute" in g["granperc.analysis.stress"] and "granperc.analysis.packing" in g["granperc.analysis.stress"]
    assert "granperc.state" in g["yadescripts.export"]
    assert "granperc.analysis.graph" not in g["granperc.analysis.packing"] and "granperc.analysis.graph" not in g["granperc.analysis.stress"]
    lazy = import_graph(module_level_only=False)
    assert "granperc.analysis.ensemble" in lazy["granperc.cli"] and "granperc.analysis.ensemble" not in g["granperc.cli"]
    assert "benchmarks.naive" in lazy["benchmarks.analysis"]


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def _restrict(graph, prefixes):
    return {m: {t for t in e if t.split(".")[0] in prefixes} for m, e in graph.items()
            if m.split(".")[0] in prefixes}


def test_no_import_cycle_at_import_time():
    """Every module and script, the imports that run when it is imported."""
    cycle = find_cycle(import_graph(module_level_only=True))
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_import_cycle_in_the_packages_lazy_imports_included():
    """granperc and yadescripts, every import (those inside functions too)."""
    cycle = find_cycle(_restrict(import_graph(module_level_only=False), PACKAGES))
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_import_cycle_anywhere_lazy_imports_included():
    """Everything (granperc, yadescripts, benchmarks, scenarios), every import, those inside functions too."""
    graph = import_graph(module_level_only=False)
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_compute_base_is_numpy_only():
    g = import_graph(module_level_only=False)
    assert g["granperc.analysis._compute"] <= {"granperc.errors"}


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


def test_import_granperc_does_not_load_numba():
    proc = _run("""
        import sys
        import granperc
        import granperc.analysis._compute, granperc.analysis.packing, granperc.analysis.stress, granperc.state, granperc.errors
        print("NUMBA", "numba" in sys.modules)
    """)
    assert proc.returncode == 0, proc.stderr
    assert "NUMBA False" in proc.stdout
