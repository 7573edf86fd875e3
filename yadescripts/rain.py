"""Raining insertion: grains created in a pouring region above the free surface.

SPEC section 2 (silos): grains are created at random, non-overlapping
positions in a pouring region that sits ``gap`` (5-10 d_p) above the current
free surface and is ``height`` (H/3-H/2) tall, up to a set area (2D) or volume
(3D) fraction (0.01 in the paper), and fall under gravity onto the bed. The
region follows the free surface up. Pouring stops once the grains already in
the silo fill it to the target height H.

YADE's own particle factories (``BoxFactory`` and friends) throw in periodic
cells, so this inserter places grains itself: it works in periodic cells
(minimum image along the periodic lateral axes) and in aperiodic scenes alike,
in 2D monolayers and in 3D.

The module has two layers:

* :func:`place_spheres` -- pure NumPy: random non-overlapping spheres in a box,
  avoiding given spheres (usable and testable without YADE);
* :class:`Rain` -- the YADE-side controller, called from a scene's PyRunner:
  it measures the bed, moves the region, creates grains through a callback
  (so that the scene's contact model, e.g. one material per grain, is used)
  and reports when the fill height is reached.

Costs: one :meth:`Rain.step` is O(N + M) in N bodies and M interactions
(one Python pass over each) plus O(k n_near) for k new grains; call it every
few hundred steps, not every step.
"""

from __future__ import annotations

import math

import numpy as np


def sphere_measure(radius, dim):
    """Area (2D, disc cross-section) or volume (3D) of spheres of ``radius``."""
    r = np.asarray(radius, dtype=float)
    return math.pi * r ** 2 if dim == 2 else 4.0 / 3.0 * math.pi * r ** 3


def place_spheres(lo, hi, target, rng, dmin=0.8, dmax=1.2, dim=3, existing_pos=None,
                  existing_r=None, period=None, clearance=0.05, max_tries=50, plane=0.0):
    """Random non-overlapping spheres with centres in the box [lo, hi] up to a measure ``target``.

    Parameters
    ----------
    lo, hi : (3,) float
        Box for the centres (a 2D run uses x, y; z is set to ``plane``).
    target : float
        Total area (2D) / volume (3D) of the spheres to create.
    rng : numpy.random.Generator
        Random source (seeded by the caller: placements are reproducible).
    dmin, dmax : float
        Diameters are uniform in [dmin, dmax].
    dim : int
        2 or 3.
    existing_pos, existing_r : (K, 3), (K,) float, optional
        Spheres to avoid (only those near the box matter).
    period : (3,) float or None
        Period length along each axis (0 or None entries: not periodic);
        distances use the minimum image along periodic axes.
    clearance : float
        Extra gap kept between surfaces (d_p), so no contact is born overlapping.
    max_tries : int
        Consecutive failed draws after which placement stops (box too full).
    plane : float
        z of the monolayer in 2D.

    Returns
    -------
    pos : (k, 3) float
    radius : (k,) float

    Notes
    -----
    Rejection sampling: O(k (K_near + k)) distance evaluations for k new
    spheres and K_near existing spheres within ``dmax`` of the box.
    """
    lo = np.asarray(lo, dtype=float).copy()
    hi = np.asarray(hi, dtype=float).copy()
    if dim == 2:
        lo[2] = hi[2] = plane
    if np.any(hi < lo):
        raise ValueError(f"place_spheres: empty box lo={lo}, hi={hi}")
    per = np.zeros(3) if period is None else np.asarray([p or 0.0 for p in period], dtype=float)
    if existing_pos is not None and len(existing_pos):
        ep = np.asarray(existing_pos, dtype=float).reshape(-1, 3)
        er = np.asarray(existing_r, dtype=float).reshape(-1)
        d = _box_distance(ep, lo, hi, per)
        near = d < er + dmax + clearance
        ep, er = ep[near], er[near]
    else:
        ep, er = np.zeros((0, 3)), np.zeros(0)
    out_p, out_r = [], []
    made, fails = 0.0, 0
    while made < target and fails < max_tries:
        r = 0.5 * rng.uniform(dmin, dmax)
        m = float(sphere_measure(r, dim))
        if made + 0.5 * m > target:
            break
        p = lo + rng.random(3) * (hi - lo)
        if dim == 2:
            p[2] = plane
        ok = True
        for P, R in ((ep, er), (np.asarray(out_p).reshape(-1, 3), np.asarray(out_r))):
            if len(R):
                dv = P - p
                for ax in range(3):
                    if per[ax] > 0:
                        dv[:, ax] -= per[ax] * np.round(dv[:, ax] / per[ax])
                if np.any(np.einsum("ij,ij->i", dv, dv) < (R + r + clearance) ** 2):
                    ok = False
                    break
        if not ok:
            fails += 1
            continue
        fails = 0
        out_p.append(p)
        out_r.append(r)
        made += m
    return np.asarray(out_p, dtype=float).reshape(-1, 3), np.asarray(out_r, dtype=float)


