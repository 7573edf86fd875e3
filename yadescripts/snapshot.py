"""Export the current YADE scene as a granperc state (docs/state-format.md): a snapshot of the run.

(Named ``snapshot`` so that no two modules of the repository share a name: :mod:`granperc.export` writes a
state with its clusters for viewers; this module writes the state itself. The old path
``yadescripts.export`` still imports it, with a DeprecationWarning.)

:func:`export_state` collects, in one pass over ``O.bodies`` and
``O.interactions`` (O(N + M)):

* particles: every grain and every wall sphere (clump bodies themselves are
  containers and are skipped), id, position, radius, nominal mass ``d^3``,
  wall index (order of :func:`yadescripts.walls.all_walls`), the total
  force ``O.forces.f(id)`` (contacts plus any permanent force), and the
  velocity ``state.vel`` and angular velocity ``state.angVel`` (the state's
  optional ``vel``, ``angvel``: after NewtonIntegrator, the leapfrog
  mid-step velocities v_{n+1/2}, the ones that moved x_n to x_{n+1});
* contacts: every real interaction with overlap > 0: the two ids, normal
  force magnitude, tangential force ON THE FIRST PARTICLE (``-shearForce``:
  Law2_ScGeom_ViscElPhys_Basic stores the elastic, capped tangential spring;
  the tangential dashpot, zero at rest, is not stored by YADE), contact point;
* the cell: dim, box bounds, periodic axes, gravity; perc_axes,
  boundary_width; ``dfn`` when given; metadata (scene, all params, time,
  step, seed, YADE and granperc versions, walls, ``cpu_s`` (CPU seconds of
  the run when the state was written, earlier segments of a run continued
  from a restart checkpoint included: the cost of the state), the
  contact model and its restitutions, anything in ``extra_meta``). The
  geometry (dim, periodic and percolation axes, gravity) comes from the
  scene's geometry object (:mod:`yadescripts.geometry`).

Same step. Call it from a PyRunner placed after NewtonIntegrator (the
canonical order). At that point the contact forces and geometry were computed
from the positions x_n of the step, and Newton has already moved bodies to
x_{n+1} = x_n + v_{n+1/2} dt. The exporter stores ``x_n = pos - vel dt``
(exact for the leapfrog update, blocked DOFs included), so positions and
contact geometry belong to the same step. Inside a PyRunner YADE has not yet
advanced its counters (checked on 2023.02a: a runner sees ``O.iter = n``,
``O.time = n dt`` and positions x_{n+1}), so ``step = O.iter`` and
``time = O.time`` are those of x_n. Do not call it from the main thread after
``O.wait()`` (the counters have then advanced).
Positions are wrapped into the cell along periodic axes.

Every state written goes with its run summary ``PATH.summary.json`` (written
atomically: a temporary name, then a rename; :func:`run_summary`): steps,
time, CPU and wall seconds, bodies, grains, status and what the scene's
progress and cost lines print, so that no benchmark parses YADE logs.
"""

from __future__ import annotations

import json
import os

import numpy as np

import granperc
from granperc.state import State, Wall

from . import restart
from .model import GRAIN_MASK, ContactParams
from .naming import may_write
from .walls import all_walls


def _yade_version():
    try:
        import yade.config
        return str(yade.config.version)
    except Exception:  # pragma: no cover - depends on the YADE build
        return "unknown"


def contact_arrays():
    """Contacts of the scene: (pairs (M,2), fn (M,), ft (M,3), cpoint (M,3), overlap (M,)).

    ``ft`` is the tangential force on the first particle of each pair.
    """
    from yade import O
    pairs, fn, ft, cp, ov = [], [], [], [], []
    for it in O.interactions:
        if not it.isReal:
            continue
        g = it.geom
        if g.penetrationDepth <= 0:
            continue
        ph = it.phys
        pairs.append((it.id1, it.id2))
        fn.append(ph.normalForce.norm())
        sf = ph.shearForce
        ft.append((-sf[0], -sf[1], -sf[2]))
        c = g.contactPoint
        cp.append((c[0], c[1], c[2]))
        ov.append(g.penetrationDepth)
    m = len(pairs)
    return (np.asarray(pairs, dtype=np.int64).reshape(m, 2), np.asarray(fn, dtype=float),
            np.asarray(ft, dtype=float).reshape(m, 3), np.asarray(cp, dtype=float).reshape(m, 3),
            np.asarray(ov, dtype=float))


def normal_forces():
    """Dict (min id, max id) -> normal force magnitude of every contact (for Delta F_n)."""
    pairs, fn, _, _, _ = contact_arrays()
    return {(int(min(a, b)), int(max(a, b))): float(f) for (a, b), f in zip(pairs, fn)}


def dfn_against(before: dict, pairs: np.ndarray, fn: np.ndarray) -> np.ndarray:
    """(M,) fn - fn_before for each contact of ``pairs`` (0 before for new contacts)."""
    out = np.empty(len(pairs))
    for k, (a, b) in enumerate(pairs):
        out[k] = fn[k] - before.get((int(min(a, b)), int(max(a, b))), 0.0)
    return out


