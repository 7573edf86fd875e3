"""The campaign file (TOML): ``granperc campaign run FILE.toml``'s tables, scripts, analysis and options.

:func:`read_campaign_toml` reads and checks it before any job starts (docs/campaign.md).
"""

from __future__ import annotations

import os

from ..errors import GranpercError
from .analysis import ANALYSIS_DEFAULTS
from .systems import check_group_by

__all__ = ["read_campaign_toml"]


def read_campaign_toml(path) -> dict:
    """A campaign file: ``[[batch]]`` tables (``table``, ``script``, relative to the file), ``[analysis]``,
    and optional ``outdir`` (a string), ``cluster`` (a string), ``workers`` (an integer >= 1),
    ``retry_failed`` (true or false), ``group_by`` (a list of column names:
    :func:`~granperc.campaign.systems.systems`). Returns the checked dict; a key of the wrong type is refused
    in one line naming the file."""
    import tomllib

    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except FileNotFoundError:
        raise GranpercError(f"{path}: no such campaign file") from None
    except tomllib.TOMLDecodeError as exc:
        raise GranpercError(f"{path}: not valid TOML ({exc})") from None
    except OSError as exc:
        raise GranpercError(f"{path}: cannot read it ({exc.strerror})") from None
    known = {"batch", "analysis", "outdir", "cluster", "workers", "retry_failed", "group_by"}
    bad = sorted(set(doc) - known)
    if bad:
        raise GranpercError(f"{path}: unknown key {bad[0]!r} (known: {', '.join(sorted(known))})")
    batches = doc.get("batch")
    if not isinstance(batches, list) or not batches:
        raise GranpercError(f"{path}: no [[batch]] entry (each with table = \"...\" and script = \"...\")")
    base = os.path.dirname(os.path.abspath(path))
    pairs = []
    for i, b in enumerate(batches, 1):
        if not isinstance(b, dict) or not isinstance(b.get("table"), str) or not isinstance(b.get("script"), str):
            raise GranpercError(f"{path}: [[batch]] entry {i} needs table = \"FILE\" and script = \"FILE\" "
                                "(strings)")
        extra = sorted(set(b) - {"table", "script"})
        if extra:
            raise GranpercError(f"{path}: [[batch]] entry {i}: unknown key {extra[0]!r}")
        pairs.append((os.path.join(base, b["table"]), os.path.join(base, b["script"])))
    analysis = doc.get("analysis", {})
    if not isinstance(analysis, dict):
        raise GranpercError(f"{path}: [analysis] must be a table")
    enabled = analysis.pop("enabled", True)
    bad = sorted(set(analysis) - set(ANALYSIS_DEFAULTS))
    if bad:
        raise GranpercError(f"{path}: [analysis]: unknown key {bad[0]!r} (known: enabled, "
                            f"{', '.join(ANALYSIS_DEFAULTS)})")
    out = {"pairs": pairs, "analysis": dict(ANALYSIS_DEFAULTS, **analysis) if enabled else None}
    for k in ("outdir", "cluster"):
        if k in doc and not (isinstance(doc[k], str) and doc[k]):
            raise GranpercError(f"{path}: {k} must be a string" + (" (local, slurm, pbs or tcp://HOST:PORT)" if
                                                                   k == "cluster" else "") + f", got {doc[k]!r}")
    w = doc.get("workers", 1)
    if isinstance(w, bool) or not isinstance(w, int) or w < 1:
        raise GranpercError(f"{path}: workers must be a whole number >= 1, got {w!r}")
    if not isinstance(doc.get("retry_failed", False), bool):
        raise GranpercError(f"{path}: retry_failed must be true or false, got {doc['retry_failed']!r}")
    if "group_by" in doc:
        out["group_by"] = check_group_by(doc["group_by"], f"{path}: group_by")
    for k in ("outdir", "cluster", "workers", "retry_failed"):
        if k in doc:
            out[k] = os.path.join(base, doc[k]) if k == "outdir" else doc[k]
    return out
