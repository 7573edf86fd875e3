"""Particle walls: rows of fixed spheres of diameter d_p (SPEC section 1).

A wall is ONE YADE clump of touching spheres (members) of diameter ``d``
(default d_p = 1): a line in 2D (:func:`line_wall`), a triangular lattice in 3D
(:func:`lattice_wall`). Driving modes, set with :meth:`ParticleWall.drive`:

* ``fixed``: all DOFs blocked, velocity zero;
* ``force``: free along the wall's own axis (its normal), a permanent force
  pushes it inward (``O.forces.setPermF`` on the clump; NOT saved by
  ``O.save``: re-apply after ``O.load``); other DOFs blocked;
* ``velocity``: all DOFs blocked and ``state.vel`` imposed.

``drive(force=F, vel=(vx, 0, 0))`` combines both (the plane-shear walls:
constant normal force along the axis, imposed tangential velocity).

Members have groupMask :data:`yadescripts.model.WALL_MASK` and the shared
``cn = cs = 0`` wall material, so wall-wall pairs never interact (also between
different walls, e.g. at the corners of a box) and grain-wall contacts use the
grain-grain law with infinite wall mass. The clump's mass is the members'
nominal mass (``d^3`` each); it matters only for force-driven walls.

Walls are recorded in ``O.tags['granperc_walls']`` (JSON) so the exporter and
a reloaded checkpoint find them; :func:`all_walls` returns them in index order
(the wall index stored in saved states).
"""

from __future__ import annotations

import json
import math

import numpy as np

from .model import WALL_MASK, ContactParams, wall_material

_TAG = "granperc_walls"


class ParticleWall:
    """One particle wall (a clump of spheres) bounding side ``side`` of axis ``axis``.

    Attributes
    ----------
    name : str
        Label, e.g. ``"y-"``.
    axis : int
        Axis whose side the wall bounds (its normal).
    side : int
        -1 low side, +1 high side; the inward normal is ``-side`` along ``axis``.
    clump : int
        YADE id of the clump body.
    members : list of int
        YADE ids of the wall spheres.
    radius : float
        Radius of the wall spheres.
    """

    def __init__(self, name, axis, side, clump, members, radius, mode="fixed"):
        self.name, self.axis, self.side = str(name), int(axis), int(side)
        self.clump, self.members, self.radius = int(clump), [int(m) for m in members], float(radius)
        self.mode = mode

    # ---------------------------------------------------------------- state
    def position(self) -> float:
        """Coordinate of the wall spheres' centres along :attr:`axis`."""
        from yade import O
        return float(O.bodies[self.clump].state.pos[self.axis])

    def face(self) -> float:
        """Coordinate of the inner face (centre line + radius toward the grains)."""
        return self.position() - self.side * self.radius

    def axis_force(self, axis: int) -> float:
        """Component ``axis`` of the total force on the members from their contacts.

        ``utils.sumForces(members, e_axis)``: one C++ loop over the members, the same left-to-right sum of
        the same floats as summing ``O.forces.f(m)[axis]`` in Python (the dot product with a unit vector
        adds only zeros). Read after the step's InteractionLoop (a PyRunner).
        """
        from yade import utils
        e = [0.0, 0.0, 0.0]
        e[int(axis)] = 1.0
        return float(utils.sumForces(self.members, tuple(e)))

    def contact_force(self):
        """(3,) total force on the members from their contacts (numpy array; :meth:`axis_force` per axis)."""
        return np.array([self.axis_force(a) for a in range(3)])

    def normal_load(self) -> float:
        """Force the grains exert on the wall along its outward normal (>= 0 when pressed)."""
        return float(self.side * self.axis_force(self.axis))

    # -------------------------------------------------------------- driving
    def drive(self, force=None, vel=None):
        """Set the driving mode.

        Parameters
        ----------
        force : float or None
            Inward force magnitude along :attr:`axis` (the wall is then free
            along its axis). ``None``: the axis DOF is blocked.
        vel : sequence of 3 floats or None
            Imposed velocity of the blocked DOFs (default zero).
        """
        from yade import O
        st = O.bodies[self.clump].state
        blocked = "xyzXYZ"
        if force is not None:
            blocked = blocked.replace("xyz"[self.axis], "")
        st.blockedDOFs = blocked
        v = [0.0, 0.0, 0.0] if vel is None else [float(x) for x in vel]
        if force is not None:
            v[self.axis] = float(st.vel[self.axis])  # keep the integrated normal velocity
        st.vel = tuple(v)
        st.angVel = (0.0, 0.0, 0.0)
        self.set_force(0.0 if force is None else force)
        self.mode = "fixed" if force is None and vel is None else ("force" if vel is None else
                                                                    ("velocity" if force is None else "force+velocity"))
        _save_registry()

    def set_force(self, force: float):
        """Permanent inward force of magnitude ``force`` on the clump (re-apply after O.load)."""
        from .forces import set_perm_force
        f = [0.0, 0.0, 0.0]
        f[self.axis] = -self.side * float(force)
        set_perm_force(self.clump, f)

    def as_dict(self) -> dict:
        """JSON-serialisable description (stored in O.tags and state metadata)."""
        return dict(name=self.name, axis=self.axis, side=self.side, clump=self.clump,
                    members=self.members, radius=self.radius, mode=self.mode)


