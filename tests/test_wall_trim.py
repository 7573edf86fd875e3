"""Issue 15, the walls sized to the box: ParticleWall.trim and iso2d's Compression.trim_walls (real YADE runs)."""

import ast
import os

import numpy as np

from conftest import REPO, run_scene, run_yade

TRIM = r'''
from yade import O
from yadescripts import walls
from yadescripts.model import ContactParams, engines
cp = ContactParams()
w = walls.line_wall(cp, "x-", 0, -1, -0.5, 1, -0.5, 19.5)
w.drive(force=3.0)
O.bodies[w.clump].state.vel = (0.25, 0.0, 0.0)
O.engines = engines()
O.dt = 1e-3
O.run(10, True)
m0, n0 = O.bodies[w.clump].state.mass, len(w.members)
keep = {m: tuple(O.bodies[m].state.pos) for m in w.members if 4.9 <= O.bodies[m].state.pos[1] <= 12.1}
x0, v0 = w.position(), O.bodies[w.clump].state.vel[0]
gone = w.trim(1, 4.9, 12.1)
same_pos = all(tuple(O.bodies[m].state.pos) == p for m, p in keep.items())
x1 = w.position()
O.run(100, True)
reg = [v for v in walls.all_walls() if v.clump == w.clump][0]
print("TRIM " + repr(dict(n0=n0, gone=gone, n1=len(w.members), kept=sorted(keep) == sorted(w.members),
      same_pos=same_pos,
      m0=m0, m1=O.bodies[w.clump].state.mass, v0=v0, v1=O.bodies[w.clump].state.vel[0],
      x0=x0, x1=x1, dx=w.position() - x1, reg=len(reg.members))))
'''


def test_trim_keeps_the_wall_and_its_mass(tmp_path):
    script = tmp_path / "trim.py"
    script.write_text(TRIM)
    p = run_yade(str(script), cwd=str(tmp_path), timeout=300)
    line = [x for x in p.stdout.splitlines() if x.startswith("TRIM ")]
    assert line, p.stdout[-3000:]
    r = ast.literal_eval(line[-1][len("TRIM "):])
    # spheres at y = -0.5 ... 19.5; those at 5.5 ... 11.5 are kept
    assert r["n0"] == 21 and r["gone"] == 14 and r["n1"] == 7 and r["kept"] and r["same_pos"]
    assert abs(r["m0"] - 21.0) < 1e-9 and r["m1"] == r["m0"]   # the wall's mass (21 spheres of mass 1) is kept
    assert r["x1"] == r["x0"] and r["v1"] > r["v0"] > 0.25
    # 100 leapfrog steps (dt 1e-3) of a free wall of mass 21 pushed by 3 (with mass 7: dx larger by 1.4e-3)
    a = 3.0 / r["m0"]
    assert abs(r["dx"] - (r["v0"] * 0.1 + a * 1e-6 * 5050)) < 1e-9
    assert r["reg"] == 7                               # the registry (O.tags) knows the new members


def test_iso2d_walls_sized_to_the_box(tmp_path):
    p = run_scene("iso2d", dict(L=6.0, tRamp=3.0, tMax=200.0, reportDt=2.0, maxOverlap=0.05, keStop=1e-4,
                                keGrains="bearing", seed=2), tmp_path)
    assert p.returncode == 0, p.stdout[-3000:]
    import sys
    sys.path.insert(0, REPO)
    from granperc.state import load_state
    import glob
    st = load_state([f for f in glob.glob(os.path.join(str(tmp_path), "iso2d-L6-seed2*.npz"))][0])
    w = np.asarray(st.wall)
    # the dilute start's walls span L0 + 1 = 18.2 (20 spheres each); at the end each spans the box across
    # (about 6-7 d_p) plus 2 x 2 d_p of margin and at most 1 d_p of lag
    n = [int((w == k).sum()) for k in range(4)]
    assert all(8 <= k <= 14 for k in n), n
    # every contact with a wall sphere is with one that is still there, and the walls' extent covers the box
    for k, wall in enumerate(st.walls):
        along = 1 - wall.axis
        c = np.asarray(st.pos)[w == k, along]
        g = np.asarray(st.pos)[w < 0, along]
        assert c.min() < g.min() - 1.0 and c.max() > g.max() + 1.0
