"""One ``granperc analyze``: :class:`AnalyzeRun` holds what to analyse and how; :meth:`AnalyzeRun.run` does all of it.

The command builds one :class:`AnalyzeRun` from its options (the settings
of :class:`~granperc.analysis.settings.AnalysisSettings`, the inputs, where
the states run) and hands it here, which screens the inputs, checks the
output directory, runs the ensemble, writes the result directory and
reports its warnings, in that order (each refusal in one line, before
anything is written).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence

from ..outputs import ResultDir
from .ensemble_analysis import EnsembleAnalysis
from .ensemble_base import SERIAL, Executor
from .screening import screen_files
from .settings import DEFAULTS, AnalysisSettings

__all__ = ["AnalyzeRun", "AnalyzeResult"]


@dataclass
class AnalyzeResult:
    """What :meth:`AnalyzeRun.run` made: the computed ensemble, the figures' names and the result directory."""

    ensemble: EnsembleAnalysis
    figures: List[str]
    path: str


@dataclass
class AnalyzeRun:
    """An ensemble analysis of files into a result directory, as ``granperc analyze`` runs it.

    Parameters
    ----------
    inputs : sequence of str
        The input files: the state files, or another program's output
        (then ``sources`` and ``names`` say how they make configurations).
        Recorded with their SHA-1 in run.json.
    settings : AnalysisSettings
        The analysis settings (the r grid of ``settings.r_step``).
    sources, names : sequences, optional
        What to analyse when it is not the state files themselves: one
        source per configuration (a callable returning a State, read in the
        worker) and its name. None: the ``inputs`` are state files, screened
        first (:func:`granperc.analysis.screening.screen_files`).
    L : float, optional
        The system size to record (None: the states' own; states of
        different recorded sizes are then refused).
    strict, allow_partial : bool
        See :class:`~granperc.analysis.ensemble_base.Ensemble` (the command's
        default: unreadable and partial files skipped and reported).
    executor : Executor, optional
        Where the states run (None: in this process).
    progress : bool or None
        The progress bar (None: on a terminal, plain lines in a log; False: none).
    r_name : str
        The name of ``settings.r_step`` in its error (``--r-step`` for the command).
    """

    inputs: Sequence[str]
    settings: AnalysisSettings = DEFAULTS
    sources: Optional[Sequence] = None
    names: Optional[Sequence[str]] = None
    L: Optional[float] = None
    strict: bool = False
    allow_partial: bool = False
    executor: Optional[Executor] = None
    progress: Optional[bool] = None
    r_name: str = "r_step"

    def run(self, out, prog: str = "granperc analyze", warn: Optional[Callable[[str], None]] = None,
            t0: Optional[float] = None) -> AnalyzeResult:
        """Screen, check ``out``, compute, write ``out`` (rspan.csv, curves.csv, figures, run.json), report.

        ``warn`` gets each warning line (default: ``PROG: warning: ...`` on
        stderr): the screen's before the run, the skipped and corner-jammed
        states after it. ``t0`` (:func:`time.perf_counter`): when the command
        started, for run.json's ``wall_time_s``.

        Raises
        ------
        GranpercError
            Missing, unreadable (with ``strict``) or mixed-size inputs, an
            output directory in the way, a bad r grid or cluster, no usable state.
        """
        t0 = time.perf_counter() if t0 is None else t0
        if warn is None:
            def warn(msg):
                sys.stderr.write(f"{prog}: warning: {msg}\n")
        sources, names = self.sources, self.names
        if sources is None:
            screen_files(self.inputs, strict=self.strict, allow_partial=self.allow_partial, L_given=self.L,
                         warn=warn)
            sources = list(self.inputs)
        s = self.settings
        with ResultDir(out, prog).check() as rd:
            r = s.r_grid(self.r_name)
            ens = EnsembleAnalysis.from_settings(s, r=r, executor=(self.executor or SERIAL).check(),
                                                 progress=self.progress, strict=self.strict,
                                                 allow_partial=self.allow_partial)
            ens.compute(sources, names=names)
            figures = ens.save(rd.tmp, L=self.L, inputs=self.inputs, r_step=s.r_step,
                               wall_time_s=round(time.perf_counter() - t0, 3))
        for w in ens.warnings():
            warn(w)
        return AnalyzeResult(ens, figures, rd.path)
