"""scripts/scene_figures.py (scene figures) and benchmarks/dem.py (DEM throughput), fast checks.

The drawing helpers run on synthetic packings (no YADE); one tiny real YADE
run each checks the failure record of scene_figures (a bad parameter) and
the benchmark worker (a 100-grain dense packing, 100 steps).
"""

import importlib.util
import json
import os

import numpy as np
import pytest

from conftest import REPO, needs_yade
from granperc.state import State, Wall
from granperc.generators.synthetic import jammed_packing


def _load(rel, name):
    spec = importlib.util.spec_from_file_location(name, os.path.join(REPO, rel))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


sf = _load("scripts/scene_figures.py", "scene_figures")
dem = _load("benchmarks/dem.py", "dem_benchmark")


@pytest.fixture(scope="module")
def pack3d():
    return jammed_packing(60, dim=3, seed=2)


def _silo_like():
    """2D: 3 grains on a floor between two tall side walls (walls reach y = 20)."""
    gpos = [[1.5, 1.0, 0], [2.5, 1.0, 0], [2.0, 1.9, 0]]
    floor = [[x, 0.0, 0] for x in (0.5, 1.5, 2.5, 3.5)]
    left = [[0.0, y, 0] for y in range(1, 21)]
    right = [[4.0, y, 0] for y in range(1, 21)]
    pos = np.array(gpos + floor + left + right, dtype=float)
    wall = np.array([-1] * 3 + [0] * 4 + [1] * 20 + [2] * 20)
    rad = np.full(len(pos), 0.5)
    contacts = np.array([[0, 1], [0, 2], [1, 2], [0, 4], [1, 5]])
    return State.from_arrays(pos, rad, contacts, [1.0, 2.0, 3.0, 4.0, 5.0], dim=2, box_lo=[-0.5, -0.5, -0.5],
                             box_hi=[4.5, 20.5, 0.5], perc_axes=(1,), wall=wall,
                             walls=[Wall("y-", 1, -1), Wall("x-", 0, -1), Wall("x+", 0, 1)])


def test_view_limits_crop_tall_walls_to_the_grains():
    st = _silo_like()
    (x0, x1), (y0, y1) = sf.view_limits(st, (0, 1), margin=1.5)
    # x: grains span 1..3, so grains +- 1.5 = (-0.5, 4.5), inside the box +- a radius (-1, 5)
    assert (x0, x1) == pytest.approx((-0.5, 4.5))
    # y: grains reach 1.9 + 0.5 = 2.4; the walls' 20.5 is cropped to 2.4 + 1.5
    assert y1 == pytest.approx(3.9)
    assert y0 == pytest.approx(-1.0)  # grains from 0.5, minus 1.5; the floor (centres at 0) stays in view


def test_subset_and_slab_keep_contacts_among_kept(pack3d):
    st = pack3d
    sub = sf.slab(st, 2, 3.0)
    mid = 0.5 * (st.box_lo[2] + st.box_hi[2])
    inside = np.abs(st.pos[:, 2] - mid) <= 1.5
    assert sub.n_particles == int(inside.sum())
    kept = set(st.ids[inside].tolist())
    want = sum(1 for a, b in st.contacts if a in kept and b in kept)
    assert sub.n_contacts == want
    assert 0 < sub.n_contacts < st.n_contacts
    # forces follow their contacts
    full = {(int(a), int(b)): f for (a, b), f in zip(st.contacts, st.fn)}
    assert all(full[(int(a), int(b))] == f for (a, b), f in zip(sub.contacts, sub.fn))


def test_facing_walls_selects_walls_by_normal():
    st = _silo_like()
    assert int(sf.facing_walls(st, 0).sum()) == 40   # x- and x+ side walls
    assert int(sf.facing_walls(st, 1).sum()) == 4    # the floor
    assert int(sf.facing_walls(st, 2).sum()) == 0


