"""2D and 3D silos (scenarios/silo2d.py, silo3d.py) and the raining inserter (yadescripts/rain.py).

The scene tests run real YADE (``yade -n -x``) on tiny silos, once per module,
and check the saved state physically: the fill height is reached, nothing is
left in the pouring region, the packing is static (KE criterion) and in
equilibrium (the walls carry the grains' weight), and the wall profile CSV
agrees with the per-particle forces of the state.
"""

import math
import os

import numpy as np
import pytest

from conftest import run_scene
from granperc.state import load_state
from yadescripts.rain import free_surface, place_spheres, sphere_measure

# ------------------------------------------------------------ pure numpy


def test_place_spheres_no_overlap_and_target_measure_periodic():
    rng = np.random.default_rng(3)
    ex_p = np.array([[0.1, 1.0, 1.0], [3.9, 2.0, 2.0]])  # straddle the x period
    ex_r = np.array([0.5, 0.5])
    target = 0.2 * 4 * 3 * 3
    p, r = place_spheres([0, 0, 0], [4, 3, 3], target, rng, dim=3, existing_pos=ex_p, existing_r=ex_r,
                         period=[4, 0, 0], clearance=0.05)
    assert len(r) > 10
    made = sphere_measure(r, 3).sum()
    # stops within half a sphere of the target
    assert target - sphere_measure(0.6, 3) <= made <= target + 0.5 * sphere_measure(0.6, 3)
    allp, allr = np.vstack([p, ex_p]), np.concatenate([r, ex_r])
    d = allp[:, None, :] - allp[None, :, :]
    d[..., 0] -= 4 * np.round(d[..., 0] / 4)
    dist = np.linalg.norm(d, axis=2) + np.eye(len(allr)) * 1e9
    assert np.all(dist >= allr[:, None] + allr[None, :] + 0.05 - 1e-12)
    assert np.all((r >= 0.4) & (r <= 0.6))


def test_place_spheres_2d_plane_and_full_box_stops():
    rng = np.random.default_rng(0)
    p, r = place_spheres([0, 0, 0], [2, 2, 0], 100.0, rng, dim=2, plane=0.25, max_tries=30)
    assert np.all(p[:, 2] == 0.25)
    assert 1 <= len(r) <= 9  # a 2 x 2 box cannot hold 100 units of area: placement gives up


def test_free_surface_mean_of_bin_maxima():
    pos = np.array([[0.5, 0, 3.0], [0.5, 0, 1.0], [2.5, 0, 5.0], [3.5, 0, 2.0]])
    rad = np.full(4, 0.5)
    # two bins along x in [0, 4]: maxima 3.5 and 5.5
    assert free_surface(pos, rad, 2, [0.0], [4.0], [0], floor=1.0, bin_width=2.0) == pytest.approx(4.5)
    # an empty bin counts as the floor
    assert free_surface(pos[:2], rad[:2], 2, [0.0], [4.0], [0], floor=1.0, bin_width=2.0) == pytest.approx(2.25)


def test_rain_bed_is_what_contacts_link_to_the_floor():
    from yadescripts.rain import Rain
    rain = Rain(2, 1, [1.0], [7.0], [False] * 3, [0, 0, 0], 1.0, 8.0, make_grain=None,
                gap=3.0, height=4.0, floor_ids=[0, 1, 2])
    # bodies: 0-2 floor, 3-4 side-wall spheres, 5-6 a chain on the floor, 7-8 two falling grains
    # touching each other, 9 a falling grain grazing side-wall sphere 4, 10 an arch grain held by
    # side-wall sphere 3 and grain 6
    i1 = [5, 6, 7, 9, 10, 10]
    i2 = [1, 5, 8, 4, 3, 6]
    linked = rain._linked_to_floor(11, i1, i2)
    assert linked[[0, 1, 2, 5, 6, 10]].all()
    assert not linked[[7, 8, 9]].any()
    assert linked[3] and not linked[4]  # a wall sphere links only through its own contacts


def test_rain_rejects_impossible_settings():
    from yadescripts.rain import Rain
    with pytest.raises(ValueError, match="fraction"):
        Rain(2, 1, [1.0], [7.0], [False] * 3, [0, 0, 0], 1.0, 8.0, None, fraction=0.7)
    with pytest.raises(ValueError, match="narrower"):
        Rain(2, 1, [1.0], [2.0], [False] * 3, [0, 0, 0], 1.0, 8.0, None)


# ------------------------------------------------------------ YADE scenes
SILO2D = dict(width=6.0, height=8.0, pourHeight=0.5, pourFraction=0.15, keStop=1e-7, reportDt=50.0, seed=2)
SILO3D = dict(width=4.0, length=4.0, height=5.0, pourHeight=0.6, pourFraction=0.15, keStop=1e-7,
              reportDt=50.0, seed=3)


@pytest.fixture(scope="module")
def silo2d(tmp_path_factory):
    out = tmp_path_factory.mktemp("silo2d")
    res = run_scene("silo2d", SILO2D, out, timeout=300)
    return res, out


@pytest.fixture(scope="module")
def silo3d(tmp_path_factory):
    out = tmp_path_factory.mktemp("silo3d")
    res = run_scene("silo3d", SILO3D, out, timeout=300)
    return res, out


def _state(res, out, pattern):
    assert res.returncode == 0, res.stdout[-3000:]
    files = sorted(f for f in os.listdir(out) if f.startswith(pattern) and f.endswith(".npz"))
    assert len(files) == 1, files
    return load_state(os.path.join(out, files[0])), os.path.join(out, files[0])


