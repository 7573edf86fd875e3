"""Exceptions raised by granperc.

Every error a user can provoke with bad input derives from
:class:`GranpercError` (itself a :class:`ValueError`), so callers can catch
one type and the CLI can print the message without a traceback.
"""


class GranpercError(ValueError):
    """Base class of the errors granperc raises on bad input."""


class StateError(GranpercError):
    """A saved state is malformed: the message names the field and the problem."""


class UndefinedError(GranpercError):
    """A quantity is undefined for this input (e.g. r_span with no wall contacts)."""
