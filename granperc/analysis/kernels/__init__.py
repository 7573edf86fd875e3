"""Compiled hot loops (numba ``@njit(cache=CACHE)``): the one compiled layer of granperc.

Most kernels take the graph as CSR arrays: ``indptr`` (V+1,), ``indices``
(E,) (edge targets, grouped by source) and either float weights (exact
widest-path passes) or integer *edge keys* (grid searches). An edge key
``k`` means the edge belongs to G(r_i) for grid indices ``i < k``; keys come
from ``np.searchsorted(r, w + R_TOL, "right")``. Each kernel states its cost;
each fast kernel has a reference it is tested against
(``tests/test_fast_kernels.py``, ``tests/test_bruteforce.py``; the triplet
build's reference is numpy, :func:`granperc.analysis.graph.triplet_edges_numpy`).
Every kernel is importable from this package; the modules:

- :mod:`~granperc.analysis.kernels._numba` : :data:`CACHE`, whether numba
  can cache the compiled code (else uncached, with one warning).
- :mod:`~granperc.analysis.kernels.widest` : :func:`heap_push`,
  :func:`heap_pop`, the d-ary max-heap (parallel value and node arrays)
  shared by the widest-path searches; :func:`widest_flood`, multi-source
  bottleneck (max-min, "widest path") search with threshold floods
  (successors reached through edges at least as wide as the current value
  are finalised from a stack; the rest go through a 4-ary heap),
  O((V + E) log V), optionally stopped at the first target;
  :func:`widest_from` (full pass) and :func:`widest_to_target` (best
  source-to-target value) call it. :func:`widest_search`, the binary-heap
  Dijkstra, is its reference.
- :mod:`~granperc.analysis.kernels.triplets` : :func:`directed_contacts`,
  :func:`tail_groups`, :func:`triplet_csr`, the directed contacts and the
  triplet digraph.
- :mod:`~granperc.analysis.kernels.rspan` : :func:`span_layout`,
  :func:`span_search`, r_span on a state without a triplet graph: the
  directed contacts by tail particle in one pass (21 bytes each in 2D), the
  flood search expanding triplets on the fly with the weights of
  :func:`triplet_csr`. (:func:`slot_layout` and :func:`widest_span_slots`,
  the earlier on-the-fly search, are kept for
  :meth:`granperc.analysis.graph.TripletGraph.slot_layout`.)
- :mod:`~granperc.analysis.kernels.rggcells` : :func:`rgg_cell_pairs`, the
  links of a random geometric graph by a cell list, O(N + M).
- :mod:`~granperc.analysis.kernels.seeds` : :func:`seed_clusters` (releases
  the GIL, so seed blocks can run in threads): for every seed, one
  widest-path search on the integer keys with a bucket queue (keys
  0..n_r), O(V_s + E_s + n_r) per seed for the V_s, E_s vertices and edges
  it reaches; gives the seed's cluster at every grid r at once (a vertex is
  in the cluster at r_i iff its bottleneck key from the seed exceeds i).
  :func:`seed_clusters_reference` is the earlier version, the same bits.
  :func:`wall_angles`: the same search at one level from wall seeds,
  accumulating the angles of lines from the wall particle to the particles
  of its cluster (silo / column profiles). :func:`first_appearance_order`.
- :mod:`~granperc.analysis.kernels.blocks` : :func:`block_clusters`
  (releases the GIL), the same clusters for 64 seeds at a time, the seeds
  holding a contact as the bits of a word.

Importing this package imports numba (``import granperc`` does not import it).
"""

from ._numba import CACHE, cache_possible
from .blocks import block_clusters
from .rggcells import rgg_cell_pairs
from .rspan import slot_layout, span_layout, span_search, widest_span_slots
from .seeds import first_appearance_order, seed_clusters, seed_clusters_reference, wall_angles
from .triplets import directed_contacts, tail_groups, triplet_csr
from .widest import heap_pop, heap_push, widest_flood, widest_from, widest_search, widest_to_target

__all__ = ["CACHE", "cache_possible", "block_clusters", "rgg_cell_pairs", "slot_layout", "span_layout",
           "span_search", "widest_span_slots", "first_appearance_order", "seed_clusters",
           "seed_clusters_reference", "wall_angles", "directed_contacts", "tail_groups", "triplet_csr",
           "heap_pop", "heap_push", "widest_flood", "widest_from", "widest_search", "widest_to_target"]