#: metadata keys copied into the run summary where a state has them (what the scenes' lines print)
SUMMARY_META = ("ke_per_grain", "ke_bearing", "ke_rattler_fraction", "n_bearing", "inertial_max", "p_contact",
                "strain", "gammadot", "savage", "inertial", "mu_eff", "fill_height", "max_overlap", "snapshot",
                "partial", "stage")

#: the ``status`` of a summary: the run's result states, a ``maxSteps`` stop, an intermediate state
STATUSES = ("final", "partial", "snapshot")


def summary_path(state_path) -> str:
    """``PATH.summary.json`` of the state ``PATH.npz``."""
    base = state_path[:-4] if str(state_path).endswith(".npz") else str(state_path)
    return base + ".summary.json"


def run_summary(st, status, path) -> dict:
    """The summary of the run at the state ``st`` (written next to it by :func:`write_summary`).

    Keys: scene, params, state (file name), status ('final': a result state
    of the run; 'partial': the ``maxSteps`` stop; 'snapshot': an extra state
    on the way, KE snapshots and pointforce2d's ``-before``), steps, time,
    dt, cpu_s (CPU seconds of the run), wall_s (wall seconds since the
    scene started; both include the earlier segments of a run continued
    from a restart checkpoint, :mod:`yadescripts.restart`), n_bodies (YADE bodies, clumps included, as in the cost
    line), body_steps_per_s (n_bodies steps / wall_s), n_grains,
    n_particles, n_contacts, progress (the progress lines so far,
    :data:`yadescripts.progress_lines.RECORDS`), and the metadata of
    :data:`SUMMARY_META` the state has (KE at the stop, rattlers' share of
    the KE, largest inertial number per stage, p_contact, strain, Sa, ...).
    """
    from yade import O
    from .progress_lines import RECORDS
    if status not in STATUSES:
        raise ValueError(f"summary status must be one of {STATUSES}, got {status!r}")
    meta = st.meta
    wall = restart.wall_seconds()
    n_bodies = len(O.bodies)
    out = dict(scene=meta["scene"], params=meta["params"], state=os.path.basename(str(path)), status=status,
               steps=meta["step"], time=meta["time"], dt=meta["dt"], cpu_s=meta["cpu_s"], wall_s=wall,
               n_bodies=n_bodies, body_steps_per_s=n_bodies * meta["step"] / max(wall, 1e-9),
               n_grains=int(st.n_grains), n_particles=int(len(st.ids)), n_contacts=int(st.n_contacts),
               progress=list(RECORDS))
    out.update({k: meta[k] for k in SUMMARY_META if k in meta})
    return out


def write_summary(st, status, path) -> str:
    """Write :func:`run_summary` to :func:`summary_path` of ``path`` (temporary name, then rename); return it."""
    from granperc.outputs import atomic_write_text
    target = summary_path(path)
    atomic_write_text(target, json.dumps(run_summary(st, status, path), indent=1, default=_json_default) + "\n")
    return target


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def save_state(st, path, scene, params, status="final") -> bool:
    """Save ``st`` to ``path`` and its run summary next to it, unless a state of other parameters is
    there (refused: the run ends with exit 2, :func:`yadescripts.naming.may_write`); True when written."""
    if not may_write(scene, path, params):
        return False
    st.save(path)
    write_summary(st, status, path)
    return True


