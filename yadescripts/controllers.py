"""Loading controllers (SPEC section 2), called from a scene's stage PyRunner.

* :func:`ramp`: linear ramp from 0 to a target over a ramp time, then hold.
* :class:`StressControl`: force-driven walls at a (ramped) normal stress:
  every call sets each wall's inward force to ``sigma(t) * A`` where A is the
  wall's current loaded length (2D, per unit depth d_p) or area (3D) between
  the inner faces of the walls bounding the other axes, or the cell period
  along periodic axes. Updating A keeps the STRESS, not only the force, at the
  target as the box shrinks (isotropic compression) - the wall stress of the
  saved state is then within the tolerance of the target.
* :func:`point_force`: a permanent force on one grain.

Costs: O(number of wall spheres) per call.
"""

from __future__ import annotations

import numpy as np


def ramp(t: float, t_ramp: float, target: float) -> float:
    """``target * min(t / t_ramp, 1)`` (``t_ramp <= 0``: the target at once)."""
    if t_ramp <= 0:
        return float(target)
    return float(target) * min(max(t / t_ramp, 0.0), 1.0)


def loaded_extent(wall, walls, dim: int, periods=None) -> float:
    """Length (2D) or area (3D) over which ``wall`` is loaded.

    Along each in-plane axis b != wall.axis (b < dim): the distance between the
    inner faces of the two walls bounding b, else ``periods[b]`` (periodic
    axis or given width). Per unit depth d_p in 2D.
    """
    ext = 1.0
    for b in range(dim):
        if b == wall.axis:
            continue
        pair = [w for w in walls if w.axis == b]
        if len(pair) == 2:
            lo = [w for w in pair if w.side < 0][0]
            hi = [w for w in pair if w.side > 0][0]
            ext *= hi.face() - lo.face()
        elif periods is not None and periods[b] is not None:
            ext *= float(periods[b])
        else:
            raise ValueError(f"loaded_extent: no pair of walls nor period along axis {'xyz'[b]}")
    return ext


class StressControl:
    """Drive ``walls`` with inward force ``sigma * loaded_extent`` (see module docstring).

    Parameters
    ----------
    walls : list of ParticleWall
        Walls to drive (force-driven along their axis).
    all_walls : list of ParticleWall
        Every wall of the scene (to measure the loaded extent).
    dim : int
        2 or 3.
    periods : sequence of 3 (float or None)
        Cell period along periodic axes.
    vel : dict or None
        wall name -> imposed tangential velocity vector (plane shear).
    """

    def __init__(self, walls, all_walls, dim, periods=None, vel=None):
        self.walls, self.all, self.dim = list(walls), list(all_walls), int(dim)
        self.periods = periods
        vel = vel or {}
        for w in self.walls:
            w.drive(force=0.0, vel=vel.get(w.name))

    def apply(self, sigma: float, common: bool = False, v_max: float = 0.0) -> None:
        """Set every driven wall's inward force to ``sigma`` times its loaded extent.

        ``v_max > 0`` also caps each driven wall's inward speed at ``v_max``
        (its velocity along its axis is clipped at every call): the walls of
        a dilute pack, pushed by a force nothing resists yet, otherwise gain
        speed as sigma t^2 / (2 t_ramp) and hit the grains hard (impact
        overlaps ~ v sqrt(m_eff/k_n)). Once the pack carries the load the
        walls move far slower than any sensible cap, which then does nothing.

        ``common=True`` uses the MEAN extent of the driven walls for all of
        them (equal forces). Use it while the walls close in on a dilute
        pack: with per-wall extents the force on the x walls grows with the
        y extent and vice versa, a positive feedback that makes the box
        rectangular before the grains jam.
        """
        ext = [loaded_extent(w, self.all, self.dim, self.periods) for w in self.walls]
        if common:
            ext = [float(np.mean(ext))] * len(ext)
        for w, e in zip(self.walls, ext):
            w.set_force(sigma * e)
        if v_max > 0:
            from yade import O
            for w in self.walls:
                st = O.bodies[w.clump].state
                v = st.vel
                if -w.side * v[w.axis] > v_max:
                    v[w.axis] = -w.side * v_max
                    st.vel = v

    def stress(self, w) -> float:
        """Normal stress the grains exert on wall ``w`` (contact force / loaded extent)."""
        return w.normal_load() / loaded_extent(w, self.all, self.dim, self.periods)


def point_force(body_id: int, force) -> None:
    """Apply a permanent force vector on one grain (``O.forces.setPermF``, through
    :func:`yadescripts.forces.set_perm_force`)."""
    from .forces import set_perm_force
    set_perm_force(body_id, force)
