"""Figures of the analysis (matplotlib, imported lazily, Agg backend).

Every function takes ``ax=None`` (a new figure when None) and returns the
axes it drew on; :func:`savefig` writes and closes a figure.
"""

from __future__ import annotations

import numpy as np

__all__ = ["plot_curve", "plot_P", "plot_S", "plot_collapse", "plot_force_percolation",
           "plot_state", "plot_chain_comparison", "savefig"]


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo", "pgf", "template"):
        try:
            matplotlib.use("Agg", force=True)
        except Exception:  # a GUI backend already in use: leave it
            pass
    import matplotlib.pyplot as plt

    return plt


#: ``matplotlib.pyplot``, switched to Agg where no file backend is chosen (scripts and studies draw through it).
pyplot = _plt


def _axes(ax):
    if ax is None:
        plt = _plt()
        _, ax = plt.subplots(figsize=(5.0, 3.6), constrained_layout=True)
    return ax


def savefig(ax, path, dpi=120):
    """Write the figure of ``ax`` to ``path`` and close it; return the path."""
    plt = _plt()
    fig = ax.figure
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_curve(r, y, yerr=None, ax=None, label=None, xlabel="network linearity r", ylabel=None, **kw):
    """Plot y(r) as a line, with a shaded band y +/- yerr when given; return ax."""
    ax = _axes(ax)
    r = np.asarray(r, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    (line,) = ax.plot(r, y, label=label, **kw)
    if yerr is not None:
        e = np.nan_to_num(np.asarray(yerr, dtype=np.float64))
        ax.fill_between(r, y - e, y + e, color=line.get_color(), alpha=0.25, linewidth=0)
    ax.set_xlabel(xlabel)
    if ylabel:
        ax.set_ylabel(ylabel)
    if label is not None:
        ax.legend(frameon=False)
    return ax


def _col(curves, name):
    return np.asarray(curves[name], dtype=np.float64)


def plot_P(curves, ax=None, label=None, **kw):
    """P(r) with its standard error from a curves table (columns r, P, P_se); return ax."""
    ax = plot_curve(_col(curves, "r"), _col(curves, "P"),
                    _col(curves, "P_se") if "P_se" in curves else None, ax=ax, label=label,
                    ylabel="percolation probability P", **kw)
    ax.set_ylim(-0.02, 1.02)
    return ax


def plot_S(curves, ax=None, label=None, logy=True, **kw):
    """S(r), the mean cluster size, with its standard error; return ax."""
    ax = plot_curve(_col(curves, "r"), _col(curves, "S"),
                    _col(curves, "S_se") if "S_se" in curves else None, ax=ax, label=label,
                    ylabel="mean cluster size S", **kw)
    if logy and np.any(_col(curves, "S") > 0):
        ax.set_yscale("log")
    return ax


def plot_collapse(collapsed, sizes, ax=None, ylabel="P", xlabel=r"$(r - r_c)\,L^{1/\nu}$", logy=False,
                  xlim=None):
    """Data collapse: one curve (x, y) per system size, labelled by L; return ax."""
    ax = _axes(ax)
    for (x, y), L in zip(collapsed, sizes):
        ax.plot(x, y, marker=".", markersize=3, linewidth=0.8, label=f"L = {L:g}")
    if xlim is not None:
        ax.set_xlim(*xlim)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if logy:
        ax.set_yscale("log")
    ax.legend(frameon=False)
    return ax


def plot_force_percolation(F, P_F, r_m, ax=None, P_F_se=None, r_m_se=None):
    """P_F(F) (left axis) and r_m(F) (right axis) against the force cut F / <F_n>; return ax."""
    ax = _axes(ax)
    F = np.asarray(F, dtype=np.float64)
    plot_curve(F, P_F, P_F_se, ax=ax, color="C0", xlabel=r"force cut $F / \langle F_n \rangle$",
               ylabel=r"force percolation probability $P_F$")
    ax.set_ylim(-0.02, 1.02)
    ax2 = ax.twinx()
    plot_curve(F, r_m, r_m_se, ax=ax2, color="C3", xlabel=ax.get_xlabel(),
               ylabel=r"maximal spanning linearity $r_m$")
    ax2.set_ylim(-0.02, 1.02)
    ax.yaxis.label.set_color("C0")
    ax2.yaxis.label.set_color("C3")
    return ax


def plot_state(state, ax=None, proj=None, weight="fn", particles=True, cmap="viridis", max_width=3.0):
    """Packing coloured by normal force: lines between contacting centres, width and colour by force.

    Parameters
    ----------
    state : State
        The configuration.
    ax : matplotlib Axes, optional
    proj : (int, int), optional
        Axes projected on the figure plane: (0, 1) in 2D; in 3D default
        (0, first percolation axis) (or (0, 1) when that is x).
    weight : {"fn", "dfn"}
        Force shown (``dfn``: only contacts with dfn > 0).
    particles : bool
        Draw particle outlines (wall particles filled grey).

    Returns
    -------
    Axes
    """
    from matplotlib.collections import EllipseCollection, LineCollection

    ax = _axes(ax)
    if proj is None:
        p = state.perc_axes[0] if state.perc_axes else 1
        proj = (0, 1) if state.dim == 2 or p in (0, 1) else (0, p)
    i0, i1 = int(proj[0]), int(proj[1])
    xy = state.pos[:, [i0, i1]]
    if particles:
        d = 2.0 * state.radius
        face = np.where(state.wall[:, None] >= 0, [[0.6, 0.6, 0.6, 1.0]], [[1.0, 1.0, 1.0, 0.0]])
        ax.add_collection(EllipseCollection(d, d, np.zeros(len(d)), units="xy", offsets=xy,
                                            offset_transform=ax.transData, facecolors=face,
                                            edgecolors=(0.5, 0.5, 0.5, 0.6), linewidths=0.3))
    if state.n_contacts:
        ci = state.contact_index()
        force = state.fn if weight == "fn" else (state.dfn if state.dfn is not None else np.zeros(state.n_contacts))
        keep = force > 0 if weight == "dfn" else np.ones(len(force), dtype=bool)
        ci, force = ci[keep], force[keep]
        b = state.branch_vectors(ci)[:, [i0, i1]]
        start = xy[ci[:, 0]]
        seg = np.stack([start, start + b], axis=1)
        fmax = float(np.max(np.abs(force))) if len(force) else 1.0
        fmax = fmax if fmax > 0 else 1.0
        lc = LineCollection(seg, linewidths=0.2 + max_width * np.abs(force) / fmax, cmap=cmap)
        lc.set_array(force)
        ax.add_collection(lc)
        ax.figure.colorbar(lc, ax=ax, label=r"$F_n$" if weight == "fn" else r"$\Delta F_n$", shrink=0.8)
    lo, hi = state.box_lo[[i0, i1]], state.box_hi[[i0, i1]]
    pad = float(np.max(state.radius))
    ax.set_xlim(min(lo[0], xy[:, 0].min()) - pad, max(hi[0], xy[:, 0].max()) + pad)
    ax.set_ylim(min(lo[1], xy[:, 1].min()) - pad, max(hi[1], xy[:, 1].max()) + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("xyz"[i0])
    ax.set_ylabel("xyz"[i1])
    return ax


#: Drawing style of the contact sets of :func:`plot_chain_comparison`: (colour, line width, alpha, label).
CHAIN_SET_STYLE = {
    "span": ("tab:blue", 5.0, 0.3, r"spanning clusters, $r = r_{span}$"),
    "span_path": ("tab:purple", 3.0, 0.6, r"wall-to-wall paths, $r = r_{span}$"),
    "rc": ("tab:green", 5.0, 0.3, r"spanning clusters, $r = r_c$"),
    "rc_path": ("tab:olive", 3.0, 0.6, r"wall-to-wall paths, $r = r_c$"),
    "strong": ("tab:orange", 2.4, 0.8, r"strong network, $F_n \geq F_c \langle F_n \rangle$"),
    "chains": ("black", 1.0, 1.0, "force chains (Peters et al. 2005)"),
}


def plot_chain_comparison(comparison, ax=None, sets=None, proj=None, particles=True, legend=True):
    """The contact sets of a :class:`granperc.analysis.chaincompare.ChainComparison` drawn on one packing.

    Each set is a LineCollection of its contacts (centre to centre, minimum
    image) in the style of :data:`CHAIN_SET_STYLE`: the spanning clusters as
    wide translucent bands, the strong network as medium lines over them,
    the classical force chains as thin black lines with their grains marked;
    all other contacts thin and grey.

    Parameters
    ----------
    comparison : ChainComparison
        A computed comparison.
    ax : matplotlib Axes, optional
    sets : sequence of str, optional
        Sets drawn, bottom first (default: span, span_path, strong, chains).
    proj : (int, int), optional
        Projected axes (default (0, 1)).
    particles : bool
        Draw the particle outlines (wall particles filled grey).
    legend : bool
        Add a legend below the axes (with the set sizes).

    Returns
    -------
    Axes
    """
    from matplotlib.collections import EllipseCollection, LineCollection
    from matplotlib.lines import Line2D

    if ax is None:
        _, ax = _plt().subplots(figsize=(6.0, 7.0), constrained_layout=True)
    st = comparison.graph.state
    i0, i1 = (0, 1) if proj is None else (int(proj[0]), int(proj[1]))
    xy = st.pos[:, [i0, i1]]
    if particles:
        d = 2.0 * st.radius
        face = np.where(st.wall[:, None] >= 0, [[0.6, 0.6, 0.6, 1.0]], [[1.0, 1.0, 1.0, 0.0]])
        ax.add_collection(EllipseCollection(d, d, np.zeros(len(d)), units="xy", offsets=xy,
                                            offset_transform=ax.transData, facecolors=face,
                                            edgecolors=(0.6, 0.6, 0.6, 0.5), linewidths=0.3))
    all_sets = comparison.sets
    names = [n for n in ("span", "span_path", "strong", "chains") if n in all_sets] if sets is None else list(sets)
    for n in names:
        if n not in all_sets:
            from .errors import GranpercError

            raise GranpercError(f"plot_chain_comparison: no set {n!r} (sets: {', '.join(all_sets)})")
    ci = st.contact_index() if st.n_contacts else np.zeros((0, 2), dtype=np.int64)
    b = st.branch_vectors(ci)[:, [i0, i1]] if st.n_contacts else np.zeros((0, 2))
    start = xy[ci[:, 0]] if st.n_contacts else np.zeros((0, 2))
    seg = np.stack([start, start + b], axis=1) if st.n_contacts else np.zeros((0, 2, 2))
    ax.add_collection(LineCollection(seg[comparison.universe], colors=[(0.55, 0.55, 0.55, 0.6)],
                                     linewidths=0.4))
    handles = []
    for n in names:
        colour, width, alpha, label = CHAIN_SET_STYLE.get(n, ("tab:red", 1.5, 0.8, n))
        mask = all_sets[n]
        ax.add_collection(LineCollection(seg[mask], colors=colour, linewidths=width, alpha=alpha,
                                         capstyle="round"))
        handles.append(Line2D([], [], color=colour, linewidth=width, alpha=alpha,
                              label=f"{label} ({int(np.count_nonzero(mask))})"))
    if "chains" in names:
        g = comparison.chains.chain_of >= 0
        ax.plot(xy[g, 0], xy[g, 1], "o", color="black", markersize=1.5, linestyle="none")
    # the grains' extent and a margin of two diameters (long walls, e.g. iso2d's crossing ones, are cut)
    gxy = xy[st.wall < 0] if np.any(st.wall < 0) else xy
    pad = 4.0 * float(np.max(st.radius))
    ax.set_xlim(gxy[:, 0].min() - pad, gxy[:, 0].max() + pad)
    ax.set_ylim(gxy[:, 1].min() - pad, gxy[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("xyz"[i0])
    ax.set_ylabel("xyz"[i1])
    if legend and handles:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1, frameon=False,
                  fontsize=7)
    return ax
