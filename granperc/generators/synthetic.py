"""Synthetic jammed packings, made without YADE (for tests and benchmarks).

:func:`jammed_packing` builds a dense, disordered, mechanically stable packing
of polydisperse frictionless spheres (discs in 2D: spheres constrained to a
plane) between two rows of fixed wall particles, periodic along the other
axes. It is *not* a DEM scene (no friction, no loading history): it gives the
analysis a realistic contact network of any size in seconds. The recipe is
the standard one of jamming studies (O'Hern et al., Phys. Rev. E 68, 011306
(2003)): random positions at a packing fraction slightly above jamming, then
minimisation of the harmonic overlap energy

    U = sum over overlapping pairs of (k/2) delta_ij^2,  delta_ij = R_i + R_j - |x_i - x_j|,

with the FIRE algorithm (Bitzek et al., Phys. Rev. Lett. 97, 170201 (2006)).
Each FIRE step is vectorised numpy over a Verlet neighbour list (built with
``scipy.spatial.cKDTree`` and rebuilt when a grain has moved half the skin):
O(N) work per step, O(N log N) per rebuild.

Contacts of the result are the overlapping pairs (grain-grain and
grain-wall; wall-wall pairs are not contacts), with normal force
F_n = k delta (k = 1.336e5 m_p g/d_p by default, SPEC section 1). Tangential
forces are zero (frictionless), so frictionless isostaticity, Z = 2 dim,
is the reference for the mean coordination of the non-rattler grains.
"""

from __future__ import annotations

import os
import time
from typing import Optional

import numpy as np
from scipy.spatial import cKDTree

from .._version import __version__
from ..errors import GranpercError
from ..analysis.packing import PackingStats, coordination_of
from ..state import State, Wall, load_state

__all__ = ["jammed_packing", "cached_packing", "coordination"]

#: Default packing fraction per dimension: a few percent above random close
#: packing of this polydispersity in the walled cell (measured; see docs/benchmarks.md).
DEFAULT_PHI = {2: 0.85, 3: 0.655}
#: Default FIRE tolerance per dimension (rms net force / mean contact force):
#: 3D relaxes much more slowly near jamming, so it stops earlier.
DEFAULT_FTOL = {2: 1e-3, 3: 1e-2}
#: Default normal stiffness (SPEC section 1), m_p g / d_p.
K_N = 1.336e5


