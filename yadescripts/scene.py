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
:class:`Stage` is the base of the stage classes (compression, plane shear,
silo fill): the time step, the engines with the ONE PyRunner, the run.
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

        The state is :func:`yadescripts.snapshot.export_state` of ``params`` in
        the geometry ``geom`` with ``export_kw`` and metadata ``partial=True``
        and the KE/grain ``ke``.
        """
        from yade import O
        from .snapshot import export_state
        if not self.reached():
            return False
        self.partial = path
        export_state(path, self.scene, params, geom, extra_meta=dict(partial=True, ke_per_grain=ke), status="partial",
                     **export_kw)
        O.pause()
        return True


def run(limit: StepLimit, restart=None) -> float:
    """Run the scene to its end; return the wall time [s].

    With ``restart`` (:class:`yadescripts.restart.Restart`), every pause it
    asked for writes a restart checkpoint and the run goes on from it; its
    files are removed when the run ends. Exits with 2 after a refused write
    (:func:`yadescripts.naming.may_write`), with
    :data:`yadescripts.guard.EXIT_FAILURE` after a recorded failure and
    with 0 after a step-limit stop (printing what was stopped).
    """
    from yade import O
    w0 = time.time()
    while True:
        O.run()
        O.wait()
        if restart is None or not restart.due:
            break
        restart.write_and_reload()
    wall = time.time() - w0
    if restart is not None:
        from . import restart as restart_
        restart_.remove(restart.base)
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


from .restart import RUNNER_NAME  # noqa: E402 (the stage's name in the PyRunner's namespace)


class Stage:
    """The base of the stage classes (compression, plane shear, silo fill): ONE PyRunner calls it.

    A scene builds its geometry, then one stage object, then calls
    :meth:`start` (time step ``cp.dt(t.dtDiv)``, the canonical engine list
    with gravity from the geometry and the ONE PyRunner, labelled
    ``stageRunner``, every
    ``t.checkEvery`` steps or every ``t.checkDt`` time units) and
    :meth:`run` (runs to the end with the exits of :func:`run`, writes the
    checkpoint, calls :meth:`done` with the wall time and exits 0).
    Subclasses define :meth:`step` (one PyRunner call) and :meth:`done`;
    phases and counters are attributes of the object.

    Parameters
    ----------
    scene : str
        Scene name.
    t : yade.params.table
        The scene's parameters (attribute access).
    params : dict
        The same, for metadata (:func:`yadescripts.params.read_params`).
    cp : yadescripts.model.ContactParams
        Contact parameters.
    out : yadescripts.naming.Output
        The run's files.
    geom : yadescripts.geometry.Geometry
        The scene's geometry (dim, periodic and percolation axes, gravity, walls).
    """

    #: :meth:`StepLimit.check_run` after every call (scenes with no partial state)
    check_run = False

    def __init__(self, scene, t, params, cp, out, geom):
        self.scene, self.t, self.params, self.cp, self.out, self.geom = scene, t, params, cp, out, geom
        self.limit = StepLimit(scene, t.maxSteps)
        self.period = self.dt = None
        from .restart import Restart
        self.restart = Restart(self, getattr(t, "checkpointEvery", 0.0))

    def start(self):
        """Set the time step and the engines (the ONE PyRunner calling this object)."""
        import __main__
        from yade import O, PyRunner
        from .model import engines
        O.dt = self.dt = self.cp.dt(self.t.dtDiv)
        if hasattr(self.t, "checkEvery"):
            self.period = int(self.t.checkEvery)
        else:
            self.period = max(1, int(round(self.t.checkDt / O.dt)))
        setattr(__main__, RUNNER_NAME, self)
        O.engines = engines([PyRunner(command=f"{RUNNER_NAME}()", iterPeriod=self.period, label="stageRunner")],
                            gravity=self.geom.gravity)

    def __call__(self):
        self.step()
        if self.check_run:
            self.limit.check_run()
        self.restart.poll()

    def step(self):  # pragma: no cover - defined by every stage
        raise NotImplementedError

    def done(self, wall):
        """After the run: the scene's summary lines (``wall``: wall time of the run [s])."""

    def run(self):
        """Continue from a restart checkpoint if there is one, run to the end (:func:`run`), write the final
        checkpoint, print :meth:`done` and exit 0."""
        from .snapshot import checkpoint
        self.restart.resume()
        wall = run(self.limit, self.restart)
        checkpoint(self.out.path(".checkpoint.yade.gz"))
        self.done(wall)
        sys.stdout.flush()
        sys.exit(0)


def report_cost(scene: str, wall: float) -> None:
    """Print the cost line: wall time, steps, bodies and body-steps per second."""
    from yade import O
    print(f"[{scene}] cost: {wall:.1f} s wall time for {O.iter} steps of {len(O.bodies)} bodies "
          f"({len(O.bodies) * O.iter / max(wall, 1e-9):.3g} body-steps/s)")
    sys.stdout.flush()

