"""Pictures of a state's linearity clusters: ``granperc render STATE -o picture.png``.

Two pictures of one state (docs/viewers.md):

* **clusters** (default): the contacts of G(r) coloured by cluster (the
  connected components of :class:`granperc.export.StateExport`, each its own
  colour), the clusters that span (``cluster_spans``) wide and in strong
  colours, their wall-to-wall paths (``spanning``) as black lines over them,
  the other clusters thin and pale; grains as light discs / spheres, wall
  particles faded. r defaults to the state's r_span.
* **chains** (``chains=True``, ``--chains``): issue 34's three force-chain
  sets on one packing (:class:`granperc.analysis.chaincompare.ChainComparison`): the
  spanning clusters and their paths at r_span (or at ``r``), the strong
  network at F_c and the classical force chains of Peters et al. (2005), in
  the style of :func:`granperc.plot.plot_chain_comparison`.

Engines: a 2D state is drawn by matplotlib (:func:`draw_clusters`,
:func:`granperc.plot.plot_chain_comparison`); a 3D state by OVITO's Python
module (PyPI ``ovito``) through its software Tachyon ray tracer, which needs
no GPU and no display (OVITO 3.17 initialises Vulkan even for it: Debian's
``libvulkan1`` and ``mesa-vulkan-drivers``, a CPU driver). OVITO brings its
own numpy, so it lives in its own virtual environment
(``~/.cache/granperc-ovito-venv``, ``GRANPERC_OVITO_VENV`` overrides; made by
``install.sh``); :func:`render_ovito` writes the scene as a ``.npz`` of
plain arrays and runs :mod:`granperc._render3d` there in a subprocess, then
adds the title and legend below the picture with matplotlib. A 3D state can
also be drawn by matplotlib as a projection (``engine="matplotlib"``).

VTK is not used for pictures: Debian's VTK 9.1 is built for X only (no
OSMesa or EGL), so off-screen rendering aborts without a display ("bad X
server connection").

:func:`render` returns a dict with the picture's geometry so that a caller
(the tests) can find where a contact was drawn: ``pixel(points)`` maps
world points (K, 3) to (column, row) pixel coordinates of the PNG.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from .errors import GranpercError
from .state import AXIS_NAMES, coerce_state

__all__ = ["render", "draw_clusters", "cluster_colours", "ovito_venv", "ovito_python", "OVITO_VERSION",
           "add_parser", "cmd_render"]

#: The OVITO release install.sh puts into the venv (the one the renderer was measured with).
OVITO_VERSION = "3.17.2"
#: Strong colours of spanning clusters (by decreasing size), then the pale cycle of the others.
SPANNING_COLOURS = ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
OTHER_COLOURS = ("#7fb3d5", "#f5b041", "#82e0aa", "#c39bd3", "#f1948a", "#76d7c4", "#d7bde2", "#f8c471",
                 "#aed6f1", "#a3e4d7", "#f9e79f", "#d2b4de", "#abebc6", "#fad7a0", "#85c1e9", "#bb8fce")
PATH_COLOUR = "#111111"
NOT_IN_GRAPH = (0.75, 0.75, 0.75)
GRAIN_FACE = (0.93, 0.93, 0.93)
WALL_FACE = (0.80, 0.80, 0.80)
DEFAULT_SIZE = (6.0, 6.0)
DEFAULT_DPI = 150


# ------------------------------------------------------------------ colours
def _rgb(c):
    from matplotlib.colors import to_rgb

    return np.array(to_rgb(c), dtype=float)


def cluster_colours(cluster, spans):
    """(M, 3) RGB per contact: spanning clusters in SPANNING_COLOURS, the others cycling OTHER_COLOURS.

    ``cluster``: (M,) cluster ids (-1 outside the graph: grey), ``spans``:
    (M,) 1 where the contact's cluster spans. Colours follow the cluster id
    (ids are by decreasing size), so every cluster has one colour and the
    largest spanning ones the first strong colours.
    """
    cluster = np.asarray(cluster, dtype=np.int64)
    spans = np.asarray(spans).astype(bool)
    out = np.tile(np.array(NOT_IN_GRAPH), (len(cluster), 1))
    strong = np.array([_rgb(c) for c in SPANNING_COLOURS])
    pale = np.array([_rgb(c) for c in OTHER_COLOURS])
    span_ids = np.unique(cluster[spans & (cluster >= 0)])
    rank = {int(c): k for k, c in enumerate(span_ids)}
    for k in np.flatnonzero(cluster >= 0):
        c = int(cluster[k])
        out[k] = strong[rank[c] % len(strong)] if c in rank else pale[c % len(pale)]
    return out


# ------------------------------------------------------------------ the scene
def _with_axis(st, axis):
    """The state with its percolation axes restricted to ``axis`` (name or index), or unchanged for None."""
    if axis is None:
        return st
    ax = AXIS_NAMES.index(axis) if isinstance(axis, str) else int(axis)
    if not 0 <= ax < st.dim:
        raise GranpercError(f"--axis {AXIS_NAMES[ax] if 0 <= ax < 3 else axis}: the state is {st.dim}D")
    if st.periodic[ax]:
        raise GranpercError(f"--axis {AXIS_NAMES[ax]}: the state is periodic along {AXIS_NAMES[ax]} "
                            "(percolation needs two boundaries)")
    return dataclasses.replace(st, perc_axes=(ax,))


def _segments(st, rows):
    """(K, 2, 3) contact segments (first particle to first + branch vector, minimum image) of contact rows."""
    ci = st.contact_index()[rows]
    start = st.pos[ci[:, 0]]
    return np.stack([start, start + st.branch_vectors(ci)], axis=1)


def _cluster_styles(ex):
    """Per contact (state rows): colour (M, 3), width factor (M,), layer (M,) and the legend entries."""
    C = ex.contacts
    m = len(C)
    cluster, spans = C["cluster"].to_numpy(), C["cluster_spans"].to_numpy().astype(bool)
    path = C["spanning"].to_numpy().astype(bool)
    colour = cluster_colours(cluster, spans)
    width = np.where(spans, 3.2, np.where(cluster >= 0, 1.0, 0.5))
    layer = np.where(spans, 1, 0)
    n_span = int(len(np.unique(cluster[spans]))) if spans.any() else 0
    n_other = int(len(np.unique(cluster[(~spans) & (cluster >= 0)])))
    legend = [
        (f"spanning clusters at r = {ex.r:.3f} ({n_span}, {int(spans.sum())} contacts)",
         SPANNING_COLOURS[0], 3.2),
        (f"their wall-to-wall paths ({int(path.sum())} contacts)", PATH_COLOUR, 1.3),
        (f"other clusters of G(r) ({n_other}, {int(((~spans) & (cluster >= 0)).sum())} contacts)",
         OTHER_COLOURS[0], 1.0),
    ]
    if (cluster < 0).any():
        legend.append((f"outside the graph (wall-wall, {int((cluster < 0).sum())})", NOT_IN_GRAPH, 0.5))
    return dict(colour=colour, width=width, layer=layer, path=path, legend=legend, m=m)


def _title(name, st, r, r_span, axes, extra=""):
    rs = f"{r_span:.4f}" if np.isfinite(r_span) else "none"
    ax = ", ".join(AXIS_NAMES[a] for a in axes)
    head = f"{name}: " if name else ""
    return (f"{head}{st.n_grains} grains, {st.n_contacts} contacts; r = {r:.4f}, r_span = {rs} "
            f"(axis {ax}){extra}" if len(axes) == 1 else
            f"{head}{st.n_grains} grains, {st.n_contacts} contacts; r = {r:.4f}, r_span = {rs} (axes {ax}){extra}")


def _wrap(title, width_px, dpi, fontsize=8):
    """The title in lines that fit ``width_px`` (about 0.55 em per character)."""
    import textwrap

    chars = max(20, int(width_px / (0.55 * fontsize * dpi / 72.0)))
    return "\n".join(textwrap.wrap(title, chars, break_long_words=False, break_on_hyphens=False)) or title


def _view_limits(st, i0, i1):
    """Axis limits of the grains' extent and a margin of two diameters (long walls are cut)."""
    xy = st.pos[:, [i0, i1]]
    g = xy[st.wall < 0] if np.any(st.wall < 0) else xy
    pad = 4.0 * float(np.max(st.radius)) if len(st.radius) else 1.0
    return (g[:, 0].min() - pad, g[:, 0].max() + pad), (g[:, 1].min() - pad, g[:, 1].max() + pad)