def jammed_packing(
    n: int,
    dim: int = 2,
    seed: int = 0,
    phi: Optional[float] = None,
    walls: bool = True,
    periodic_x: bool = True,
    periodic_z: bool = True,
    aspect: float = 1.0,
    k: float = K_N,
    d_min: float = 0.8,
    d_max: float = 1.2,
    ftol: Optional[float] = None,
    max_iter: int = 20000,
    skin: float = 0.25,
    verbose: bool = False,
) -> State:
    """Make a jammed, polydisperse packing between two particle walls.

    Parameters
    ----------
    n : int
        Number of grains (wall particles come in addition), >= 2.
    dim : {2, 3}
        Dimension. 2D grains are spheres with centres in the plane z = 0.
    seed : int
        Seed of the random diameters and initial positions (reproducible).
    phi : float, optional
        Packing fraction of the grains in the gap between the wall rows
        (grain volume / (transverse area x (H - 1)), H the distance between
        the wall-row centre lines). Default :data:`DEFAULT_PHI`; it must be
        above jamming (else :class:`~granperc.errors.GranpercError`).
    walls : bool
        Rows of fixed wall particles of diameter 1, touching, at the bottom
        (wall ``"y-"``) and top (``"y+"``): a line in 2D, a triangular
        lattice in 3D. Without walls the grains are held by flat,
        particle-free boundaries at the y bounds of the box, which then
        count as the percolation boundaries (``boundary_width`` 1).
    periodic_x, periodic_z : bool
        Periodicity of x (and of z in 3D). A non-periodic transverse axis is
        closed by flat frictionless boundaries without particles.
    aspect : float
        Height (gap) over the x length of the cell.
    k : float
        Normal stiffness: stored forces are ``fn = k * overlap``.
    d_min, d_max : float
        Grain diameters are uniform in [d_min, d_max] (SPEC: [0.8, 1.2]).
    ftol : float, optional
        Convergence: the root-mean-square net force on the grains below
        ``ftol`` times the mean contact force (the largest net force is
        reported in ``meta["packing"]["residual_max"]``). Default
        :data:`DEFAULT_FTOL`.
    max_iter : int
        Most FIRE steps; reaching it raises :class:`GranpercError`.
    skin : float
        Verlet skin of the neighbour list, in d_p.
    verbose : bool
        Print progress.

    Returns
    -------
    State
        ``perc_axes = (1,)``, ``meta["scene"] = "synthetic-jammed"``, and in
        ``meta["packing"]`` the diagnostics: achieved residual, iterations,
        time, mean/max overlap, mean coordination (all grains and
        non-rattlers), rattler count.

    Notes
    -----
    Cost: O(N) per FIRE step; the number of steps grows slowly with N
    (measured: about 1.2e4 steps, 10-15 s, at N = 1e4 in 2D; 4.3e3 steps,
    5 min, at N = 1.5e5 in 3D with the looser 3D tolerance; 2-core Xeon,
    shared).
    """
    t0 = time.perf_counter()
    n = int(n)
    if n < 2:
        raise GranpercError(f"jammed_packing: need at least 2 grains, got n={n}")
    if dim not in (2, 3):
        raise GranpercError(f"jammed_packing: dim must be 2 or 3, got {dim}")
    if not (0 < d_min <= d_max):
        raise GranpercError(f"jammed_packing: need 0 < d_min <= d_max, got {d_min}, {d_max}")
    if not (aspect > 0):
        raise GranpercError(f"jammed_packing: aspect must be > 0, got {aspect}")
    phi = DEFAULT_PHI[dim] if phi is None else float(phi)
    ftol = DEFAULT_FTOL[dim] if ftol is None else float(ftol)
    phi_max = 0.95 if dim == 2 else 0.80
    if not (0.0 < phi < phi_max):
        raise GranpercError(f"jammed_packing: phi must be in (0, {phi_max}) for dim={dim}, got {phi}")
    rng = np.random.default_rng(seed)
    diam = rng.uniform(d_min, d_max, n)
    rad = 0.5 * diam
    vol = np.sum(np.pi * diam**2 / 4.0) if dim == 2 else np.sum(np.pi * diam**3 / 6.0)

    # ---------------------------------------------------------------- cell
    per = np.array([bool(periodic_x), False, bool(periodic_z) and dim == 3])
    row = np.sqrt(3.0) / 2.0  # row spacing of the 3D triangular wall lattice
    if dim == 2:
        lx = max(2, int(round(np.sqrt(vol / (phi * aspect)))))
        lz = 0.0
        gap = vol / (phi * lx)
    else:
        side = (vol / (phi * aspect)) ** (1.0 / 3.0)
        lx = max(2, int(round(side)))
        nz = max(2, 2 * int(round(side / row / 2.0)))
        lz = nz * row
        gap = vol / (phi * lx * lz)
    if walls:
        height = gap + 1.0  # wall-row centre lines at y = 0 and y = height
        y_lo, y_hi = 0.0, height
        box_lo = np.array([0.0, -0.5, 0.0])
        box_hi = np.array([float(lx), height + 0.5, lz if dim == 3 else 0.0])
    else:
        height = gap
        y_lo, y_hi = 0.0, height
        box_lo = np.array([0.0, 0.0, 0.0])
        box_hi = np.array([float(lx), height, lz if dim == 3 else 0.0])
    if dim == 2:
        box_lo[2], box_hi[2] = -0.5, 0.5
    period = np.array([float(lx), 0.0, lz])

    # -------------------------------------------------------- wall particles
    if walls:
        if dim == 2:
            wx = np.arange(lx) + 0.5
            wrow = np.column_stack([wx, np.zeros(lx), np.zeros(lx)])
        else:
            ix, iz = np.meshgrid(np.arange(lx), np.arange(nz), indexing="ij")
            wx = (ix + 0.5 + 0.5 * (iz % 2)).ravel()
            wz = ((iz + 0.5) * row).ravel()
            wrow = np.column_stack([wx, np.zeros_like(wx), wz])
        wall_lo = wrow.copy()
        wall_hi = wrow.copy()
        wall_hi[:, 1] = height
        wpos = np.vstack([wall_lo, wall_hi])
        wflag = np.concatenate([np.zeros(len(wrow), int), np.ones(len(wrow), int)])
    else:
        wpos = np.zeros((0, 3))
        wflag = np.zeros(0, int)
    nw = len(wpos)
    wrad = np.full(nw, 0.5)

    # ------------------------------------------------------ initial positions
    x = np.zeros((n, 3))
    x[:, 0] = rng.uniform(0.0, lx, n)
    margin = 0.5 if walls else 0.0
    x[:, 1] = rng.uniform(y_lo + margin + 0.4 * d_min, y_hi - margin - 0.4 * d_min, n) if gap > d_min else 0.5 * height
    if dim == 3:
        x[:, 2] = rng.uniform(0.0, lz, n)

    allrad = np.concatenate([rad, wrad])
    # flat boundaries: y always (a safety net behind the wall rows; the real
    # boundary without walls), x / z where not periodic
    flat = [(1, y_lo, y_hi)]
    if not per[0]:
        flat.append((0, 0.0, float(lx)))
    if dim == 3 and not per[2]:
        flat.append((2, 0.0, lz))

    x, info = _fire(x, rad, wpos, allrad, per, period, flat, dim, ftol, max_iter, skin, verbose)

    # ---------------------------------------------------------- the contacts
    pos = np.vstack([x, wpos])
    for ax in range(3):
        if per[ax]:
            pos[:, ax] = _wrap(pos[:, ax], period[ax])
    pairs = _pairs(pos, allrad, per, period, dim, 0.0, n)
    dvec = pos[pairs[:, 1]] - pos[pairs[:, 0]]
    dvec = _min_image(dvec, per, period)
    dist = np.sqrt(np.sum(dvec**2, axis=1))
    ov = allrad[pairs[:, 0]] + allrad[pairs[:, 1]] - dist
    keep = ov > 0
    pairs, ov = pairs[keep], ov[keep]
    if len(pairs) == 0:
        raise GranpercError(
            f"jammed_packing: no contacts after minimisation (phi={phi} is below jamming); raise phi"
        )
    mean_ov = float(np.mean(ov))
    if mean_ov < 1e-6:
        raise GranpercError(
            f"jammed_packing: mean overlap {mean_ov:.2g} d_p: phi={phi} is at or below jamming "
            f"(the packing is not compressed); raise phi"
        )
    wall_arr = np.concatenate([np.full(n, -1, dtype=np.int64), wflag.astype(np.int64)])
    wall_list = [Wall("y-", 1, -1), Wall("y+", 1, +1)] if walls else []
    params = dict(n=n, dim=dim, seed=seed, phi=phi, walls=bool(walls), periodic_x=bool(periodic_x),
                  periodic_z=bool(periodic_z), aspect=aspect, k=k, d_min=d_min, d_max=d_max,
                  ftol=ftol, max_iter=max_iter, skin=skin)
    meta = dict(scene="synthetic-jammed", params=params, seed=seed, packing=info,
                software={"granperc": __version__, "numpy": np.__version__})
    st = State.from_arrays(
        pos, np.concatenate([rad, wrad]), pairs, k * ov,
        dim=dim, box_lo=box_lo, box_hi=box_hi, periodic=per, perc_axes=(1,),
        wall=wall_arr, walls=wall_list, boundary_width=1.0, meta=meta,
    )
    # coordination: the packing statistics' rattler definition, frictionless convention (dim + 1)
    ps = PackingStats(min_contacts=dim + 1).compute(st)
    z_all, z_nr, n_ratt = ps.z_all, ps.z, int(np.count_nonzero(ps.rattler))
    st.meta["packing"].update(
        mean_overlap=mean_ov,
        max_overlap=float(np.max(ov)),
        max_overlap_rel=float(np.max(ov / (2.0 * np.minimum(allrad[pairs[:, 0]], allrad[pairs[:, 1]])))),
        z_mean=z_all,
        z_nonrattler=z_nr,
        n_rattlers=n_ratt,
        n_contacts=int(len(pairs)),
        time_s=time.perf_counter() - t0,
    )
    if verbose:
        print(f"jammed_packing: {n} grains, {len(pairs)} contacts, Z={z_all:.3f} "
              f"(non-rattlers {z_nr:.3f}), {info['iterations']} steps, {info['time_s']:.1f} s")
    return st


