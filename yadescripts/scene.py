"""Running a scene: the ``maxSteps`` step limit, the run itself with clean exits, the cost line.

Every scene (``scenarios/*.py``) has a ``maxSteps`` parameter: > 0 stops the
run after that many steps (a check run of a large table). Two kinds of stop:

* :meth:`StepLimit.check_run` (silo and 3D scenes): called after the stage
  runner's work; the run stops with no final state;
* :meth:`StepLimit.partial_state` (2D scenes): called inside the stage
  runner; the run stops after writing a ``-partial`` state.

:func:`run` then runs the scene to its end (``O.run(); O.wait()``), exits 2
after a refused write (a state of other parameters at a target name,
:func:`yadescripts.naming.exit_refused`), exits non-zero with the guard's
message after a failure (:func:`yadescripts.guard.exit_status`) and exits 0
with a one-line note
after a step-limit stop; otherwise it returns the wall time.
:func:`report_cost` prints the cost line (body-steps per second).
"""

from __future__ import annotations

import sys
import time

from . import guard, naming, stop


class StepLimit:
    """The ``maxSteps`` stop of one scene.

    Parameters
    ----------
    scene : str
        Scene name (messages).
    max_steps : int or float
        The table's ``maxSteps``; 0 (or less): no limit.
    """

    def __init__(self, scene, max_steps):
        self.scene, self.max_steps = scene, max_steps
        self.stopped_at = None   # step of a check-run stop
        self.partial = None      # path of the partial state of a partial stop

    def reached(self) -> bool:
        """True when the limit is set and the current step is at or past it."""
        from yade import O
        return bool(self.max_steps and O.iter >= self.max_steps)

    def check_run(self) -> None:
        """After the stage work: at the limit (and unless the run failed) pause; no state is written."""
        from yade import O
        if self.reached() and not guard.failed():
            self.stopped_at = O.iter
            O.pause()

    def partial_state(self, path, params, ke, geom, **export_kw) -> bool:
        """At the limit: write the partial state to ``path``, pause and return True (else False).

        The state is :func:`yadescripts.export.export_state` of ``params`` in
        the geometry ``geom`` with ``export_kw`` and metadata ``partial=True``
        and the KE/grain ``ke``.
        """
        from yade import O
        from .export import export_state
        if not self.reached():
            return False
        self.partial = path
        export_state(path, self.scene, params, geom, extra_meta=dict(partial=True, ke_per_grain=ke), **export_kw)
        O.pause()
        return True


def run(limit: StepLimit) -> float:
    """Run the scene to its end; return the wall time [s].

    Exits with 2 after a refused write (:func:`yadescripts.naming.may_write`),
    with :data:`yadescripts.guard.EXIT_FAILURE` after a recorded failure and
    with 0 after a step-limit stop (printing what was stopped).
    """
    from yade import O
    w0 = time.time()
    O.run()
    O.wait()
    wall = time.time() - w0
    naming.exit_refused()
    guard.exit_status()
    if limit.stopped_at is not None:
        print(f"[{limit.scene}] check run: stopped at step {limit.stopped_at} (maxSteps = {int(limit.max_steps)}), "
              f"t = {O.time:.4g}, grains = {len(stop.grain_ids())}; no final state written")
        sys.stdout.flush()
        sys.exit(0)
    if limit.partial is not None:
        print(f"[{limit.scene}] stopped at maxSteps = {int(limit.max_steps)} (t = {O.time:.4g}): partial state "
              f"{limit.partial} (a check run, not a result)")
        sys.exit(0)
    return wall


def report_cost(scene: str, wall: float) -> None:
    """Print the cost line: wall time, steps, bodies and body-steps per second."""
    from yade import O
    print(f"[{scene}] cost: {wall:.1f} s wall time for {O.iter} steps of {len(O.bodies)} bodies "
          f"({len(O.bodies) * O.iter / max(wall, 1e-9):.3g} body-steps/s)")
    sys.stdout.flush()