def _check_silo(st, params, gaxis, dim):
    g = st.is_grain
    H = params["height"]
    floor = st.meta["floor"]
    # fill height reached (free surface within the inserter's tolerance of H), and box_hi is the surface
    assert st.meta["fill_height"] >= H - 0.5
    assert st.box_hi[gaxis] == pytest.approx(floor + st.meta["fill_height"])
    top = st.pos[g, gaxis] + st.radius[g]
    assert top.max() >= floor + H - 0.5
    # nothing left in the pouring region: every grain centre below it, none floating above the surface
    assert st.meta["in_pouring_region"] == 0
    assert np.all(st.pos[g, gaxis] < st.meta["pour_region_lo"])
    assert top.max() < st.box_hi[gaxis] + 2.0
    # settled
    assert st.meta["ke_per_grain"] < params["keStop"]
    # static equilibrium: the walls carry the weight of the grains (force of the grains on the walls)
    weight = st.mass[g].sum()
    fwall = st.force[~g, gaxis].sum()
    # (residual: sum of m a of grains still vibrating at KE/grain < keStop = 1e-7; 1% is ample)
    assert fwall == pytest.approx(-weight, rel=0.01)
    # percolation along gravity, gravity along -gaxis
    assert st.perc_axes == (gaxis,)
    assert st.gravity[gaxis] == -1.0 and st.dim == dim
    # every contact has a positive overlap (same-step export)
    ci = st.contact_index()
    gap = np.linalg.norm(st.branch_vectors(ci), axis=1) - st.radius[ci].sum(axis=1)
    assert np.all(gap < 1e-6)


@pytest.mark.yade
def test_silo2d_fills_settles_and_exports(silo2d):
    res, out = silo2d
    st, path = _state(res, out, "silo2d-")
    _check_silo(st, SILO2D, 1, 2)
    assert not st.periodic.any()
    assert np.ptp(st.pos[:, 2]) == 0.0  # monolayer
    assert [w.name for w in st.walls] == ["x-", "x+", "y-"]
    # side walls 2W apart (inner faces)
    xl = st.pos[st.wall == 0, 0].mean() + 0.5
    xr = st.pos[st.wall == 1, 0].mean() - 0.5
    assert xr - xl == pytest.approx(SILO2D["width"])


@pytest.mark.yade
def test_silo2d_profile_matches_state_forces(silo2d):
    res, out = silo2d
    st, path = _state(res, out, "silo2d-")
    prof = np.loadtxt(path.replace(".npz", "-profile.csv"), delimiter=",", skiprows=1)
    bw = 2.0  # default binWidth
    on = st.wall == 0
    h = st.pos[on, 1] - st.meta["floor"]
    k = np.floor(h / bw).astype(int)
    for b in range(len(prof)):
        f = st.force[on][k == b].sum(axis=0) / (bw * 1.0)
        assert prof[b, 1:] == pytest.approx(f, abs=1e-9)
    assert np.abs(prof[:, 2]).sum() > 0  # wall shear stress sigma_xy recorded


@pytest.mark.yade
def test_silo3d_fills_settles_and_exports(silo3d):
    res, out = silo3d
    st, path = _state(res, out, "silo3d-")
    _check_silo(st, SILO3D, 2, 3)
    assert st.periodic.tolist() == [True, False, False]
    L = SILO3D["length"]
    assert st.box_lo[0] == 0.0 and st.box_hi[0] == pytest.approx(L)
    assert np.all((st.pos[:, 0] >= 0) & (st.pos[:, 0] < L))
    # some contacts cross the periodic boundary and have minimum-image branch vectors
    ci = st.contact_index()
    raw = st.pos[ci[:, 1]] - st.pos[ci[:, 0]]
    assert np.any(np.abs(raw[:, 0]) > L / 2)
    assert np.all(np.linalg.norm(st.branch_vectors(ci), axis=1) < 1.3)
    # the bed is dense: volume fraction of a random packing
    phi = (math.pi / 6 * (2 * st.radius[st.is_grain]) ** 3).sum() / (L * SILO3D["width"] * st.meta["fill_height"])
    assert 0.5 < phi < 0.66


@pytest.mark.yade
def test_silo_bad_geometry_fails_fast(tmp_path):
    res = run_scene("silo2d", dict(width=1.0), tmp_path, timeout=120)
    assert res.returncode == 2
    assert "width" in res.stdout and "2W" in res.stdout
    res = run_scene("silo3d", dict(pourFraction=0.9), tmp_path, timeout=120)
    assert res.returncode == 2
    assert "pourFraction" in res.stdout


@pytest.mark.yade
@pytest.mark.parametrize("name", ["silo2d", pytest.param("silo3d", marks=pytest.mark.slow)])   # silo3d: 30 s, make test-slow
def test_paper_table_starts(name, tmp_path):
    """The paper-scale table builds its silo and runs 3000 steps (check run, not to the end)."""
    import re
    from test_scenes_3d import paper_check_run
    out = paper_check_run(name, tmp_path, 8000, pourFraction=0.01)  # two pours (stage runner every 4099 steps)
    m = re.search(r"check run: stopped at step (\d+) .* grains = (\d+)", out)
    assert m and int(m.group(1)) >= 8000
    # one region at fraction 0.01: ~82 grains in 2D (40 x 163), ~810 in 3D (20 x 25 x 88)
    assert int(m.group(2)) > (40 if name == "silo2d" else 400)