def test_draw_2d_and_3d_write_pngs(tmp_path, pack3d):
    p2 = sf.draw(_silo_like(), "silo-like", str(tmp_path / "a.png"))
    p3 = sf.draw(pack3d, "pack3d", str(tmp_path / "b.png"))
    import matplotlib.image as mpimg
    a, b = mpimg.imread(p2), mpimg.imread(p3)
    assert a.shape[0] > 100 and a.shape[1] > 100
    # the 3D figure has two panels side by side: wider than tall
    assert b.shape[1] > 1.5 * b.shape[0]


def test_final_state_path_latest_time_not_partial(tmp_path):
    st = _silo_like()
    for name, t in (("s-a.npz", 5.0), ("s-b.npz", 9.0), ("s-partial.npz", 50.0), ("s-c.npz", 7.0)):
        st.meta["time"] = t
        st.save(str(tmp_path / name))
    (tmp_path / "junk.npz").write_text("not a state")
    assert os.path.basename(sf.final_state_path(str(tmp_path))) == "s-b.npz"


def test_bad_input_exits_2_with_message(capsys):
    with pytest.raises(SystemExit) as e:
        sf._parse_set(["nosuchscene:L=3"])
    assert e.value.code == 2 and "SCENE:NAME=VALUE" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        sf.main(["nosuch"])
    assert e.value.code == 2 and "unknown scene(s) nosuch" in capsys.readouterr().err


@needs_yade
def test_failed_scene_is_recorded_not_fatal(tmp_path):
    figs = tmp_path / "figs"
    rc = sf.main(["iso2d", "--set", "iso2d:kn=-1.0", "--work", str(tmp_path / "w"), "--figures", str(figs)])
    assert rc == 1
    rec = json.loads((figs / "scene-costs.json").read_text())["scenes"]["iso2d"]
    assert rec["returncode"] == 2
    assert "kn" in rec["failure"] and "invalid" in rec["failure"]
    assert not (figs / "scene-iso2d.png").exists()


def test_projected_cost_and_report(tmp_path):
    # 1e4 bodies x 7.7e6 steps at 2e6 particle-steps/s = 3.85e4 s
    assert dem.projected(2.0e6, 1.0e4, 7.7e6) == pytest.approx(3.85e4)
    base = dict(grains=100, wall_spheres=10, bodies=110, steps=1000, contacts_end=200, collider_runs=0,
                cpu_s=1.0, cpu_share=1.0)
    res = [dict(base, dim=2, threads=1, wall_s=1.0, particle_steps_per_s=1.1e5),
           dict(base, dim=2, threads=2, wall_s=0.5, particle_steps_per_s=2.2e5)]
    info = dict(date="d", machine="m", load_before=(0, 0, 0), load_after=(0, 0, 0), yade="y", python="p",
                numpy="n", granperc="g", command="c", vw=0.05)
    best = dem.write_doc(str(tmp_path / "r.md"), res, info)
    text = (tmp_path / "r.md").read_text()
    assert "| 2.00 |" in text  # the 2-thread / 1-thread ratio
    assert best[(2, 1)]["particle_steps_per_s"] == 1.1e5
    # 2D paper run: 1e4 bodies x 940/dt steps at 1.1e5 /s, in hours
    from yadescripts.model import PUBLISHED
    hours = 1e4 * (940.0 / PUBLISHED.dt(50.0)) / 1.1e5 / 3600
    assert f"{hours:.3g} h" in text


@needs_yade
def test_benchmark_worker_runs_a_dense_packing(tmp_path):
    path = str(tmp_path / "p.npz")
    jammed_packing(100, dim=2, seed=3).save(path)
    r = dem.run_job(path, 1, steps=100, warmup=20, vw=0.05, timeout=120)
    assert r["grains"] == 100 and r["threads"] == 1 and r["steps"] == 100 and r["finite"]
    assert r["wall_spheres"] > 0
    # the dense packing keeps its contacts (about 2 per grain in 2D, Z ~ 4) under slow shear
    assert r["contacts_end"] > 150
    assert r["particle_steps_per_s"] == pytest.approx(r["bodies"] * 100 / r["wall_s"])
