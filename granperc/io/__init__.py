"""granperc.io: readers of other programs' output (LAMMPS, LIGGGHTS, MercuryDPM, YADE VTK) and their registry.

Each reader produces a :class:`granperc.state.State` through ``State.from_arrays`` and knows nothing of the
analysis; :func:`granperc.io.formats.read_state` picks one by format name or file. Importing this package
imports no reader (each is loaded when its format is used).
"""
