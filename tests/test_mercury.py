"""MercuryDPM reader and writer (granperc.io.mercury) on fixtures written from granperc states and by hand."""

import importlib.util
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from granperc.errors import StateError
from granperc.io.formats import guess_format, read_state
from granperc.io.mercury import read_mercury, write_mercury
from granperc.analysis.percolation import Percolation
from granperc.state import Wall, load_state

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "mercury")
EXACT = ("ids", "pos", "radius", "mass", "wall", "contacts", "fn", "cpoint", "box_lo", "box_hi", "periodic",
         "dim", "perc_axes")


def fixture_module():
    spec = importlib.util.spec_from_file_location("mercury_fixture", os.path.join(DATA, "make_mercury_fixture.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def path(name):
    return os.path.join(DATA, name)


@pytest.mark.parametrize("name, make, kwargs", [
    ("box3d", "state_3d", {"periodic": "xy"}),
    ("column2d", "state_2d", {}),
])
def test_committed_fixture_round_trip_exact(tmp_path, name, make, kwargs):
    st = getattr(fixture_module(), make)()
    wt = {k + 1: f"{w.name}:{'xyz'[w.axis]}{'-' if w.side < 0 else '+'}" for k, w in enumerate(st.walls)}
    back = read_mercury(path(name + ".data"), path(name + ".fstat"), wall_types=wt, **kwargs)
    for f in EXACT:
        assert np.array_equal(getattr(back, f), getattr(st, f)), f
    np.testing.assert_allclose(back.ft, st.ft, rtol=1e-15, atol=1e-300)  # magnitude x direction: to rounding
    assert back.walls == st.walls
    assert back.meta["mercury"]["virtual_wall_particles"] == 0 and back.meta["mercury"]["fstat_version"] == 1
    assert Percolation().compute(back).r_span_max == Percolation().compute(st).r_span_max
    # the writer is deterministic: the committed files are what it writes
    wt2 = write_mercury(st, tmp_path / "x.data", tmp_path / "x.fstat", time=2.5 if name == "box3d" else 0.75)
    assert wt2 == wt
    assert (tmp_path / "x.data").read_text() == open(path(name + ".data")).read()
    assert (tmp_path / "x.fstat").read_text() == open(path(name + ".fstat")).read()


def test_pairs_written_twice_read_once():
    text = open(path("box3d.fstat")).read().splitlines()[3:]
    st = read_mercury(path("box3d.data"), path("box3d.fstat"), wall_types={1: "z-", 2: "z+"}, periodic="xy")
    grain_pairs = sum(1 for a, b in st.wall[st.contact_index()].tolist() if a < 0 and b < 0)
    assert len(text) == 2 * grain_pairs + (st.n_contacts - grain_pairs)  # wall particles are fixed: one line


def test_hand_checked_2d():
    """hand2d: 2D header 'N time xmin ymin xmax ymax', rows 'x y vx vy rad q omega info', two infinite walls.

    Grains 0 (1, 0.5), 1 (1, 1.5), 2 (1.2, 2.5), radius 0.5; wall j=-1 (the floor, contact point (1, 0)) and
    j=-2 (the lid, contact point (1.2, 3)); pairs 0-1 and 1-2 written twice, walls once.
    """
    st = read_mercury(path("hand2d.data"), path("hand2d.fstat"))
    assert st.dim == 2 and st.box_lo.tolist() == [0, 0, 0] and st.box_hi.tolist() == [2, 4, 0]
    assert st.meta["mercury"]["time"] == 0.5
    # virtual wall particles: mirror images of the particle through the contact point, ids N, N + 1
    assert st.ids.tolist() == [0, 1, 2, 3, 4]
    assert st.pos[:, :2].tolist() == [[1, 0.5], [1, 1.5], [1.2, 2.5], [1, -0.5], [1.2, 3.5]]
    assert st.radius.tolist() == [0.5] * 5 and st.wall.tolist() == [-1, -1, -1, 0, 1]
    assert st.walls == [Wall("wall0", 1, -1), Wall("wall1", 1, 1)]  # inferred: normals along y, sides
    assert st.perc_axes == (1,)
    assert st.contacts.tolist() == [[0, 3], [0, 1], [1, 2], [2, 4]]  # first line of each pair
    assert st.fn.tolist() == [3, 2, 1, 0.5]
    assert st.ft.tolist()[1] == [0.3, 0, 0]  # ft * t, on particle i
    assert st.cpoint[:, :2].tolist() == [[1, 0], [1, 1], [1.1, 2], [1.2, 3]]
    # the path floor-0-1-2-lid bends once by atan(0.2) at 1 and back at 2: r_span = cos = 1/sqrt(1.04)
    assert math.isclose(Percolation().compute(st).r_span_max, 1 / math.sqrt(1.04), rel_tol=1e-12)
    named = read_mercury(path("hand2d.data"), path("hand2d.fstat"), wall_types={-1: "floor:y-", -2: "lid:y+"})
    assert named.walls == [Wall("floor", 1, -1), Wall("lid", 1, 1)]
    # species 1 (particle 2) as a wall of its own: particle walls and infinite walls together
    sp = read_mercury(path("hand2d.data"), path("hand2d.fstat"), wall_types={1: "top:y+"})
    assert [w.name for w in sp.walls] == ["top", "wall0", "wall1"] and sp.wall.tolist()[:3] == [-1, -1, 0]


def test_multi_snapshot_and_time(tmp_path):
    d, f = open(path("hand2d.data")).read(), open(path("hand2d.fstat")).read()
    (tmp_path / "m.data").write_text(d.replace("3 0.5 ", "3 0.25 ") + d)
    (tmp_path / "m.fstat").write_text(f.replace("# 0.5 1", "# 0.25 1").replace("0.5 0 -1 1 0 0 0 0 3", "0.25 0 -1 1 0 0 0 0 9")
                                      + f)
    assert read_mercury(tmp_path / "m.data", tmp_path / "m.fstat").fn[0] == 3
    assert read_mercury(tmp_path / "m.data", tmp_path / "m.fstat", time=0.25).fn[0] == 9
    with pytest.raises(StateError, match="no snapshot at time 0.3"):
        read_mercury(tmp_path / "m.data", tmp_path / "m.fstat", time=0.3)


HAND_D, HAND_F = "hand2d.data", "hand2d.fstat"


@pytest.mark.parametrize("what, old, new, message", [
    ("data", "3 0.5 0 0 2 4", "4 0.5 0 0 2 4", "truncated"),
    ("data", "1 1.5 0 0 0.5 0 0 0", "1 1.5 0 0 0.5 0 0", "expected 8 columns"),
    ("data", "3 0.5 0 0 2 4", "3 0.5 0 0 2", "expected a MercuryDPM .data header"),
    ("data", "1.2 2.5 0", "1.2 abc 0", "non-numeric"),
    ("fstat", "# 0.5 1", "0.5 1", "expected a '# time version' header"),
    ("fstat", "# 0.5 1", "# 0.75 1", "times differ"),
    ("fstat", "0.5 1 2 1.1", "0.5 1 7 1.1", "names particle 1-7"),
    ("fstat", "0.5 2 -2 1.2 3 0 0 0 0.5 0 0 1 0 0 0 0", "0.5 2 -2 1.2 3 0 0 0 0.5 0 0.6 0.8 0 0 0 0",
     "not all along one axis"),
    ("fstat", "0.5 2 -2 1.2 3 0 0 0 0.5 0 0 1 0 0 0 0", "0.5 2 -2 1.2 3 0 0 0 0.5", "expected 16 columns"),
])
def test_bad_input_one_line(tmp_path, what, old, new, message):
    d, f = open(path(HAND_D)).read(), open(path(HAND_F)).read()
    if what == "data":
        assert old in d
        d = d.replace(old, new, 1)
    else:
        assert old in f
        f = f.replace(old, new, 1)
    (tmp_path / "h.data").write_text(d)
    (tmp_path / "h.fstat").write_text(f)
    with pytest.raises(StateError, match=message) as exc:
        read_mercury(tmp_path / "h.data", tmp_path / "h.fstat")
    assert "\n" not in str(exc.value) and str(tmp_path) in str(exc.value)


def test_registry_and_cli(tmp_path):
    assert guess_format([path(HAND_F), path(HAND_D)]) == "mercury"
    st = read_state([path(HAND_F), path(HAND_D)])  # any order
    assert st.n_contacts == 4
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = tmp_path / "s.npz"
    p = subprocess.run([sys.executable, "-m", "granperc.cli", "convert", path(HAND_D), path(HAND_F), "-o", str(out),
                        "--wall-type=-1=floor:y-", "--wall-type=-2=lid:y+"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    back = load_state(out)
    assert back.meta["input_format"] == "mercury" and [w.name for w in back.walls] == ["floor", "lid"]
    p = subprocess.run([sys.executable, "-m", "granperc.cli", "convert", path(HAND_D), path(HAND_F), "-o", str(out),
                        "--dim", "3"], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "dim not taken" in p.stderr
