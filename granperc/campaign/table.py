"""yade-batch parameter tables, read as YADE reads them (``yade.utils.TableParamReader``).

The format YADE users know: the first non-empty line names the columns, each
further non-empty line is one parameter set (one job); columns are separated
by blanks (no quoting, so a value holds no blank); ``#`` starts a comment to
the end of the line; empty lines are ignored but counted (a row is named by
its line number, as ``yade-batch`` and ``YADE_BATCH=table:line`` name it).
Values are Python expressions evaluated with the ``math`` module's names
(``eval(value, math.__dict__)``, what ``readParamsFromTable`` does; strings
need quotes), ``=`` repeats the previous row's value of that column
(recursively) and ``*`` leaves the parameter at the script's default. A
``description`` column labels a row; without one the label is built from
the columns whose name ends in ``!`` (the ``!`` removed), or from every
column, as ``name=value,...`` (quotes removed), with ``__line=N__`` appended
to a repeated label. Columns whose name starts with ``!`` are not scene
parameters: ``!SCRIPT`` (the script of that row), ``!THREADS`` /
``!OMP_NUM_THREADS`` (threads of the job), ``!EXEC`` (the YADE executable),
others environment variables of the job.

Stricter than YADE in one point: a row with more or fewer values than the
header is an error here (YADE ignores extra values and fails with an
``IndexError`` on missing ones); every value is also evaluated here, so a
malformed table is refused in one line before any job starts.

:func:`write_row_table` writes one row as a one-row table, the file that a
job's ``YADE_BATCH=FILE:2`` names (with the campaign's ``outdir``).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from typing import Dict, List

from ..errors import GranpercError

__all__ = ["Row", "read_table", "write_row_table", "evaluate", "table_literal", "SPECIAL_COLUMNS"]

#: Special columns (name starts with ``!``) the engine interprets; others are environment variables.
SPECIAL_COLUMNS = ("!SCRIPT", "!THREADS", "!OMP_NUM_THREADS", "!EXEC")


@dataclass
class Row:
    """One parameter set of a table.

    Attributes
    ----------
    table : str
        The table file.
    line : int
        Its line number (1-based, as an editor shows it).
    values : dict
        Column -> value text, as in the file (``=`` already replaced;
        ``description`` included, synthesized if absent).
    """

    table: str
    line: int
    values: Dict[str, str] = field(default_factory=dict)

    @property
    def description(self) -> str:
        return self.values.get("description", "")

    @property
    def params(self) -> Dict[str, str]:
        """The scene parameters (value text): every column but ``description`` and the ``!`` columns."""
        return {k: v for k, v in self.values.items() if k != "description" and not k.startswith("!")}

    @property
    def special(self) -> Dict[str, str]:
        """The ``!`` columns (value text)."""
        return {k: v for k, v in self.values.items() if k.startswith("!")}

    def where(self) -> str:
        return f"{self.table}:{self.line}"


def evaluate(text: str):
    """A table value as ``readParamsFromTable`` evaluates it (``eval`` with the math module's names)."""
    return eval(text, dict(math.__dict__))  # noqa: S307 -- the table is the user's own code, as in YADE


def table_literal(text: str) -> str:
    """A string as a table cell that YADE's reader gives back unchanged: a Python literal with no blank and no ``#``.

    ``TableParamReader`` splits a row on whitespace and cuts it at ``#``
    (no quoting), then ``readParamsFromTable`` evaluates each cell. So the
    literal is :func:`ascii` of the text (non-ASCII characters, tabs and
    newlines as escapes) with every space written ``\\x20`` and every
    ``#`` written ``\\x23``: ``/tmp/my runs #2`` becomes
    ``'/tmp/my\\x20runs\\x20\\x232'``, which evaluates to the path.
    A text without blanks, ``#`` or non-ASCII characters gives its
    :func:`repr`.

    Parameters
    ----------
    text : str
        The value (a path: the campaign's ``outdir``).

    Returns
    -------
    str
        The cell.
    """
    return ascii(str(text)).replace(" ", "\\x20").replace("#", "\\x23")


def read_table(path) -> List[Row]:
    """The rows of a yade-batch table (see the module docstring), in file order.

    Raises
    ------
    GranpercError
        Missing or unreadable file, no header or no row, a row of the wrong
        width, ``=`` on the first row, or a value that does not evaluate.
    """
    path = os.fspath(path)
    try:
        with open(path, "r") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise GranpercError(f"{path}: no such parameter table") from None
    except IsADirectoryError:
        raise GranpercError(f"{path}: is a directory, expected a yade-batch parameter table") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise GranpercError(f"{path}: cannot read the parameter table ({exc})") from None
    # as TableParamReader: 1-indexed lines, comments removed, blank lines skipped (but counted)
    ll = [""] + [re.sub(r"\s*#.*", "", ln) for ln in text.split("\n")]
    if ll[-1] == "" and text.endswith("\n"):
        ll.pop()
    usable = [i for i in range(len(ll)) if not re.match(r"^\s*(#.*)?$", ll[i])]
    if not usable:
        raise GranpercError(f"{path}: empty parameter table (no header line)")
    headings = ll[usable[0]].split()
    bang = None
    if "description" not in headings:
        bang = [h[:-1] for h in headings if h[-1] == "!"] or headings
        headings = [(h[:-1] if h[-1] == "!" else h) for h in headings]
    if len(set(headings)) != len(headings):
        dup = sorted({h for h in headings if headings.count(h) > 1})
        raise GranpercError(f"{path}:{usable[0]}: column {dup[0]!r} named twice in the header")
    rows, prev = [], None
    for i in usable[1:]:
        vals = ll[i].split()
        if len(vals) != len(headings):
            raise GranpercError(f"{path}:{i}: {len(vals)} value(s) for the {len(headings)} column(s) of the "
                                f"header ({' '.join(headings)}); values hold no blanks")
        row = {}
        for h, v in zip(headings, vals):
            if v == "=":
                if prev is None:
                    raise GranpercError(f"{path}:{i}: '=' in column {h!r} refers to no previous row")
                v = prev[h]
            row[h] = v
        rows.append(Row(path, i, row))
        prev = row
    if not rows:
        raise GranpercError(f"{path}: a header line and no parameter row")
    if bang is not None:
        seen = set()
        for r in rows:
            dd = ",".join(f"{h}={r.values[h]}" for h in bang).replace("'", "").replace('"', "")
            if dd in seen:
                dd += f"__line={r.line}__"
            r.values["description"] = dd
            seen.add(dd)
    for r in rows:
        for h, v in r.values.items():
            if h == "description" or h.startswith("!") or v == "*":
                continue
            try:
                evaluate(v)
            except Exception as exc:  # SyntaxError, NameError, ...: the message names it
                raise GranpercError(f"{path}:{r.line}: column {h!r}: cannot evaluate {v!r} "
                                    f"({type(exc).__name__}: {exc}); values are Python literals, strings "
                                    "need quotes, e.g. outdir='out/run1'") from None
        for h in ("!THREADS", "!OMP_NUM_THREADS"):
            if h in r.values and not re.fullmatch(r"[1-9][0-9]*", r.values[h]):
                raise GranpercError(f"{path}:{r.line}: column {h!r} must be a positive integer, got "
                                    f"{r.values[h]!r}")
    return rows


def write_row_table(path, row: Row, overrides: Dict[str, str]) -> str:
    """Write ``row`` as a one-row table at ``path`` with ``overrides`` (column -> value text); return ``path:2``.

    The header holds the row's columns (bangs already removed; those whose
    value is ``*`` left out, so that the scene keeps its default) and
    ``description``, so ``readParamsFromTable`` gives the scene exactly the
    row's values (and ``O.tags['description']`` its label), with the
    overridden ones (the campaign's ``outdir``) replaced or added.
    """
    from ..outputs import atomic_write_text

    vals = dict(row.values)
    vals.update(overrides)
    # a '*' column is left out: readParamsFromTable then gives the script's default (YADE itself evaluates '*')
    names = [k for k in vals if k != "description" and vals[k] != "*"] + ["description"]
    desc = vals["description"] or "default"
    vals["description"] = re.sub(r"\s+", "_", desc)
    text = " ".join(names) + "\n" + " ".join(vals[n] for n in names) + "\n"
    atomic_write_text(path, text)
    return f"{os.fspath(path)}:2"
