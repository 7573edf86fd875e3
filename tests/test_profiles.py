"""Silo wall profiles: theta(z) and sigma_yz(z) on a fixture with known answers."""

import numpy as np
import pytest

from granperc.errors import GranpercError
from granperc.analysis.profiles import WallProfiles
from granperc.state import State, Wall

A1 = np.deg2rad(30.0)    # lower bin: chains leave the wall 30 degrees upwards ...
A2 = np.deg2rad(-20.0)   # upper bin: ... and 20 degrees downwards
BEND = np.deg2rad(50.0)  # the second grain of each lower chain turns 50 degrees further up


def silo(with_force=True):
    """Wall x- of 22 particles at y = 0..21; from each, a chain wall -> g1 -> g2 into the bulk."""
    pos, wall, cont = [], [], []
    force = []
    for k in range(22):
        a = A1 if k < 11 else A2
        w = np.array([0.0, float(k)])
        g1 = w + [np.cos(a), np.sin(a)]
        b = a + BEND if k < 11 else a
        g2 = g1 + [np.cos(b), np.sin(b)]
        base = len(pos)
        pos += [w, g1, g2]
        wall += [0, -1, -1]
        cont += [(base, base + 1), (base + 1, base + 2)]
        force += [(0.0, -(k + 1.0)), (0, 0), (0, 0)]
    pos = np.column_stack([np.array(pos), np.zeros(len(pos))])
    force = np.column_stack([np.array(force), np.zeros(len(force))])
    return State.from_arrays(pos, np.full(len(pos), 0.5), cont, np.ones(len(cont)), dim=2,
                             box_lo=[-0.5, -0.5, 0], box_hi=[5, 21.5, 0], perc_axes=(1,), wall=wall,
                             walls=[Wall("left", 0, -1)], gravity=[0, -1, 0],
                             force=force if with_force else None)


def angle(v):
    return np.degrees(np.arctan2(v[1], np.hypot(v[0], 0)))


def test_theta_and_sigma_by_hand():
    st = silo()
    w = WallProfiles(r=0.9, bin_width=11.0).compute(st)
    assert w.z == pytest.approx([5.0, 16.0])
    assert w.n_wall.tolist() == [11, 11] and w.counts.tolist() == [11, 11]
    # at r = 0.9 the 50-degree bend cuts the lower chains after g1
    assert w.theta == pytest.approx([30.0, -20.0])
    # sigma: vertical force along gravity, (k + 1) on wall particle k, over bin area 11 x 1
    assert w.sigma_yz == pytest.approx([sum(range(1, 12)) / 11.0, sum(range(12, 23)) / 11.0])
    # at r = 0.5 the bend is kept: the lower chains also count the line to g2
    w = WallProfiles(r=0.5, bin_width=11.0, walls=["left"]).compute(st)
    g2 = np.array([np.cos(A1) + np.cos(A1 + BEND), np.sin(A1) + np.sin(A1 + BEND)])
    assert w.theta == pytest.approx([(30.0 + angle(g2)) / 2, -20.0])


def test_missing_inputs():
    w = WallProfiles().compute(silo(with_force=False))
    assert np.isnan(w.sigma_yz).all() and "force" in w.notes and np.isfinite(w.theta).all()
    st = silo()
    st.gravity = np.zeros(3)
    with pytest.raises(GranpercError, match="gravity"):
        WallProfiles().compute(st)
    with pytest.raises(GranpercError, match="no wall 'right'"):
        WallProfiles(walls=["right"]).compute(silo())
    with pytest.raises(GranpercError, match="bin_width"):
        WallProfiles(bin_width=0)
    for bad in (True, 2.0, 99):  # a bool or a float is not a wall index
        with pytest.raises(GranpercError, match=f"no wall {bad!r}"):
            WallProfiles(walls=[bad]).compute(silo())
    assert np.array_equal(WallProfiles(walls=[np.int64(0)]).compute(silo()).n_wall,
                          WallProfiles(walls=[silo().walls[0].name]).compute(silo()).n_wall)


def test_3d_periodic_wall_unwrapped_and_area():
    """3D: wall y- on a box periodic in x (length 5); chains cross the x boundary at 30 degrees up."""
    a = np.deg2rad(30.0)
    d = np.array([0.6 * np.cos(a), 0.8 * np.cos(a), np.sin(a)])
    pos, wall, cont, force = [], [], [], []
    for k in range(11):
        w = np.array([4.7, 0.0, float(k)])
        pts = [w, w + d, w + 2 * d]
        base = len(pos)
        pos += [np.array([np.mod(p[0], 5.0), p[1], p[2]]) for p in pts]
        wall += [0, -1, -1]
        cont += [(base, base + 1), (base + 1, base + 2)]
        force += [(0.0, 0.3, -2.0), (0, 0, 0), (0, 0, 0)]
    st = State.from_arrays(np.array(pos), np.full(33, 0.5), cont, np.ones(22), dim=3,
                           box_lo=[0, -0.5, -0.5], box_hi=[5, 4, 10.5], periodic=(True, False, False),
                           perc_axes=(2,), wall=wall, walls=[Wall("y-", 1, -1)], gravity=[0, 0, -1],
                           force=np.array(force, float))
    assert np.any(np.array(pos)[:, 0] < 1)  # some chains were wrapped
    w = WallProfiles(r=0.9).compute(st)
    assert w.theta == pytest.approx([30.0]) and w.counts.tolist() == [11]
    assert w.sigma_yz == pytest.approx([11 * 2.0 / (11.0 * 5.0)])