def coordination(pairs: np.ndarray, n_grains: int, dim: int):
    """Mean coordination of the grains from contact row pairs, frictionless convention.

    The rattler definition of :class:`granperc.analysis.packing.PackingStats` with
    ``min_contacts = dim + 1`` (:func:`granperc.analysis.packing.coordination_of`):
    a grain with fewer than ``dim + 1`` contacts is a rattler, removed
    repeatedly until none changes. Grains are rows ``0 .. n_grains - 1``;
    wall particles (rows >= n_grains) are not grains, but a grain's contacts
    with them count in its coordination. For a state, prefer
    ``PackingStats(min_contacts=dim + 1).compute(state)``. O(C) per removal
    pass for C contacts.

    Parameters
    ----------
    pairs : (C, 2) int
        Particle rows of the contacts (all force-bearing, none wall-wall).
    n_grains : int
        Number of grains.
    dim : {2, 3}
        Dimension: a rattler is a grain with fewer than ``dim + 1`` contacts.

    Returns
    -------
    z_all : float
        Sum of the grains' contact numbers / n_grains (0 without grains).
    z_nonrattler : float
        :attr:`PackingStats.z`: contact ends of the non-rattler grains with
        non-rattlers or wall particles / their number (0 if there are none).
    n_rattlers : int
        Number of rattlers.
    """
    if dim not in (2, 3):
        raise GranpercError(f"coordination: dim must be 2 or 3, got {dim}")
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if n_grains <= 0:
        return 0.0, 0.0, 0
    n = max(int(n_grains), int(pairs.max()) + 1 if len(pairs) else 0)
    grain = np.arange(n) < n_grains
    z_nr, z_all, rattler = coordination_of(pairs[:, 0], pairs[:, 1], grain, dim + 1)
    return z_all, (z_nr if np.isfinite(z_nr) else 0.0), int(np.count_nonzero(rattler))


