"""The campaign's analysis binding: its settings, the per-state Dask task, the result codec, the ensemble.

A campaign with an ``[analysis]`` table analyses every final state as soon as
its place in its system is settled: :func:`state_task` (on the campaign's
workers) runs :func:`granperc.analysis.ensemble.analyze_one` with the
settings of :class:`~granperc.analysis.settings.AnalysisSettings` and
returns the result as JSON (:func:`encode_result`), which the ledger stores;
``granperc campaign report`` decodes them (:func:`decode_result`) and
concludes each system with :func:`make_ensemble`.
"""

from __future__ import annotations

import json

from ..analysis.settings import AnalysisSettings

__all__ = ["ANALYSIS_DEFAULTS", "check_analysis_settings", "encode_result", "decode_result", "r_grid", "state_task",
           "make_ensemble"]

#: Per-state analysis settings (those of ``granperc analyze``) and their defaults.
ANALYSIS_DEFAULTS = AnalysisSettings().as_dict()


def check_analysis_settings(s: dict) -> dict:
    """Validate analysis settings (as ``granperc analyze`` would) before any job starts; the checked dict.

    :meth:`AnalysisSettings.from_mapping <granperc.analysis.settings.AnalysisSettings.from_mapping>`:
    missing keys default, and an unknown key or a bad value is refused in one line
    (``analysis settings: ...``).
    """
    return AnalysisSettings.from_mapping(s, "analysis settings").as_dict()


def encode_result(obj):
    """A per-state result (:func:`granperc.analysis.ensemble.analyze_one`) as JSON-able data; :func:`decode_result` inverts it."""
    import numpy as np

    if isinstance(obj, np.ndarray):
        return {"__ndarray__": obj.tolist(), "dtype": str(obj.dtype)}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        if all(isinstance(k, str) for k in obj):
            return {k: encode_result(v) for k, v in obj.items()}
        return {"__items__": [[k, encode_result(v)] for k, v in obj.items()]}
    if isinstance(obj, (list, tuple)):
        return [encode_result(v) for v in obj]
    return obj


def decode_result(obj):
    """The per-state result of :func:`encode_result`'s data (arrays with their dtypes, non-string keys)."""
    import numpy as np

    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            return np.asarray(obj["__ndarray__"], dtype=obj["dtype"])
        if "__items__" in obj:
            return {k: decode_result(v) for k, v in obj["__items__"]}
        return {k: decode_result(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [decode_result(v) for v in obj]
    return obj


def r_grid(step):
    """The linearity grid of ``--r-step`` (as ``granperc analyze``: :func:`granperc.analysis._compute.r_grid_of_step`)."""
    from ..analysis._compute import r_grid_of_step

    return r_grid_of_step(step, "r_step")


def state_task(path, settings: dict, seed: int) -> str:
    """The Dask task that analyses one state file as ``granperc analyze`` does: analyze_one's dict as JSON.

    ``settings``: the campaign's analysis settings (:func:`check_analysis_settings`);
    ``seed``: the state's seed (the system's base seed + its place).
    :func:`decode_result` of ``json.loads`` of the text gives the result back.
    """
    from ..analysis.ensemble import analyze_one

    s = AnalysisSettings.from_mapping(settings, "analysis settings")
    res = analyze_one(path, r=s.r_grid(), seed_fraction=s.seed_fraction, seed=seed, clusters=s.clusters,
                      weight=s.weight, spanning_sample=s.spanning_sample, threads=1, strict=False)
    return json.dumps(encode_result(res))


def make_ensemble(settings: dict):
    """The :class:`~granperc.analysis.ensemble.EnsembleAnalysis` of the campaign's analysis settings."""
    from ..analysis.ensemble import EnsembleAnalysis

    return EnsembleAnalysis.from_settings(AnalysisSettings.from_mapping(settings, "analysis settings"),
                                          progress=False, strict=False)
