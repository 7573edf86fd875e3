"""Export a state with its linearity clusters for 3D viewers: VTK (ParaView), GSD and LAMMPS dumps (OVITO), CSV.

``StateExport(r=None).compute(state)`` builds two tables (``docs/viewers.md``):

* **particles** (one row per particle, state order): ``id``, ``x y z``,
  ``radius``, ``mass``, ``wall`` (-1 for a grain, else the wall index),
  ``wall_name`` ('' for a grain), ``grain`` and ``load_bearing`` (not a
  rattler in the sense of :class:`granperc.analysis.packing.PackingStats`: a grain
  with fewer than ``min_contacts`` force-bearing contacts, removed
  iteratively; wall particles are never rattlers, so they are load-bearing),
  then the per-grain stress and force-chain columns :data:`STRESS_COLUMNS`
  (docs/method.md section 5d): the Love-Weber stress of each grain
  (:class:`granperc.analysis.grainstress.GrainStress`, compression positive; the
  symmetric part ``s_xx s_yy s_zz s_xy s_xz s_yz``, z components 0 in 2D),
  its principal values ``s1 >= s2 (>= s3)`` (``s3`` NaN in 2D), the major
  principal direction ``s_dir_x s_dir_y s_dir_z`` and the mean stress
  ``s_p``; ``highly_stressed`` (1: major stress at or above the mean) and
  ``chain`` (index of the grain's force chain, -1 if none), the chains of
  Peters et al., Phys. Rev. E 72, 041307 (2005), with their default
  settings (:class:`granperc.analysis.forcechains.ForceChains`). NaN (stress) and
  0 / -1 on wall particles. When the state has velocities (optional
  fields ``vel``, ``angvel``), the columns :data:`MOTION_COLUMNS`
  ``vel_x vel_y vel_z angvel_x angvel_y angvel_z`` follow (each pair of
  three only when the state holds it).
* **contacts** (one row per stored contact, state order): the particle ids
  ``i j``, ``fn``, the tangential force ``ft_x ft_y ft_z`` and ``ft_abs``
  = |F_t|, the branch vector ``branch_x branch_y branch_z`` (x_j - x_i,
  minimum image) and ``branch_length``, the contact point ``cx cy cz``, and
  ``chain`` (the force chain the contact links, -1 if none) and the
  cluster columns at one linearity r (default: the state's r_span):

  ``in_graph``
      1 if the contact is a vertex of the triplet digraph (wall-wall
      contacts are not; with ``weight="dfn"`` only contacts with dfn > 0 are).
  ``cluster``, ``cluster_size``
      Its cluster at r: the connected component of G(r) (edges followed in
      either direction) that holds it, as an undirected contact. The two
      directed contacts of one contact always lie in mirror-image components
      (the reversal symmetry of the graph), so these components partition
      the contacts. Ids 0, 1, ... by decreasing size (ties: by first state
      row); -1 outside the graph. ``cluster_size`` = its number of contacts.
  ``spanning``
      1 if the contact lies, at r, on a wall-to-wall path of G(r) along a
      percolation axis: one of its two directed contacts is reachable from
      a contact touching one boundary and reaches a contact touching the
      opposite one. Equivalent: ``threshold >= r``.
  ``cluster_spans``
      1 if its cluster holds such a path (some contact of it is
      ``spanning``). No cluster spans at r > r_span.
  ``threshold``
      The largest r at which the contact is ``spanning`` (its linearity
      threshold): max over percolation axes and over its two directions x
      of min(B_lo(x), B_hi(rev x)), with B_side the widest-path (bottleneck)
      value from that boundary of the exact percolation pass
      (:func:`granperc.analysis.percolation.bottleneck_from`; by the reversal symmetry
      B_hi(rev x) is the best path value from x *to* the high boundary), and
      the same with the boundaries swapped. 1 for a contact touching both
      boundaries; -1 where it is on no wall-to-wall path at any r >= 0 (and
      outside the graph). The largest threshold is r_span.

Writers (each writes to a temporary name, then renames: a reader never sees
a half-written file): :meth:`StateExport.write_vtk` (a ``.vtp`` PolyData
through VTK's own XML writer), :func:`write_pvd` (a ParaView collection of
several), :meth:`StateExport.write_gsd` (HOOMD GSD with bonds, through the
``gsd`` package), :meth:`StateExport.write_dump_local` (a LAMMPS atom dump
and a local dump of the contacts, readable back by
:func:`granperc.io.lammps.read_lammps`), :meth:`StateExport.write_csv`. They
turn the tables into arrays; the formats are written by
:mod:`granperc.io.writers`, which knows nothing of the analysis.

The command ``granperc export STATE... --format vtk|gsd|dump-local|csv -o DIR
[--r R]`` (:func:`granperc.cli.cmd_export`) calls :func:`export_states`.

Cost: O(N + M) for the tables plus two full widest-path passes per
percolation axis (O((C + E) log C)) and one connected-components pass
(O(C + E), scipy); about 0.1 s for 10^4 grains in 2D.
"""