def cached_packing(path: str, **kwargs) -> State:
    """Load the packing at ``path`` if it was made with the same parameters, else make and save it.

    ``kwargs`` are those of :func:`jammed_packing`. The parameters are
    compared with ``meta["params"]`` of the cached file, so a stale cache is
    rebuilt, never silently reused.
    """
    if os.path.exists(path):
        st = load_state(path)
        want = {key: val for key, val in kwargs.items() if key != "verbose"}
        have = st.meta.get("params", {})
        if all(have.get(key) == val for key, val in want.items()):
            return st
    st = jammed_packing(**kwargs)
    st.save(path)
    return st


# --------------------------------------------------------------- internals
def _wrap(v, length):
    w = v - length * np.floor(v / length)
    w[w >= length] = 0.0
    return w


def _min_image(d, per, period):
    for ax in range(3):
        if per[ax]:
            d[:, ax] -= period[ax] * np.rint(d[:, ax] / period[ax])
    return d


def _pairs(pos, allrad, per, period, dim, skin, n_grains):
    """Row pairs (i < j) with centre distance < R_i + R_j + skin, wall-wall pairs dropped."""
    cols = slice(0, dim)
    p = pos[:, cols].copy()
    box = np.where(per[:dim], period[:dim], 0.0)
    for ax in range(dim):
        if per[ax]:
            p[:, ax] = _wrap(p[:, ax], period[ax])
    tree = cKDTree(p, boxsize=box if np.any(per[:dim]) else None)
    cut = 2.0 * float(allrad.max()) + skin
    pr = tree.query_pairs(cut, output_type="ndarray")
    if len(pr) == 0:
        return pr.reshape(0, 2).astype(np.int64)
    pr = pr[(pr[:, 0] < n_grains) | (pr[:, 1] < n_grains)]
    d = p[pr[:, 1]] - p[pr[:, 0]]
    for ax in range(dim):
        if per[ax]:
            d[:, ax] -= period[ax] * np.rint(d[:, ax] / period[ax])
    dist2 = np.sum(d**2, axis=1)
    lim = allrad[pr[:, 0]] + allrad[pr[:, 1]] + skin
    pr = pr[dist2 < lim**2]
    pr.sort(axis=1)
    return pr.astype(np.int64)


