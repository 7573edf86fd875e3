"""Stop criteria: kinetic energy per grain (grains only), strain, steady state.

SPEC section 2: the stop criteria are on the kinetic energy per grain,
translational + rotational, in units of m_p g d_p, computed over GRAINS ONLY
(moving or force-driven walls would otherwise count). Cost O(N grains) per
evaluation, so scenes evaluate it from their stage PyRunner (every
``iterPeriod`` steps), not every step.

The stage runner's Python work is mostly reading YADE (one Boost.Python call per attribute per
grain or contact): :func:`grain_pass` reads every grain once per step and :func:`contact_pass`
every contact once per step, and the KE criterion, the load-bearing KE and
:class:`yadescripts.guard.Guard` of the same stage call share them (issue 15; the floats are those
of the separate loops they replace: scripts/scene_checksums.py gives the same states). Cut 2 (issue 30):
the grain pass keeps each grain's State, half mass and inertia between steps (:func:`_grain_rows`, renewed
after an ``O.load``) and reads each vector as one tuple, 6 Boost.Python calls per grain instead of 17, with
the same floats (:func:`grain_pass_plain` is the loop it replaces; tests/test_stage_runner_cut2.py).
"""

from __future__ import annotations

from functools import reduce as _reduce
from operator import add as _add, attrgetter, methodcaller

import numpy as np

from .model import GRAIN_MASK


def grain_ids():
    """YADE ids of the grains (groupMask GRAIN_MASK, not clumps, not clump members)."""
    from yade import O
    return [b.id for b in O.bodies if b is not None and b.groupMask == GRAIN_MASK
            and not b.isClump and b.isStandalone]


#: The grain and contact passes of the current step (:func:`grain_pass`, :func:`contact_pass`): one YADE
#: read of every grain and of every contact per step, shared by the KE, the load-bearing KE and the guard.
#: Keyed by (O.iter, O.time) and, for the grains, by the id list itself; module state, not stage state
#: (a restart checkpoint holds none of it; the first call after a reload reads YADE again).
_PASS = {}


#: Per grain, what does not change between steps (issue 30, cut 2): id -> (the grain's State object,
#: (1/2 mass, inertia x, y, z)). A grain's State is the same YADE object for the grain's whole life, and its
#: mass and inertia are set when the grain is made (granperc never changes them), so they are read once per
#: grain instead of once per step. ``O.load`` (a restart checkpoint, a reload) replaces every State:
#: :func:`_grain_rows` sees it by the C++ address of one grain's State (``repr``; the address of a State held
#: here cannot be reused) and reads everything again. Module state, like ``_PASS``.
_ROWS = {}
#: (id list, its States, their constants) of the last :func:`_grain_rows` call: the scenes pass the same
#: list at every step.
_ROWS_LIST = []
_ANGVEL, _VEL, _POS = attrgetter("angVel"), attrgetter("vel"), attrgetter("pos")
#: a minieigen vector as one tuple of floats (one Boost.Python call instead of one per component)
_TUPLE, _SQNORM = methodcaller("__getinitargs__"), methodcaller("squaredNorm")


def forget_grains() -> None:
    """Drop the per-grain rows (:data:`_ROWS`) and the step's passes: the next pass reads YADE afresh."""
    _ROWS.clear()
    _ROWS_LIST.clear()
    _PASS.clear()


def _grain_rows(ids):
    """(States, constants (1/2 mass, inertia x, y, z)) of the grains ``ids``, two lists in order (:data:`_ROWS`)."""
    from yade import O
    bodies = O.bodies
    if _ROWS and ids:
        k = ids[0] if ids[0] in _ROWS else next(iter(_ROWS))
        try:
            same = repr(bodies[k].state) == repr(_ROWS[k][0])
        except (IndexError, AttributeError):   # the body is gone
            same = False
        if not same:                           # another scene (O.load) or the body is gone
            forget_grains()
    if _ROWS_LIST and _ROWS_LIST[0] == ids:
        return _ROWS_LIST[1], _ROWS_LIST[2]
    states, consts = [], []
    for i in ids:
        r = _ROWS.get(i)
        if r is None:
            s = bodies[i].state
            r = _ROWS[i] = (s, (0.5 * s.mass,) + s.inertia.__getinitargs__())
        states.append(r[0])
        consts.append(r[1])
    _ROWS_LIST[:] = [list(ids), states, consts]
    return states, consts


