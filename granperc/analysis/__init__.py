"""granperc.analysis: the contact network and what is computed on it.

The compute base (:mod:`._compute`), the triplet digraph (:mod:`.graph`), the compiled searches
(:mod:`.kernels`), the compute classes (percolation, clusters, force percolation, wall profiles, packing,
contact and per-grain stress, force chains, their comparison) and the ensembles that run them over many
states (:mod:`.ensemble`). Importing this package imports none of them: YADE's interpreter imports
:mod:`.stress` and :mod:`.packing` without numba.
"""
