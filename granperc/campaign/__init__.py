"""Campaigns: yade-batch tables run as Dask tasks, with a ledger, resume and per-state analysis tasks.

* :mod:`granperc.campaign.table` -- the yade-batch table reader (YADE's format);
* :mod:`granperc.campaign.ledger` -- ``DIR/campaign.sqlite`` (sqlite3, WAL);
* :mod:`granperc.campaign.jobs` -- a job (one table row run by YADE in a Dask worker) and its states;
* :mod:`granperc.campaign.systems` -- the done jobs grouped into systems (ensembles), in campaign order;
* :mod:`granperc.campaign.analysis` -- the analysis binding: settings, the per-state task, the result codec;
* :mod:`granperc.campaign.driver` -- the driver's record in the ledger, and whether it still runs;
* :mod:`granperc.campaign.config` -- the campaign file (TOML);
* :mod:`granperc.campaign.engine` -- :class:`Campaign`: prepare, plan and run the jobs on a Dask client
  (:func:`granperc.parallel.make_cluster`);
* :mod:`granperc.campaign.command` -- ``granperc campaign run | status | report``
  (also ``python3 -m granperc.campaign ...``).

See docs/campaign.md. Importing this package imports no Dask; the engine
imports Dask when a campaign runs.
"""

from .table import Row, read_table  # noqa: F401

__all__ = ["Row", "read_table"]
