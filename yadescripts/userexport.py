"""Export the running scene of ANY YADE script as a granperc state: :func:`granperc_export`.

The scenes of this project use :func:`yadescripts.snapshot.export_state`,
which needs their geometry objects and particle-wall registry. A user's
own script has neither; it has spheres, clumps, plane walls
(``utils.wall``), facets (``utils.facet``, ``utils.facetBox``, meshes) and
boxes (``utils.box``, ``utils.aabbWalls``). :func:`granperc_export` takes
what the user knows and works from ``O.bodies`` and ``O.interactions``
alone::

    from yadescripts import granperc_export
    O.engines += [PyRunner(command="granperc_export('out/pour-{iter:08d}.npz', perc_axes='z')",
                           iterPeriod=5000)]
    ...
    O.run(100000, True)
    granperc_export('out/final.npz', perc_axes='z')   # at the end of the run: the same

What is what (docs/method.md section 1b):

* **Grains**: every ``Sphere`` body that is not named a wall, clump members
  included. A clump's members are grains, one particle each (the clump
  body itself, a container, is not exported): each member keeps its own
  contacts, its own mass (``state.mass``) and radius. YADE creates no
  interaction between members of one clump, so a clump adds no contact
  between its own members: for Z a clump of k members counts as k grains
  with the members' contacts, and a path of the triplet digraph does not
  run through a clump's rigid body (it ends at the member, as a path
  through a grain with no further contact does).
* **Wall spheres** (particle walls, the publication's walls): spheres
  selected by ``wall_material`` (a material label or ``O.materials``
  index, or a list), ``wall_mask`` (``groupMask & wall_mask != 0``),
  ``wall_clumps`` (clump ids: all their members) or ``wall_ids``. They are
  exported as they are, wall particles of the state.
* **Wall bodies**: every body that is not a sphere (``Wall``, ``Facet``,
  ``Box``, or any other shape) is a wall. A contact between a grain and a
  wall body becomes a contact of the grain with a *virtual wall particle*
  made for that contact: the mirror image of the grain centre x_g through
  the contact point, x_v = x_g + 2 d n, with n the unit contact normal
  from the grain towards the body (YADE's ``geom.normal``, signed) and
  d = (x_c - x_g) . n the contact distance (x_c YADE's contact point), of
  radius d. Then n(g -> v) is the contact normal, the pair's midpoint is
  the contact point and the virtual sphere's surface passes through it, so
  the triplet weights, Z, the stress (its arm is x_c - x_g) and
  percolation count the wall contact as the contact it is
  (docs/method.md section 1b). Virtual particles get ids after the
  largest YADE body id, in the order of ``O.interactions``; ``meta``
  records which body and grain each stands for. Their mass is the grain's
  (nominal: the analysis treats walls as infinitely heavy), their
  velocity and angular velocity the wall body's, their ``force`` the force
  of that contact on the wall.
* **Sides**. Every wall body, wall-sphere clump and lone wall sphere bounds
  one side of the box: the side (``x-``, ..., ``z+``) along which it lies
  farthest outside the extent of the grain centres (for a ``Wall``: its
  own axis, side by its position against the grains), unless
  ``wall_sides`` names it (``{body id or clump id: 'z-'}``). The state's
  walls are these sides, each a :class:`granperc.state.Wall` of that name.
* **Box** ``box="walls"`` (default): along an axis, a side with walls is
  bounded by them (the walls' geometry, and every particle of that wall,
  centre -+ radius, inside), a side without walls by the grains (their
  extent, centre +- radius: a free surface; a grain touches it when its
  centre is within ``boundary_width`` of it, default the mean grain
  diameter), a periodic axis by the cell. ``box=(lo, hi)`` gives the
  bounds (3-sequences; a None entry is computed as above).
* **Contacts**: every real interaction with ``penetrationDepth > 0``
  between two exported particles (grain-grain, grain-wall sphere,
  grain-wall body through its virtual particle); wall-wall pairs (a wall
  sphere against a wall body, two wall bodies) are left out. ``fn`` =
  ``|phys.normalForce|``, ``ft`` the tangential force on the first
  particle (``-shearForce`` on ``id1``: YADE's laws apply
  ``-(normalForce + shearForce)`` to ``id1``), ``cpoint`` YADE's contact
  point.
* **Same step** (``rewind=True``): called from a PyRunner after
  NewtonIntegrator (or after ``O.run(..., True)``) the bodies have moved
  to x_{n+1} while the contacts belong to x_n; positions are stored as
  ``pos - vel dt`` = x_n (exact for the leapfrog update of spheres; clump
  members to O(dt^2 omega^2)). ``vel`` and ``angvel`` are YADE's
  ``state.vel`` and ``state.angVel`` (the mid-step values).
* **Units**: the script's own (lengths, forces, masses as YADE holds
  them; ``meta['units']`` says so and ``meta['d_mean']`` gives the mean
  grain diameter). The analysis's results (r_span, Z, fractions) are
  dimensionless; ``boundary_width`` defaults to one mean grain diameter.

Cost: one pass over the bodies and one over the interactions, O(N + M).
Importing this module does not import yade.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from granperc.errors import GranpercError
from granperc.state import AXIS_NAMES, State, Wall

#: Side names in the order the state lists its walls.
SIDES = ("x-", "x+", "y-", "y+", "z-", "z+")

_CALLS: dict = {}   # path pattern -> number of states written with it (the ``{n}`` of the pattern)


def _yade():
    import yade
    from yade import O
    return yade, O


def _axes(text, what):
    """'z', 'xz', 2, (0, 2) -> tuple of axis indices; GranpercError naming ``what``."""
    if text is None:
        return None
    if isinstance(text, (int, np.integer)):
        items = [int(text)]
    elif isinstance(text, str):
        items = []
        for ch in text.replace(",", "").replace(" ", "").lower():
            if ch not in AXIS_NAMES:
                raise GranpercError(f"{what}: {text!r} is not a list of axes (use x, y, z or 0, 1, 2)")
            items.append(AXIS_NAMES.index(ch))
    else:
        items = []
        for a in text:
            if isinstance(a, str):
                items += list(_axes(a, what))
            else:
                items.append(int(a))
    for a in items:
        if a not in (0, 1, 2):
            raise GranpercError(f"{what}: axis {a} does not exist (0, 1, 2 = x, y, z)")
    return tuple(dict.fromkeys(items))


def _side(name, what):
    s = str(name).strip().lower()
    if s not in SIDES:
        raise GranpercError(f"{what}: {name!r} is not a side (one of {', '.join(SIDES)})")
    return s


def _as_set(x):
    if x is None:
        return set()
    if isinstance(x, (str, int, np.integer)):
        return {x}
    return set(x)


def _gravity(O):
    """The gravity of the scene: NewtonIntegrator.gravity plus every GravityEngine's."""
    g = np.zeros(3)
    for e in O.engines:
        if type(e).__name__ == "NewtonIntegrator":
            g += np.asarray(e.gravity, dtype=float)
        elif type(e).__name__ in ("GravityEngine", "CentralGravityEngine") and hasattr(e, "gravity"):
            g += np.asarray(e.gravity, dtype=float)
    return g


