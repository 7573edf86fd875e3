"""Silo geometry shared by the silo and sheared-column scenes (SPEC section 2).

A silo of width 2W between two particle side walls, on a particle floor,
under gravity:

* 2D (:func:`build_silo` with ``dim=2``): an aperiodic monolayer in the x-y
  plane, side walls normal to x (lines of spheres), floor normal to y,
  gravity along -y;
* 3D (``dim=3``): periodic along x with period L, side walls normal to y
  (triangular lattices), floor normal to z, gravity along -z. A YADE
  periodic cell is periodic along all three axes, so the cell is made wider
  than the side walls' span and taller than the pouring region by a margin;
  no grain can then meet a wall's periodic image.

Coordinates: the walls' centre planes are at 0.5 and 2W + 1.5 along the
lateral walled axis (inner faces at 1 and 2W + 1), the floor's centre plane at
0.5 (top face at 1); fill heights are measured from the floor face.

The side walls reach the top of the highest pouring region, so a grain can
leave the silo only through the (absent) lid. Building is O(number of wall
spheres): O(L H / d^2) in 3D, O(H / d) in 2D.

Also here: :func:`make_rain` (the scenes' raining inserter,
:class:`yadescripts.rain.Rain`, from their parameter table),
:func:`wall_top_needed` and :func:`wall_profile` (binned force per unit area
of the grains on a wall: the wall shear stress profile), and what the three
silo scenes (silo2d, silo3d, column3d) share: :func:`silo_checks` (their
parameter checks) and :class:`SiloFill` (their pour -> settle stages).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

from . import guard as guard_
from . import inertial, progress_lines, stop
from . import walls as W_
from .snapshot import checkpoint, export_state
from .scene import Stage, report_cost

#: Margin (d_p) between the walls' outer spheres and the periodic cell's faces.
CELL_MARGIN = 3.0


@dataclass
class SiloGeometry:
    """What :func:`build_silo` made.

    Attributes
    ----------
    dim : int
        2 or 3.
    gaxis : int
        Gravity axis (gravity points to -gaxis): 1 in 2D, 2 in 3D.
    waxis : int
        Axis normal to the side walls: 0 in 2D, 1 in 3D.
    paxis : int or None
        Periodic axis (0 in 3D, None in 2D).
    width : float
        2W, distance between the side walls' inner faces.
    length : float or None
        L, the period along ``paxis`` (3D).
    floor : float
        Coordinate of the floor's top face along ``gaxis``.
    wall_top : float
        Height the side walls reach.
    left, right, bottom : ParticleWall
        The side walls (low and high side of ``waxis``) and the floor.
    cell : (3,) float or None
        Periodic cell size (3D).
    """

    dim: int
    gaxis: int
    waxis: int
    paxis: object
    width: float
    length: object
    floor: float
    wall_top: float
    left: object
    right: object
    bottom: object
    cell: object = None

    @property
    def inner_lo(self) -> float:
        """Inner face of the low side wall along ``waxis``."""
        return 1.0

    @property
    def inner_hi(self) -> float:
        """Inner face of the high side wall along ``waxis``."""
        return 1.0 + self.width

    def lateral_extent(self):
        """(lo, hi) lists along the lateral axes in increasing axis order (for :class:`yadescripts.rain.Rain`)."""
        if self.dim == 2:
            return [self.inner_lo], [self.inner_hi]
        return [0.0, self.inner_lo], [self.length, self.inner_hi]

    @property
    def periodic(self):
        """(3,) bool: periodic axes (of the saved state)."""
        p = [False, False, False]
        if self.paxis is not None:
            p[self.paxis] = True
        return tuple(p)

    @property
    def perc_axes(self):
        """Percolation axes of the saved state: the gravity axis."""
        return (self.gaxis,)

    @property
    def walls(self):
        """The side walls and the floor."""
        return [self.left, self.right, self.bottom]

    def period(self):
        """(3,) cell size along every axis (zeros in 2D)."""
        return [0.0, 0.0, 0.0] if self.cell is None else list(self.cell)

    @property
    def gravity(self):
        """Gravity vector, magnitude g = 1 along -gaxis."""
        v = [0.0, 0.0, 0.0]
        v[self.gaxis] = -1.0
        return tuple(v)

    def wall_spheres(self) -> int:
        """Number of spheres of the two side walls and the floor."""
        return sum(len(w.members) for w in (self.left, self.right, self.bottom))


def build_silo(cp, dim, width, wall_top, length=None, d_wall=1.0):
    """Build the silo walls (and, in 3D, the periodic cell); return a :class:`SiloGeometry`.

    Parameters
    ----------
    cp : yadescripts.model.ContactParams
        Contact parameters (wall material).
    dim : int
        2 or 3.
    width : float
        2W, inner width between the side walls (> 2 d_p).
    wall_top : float
        Height (above the floor face) the side walls must reach.
    length : float
        3D only: period L along x (>= 3 d_p).
    d_wall : float
        Wall sphere diameter (SPEC: d_p).
    """
    from yade import O
    if dim not in (2, 3):
        raise ValueError(f"silo: dim must be 2 or 3, got {dim}")
    if not width > 2.0:
        raise ValueError(f"silo: width 2W = {width} must exceed 2 d_p")
    r = 0.5 * d_wall
    lo_c, hi_c = 1.0 - r, 1.0 + width + r  # side wall centre planes
    floor_c = 1.0 - r
    top = 1.0 + float(wall_top)
    mat = W_.wall_material(cp)
    if dim == 2:
        left = W_.line_wall(cp, "x-", 0, -1, lo_c, 1, floor_c + d_wall, top, d=d_wall, material=mat)
        right = W_.line_wall(cp, "x+", 0, +1, hi_c, 1, floor_c + d_wall, top, d=d_wall, material=mat)
        bottom = W_.line_wall(cp, "y-", 1, -1, floor_c, 0, lo_c, hi_c, d=d_wall, material=mat)
        return SiloGeometry(2, 1, 0, None, float(width), None, 1.0, top, left, right, bottom)
    if length is None or not length >= 3.0:
        raise ValueError(f"silo: 3D period L = {length} must be >= 3 d_p")
    cell = np.array([float(length), hi_c + r + CELL_MARGIN, top + CELL_MARGIN + d_wall])
    O.periodic = True
    O.cell.setBox(*cell)
    left = W_.lattice_wall(cp, "y-", 1, -1, lo_c, 0, (0.0, length), 2, (floor_c + d_wall, top),
                           d=d_wall, periodic1=True, material=mat)
    right = W_.lattice_wall(cp, "y+", 1, +1, hi_c, 0, (0.0, length), 2, (floor_c + d_wall, top),
                            d=d_wall, periodic1=True, material=mat)
    bottom = W_.lattice_wall(cp, "z-", 2, -1, floor_c, 0, (0.0, length), 1, (lo_c, hi_c),
                             d=d_wall, periodic1=True, material=mat)
    return SiloGeometry(3, 2, 1, 0, float(width), float(length), 1.0, top, left, right, bottom, cell=cell)


def make_rain(geom, cp, t, seed):
    """The :class:`yadescripts.rain.Rain` of a silo scene, from its parameter table ``t``.

    Uses the table's ``height`` (H), ``pourFraction``, ``pourGap`` and
    ``pourHeight`` (region height as a fraction of H), ``dMin``, ``dMax``;
    grains are created with :func:`yadescripts.model.add_grain` (own material,
    grain mask, 2D constraint).
    """
    from .model import add_grain
    from .rain import Rain
    lo, hi = geom.lateral_extent()
    dim = geom.dim

    def make(pos, r):
        return add_grain(cp, pos, 2.0 * r, dim)

    return Rain(dim, geom.gaxis, lo, hi, list(geom.periodic), geom.period(), geom.floor, float(t.height),
                make, gap=float(t.pourGap), height=float(t.pourHeight) * float(t.height),
                fraction=float(t.pourFraction), dmin=float(t.dMin), dmax=float(t.dMax), seed=int(seed),
                floor_ids=geom.bottom.members, ceiling=geom.wall_top)


def wall_top_needed(t):
    """Side-wall height (above the floor face) that contains every pouring region of table ``t``."""
    return float(t.height) * (1.0 + float(t.pourHeight)) + float(t.pourGap) + 2.0 * float(t.dMax) + 1.0


def wall_profile(wall, gaxis, floor, top, bin_width, extent):
    """Stress profile along a wall: forces of the grains on its spheres summed in bins of height.

    Parameters
    ----------
    wall : ParticleWall
        The wall.
    gaxis : int
        Vertical (gravity) axis.
    floor, top : float
        Height range binned (floor face to free surface).
    bin_width : float
        Bin height (SPEC: ~11 d_p at paper scale).
    extent : float
        Wall width normal to the bins (the period L in 3D; 1 d_p, the unit
        depth, in 2D), so a bin's area is ``bin_width * extent``.

    Returns
    -------
    z : (B,) float
        Bin centres (height above the floor face).
    stress : (B, 3) float
        Force per unit area of the grains on the wall in each bin, by axis
        (the component along ``gaxis`` is the wall shear stress sigma_yz of
        SPEC section 4; along the wall normal the normal stress).

    Notes
    -----
    O(number of wall spheres). Call from a PyRunner after the
    InteractionLoop so that O.forces holds this step's contact forces.
    """
    from yade import O
    nb = max(int(np.floor((top - floor) / bin_width)), 1)
    edges = floor + bin_width * np.arange(nb + 1)
    f = np.zeros((nb, 3))
    for m in wall.members:
        h = O.bodies[m].state.pos[gaxis]
        k = int(np.floor((h - floor) / bin_width))
        if 0 <= k < nb:
            f[k] += np.asarray(O.forces.f(m))
    return 0.5 * (edges[:-1] + edges[1:]) - floor, f / (bin_width * extent)


def silo_checks(dim, middle=(), fraction="area"):
    """The :func:`yadescripts.params.read_params` checks of a silo scene.

    Geometry and pouring (width, in 3D length, height, pourFraction, pourGap,
    pourHeight), then the scene's own ``middle`` checks, then the run control
    (tMax, checkDt, binWidth, maxOverlap, maxSteps). ``fraction`` names the
    pouring fraction in its message ("area" or "volume").
    """
    head = [("width", lambda v, p: v >= 2 * p["dMax"] + 0.2, "silo width 2W must exceed two grain diameters")]
    if dim == 3:
        head.append(("length", lambda v, p: v >= 3, "period L must be >= 3 d_p"))
    head += [
        ("height", lambda v, p: v >= 2 * p["dMax"], "fill height must be at least two grain diameters"),
        ("pourFraction", lambda v: 0 < v <= 0.3, f"pouring {fraction} fraction must be in (0, 0.3]"),
        ("pourGap", lambda v, p: v >= p["dMax"], "pouring gap must be >= dMax"),
        ("pourHeight", lambda v, p: v * p["height"] >= 2 * p["dMax"],
         "pouring region (pourHeight x H) must be >= 2 dMax tall"),
    ]
    tail = (
        ("tMax", lambda v: v > 0, "must be > 0"),
        ("checkDt", lambda v: v > 0, "must be > 0"),
        ("binWidth", lambda v: v > 0, "must be > 0"),
        ("maxOverlap", lambda v: v > 0, "must be > 0"),
        ("maxSteps", lambda v: int(v) >= 0, "must be >= 0"),
    )
    return tuple(head) + tuple(middle) + tail


class SiloFill(Stage):
    """The pour -> settle stages of a silo scene: the ONE stage runner of silo2d and silo3d.

    Builds the silo (:func:`build_silo`; in 3D periodic along x with period
    ``t.length``), its raining inserter (:func:`make_rain`) and the stability
    guard watching the growing list of rained grains. Each stage-runner call
    (:meth:`step`, then the ``maxSteps`` check) does :meth:`advance` (pour or
    measure the bed, guard), :meth:`report` (every ``t.reportDt``) and
    :meth:`settled` (True once KE/grain < ``ke_stop`` with the silo still
    filled; back to pouring when the fill dropped; failure past ``t.tMax``);
    once settled, :meth:`export_settled` writes the state and the left wall's
    profile and the run ends. A stage that goes on after the fill
    (:class:`ShearedColumn`) sets :attr:`phase` to its own stage name; from
    then on the bed is measured with every grain counted as bed and tMax no
    longer applies. Cost per call: O(N + M) (measurement, guard, KE).

    Parameters
    ----------
    scene : str
        Scene name (messages, metadata).
    t : yade.params.table
        The scene's table (width, height, pour*, dMin, dMax, seed, tMax,
        checkDt, reportDt, binWidth, maxOverlap, maxSteps; length in 3D).
    params : dict
        The parameters (metadata).
    cp : yadescripts.model.ContactParams
        Contact parameters.
    out : yadescripts.naming.Output
        The run's files (state ``TAG.npz``, profile ``TAG-profile.csv``).
    dim : int
        2 or 3.
    ke_stop : float
        Settled when KE/grain < ke_stop [m_p g d_p].
    """

    check_run = True   # no partial state: a maxSteps stop ends the run with no state

    def __init__(self, scene, t, params, cp, out, dim, ke_stop):
        length = t.length if dim == 3 else None
        geom = build_silo(cp, dim, t.width, wall_top_needed(t), length=length)
        super().__init__(scene, t, params, cp, out, geom)
        self.ke_stop = ke_stop
        self.rain = make_rain(geom, cp, t, int(t.seed))
        if dim == 2:
            lo, hi = (0.0, 0.0, -1.0), (t.width + 2.0, geom.wall_top + 2.0, 1.0)
        else:
            lo, hi = (-math.inf, 0.0, 0.0), (math.inf, t.width + 2.0, geom.wall_top + 2.0)
        self.guard = guard_.Guard([], lo, hi, max_overlap=t.maxOverlap)
        self.guard.ids = self.rain.grains  # the guard watches the growing list of rained grains
        #: floor area (2D: per unit depth); progress lines show the floor's normal stress
        self.floor_area = t.width if dim == 2 else (t.width * t.length)
        #: wall width normal to the profile bins (the period L in 3D, unit depth in 2D)
        self.extent = 1.0 if dim == 2 else t.length
        self.phase = "pour"
        self.next_report = 0.0
        self.result = None  # summary of the settled silo (export_settled)
        self.state = out.state()

    def describe(self, extra=""):
        """The start-up line: size, time step, restitutions, wall spheres."""
        t, g, cp = self.t, self.geom, self.cp
        size = f"2W = {t.width:g}, " + (f"L = {t.length:g}, " if g.dim == 3 else "") + f"H = {t.height:g}, "
        print(f"[{self.scene}] {size}{extra}dt = {self.dt:.4g} (t_coll/{t.dtDiv:g}), "
              f"e_n(pair) = {cp.restitution(0.5):.4f}, e_n(wall) = {cp.restitution(1.0):.4f}, "
              f"wall spheres = {g.wall_spheres()}")
        sys.stdout.flush()

    def step(self):
        """One call of a plain silo: pour (raining insertion) -> settle (KE/grain) -> export."""
        from yade import O
        if self.pour_and_settle(O.time, self.state, self.out.path("-profile.csv"), self.params):
            O.pause()

    def done(self, wall):
        """After the run: the summary of the settled silo, the state and the cost line."""
        self.print_done(self.state)
        report_cost(self.scene, wall)

    def advance(self):
        """Pour (or measure the bed) and run the guard; return (measurement, KE/grain), None on failure."""
        rain = self.rain
        if self.phase == "pour":
            rain.step()
            if rain.filled:
                self.phase = "settle"
        else:
            rain.measure(all_bed=self.phase not in ("pour", "settle"))
        ke = stop.ke_per_grain(rain.grains)
        if not self.guard.check(ke if self.phase != "pour" else None):
            return None
        return rain.last, ke

    def report(self, tm, ke, m, strain=None, sa=None, target="target"):
        """Every ``t.reportDt``: the progress line (floor normal stress) and a line on the fill."""
        from yade import O
        if tm < self.next_report:
            return
        g = self.geom
        self.next_report += self.t.reportDt
        progress_lines.report(self.scene, self.phase, tm, O.iter, ke, stress=g.bottom.normal_load() / self.floor_area,
                              overlap=self.guard.largest_overlap, strain=strain, sa=sa)
        print(f"[{self.scene}]   grains = {len(self.rain.grains)}, in flight = {m['n_flight']}, "
              f"free surface = {m['surface'] - g.floor:.3f} ({target} {self.t.height:g})")
        sys.stdout.flush()

    def settled(self, tm, ke, m) -> bool:
        """True when settling ends (KE/grain < ke_stop, silo still filled); fails the run past tMax."""
        t = self.t
        if self.phase == "settle" and ke < self.ke_stop:
            if self.rain.filled:
                return True
            self.phase = "pour"  # something moved again: keep settling / pouring
        elif self.phase in ("pour", "settle") and tm > t.tMax:
            guard_.fail(f"not filled/settled: phase {self.phase}, free surface {m['surface'] - self.geom.floor:.3f} "
                        f"(target {t.height:g}), {m['n_flight']} grains in flight, KE/grain = {ke:.3g} "
                        f"(target {self.ke_stop:g}) at t = {tm:.4g} > tMax = {t.tMax:g}")
        return False

    def pour_and_settle(self, tm, state_path, profile_path, params) -> bool:
        """One stage-runner call of a plain silo (pour -> settle -> export); True once the state is written.

        :meth:`advance`, :meth:`report` with the local gravity inertial number
        (:func:`yadescripts.inertial.gravity_inertial`, as Sa = I^2; deposition
        is dynamic by design, so no warning), :meth:`settled`, and
        :meth:`export_settled` when settled.
        """
        got = self.advance()
        if got is None:
            return False
        m, ke = got
        sa = None
        if tm >= self.next_report:
            sa = inertial.gravity_inertial(self.rain.grains, m["surface"] - self.geom.floor, m["phi"],
                                           self.geom.dim) ** 2
        self.report(tm, ke, m, sa=sa)
        if self.settled(tm, ke, m):
            self.export_settled(state_path, profile_path, params, ke, m)
            return True
        return False

    def profile(self, wall, surf):
        """:func:`wall_profile` of ``wall`` from the floor up to ``surf`` in bins of ``t.binWidth``."""
        return wall_profile(wall, self.geom.gaxis, self.geom.floor, surf, self.t.binWidth, self.extent)

    def box_hi(self, surf):
        """``box_hi`` of the saved state: the free surface along the gravity axis."""
        hi = [None, None, None]
        hi[self.geom.gaxis] = surf
        return tuple(hi)

    def export_settled(self, state_path, profile_path, params, ke, m):
        """Write the left wall's profile CSV and the settled state; return the summary :attr:`result`.

        The summary holds ke, fill (fill height), contacts and region
        (grains left in the pouring region); :meth:`print_done` prints it.
        """
        g = self.geom
        surf = m["surface"]
        z, prof = self.profile(g.left, surf)
        np.savetxt(profile_path, np.column_stack([z, prof]), delimiter=",", header="height,sx,sy,sz", comments="")
        st = export_state(state_path, self.scene, params, g, box_hi=self.box_hi(surf), boundary_width=1.0,
                          extra_meta=dict(max_overlap=self.guard.largest_overlap, ke_per_grain=ke,
                                          fill_height=surf - g.floor, free_surface=surf, floor=g.floor,
                                          target_height=self.t.height, n_grains=len(self.rain.grains),
                                          in_pouring_region=m["in_region"], pour_region_lo=m["pour_lo"],
                                          n_flight=m["n_flight"]))
        self.result = dict(ke=ke, fill=surf - g.floor, contacts=st.n_contacts, region=m["in_region"])
        return self.result

    def print_done(self, state_path):
        """After the run: the summary line of the settled silo and the state's path."""
        from yade import O
        r = self.result
        print(f"[{self.scene}] done: t = {O.time:.4g}, steps = {O.iter}, grains = {len(self.rain.grains)}, "
              f"fill height = {r['fill']:.3f} (target {self.t.height:g}), KE/grain = {r['ke']:.3g}, "
              f"grains left in the pouring region = {r['region']}, contacts = {r['contacts']}")
        print(f"[{self.scene}] state: {state_path}")


