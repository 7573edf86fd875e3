"""Permanent forces of the scenes, remembered for the restart checkpoints (:mod:`yadescripts.restart`).

YADE's ``O.save`` does not keep permanent forces (``O.forces.setPermF``), and
reading them back from YADE before a step has synced the force container is
not safe (it reads past the container's end). Every permanent force of the
scenes (the force-driven walls, :meth:`yadescripts.walls.ParticleWall.set_force`;
the point force, :func:`yadescripts.controllers.point_force`) is set through
:func:`set_perm_force`, which records it in :data:`PERM_FORCES`; a checkpoint
stores that dict and sets the forces again after ``O.load``.
"""

from __future__ import annotations

#: {body id: force} of every permanent force set through :func:`set_perm_force` (``O.save`` does not keep them)
PERM_FORCES: dict = {}


def set_perm_force(body_id: int, force) -> None:
    """``O.forces.setPermF(body_id, force)``, remembered in :data:`PERM_FORCES` for the restart checkpoints.

    Every permanent force of the scenes goes through here (force-driven walls, the point force): YADE's
    ``O.save`` does not keep them, and reading them back from YADE before a step has synced the force
    container is not safe.
    """
    from yade import O
    f = tuple(float(x) for x in force)
    PERM_FORCES[int(body_id)] = f
    O.forces.setPermF(int(body_id), f)