_WALLS: list = []


def _save_registry():
    from yade import O
    O.tags[_TAG] = json.dumps([w.as_dict() for w in _WALLS])


def all_walls():
    """The walls of the current scene, in index order (reloaded from O.tags if needed)."""
    global _WALLS
    if not _WALLS:
        from yade import O
        try:
            raw = O.tags[_TAG]
        except (KeyError, IndexError):
            raw = ""
        if raw:
            _WALLS = [ParticleWall(**d) for d in json.loads(raw)]
    return list(_WALLS)


def reset_registry():
    """Forget all walls (call after O.reset())."""
    _WALLS.clear()


def _register(name, axis, side, spheres, radius):
    from yade import O
    for b in spheres:
        b.groupMask = WALL_MASK
    clump, members = O.bodies.appendClumped(spheres)
    w = ParticleWall(name, axis, side, clump, members, radius)
    _WALLS.append(w)
    w.drive()  # fixed until a controller says otherwise
    return w


def line_wall(cp: ContactParams, name, axis, side, position, along, lo, hi,
              d=1.0, periodic=False, z=0.0, material=None) -> ParticleWall:
    """A 2D wall: a line of touching spheres of diameter ``d``.

    Parameters
    ----------
    cp : ContactParams
        Contact parameters (for the wall material, if ``material`` is None).
    name, axis, side :
        Label, bounded axis (the wall's normal) and side (-1/+1).
    position : float
        Coordinate of the sphere centres along ``axis``.
    along : int
        Axis along which the line runs.
    lo, hi : float
        Extent along ``along``. Non-periodic: spheres at lo, lo + d, ... up to
        >= hi. Periodic (``periodic=True``, hi - lo = the period): n =
        round((hi - lo)/d) spheres spaced exactly (hi - lo)/n.
    z : float
        Coordinate along the third (out-of-plane) axis.
    """
    from yade import utils
    mat = wall_material(cp) if material is None else material
    if hi <= lo:
        raise ValueError(f"line_wall {name}: hi ({hi}) must exceed lo ({lo})")
    if periodic:
        n = max(int(round((hi - lo) / d)), 1)
        coords = lo + (np.arange(n) + 0.5) * (hi - lo) / n
    else:
        n = int(math.ceil((hi - lo) / d - 1e-9)) + 1
        coords = lo + np.arange(n) * d
    third = 3 - axis - along
    spheres = []
    for c in coords:
        p = [0.0, 0.0, 0.0]
        p[axis], p[along], p[third] = position, c, z
        spheres.append(utils.sphere(tuple(p), 0.5 * d, material=mat))
    return _register(name, axis, side, spheres, 0.5 * d)


def lattice_wall(cp: ContactParams, name, axis, side, position, a1, range1, a2, range2,
                 d=1.0, periodic1=False, periodic2=False, material=None) -> ParticleWall:
    """A 3D wall: a triangular lattice of touching spheres of diameter ``d`` in a plane.

    Rows run along axis ``a1`` (spacing d, every other row shifted by d/2) and
    are stacked along ``a2`` (spacing d sqrt(3)/2). Along a periodic
    direction the count is rounded to fit the period exactly (an even number
    of rows along a periodic ``a2``), so spheres touch to within the rounding.

    Parameters
    ----------
    position : float
        Coordinate of the centres along ``axis`` (the wall normal).
    a1, a2 : int
        In-plane axes; ``range1``, ``range2`` their (lo, hi) extents.
    """
    from yade import utils
    mat = wall_material(cp) if material is None else material
    (lo1, hi1), (lo2, hi2) = range1, range2
    if hi1 <= lo1 or hi2 <= lo2:
        raise ValueError(f"lattice_wall {name}: empty extent {range1}, {range2}")
    h = d * math.sqrt(3.0) / 2.0
    if periodic1:
        n1 = max(int(round((hi1 - lo1) / d)), 1)
        s1 = (hi1 - lo1) / n1
    else:
        n1 = int(math.ceil((hi1 - lo1) / d - 1e-9)) + 1
        s1 = d
    if periodic2:
        n2 = max(2 * int(round((hi2 - lo2) / (2 * h))), 2)
        s2 = (hi2 - lo2) / n2
    else:
        n2 = int(math.ceil((hi2 - lo2) / h - 1e-9)) + 1
        s2 = h
    spheres = []
    for j in range(n2):
        shift = 0.5 * s1 * (j % 2)
        for i in range(n1):
            p = [0.0, 0.0, 0.0]
            p[axis] = position
            p[a1] = lo1 + i * s1 + shift + (0.5 * s1 if periodic1 else 0.0)
            p[a2] = lo2 + j * s2 + (0.5 * s2 if periodic2 else 0.0)
            spheres.append(utils.sphere(tuple(p), 0.5 * d, material=mat))
    return _register(name, axis, side, spheres, 0.5 * d)