def _proj(st, proj):
    if proj is not None:
        return int(proj[0]), int(proj[1])
    if st.dim == 2:
        return 0, 1
    p = st.perc_axes[0] if st.perc_axes else 2
    return (0, p) if p != 0 else (1, 0)  # the percolation axis vertical


def draw_clusters(export, ax=None, proj=None, legend=True, title=None):
    """The clusters of a computed :class:`granperc.export.StateExport` drawn on its packing (matplotlib).

    Contacts as lines centre to centre (minimum image) coloured by cluster:
    spanning clusters wide in strong colours with their wall-to-wall paths
    black over them, other clusters thin in pale colours, wall-wall contacts
    grey; grains as light discs, wall particles faded. ``proj``: the two
    axes drawn (2D: (0, 1); 3D default: x and the first percolation axis).
    Returns the Axes.
    """
    from matplotlib.collections import EllipseCollection, LineCollection
    from matplotlib.lines import Line2D

    from .plot import _plt

    if ax is None:
        _, ax = _plt().subplots(figsize=DEFAULT_SIZE, constrained_layout=True)
    st = export.state
    i0, i1 = _proj(st, proj)
    xy = st.pos[:, [i0, i1]]
    d = 2.0 * st.radius
    wall = st.wall >= 0
    face = np.where(wall[:, None], [[*WALL_FACE, 0.3]], [[*GRAIN_FACE, 1.0]])
    edge = np.where(wall[:, None], [[0.7, 0.7, 0.7, 0.0]], [[0.45, 0.45, 0.45, 0.9]])
    ax.add_collection(EllipseCollection(d, d, np.zeros(len(d)), units="xy", offsets=xy,
                                        offset_transform=ax.transData, facecolors=face, edgecolors=edge,
                                        linewidths=0.3, zorder=1))
    s = _cluster_styles(export)
    if s["m"]:
        seg = _segments(st, np.arange(s["m"]))[:, :, [i0, i1]]
        lw = 0.9 * s["width"]
        for layer, z in ((0, 2), (1, 3)):
            k = s["layer"] == layer
            ax.add_collection(LineCollection(seg[k], colors=s["colour"][k], linewidths=lw[k], capstyle="round",
                                             zorder=z))
        ax.add_collection(LineCollection(seg[s["path"]], colors=PATH_COLOUR, linewidths=1.2, capstyle="round",
                                         zorder=4))
    xl, yl = _view_limits(st, i0, i1)
    ax.set_xlim(*xl)
    ax.set_ylim(*yl)
    ax.set_aspect("equal")
    ax.set_xlabel(AXIS_NAMES[i0])
    ax.set_ylabel(AXIS_NAMES[i1])
    if title:
        ax.set_title(title, fontsize=8)
    if legend:
        handles = [Line2D([], [], color=c, linewidth=w, label=lab) for lab, c, w in s["legend"]]
        handles.append(Line2D([], [], marker="o", linestyle="none", markerfacecolor=(*WALL_FACE, 0.3),
                              markeredgecolor=(0.7, 0.7, 0.7, 0.0), markersize=8, label="wall particles (faded)"))
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=1, frameon=False,
                  fontsize=7)
    return ax