def _fire(x, rad, wpos, allrad, per, period, flat, dim, ftol, max_iter, skin, verbose):
    """FIRE minimisation of the harmonic overlap energy (k = 1, unit masses).

    Moves the grains (first ``len(rad)`` rows); wall particles stay fixed.
    The steps between two neighbour-list builds run in one compiled
    (numba) loop, :func:`_fire_steps`; O(N) per step.
    """
    n = len(rad)
    cols = dim
    allp = np.zeros((n + len(wpos), cols))
    allp[:n] = x[:, :cols]
    allp[n:] = wpos[:, :cols]
    per_d = np.ascontiguousarray(per[:cols], dtype=np.bool_)
    period_d = np.ascontiguousarray(period[:cols], dtype=np.float64)
    flat_arr = np.array([[ax, lo, hi] for ax, lo, hi in flat], dtype=np.float64).reshape(-1, 3)
    # FIRE parameters (Bitzek et al. 2006); dt_max below the stability limit
    # 2/omega_max of the unit-mass, k = 1 network (omega_max^2 ~ 2 x the
    # coordination of a caged grain)
    dt_max = 0.4 if dim == 2 else 0.3
    ctrl = np.array([0.05, dt_max, 0.1, 0.0])  # dt, dt_max, alpha, n_pos
    v = np.zeros((n, cols))
    out = np.zeros(3)  # residual, residual_max, mean overlap
    n_build = 0
    it = 0
    t_start = time.perf_counter()
    kernel = _kernel()
    while it < max_iter:
        full = np.zeros((len(allp), 3))
        full[:, :cols] = allp
        pairs = _pairs(full, allrad, per, period, dim, skin, n)
        n_build += 1
        ref = allp[:n].copy()
        steps, status = kernel(allp, v, n, allrad, pairs, per_d, period_d, flat_arr, ctrl,
                               ref, 0.5 * skin, ftol, max_iter - it, out)
        it += steps
        if verbose and n_build % 20 == 0:
            print(f"  FIRE step {it} ({time.perf_counter() - t_start:.1f} s): residual {out[0]:.3g} "
                  f"(max {out[1]:.3g}), mean overlap {out[2]:.3g}, dt {ctrl[0]:.3g}")
        if status == 1:
            break
    else:
        raise GranpercError(
            f"jammed_packing: FIRE did not converge in {max_iter} steps (residual {out[0]:.3g} > ftol {ftol}); "
            f"raise max_iter or ftol"
        )
    res_x = np.zeros((n, 3))
    res_x[:, :cols] = allp[:n]
    return res_x, dict(iterations=int(it), residual=float(out[0]), residual_max=float(out[1]),
                       neighbour_builds=n_build)


_KERNEL = None


def _kernel():
    """Compile (once, cached on disk by numba) and return :func:`_fire_steps`."""
    global _KERNEL
    if _KERNEL is None:
        import numba

        _KERNEL = numba.njit(cache=True, fastmath=False)(_fire_steps)
    return _KERNEL


