"""The analysis settings of an ensemble, written once: :class:`AnalysisSettings`.

``granperc analyze`` and ``rgg`` take their option defaults from it, the
campaign's ``[analysis]`` table and ``--r-step``/``--seed``/... options are
checked by :meth:`AnalysisSettings.from_mapping`, and
:class:`~granperc.analysis.ensemble.EnsembleAnalysis` and
:func:`~granperc.analysis.ensemble.analyze_one` default to it.

Imports numpy only (the compute modules are imported when a grid is made),
so the command line starts without numba.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping, Union

import numpy as np

from ..errors import GranpercError

__all__ = ["AnalysisSettings", "DEFAULTS"]


@dataclass(frozen=True)
class AnalysisSettings:
    """Settings of the per-state analysis of :class:`~granperc.analysis.ensemble.EnsembleAnalysis`.

    Parameters
    ----------
    r_step : float
        Step of the linearity grid 0, r_step, 2 r_step, ... <= 1 (:meth:`r_grid`).
    seed_fraction : float or "all"
        Fraction of directed contacts used as cluster seeds
        (:class:`~granperc.analysis.clusters.SeededClusters`).
    seed : int
        Base seed; state ``i`` of an ensemble uses ``seed + i``.
    clusters : bool
        Compute the cluster curves (False: P and r_span only).
    spanning_sample : int or "all"
        Spanning clusters searched in full per state for Fbar and N
        (measured error against "all": docs/method.md).
    weight : {"fn", "dfn"}
        Contact force (``"dfn"``: point-force variant).
    """

    r_step: float = 0.01
    seed_fraction: Union[float, str] = 0.1
    seed: int = 0
    clusters: bool = True
    spanning_sample: Union[int, str] = 64
    weight: str = "fn"

    @classmethod
    def names(cls) -> tuple:
        """The settings' names, in order (the keys of :meth:`as_dict`)."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, d: Mapping, where: str = "analysis settings") -> "AnalysisSettings":
        """Checked settings from a mapping (a campaign's ``[analysis]``, a ledger's record); missing keys default.

        Values are converted as ``granperc analyze`` reads them: r_step to
        float (its grid checked), seed to int, seed_fraction to float unless
        "all", spanning_sample to int unless "all", clusters to bool.

        Raises
        ------
        GranpercError
            ``"<where>: unknown key 'k' (known: ...)"`` for a key that is not a
            setting; ``"<where>: <why>"`` for a value of the wrong type or range
            (``<where>: r_step must be a number in (0, 1], got X``, a
            seed_fraction outside (0, 1], a weight other than fn or dfn).
        """
        known = cls.names()
        bad = sorted(set(d) - set(known))
        if bad:
            raise GranpercError(f"{where}: unknown key {bad[0]!r} (known: {', '.join(known)})")
        s = dict(DEFAULTS.as_dict(), **d)
        try:
            s["r_step"] = float(s["r_step"])
            _grid(s["r_step"], "r_step")
            s["seed"] = int(s["seed"])
            if s["seed_fraction"] != "all":
                s["seed_fraction"] = float(s["seed_fraction"])
                if not 0 < s["seed_fraction"] <= 1:
                    raise ValueError("seed_fraction must lie in (0, 1] or be 'all'")
            if s["spanning_sample"] != "all":
                s["spanning_sample"] = int(s["spanning_sample"])
            if s["weight"] not in ("fn", "dfn"):
                raise ValueError("weight must be fn or dfn")
            s["clusters"] = bool(s["clusters"])
        except (TypeError, ValueError) as exc:
            raise GranpercError(f"{where}: {exc}") from None
        return cls(**s)

    def as_dict(self) -> dict:
        """The settings as a plain dict (name -> value, in :meth:`names` order)."""
        return {k: getattr(self, k) for k in self.names()}

    def replace(self, **changes) -> "AnalysisSettings":
        """A copy with some settings changed (not checked: see :meth:`from_mapping`)."""
        return dataclasses.replace(self, **changes)

    def r_grid(self, name: str = "r_step") -> np.ndarray:
        """The linearity grid of :attr:`r_step` (:func:`granperc.analysis._compute.r_grid_of_step`).

        Raises GranpercError naming ``name`` (``--r-step`` on the command
        line) for a step outside (0, 1].
        """
        return _grid(self.r_step, name)


def _grid(step, name):
    from ._compute import r_grid_of_step

    return r_grid_of_step(step, name)


#: The default settings (those of ``granperc analyze`` without options).
DEFAULTS = AnalysisSettings()