def grain_pass(ids):
    """One read of the grains ``ids`` at the current step: dict of lists in the order of ``ids``.

    ``ke``: 1/2 m v^2 + 1/2 w.I w of each grain [m_p g d_p] (the expression, and so the floats, of the
    KE loop this replaces: ``0.5 * m * v2`` is ``(0.5 * m) * v2``, the rotational part the same sum in the
    same order); ``pos``: (x, y, z); ``v2``: |v|^2 (finite exactly when |v| is). Cached for
    the step: the KE criterion, the load-bearing KE and :meth:`yadescripts.guard.Guard.check` of the
    same stage call share it. Per grain and step three Boost.Python reads (angVel, vel, pos, each vector
    as one tuple by ``__getinitargs__``) and ``squaredNorm``, by ``map`` (no bytecode per read); the State,
    mass and inertia come from :func:`_grain_rows` (cut 2: the same floats as :func:`grain_pass_plain`, the
    loop of cut 1).
    """
    from yade import O
    ids = ids if isinstance(ids, list) else list(ids)
    key = (O.iter, O.time)
    hit = _PASS.get("grains")
    if hit is not None and hit[0] == key and hit[1] == ids:
        return hit[2]
    states, consts = _grain_rows(ids)
    w = map(_TUPLE, map(_ANGVEL, states))
    v2 = list(map(_SQNORM, map(_VEL, states)))
    pos = list(map(_TUPLE, map(_POS, states)))
    ke = [hm * sq + 0.5 * (i0 * w0 ** 2 + i1 * w1 ** 2 + i2 * w2 ** 2)
          for (hm, i0, i1, i2), sq, (w0, w1, w2) in zip(consts, v2, w)]
    data = dict(ke=ke, pos=pos, v2=v2)
    _PASS["grains"] = (key, list(ids), data)
    return data


def grain_pass_plain(ids):
    """:func:`grain_pass` as cut 1 read it (every attribute of every grain at every call, no cache): the
    reference the tests hold the fast pass to, value for value."""
    from yade import O
    bodies = O.bodies
    ke, pos, v2 = [], [], []
    for i in ids:
        s = bodies[i].state
        w, inertia = s.angVel, s.inertia
        sq = s.vel.squaredNorm()
        ke.append(0.5 * s.mass * sq + 0.5 * (inertia[0] * w[0] ** 2 + inertia[1] * w[1] ** 2 + inertia[2] * w[2] ** 2))
        p = s.pos
        pos.append((p[0], p[1], p[2]))
        v2.append(sq)
    return dict(ke=ke, pos=pos, v2=v2)


def contact_pass(ids=True):
    """The real interactions at the current step, in ``O.interactions`` order (which yields only real
    ones), cached for the step: (id1 list, id2 list, penetration depth list); with ``ids=False`` only the
    depths are needed (the guard's largest overlap: None, None, depths), read alone unless the full
    pass of the step is there (:func:`bearing_ids` reads it)."""
    from yade import O
    key = (O.iter, O.time)
    hit = _PASS.get("contacts")
    if hit is not None and hit[0] == key:
        return hit[1]
    if not ids:
        hit = _PASS.get("depths")
        if hit is not None and hit[0] == key:
            return hit[1]
        out = (None, None, [it.geom.penetrationDepth for it in O.interactions])
        _PASS["depths"] = (key, out)
        return out
    a, b, pd = [], [], []
    for it in O.interactions:
        pd.append(it.geom.penetrationDepth)
        a.append(it.id1)
        b.append(it.id2)
    out = (a, b, pd)
    _PASS["contacts"] = (key, out)
    return out


def _sum(values):
    """Left-to-right float sum (the accumulation order of the loops it replaces: ``s = 0.0; s += v``, here
    in C by ``functools.reduce``; not ``sum()``, which from Python 3.12 on compensates the round-off)."""
    return _reduce(_add, values, 0.0)


def ke_per_grain(ids) -> float:
    """Mean kinetic energy (1/2 m v^2 + 1/2 w.I w) of the grains ``ids`` [m_p g d_p] (:func:`grain_pass`)."""
    if not ids:
        return 0.0
    return _sum(grain_pass(ids)["ke"]) / len(ids)


class SteadyState:
    """Steady-state detector on a scalar series sampled at equal strain intervals.

    The series is steady when the mean of the last ``window`` samples differs
    from the mean of the ``window`` before by less than ``rtol`` (relative)
    and ``min_strain`` has been passed. O(window) per sample.
    """

    def __init__(self, window: int = 10, rtol: float = 0.05, min_strain: float = 0.0):
        self.window, self.rtol, self.min_strain = int(window), float(rtol), float(min_strain)
        self.values = []

    def add(self, value: float) -> None:
        """Append one sample."""
        self.values.append(float(value))

    def steady(self, strain: float) -> bool:
        """True once the last two windows agree within rtol and strain >= min_strain."""
        w = self.window
        if strain < self.min_strain or len(self.values) < 2 * w:
            return False
        a = np.mean(self.values[-w:])
        b = np.mean(self.values[-2 * w:-w])
        return abs(a - b) <= self.rtol * max(abs(a), abs(b), 1e-300)


