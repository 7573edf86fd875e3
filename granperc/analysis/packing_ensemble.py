"""Packing figures over an ensemble of states: :class:`PackingEnsemble`, ``packing.csv`` and ``packing_summary.csv``."""

from __future__ import annotations

import os

import numpy as np

from .ensemble_base import Ensemble

__all__ = ["PackingEnsemble"]


class PackingEnsemble(Ensemble):
    """Packing figures per state and over the ensemble: solid fraction, coordination, contact pressure.

    Per state :class:`granperc.analysis.packing.PackingStats` (rattlers: fewer than
    ``min_contacts`` force-bearing contacts, removed iteratively) and the
    Love-Weber pressure of :class:`granperc.analysis.stress.ContactStress`; over
    states the mean, sample standard deviation and standard error of each
    column.

    Parameters
    ----------
    min_contacts : int
        A grain with fewer force-bearing contacts is a rattler.
    executor, jobs, progress, strict, allow_partial, cluster, cluster_options
        See :class:`~granperc.analysis.ensemble_base.Ensemble`.

    Attributes (after :meth:`compute`)
    ----------------------------------
    table : pandas.DataFrame
        One row per used state: state, n_grains, fraction, z, z_all,
        rattler_fraction, pressure.
    summary : pandas.DataFrame
        Index: the numeric columns; columns mean, sd, se.
    """

    COLUMNS = ("state", "n_grains", "fraction", "z", "z_all", "rattler_fraction", "pressure")

    def __init__(self, min_contacts=2, jobs=1, progress=None, strict=True, allow_partial=False, cluster=None,
                 cluster_options=None, executor=None):
        super().__init__(jobs=jobs, progress=progress, strict=strict, allow_partial=allow_partial, cluster=cluster,
                         cluster_options=cluster_options, executor=executor)
        from .packing import PackingStats

        self.min_contacts = min_contacts
        PackingStats(min_contacts=min_contacts)  # validate now

    def _per_state(self, st, index):
        from .packing import PackingStats
        from .stress import ContactStress

        row = dict(PackingStats(min_contacts=self.min_contacts).compute(st).as_dict())
        row["pressure"] = ContactStress().compute(st).pressure
        return {"status": "ok", "note": "", "row": row}

    def _conclude(self):
        import pandas as pd

        rows = [dict(r["row"], state=n) for n, r in zip(self.names, self.results) if r["status"] != "skipped"]
        self.table = pd.DataFrame(rows, columns=list(self.COLUMNS))
        num = self.table.drop(columns="state")
        self.summary = pd.DataFrame({"mean": num.mean(), "sd": num.std(ddof=1),
                                     "se": num.std(ddof=1) / np.sqrt(len(num))})

    def save(self, outdir, inputs=(), **extra) -> None:
        """Write packing.csv, packing_summary.csv and run.json into ``outdir``."""
        from ..provenance import write_run_json

        self.table.to_csv(os.path.join(outdir, "packing.csv"), index=False)
        self.summary.to_csv(os.path.join(outdir, "packing_summary.csv"), index_label="quantity")
        write_run_json(outdir, inputs, min_contacts=self.min_contacts,
                       skipped=[{"state": n, "why": w} for n, w in self.skipped], **extra)
