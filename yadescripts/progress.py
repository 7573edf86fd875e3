"""Progress lines: one line per report, flushed, with the quantities a user watches.

:func:`line` formats time, step, KE per grain, wall stress, largest overlap and,
where given, strain and the Savage and inertial numbers of sheared scenes
(SPEC section 2: Sa = rho_p d_p^2 gammadot^2 / sigma_yy, I = Sa^(1/2)).
"""

from __future__ import annotations

import math
import sys


def savage(gammadot: float, sigma: float, dim: int = 2) -> float:
    """Savage number rho_p d_p^2 gammadot^2 / sigma (rho_p = 4/pi in 2D per unit depth, 6/pi in 3D)."""
    rho = 4.0 / math.pi if dim == 2 else 6.0 / math.pi
    return rho * gammadot ** 2 / sigma if sigma > 0 else float("inf")


def line(scene, stage, time, step, ke, stress=None, overlap=None, strain=None, sa=None) -> str:
    """One progress line (see module docstring)."""
    parts = [f"[{scene}] {stage:<8s} t={time:10.4g} step={step:9d} KE/grain={ke:9.3e}"]
    if stress is not None:
        parts.append(f"wall stress={stress:8.4g}")
    if overlap is not None:
        parts.append(f"max overlap={overlap:8.2e}")
    if strain is not None:
        parts.append(f"strain={strain:7.3f}")
    if sa is not None:
        parts.append(f"Sa={sa:8.2e} I={math.sqrt(sa):8.2e}")
    return "  ".join(parts)


def report(*args, **kw) -> None:
    """Print :func:`line` and flush."""
    print(line(*args, **kw))
    sys.stdout.flush()
