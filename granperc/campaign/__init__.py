"""Campaigns: yade-batch tables run as Dask tasks, with a ledger, resume and per-state analysis tasks.

* :mod:`granperc.campaign.table` -- the yade-batch table reader (YADE's format);
* :mod:`granperc.campaign.ledger` -- ``DIR/campaign.sqlite`` (sqlite3, WAL);
* :mod:`granperc.campaign.engine` -- :class:`Campaign`, :func:`make_cluster`, the job and analysis tasks;
* :mod:`granperc.campaign.command` -- ``granperc campaign run | status | report``
  (also ``python3 -m granperc.campaign ...``).

See docs/campaign.md. Importing this package imports no Dask; the engine
imports it when a campaign runs.
"""

from .table import Row, read_table  # noqa: F401

__all__ = ["Row", "read_table"]
