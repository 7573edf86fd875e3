"""Force percolation: P_F and r_m(F) on a fixture where both are known."""

import numpy as np
import pytest

from granperc.errors import GranpercError, UndefinedError
from granperc.analysis.forceperc import ForcePercolation
from granperc.state import State, Wall


def two_paths():
    """A straight weak path (F_n = 0.5) and a 40-degree-bent strong path (F_n = 2) between walls."""
    a = np.column_stack([np.zeros(7), np.arange(7.0)])
    b = [np.array([10.0, 0.0])]
    for k in range(6):
        ang = 0.0 if k < 3 else np.deg2rad(40)
        b.append(b[-1] + [np.sin(ang), np.cos(ang)])
    b = np.array(b)
    pos = np.column_stack([np.vstack([a, b]), np.zeros(14)])
    wall = np.full(14, -1)
    wall[[0, 7]] = 0
    wall[[6, 13]] = 1
    c = np.vstack([np.column_stack([np.arange(6), np.arange(1, 7)]),
                   np.column_stack([np.arange(7, 13), np.arange(8, 14)])])
    fn = np.r_[np.full(6, 0.5), np.full(6, 2.0)]
    return State.from_arrays(pos, np.full(14, 0.5), c, fn, dim=2, box_lo=[-1, -1, 0], box_hi=[15, 8, 0],
                             perc_axes=(1,), wall=wall, walls=[Wall("y-", 1, -1), Wall("y+", 1, 1)])


def test_r_m_and_percolation_by_hand():
    f = ForcePercolation(F=[0.0, 0.2, 0.4, 0.5, 1.6, 1.7, 3.0]).compute(two_paths())
    assert f.mean_force == 1.25
    # cut = F * 1.25: <= 0.5 keeps both paths, (0.5, 2] keeps the bent one, > 2 none
    assert f.percolates.tolist() == [True, True, True, True, True, False, False]
    c40 = np.cos(np.deg2rad(40))
    assert f.r_m[:3] == pytest.approx([1, 1, 1])
    assert f.r_m[3:5] == pytest.approx([c40, c40], abs=1e-12)
    assert np.isnan(f.r_m[5:]).all()
    assert np.array_equal(f.r_m_axis[1], f.r_m, equal_nan=True)


def test_default_grid_and_errors():
    f = ForcePercolation().compute(two_paths())
    assert f.F.shape == (61,) and f.F[-1] == 3.0
    assert f.percolates.sum() == int(np.sum(f.F * 1.25 <= 2.0))
    with pytest.raises(GranpercError, match="F grid"):
        ForcePercolation(F=[-1.0])
    with pytest.raises(GranpercError, match=r"^F grid: cannot convert to a float array \("):
        ForcePercolation(F=[[1.0], [2.0, 3.0]])
    st = two_paths()
    nowall = State.from_arrays(st.pos, st.radius, st.contacts, st.fn, dim=2, box_lo=st.box_lo,
                               box_hi=st.box_hi, perc_axes=(1,), boundary_width=0.1)
    with pytest.raises(UndefinedError, match=r"^force percolation undefined on every percolation axis "
                       r"\(axis y: no contact touches boundary y- or boundary y\+\)$"):
        ForcePercolation().compute(nowall)
