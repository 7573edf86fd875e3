"""2D channel: a monolayer periodic along x between two particle walls normal to y.

The set-up shared by the uniaxial-compression and plane-shear scenes
(scenarios/uniaxial2d.py, scenarios/shear2d.py; SPEC section 2): the period
is L rounded to an integer (each wall is L touching spheres of diameter 1),
the number of grains is N = phiEst aspect L^2 / (pi <d^2>/4), and the grains
start dilute (area fraction phi0, centre spacing >= ``spacing``) in a gap H0
between the walls. YADE's cell is periodic along all three axes, so the cell
is made taller than the wall gap (y) and thicker than twice the largest
bounding box (z): only x acts as periodic. Building is O(N + L).
"""

from __future__ import annotations

from dataclasses import dataclass

from . import guard, packers, walls
from .geometry import Geometry


@dataclass
class Channel(Geometry):
    """What :func:`build_channel` made: a 2D geometry periodic along x, percolation along y, no gravity.

    Attributes
    ----------
    Lx : float
        Period along x.
    n : int
        Number of grains.
    H0 : float
        Initial gap between the walls' inner faces.
    Ly, Lz : float
        Cell size along y and z.
    diam : (n,) float
        Grain diameters.
    grains : list of int
        Grain ids.
    walls : list of ParticleWall
        The walls ``y-`` and ``y+``.
    guard : yadescripts.guard.Guard
        Stability guard on the grains (box: the cell along y and z).
    """

    Lx: float
    n: int
    H0: float
    Ly: float
    Lz: float
    diam: object
    grains: list
    walls: list
    guard: object

    dim = 2
    perc_axes = (1,)
    periodic = (True, False, False)

    def gap(self) -> float:
        """Distance between the walls' inner faces."""
        return self.walls[1].face() - self.walls[0].face()

    def size_meta(self) -> dict:
        """State metadata of the channel's size: ``gap``."""
        return dict(gap=self.gap())

    def area(self, size) -> float:
        """Area of a :meth:`size_meta` (period times gap)."""
        return self.Lx * size["gap"]

    @staticmethod
    def size_text(size) -> str:
        """A :meth:`size_meta` for the summary line."""
        return f"gap = {size['gap']:.3f}"


def build_channel(scene, cp, t, rng) -> Channel:
    """Build the periodic cell, the dilute grains and the two walls from the scene's table ``t``.

    Uses ``t.L``, ``t.aspect``, ``t.phiEst``, ``t.phi0``, ``t.spacing``,
    ``t.dMin``, ``t.dMax`` and ``t.maxOverlap``; draws from ``rng`` (centres,
    then diameters). Exits with status 2 on an impossible pack.
    """
    from yade import O
    Lx = float(round(t.L))
    n = packers.n_for_fraction((Lx, t.aspect * Lx), t.phiEst, 2, t.dMin, t.dMax)
    H0 = n * packers.mean_area(t.dMin, t.dMax) / (t.phi0 * Lx)
    rmax, wr, y0, zc = 0.5 * t.dMax, 0.5, 3.0, 2.5
    Ly, Lz = H0 + 2 * y0 + 4.0, 5.0
    O.periodic = True
    O.cell.setBox(Lx, Ly, Lz)
    diam, grains = packers.dilute_grains(scene, cp, n, (0.0, y0 + wr + rmax, zc), (Lx, y0 + wr + H0 - rmax, zc),
                                         rng, t.spacing, t.dMin, t.dMax, 2, periodic=(True, False, False))
    W = [walls.line_wall(cp, "y-", 1, -1, y0, 0, 0.0, Lx, periodic=True, z=zc),
         walls.line_wall(cp, "y+", 1, +1, y0 + 2 * wr + H0, 0, 0.0, Lx, periodic=True, z=zc)]
    inf = float("inf")
    grd = guard.Guard(grains, (-inf, 0.0, 0.0), (inf, Ly, Lz), max_overlap=t.maxOverlap,
                      follow=[(1, W[0], W[1])])   # the wall pair may drift along y as a whole
    return Channel(Lx, n, H0, Ly, Lz, diam, grains, W, grd)
