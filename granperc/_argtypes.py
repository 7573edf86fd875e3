"""Argument types of the ``granperc`` command line, shared by every subcommand (granperc.cli, granperc.campaign.command).

Each returns the parsed value or raises :class:`argparse.ArgumentTypeError`
with a one-line reason (argparse turns it into ``error: argument --X: ...``).
"""

from __future__ import annotations

import argparse
import math

__all__ = ["seed_fraction", "int_at_least", "positive_int", "int_or_all", "int_at_least_0", "positive_float",
           "nonneg_float"]


def seed_fraction(text):
    if text == "all":
        return "all"
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number in (0, 1] or 'all', got {text!r}") from None
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"must lie in (0, 1] (or be 'all'), got {text!r}")
    return v


def int_at_least(text, low, expected):
    """int(text) if it is >= low, else ArgumentTypeError "must be <expected>, got 'text'"."""
    try:
        v = int(text)
    except ValueError:
        v = None
    if v is None or v < low:
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text!r}")
    return v


def positive_int(text):
    return int_at_least(text, 1, "a positive integer")


def int_or_all(text):
    if text == "all":
        return "all"
    return int_at_least(text, 0, "an integer >= 0 or 'all'")


def int_at_least_0(text):
    return int_at_least(text, 0, "an integer >= 0")


def positive_float(text):
    """float(text) if it is finite and > 0, else ArgumentTypeError."""
    try:
        v = float(text)
    except ValueError:
        v = None
    if v is None or not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


def nonneg_float(text):
    """float(text) if it is finite and >= 0, else ArgumentTypeError."""
    try:
        v = float(text)
    except ValueError:
        v = None
    if v is None or not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return v


# the names granperc.cli used
_seed_fraction, _positive_int, _int_or_all = seed_fraction, positive_int, int_or_all
