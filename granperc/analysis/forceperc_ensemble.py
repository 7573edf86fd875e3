"""Force percolation over an ensemble of states: :class:`ForcePercolationEnsemble` and its ``forceperc.csv``."""

from __future__ import annotations

import os

import numpy as np

from ..errors import UndefinedError
from .ensemble_base import Ensemble, mean_se

__all__ = ["ForcePercolationEnsemble"]


class ForcePercolationEnsemble(Ensemble):
    """Force percolation over an ensemble: P_F(F) and the mean r_m(F) with standard errors.

    Per state :class:`granperc.analysis.forceperc.ForcePercolation` at the force cuts
    ``F``; over states P_F(F) = fraction of states whose subnetwork
    F_n >= F spans (binomial standard error) and r_m(F) = mean over the
    states where it spans (:func:`mean_se`).

    Parameters
    ----------
    F : array_like
        Force cuts in units of the state's mean force.
    weight : {"fn", "dfn"}
        Contact force.
    executor, jobs, progress, strict, allow_partial, cluster, cluster_options
        See :class:`~granperc.analysis.ensemble_base.Ensemble`.

    Attributes (after :meth:`compute`)
    ----------------------------------
    table : pandas.DataFrame
        Columns F, P_F, P_F_se, r_m, r_m_se, n_r_m (states with a spanning
        path at F), n (states used).
    """

    progress_label = "states"

    def __init__(self, F, weight="fn", jobs=1, progress=None, strict=True, allow_partial=False, cluster=None,
                 cluster_options=None, executor=None):
        super().__init__(jobs=jobs, progress=progress, strict=strict, allow_partial=allow_partial, cluster=cluster,
                         cluster_options=cluster_options, executor=executor)
        self.F = np.asarray(F, dtype=np.float64).reshape(-1)
        self.weight = weight

    def _per_state(self, st, index):
        from .forceperc import ForcePercolation

        try:
            fp = ForcePercolation(F=self.F, weight=self.weight).compute(st)
        except UndefinedError as exc:
            return {"status": "skipped", "note": str(exc)}
        return {"status": "ok", "note": "", "percolates": np.asarray(fp.percolates, dtype=bool),
                "r_m": np.asarray(fp.r_m, dtype=np.float64)}

    def _conclude(self):
        import pandas as pd

        used = [r for r in self.results if r["status"] != "skipped"]
        perc = np.array([u["percolates"] for u in used], dtype=np.float64)
        n = len(used)
        P = perc.mean(axis=0)
        rm_mean, rm_se, cnt = mean_se(np.array([u["r_m"] for u in used], dtype=np.float64))
        self.table = pd.DataFrame({"F": self.F, "P_F": P, "P_F_se": np.sqrt(P * (1 - P) / n), "r_m": rm_mean,
                                   "r_m_se": rm_se, "n_r_m": cnt, "n": n})

    def save(self, outdir, inputs=(), **extra) -> list:
        """Write forceperc.csv, force_percolation.png and run.json into ``outdir``; return the figure names."""
        from .. import plot
        from ..provenance import write_run_json

        t = self.table
        t.to_csv(os.path.join(outdir, "forceperc.csv"), index=False)
        ax = plot.plot_force_percolation(t["F"], t["P_F"], t["r_m"], P_F_se=t["P_F_se"], r_m_se=t["r_m_se"])
        plot.savefig(ax, os.path.join(outdir, "force_percolation.png"))
        write_run_json(outdir, inputs, n_states=self.n_states, n_used=self.n_used, weight=self.weight,
                       skipped=[{"state": n, "why": w} for n, w in self.skipped],
                       figures=["force_percolation.png"], **extra)
        return ["force_percolation.png"]