def _pixel_map_2d(ax, height_px):
    """A function (K, 3) world points -> (K, 2) (column, row) PNG pixels of a drawn 2D Axes (after a draw)."""
    trans = ax.transData
    i0, i1 = AXIS_NAMES.index(ax.get_xlabel()), AXIS_NAMES.index(ax.get_ylabel())

    def pixel(points):
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        disp = trans.transform(p[:, [i0, i1]])
        return np.column_stack([disp[:, 0], height_px - disp[:, 1]])

    return pixel


def _save_2d(ax, path, dpi):
    from .outputs import atomic_write_by_name
    from .plot import _plt

    fig = ax.figure
    fig.canvas.draw()  # final layout, so that the pixel map is the picture's
    w, h = fig.canvas.get_width_height()
    pixel = _pixel_map_2d(ax, h)

    def write(tmp):
        fig.savefig(tmp, dpi=dpi, format="png")

    atomic_write_by_name(path, write)
    _plt().close(fig)
    return pixel, (w, h)


# ------------------------------------------------------------------ OVITO (3D)
def ovito_venv() -> str:
    """The OVITO virtual environment: ``$GRANPERC_OVITO_VENV`` or ``~/.cache/granperc-ovito-venv``."""
    return os.environ.get("GRANPERC_OVITO_VENV") or os.path.join(os.path.expanduser("~"), ".cache",
                                                                 "granperc-ovito-venv")


