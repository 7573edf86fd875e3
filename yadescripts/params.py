"""Scene parameters: ``yade.utils.readParamsFromTable`` plus validation.

:func:`read_params` reads the table line named by ``YADE_BATCH`` (as
``yade-batch`` sets it) with the scene's defaults, returns the table, the
parameters and the contact parameters, and exits NON-ZERO with a
one-line message naming the parameter when

* the table names a parameter the scene does not have (unknown name),
* a value cannot be parsed,
* a parameter whose default is an integer (``seed``, ``maxSteps``,
  ``checkEvery``, ``nStates``, ``dtCheck``, the channels' ``L``) is given a
  non-integer value (an integral float such as ``5e3`` is taken as that
  integer), or ``seed`` is negative (numpy's ``default_rng`` takes no
  negative seeds),
* a contact-model value is impossible (kn <= 0, negative ratios, mu < 0,
  en outside [0, 1], dMin > dMax, ...),
* the time step ``t_coll/dtDiv`` is too large for the stiffness
  (:func:`yadescripts.guard.check_time_step`),
* a scene-specific check fails (``checks``: ``(name, predicate, text)``).

The model parameters (:data:`yadescripts.model.MODEL_DEFAULTS`) and the
run-wide parameters (:data:`RUN_DEFAULTS`) are added to every scene's
defaults, so every scene accepts kn, ktRatio, gammaN, gammaTRatio, mu, en,
dtDiv, dMin, dMax and dtCheck (:func:`full_defaults`).

Values are made canonical, in the returned dict and in the table alike: an
integer given for a float parameter becomes a float (``L=20`` is ``20.0``),
an integral float given for an integer parameter becomes an int, so equal
parameters compare, print and hash (:mod:`yadescripts.naming`) the same.
"""

from __future__ import annotations

import math

from .guard import die, check_time_step
from .model import MODEL_DEFAULTS, ContactParams

#: Run-wide parameters every scene accepts (this is the ONE place they are defined).
#: ``dtCheck``: 1 (default) refuses a time step beyond the stability threshold at
#: set-up (:func:`yadescripts.guard.check_time_step`); 0 disables the refusal
#: (for the stability map, studies/stability_map.py, only: the run then
#: relies on the runtime guard).
#: ``checkpointEvery``: > 0 writes a restart checkpoint every that many time units
#: and a run killed after one continues from it when run again
#: (:mod:`yadescripts.restart`); 0 (default): none.
RUN_DEFAULTS = dict(dtCheck=1, checkpointEvery=0.0)

#: Run-wide parameters left out of the params dict (state metadata, names, hashes) at these values:
#: a run without checkpoints has the parameters, names and metadata it had before checkpoints existed.
OMITTED_AT = dict(checkpointEvery=0.0)

#: Checks applied to every scene: (name, predicate, requirement text).
MODEL_CHECKS = (
    ("kn", lambda v: v > 0, "normal stiffness must be > 0"),
    ("ktRatio", lambda v: v >= 0, "k_t/k_n must be >= 0"),
    ("gammaN", lambda v: v >= 0, "normal damping must be >= 0"),
    ("gammaTRatio", lambda v: v >= 0, "gamma_t/gamma_n must be >= 0"),
    ("mu", lambda v: v >= 0, "friction coefficient must be >= 0"),
    ("en", lambda v: 0 <= v <= 1, "restitution must be in [0, 1] (0: use gammaN)"),
    ("dtDiv", lambda v: v > 0, "dt = t_coll/dtDiv needs dtDiv > 0"),
    ("dMin", lambda v: v > 0, "smallest diameter must be > 0"),
    ("dtCheck", lambda v: v in (0, 1), "must be 1 (refuse an unstable time step) or 0 (maps only)"),
    ("checkpointEvery", lambda v: v >= 0, "must be >= 0 time units (0: no restart checkpoints)"),
)

#: Checks of the dilute start shared by the 2D scenes (iso2d, uniaxial2d, shear2d, pointforce2d).
DILUTE_CHECKS_2D = (
    ("phiEst", lambda v: 0 < v < 0.91, "must be in (0, 0.91)"),
    ("phi0", lambda v: 0 < v <= 0.3, "initial area fraction must be in (0, 0.3]"),
    ("spacing", lambda v, p: v >= p["dMax"], "centre spacing must be >= dMax (no initial overlaps)"),
)