def _body_extent(b, yade):
    """(lo (3,), hi (3,)) of a wall body's geometry (Wall: its plane, +-inf along the other axes)."""
    shape = b.shape
    pos = np.asarray(b.state.pos, dtype=float)
    name = type(shape).__name__
    if name == "Wall":
        lo, hi = np.full(3, -np.inf), np.full(3, np.inf)
        lo[shape.axis] = hi[shape.axis] = pos[shape.axis]
        return lo, hi
    if name == "Facet":
        ori = b.state.ori
        v = np.array([np.asarray(ori * vv, dtype=float) for vv in shape.vertices]) + pos
        return v.min(axis=0), v.max(axis=0)
    if name == "Box":
        ori = b.state.ori
        e = np.asarray(shape.extents, dtype=float)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * e
        v = np.array([np.asarray(ori * yade.Vector3(*c), dtype=float) for c in corners]) + pos
        return v.min(axis=0), v.max(axis=0)
    if b.bound is not None:
        return np.asarray(b.bound.min, dtype=float), np.asarray(b.bound.max, dtype=float)
    return pos.copy(), pos.copy()


def _side_of(lo, hi, cmin, cmax, dim):
    """The side a wall of extent [lo, hi] bounds: the one along which it lies farthest outside the
    extent [cmin, cmax] of the grain centres."""
    best, where = -np.inf, None
    for a in range(dim):
        for s, out in ((-1, cmin[a] - hi[a]), (1, lo[a] - cmax[a])):
            if np.isfinite(out) and out > best:
                best, where = out, (a, s)
    if where is None:  # pragma: no cover - a wall infinite along every axis
        raise GranpercError("a wall body has no finite extent along any axis; name its side in wall_sides")
    return AXIS_NAMES[where[0]] + ("-" if where[1] < 0 else "+")