def ovito_python() -> str:
    """The venv's python; GranpercError (saying to run install.sh) when the venv or its ovito is missing."""
    venv = ovito_venv()
    py = os.path.join(venv, "bin", "python")
    if not os.path.exists(py):
        raise GranpercError(f"3D pictures need OVITO's Python module in its own virtual environment, and there is "
                            f"none at {venv}: run bash install.sh (it makes it; or set GRANPERC_OVITO_VENV)")
    return py


def _ovito_env():
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "DISPLAY")}
    env["OVITO_GUI_MODE"] = "0"
    return env


def _ovito_failure(text, venv):
    t = text.lower()
    last = next((ln.strip() for ln in reversed(text.strip().splitlines()) if ln.strip()), "no output")
    if "no module named 'ovito'" in t or "no module named ovito" in t:
        return (f"3D pictures need OVITO's Python module, which is not installed in {venv}: run bash install.sh "
                f"(pip install ovito=={OVITO_VERSION} into that venv)")
    if "vulkan" in t:
        return ("OVITO could not start its renderer: it needs the Vulkan loader and a driver (Debian: apt-get "
                "install libvulkan1 mesa-vulkan-drivers, a CPU driver, no GPU needed): run bash install.sh")
    return f"OVITO failed to render: {last[:300]}"


def _ovito_scene(st, colour, width, transp_b, pcolour, ptransp, pscale, size_px, up_axis):
    """The arrays of SCENE.npz for :mod:`granperc._render3d`."""
    ci = st.contact_index() if st.n_contacts else np.zeros((0, 2), dtype=np.int64)
    if len(ci):
        branch = st.branch_vectors(ci)
        shift = st.pos[ci[:, 0]] + branch - st.pos[ci[:, 1]]
        L = st.box_size
        image = np.zeros((len(ci), 3), dtype=np.int32)
        for a in range(3):
            if st.periodic[a]:
                image[:, a] = np.rint(shift[:, a] / L[a]).astype(np.int32)
    else:
        image = np.zeros((0, 3), dtype=np.int32)
    # only what lies near the grains (long walls, a silo's empty upper part, would shrink the picture)
    g = st.wall < 0
    if np.any(g):
        pad = 2.0 * float(np.max(st.radius))
        lo, hi = st.pos[g].min(axis=0) - pad, st.pos[g].max(axis=0) + pad
        keep = np.all((st.pos >= lo) & (st.pos <= hi), axis=1)
    else:
        keep = np.ones(st.n_particles, dtype=bool)
    new_row = np.full(st.n_particles, -1, dtype=np.int64)
    new_row[keep] = np.arange(int(keep.sum()))
    kb = np.all(keep[ci], axis=1) if len(ci) else np.zeros(0, dtype=bool)
    ci, image = new_row[ci[kb]], image[kb]
    colour, width, transp_b = colour[kb], width[kb], transp_b[kb]
    cell = np.zeros((3, 4))
    cell[:, :3] = np.diag(st.box_size)
    cell[:, 3] = st.box_lo
    u = np.zeros(3)
    u[up_axis] = 1.0
    e1, e2 = (up_axis + 1) % 3, (up_axis + 2) % 3
    view = np.zeros(3)
    view[e1], view[e2], view[up_axis] = -0.45, -1.0, -0.3  # from the side, a little above
    return dict(pos=st.pos[keep].astype(float), radius=(np.broadcast_to(pscale, st.radius.shape) * st.radius)[keep],
                pcolor=pcolour[keep], ptransp=ptransp[keep], pairs=ci.astype(np.int64), image=image, bcolor=colour, bwidth=width,
                btransp=transp_b, cell=cell, pbc=st.periodic.astype(bool), view_dir=view, view_up=u,
                size=np.array(size_px, dtype=np.int64))