def _fire_steps(allp, v, n, allrad, pairs, per, period, flat, ctrl, ref, half_skin, ftol, max_steps, out):
    """FIRE steps on a fixed neighbour list until convergence, rebuild or ``max_steps``.

    Returns (steps done, status) with status 1 = converged, 0 = the list
    must be rebuilt (a grain moved more than half the skin) or steps ran out.
    Plain loops: compiled by numba in :func:`_kernel`.
    """
    cols = allp.shape[1]
    n_min, f_inc, f_dec, a_start, f_a = 5, 1.1, 0.5, 0.1, 0.99
    dt, dt_max, alpha, n_pos = ctrl[0], ctrl[1], ctrl[2], ctrl[3]
    F = np.zeros((n, cols))
    d = np.zeros(cols)
    hs2 = half_skin * half_skin
    steps = 0
    status = 0
    while steps < max_steps:
        # ---- forces
        F[:] = 0.0
        sum_ov = 0.0
        n_ov = 0
        for p in range(pairs.shape[0]):
            i = pairs[p, 0]
            j = pairs[p, 1]
            dist2 = 0.0
            for ax in range(cols):
                dx = allp[j, ax] - allp[i, ax]
                if per[ax]:
                    dx -= period[ax] * np.rint(dx / period[ax])
                d[ax] = dx
                dist2 += dx * dx
            rs = allrad[i] + allrad[j]
            if dist2 < rs * rs:
                dist = np.sqrt(dist2)
                ov = rs - dist
                sum_ov += ov
                n_ov += 1
                s = ov / dist
                for ax in range(cols):
                    if j < n:
                        F[j, ax] += s * d[ax]
                    if i < n:
                        F[i, ax] -= s * d[ax]
        for w in range(flat.shape[0]):
            ax = int(flat[w, 0])
            lo = flat[w, 1]
            hi = flat[w, 2]
            for i in range(n):
                o = allrad[i] - (allp[i, ax] - lo)
                if o > 0:
                    F[i, ax] += o
                o = allrad[i] - (hi - allp[i, ax])
                if o > 0:
                    F[i, ax] -= o
        # ---- convergence
        mean_ov = sum_ov / n_ov if n_ov > 0 else 0.0
        f2sum = 0.0
        f2max = 0.0
        P = 0.0
        v2 = 0.0
        for i in range(n):
            f2 = 0.0
            for ax in range(cols):
                f2 += F[i, ax] * F[i, ax]
                P += F[i, ax] * v[i, ax]
                v2 += v[i, ax] * v[i, ax]
            f2sum += f2
            if f2 > f2max:
                f2max = f2
        if mean_ov > 0:
            out[0] = np.sqrt(f2sum / n) / mean_ov
            out[1] = np.sqrt(f2max) / mean_ov
        else:
            out[0] = 0.0
            out[1] = 0.0
        out[2] = mean_ov
        if mean_ov == 0.0 or out[0] < ftol:
            status = 1
            break
        # ---- FIRE mixing and semi-implicit Euler step
        if P > 0:
            scale = alpha * np.sqrt(v2 / f2sum) if f2sum > 0 else 0.0
            for i in range(n):
                for ax in range(cols):
                    v[i, ax] = (1.0 - alpha) * v[i, ax] + scale * F[i, ax]
            n_pos += 1
            if n_pos > n_min:
                dt = min(dt * f_inc, dt_max)
                alpha *= f_a
        else:
            for i in range(n):
                for ax in range(cols):
                    allp[i, ax] -= 0.5 * dt * v[i, ax]
                    v[i, ax] = 0.0
            dt *= f_dec
            alpha = a_start
            n_pos = 0
        moved = False
        for i in range(n):
            m2 = 0.0
            for ax in range(cols):
                v[i, ax] += dt * F[i, ax]
                allp[i, ax] += dt * v[i, ax]
                dd = allp[i, ax] - ref[i, ax]
                m2 += dd * dd
            if m2 > hs2:
                moved = True
        steps += 1
        if moved:
            break
    ctrl[0], ctrl[2], ctrl[3] = dt, alpha, n_pos
    return steps, status
