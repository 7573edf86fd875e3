"""The driver of a campaign (the ``granperc campaign run`` process): its record in the ledger, and whether it runs.

Every driver records itself in the ledger's meta (:func:`driver_record`) and
holds ``DIR/campaign.lock`` for its whole run; ``granperc campaign status``
tells from them (:func:`driver_state`) a driver still running from one that
died, whose ``running`` jobs are then interrupted.
"""

from __future__ import annotations

import os
import socket
import time
from typing import Optional, Tuple

__all__ = ["driver_record", "driver_state"]


def _boot_id() -> Optional[str]:
    try:
        with open("/proc/sys/kernel/random/boot_id") as fh:
            return fh.read().strip()
    except OSError:
        return None


def _proc_start(pid) -> Optional[Tuple[str, int]]:
    """(state letter, start time in clock ticks since boot) of a process from /proc, None if there is none."""
    try:
        with open(f"/proc/{int(pid)}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return fields[0], int(fields[19])
    except (OSError, ValueError, IndexError):
        return None


def driver_record() -> dict:
    """The running driver (this process), for the ledger's meta ``driver``: pid, host, start (Unix time), and
    the boot id and start ticks that tell it from a later process of the same pid."""
    st = _proc_start(os.getpid())
    return dict(pid=os.getpid(), host=socket.gethostname(), started=time.time(), boot=_boot_id(),
                ticks=st[1] if st else None, ended=None)


def _lock_held(outdir) -> Optional[bool]:
    """Whether a process holds the campaign's lock (``DIR/campaign.lock``, taken by every driver for its whole
    run): a shared lock tried and let go at once. None when the file cannot be opened."""
    import fcntl

    try:
        fh = open(os.path.join(outdir, "campaign.lock"), "r")
    except FileNotFoundError:
        return False
    except OSError:
        return None
    try:
        fcntl.flock(fh, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    else:
        fcntl.flock(fh, fcntl.LOCK_UN)
        return False
    finally:
        fh.close()


def driver_state(outdir, rec: Optional[dict]) -> str:
    """'alive', 'gone' or 'unknown': whether the driver of a ledger's meta ``driver`` still runs.

    A driver that recorded its end is gone. On its own host (same boot) its
    pid is looked up in /proc, with its start time (a later process of the
    same pid is not it; a zombie is gone). Elsewhere, or for a ledger
    without the record, the campaign's lock tells: every driver holds it
    while it runs and the system lets it go when the process dies.
    """
    if rec and rec.get("ended"):
        return "gone"
    if rec and rec.get("host") == socket.gethostname() and rec.get("pid"):
        boot = _boot_id()
        if rec.get("boot") and boot and rec["boot"] != boot:
            return "gone"  # the machine rebooted since
        st = _proc_start(rec["pid"])
        if st is None or st[0] in "ZXx" or (rec.get("ticks") is not None and st[1] != rec["ticks"]):
            return "gone"
        return "alive"
    held = _lock_held(outdir)
    return "unknown" if held is None else ("alive" if held else "gone")