from __future__ import annotations

import os

import numpy as np

from .analysis._compute import R_TOL, Compute, Result
from .errors import GranpercError, UndefinedError
from .io.writers import (dump_header, gsd_box, gsd_hoomd, vtk_modules, write_csv, write_dump, write_gsd,
                         write_pvd, write_vtp)
from .state import AXIS_NAMES, State, coerce_state

__all__ = ["StateExport", "FORMATS", "NEVER", "contact_thresholds", "contact_clusters", "stress_columns", "write_pvd",
           "export_states", "ovito_dump_columns"]

#: The export formats (``granperc export --format``) and the files each writes per state.
FORMATS = {
    "vtk": ("{stem}.vtp",),
    "gsd": ("{stem}.gsd",),
    "dump-local": ("{stem}.atoms.dump", "{stem}.contacts.dump"),
    "csv": ("{stem}.contacts.csv", "{stem}.particles.csv"),
}

#: Threshold of a contact that is on no wall-to-wall path at any r >= 0 (and of contacts outside the graph).
NEVER = -1.0

#: Bond types of the GSD file (typeid = ``spanning``).
GSD_BOND_TYPES = ("not_spanning", "spanning")
#: Particle types of the GSD file (typeid 0 grain, 1 wall particle).
GSD_PARTICLE_TYPES = ("grain", "wall")

#: Per-contact columns of the cluster analysis, in table order.
CLUSTER_COLUMNS = ("in_graph", "cluster", "cluster_size", "cluster_spans", "spanning", "threshold")
#: Columns of the contact table, in order.
CONTACT_COLUMNS = ("i", "j", "fn", "ft_x", "ft_y", "ft_z", "ft_abs", "branch_x", "branch_y", "branch_z",
                   "branch_length", "cx", "cy", "cz", "chain") + CLUSTER_COLUMNS
#: Columns of the local (contact) dump, in order: patom1 patom2 are the particle ids.
DUMP_LOCAL_COLUMNS = ("patom1", "patom2", "fn", "ftx", "fty", "ftz", "cx", "cy", "cz", "ft_abs", "bx", "by", "bz",
                      "branch_length", "in_graph", "cluster", "cluster_size", "cluster_spans", "spanning",
                      "threshold")
#: Columns of the atom dump, in order.
DUMP_ATOM_COLUMNS = ("id", "type", "x", "y", "z", "radius", "mass", "wall", "load_bearing")
#: Per-particle stress and force-chain columns of the particle table (module docstring).
STRESS_COLUMNS = ("s_xx", "s_yy", "s_zz", "s_xy", "s_xz", "s_yz", "s1", "s2", "s3", "s_dir_x", "s_dir_y",
                  "s_dir_z", "s_p", "highly_stressed", "chain")
#: Optional per-particle velocity columns (present when the state holds ``vel`` / ``angvel``).
MOTION_COLUMNS = ("vel_x", "vel_y", "vel_z", "angvel_x", "angvel_y", "angvel_z")
#: Columns of the particle table, in order (then :data:`MOTION_COLUMNS` where the state has them).
PARTICLE_COLUMNS = ("id", "x", "y", "z", "radius", "mass", "wall", "wall_name", "grain",
                    "load_bearing") + STRESS_COLUMNS


# ------------------------------------------------------------ the analysis
def contact_thresholds(g) -> np.ndarray:
    """(C,) float: the linearity threshold of every kept contact of a built graph (module docstring).

    For each percolation axis whose two boundaries are touched, the two
    full widest-path passes of the exact percolation
    (:func:`granperc.analysis.percolation.bottleneck_from`, cached on the graph) give
    B_lo and B_hi; directed contact x lies on a low-to-high path of G(r) iff
    B_lo(x) >= r and B_hi(x ^ 1) >= r (reversal symmetry), so its value is
    min(B_lo(x), B_hi(x ^ 1)); a contact takes the larger of its two
    directions (the high-to-low paths through x are the low-to-high paths
    through x ^ 1), then the maximum over the axes. +inf (a contact touching
    both boundaries) becomes 1, -inf (never) :data:`NEVER`. O((C + E) log C)
    per axis.
    """
    from .analysis.percolation import bottleneck_from

    nd = g.n_directed
    best = np.full(nd, -np.inf)
    rev = np.arange(nd) ^ 1
    for ax in g.state.perc_axes:
        if not (g.touches(ax, -1).any() and g.touches(ax, 1).any()):
            continue
        lo = bottleneck_from(g, ax, -1)
        hi = bottleneck_from(g, ax, 1)
        best = np.maximum(best, np.minimum(lo, hi[rev]))
    per = np.maximum(best[0::2], best[1::2]) if nd else np.zeros(0)
    per = np.where(per == -np.inf, NEVER, np.minimum(per, 1.0))
    return per


