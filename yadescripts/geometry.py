"""What the exporter needs to know of a scene's geometry: dim, periodic axes, percolation axes, gravity.

Every scene's geometry object (the 2D box of iso2d and pointforce2d,
:class:`Box`; the periodic channel of uniaxial2d and shear2d,
:class:`yadescripts.channel.Channel`; the 3D plane-shear cell of shear3d,
:class:`Geometry` itself; the silos, :class:`yadescripts.silo.SiloGeometry`)
carries

* ``dim`` (2 or 3), ``periodic`` ((3,) bool: the axes periodic FOR THE
  ANALYSIS; YADE's cell is periodic along all three), ``perc_axes`` (the axes
  along which percolation is tested) and ``gravity`` ((3,) vector);
* ``walls``: the scene's particle walls in index order.

:func:`yadescripts.snapshot.export_state` and
:meth:`yadescripts.scene.StepLimit.partial_state` take it instead of the
same keyword arguments at every call.
"""

from __future__ import annotations

import math

NO_GRAVITY = (0.0, 0.0, 0.0)


class Geometry:
    """dim, periodic axes, percolation axes, gravity and walls of a scene (see the module docstring)."""

    dim = 2
    perc_axes = ()
    periodic = (False, False, False)
    gravity = NO_GRAVITY

    def __init__(self, dim, perc_axes, periodic=(False, False, False), gravity=NO_GRAVITY, walls=(), **extra):
        self.dim, self.perc_axes = int(dim), tuple(perc_axes)
        self.periodic, self.gravity = tuple(periodic), tuple(gravity)
        self.walls = list(walls)
        self.__dict__.update(extra)   # what the scene's stage needs besides (grains, guard, n, ...)

    def export_kw(self) -> dict:
        """The keyword arguments of :class:`granperc.state.State` these attributes stand for."""
        return dict(dim=self.dim, perc_axes=tuple(self.perc_axes), periodic=tuple(self.periodic),
                    gravity=tuple(self.gravity))


class Box(Geometry):
    """A 2D region bounded by line walls (:func:`yadescripts.walls.line_wall`).

    iso2d: four walls x-, x+, y-, y+ (percolation along x and y, no gravity);
    pointforce2d: x-, x+ and the floor y- under gravity along -y
    (percolation along y). ``grains``, ``diam`` and ``guard`` are set by the
    scene's builder; ``n`` is the number of grains.
    """

    def __init__(self, walls, perc_axes, gravity=NO_GRAVITY, n=0, diam=None, grains=None, guard=None):
        super().__init__(2, perc_axes, gravity=gravity, walls=walls)
        self.n, self.diam, self.grains, self.guard = n, diam, grains, guard

    def side(self, axis) -> float:
        """Distance between the inner faces of the two walls bounding ``axis``."""
        lo = [w for w in self.walls if w.axis == axis and w.side < 0][0]
        hi = [w for w in self.walls if w.axis == axis and w.side > 0][0]
        return hi.face() - lo.face()

    def gap(self) -> float:
        """The compression's gap of a box with walls x-, x+, y-, y+: sqrt(box area)."""
        W = self.walls
        return math.sqrt((W[1].face() - W[0].face()) * (W[3].face() - W[2].face()))

    def size_meta(self) -> dict:
        """State metadata of the box's size: ``box_side``, the distances between facing walls (x, y)."""
        W = self.walls
        return dict(box_side=[W[1].face() - W[0].face(), W[3].face() - W[2].face()])

    @staticmethod
    def area(size) -> float:
        """Area of a :meth:`size_meta`."""
        return size["box_side"][0] * size["box_side"][1]

    @staticmethod
    def size_text(size) -> str:
        """A :meth:`size_meta` for the summary line."""
        return f"box = {size['box_side'][0]:.3f} x {size['box_side'][1]:.3f}"