def _box_distance(p, lo, hi, per):
    """Distance of points ``p`` (K, 3) from the box [lo, hi] (minimum image along periodic axes)."""
    c = 0.5 * (lo + hi)
    h = 0.5 * (hi - lo)
    dv = p - c
    for ax in range(3):
        if per[ax] > 0:
            dv[:, ax] -= per[ax] * np.round(dv[:, ax] / per[ax])
    out = np.maximum(np.abs(dv) - h, 0.0)
    return np.sqrt(np.einsum("ij,ij->i", out, out))


def free_surface(pos, radius, axis, lateral_lo, lateral_hi, lateral_axes, floor, bin_width=2.0):
    """Mean free-surface height: the mean over lateral bins of the highest grain top in each bin.

    Parameters
    ----------
    pos, radius : (K, 3), (K,) float
        The bed grains (grains resting on the packing).
    axis : int
        Gravity axis (heights are measured along it, upwards).
    lateral_lo, lateral_hi : sequence of float
        Extent of the bed along each lateral axis.
    lateral_axes : sequence of int
        The lateral axes (one in 2D, two in 3D).
    floor : float
        Height returned for a bin with no grain (the floor's top).
    bin_width : float
        Bin width in d_p (the bins are as wide as possible but at most
        ``bin_width``... at least one bin per axis).

    Returns
    -------
    float
        The free-surface height. O(K).
    """
    pos = np.asarray(pos, dtype=float).reshape(-1, 3)
    top = pos[:, axis] + np.asarray(radius, dtype=float)
    nb = [max(1, int(round((h - l) / bin_width))) for l, h in zip(lateral_lo, lateral_hi)]
    flat = np.zeros(len(pos), dtype=np.int64)
    for k, ax in enumerate(lateral_axes):
        span = lateral_hi[k] - lateral_lo[k]
        u = (pos[:, ax] - lateral_lo[k]) / span
        u = u - np.floor(u)  # wraps periodic images into the cell
        idx = np.minimum((u * nb[k]).astype(np.int64), nb[k] - 1)
        flat = flat * nb[k] + idx
    nbins = int(np.prod(nb))
    best = np.full(nbins, floor, dtype=float)
    if len(pos):
        np.maximum.at(best, flat, top)
    return float(best.mean())


