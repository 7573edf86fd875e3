"""Progress bars of long loops: tqdm on stderr (Debian's python3-tqdm).

:func:`progress_bar` is the one factory every long loop uses (ensembles of
states or graphs, the fss bootstrap, exports):

* stderr is a terminal: a tqdm bar redrawn in place, with the count, the
  rate and the ETA;
* stderr is not a terminal (a log file, a batch job, a pipe): plain lines,
  one at most every :data:`PLAIN_INTERVAL_S` seconds and one at the end,
  nothing at all for a loop that ends within :data:`PLAIN_QUIET_S` seconds
  (so short commands and captured output stay clean);
* ``enabled=False`` (the command's ``--quiet``): nothing.
"""

from __future__ import annotations

import sys
import time

__all__ = ["progress_bar", "PLAIN_INTERVAL_S", "PLAIN_QUIET_S"]

#: Seconds between two plain progress lines when stderr is not a terminal.
PLAIN_INTERVAL_S = 30.0
#: A loop shorter than this prints no plain line at all.
PLAIN_QUIET_S = 2.0


class _PlainLines:
    """A file-like stream for tqdm that writes whole lines (no carriage returns) after a quiet start."""

    def __init__(self, stream, quiet_s=PLAIN_QUIET_S):
        self.stream = stream
        self.quiet_s = float(quiet_s)
        self.t0 = time.monotonic()

    def write(self, text):
        text = text.replace("\r", "").strip()
        if text and time.monotonic() - self.t0 >= self.quiet_s:
            self.stream.write(text + "\n")
            self.stream.flush()

    def flush(self):
        self.stream.flush()


def progress_bar(total, desc="", enabled=None, unit="state", stream=None, interval_s=None, quiet_s=None):
    """A tqdm bar of ``total`` steps on stderr (see the module docstring for its three modes).

    Parameters
    ----------
    total : int
        Number of steps.
    desc : str
        Label in front of the bar.
    enabled : bool or None
        False: draw nothing. None or True: a bar on a terminal, plain lines
        elsewhere.
    unit : str
        Unit of the rate (``state/s``).
    stream : file, optional
        Where to draw (default ``sys.stderr``).
    interval_s, quiet_s : float, optional
        Plain mode's seconds between lines and quiet start (defaults
        :data:`PLAIN_INTERVAL_S`, :data:`PLAIN_QUIET_S`).

    Returns
    -------
    tqdm.tqdm
        Use as a context manager, with ``update()`` per step.
    """
    from tqdm import tqdm

    stream = sys.stderr if stream is None else stream
    if enabled is False:
        return tqdm(total=total, disable=True)
    isatty = getattr(stream, "isatty", None)
    if isatty and isatty():
        return tqdm(total=total, desc=desc, unit=unit, file=stream, leave=False, dynamic_ncols=True)
    return tqdm(total=total, desc=desc, unit=unit, ascii=True, ncols=80, leave=True,
                file=_PlainLines(stream, PLAIN_QUIET_S if quiet_s is None else quiet_s),
                mininterval=PLAIN_INTERVAL_S if interval_s is None else interval_s)