def granperc_export(path="granperc-{iter:08d}.npz", perc_axes=None, *, wall_material=None, wall_mask=None,
                    wall_clumps=None, wall_ids=None, wall_sides=None, box="walls", dim=None, periodic=None,
                    boundary_width=None, rewind=True, scene=None, params=None, extra_meta=None, save=True):
    """Export the current YADE scene of any script as a granperc state; usable from a PyRunner.

    Parameters
    ----------
    path : str
        Output file, a pattern formatted with ``iter`` (``O.iter``),
        ``time`` (``O.time``) and ``n`` (states written so far with this
        pattern): ``'out/s-{iter:08d}.npz'``, ``'out/s{n}.npz'``. Existing
        files are overwritten (atomically: temporary name, then rename).
    perc_axes : str, int or sequence, optional
        Axes along which percolation is tested: ``'z'``, ``'xz'``, ``2``,
        ``(0, 2)``. Default: the axes with walls on both sides; if none,
        the gravity axis.
    wall_material, wall_mask, wall_clumps, wall_ids : optional
        Which *spheres* are wall particles: a material label or
        ``O.materials`` index (or a list of them), a groupMask (bitwise
        AND), clump ids (their members), body ids. A sphere matching any of
        them is a wall sphere. Non-sphere bodies are always walls.
    wall_sides : dict, optional
        ``{body id (or clump id of a wall-sphere clump): 'z-'}``: the side
        a wall bounds, overriding the automatic choice (module docstring).
    box : "walls" or (lo, hi)
        "walls" (default): from the walls and grains (module docstring);
        or two 3-sequences, a None entry computed.
    dim : int, optional
        2 or 3; default 2 when every grain centre has the same z and every
        grain's z translation is blocked (``blockedDOFs`` holds 'z'), else 3.
    periodic : str or sequence of 3 bool, optional
        Periodic axes of the state ('x', or (True, False, False)). Default:
        none unless ``O.periodic``, then the axes without walls.
    boundary_width : float, optional
        How close (centre to bound) a grain must be to a wall-less side to
        touch it; default the mean grain diameter.
    rewind : bool
        Store positions ``pos - vel dt`` (module docstring, "Same step").
    scene : str, optional
        Scene name for the metadata (default: the script's file name).
    params : dict, optional
        The script's parameters, kept in ``meta['params']``.
    extra_meta : dict, optional
        Added to the metadata.
    save : bool
        Write the file (else only build and return the state).

    Returns
    -------
    granperc.state.State
        The validated state (``meta['path']`` is the file written).

    Raises
    ------
    GranpercError
        On a bad argument, a scene without grains, or a wall contact whose
        contact point is not ahead of the grain centre; StateError when the
        state fails validation (its message names the field).
    """
    yade, O = _yade()
    Sphere = yade.Sphere
    mats = _as_set(wall_material)
    wclumps = {int(c) for c in _as_set(wall_clumps)}
    wids = {int(i) for i in _as_set(wall_ids)}
    sides_given = {int(k): _side(v, f"wall_sides[{k}]") for k, v in (wall_sides or {}).items()}
    mask = None if wall_mask is None else int(wall_mask)
    dt = float(O.dt)

    def is_wall_sphere(b):
        if b.id in wids or (b.isClumpMember and b.clumpId in wclumps):
            return True
        if mask is not None and (b.groupMask & mask):
            return True
        if mats and b.material is not None:
            return b.material.label in mats or b.material.id in mats
        return False

    grains, wall_spheres, wall_bodies, max_id = [], [], [], -1
    for b in O.bodies:
        if b is None:
            continue
        max_id = max(max_id, b.id)
        if b.isClump:
            continue
        if isinstance(b.shape, Sphere):
            (wall_spheres if is_wall_sphere(b) else grains).append(b)
        else:
            wall_bodies.append(b)
    if not grains:
        raise GranpercError("granperc_export: the scene has no grains (every sphere is a wall, or no spheres)")

    def position(b):
        p = np.asarray(b.state.pos, dtype=float)
        return p - np.asarray(b.state.vel, dtype=float) * dt if rewind else p

    gpos = np.array([position(b) for b in grains])
    grad = np.array([b.shape.radius for b in grains], dtype=float)
    cmin, cmax = gpos.min(axis=0), gpos.max(axis=0)
    if dim is None:   # YADE's 2D: every grain in one z plane with its z translation blocked
        flat = np.ptp(gpos[:, 2]) <= 1e-9 * float(np.mean(grad))
        dim = 2 if flat and all("z" in b.state.blockedDOFs for b in grains) else 3
    dim = int(dim)
    if dim not in (2, 3):
        raise GranpercError(f"granperc_export: dim must be 2 or 3, got {dim}")

    # ---- the side of every wall (body, wall-sphere clump or lone wall sphere)
    side_of_body = {}      # body id -> side name
    side_extent = {}       # side name -> [lo, hi] of the walls' geometry along its axis

    def add_side(name, lo, hi):
        a = AXIS_NAMES.index(name[0])
        if a >= dim:
            raise GranpercError(f"granperc_export: a wall bounds side {name} of a {dim}D state; "
                                "give wall_sides or dim=3")
        ext = side_extent.setdefault(name, [np.inf, -np.inf])
        if np.isfinite(lo[a]):
            ext[0] = min(ext[0], lo[a])
        if np.isfinite(hi[a]):
            ext[1] = max(ext[1], hi[a])

    for b in wall_bodies:
        lo, hi = _body_extent(b, yade)
        if b.id in sides_given:
            name = sides_given[b.id]
        elif type(b.shape).__name__ == "Wall":
            a = int(b.shape.axis)
            if a >= dim:
                continue  # a plane across z of a 2D state (front/back): its contacts are left out, counted
                #           in meta['n_contacts_out_of_plane']
            centre = 0.5 * (cmin[a] + cmax[a])
            name = AXIS_NAMES[a] + ("-" if lo[a] < centre else "+")
        else:
            name = _side_of(lo, hi, cmin, cmax, dim)
        side_of_body[b.id] = name
        add_side(name, lo, hi)
    groups = {}
    for b in wall_spheres:
        groups.setdefault(b.clumpId if b.isClumpMember else b.id, []).append(b)
    for key, members in groups.items():
        p = np.array([position(b) for b in members])
        r = np.array([b.shape.radius for b in members])[:, None]
        lo, hi = (p - r).min(axis=0), (p + r).max(axis=0)
        given = [sides_given[k] for k in [key] + [b.id for b in members] if k in sides_given]
        name = given[0] if given else _side_of(p.min(axis=0), p.max(axis=0), cmin, cmax, dim)
        for b in members:
            side_of_body[b.id] = name
        add_side(name, lo, hi)

    # ---- contacts (pass over the interactions)
    sphere_ids = {b.id for b in grains} | {b.id for b in wall_spheres}
    grain_ids = {b.id for b in grains}
    wall_body_ids = {b.id for b in wall_bodies}
    pairs, fn, ft, cp = [], [], [], []
    virtual = []   # (grain id, wall body id, position, radius, force on the wall)
    n_skipped = 0
    for it in O.interactions:
        if not it.isReal:
            continue
        g = it.geom
        if not hasattr(g, "penetrationDepth"):
            raise GranpercError(f"granperc_export: interaction {it.id1}-{it.id2} has geometry "
                                f"{type(g).__name__}, not ScGeom (no penetrationDepth)")
        if g.penetrationDepth <= 0:
            continue
        a, b = it.id1, it.id2
        fvec = np.asarray(it.phys.normalForce, dtype=float)
        svec = np.asarray(it.phys.shearForce, dtype=float)
        c = np.asarray(g.contactPoint, dtype=float)
        if a in sphere_ids and b in sphere_ids:
            if a not in grain_ids and b not in grain_ids:
                continue  # two wall spheres
            pairs.append((a, b))
            fn.append(float(np.linalg.norm(fvec)))
            ft.append(-svec)
            cp.append(c)
            continue
        if (a in grain_ids and b in wall_body_ids) or (b in grain_ids and a in wall_body_ids):
            gid, wid = (a, b) if a in grain_ids else (b, a)
            if wid not in side_of_body:
                n_skipped += 1   # a plane across the third axis of a 2D state (front/back)
                continue
            normal = np.asarray(g.normal, dtype=float)
            nhat = normal if gid == a else -normal          # from the grain towards the wall body
            nhat = nhat / np.linalg.norm(nhat)
            xg = position(O.bodies[gid])
            d = float(np.dot(c - xg, nhat))
            if not d > 1e-9 * O.bodies[gid].shape.radius:
                raise GranpercError(f"granperc_export: contact of grain {gid} with body {wid}: the contact point "
                                    f"is not ahead of the grain centre along the normal (distance {d:.3g})")
            f_mag = float(np.linalg.norm(fvec))
            f_t = -svec if gid == a else svec              # tangential force on the grain
            f_grain = -f_mag * nhat + f_t
            virtual.append((gid, wid, xg + 2.0 * d * nhat, d, -f_grain))
            pairs.append((gid, None))
            fn.append(f_mag)
            ft.append(f_t)
            cp.append(c)
        # anything else: a wall sphere against a wall body, or two wall bodies (wall-wall, left out)

    # ---- particles: grains, wall spheres, virtual wall particles
    names = [s for s in SIDES if s in side_extent]
    index = {s: k for k, s in enumerate(names)}
    ids = [b.id for b in grains] + [b.id for b in wall_spheres]
    pos = [gpos] + ([np.array([position(b) for b in wall_spheres])] if wall_spheres else [])
    rad = list(grad) + [b.shape.radius for b in wall_spheres]
    mass = [b.state.mass for b in grains] + [b.state.mass for b in wall_spheres]
    wall = [-1] * len(grains) + [index[side_of_body[b.id]] for b in wall_spheres]
    force = [tuple(O.forces.f(b.id)) for b in grains + wall_spheres]
    vel = [tuple(b.state.vel) for b in grains + wall_spheres]
    angvel = [tuple(b.state.angVel) for b in grains + wall_spheres]
    base = max_id + 1
    vpos = []
    for k, (gid, wid, xv, d, fw) in enumerate(virtual):
        wb = O.bodies[wid]
        ids.append(base + k)
        vpos.append(xv)
        rad.append(d)
        mass.append(O.bodies[gid].state.mass)
        wall.append(index[side_of_body[wid]])
        force.append(tuple(fw))
        vel.append(tuple(wb.state.vel))
        angvel.append(tuple(wb.state.angVel))
    if vpos:
        pos.append(np.array(vpos))
    pos = np.vstack(pos)
    mass = np.array(mass, dtype=float)
    mass[mass <= 0] = (2.0 * np.asarray(rad, dtype=float)[mass <= 0]) ** 3  # massless (density 0): nominal d^3
    k = 0
    for q, (p1, p2) in enumerate(pairs):
        if p2 is None:
            pairs[q] = (p1, base + k)
            k += 1
    pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    m = len(pairs)

    # ---- cell
    per = np.zeros(3, dtype=bool)
    if periodic is not None:
        if isinstance(periodic, str) or (np.ndim(periodic) == 0):
            for a in _axes(periodic, "periodic"):
                per[a] = True
        else:
            per[:] = np.asarray(periodic, dtype=bool)
    elif O.periodic:
        for a in range(dim):
            per[a] = not any(s[0] == AXIS_NAMES[a] for s in names)
    if per.any() and not O.periodic:
        raise GranpercError("granperc_export: periodic axes given but the YADE scene is not periodic")
    size = np.asarray(O.cell.size, dtype=float) if O.periodic else None
    if size is not None:
        for a in range(3):
            if per[a]:
                pos[:, a] -= size[a] * np.floor(pos[:, a] / size[a])
    rad = np.asarray(rad, dtype=float)
    wall = np.asarray(wall, dtype=np.int64)
    glo, ghi = (gpos - grad[:, None]).min(axis=0), (gpos + grad[:, None]).max(axis=0)
    lo, hi = glo.copy(), ghi.copy()
    for a in range(3):
        if per[a]:
            lo[a], hi[a] = 0.0, size[a]
            continue
        for s, sign in ((AXIS_NAMES[a] + "-", -1), (AXIS_NAMES[a] + "+", 1)):
            if s not in index:
                continue
            on = wall == index[s]
            ext = side_extent.get(s, [np.inf, -np.inf])
            if sign < 0:
                cand = [ext[0]] + ([float(np.min(pos[on, a] - rad[on]))] if on.any() else [])
                lo[a] = min(min(cand), lo[a]) if np.isfinite(min(cand)) else lo[a]
            else:
                cand = [ext[1]] + ([float(np.max(pos[on, a] + rad[on]))] if on.any() else [])
                hi[a] = max(max(cand), hi[a]) if np.isfinite(max(cand)) else hi[a]
        if not any(s[0] == AXIS_NAMES[a] for s in names):   # no walls: enclose every particle
            lo[a] = min(lo[a], float(np.min(pos[:, a] - rad)))
            hi[a] = max(hi[a], float(np.max(pos[:, a] + rad)))
    if isinstance(box, str):
        if box != "walls":
            raise GranpercError(f"granperc_export: box must be 'walls' or (lo, hi), got {box!r}")
    else:
        try:
            user_lo, user_hi = box
        except (TypeError, ValueError):
            raise GranpercError("granperc_export: box must be 'walls' or a pair (lo, hi) of 3-sequences") from None
        for user, arr in ((user_lo, lo), (user_hi, hi)):
            if user is None:
                continue
            if len(user) != 3:
                raise GranpercError(f"granperc_export: box bounds need 3 entries, got {list(user)}")
            for a, v in enumerate(user):
                if v is not None:
                    arr[a] = float(v)

    # ---- percolation axes
    gravity = _gravity(O)
    axes = _axes(perc_axes, "perc_axes")
    if axes is None:
        both = tuple(a for a in range(dim) if AXIS_NAMES[a] + "-" in index and AXIS_NAMES[a] + "+" in index
                     and not per[a])
        if both:
            axes = both
        elif np.any(gravity[:dim]):
            axes = (int(np.argmax(np.abs(gravity[:dim]))),)
        else:
            raise GranpercError("granperc_export: no axis has walls on both sides and there is no gravity; "
                                "give perc_axes (e.g. perc_axes='z')")

    d_mean = 2.0 * float(np.mean(grad))
    count = _CALLS.get(path, 0)
    out = path.format(iter=O.iter, time=O.time, n=count) if save else None
    meta = dict(
        scene=scene if scene is not None else os.path.splitext(os.path.basename(sys.argv[0] or "yade"))[0],
        params=dict(params or {}), time=float(O.time), step=int(O.iter), dt=dt,
        yade_version=_yade_version(yade), exporter="yadescripts.granperc_export",
        units="the YADE script's own (lengths, forces, masses, time)", d_mean=d_mean, rewound=bool(rewind),
        n_grains=len(grains), n_clumps=len({b.clumpId for b in grains if b.isClumpMember}),
        wall_sides={s: sorted(int(i) for i, v in side_of_body.items() if v == s) for s in names},
        virtual_walls=dict(first_id=int(base), n=len(virtual), body=[int(w) for _, w, *_ in virtual],
                           grain=[int(g) for g, *_ in virtual]),
        n_wall_contacts=len(virtual), n_contacts_out_of_plane=n_skipped,
    )
    if extra_meta:
        meta.update(extra_meta)
    st = State.from_arrays(
        pos, rad, pairs, np.asarray(fn, dtype=float), dim=dim, box_lo=lo, box_hi=hi, periodic=per,
        perc_axes=axes, ids=np.asarray(ids, dtype=np.int64), mass=mass, wall=wall,
        walls=[Wall(s, AXIS_NAMES.index(s[0]), -1 if s[1] == "-" else 1) for s in names],
        ft=np.asarray(ft, dtype=float).reshape(m, 3), cpoint=np.asarray(cp, dtype=float).reshape(m, 3),
        gravity=gravity, boundary_width=d_mean if boundary_width is None else float(boundary_width),
        force=np.asarray(force, dtype=float).reshape(-1, 3), meta=meta,
        vel=np.asarray(vel, dtype=float).reshape(-1, 3), angvel=np.asarray(angvel, dtype=float).reshape(-1, 3),
    )
    if save:
        st.meta["path"] = st.save(out)
        _CALLS[path] = count + 1
    return st


def _yade_version(yade):
    try:
        import yade.config
        return str(yade.config.version)
    except Exception:  # pragma: no cover - depends on the YADE build
        return "unknown"


__all__ = ["granperc_export", "SIDES"]