def render_ovito(scene, path, title, legend, size_px, band_px, dpi, timeout=600):
    """Render ``scene`` (arrays of :func:`_ovito_scene`) with OVITO in its venv; add title and legend below.

    Returns (pixel map, (W, H), timings dict).
    """
    from matplotlib.lines import Line2D

    from .outputs import atomic_write_by_name
    from .plot import _plt

    py = ovito_python()
    helper = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_render3d.py")
    W, H = size_px
    with tempfile.TemporaryDirectory(prefix="granperc-render-") as tmp:
        npz, png, cam = (os.path.join(tmp, n) for n in ("scene.npz", "ovito.png", "camera.json"))
        sc = dict(scene)
        sc["size"] = np.array([W, H - band_px], dtype=np.int64)
        np.savez(npz, **sc)
        t0 = time.perf_counter()
        try:
            res = subprocess.run([py, "-I", helper, npz, png, cam], capture_output=True, text=True, timeout=timeout,
                                 env=_ovito_env(), cwd=tmp)
        except subprocess.TimeoutExpired:
            raise GranpercError(f"OVITO did not finish the picture in {timeout} s") from None
        except OSError as exc:
            raise GranpercError(f"cannot run OVITO's python {py}: {exc.strerror or exc}: run bash install.sh") \
                from None
        if res.returncode != 0 or not os.path.exists(png):
            raise GranpercError(_ovito_failure(res.stdout + res.stderr, ovito_venv()))
        camera = json.load(open(cam))
        camera["subprocess_s"] = round(time.perf_counter() - t0, 3)
        plt = _plt()
        img = plt.imread(png)
    fig = plt.figure(figsize=(W / dpi, H / dpi), dpi=dpi)
    fig.figimage(img, xo=0, yo=band_px, origin="upper")
    fig.text(0.5, 1.0 - 4.0 / H, _wrap(title, W, dpi), ha="center", va="top", fontsize=8)
    handles = [Line2D([], [], color=c, linewidth=w, label=lab) for lab, c, w in legend]
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=1, frameon=False, fontsize=7)

    def write(tmp):
        fig.savefig(tmp, dpi=dpi, format="png")

    atomic_write_by_name(path, write)
    plt.close(fig)
    pos, d, up = (np.array(camera[k], dtype=float) for k in ("pos", "dir", "up"))
    d /= np.linalg.norm(d)
    right = np.cross(d, up)
    right /= np.linalg.norm(right)
    up2 = np.cross(right, d)
    h_img = H - band_px
    s = 0.5 * h_img / float(camera["fov"])

    def pixel(points):
        p = np.asarray(points, dtype=float).reshape(-1, 3) - pos
        return np.column_stack([0.5 * W + s * (p @ right), 0.5 * h_img - s * (p @ up2)])

    return pixel, (W, H), camera


# ------------------------------------------------------------------ render
def _name_of(source):
    if isinstance(source, (str, os.PathLike)):
        b = os.path.basename(os.fspath(source))
        return b[:-4] if b.endswith(".npz") else b
    return ""