def contact_clusters(g, r: float):
    """(labels (C,) int, sizes (n,) int): the clusters of the kept contacts of a built graph at ``r``.

    Components of the undirected contact graph with an edge between the
    contacts of a and b for every triplet edge a -> b of G(r) (weight
    >= r - R_TOL). They are the connected components of G(r) with edges
    followed either way, the two directed contacts of a contact merged:
    since rev(b) -> rev(a) is an edge whenever a -> b is, the component of
    x ^ 1 is the mirror image of that of x and holds the same undirected
    contacts. Labels 0, 1, ... by decreasing size, ties by smallest contact
    index. O(C + E) (``scipy.sparse.csgraph.connected_components``).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    c = g.n_contacts
    if c == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    keep = g.weight >= float(r) - R_TOL
    e = g.edges[keep] // 2
    adj = coo_matrix((np.ones(len(e), dtype=np.int8), (e[:, 0], e[:, 1])), shape=(c, c)).tocsr()
    n, raw = connected_components(adj, directed=False)
    sizes = np.bincount(raw, minlength=n)
    first = np.full(n, c, dtype=np.int64)
    np.minimum.at(first, raw, np.arange(c))
    order = np.lexsort((first, -sizes))  # largest first, then by first member
    relabel = np.empty(n, dtype=np.int64)
    relabel[order] = np.arange(n)
    return relabel[raw], sizes[order].astype(np.int64)


def stress_columns(st):
    """The per-particle :data:`STRESS_COLUMNS` of a state, and the force chain of every contact.

    Returns ``(columns, contact_chain)``: {name: (N,) array} and (M,) int
    (the chain a contact links, -1 if none). Per-grain stress of
    :class:`granperc.analysis.grainstress.GrainStress`; chains of
    :class:`granperc.analysis.forcechains.ForceChains` (default settings, Peters et
    al. 2005). A state without grains has NaN stresses; one without a
    compressed grain has no chains. O(N + M log M).
    """
    from .analysis.forcechains import ForceChains
    from .analysis.grainstress import GrainStress

    n, m = st.n_particles, st.n_contacts
    cols = {name: np.full(n, np.nan) for name in STRESS_COLUMNS[:13]}
    cols["highly_stressed"] = np.zeros(n, dtype=np.int8)
    cols["chain"] = np.full(n, -1, dtype=np.int64)
    contact_chain = np.full(m, -1, dtype=np.int64)
    try:
        gs = GrainStress().compute(st)
    except UndefinedError:
        return cols, contact_chain
    g = gs.grain
    sym = 0.5 * (gs.tensor + np.swapaxes(gs.tensor, 1, 2))
    ax = "xyz"
    for i in range(3):
        for j in range(i, 3):
            col = np.zeros(n)
            if i < st.dim and j < st.dim:
                col = sym[:, i, j].copy()
            col[~g] = np.nan
            cols[f"s_{ax[i]}{ax[j]}"] = col
    for k in range(st.dim):
        cols[f"s{k + 1}"] = gs.principal[:, k]
    for i in range(3):
        col = gs.major_direction[:, i].copy() if i < st.dim else np.zeros(n)
        col[~g] = np.nan
        cols[f"s_dir_{ax[i]}"] = col
    cols["s_p"] = gs.pressure
    try:
        fc = ForceChains().compute(gs)
    except UndefinedError:
        return cols, contact_chain
    cols["highly_stressed"] = fc.candidate.astype(np.int8)
    cols["chain"] = fc.chain_of
    for c, rows in enumerate(fc.links):
        contact_chain[rows] = c
    return cols, contact_chain


def _check_r(r):
    if r is None:
        return None
    try:
        v = float(r)
    except (TypeError, ValueError):
        raise GranpercError(f"r: must be a number in [0, 1], got {r!r}") from None
    if not (np.isfinite(v) and 0.0 <= v <= 1.0):
        raise GranpercError(f"r: must be a number in [0, 1], got {r!r}")
    return v


class StateExport(Compute):
    """Per-particle and per-contact tables of one state with its linearity clusters at one r, and their writers.

    Parameters
    ----------
    r : float in [0, 1], optional
        Linearity at which clusters and spanning are evaluated. Default:
        the state's r_span (:attr:`granperc.analysis.percolation.Percolation.r_span_max`);
        0 when the state does not percolate at any r or percolation is
        undefined (:attr:`note` says why).
    weight : {"fn", "dfn"}
        Contact selection and force of the graph
        (:class:`granperc.analysis.graph.TripletGraph`).
    min_contacts : int
        Rattler criterion of the load-bearing flag (:class:`granperc.analysis.packing.PackingStats`).

    Results (properties, after :meth:`compute`) are listed below; the
    column meanings are in the module docstring and ``docs/viewers.md``.
    """

    state = Result("State: the exported state.")
    r = Result("float: the linearity of the cluster columns.")
    r_span = Result("float: the state's r_span (NaN when it does not percolate or percolation is undefined).")
    note = Result("str: why r is not r_span by default ('' when it is, or when r was given).")
    particles = Result("pandas.DataFrame: one row per particle (PARTICLE_COLUMNS).")
    contacts = Result("pandas.DataFrame: one row per stored contact, state order (CONTACT_COLUMNS).")
    n_clusters = Result("int: number of clusters at r (of the contacts in the graph).")
    n_spanning_clusters = Result("int: number of clusters at r that hold a wall-to-wall path.")
    graph = Result("TripletGraph: the graph analysed.")

    def __init__(self, r=None, weight: str = "fn", min_contacts: int = 2):
        self.r_given = _check_r(r)
        if weight not in ("fn", "dfn"):
            raise GranpercError(f"weight: must be 'fn' or 'dfn', got {weight!r}")
        self.weight = weight
        from .analysis.packing import PackingStats

        self.min_contacts = PackingStats(min_contacts).min_contacts  # GranpercError if not an integer >= 1

    def compute(self, state) -> "StateExport":
        """Build the tables of ``state`` (a State or a path); return self.

        Raises
        ------
        StateError
            If the state cannot be read.
        """
        import pandas as pd

        from .analysis.graph import TripletGraph, contact_rows_of
        from .analysis.packing import PackingStats
        from .analysis.percolation import Percolation

        self._clear_results()
        st = coerce_state(state)
        g = TripletGraph(weight=self.weight).compute(st)
        note = ""
        try:
            r_span = float(Percolation(weight=self.weight).compute(g).r_span_max)
            if not np.isfinite(r_span):
                note = "the state does not percolate at any r >= 0"
        except UndefinedError as exc:
            r_span, note = float("nan"), str(exc)
        if self.r_given is not None:
            r, note = self.r_given, ""
        elif np.isfinite(r_span):
            r = r_span
        else:
            r, note = 0.0, note + "; clusters at r = 0"

        # ---- particles
        scols, contact_chain = stress_columns(st)
        try:
            rattler = PackingStats(self.min_contacts).compute(st).rattler
        except UndefinedError:  # no grains
            rattler = np.zeros(st.n_particles, dtype=bool)
        names = np.array([w.name for w in st.walls] + [""], dtype=object)
        self.particles = pd.DataFrame({
            "id": st.ids.astype(np.int64),
            "x": st.pos[:, 0], "y": st.pos[:, 1], "z": st.pos[:, 2],
            "radius": st.radius, "mass": st.mass,
            "wall": st.wall.astype(np.int64),
            "wall_name": names[st.wall],  # index -1 is the '' of grains
            "grain": (st.wall < 0).astype(np.int8),
            "load_bearing": (~rattler).astype(np.int8),
            **scols,
        }, columns=list(PARTICLE_COLUMNS))
        for name in ("vel", "angvel"):   # optional state fields -> vel_x ... angvel_z
            vec = getattr(st, name, None)
            if vec is not None:
                for k, ax in enumerate(AXIS_NAMES):
                    self.particles[f"{name}_{ax}"] = vec[:, k]

        # ---- contacts
        m = st.n_contacts
        ci = contact_rows_of(st) if m else np.zeros((0, 2), dtype=np.int64)
        b = st.branch_vectors(ci) if m else np.zeros((0, 3))
        thr = contact_thresholds(g)
        labels, sizes = contact_clusters(g, r)
        rows = g.contact_rows
        in_graph = np.zeros(m, dtype=np.int8)
        in_graph[rows] = 1
        cluster = np.full(m, -1, dtype=np.int64)
        cluster[rows] = labels
        csize = np.zeros(m, dtype=np.int64)
        csize[rows] = sizes[labels]
        threshold = np.full(m, NEVER)
        threshold[rows] = thr
        spanning = (threshold >= r - R_TOL) & (in_graph == 1)
        span_cl = np.zeros(len(sizes), dtype=bool)
        span_cl[cluster[spanning]] = True
        cl_spans = np.zeros(m, dtype=np.int8)
        cl_spans[rows] = span_cl[labels]
        self.contacts = pd.DataFrame({
            "i": st.contacts[:, 0].astype(np.int64), "j": st.contacts[:, 1].astype(np.int64),
            "fn": st.fn,
            "ft_x": st.ft[:, 0], "ft_y": st.ft[:, 1], "ft_z": st.ft[:, 2],
            "ft_abs": np.linalg.norm(st.ft, axis=1),
            "branch_x": b[:, 0], "branch_y": b[:, 1], "branch_z": b[:, 2],
            "branch_length": np.linalg.norm(b[:, :st.dim], axis=1),
            "cx": st.cpoint[:, 0], "cy": st.cpoint[:, 1], "cz": st.cpoint[:, 2], "chain": contact_chain,
            "in_graph": in_graph, "cluster": cluster, "cluster_size": csize,
            "cluster_spans": cl_spans, "spanning": spanning.astype(np.int8), "threshold": threshold,
        }, columns=list(CONTACT_COLUMNS))
        self._set("rows", ci)  # private: contacts as particle rows
        self.state, self.graph = st, g
        self.r, self.r_span, self.note = float(r), r_span, note
        self.n_clusters = int(len(sizes))
        self.n_spanning_clusters = int(span_cl.sum())
        return self

    # --------------------------------------------------------------- helpers
    def _rows(self):
        return self._get("rows", as_="writers")

    def field_data(self) -> dict:
        """The scalars every file records: r, r_span (NaN -> -1), dim, perc axes, source, granperc version,
        and the state's simulation ``time`` (meta time; NaN when it has none) and ``step`` (meta step; 0)."""
        from ._version import __version__

        st = self.state
        return {
            "r": self.r, "r_span": self.r_span if np.isfinite(self.r_span) else NEVER,
            "dim": st.dim, "perc_axes": "".join(AXIS_NAMES[a] for a in st.perc_axes),
            "scene": str(st.meta.get("scene", "")), "granperc_version": __version__,
            "n_clusters": self.n_clusters, "n_spanning_clusters": self.n_spanning_clusters,
            "time": self._time(), "step": self._timestep(),
        }

    def _time(self) -> float:
        t = self.state.meta.get("time") if isinstance(self.state.meta, dict) else None
        if isinstance(t, (int, float)) and not isinstance(t, bool) and np.isfinite(t):
            return float(t)
        return float("nan")

    def _timestep(self) -> int:
        step = self.state.meta.get("step", 0)
        try:
            return int(step)
        except (TypeError, ValueError):
            return 0

    def image_points(self):
        """(q (K,) contact rows, (K, 3) points): contacts that cross a periodic boundary and the image of
        their second particle (x_i + branch), which the VTK file adds as extra points so that no line
        spans the box."""
        ci = self._rows()
        if len(ci) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
        st = self.state
        b = self.contacts[["branch_x", "branch_y", "branch_z"]].to_numpy()
        direct = st.pos[ci[:, 1]] - st.pos[ci[:, 0]]
        scale = max(float(np.mean(st.radius)), 1e-300)
        q = np.flatnonzero(np.any(np.abs(direct - b) > 1e-9 * scale, axis=1))
        return q, st.pos[ci[q, 0]] + b[q]

    # ---------------------------------------------------------------- writers
    def write_vtk(self, path) -> str:
        """Write one ``.vtp`` (VTK XML PolyData, zlib-compressed, raw appended) through VTK; return the path.

        Points: the particles (state order), then one image point per
        contact that crosses a periodic boundary (the second particle's
        image, ``image`` = 1, carrying that particle's data). Point data:
        ``id``, ``radius``, ``mass``, ``wall``, ``grain``,
        ``load_bearing``, ``image``, the grain stress ``stress``
        (3 x 3 symmetric part, 9 components, zeros of z in 2D, NaN on wall
        particles) with ``s1``, ``s2``, ``s3``, ``s_p`` and ``s_dir`` (the
        major principal direction, a 3-vector), ``highly_stressed``,
        ``chain``, the 3-vectors ``vel``, ``angvel`` when the state has
        them, and ``wall_name`` (string). Cells: one line per contact (state
        order) from its first particle to its second (or that particle's
        image); cell data: every contact column (``ft``, ``branch`` and
        ``cpoint`` as 3-vectors). Field data: :meth:`field_data`. Written by
        :func:`granperc.io.writers.write_vtp`; needs VTK's Python module
        (Debian: python3-vtk9).
        """
        vtk_modules()
        st, P, C = self.state, self.particles, self.contacts
        ci = self._rows()
        q, img = self.image_points()
        n = st.n_particles
        src = np.concatenate([np.arange(n), ci[q, 1]]).astype(np.int64)  # particle row of each point
        pts = np.vstack([st.pos, img]) if len(q) else st.pos

        def col(name, dtype):
            return np.asarray(P[name].to_numpy()[src], dtype=dtype)

        point_data = {name: col(name, dtype) for name, dtype in (
            ("id", np.int64), ("radius", np.float64), ("mass", np.float64), ("wall", np.int32),
            ("grain", np.int32), ("load_bearing", np.int32))}
        point_data["image"] = np.asarray(np.r_[np.zeros(n), np.ones(len(q))], dtype=np.int32)
        tensor = P[["s_xx", "s_xy", "s_xz", "s_xy", "s_yy", "s_yz", "s_xz", "s_yz", "s_zz"]].to_numpy(np.float64)
        point_data["stress"] = tensor[src]
        for name in ("s1", "s2", "s3", "s_p"):
            point_data[name] = col(name, np.float64)
        point_data["s_dir"] = P[["s_dir_x", "s_dir_y", "s_dir_z"]].to_numpy(np.float64)[src]
        point_data["highly_stressed"] = col("highly_stressed", np.int32)
        point_data["chain"] = col("chain", np.int64)
        for name in ("vel", "angvel"):   # 3-vectors, when the state has them
            if f"{name}_x" in P:
                point_data[name] = P[[f"{name}_{a}" for a in AXIS_NAMES]].to_numpy(np.float64)[src]
        point_data["wall_name"] = P["wall_name"].to_numpy()[src]

        ends = ci[:, 1].copy()
        ends[q] = n + np.arange(len(q))
        cell_data = {name: np.asarray(C[name].to_numpy(), dtype=dtype) for name, dtype in (
            ("i", np.int64), ("j", np.int64), ("fn", np.float64), ("ft_abs", np.float64),
            ("branch_length", np.float64), ("chain", np.int64), ("in_graph", np.int32), ("cluster", np.int64),
            ("cluster_size", np.int64), ("cluster_spans", np.int32), ("spanning", np.int32),
            ("threshold", np.float64))}
        for name, cols in (("ft", ("ft_x", "ft_y", "ft_z")), ("branch", ("branch_x", "branch_y", "branch_z")),
                           ("cpoint", ("cx", "cy", "cz"))):
            cell_data[name] = C[list(cols)].to_numpy(dtype=np.float64)
        return write_vtp(path, pts.astype(np.float64), point_data, np.column_stack([ci[:, 0], ends]),
                         cell_data, self.field_data())

    def gsd_box(self):
        """(centre (3,) float64, size (3,) float64, positions (N, 3) float32): the GSD box and positions.

        :func:`granperc.io.writers.gsd_box` of the state: along a periodic
        axis the period (positions wrapped into it), along any other the
        state's cell widened to every particle's extent (iso2d's crossing
        walls reach past the cell); 2D: Lz = 0 and z = 0.
        """
        st = self.state
        return gsd_box(st.box_lo, st.box_hi, st.pos, st.radius, st.periodic, st.dim)

    def write_gsd(self, path) -> str:
        """Write one GSD (HOOMD schema) frame with bonds through the ``gsd`` package; return the path.

        Particles: ``particles/types`` = grain, wall (``typeid`` 0/1),
        positions **relative to the box centre** (GSD boxes are centred on
        the origin; ``log/box_center`` holds the shift) in float32 (GSD's
        type), ``diameter`` = 2 radius, ``mass``; ``log/particles/``
        ``id``, ``wall``, ``load_bearing``, ``stress`` ((N, 6): s_xx s_yy
        s_zz s_xy s_xz s_yz), ``s1 s2 s3 s_p``, ``s_dir`` ((N, 3)),
        ``highly_stressed``, ``chain``; when the state has them,
        ``particles/velocity`` (float32, GSD's) and ``log/particles/vel``,
        ``log/particles/angvel`` ((N, 3) float64). Bonds: every contact
        (state order), ``bonds/types`` = not_spanning, spanning
        (``typeid`` = the ``spanning`` column, so OVITO colours the
        spanning set by bond type out of the box), ``log/bonds/`` every
        contact column (``ft``, ``branch``, ``cpoint`` as (M, 3)). The box
        (:meth:`gsd_box`) holds every particle, as HOOMD requires
        (-L/2 <= x < L/2); ``log/state_box_lo``, ``log/state_box_hi`` keep
        the state's own cell. OVITO treats every GSD box as periodic and
        draws bonds by minimum image. Global scalars (:meth:`field_data`,
        numbers only) under ``log/granperc/``. Written by
        :func:`granperc.io.writers.write_gsd`; needs the gsd package
        (Debian: python3-gsd).
        """
        gsd_hoomd()
        st, P, C = self.state, self.particles, self.contacts
        ci = self._rows()
        centre, size, pos = self.gsd_box()
        m = len(C)
        particles = {"N": st.n_particles, "types": list(GSD_PARTICLE_TYPES),
                     "typeid": (st.wall >= 0).astype(np.uint32), "position": pos,
                     "diameter": (2.0 * st.radius).astype(np.float32), "mass": st.mass.astype(np.float32)}
        bonds = {"N": m, "types": list(GSD_BOND_TYPES), "typeid": C["spanning"].to_numpy().astype(np.uint32),
                 "group": ci.astype(np.uint32).reshape(m, 2)}
        log = {"box_center": centre.astype(np.float64), "state_box_lo": st.box_lo.astype(np.float64),
               "state_box_hi": st.box_hi.astype(np.float64)}
        for key, val in self.field_data().items():
            if not isinstance(val, str):
                log[f"granperc/{key}"] = np.array([val], dtype=np.float64)
        log["particles/id"] = P["id"].to_numpy(dtype=np.int64)
        log["particles/wall"] = P["wall"].to_numpy(dtype=np.int32)
        log["particles/load_bearing"] = P["load_bearing"].to_numpy(dtype=np.int32)
        log["particles/stress"] = np.ascontiguousarray(
            P[["s_xx", "s_yy", "s_zz", "s_xy", "s_xz", "s_yz"]].to_numpy(dtype=np.float64))
        for name in ("s1", "s2", "s3", "s_p"):
            log[f"particles/{name}"] = P[name].to_numpy(dtype=np.float64)
        log["particles/s_dir"] = np.ascontiguousarray(P[["s_dir_x", "s_dir_y", "s_dir_z"]].to_numpy(dtype=np.float64))
        log["particles/highly_stressed"] = P["highly_stressed"].to_numpy(dtype=np.int32)
        log["particles/chain"] = P["chain"].to_numpy(dtype=np.int32)
        for name in ("vel", "angvel"):   # when the state has them: exact float64 copies under log/
            if f"{name}_x" in P:
                log[f"particles/{name}"] = np.ascontiguousarray(
                    P[[f"{name}_{a}" for a in AXIS_NAMES]].to_numpy(dtype=np.float64))
        if "vel_x" in P:
            particles["velocity"] = log["particles/vel"].astype(np.float32)
        for name in ("i", "j", "fn", "ft_abs", "branch_length", "chain", "in_graph", "cluster", "cluster_size",
                     "cluster_spans", "spanning", "threshold"):
            col = C[name].to_numpy()
            log[f"bonds/{name}"] = col.astype(np.float64 if col.dtype.kind == "f" else
                                              (np.int64 if name in ("i", "j") else np.int32))
        for name, cols in (("ft", ("ft_x", "ft_y", "ft_z")), ("branch", ("branch_x", "branch_y", "branch_z")),
                           ("cpoint", ("cx", "cy", "cz"))):
            log[f"bonds/{name}"] = np.ascontiguousarray(C[list(cols)].to_numpy(dtype=np.float64))
        return write_gsd(path, self._timestep(), st.dim, size, particles, bonds, log)

    def write_dump_local(self, atom_path, local_path) -> dict:
        """Write a LAMMPS atom dump and a local dump of the contacts; return the ``wall_types`` mapping.

        Atom dump: ``ITEM: ATOMS id type x y z radius mass wall load_bearing``
        (type 1 for grains, ``k + 2`` for wall k, as
        :func:`granperc.io.lammps.write_lammps`). Local dump: ``ITEM: NUMBER OF
        ENTRIES`` (the LAMMPS default label, which OVITO reads as bonds),
        ``ITEM: ENTRIES patom1 patom2 fn ftx fty ftz cx cy cz ft_abs bx by bz
        branch_length in_graph cluster cluster_size cluster_spans spanning
        threshold``, state order. Same box header (``pp`` / ``ff`` flags);
        floats with 17 significant digits, so
        ``granperc.io.lammps.read_lammps(atom_path, local_path,
        wall_types=returned mapping, perc_axes=...)`` gives back the state's
        arrays. In OVITO: open the atom dump, add a Load trajectory modifier
        on the local dump and map patom1, patom2 to Particle Identifiers.A/.B
        (``docs/viewers.md``).
        """
        st, P, C = self.state, self.particles, self.contacts
        types = np.where(st.wall < 0, 1, st.wall + 2).astype(np.int64)
        step = self._timestep()

        def header(count_item, n):
            return dump_header(step, count_item, n, st.box_lo, st.box_hi, st.periodic, st.dim)

        write_dump(atom_path, header("NUMBER OF ATOMS", st.n_particles), "ATOMS", DUMP_ATOM_COLUMNS,
                   [P["id"].to_numpy(), types], [st.pos, st.radius, st.mass],
                   [P["wall"].to_numpy(), P["load_bearing"].to_numpy()])
        write_dump(local_path, header("NUMBER OF ENTRIES", len(C)), "ENTRIES", DUMP_LOCAL_COLUMNS,
                   [C["i"].to_numpy(), C["j"].to_numpy()],
                   [C[["fn", "ft_x", "ft_y", "ft_z", "cx", "cy", "cz", "ft_abs", "branch_x", "branch_y",
                       "branch_z", "branch_length"]].to_numpy(dtype=np.float64)],
                   [C[["in_graph", "cluster", "cluster_size", "cluster_spans", "spanning"]].to_numpy()],
                   [C["threshold"].to_numpy()])
        return {k + 2: f"{w.name}:{AXIS_NAMES[w.axis]}{'-' if w.side < 0 else '+'}" for k, w in enumerate(st.walls)}

    def write_csv(self, path, particles_path=None) -> str:
        """Write the contact table as CSV (header row, floats round-trip exact); optionally the particle table.

        Columns: :data:`CONTACT_COLUMNS` (i, j: particle ids). Read it with
        ``pandas.read_csv(path, float_precision="round_trip")`` (exact floats) and e.g. ``networkx.from_pandas_edgelist(df,
        "i", "j", edge_attr=True)``. Returns ``path``.
        """
        write_csv(path, self.contacts)
        if particles_path is not None:
            write_csv(particles_path, self.particles)
        return os.fspath(path)

    def write(self, fmt: str, outdir, stem: str) -> list:
        """Write format ``fmt`` (a key of :data:`FORMATS`) as ``outdir/stem...``; return the paths written."""
        if fmt not in FORMATS:
            raise GranpercError(f"format {fmt!r}: expected one of {', '.join(FORMATS)}")
        paths = [os.path.join(outdir, p.format(stem=stem)) for p in FORMATS[fmt]]
        if fmt == "vtk":
            self.write_vtk(paths[0])
        elif fmt == "gsd":
            self.write_gsd(paths[0])
        elif fmt == "dump-local":
            self.write_dump_local(*paths)
        else:
            self.write_csv(*paths)
        return paths


