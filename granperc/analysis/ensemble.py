"""Ensembles: one loop over many states, with standard errors (every name of the ensembles, in one place).

The pieces, each in its module:

* :mod:`granperc.analysis.screening` -- where the states come from: a
  :class:`~granperc.state.State`, a path, or a callable returning a state,
  each resolved and checked (:func:`load_checked`: bad and partial files
  skipped, or refused with ``strict``), and a list of files screened
  cheaply before an analysis (:func:`screen_states`, :class:`Screen`).
* :mod:`granperc.analysis.ensemble_base` -- the loop (MDAnalysis'
  ``AnalysisBase`` pattern): an :class:`Ensemble` subclass says what to do
  per state (``_per_state``) and how to conclude over the states
  (``_conclude``); the base runs the steps on one :class:`Executor` (in this
  process, or as chunked Dask tasks on a cluster), with one progress bar, an
  optional result store, and :func:`mean_se`.
* :mod:`granperc.analysis.ensemble_analysis` -- :class:`EnsembleAnalysis`:
  P(r), r_span, S, Fbar, Rg, N of SPEC section 4 over states, its per-state
  step :func:`analyze_one`, and its result directory (``rspan.csv``,
  ``curves.csv``, figures, ``run.json``; :meth:`EnsembleAnalysis.load`).
  Its settings: :class:`granperc.analysis.settings.AnalysisSettings`.
* :mod:`granperc.analysis.forceperc_ensemble` -- :class:`ForcePercolationEnsemble`:
  P_F(F) and r_m(F), ``forceperc.csv``.
* :mod:`granperc.analysis.packing_ensemble` -- :class:`PackingEnsemble`:
  solid fraction, coordination without rattlers and contact pressure,
  ``packing.csv`` and its summary.
* :mod:`granperc.analysis.analyze_run` -- :class:`AnalyzeRun`, one
  ``granperc analyze``: screen, run, write, report.

The contact network's share of the imposed stress of each walled state,
``p_contact``, is :func:`granperc.analysis.stress.contact_load_ratio`.
"""

from __future__ import annotations

from .ensemble_analysis import CURVE_NAMES, EnsembleAnalysis, analyze_one
from .ensemble_base import Ensemble, Executor, chunk_size, mean_se
from .forceperc_ensemble import ForcePercolationEnsemble
from .packing_ensemble import PackingEnsemble
from .screening import PARTIAL_NOTE, Screen, load_checked, meta_size, screen_states, source_name
from .settings import AnalysisSettings
from .stress import contact_load_ratio

__all__ = ["Ensemble", "EnsembleAnalysis", "ForcePercolationEnsemble", "PackingEnsemble", "analyze_one",
           "load_checked", "screen_states", "Screen", "mean_se", "contact_load_ratio", "CURVE_NAMES",
           "PARTIAL_NOTE", "Executor", "AnalysisSettings", "chunk_size"]

# the former private names
_mean_se, _meta_size, _name = mean_se, meta_size, source_name
