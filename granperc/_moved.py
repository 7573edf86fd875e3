"""Old import paths of the modules that moved into subpackages, kept for one release.

``from granperc.clusters import SeededClusters`` still works: the module is the one at its new path
(``granperc.analysis.clusters``; the same object, so ``isinstance`` and monkeypatching see one module), and a
:class:`DeprecationWarning` names the new path. The aliases are served by one meta-path finder, placed after
the regular ones, so nothing that exists is shadowed; ``granperc.clusters`` as an attribute of an imported
``granperc`` goes through the package's PEP 562 ``__getattr__`` (:func:`attribute`).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: old module path -> new module path (docs/design.md lists the packages).
MOVED = {
    **{f"granperc.{m}": f"granperc.io.{m}"
       for m in ("formats", "_readers", "lammps", "liggghts", "mercury", "yade_vtk")},
    **{f"granperc.{m}": f"granperc.analysis.{m}"
       for m in ("_compute", "graph", "kernels", "percolation", "clusters", "forceperc", "profiles", "packing",
                 "stress", "grainstress", "forcechains", "chaincompare", "ensemble")},
    **{f"granperc.{m}": f"granperc.stats.{m}" for m in ("fss", "ensemble_size")},
    **{f"granperc.{m}": f"granperc.generators.{m}" for m in ("rgg", "synthetic")},
    "granperc.campaign.cli": "granperc.campaign.command",
}


def _warn(old: str, new: str, stacklevel: int) -> None:
    """Warn that ``old`` moved to ``new``, attributed to the importing line (``warnings`` itself skips the
    frames of the import machinery)."""
    warnings.warn(f"{old} has moved to {new}; import it from there ({old} goes in the next release)",
                  DeprecationWarning, stacklevel=stacklevel + 1)


class _Aliases(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finder and loader of the old paths in ``table``: the module at the new path, with a warning."""

    def __init__(self, table):
        self.table = table

    def find_spec(self, fullname, path=None, target=None):
        if fullname in self.table:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        new = self.table[spec.name]
        _warn(spec.name, new, 2)
        return importlib.import_module(new)

    def exec_module(self, module):  # the module at the new path is already executed
        pass


def install(table=MOVED) -> None:
    """Serve the old paths of ``table`` (idempotent: one finder per table)."""
    if not any(isinstance(f, _Aliases) and f.table is table for f in sys.meta_path):
        sys.meta_path.append(_Aliases(table))


def attribute(package: str, name: str):
    """PEP 562 ``__getattr__`` of ``package``: a moved submodule by its old attribute name, with a warning."""
    old = f"{package}.{name}"
    if old in MOVED:
        _warn(old, MOVED[old], 3)
        return importlib.import_module(MOVED[old])
    raise AttributeError(f"module {package!r} has no attribute {name!r}")
