"""The one compute base of granperc's analysis classes (numpy only).

Every compute class follows the freud style: settings in the constructor,
``compute(...)`` returns ``self``, results are documented properties that
raise :class:`NotComputedError` when read before ``compute``. This module
holds what they share:

* :class:`Result`: the read-after-compute result descriptor;
* :class:`Compute`: the base class (``result_names``, ``has_result``,
  ``_get``, ``_set``, ``_clear_results``, ``_settings_dict``);
* :class:`NotComputedError`;
* the linearity grid: :data:`R_TOL`, :func:`default_r_grid`,
  :func:`check_r_grid`, and the parameter helpers :func:`is_integer`,
  :func:`as_float_grid`.

It imports only numpy and :mod:`granperc.errors`, so the modules that YADE's
interpreter imports (:mod:`granperc.analysis.stress`, :mod:`granperc.analysis.packing`) stay
free of numba; :mod:`granperc.analysis.graph` re-exports these names for old imports.
"""

from __future__ import annotations

import numpy as np

from ..errors import GranpercError

__all__ = ["R_TOL", "NotComputedError", "Result", "Compute", "default_r_grid", "check_r_grid",
           "as_float_grid", "is_integer"]

#: Tolerance on linearity comparisons: an edge of weight w belongs to G(r)
#: when w >= r - R_TOL, so that geometrically exact values (a straight
#: chain, r = 1; a bend of exactly cos a) are not lost to round-off.
#: Weights within 1e-12 of 1 are set to exactly 1 when the graph is built.
R_TOL = 1e-9

#: Prefix of the instance-dictionary key under which a :class:`Result` stores its value.
_KEY = "_res_"


class NotComputedError(GranpercError, AttributeError):
    """A result was read before ``compute`` was called."""


def _not_computed(obj, name: str) -> NotComputedError:
    return NotComputedError(f"{type(obj).__name__}.{name}: call compute() first")


class Result:
    """A documented, read-after-compute result property (freud style).

    The first line of ``doc`` gives the shape and meaning. Reading it before
    ``compute`` raises :class:`NotComputedError` naming the property;
    ``compute`` sets it by plain assignment (``self.name = value``). The
    value lives in the instance dictionary under ``"_res_" + name``.
    """

    def __init__(self, doc: str):
        self.__doc__ = doc

    def __set_name__(self, owner, name):
        self.public = name
        self.key = _KEY + name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        try:
            return obj.__dict__[self.key]
        except KeyError:
            raise _not_computed(obj, self.public) from None

    def __set__(self, obj, value):
        obj.__dict__[self.key] = value

    def __delete__(self, obj):
        obj.__dict__.pop(self.key, None)


class Compute:
    """Base of the compute classes: results declared as :class:`Result` attributes.

    A subclass declares ``name = Result("doc")`` for each result, takes its
    settings in ``__init__`` and sets the results in ``compute(...)``, which
    returns ``self``. Derived results (properties computed from stored ones)
    read them with :meth:`_get`, so that they too raise
    :class:`NotComputedError` before ``compute``.
    """

    @classmethod
    def result_names(cls) -> tuple:
        """tuple of str: the names of the class's :class:`Result` attributes (base classes first)."""
        names = []
        for klass in reversed(cls.__mro__):
            for name, val in vars(klass).items():
                if isinstance(val, Result) and name not in names:
                    names.append(name)
        return tuple(names)

    def has_result(self, name: str) -> bool:
        """Whether result ``name`` has been set (by ``compute``)."""
        return (_KEY + name) in self.__dict__

    def _get(self, name: str, as_: str = None):
        """The stored result ``name``; :class:`NotComputedError` naming ``as_`` (default ``name``) if unset."""
        try:
            return self.__dict__[_KEY + name]
        except KeyError:
            raise _not_computed(self, as_ or name) from None

    def _set(self, name: str, value) -> None:
        """Store ``value`` as result ``name``; for private results that no :class:`Result` declares."""
        self.__dict__[_KEY + name] = value

    def _clear_results(self) -> None:
        """Forget every stored result (a new ``compute`` starts from nothing)."""
        for key in [k for k in self.__dict__ if k.startswith(_KEY)]:
            del self.__dict__[key]

    def _settings_dict(self) -> dict:
        """A copy of the instance dictionary without the stored results.

        For ``__getstate__`` of an object sent to worker processes, which
        need its settings and not its earlier results.
        """
        return {k: v for k, v in self.__dict__.items() if not k.startswith(_KEY)}


def default_r_grid() -> np.ndarray:
    """(101,) float: the default linearity grid 0, 0.01, ..., 1.0."""
    return np.round(np.arange(0, 1.0 + 1e-9, 0.01), 2)


def is_integer(x) -> bool:
    """Whether ``x`` is a Python or numpy integer (a bool is not), for parameter checks."""
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def as_float_grid(values, name: str) -> np.ndarray:
    """``values`` as a 1D float64 array; :class:`GranpercError` "<name>: cannot convert ..." if impossible."""
    try:
        return np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise GranpercError(f"{name}: cannot convert to a float array ({exc})") from None


def r_grid_of_step(step, name="--r-step") -> np.ndarray:
    """The linearity grid 0, step, 2 step, ... <= 1 (rounded to 1e-10) of a step in (0, 1].

    Raises GranpercError naming ``name`` for a step outside (0, 1] or not finite.
    """
    import math

    if not (isinstance(step, float) and math.isfinite(step) and 0 < step <= 1):
        raise GranpercError(f"{name} must be a number in (0, 1], got {step}")
    n = int(math.floor(1.0 / step + 1e-9))
    return np.round(np.arange(n + 1) * step, 10)


def check_r_grid(r) -> np.ndarray:
    """Validate a linearity grid: 1D, finite, strictly increasing, within [0, 1].

    ``None`` gives :func:`default_r_grid`. Raises :class:`GranpercError`
    naming the problem.
    """
    if r is None:
        return default_r_grid()
    r = as_float_grid(r, "r grid")
    if r.size == 0:
        raise GranpercError("r grid: empty; give at least one linearity value in [0, 1]")
    if not np.all(np.isfinite(r)):
        raise GranpercError("r grid: contains NaN or inf")
    if r.min() < 0 or r.max() > 1:
        raise GranpercError(f"r grid: values must lie in [0, 1] (got {r.min():g} .. {r.max():g})")
    if r.size > 1 and np.any(np.diff(r) <= 0):
        raise GranpercError("r grid: values must be strictly increasing")
    return r