class ShearedColumn(SiloFill):
    """column3d: the 3D silo fill, then one side wall moving along the periodic axis; states in steady state.

    After :class:`SiloFill`'s pour and settle (KE/grain < ``t.keSettle``) the
    side wall ``y+`` moves at ``t.Vw`` along x while ``y-`` stays fixed; the
    shear strain is Vw t / 2W. From ``t.strainSteady`` on a state is written
    every ``t.strainEvery`` until ``t.strainEnd``
    (:class:`yadescripts.stop.StrainSchedule`), each with the CSV profile of the
    force per unit area of the grains on the STATIONARY wall
    (``TAG-NNN-profile.csv``); :meth:`done` writes the profile averaged over
    every call in steady state (``TAG-profile-mean.csv``). The Savage number
    uses gammadot = Vw / 2W and the mean normal stress on the stationary wall.
    """

    HEADER = "height,sx,sy,sz"

    def __init__(self, scene, t, params, cp, out):
        super().__init__(scene, t, params, cp, out, 3, t.keSettle)
        self.still, self.moving = self.geom.left, self.geom.right   # y- stays, y+ moves along x
        self.schedule = stop.StrainSchedule(t.strainSteady, t.strainEvery, t.strainEnd)  # states in steady state
        self.inertial = inertial.Monitor(scene)  # one "not quasistatic" warning per stage
        self.prof, self.fill_heights = [], []   # wall profiles and fill heights of every call in steady state
        self.surf0 = self.x0 = None

    def step(self):
        """One call: pour -> settle -> shear (moving side wall) -> states in steady state."""
        from yade import O
        t, geom = self.t, self.geom
        tm = O.time
        got = self.advance()
        if got is None:
            return
        m, ke = got
        surf = m["surface"]
        strain = sa = None
        if self.phase == "shear":
            strain = float(O.bodies[self.moving.clump].state.pos[0] - self.x0) / t.width
            sig = self.still.normal_load() / (t.length * max(surf - geom.floor, 1.0))
            sa = inertial.savage(t.Vw / t.width, sig, dim=3)
            self.inertial.update("shear", math.sqrt(sa), tm, what="moving wall too fast: lower Vw")
            if strain >= t.strainSteady:
                z, pr = self.profile(self.still, surf)
                self.prof.append((z, pr))
                self.fill_heights.append(surf - geom.floor)
        if sa is None and tm >= self.next_report:
            # fill (pour, settle): local gravity definition, reported as Sa = I^2, no warning (deposition)
            sa = inertial.gravity_inertial(self.rain.grains, surf - geom.floor, m["phi"], 3) ** 2
        self.report(tm, ke, m, strain=strain, sa=sa if sa is not None and math.isfinite(sa) else None,
                    target="fill target")
        if self.settled(tm, ke, m):
            self.surf0 = surf
            self.x0 = float(O.bodies[self.moving.clump].state.pos[0])
            checkpoint(self.out.path("-settled.checkpoint.yade.gz"))
            self.moving.drive(vel=(t.Vw, 0.0, 0.0))
            self.phase = "shear"
            print(f"[{self.scene}] settled: {len(self.rain.grains)} grains, free surface {surf - geom.floor:.3f} "
                  f"at t = {tm:.4g}; wall {self.moving.name} now moves at {t.Vw:g} along x")
            sys.stdout.flush()
        elif self.phase == "shear" and self.schedule.due(strain):
            z, pr = self.profile(self.still, surf)
            base = self.out.path(f"-{self.schedule.k:03d}")
            np.savetxt(base + "-profile.csv", np.column_stack([z, pr]), delimiter=",", header=self.HEADER,
                       comments="")
            vm = tuple(O.bodies[self.moving.clump].state.vel)
            vs = tuple(O.bodies[self.still.clump].state.vel)
            export_state(base + ".npz", self.scene, self.params, geom, box_hi=self.box_hi(surf), boundary_width=1.0,
                         extra_meta=dict(max_overlap=self.guard.largest_overlap, strain=strain,
                                         gammadot=t.Vw / t.width, wall_velocity=t.Vw, moving_wall=self.moving.name,
                                         stationary_wall=self.still.name, moving_wall_velocity=vm,
                                         stationary_wall_velocity=vs, free_surface=surf,
                                         fill_height=surf - geom.floor, settled_fill_height=self.surf0 - geom.floor,
                                         dilation=surf - self.surf0, floor=geom.floor, savage=sa,
                                         inertial=math.sqrt(sa), profile_height=z.tolist(),
                                         profile_stress=pr.tolist(), ke_per_grain=ke, n_grains=len(self.rain.grains)))
            self.schedule.saved((base + ".npz", strain, surf - geom.floor, sa))

    def done(self, wall):
        """After the run: the mean profile CSV, the summary, the steady-state check, the states, the cost."""
        from yade import O
        geom, prof = self.geom, self.prof
        nb = min(len(z) for z, _ in prof)
        zmean = prof[0][0][:nb]
        pmean = np.mean([pr[:nb] for _, pr in prof], axis=0)
        np.savetxt(self.out.path("-profile-mean.csv"), np.column_stack([zmean, pmean]), delimiter=",",
                   header=self.HEADER, comments="")
        print(f"[{self.scene}] done: t = {O.time:.4g}, steps = {O.iter}, grains = {len(self.rain.grains)}, "
              f"fill height settled {self.surf0 - geom.floor:.3f} -> sheared {self.schedule.states[-1][2]:.3f}; "
              f"mean wall shear stress sigma_yz on {self.still.name} (steady state, {len(prof)} samples): "
              + ", ".join(f"{a:.3g}" for a in pmean[:, geom.gaxis]))
        fh = np.asarray(self.fill_heights)
        if len(fh) >= 4:  # steady-state check: the column stops dilating
            h1, h2 = fh[: len(fh) // 2].mean(), fh[len(fh) // 2:].mean()
            print(f"[{self.scene}] steady-state check: mean fill height {h1:.4g} (first half) vs {h2:.4g} "
                  f"(second half) of the steady-state samples"
                  + ("  WARNING: still dilating (> 0.5 d_p); raise strainSteady/strainEnd" if abs(h2 - h1) > 0.5
                     else ""))
        for path, strain, height, sa in self.schedule.states:
            print(f"[{self.scene}] state: {path}  strain = {strain:.3f}  fill height = {height:.3f}  Sa = {sa:.3e}")
        report_cost(self.scene, wall)
