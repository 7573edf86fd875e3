"""Figures (granperc.plot): what is drawn is the data given."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import EllipseCollection, LineCollection

from granperc import plot
from granperc.generators.rgg import random_geometric_graph
from granperc.state import State


def curves():
    r = np.linspace(0, 1, 11)
    return pd.DataFrame({"r": r, "P": 1 - r, "P_se": 0.1 * np.ones(11), "S": 1 + 10 * r, "S_se": np.ones(11)})


def test_plot_curve_and_band(tmp_path):
    c = curves()
    ax = plot.plot_curve(c["r"], c["P"], c["P_se"], label="ens")
    (line,) = ax.get_lines()
    assert np.allclose(line.get_ydata(), c["P"])
    band = ax.collections[0].get_paths()[0].vertices
    assert band[:, 1].max() == pytest.approx(1.1) and band[:, 1].min() == pytest.approx(-0.1)
    assert ax.get_legend().get_texts()[0].get_text() == "ens"
    path = plot.savefig(ax, tmp_path / "c.png")
    assert path.stat().st_size > 1000


def test_plot_P_S_and_collapse():
    c = curves()
    ax = plot.plot_P(c)
    assert ax.get_ylim() == pytest.approx((-0.02, 1.02)) and np.allclose(ax.get_lines()[0].get_ydata(), 1 - c["r"])
    ax = plot.plot_S(c)
    assert ax.get_yscale() == "log"
    sizes = [10, 20, 40]
    coll = [(c["r"] * L, c["P"]) for L in sizes]
    ax = plot.plot_collapse(coll, sizes)
    assert len(ax.get_lines()) == 3 and np.allclose(ax.get_lines()[2].get_xdata(), c["r"] * 40)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["L = 10", "L = 20", "L = 40"]


def test_plot_force_percolation_two_axes():
    F = np.linspace(0, 3, 7)
    ax = plot.plot_force_percolation(F, np.exp(-F), 0.9 - 0.1 * F)
    axes = ax.figure.axes
    assert len(axes) == 2
    assert np.allclose(axes[1].get_lines()[0].get_ydata(), 0.9 - 0.1 * F)


def test_plot_state_2d_lines_follow_forces():
    st = random_geometric_graph(6, seed=2)
    st.fn = np.linspace(0.0, 2.0, st.n_contacts)
    ax = plot.plot_state(st)
    lc = [c for c in ax.collections if isinstance(c, LineCollection)][0]
    assert len(lc.get_segments()) == st.n_contacts
    w = lc.get_linewidths()
    assert w[0] == pytest.approx(0.2) and w[-1] == pytest.approx(3.2)
    assert np.allclose(lc.get_array(), st.fn)
    circles = [c for c in ax.collections if isinstance(c, EllipseCollection)][0]
    assert len(circles.get_offsets()) == st.n_particles
    seg = lc.get_segments()[5]
    ci = st.contact_index()[5]
    assert np.allclose(seg[0], st.pos[ci[0], :2]) and np.allclose(seg[1], st.pos[ci[1], :2])


def test_plot_state_3d_projection():
    pos = np.array([[0, 0, 0], [0, 0, 1.0], [0.5, 0, 2.0]])
    st = State.from_arrays(pos, [0.5] * 3, [[0, 1], [1, 2]], [1.0, 2.0], dim=3, box_lo=(-1, -1, -1),
                           box_hi=(2, 1, 3), perc_axes=(2,))
    ax = plot.plot_state(st)  # default projection (x, z): the percolation axis is vertical
    assert ax.get_ylabel() == "z"
    lc = [c for c in ax.collections if isinstance(c, LineCollection)][0]
    assert np.allclose(lc.get_segments()[1], [[0, 1], [0.5, 2]])
