"""Love-Weber contact stress (granperc.analysis.stress) against hand-computed cases.

The YADE checks (the stress of a walled periodic cell equals its wall stress;
the grain form equals the boundary form) are in tests/test_scenes_2d.py,
on the states those tests already make.
"""

import numpy as np
import pytest

from granperc import State
from granperc.errors import UndefinedError
from granperc.analysis._compute import NotComputedError
from granperc.state import Wall
from granperc.analysis.stress import ContactStress


def square_lattice(n, f, t=0.0):
    """n x n unit disks on a square lattice of spacing 1 in a box [0, n]^2, periodic in x (a percolation
    axis must be bounded: y is, with no wrap-around y contacts); every contact fn = f; the x-contacts also
    carry a tangential force t along +y on their first particle."""
    ij = np.array([(i, j) for j in range(n) for i in range(n)])
    pos = ij + 0.5
    idx = ij[:, 1] * n + ij[:, 0]
    right = ((ij[:, 0] + 1) % n) + ij[:, 1] * n
    up = ij[:, 0] + ((ij[:, 1] + 1) % n) * n
    inner = ij[:, 1] < n - 1
    contacts = np.vstack([np.column_stack([idx, right]), np.column_stack([idx[inner], up[inner]])])
    ft = np.zeros((len(contacts), 3))
    ft[:n * n, 1] = t
    return State.from_arrays(pos=pos, radius=np.full(n * n, 0.5), contacts=contacts,
                             fn=np.full(len(contacts), f), ft=ft, dim=2, box_lo=[0, 0, -0.5],
                             box_hi=[n, n, 0.5], periodic=(True, False, False), perc_axes=(1,))


def test_square_lattice_isotropic():
    # n^2 x-contacts and n (n - 1) y-contacts of length 1 and force f over area n^2
    cs = ContactStress().compute(square_lattice(4, 2.5))
    assert cs.tensor == pytest.approx(np.diag([2.5, 2.5 * 3 / 4]), abs=1e-12)
    assert cs.pressure == pytest.approx(2.5 * 7 / 8)
    assert cs.volume == pytest.approx(16.0)


def test_tangential_force_enters_off_diagonal():
    # sigma = -(1/V) sum l (x) f_a, l = +x, f_a = -f x + t y  ->  sigma_xy = -t, sigma_yx = 0
    cs = ContactStress().compute(square_lattice(3, 1.0, t=0.3))
    assert cs.tensor[0, 0] == pytest.approx(1.0)
    assert cs.tensor[0, 1] == pytest.approx(-0.3)
    assert cs.tensor[1, 0] == pytest.approx(0.0, abs=1e-12)
    assert cs.as_dict()["s_xy"] == pytest.approx(-0.15)


def test_grain_between_two_walls():
    # periodic in x (period 1); a grain of radius 0.5 at y = 1 pressed by two wall spheres at y = 0 and 2
    # with force f: the inner wall faces are at y = 0.5 and 1.5 (domain 1 x 1), sigma_yy = f / L_x = f
    f = 3.0
    st = State.from_arrays(
        pos=[[0.5, 0.0], [0.5, 1.0], [0.5, 2.0]], radius=[0.5, 0.5, 0.5], ids=[10, 11, 12],
        wall=[0, -1, 1], walls=[Wall("y-", 1, -1), Wall("y+", 1, 1)],
        contacts=[[10, 11], [11, 12]], fn=[f, f], dim=2, box_lo=[0, -0.5, -0.5], box_hi=[1, 2.5, 0.5],
        periodic=(True, False, False), perc_axes=(1,))
    cs = ContactStress().compute(st)
    assert cs.tensor == pytest.approx(np.diag([0.0, f]), abs=1e-12)
    # the same with the grain listed first in the wall contacts (the other end's branch)
    st.contacts = np.array([[11, 10], [11, 12]])
    assert ContactStress().compute(st).tensor == pytest.approx(np.diag([0.0, f]), abs=1e-12)


def test_errors():
    with pytest.raises(NotComputedError, match="compute"):
        ContactStress().pressure
    st = State.from_arrays(pos=[[0.5, 0.5], [0.5, 0.5]], radius=[0.5, 0.5], contacts=[[0, 1]], fn=[1.0],
                           dim=2, box_lo=[0, 0, -0.5], box_hi=[2, 2, 0.5], periodic=(True, False, False),
                           perc_axes=(1,), validate=False)
    with pytest.raises(UndefinedError, match="coincident"):
        ContactStress().compute(st)
    walls_only = State.from_arrays(pos=[[0.5, 0.5]], radius=[0.5], contacts=np.zeros((0, 2)), fn=[],
                                   wall=[0], walls=[Wall("y-", 1, -1)], dim=2, box_lo=[0, 0, -0.5],
                                   box_hi=[1, 1, 0.5], periodic=(True, False, False), perc_axes=(1,))
    with pytest.raises(UndefinedError, match="no grains"):
        ContactStress().compute(walls_only)


def test_results_before_compute_name_the_property():
    cs = ContactStress()
    for name in ("tensor", "pressure", "volume"):
        with pytest.raises(NotComputedError, match=f"ContactStress.{name}: call compute"):
            getattr(cs, name)
    assert ContactStress.result_names() == ("tensor", "volume")