class Rain:
    """Raining insertion controller for a silo: pour from a region above the free surface to fill height H.

    Parameters
    ----------
    dim : int
        2 (monolayer in the plane z = ``plane``) or 3.
    axis : int
        Gravity axis; gravity points to -axis.
    lateral_lo, lateral_hi : sequence of float
        Extent of the pouring region along the lateral axes (in increasing
        axis order): inner faces of the side walls, or the period along a
        periodic axis. Grain centres are kept ``dmax/2 + 0.05`` inside a
        walled extent.
    periodic : sequence of bool
        (3,) which axes are periodic (lateral ones only matter).
    period : (3,) float
        Cell size along each axis (used along periodic axes).
    floor : float
        Height of the floor's top surface (the bottom wall particles' top).
    fill_height : float
        Target fill height H above ``floor``... measured from the same origin
        as ``floor`` (absolute coordinate of the target free surface is
        ``floor + fill_height``).
    make_grain : callable
        ``make_grain(pos, radius) -> int`` creates one grain (with the
        scene's material) and returns its body id.
    gap : float
        Distance of the region's bottom above the highest bed grain (5-10 d_p).
    height : float
        Region height (H/3-H/2 in the paper).
    fraction : float
        Area (2D) / volume (3D) fraction of grains kept in the region (0.01).
    dmin, dmax : float
        Grain diameters, uniform in [dmin, dmax].
    seed : int
        Seed of the placement random numbers.
    grain_ids : iterable of int
        Grains already in the silo (counted in the bed / in flight).
    plane : float
        z of the 2D monolayer.
    phi_guess : float or None
        Packing fraction used to project the in-flight grains' volume onto
        the fill height before the bed is tall enough to measure it
        (default 0.8 in 2D, 0.6 in 3D).
    tol : float
        The fill counts as reached when the free surface is within ``tol``
        (d_p) below the target.
    floor_ids : sequence of int or None
        Body ids of the floor's spheres. Given, a grain belongs to the bed
        only if a chain of contacts links it to the floor (through grains and
        single wall spheres), so two falling grains that touch, or a falling
        grain grazing a side wall, are not taken for the bed top. None: any
        grain with a contact below the region is bed.
    ceiling : float or None
        Highest coordinate along gravity the region may reach (e.g. the top
        of the side walls); the region is cut there and pouring stops when
        nothing fits below it.
    """

    def __init__(self, dim, axis, lateral_lo, lateral_hi, periodic, period, floor, fill_height,
                 make_grain, gap=7.0, height=10.0, fraction=0.01, dmin=0.8, dmax=1.2, seed=0,
                 grain_ids=(), plane=0.0, phi_guess=None, tol=0.5, floor_ids=None, ceiling=None):
        if dim not in (2, 3):
            raise ValueError(f"Rain: dim must be 2 or 3, got {dim}")
        if not (0 < fraction < 0.5):
            raise ValueError(f"Rain: pouring fraction must be in (0, 0.5), got {fraction}")
        if gap < dmax or height < dmax:
            raise ValueError(f"Rain: pouring gap ({gap}) and height ({height}) must exceed the largest diameter ({dmax})")
        if fill_height <= dmax:
            raise ValueError(f"Rain: fill height {fill_height} must exceed a grain diameter")
        self.dim, self.axis = int(dim), int(axis)
        self.lateral_axes = [a for a in range(dim) if a != self.axis]
        self.periodic = [bool(p) for p in periodic]
        self.period = np.asarray(period, dtype=float)
        lo, hi = [float(v) for v in lateral_lo], [float(v) for v in lateral_hi]
        self.bed_lo, self.bed_hi = lo, hi
        margin = 0.5 * dmax + 0.05
        self.region_lat_lo, self.region_lat_hi = [], []
        for k, ax in enumerate(self.lateral_axes):
            if self.periodic[ax]:
                self.region_lat_lo.append(lo[k])
                self.region_lat_hi.append(hi[k])
            else:
                if hi[k] - lo[k] < 2 * margin:
                    raise ValueError(f"Rain: the silo is narrower ({hi[k] - lo[k]:.3g}) than a grain along axis {ax}")
                self.region_lat_lo.append(lo[k] + margin)
                self.region_lat_hi.append(hi[k] - margin)
        self.floor = float(floor)
        self.fill_height = float(fill_height)
        self.target = self.floor + self.fill_height
        self.make_grain = make_grain
        self.gap, self.height, self.fraction = float(gap), float(height), float(fraction)
        self.dmin, self.dmax = float(dmin), float(dmax)
        self.rng = np.random.default_rng(seed)
        self.grains = list(int(i) for i in grain_ids)
        self.plane = float(plane)
        self.phi_guess = phi_guess if phi_guess is not None else (0.8 if dim == 2 else 0.6)
        self.tol = float(tol)
        self.floor_ids = None if floor_ids is None else [int(i) for i in floor_ids]
        self.ceiling = None if ceiling is None else float(ceiling)
        self.area = float(np.prod([h - l for l, h in zip(lo, hi)]))  # cross-section (length in 2D)
        self.pour_lo = self.floor + self.gap
        self.pouring = True
        self.n_created = 0
        self.last = {}

    # ------------------------------------------------------------ measurement
    def measure(self, all_bed=False):
        """Measure the bed: returns a dict (surface, top, n_flight, v_flight, phi, projected).

        Bed grains are grains with at least one real contact whose centre is
        below the current pouring region; the others are in flight. With
        ``all_bed`` every grain counts as bed (after the fill, e.g. in a
        sheared column where grains lose contacts for a moment). O(N + M).
        """
        from yade import O  # noqa: E402  (yadescripts is the only YADE-side package)

        ids = np.asarray(self.grains, dtype=np.int64)
        pos = np.array([tuple(O.bodies[int(i)].state.pos) for i in ids], dtype=float).reshape(-1, 3)
        rad = np.array([O.bodies[int(i)].shape.radius for i in ids], dtype=float)
        nb = len(O.bodies)
        i1, i2 = [], []
        for I in O.interactions:
            if I.isReal:
                i1.append(I.id1)
                i2.append(I.id2)
        if self.floor_ids:
            bed = self._linked_to_floor(nb, i1, i2)[ids] if len(ids) else np.zeros(0, bool)
        else:
            ncont = np.bincount(np.asarray(i1 + i2, dtype=np.int64), minlength=nb)
            bed = ncont[ids] > 0 if len(ids) else np.zeros(0, bool)
        bed &= pos[:, self.axis] < self.pour_lo
        if all_bed:
            bed[:] = True
        surf = free_surface(pos[bed], rad[bed], self.axis, self.bed_lo, self.bed_hi,
                            self.lateral_axes, self.floor)
        top = float(np.max(pos[bed, self.axis] + rad[bed])) if np.any(bed) else self.floor
        meas = sphere_measure(rad, self.dim)
        v_bed = float(meas[bed].sum())
        v_flight = float(meas[~bed].sum())
        depth = surf - self.floor
        phi = v_bed / (self.area * depth) if depth > 3 * self.dmax else self.phi_guess
        phi = min(max(phi, 0.3), 0.95)
        projected = surf + v_flight / (phi * self.area)
        in_region = int(np.count_nonzero(pos[:, self.axis] >= self.pour_lo)) if len(ids) else 0
        self.last = dict(surface=surf, top=top, n_bed=int(np.count_nonzero(bed)),
                         n_flight=int(np.count_nonzero(~bed)), v_flight=v_flight, phi=phi,
                         projected=projected, in_region=in_region, pour_lo=self.pour_lo)
        return self.last

    def _linked_to_floor(self, nb, i1, i2):
        """(nb,) bool: bodies linked to the floor by a chain of contacts (connected components, O(N + M))."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        f = self.floor_ids
        a = np.concatenate([np.asarray(i1, dtype=np.int64), np.full(len(f) - 1, f[0], dtype=np.int64)])
        b = np.concatenate([np.asarray(i2, dtype=np.int64), np.asarray(f[1:], dtype=np.int64)])
        g = coo_matrix((np.ones(len(a)), (a, b)), shape=(nb, nb))
        _, lab = connected_components(g, directed=False)
        return lab == lab[f[0]]

    # ---------------------------------------------------------------- control
    def step(self):
        """Measure, move the region above the bed, pour if the projected fill is short of H.

        Returns the number of grains created. Call from a PyRunner.
        """
        m = self.measure()
        self.pouring = m["projected"] < self.target - self.tol
        if not self.pouring:
            return 0
        self.pour_lo = max(self.pour_lo, m["top"] + self.gap)
        lo = np.zeros(3)
        hi = np.zeros(3)
        for k, ax in enumerate(self.lateral_axes):
            lo[ax], hi[ax] = self.region_lat_lo[k], self.region_lat_hi[k]
            if self.periodic[ax]:
                hi[ax] = lo[ax] + (self.region_lat_hi[k] - self.region_lat_lo[k]) * (1 - 1e-9)
        lo[self.axis] = self.pour_lo + 0.5 * self.dmax
        hi[self.axis] = self.pour_lo + self.height - 0.5 * self.dmax
        if self.ceiling is not None:
            hi[self.axis] = min(hi[self.axis], self.ceiling - 0.5 * self.dmax)
        if hi[self.axis] <= lo[self.axis]:
            return 0  # the region is above the ceiling: nothing fits
        vol_region = float(np.prod([hi[a] - lo[a] + (self.dmax if not self.periodic[a] else 0.0)
                                    for a in range(self.dim)]))
        from yade import O  # noqa: E402

        ids = np.asarray(self.grains, dtype=np.int64)
        pos = np.array([tuple(O.bodies[int(i)].state.pos) for i in ids], dtype=float).reshape(-1, 3)
        rad = np.array([O.bodies[int(i)].shape.radius for i in ids], dtype=float)
        inside = np.ones(len(ids), dtype=bool)
        for a in range(self.dim):
            if not self.periodic[a]:
                inside &= (pos[:, a] >= lo[a] - 0.5 * self.dmax) & (pos[:, a] <= hi[a] + 0.5 * self.dmax)
        have = float(sphere_measure(rad[inside], self.dim).sum())
        want = self.fraction * vol_region - have
        # do not pour more than the fill still needs
        need = (self.target - m["projected"]) * m["phi"] * self.area
        want = min(want, need + float(sphere_measure(0.5 * self.dmax, self.dim)))
        if want <= 0:
            return 0
        per = [self.period[a] if self.periodic[a] else 0.0 for a in range(3)]
        p, r = place_spheres(lo, hi, want, self.rng, self.dmin, self.dmax, self.dim, pos, rad,
                             period=per, plane=self.plane)
        for pi, ri in zip(p, r):
            self.grains.append(int(self.make_grain(tuple(float(v) for v in pi), float(ri))))
        self.n_created += len(r)
        return len(r)

    @property
    def filled(self):
        """True when pouring has stopped, nothing is in flight and the free surface reached H - tol."""
        m = self.last
        return bool(m) and (not self.pouring) and m["n_flight"] == 0 and m["surface"] >= self.target - self.tol

    @property
    def region_top(self):
        """Highest coordinate along gravity that the pouring region can reach."""
        return self.target + self.gap + self.height + self.dmax