#: Run-control checks shared by the 2D scenes (stage-runner period, guard, step limit).
RUN_CHECKS_2D = (
    ("checkEvery", lambda v: int(v) >= 1, "must be >= 1"),
    ("maxOverlap", lambda v: v > 0, "must be > 0"),
    ("maxSteps", lambda v: int(v) >= 0, "must be >= 0 (0: no limit)"),
)


#: Checks applied to every scene that has the parameter (after the integer check).
SEED_CHECKS = (
    ("seed", lambda v: v >= 0, "must be >= 0 (numpy's default_rng takes no negative seeds)"),
)


def full_defaults(defaults: dict) -> dict:
    """Every parameter of a scene with its default: model, run-wide, then the scene's ``defaults``."""
    full = dict(MODEL_DEFAULTS)
    full.update(RUN_DEFAULTS)
    full.update(defaults)
    return full


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def canonical_value(scene: str, name: str, value, default):
    """``value`` in the type of ``default`` (int or float); exits 2 for a non-integer integer parameter.

    Bool defaults and values of other types are returned unchanged (the
    scene's checks judge them).
    """
    if isinstance(default, bool):
        return value
    if _is_int(default):
        if _is_int(value):
            return value
        if isinstance(value, float) and math.isfinite(value) and value.is_integer():
            return int(value)
        die(f"{scene}: parameter {name} = {value!r} is invalid: must be an integer")
    if isinstance(default, float) and _is_int(value):
        return float(value)
    return value


def read_params(scene: str, defaults: dict, checks=()):
    """Read and validate the scene's parameters; return (table, params dict).

    Parameters
    ----------
    scene : str
        Scene name (used in messages).
    defaults : dict
        Every scene parameter with its default (model parameters are added).
    checks : sequence of (name, predicate, text)
        Extra checks; ``predicate(value)`` (or ``predicate(value, params)`` when
        it takes two arguments) must be true.

    Returns
    -------
    table : yade.params.table
        Attribute access to the values.
    params : dict
        name -> value, for state metadata.
    cp : yadescripts.model.ContactParams
        The contact parameters of ``params`` (built once, here; the time
        step is ``cp.dt(table.dtDiv)``).
    """
    from yade import utils
    import yade.params
    full = full_defaults(defaults)
    try:
        utils.readParamsFromTable(noTableOk=True, **full)
    except NameError as exc:
        msg = str(exc)
        if msg.startswith("Parameter `"):
            name = msg.split("`")[1].split("'")[0]
            die(f"{scene}: unknown parameter {name!r} in the parameter table (known: {', '.join(sorted(full))})")
        die(f"{scene}: cannot parse a value in the parameter table ({msg}); values are Python literals, "
            f"strings need quotes, e.g. outdir='out/run1'")
    except (SyntaxError, ValueError, TypeError) as exc:
        die(f"{scene}: cannot parse the parameter table: {exc}")
    except RuntimeError as exc:
        die(f"{scene}: {exc}")
    t = yade.params.table
    params = {}
    for k, default in full.items():
        params[k] = canonical_value(scene, k, getattr(t, k), default)
        setattr(t, k, params[k])   # the table holds the same canonical value
    seed_checks = tuple(c for c in SEED_CHECKS if c[0] in params)
    for name, pred, text in tuple(MODEL_CHECKS) + seed_checks + tuple(checks):
        v = params[name]
        try:
            ok = pred(v, params) if pred.__code__.co_argcount == 2 else pred(v)
        except TypeError:
            ok = False
        if not ok or (isinstance(v, float) and not math.isfinite(v)):
            die(f"{scene}: parameter {name} = {v!r} is invalid: {text}")
    if params["dMax"] < params["dMin"]:
        die(f"{scene}: parameter dMax = {params['dMax']!r} is invalid: must be >= dMin = {params['dMin']!r}")
    try:
        cp = ContactParams.from_table(params)
        dt = cp.dt(params["dtDiv"])   # t_coll(mean pair)/dtDiv; raises for an overdamped en/gammaN
    except ValueError as exc:
        die(f"{scene}: parameter gammaN/en: {exc}")
    check_time_step(cp, dt, params["dMin"], refuse=bool(params["dtCheck"]), dt_div=params["dtDiv"])
    for k, v in OMITTED_AT.items():
        if params.get(k) == v:
            del params[k]
    return t, params, cp
