"""Write the MercuryDPM fixtures of tests/test_mercury.py from granperc states.

    /usr/bin/python3 tests/data/mercury/make_mercury_fixture.py [DIR]

writes ``box3d.data``/``box3d.fstat`` and ``column2d.data``/``column2d.fstat`` (granperc.io.mercury.write_mercury
of :func:`state_3d` and :func:`state_2d`). ``hand2d.data``/``hand2d.fstat`` are written by hand (see
tests/test_mercury.py::test_hand_checked_2d for what each number means).
"""

import os
import sys

import numpy as np

from granperc.io.mercury import write_mercury
from granperc.state import State, Wall


def state_3d():
    """27 grains on a jittered 3x3x3 lattice between a bottom and a top layer of wall particles, periodic in x, y."""
    rng = np.random.default_rng(11)
    g = np.array([(i, j, k + 1.0) for k in range(3) for j in range(3) for i in range(3)], dtype=float)
    g += rng.uniform(-0.02, 0.02, g.shape)
    wb = np.array([(i, j, 0.0) for j in range(3) for i in range(3)], dtype=float)
    wt = wb + [0.0, 0.0, 4.0]
    pos = np.vstack([g, wb, wt])
    radius = np.concatenate([rng.uniform(0.5, 0.53, len(g)), np.full(18, 0.5)])
    wall = np.array([-1] * 27 + [0] * 9 + [1] * 9)
    box = np.array([3.0, 3.0, 4.0])
    contacts = []
    for a in range(len(pos)):
        for b in range(a + 1, len(pos)):
            d = pos[b] - pos[a]
            d[:2] -= box[:2] * np.round(d[:2] / box[:2])
            if np.linalg.norm(d) < radius[a] + radius[b] and not (wall[a] >= 0 and wall[b] >= 0):
                contacts.append((a, b) if wall[a] < 0 else (b, a))  # grain first
    m = len(contacts)
    return State.from_arrays(pos, radius, contacts, rng.uniform(0.1, 3.0, m), dim=3, wall=wall,
                             walls=[Wall("bottom", 2, -1), Wall("top", 2, 1)], ft=rng.normal(size=(m, 3)) * 0.1,
                             box_lo=(-0.5, -0.5, -0.5), box_hi=(2.5, 2.5, 4.5), periodic=(True, True, False),
                             perc_axes=(2,))


def state_2d():
    """A 2D column of 4 grains between two wall particles (grain first in every contact)."""
    pos = np.array([[0.1, 1.0], [0.15, 1.98], [0.05, 2.95], [0.12, 3.93], [0.0, 0.0], [0.1, 4.9]])
    radius = np.array([0.52, 0.5, 0.51, 0.49, 0.5, 0.5])
    contacts = [(0, 4), (0, 1), (1, 2), (2, 3), (3, 5)]
    ft = np.array([[0.1, -0.2, 0.0], [0.0, 0.0, 0.0], [-0.3, 0.05, 0.0], [0.2, 0.2, 0.0], [1e-3, 0.0, 0.0]])
    return State.from_arrays(pos, radius, contacts, [2.5, 2.0, 1.5, 1.25, 1.0], dim=2,
                             wall=[-1, -1, -1, -1, 0, 1], walls=[Wall("floor", 1, -1), Wall("lid", 1, 1)], ft=ft,
                             box_lo=(-1.0, -0.5, 0.0), box_hi=(1.0, 5.5, 0.0), perc_axes=(1,))


def main(out):
    os.makedirs(out, exist_ok=True)
    write_mercury(state_3d(), os.path.join(out, "box3d.data"), os.path.join(out, "box3d.fstat"), time=2.5)
    write_mercury(state_2d(), os.path.join(out, "column2d.data"), os.path.join(out, "column2d.fstat"), time=0.75)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__)))
