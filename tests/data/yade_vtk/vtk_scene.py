"""A tiny YADE scene written by VTKRecorder (and by the granperc exporter at the same step).

Run as ``yade -n -x tests/data/yade_vtk/vtk_scene.py OUTDIR CASE`` (tests/test_yade_vtk.py
does, in a temporary directory), CASE one of

* ``box``: a 2D box, 36 grains between four particle walls (yadescripts.walls.line_wall, one
  clump each), settled 300 steps under gravity; writes ``box-spheres.300.vtu`` and
  ``box-intrs.300.vtp`` (VTKRecorder, recorders spheres intr ids mask clumpids) and
  ``box-reference.npz`` (yadescripts.snapshot.export_state at the same step: the reference);
* ``min``: the same scene and step with recorders=['spheres', 'intr'] only (``min-*``);
* ``peri``: a periodic cell with a contact across the x boundary (``peri-*``).

The recorded step runs with NewtonIntegrator dead and all velocities zero, so the positions
VTKRecorder writes (state.pos) and those the exporter writes (pos - vel dt) are the same and
both see the forces of that step.

Debian's YADE 2023.02a (an MPI build) writes the intrs .vtp completely and then crashes in
VTKRecorder's parallel (.pvtp) writer (segmentation fault, exit 139): the recorder is therefore
the last engine of the last step, after the exporter, and "vtk_scene: exported" is printed
before it runs.
"""

import os
import sys

import numpy as np
from yade import O, PyRunner, VTKRecorder

from yadescripts import walls as W
from yadescripts.snapshot import export_state
from yadescripts.geometry import Box
from yadescripts.model import FAST_DEFAULTS, MODEL_DEFAULTS, ContactParams, add_grain, engines

out = sys.argv[1] if len(sys.argv) > 1 else "."
case = sys.argv[2] if len(sys.argv) > 2 else "box"
os.makedirs(out, exist_ok=True)
params = dict(MODEL_DEFAULTS)
params.update(FAST_DEFAULTS)
cp = ContactParams.from_table(params)
rng = np.random.default_rng(7)


def exported():
    print("vtk_scene: exported", flush=True)


if case in ("box", "min"):
    W.reset_registry()
    nx, ny = 6, 6
    walls = [
        W.line_wall(cp, "x-", 0, -1, position=-1.0, along=1, lo=0.0, hi=ny + 1.0),
        W.line_wall(cp, "x+", 0, 1, position=float(nx), along=1, lo=0.0, hi=ny + 1.0),
        W.line_wall(cp, "y-", 1, -1, position=0.0, along=0, lo=0.0, hi=nx - 1.0),
        W.line_wall(cp, "y+", 1, 1, position=ny + 1.0, along=0, lo=0.0, hi=nx - 1.0),
    ]
    for j in range(ny):
        for i in range(nx):
            add_grain(cp, (i + rng.uniform(-0.01, 0.01), j + 1.0, 0.0), rng.uniform(0.99, 1.03), dim=2)
    O.engines = engines(gravity=(0.0, -1.0, 0.0))
    O.dt = cp.dt(params["dtDiv"])
    O.run(300, True)
    for b in O.bodies:
        if b is not None:
            b.state.vel = (0.0, 0.0, 0.0)
            b.state.angVel = (0.0, 0.0, 0.0)
    geom = Box(walls, perc_axes=(0, 1), gravity=(0.0, -1.0, 0.0))

    def export():
        if case == "box":
            export_state(os.path.join(out, "box-reference.npz"), "vtk-test", params, geom)
        exported()

    recorders = ["spheres", "intr", "ids", "mask", "clumpids"] if case == "box" else ["spheres", "intr"]
    O.engines = O.engines + [PyRunner(command="export()", iterPeriod=1),
                             VTKRecorder(fileName=os.path.join(out, case + "-"), recorders=recorders, iterPeriod=1)]
    O.engines[3].dead = True  # NewtonIntegrator: positions stay those the forces were computed from
    O.run(1, True)
elif case == "peri":
    O.periodic = True
    O.cell.setBox(4.0, 4.0, 4.0)
    for x in (0.3, 1.25, 2.2, 3.35):  # the pair 3.35 - (0.3 + 4) touches across the x boundary
        add_grain(cp, (x, 2.0, 2.0), 1.0, dim=3)
    O.engines = engines()
    O.dt = 1e-5
    O.run(1, True)
    O.engines = O.engines + [PyRunner(command="exported()", iterPeriod=1),
                             VTKRecorder(fileName=os.path.join(out, "peri-"), recorders=["spheres", "intr", "ids"],
                                         iterPeriod=1)]
    O.run(1, True)
else:
    raise SystemExit(f"vtk_scene: unknown case {case!r} (box, min, peri)")