def render(source, path, r=None, axis=None, chains=False, size=DEFAULT_SIZE, dpi=DEFAULT_DPI, engine="auto",
           name=None, timeout=600):
    """Draw a state's clusters (or, ``chains=True``, the three force-chain sets) into the PNG ``path``.

    Parameters
    ----------
    source : State or path
    r : float in [0, 1], optional
        Linearity of the clusters (default: the state's r_span). With
        ``chains``: the spanning clusters at this r instead of r_span.
    axis : {"x", "y", "z"} or int, optional
        Percolation axis (default: the state's own axes). In 3D it is the
        picture's vertical.
    size : (float, float)
        Picture size in inches (pixels = size x dpi).
    engine : {"auto", "matplotlib", "ovito"}
        auto: matplotlib for 2D states, OVITO for 3D ones; matplotlib on a
        3D state draws a projection (x and the percolation axis).

    Returns
    -------
    dict: ``path``, ``engine``, ``size_px`` (W, H), ``pixel`` (world points
    (K, 3) -> (K, 2) column, row of the PNG), ``r``, ``r_span``, counts, the
    contact masks drawn (``spanning_cluster``, ``path``; chains: ``sets``) and
    timings (``seconds``; OVITO: ``camera`` with its setup and render times).
    """
    from .export import StateExport, _check_r

    t0 = time.perf_counter()
    if r is not None:
        r = _check_r(r)
    if engine not in ("auto", "matplotlib", "ovito"):
        raise GranpercError(f"engine: expected auto, matplotlib or ovito, got {engine!r}")
    w_in, h_in = (float(size[0]), float(size[1]))
    if not (w_in > 0 and h_in > 0 and np.isfinite(w_in) and np.isfinite(h_in)) or dpi <= 0:
        raise GranpercError(f"size {size!r} / dpi {dpi!r}: must be positive")
    W, H = int(round(w_in * dpi)), int(round(h_in * dpi))
    if min(W, H) < 64 or max(W, H) > 12000:
        raise GranpercError(f"picture of {W} x {H} pixels: size x dpi must be between 64 and 12000 pixels")
    name = _name_of(source) if name is None else name
    st = _with_axis(coerce_state(source), axis)
    if st.n_contacts == 0:
        raise GranpercError(f"{name or 'state'}: no contacts to draw")
    if not st.perc_axes:
        raise GranpercError(f"{name or 'state'}: no percolation axis (give --axis)")
    use = ("ovito" if st.dim == 3 else "matplotlib") if engine == "auto" else engine
    if use == "ovito" and st.dim == 2:
        raise GranpercError("engine ovito draws 3D states; a 2D state is drawn by matplotlib")
    info = {"path": os.fspath(path), "engine": use, "dim": st.dim}
    ci = st.contact_index()
    if chains:
        info.update(_render_chains(st, path, r, name, use, (W, H), dpi, timeout))
    else:
        ex = StateExport(r=r).compute(st)
        C = ex.contacts
        info.update(r=ex.r, r_span=ex.r_span, n_clusters=ex.n_clusters, n_spanning_clusters=ex.n_spanning_clusters,
                    spanning_cluster=C["cluster_spans"].to_numpy().astype(bool),
                    path_contacts=C["spanning"].to_numpy().astype(bool), colours=None)
        title = _title(name, st, ex.r, ex.r_span, st.perc_axes)
        s = _cluster_styles(ex)
        info["colours"] = s["colour"]
        if use == "matplotlib":
            from .plot import _plt

            fig, ax = _plt().subplots(figsize=(w_in, h_in), dpi=dpi, constrained_layout=True)
            draw_clusters(ex, ax=ax, title=_wrap(title, W, dpi))
            info["pixel"], info["size_px"] = _save_2d(ax, path, dpi)
        else:
            colour = s["colour"].copy()
            colour[s["path"]] = _rgb(PATH_COLOUR)
            dp = 2.0 * float(np.mean(st.radius))
            width = dp * np.where(s["path"], 0.32, np.where(s["layer"] == 1, 0.28, 0.08))
            transp = np.zeros(len(width))  # Tachyon draws translucent bonds as pale ghosts: none
            band = _band_px(len(s["legend"]), dpi)
            scene = _ovito_scene(st, colour, width, transp, *_particle_look(st), (W, H - band),
                                 st.perc_axes[0])
            legend = [(lab, c if k != 1 else PATH_COLOUR, w) for k, (lab, c, w) in enumerate(s["legend"])]
            legend.append(("grains (grey spheres, shrunk), wall particles (small, pale)", "#8c8c8c", 4.0))
            info["pixel"], info["size_px"], info["camera"] = render_ovito(scene, path, title, legend, (W, H), band,
                                                                          dpi, timeout)
    info["contact_rows"] = ci
    info["seconds"] = round(time.perf_counter() - t0, 3)
    return info


