"""A tiny progress bar on stderr (no third-party dependency).

Used by :mod:`granperc.ensemble` and the ``granperc`` command for ensembles.
It draws only when its stream is a terminal (or when forced with
``enabled=True``), so captured output and log files stay clean.
"""

from __future__ import annotations

import sys
import time


class Progress:
    """Progress bar: ``[#####.....]  12/40  3.1 s  desc`` redrawn in place.

    Parameters
    ----------
    total : int
        Number of steps.
    desc : str
        Label printed after the counts.
    stream : file, optional
        Where to draw (default ``sys.stderr``).
    enabled : bool or None
        ``None`` (default) draws only when ``stream`` is a terminal.
    width : int
        Width of the bar in characters.
    min_interval : float
        Minimum seconds between redraws.
    """

    def __init__(self, total, desc="", stream=None, enabled=None, width=30, min_interval=0.1):
        self.total = max(int(total), 0)
        self.desc = desc
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = bool(enabled)
        self.width = int(width)
        self.min_interval = float(min_interval)
        self.n = 0
        self._t0 = time.perf_counter()
        self._last = -1e300

    def line(self) -> str:
        """The text of the bar for the current count (no carriage return)."""
        frac = self.n / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        elapsed = time.perf_counter() - self._t0
        return (f"[{'#' * filled}{'.' * (self.width - filled)}] {self.n:>{len(str(self.total))}}/{self.total}"
                f"  {elapsed:.1f} s  {self.desc}")

    def update(self, k=1):
        """Advance by ``k`` steps and redraw if due."""
        self.n = min(self.n + int(k), self.total) if self.total else self.n + int(k)
        now = time.perf_counter()
        if self.enabled and (now - self._last >= self.min_interval or self.n >= self.total):
            self._last = now
            self.stream.write("\r" + self.line())
            self.stream.flush()

    def close(self):
        """Finish the bar (newline when it was drawn)."""
        if self.enabled:
            self.stream.write("\r" + self.line() + "\n")
            self.stream.flush()
            self.enabled = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
