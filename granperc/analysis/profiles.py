"""Silo and column wall profiles: theta(z) and sigma_yz(z) (SPEC section 4, last bullet).

Seeds are the contacts of the wall particles of the side walls (directed
wall -> grain), in bins of width ``bin_width`` along the gravity axis. For
each seed, its cluster at one linearity r (the reachable set in G(r)) is
searched (BFS, O(V_s + E_s), :func:`granperc.analysis.kernels.wall_angles`); theta of
a wall particle is the mean, over the clusters of its contacts and the
distinct particles of each (the wall particle itself excluded), of the
angle of the line from the wall particle to that particle with the
horizontal (positive when the particle lies above the wall particle,
positions unwrapped across periodic boundaries). theta(z) is the mean over
the wall particles of the bin that have such lines. The wall shear stress
sigma_yz(z) is the sum over the bin's wall particles of the component along
gravity of ``state.force`` (the total contact force on the particle),
divided by the wall area of the bin, bin_width x depth per wall (depth 1 d_p
in 2D, the box length along the remaining axis in 3D); with gravity -z,
grains dragging the wall down give sigma > 0.
"""

from __future__ import annotations

import numpy as np

from ._compute import R_TOL, Compute, Result, is_integer
from ..errors import GranpercError
from .graph import as_graph
from .kernels import wall_angles


class WallProfiles(Compute):
    """Angle theta(z) of wall clusters and wall shear stress sigma_yz(z), binned along gravity.

    Parameters
    ----------
    r : float in [0, 1]
        Linearity of the clusters.
    bin_width : float > 0
        Bin width along the gravity axis (d_p).
    walls : sequence of str or int, optional
        Names or indices of the walls to use; default all walls whose axis
        is not the gravity axis (the side walls).
    weight : {"fn", "dfn"}
        Contact force (see :class:`granperc.analysis.graph.TripletGraph`).

    Results (properties, after :meth:`compute`) are listed below.
    """

    z = Result("(n_bins,) float: bin centres along the gravity axis (increasing coordinate).")
    edges = Result("(n_bins + 1,) float: bin edges along the gravity axis.")
    theta = Result("(n_bins,) float: mean angle (degrees, to the horizontal, + upwards) of the lines from "
                   "wall particles to the particles of their clusters; NaN where no line.")
    sigma_yz = Result("(n_bins,) float: wall shear stress (force along gravity / wall area); NaN without state.force.")
    counts = Result("(n_bins,) int: wall particles of the bin that contribute to theta.")
    n_wall = Result("(n_bins,) int: wall particles in the bin.")
    n_seeds = Result("int: directed contacts leaving the selected wall particles (the seeds).")
    notes = Result("str: why something is NaN ('' otherwise).")

    def __init__(self, r=0.9, bin_width=11.0, walls=None, weight="fn"):
        r = float(r)
        if not (0.0 <= r <= 1.0):
            raise GranpercError(f"r: must lie in [0, 1], got {r}")
        bin_width = float(bin_width)
        if not (np.isfinite(bin_width) and bin_width > 0):
            raise GranpercError(f"bin_width: must be a finite number > 0, got {bin_width}")
        self.r, self.bin_width, self.walls, self.weight = r, bin_width, walls, weight

    def _select_walls(self, st, ga):
        if self.walls is None:
            sel = [k for k, w in enumerate(st.walls) if w.axis != ga]
        else:
            names = [w.name for w in st.walls]
            sel = []
            for w in self.walls:
                if is_integer(w) and 0 <= w < len(st.walls):
                    sel.append(int(w))
                elif isinstance(w, str) and w in names:
                    sel.append(names.index(w))
                else:
                    raise GranpercError(f"walls: no wall {w!r} in the state (walls: {names})")
        if not sel:
            raise GranpercError("walls: the state has no side walls (walls not normal to gravity)")
        return sel

    def compute(self, state_or_graph) -> "WallProfiles":
        """Compute theta(z) and sigma_yz(z); return self."""
        g = as_graph(state_or_graph, self.weight)
        st = g.state
        gn = float(np.linalg.norm(st.gravity))
        if gn == 0:
            raise GranpercError("wall profiles need gravity (the state's gravity vector is zero)")
        ga = int(np.argmax(np.abs(st.gravity)))
        down = st.gravity / gn
        sel = self._select_walls(st, ga)
        on = np.isin(st.wall, sel)
        wall_rows = np.flatnonzero(on)
        z_w = st.pos[wall_rows, ga]
        lo = float(st.box_lo[ga])
        hi = max(float(st.box_hi[ga]), float(z_w.max()) + 1e-9)
        nb = max(1, int(np.ceil((hi - lo) / self.bin_width)))
        self.edges = lo + self.bin_width * np.arange(nb + 1)
        self.z = 0.5 * (self.edges[:-1] + self.edges[1:])
        bin_of = np.clip(((z_w - lo) // self.bin_width).astype(np.int64), 0, nb - 1)
        self.n_wall = np.bincount(bin_of, minlength=nb)
        self.notes = ""
        # theta
        seeds = np.flatnonzero(on[g.src]).astype(np.int64) if g.n_directed else np.zeros(0, np.int64)
        self.n_seeds = len(seeds)
        if len(seeds):
            ekey = (g.weight >= self.r - R_TOL).astype(np.int64)
            s_sum, s_cnt = wall_angles(g.indptr, g.indices, ekey, 1, seeds,
                                       g.src, g.dst, g.branch, st.pos, -down)
            tot = np.bincount(g.src[seeds], weights=s_sum, minlength=st.n_particles)[wall_rows]
            cnt = np.bincount(g.src[seeds], weights=s_cnt, minlength=st.n_particles)[wall_rows]
        else:
            tot = cnt = np.zeros(len(wall_rows))
            self.notes = "no contact touches the selected walls; "
        has = cnt > 0
        mean_w = np.where(has, tot / np.where(has, cnt, 1), 0.0)
        self.counts = np.bincount(bin_of[has], minlength=nb)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.theta = np.bincount(bin_of[has], weights=mean_w[has], minlength=nb) / self.counts
        self.theta = np.where(self.counts > 0, self.theta, np.nan)
        # sigma: wall area of a bin, summed over the selected walls
        depth = 0.0
        for k in sel:
            if st.dim == 2:
                depth += 1.0
            else:
                other = [ax for ax in range(3) if ax != ga and ax != st.walls[k].axis]
                depth += float(st.box_size[other[0]])
        area = self.bin_width * depth
        if st.force is None:
            self.sigma_yz = np.full(nb, np.nan)
            self.notes += "the state has no per-particle force field: sigma_yz undefined"
        else:
            fz = st.force[wall_rows] @ down
            self.sigma_yz = np.bincount(bin_of, weights=fz, minlength=nb) / area
        self.notes = self.notes.strip().rstrip(";")
        return self