def _band_px(n_legend, dpi):
    """Height of the legend band below an OVITO picture (7 pt lines)."""
    return int(round((n_legend + 1.6) * 7 * 1.45 / 72.0 * dpi))


def _particle_look(st):
    """(colour (N, 3), transparency (N,), radius scale (N,)): grains grey, wall particles small and pale."""
    wall = st.wall >= 0
    # Tachyon renders translucent objects as white ghosts that hide what is behind (a silo's front wall):
    # wall particles are faded by being small and pale instead
    colour = np.where(wall[:, None], [[0.85, 0.85, 0.85]], [[0.55, 0.55, 0.55]])
    transp = np.zeros(len(wall))
    return colour.astype(float), transp.astype(float), np.where(wall, 0.22, 0.35)


def _render_chains(st, path, r, name, use, size_px, dpi, timeout):
    """The three force-chain sets (issue 34) drawn on one packing; returns the info entries."""
    from .analysis.chaincompare import ChainComparison
    from .plot import CHAIN_SET_STYLE, _plt, plot_chain_comparison

    cmp_ = ChainComparison(r_c=r).compute(st)
    sets = ["rc", "rc_path", "strong", "chains"] if r is not None else ["span", "span_path", "strong", "chains"]
    r_used = cmp_.r_span if r is None else r
    extra = f"; F_c = {cmp_.F_c:.3f}" if np.isfinite(cmp_.F_c) else ""
    title = _title(name, st, r_used, cmp_.r_span, st.perc_axes, extra)
    out = {"r": r_used, "r_span": cmp_.r_span, "F_c": cmp_.F_c, "sets": {k: cmp_.sets[k] for k in sets}}
    W, H = size_px
    if use == "matplotlib":
        fig, ax = _plt().subplots(figsize=(W / dpi, H / dpi), dpi=dpi, constrained_layout=True)
        plot_chain_comparison(cmp_, ax=ax, sets=sets, proj=_proj(st, None))
        ax.set_title(_wrap(title, W, dpi), fontsize=8)
        out["pixel"], out["size_px"] = _save_2d(ax, path, dpi)
        return out
    m = st.n_contacts
    colour = np.tile(np.array([0.72, 0.72, 0.72]), (m, 1))
    rad = float(np.mean(st.radius))
    width = np.full(m, 0.12 * rad)
    transp = np.zeros(m)
    legend = []
    for nm in sets:  # bottom first: a later set paints over an earlier one
        c, w, a, label = CHAIN_SET_STYLE[nm]
        k = cmp_.sets[nm]
        colour[k] = _rgb(c)
        width[k] = rad * {"span": 0.5, "rc": 0.5, "span_path": 0.4, "rc_path": 0.4, "strong": 0.2,
                          "chains": 0.22}[nm]
        transp[k] = 0.0
        legend.append((f"{label} ({int(np.count_nonzero(k))})", c, w))
    band = _band_px(len(legend), dpi)
    scene = _ovito_scene(st, colour, width, transp, *_particle_look(st), (W, H - band), st.perc_axes[0])
    out["pixel"], out["size_px"], out["camera"] = render_ovito(scene, path, title, legend, (W, H), band, dpi,
                                                               timeout)
    return out


# ------------------------------------------------------------------ command line
def _size_arg(text):
    import argparse

    parts = text.lower().replace(",", "x").split("x")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) not in (1, 2) or not all(np.isfinite(v) and v > 0 for v in vals):
        raise argparse.ArgumentTypeError(f"expected W or WxH in inches (e.g. 6x6), got {text!r}")
    return (vals[0], vals[-1])


