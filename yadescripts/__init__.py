"""yadescripts: the YADE side of granperc (the only package that imports yade).

One idea per module; scenes (``scenarios/*.py``) combine them:

* :mod:`.model` -- the SPEC contact law, its parameters (published defaults,
  t_coll, restitution, gamma_n from e_n), per-grain ViscElMat materials, masks,
  the canonical engine list;
* :mod:`.walls` -- particle walls (2D lines, 3D triangular lattices) as clumps:
  fixed, force-driven or velocity-driven;
* :mod:`.packers` -- seeded dilute initial packings (pure numpy) and grain creation;
* :mod:`.controllers` -- force ramps, constant normal stress, constant volume, point force;
* :mod:`.stop` -- KE per grain over grains only, strain, steady state;
* :mod:`.guard` -- time-step check at set-up and the runtime stability guard;
  clean non-zero exits;
* :mod:`.params` -- readParamsFromTable with validation (unknown names, bad values);
* :mod:`.snapshot` -- granperc states from the running scene, positions and
  contacts of the same step, and the run summary written next to each (the
  old path ``yadescripts.export`` imports it with a DeprecationWarning);
* :mod:`.userexport` -- :func:`granperc_export`, the exporter for ANY YADE
  script (spheres, clumps, ``Wall``, ``Facet`` and ``Box`` bodies; contacts
  with non-sphere bodies as virtual wall particles): ``from yadescripts
  import granperc_export``;
* :mod:`.geometry` -- what a state needs of a scene's geometry (dim, periodic
  and percolation axes, gravity, walls) and the 2D box;
* the stages, one class per family, called by the scene's ONE PyRunner
  (:class:`.scene.Stage`): :mod:`.compression` (iso2d, uniaxial2d,
  pointforce2d), :mod:`.shear` (shear2d, shear3d), :class:`.silo.SiloFill`
  and :class:`.silo.ShearedColumn` (silo2d, silo3d, column3d);
* :mod:`.progress_lines` -- the progress lines of a running scene (and their record);
* :mod:`.rain`, :mod:`.silo` -- raining insertion, silo geometry and the pour -> settle
  stages (:class:`.silo.SiloFill`) of silo2d, silo3d and column3d;
* :mod:`.channel` -- the 2D channel periodic along x between two walls (uniaxial2d, shear2d);
* :mod:`.scene` -- the stage base, the ``maxSteps`` step limit, the run with its exit statuses, the cost line.

Importing this package does not import yade; the YADE-dependent functions
import it when called.
"""

from granperc import _moved as _m

#: old module path -> new module path, served with a DeprecationWarning (:mod:`granperc._moved`).
MOVED = {"yadescripts.export": "yadescripts.snapshot"}
_m.install(MOVED)


def __getattr__(name):
    """``from yadescripts import granperc_export`` (loaded on first use: importing the package stays light);
    a moved module by its old name (``yadescripts.export``), with a DeprecationWarning."""
    if name == "granperc_export":
        from .userexport import granperc_export
        return granperc_export
    if f"{__name__}.{name}" in MOVED:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'yadescripts' has no attribute {name!r}")