def ovito_dump_columns() -> list:
    """The ``columns`` argument of OVITO's LAMMPS dump local reader for our local dump.

    ``patom1``, ``patom2`` map to the standard bond property Particle
    Identifiers (components 1 and 2, OVITO 3.10+), every other column to a
    bond property of the same name::

        mod = LoadTrajectoryModifier(); pipeline.modifiers.append(mod)
        mod.source.load("x.contacts.dump", columns=granperc.export.ovito_dump_columns())
    """
    return ["Particle Identifiers.1", "Particle Identifiers.2"] + list(DUMP_LOCAL_COLUMNS[2:])




# ---------------------------------------------------------------- several states
def _stems(paths):
    """File stems of the inputs (``a/x.npz`` -> ``x``); GranpercError when two inputs share one."""
    stems = []
    seen = {}
    for p in paths:
        s = os.path.basename(os.fspath(p))
        s = s[:-4] if s.endswith(".npz") else s
        if s in seen:
            raise GranpercError(f"two inputs have the same name {s!r} ({seen[s]} and {p}): their exports "
                                "would overwrite each other; export them to different directories")
        seen[s] = p
        stems.append(s)
    return stems


def export_states(sources, outdir, formats=("vtk",), r=None, stems=None, weight="fn", pvd_name="states.pvd",
                  progress=None):
    """Export every state of ``sources`` (States or paths) into ``outdir`` in each format; return a summary.

    ``stems`` name the files (default: the input file names without
    ``.npz``; States without a name are ``state0``, ``state1``, ...).
    With format "vtk" and several states, ``outdir/pvd_name`` collects the
    ``.vtp`` files as time steps 0, 1, ... in input order (each ``.vtp``
    keeps its state's simulation time and step in the field data ``time``,
    ``step``). ``progress``: the bar of :func:`granperc.progress.progress_bar`
    (False: none). Returns a dict: ``files`` (list of paths), ``states``
    (one dict per state: name, r, r_span, note, counts).
    """
    from .progress import progress_bar

    formats = list(dict.fromkeys(formats))
    for f in formats:
        if f not in FORMATS:
            raise GranpercError(f"format {f!r}: expected one of {', '.join(FORMATS)}")
    sources = list(sources)
    if stems is None:
        named = [s for s in sources if not isinstance(s, State)]
        stems = _stems(named) if len(named) == len(sources) else [f"state{k}" for k in range(len(sources))]
    files, info, vtps = [], [], []
    bar = progress_bar(len(sources), desc="export", enabled=progress)
    for src, stem in zip(sources, stems):
        bar.update()
        ex = StateExport(r=r, weight=weight).compute(src)
        for f in formats:
            written = ex.write(f, outdir, stem)
            files += written
            if f == "vtk":
                vtps.append(written[0])
        info.append({"name": stem, "r": ex.r, "r_span": ex.r_span if np.isfinite(ex.r_span) else None,
                     "note": ex.note, "particles": ex.state.n_particles, "contacts": ex.state.n_contacts,
                     "clusters": ex.n_clusters, "spanning_clusters": ex.n_spanning_clusters,
                     "spanning_contacts": int(ex.contacts["spanning"].sum())})
    bar.close()
    if "vtk" in formats and len(vtps) > 1:
        # time steps 0, 1, ... in input order: simulation times of different runs would reorder the states
        # (each .vtp keeps its state's time and step in its field data)
        files.append(write_pvd(os.path.join(outdir, pvd_name), list(zip(range(len(vtps)), vtps))))
    return {"files": files, "states": info}