def ke_parts(ids):
    """(translational, rotational, rattler) KE per grain; rattler = part carried by grains with < 2 contacts."""
    from yade import O
    if not ids:
        return 0.0, 0.0, 0.0
    tr = ro = rat = 0.0
    for i in ids:
        b = O.bodies[i]
        s = b.state
        w, inertia = s.angVel, s.inertia
        a = 0.5 * s.mass * s.vel.squaredNorm()
        r = 0.5 * (inertia[0] * w[0] ** 2 + inertia[1] * w[1] ** 2 + inertia[2] * w[2] ** 2)
        tr += a
        ro += r
        if len([1 for it in b.intrs() if it.isReal]) < 2:
            rat += a + r
    n = len(ids)
    return tr / n, ro / n, rat / n


class StrainSchedule:
    """States in steady state: one every ``every`` of strain from ``first`` up to ``end``.

    :meth:`due` says whether the strain has reached the next state (to 1e-9);
    :meth:`saved` records a written state and pauses the simulation after
    the last one. :attr:`k` is the index of the next state (file names).
    """

    def __init__(self, first: float, every: float, end: float):
        self.next, self.every, self.end = first, every, end
        self.states = []

    @property
    def k(self) -> int:
        """Number of states recorded so far (index of the next one)."""
        return len(self.states)

    def due(self, strain: float) -> bool:
        """True when ``strain`` has reached the next state's strain."""
        return strain >= self.next - 1e-9

    def saved(self, entry) -> None:
        """Record ``entry`` for the state just written; pause after the last state (strain > end)."""
        from yade import O
        self.states.append(entry)
        self.next += self.every
        if self.next > self.end + 1e-9:
            O.pause()


def bearing_ids(ids, min_contacts: int = 2):
    """The load-bearing grains of ``ids``: iteratively drop grains with < ``min_contacts`` contacts.

    A contact is a real interaction with overlap > 0 (wall particles count as
    partners and are never dropped); the removal is
    :func:`granperc.analysis.packing.load_bearing`, the same definition as
    :class:`granperc.analysis.packing.PackingStats` on saved states. O(N + M) (the contacts from
    :func:`contact_pass`).
    """
    return [ids[k] for k in _bearing_index(ids, min_contacts)]


def _bearing_index(ids, min_contacts=2):
    """Positions in ``ids`` of its load-bearing grains (:func:`bearing_ids`), ascending."""
    from granperc.analysis.packing import load_bearing
    ids = list(ids)
    index = {i: k for k, i in enumerate(ids)}
    a, b = [], []
    for i1, i2, pd in zip(*contact_pass()):
        if pd <= 0:
            continue
        for end, other in ((i1, a), (i2, b)):
            if end not in index:             # a wall particle: an extra, never-removed partner
                index[end] = len(index)
            other.append(index[end])
    grain = np.zeros(len(index), dtype=bool)
    grain[:len(ids)] = True
    active, _ = load_bearing(np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64), grain, min_contacts)
    return [k for k in range(len(ids)) if active[k]]


def ke_bearing(ids):
    """(KE per load-bearing grain, fraction of the total KE held by the rattlers, number of bearing grains).

    The bearing grains are :func:`bearing_ids`; KE in m_p g d_p. When the
    residual kinetic energy of a nearly static packing sits in rattlers, a
    stop criterion on the bearing grains alone ends the run much earlier with
    the same load-bearing network (studies/speed_accuracy.py measures it).
    One :func:`grain_pass` (shared with the KE of the same step).
    """
    ids = list(ids)
    keep = _bearing_index(ids)
    terms = grain_pass(ids)["ke"] if ids else []
    total = (_sum(terms) / len(ids)) * len(ids) if ids else 0.0          # = ke_per_grain(ids) * len(ids)
    kb = (_sum(terms[k] for k in keep) / len(keep)) * len(keep) if keep else 0.0   # = ke_per_grain(bear) * len(bear)
    frac = (total - kb) / total if total > 0 else 0.0
    return (kb / len(keep) if keep else 0.0), frac, len(keep)


def parse_thresholds(text) -> list:
    """Thresholds from a comma-separated string ("1e-7,1e-9"), sorted descending; "" gives []."""
    if isinstance(text, (int, float)):
        return [float(text)]
    items = [x.strip() for x in str(text).split(",") if x.strip()]
    return sorted((float(x) for x in items), reverse=True)


def valid_thresholds(text) -> bool:
    """True when :func:`parse_thresholds` reads ``text`` as positive finite numbers."""
    try:
        vals = parse_thresholds(text)
    except ValueError:
        return False
    return all(np.isfinite(v) and v > 0 for v in vals)
