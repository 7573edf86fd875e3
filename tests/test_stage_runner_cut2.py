"""Issue 30, cut 2 of the stage runner: :func:`yadescripts.stop.grain_pass` keeps each grain's State, mass and
inertia from one call to the next (``stop._grain_rows``) and reads each vector as one tuple.

One real YADE run (40 grains on a particle wall under gravity, spinning): at several steps the fast pass
is compared value for value (the float bits) with the plain loop of cut 1 (``stop.grain_pass_plain``) and
with this file's own copy of the KE expression, and the KE mean (its sum now by ``functools.reduce``) with a
loop's; also after ``O.saveTmp`` / ``O.loadTmp`` (every State replaced: a stale cache would read the frozen
old States), after grains are added to the id list, and after a grain of the list is erased.
"""


from conftest import small_wall_scene, yade_printed

SCRIPT = r'''
import struct
''' + small_wall_scene(5) + r'''
for i in ids:
    O.bodies[i].state.angVel = tuple(rng.normal(size=3) * (0, 0, 1))

def bits(x):
    return struct.pack("<d", x)

def flat(d):
    return [bits(v) for v in d["ke"]] + [bits(v) for v in d["v2"]] + [bits(c) for p in d["pos"] for c in p]

def ke_own(ids):
    out = []
    for i in ids:
        s = O.bodies[i].state
        v, w, inertia = s.vel, s.angVel, s.inertia
        out.append(0.5 * s.mass * v.squaredNorm() + 0.5 * (inertia[0] * w[0] ** 2 + inertia[1] * w[1] ** 2
                                                            + inertia[2] * w[2] ** 2))
    return [bits(v) for v in out]

def loop_mean(values):
    t = 0.0
    for v in values:
        t += v
    return t / len(values)

checks = []
def compare(tag, ids):
    fast = stop.grain_pass(ids)
    plain = stop.grain_pass_plain(ids)
    checks.append(dict(tag=tag, n=len(ids), same=flat(fast) == flat(plain),
                       ke_own=[bits(v) for v in fast["ke"]] == ke_own(ids),
                       rows=len(stop._ROWS), moving=sum(v > 0 for v in fast["v2"]),
                       ke_mean_same=bits(stop.ke_per_grain(ids)) == bits(loop_mean(plain["ke"])),
                       ke=stop.ke_per_grain(ids)))

for k in range(4):
    O.run(2000, True)
    compare(f"run{k}", ids)
O.saveTmp("cut2")
O.run(1500, True)
compare("before-load", ids)
O.loadTmp("cut2")
for i in ids:      # the loaded scene moves on differently from the old States kept in the cache
    O.bodies[i].state.vel = tuple(rng.normal(size=3) * (1, 1, 0))
O.run(300, True)
compare("after-load", ids)
more = packers.add_grains(cp, packers.dilute_positions(5, (1.0, 14.0, 0.0), (9.0, 16.0, 0.0), rng, 1.3, 2),
                          packers.diameters(5, rng), 2)
ids2 = list(ids) + list(more)
O.run(300, True)
compare("grown", ids2)
O.bodies.erase(ids2[0])
ids3 = ids2[1:]
O.run(300, True)
compare("erased-first", ids3)
print("CUT2 " + repr(checks))
'''


def test_fast_grain_pass_equals_the_plain_loop(tmp_path):
    checks = yade_printed(tmp_path, SCRIPT, "CUT2")
    assert [c["tag"] for c in checks] == ["run0", "run1", "run2", "run3", "before-load", "after-load", "grown",
                                          "erased-first"]
    for c in checks:
        assert c["same"], c          # ke, v2 and pos: the same float bits as cut 1's loop
        assert c["ke_own"], c        # and as this file's own copy of the expression
        assert c["ke_mean_same"], c  # the mean: the same left-to-right sum as the loop
        assert c["moving"] > 0, c    # the comparison is on moving grains, not on zeros
        assert c["rows"] >= c["n"], c  # the fast path kept its rows (it was used)
    assert checks[-3]["rows"] == 40    # O.loadTmp: the rows were read again (not 40 stale + ...)
    assert checks[-2]["n"] == 45 and checks[-1]["n"] == 44