def _dpi_arg(text):
    import argparse

    try:
        v = int(text)
    except ValueError:
        v = 0
    if not 10 <= v <= 1200:
        raise argparse.ArgumentTypeError(f"expected an integer from 10 to 1200, got {text!r}")
    return v


def add_parser(sub, options=None):
    """Add the ``render`` subcommand to ``sub`` (the subparsers of ``granperc``'s parser); return it."""
    from ._argtypes import linearity as _r_arg

    q = sub.add_parser(
        "render", help="a picture (PNG) of a state's linearity clusters or of its force chains three ways",
        description="Draw one state: the clusters of G(R) coloured (each cluster its own colour), the spanning "
        "ones wide with their wall-to-wall paths in black, wall particles faded; or, with --chains, the spanning "
        "clusters, the strong network at F_c and the classical force chains (Peters et al. 2005) on one packing. "
        "2D states by matplotlib; 3D states by OVITO's software renderer from its own virtual environment "
        "(made by install.sh). docs/viewers.md.")
    q.add_argument("state", metavar="STATE", help="state file (.npz)")
    q.add_argument("-o", "--out", required=True, metavar="PICTURE.png", help="picture to write (PNG)")
    q.add_argument("--r", type=_r_arg, default=None, metavar="R",
                   help="linearity of the clusters, in [0, 1] (default: the state's r_span)")
    q.add_argument("--axis", choices=("x", "y", "z"), default=None,
                   help="percolation axis (default: the state's own; in 3D the picture's vertical)")
    q.add_argument("--chains", action="store_true",
                   help="draw the three force-chain sets (spanning clusters, strong network, classical chains)")
    q.add_argument("--size", type=_size_arg, default=DEFAULT_SIZE, metavar="WxH",
                   help=f"picture size in inches (default {DEFAULT_SIZE[0]:g}x{DEFAULT_SIZE[1]:g})")
    q.add_argument("--dpi", type=_dpi_arg, default=DEFAULT_DPI, help=f"pixels per inch (default {DEFAULT_DPI})")
    q.add_argument("--engine", choices=("auto", "matplotlib", "ovito"), default="auto",
                   help="auto (default): matplotlib for 2D states, OVITO for 3D; matplotlib on a 3D state draws "
                   "a projection")
    q.set_defaults(func=cmd_render)
    return q


def cmd_render(args):
    """``granperc render``: one picture of one state."""
    from .outputs import check_no_file_in_the_way
    from .state import load_state

    out = args.out
    if not out.lower().endswith(".png"):
        raise GranpercError(f"-o {out}: the picture is a PNG; name it .png")
    if os.path.isdir(out):
        raise GranpercError(f"-o {out}: is a directory, expected a .png file name")
    check_no_file_in_the_way(out)
    parent = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(parent):
        raise GranpercError(f"-o {out}: directory {os.path.dirname(out) or '.'} does not exist")
    if os.path.isdir(args.state):
        raise GranpercError(f"{args.state}: is a directory, expected a state file")
    st = load_state(args.state)
    info = render(st, out, r=args.r, axis=args.axis, chains=args.chains, size=args.size, dpi=args.dpi,
                  engine=args.engine, name=_name_of(args.state))
    what = "force chains three ways" if args.chains else f"{info.get('n_clusters', 0)} clusters"
    W, H = info["size_px"]
    print(f"rendered {args.state} ({what}, r = {info['r']:.4f}, {info['engine']}) -> {out} ({W} x {H} px, "
          f"{info['seconds']:.1f} s)")
    return 0


if __name__ == "__main__":  # python -m granperc.render STATE -o PICTURE.png
    import argparse

    p = argparse.ArgumentParser(prog="granperc render")
    sp = p.add_subparsers(dest="command")
    add_parser(sp)
    a = p.parse_args(["render", *sys.argv[1:]])
    a.prog = "granperc render"
    try:
        sys.exit(cmd_render(a))
    except GranpercError as exc:
        sys.stderr.write(f"granperc render: error: {' '.join(str(exc).split())}\n")
        sys.exit(2)
