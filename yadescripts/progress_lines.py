"""Progress lines of a running scene (the YADE side): one line per report, flushed, and recorded.

:func:`line` formats time, step, KE per grain, wall stress, largest overlap and,
where given, strain, the Savage number Sa and the inertial number I = Sa^(1/2)
(SPEC section 2: Sa = rho_p d_p^2 gammadot^2 / sigma_yy). The definitions of I
for every scene family are in :mod:`yadescripts.inertial`.
"""

from __future__ import annotations

import math
import sys


def line(scene, stage, time, step, ke, stress=None, overlap=None, strain=None, sa=None, inertial_i=None) -> str:
    """One progress line (see module docstring); ``inertial_i`` is I where no Sa is given."""
    parts = [f"[{scene}] {stage:<8s} t={time:10.4g} step={step:9d} KE/grain={ke:9.3e}"]
    if stress is not None:
        parts.append(f"wall stress={stress:8.4g}")
    if overlap is not None:
        parts.append(f"max overlap={overlap:8.2e}")
    if strain is not None:
        parts.append(f"strain={strain:7.3f}")
    if sa is not None:
        parts.append(f"Sa={sa:8.2e} I={math.sqrt(sa):8.2e}")
    elif inertial_i is not None:
        parts.append(f"I={inertial_i:8.2e}")
    return "  ".join(parts)


#: every progress line of the run so far, as {stage, t, step, ke, max_overlap, stress, strain, sa, I}
#: (None where a line lacks a field): the run summaries (:func:`yadescripts.snapshot.run_summary`) hold them
RECORDS = []


def report(scene, stage, time, step, ke, stress=None, overlap=None, strain=None, sa=None, inertial_i=None) -> None:
    """Print :func:`line` and flush; record it in :data:`RECORDS`."""
    print(line(scene, stage, time, step, ke, stress=stress, overlap=overlap, strain=strain, sa=sa,
               inertial_i=inertial_i))
    sys.stdout.flush()
    i = math.sqrt(sa) if sa is not None else inertial_i
    RECORDS.append(dict(stage=stage, t=float(time), step=int(step), ke=float(ke),
                        max_overlap=None if overlap is None else float(overlap),
                        stress=None if stress is None else float(stress),
                        strain=None if strain is None else float(strain),
                        sa=None if sa is None else float(sa), I=None if i is None else float(i)))
