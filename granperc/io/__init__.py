"""granperc.io: other programs' files, read and written.

Readers of other programs' output (LAMMPS, LIGGGHTS, MercuryDPM, YADE VTK), each producing a
:class:`granperc.state.State` through ``State.from_arrays``, and their registry
(:func:`granperc.io.formats.read_state` picks one by format name or file); the viewers' file writers
(:mod:`.writers`: VTK XML, ParaView PVD, GSD, LAMMPS dump, CSV), which take arrays. Nothing here knows the
analysis. Importing this package imports no reader or writer (each is loaded when its format is used).
"""
