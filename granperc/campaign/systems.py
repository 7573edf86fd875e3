"""A campaign's systems: its done jobs grouped by script and parameters, each one ensemble, in campaign order.

Rows that differ only in a column of :data:`NOT_SYSTEM` (the seed, above
all) are members of one system; ``group_by`` (:func:`check_group_by`) names
the columns that make a system instead. :func:`systems` lists each system's
final states in campaign order (:func:`ordered_jobs`): state i of a system is
analysed with seed + i, as ``granperc analyze`` on that system's files.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from typing import Dict, List, Tuple

from ..errors import GranpercError
from .table import evaluate

__all__ = ["NOT_SYSTEM", "ordered_jobs", "final_states", "system_params", "System", "systems", "parse_group_by",
           "check_group_by"]

#: Table columns that do not make another system: ``seed`` (another member of the same ensemble), ``outdir``
#: (the campaign sets it) and ``checkpointEvery`` (restart checkpoints change a run at round-off level only,
#: docs/campaign.md); ``description`` and the ``!`` columns are labels and job settings, never parameters.
NOT_SYSTEM = ("seed", "outdir", "checkpointEvery")


def ordered_jobs(rows: Dict[str, dict], pairs) -> List[dict]:
    """Ledger rows in campaign order: the tables in the order given (others after), then line numbers."""
    place = {os.path.abspath(t): i for i, (t, _) in enumerate(pairs)}
    return sorted(rows.values(), key=lambda r: (place.get(os.path.abspath(r["tbl"] or ""), len(place)),
                                                r["tbl"] or "", r["line"] or 0, r["job"]))


def final_states(rows: Dict[str, dict], pairs, blocking=()) -> Tuple[List[Tuple[str, dict]], bool]:
    """(job id, state record) of every final state of the done jobs in campaign order, and whether complete.

    All systems together; the analysis seeds count within each system
    (:func:`systems`: of a campaign of one system, state i of this list is
    analysed with seed + i). The list stops (complete False) at the first
    job in ``blocking`` still pending or running.
    """
    out = []
    for r in ordered_jobs(rows, pairs):
        if r["status"] in ("pending", "running"):
            if r["job"] in blocking:
                return out, False
            continue
        if r["status"] == "done":
            out += [(r["job"], s) for s in r["states"] if s.get("status") == "final"]
    return out, True


def _canonical(text: str) -> str:
    """A parameter's value text as part of a system's key: ``*`` as it is; a number as the repr of its float
    (``8`` and ``8.0`` are one size, as the scenes make them: yadescripts.params); another value as the repr
    of what it evaluates to (``'a'`` and ``"a"`` are one value); text that does not evaluate as it is."""
    if text == "*":
        return "*"
    try:
        v = evaluate(text)
    except Exception:  # a ledger of another version: compare the text
        return text
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return repr(float(v))
    return repr(v)


def system_params(row: dict, group_by=None) -> Dict[str, str]:
    """The parameters that name a ledger row's system: column -> canonical value text (:func:`_canonical`).

    Parameters
    ----------
    row : dict
        A ledger row (:meth:`Ledger.jobs`: ``params`` decoded).
    group_by : list of str or None
        The columns that name a system; None: every scene parameter but
        those of :data:`NOT_SYSTEM` (a column left at the script's default,
        ``*`` or absent, is left out, so the two are one system). A named
        column a row lacks is ``'*'``.

    Returns
    -------
    dict
    """
    params = row.get("params") or {}
    if group_by is None:
        out = {k: _canonical(v) for k, v in params.items()
               if k != "description" and not k.startswith("!") and k not in NOT_SYSTEM}
        return {k: v for k, v in out.items() if v != "*"}
    return {k: (_canonical(params[k]) if k in params else "*") for k in group_by}


@dataclass
class System:
    """The final states of one system of a campaign: the same script and the same :func:`system_params`.

    Attributes
    ----------
    script : str
        The script's real path.
    params : dict
        Its parameters (column -> canonical value text).
    states : list of (str, dict)
        (job id, state record) of its final states, in campaign order:
        state i is analysed with seed + i.
    complete : bool
        False when the list stops at a job still to run (the places after
        it are not settled).
    name : str
        The name of its result directory in a report (:func:`systems`).
    paths, results : list
        Filled by :func:`granperc.campaign.command.collect_systems`.
    """

    script: str
    params: Dict[str, str]
    states: List[Tuple[str, dict]] = field(default_factory=list)
    complete: bool = True
    name: str = ""
    paths: List[str] = field(default_factory=list)
    results: List[dict] = field(default_factory=list)


def _value_label(v: str) -> str:
    """A canonical value as a short label: numbers with %g, strings without quotes, ``*`` as 'default'."""
    if v == "*":
        return "default"
    try:
        x = evaluate(v)
    except Exception:
        return v
    if isinstance(x, float):
        return f"{x:g}"
    return str(x)


def _name_systems(found: List[System]) -> None:
    """Name each system's result directory: the script's stem, then ``-NAMEVALUE`` for every parameter whose
    value is not the same in all systems (``iso2d-L6``, ``iso2d-L7``); ``-2``, ``-3`` ... where two names
    would be equal."""
    names = sorted({k for s in found for k in s.params})
    differ = [k for k in names if len({s.params.get(k, "*") for s in found}) > 1]
    taken = set()
    for s in found:
        stem = os.path.splitext(os.path.basename(s.script))[0]
        name = stem + "".join(f"-{k}{_value_label(s.params.get(k, '*'))}" for k in differ)
        name = re.sub(r"[^A-Za-z0-9._+=-]", "_", name).lstrip(".") or "system"
        k, s.name = 1, name
        while s.name in taken:
            k += 1
            s.name = f"{name}-{k}"
        taken.add(s.name)


def systems(rows: Dict[str, dict], pairs, group_by=None, blocking=()) -> List[System]:
    """The final states of the done jobs, one :class:`System` per system, in campaign order.

    Jobs group by their script and :func:`system_params` (``group_by``);
    the systems come in the order of their first job, each with its states
    in campaign order (:func:`ordered_jobs`), so state i of a system is
    analysed with seed + i, as ``granperc analyze`` on that system's files.
    A system's list stops (``complete`` False) at its first job in
    ``blocking`` still pending or running. Systems without a final state
    are left out. O(jobs).
    """
    found: Dict[tuple, System] = {}
    for r in ordered_jobs(rows, pairs):
        p = system_params(r, group_by)
        key = (os.path.realpath(r["script"] or ""), tuple(sorted(p.items())))
        s = found.get(key)
        if s is None:
            s = found[key] = System(key[0], p)
        if not s.complete:
            continue
        if r["status"] in ("pending", "running"):
            if r["job"] in blocking:
                s.complete = False
            continue
        if r["status"] == "done":
            s.states += [(r["job"], st) for st in r["states"] if st.get("status") == "final"]
    out = [s for s in found.values() if s.states]
    _name_systems(out)
    return out


def parse_group_by(text, where="--group-by") -> List[str]:
    """Column names of ``--group-by`` (comma- or blank-separated; ``''``: none, one system per script)."""
    names = [n for n in re.split(r"[,\s]+", str(text).strip()) if n]
    return check_group_by(names, where)


def check_group_by(names, where="group_by") -> List[str]:
    """A checked ``group_by``: a list of column names (identifiers, none of :data:`NOT_SYSTEM`)."""
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise GranpercError(f"{where} must be a list of parameter names, e.g. group_by = [\"L\"], got {names!r}")
    for n in names:
        if not n.isidentifier():
            raise GranpercError(f"{where}: {n!r} is not a parameter name")
        if n in NOT_SYSTEM:
            raise GranpercError(f"{where}: {n!r} does not name a system (rows that differ only in seed, outdir "
                                "or checkpointEvery are one ensemble)")
    return list(dict.fromkeys(names))