def export_state(path, scene, params, geom, extra_meta=None, dfn=None, box_lo=None, box_hi=None,
                 boundary_width=1.0, walls=None, seed=None, save=True, status="final"):
    """Build a granperc :class:`~granperc.state.State` of the current scene and save it.

    Parameters
    ----------
    path : str
        Output file (``.npz``).
    scene : str
        Scene name (metadata).
    params : dict
        All scene parameters (metadata).
    geom : yadescripts.geometry.Geometry
        The scene's geometry: ``dim``, ``periodic`` (axes periodic for the
        analysis; YADE's cell is periodic along all three, only these are
        stored as periodic), ``perc_axes`` (axes along which percolation is
        tested) and ``gravity``.
    extra_meta : dict or None
        Added to the metadata (after the contact model: ``contact``, the
        :class:`~yadescripts.model.ContactParams` of ``params``, and its
        restitutions ``e_n_pair`` (m_eff = 1/2) and ``e_n_wall`` (m_eff = 1)).
    dfn : dict or callable or None
        Point-force scene: a dict (min id, max id) -> F_n before the force
        (from :func:`normal_forces`); the state then holds
        ``dfn = F_n - F_n(before)`` of every contact.
    box_lo, box_hi : sequence of 3 floats or None
        Override of the box bounds; a None entry (or None altogether) is
        computed: periodic axes from the cell, walled axes enclose the wall
        spheres, other axes enclose the particles (silo: give the free surface).
    boundary_width : float
        See :class:`granperc.state.State`.
    walls : list of ParticleWall or None
        Walls, in index order (default: :func:`yadescripts.walls.all_walls`).
    seed : int or None
        Seed of the pack (metadata; default ``params['seed']``).
    save : bool
        Write the file and its run summary ``PATH.summary.json``
        (:func:`save_state`; else only return the state). A file at ``path``
        made with other parameters, or not a state, is not overwritten: the
        write is refused and the run ends with exit 2
        (:func:`yadescripts.naming.may_write`).
    status : str
        The summary's status (:data:`STATUSES`): 'final', 'partial' or 'snapshot'.

    Returns
    -------
    State
        The validated state (written to ``path`` when ``save``).
    """
    from yade import O
    walls = all_walls() if walls is None else list(walls)
    member = {m: k for k, w in enumerate(walls) for m in w.members}
    clumps = {w.clump for w in walls}
    dt = O.dt
    dim, perc_axes, gravity = geom.dim, geom.perc_axes, geom.gravity
    per = np.asarray(geom.periodic, dtype=bool)
    size = np.asarray(O.cell.size) if O.periodic else None
    ids, pos, rad, wall, force, vel, angvel = [], [], [], [], [], [], []
    for b in O.bodies:
        if b is None or b.isClump or b.id in clumps:
            continue
        if b.groupMask != GRAIN_MASK and b.id not in member:
            continue  # not a grain nor a registered wall sphere
        p = np.asarray(b.state.pos) - np.asarray(b.state.vel) * dt
        if O.periodic:
            for a in range(3):
                if per[a]:
                    p[a] -= size[a] * np.floor(p[a] / size[a])
        ids.append(b.id)
        pos.append(p)
        rad.append(b.shape.radius)
        wall.append(member.get(b.id, -1))
        force.append(tuple(O.forces.f(b.id)))
        vel.append(tuple(b.state.vel))
        angvel.append(tuple(b.state.angVel))
    ids = np.asarray(ids, dtype=np.int64)
    pos = np.asarray(pos, dtype=float).reshape(-1, 3)
    rad = np.asarray(rad, dtype=float)
    wall = np.asarray(wall, dtype=np.int64)
    pairs, fn, ft, cpoint, _ = contact_arrays()
    keep = np.isin(pairs[:, 0], ids) & np.isin(pairs[:, 1], ids) if len(pairs) else np.zeros(0, bool)
    pairs, fn, ft, cpoint = pairs[keep], fn[keep], ft[keep], cpoint[keep]
    lo = np.full(3, np.nan)
    hi = np.full(3, np.nan)
    for a in range(3):
        if per[a]:
            lo[a], hi[a] = 0.0, size[a]
        else:
            on = np.zeros(len(ids), bool)
            for k, w in enumerate(walls):
                if w.axis == a:
                    on |= wall == k
            sel = on if on.any() else np.ones(len(ids), bool)
            lo[a] = np.min(pos[sel, a] - rad[sel])
            hi[a] = np.max(pos[sel, a] + rad[sel])
    for user, arr in ((box_lo, lo), (box_hi, hi)):
        if user is not None:
            for a, v in enumerate(user):
                if v is not None:
                    arr[a] = float(v)
    meta = dict(
        scene=scene, params=dict(params), time=float(O.time), step=int(O.iter),
        dt=float(dt), seed=params.get("seed") if seed is None else seed,
        yade_version=_yade_version(), granperc_version=granperc.__version__,
        walls=[w.as_dict() for w in walls],
        cpu_s=restart.cpu_seconds(),  # CPU seconds of the run so far, earlier segments of a continued run included
    )
    cp = ContactParams.from_table(params)
    meta.update(contact=cp.as_dict(), e_n_pair=cp.restitution(0.5), e_n_wall=cp.restitution(1.0))
    if extra_meta:
        meta.update(extra_meta)
    dfn_arr = None
    if dfn is not None:
        dfn_arr = dfn_against(dfn, pairs, fn)
    st = State.from_arrays(
        pos, rad, pairs, fn, dim=dim, box_lo=lo, box_hi=hi, periodic=per,
        perc_axes=tuple(perc_axes), ids=ids, mass=(2.0 * rad) ** 3, wall=wall,
        walls=[Wall(w.name, w.axis, w.side) for w in walls], ft=ft, cpoint=cpoint,
        gravity=gravity, boundary_width=boundary_width, dfn=dfn_arr,
        force=np.asarray(force, dtype=float).reshape(-1, 3), meta=meta,
        vel=np.asarray(vel, dtype=float).reshape(-1, 3), angvel=np.asarray(angvel, dtype=float).reshape(-1, 3),
    )
    if save:   # a state of other parameters at path is refused
        save_state(st, path, scene, params, status)
    return st


def checkpoint(path) -> str:
    """``O.save(path)`` (YADE checkpoint; permanent forces are NOT saved, re-apply after O.load)."""
    from yade import O
    O.save(path)
    return path
