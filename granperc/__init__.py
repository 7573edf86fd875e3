"""granperc: linearity percolation of granular contact networks.

Finds, in the contact network of a granular assembly, the quasilinear
clusters whose percolation produces force chains (Krishnaraj & Nott,
Phys. Rev. Lett. 124, 198002 (2020)). Importable with and without YADE;
``granperc`` never imports yade, and importing it loads neither numba nor
the compiled kernels (``granperc.analysis.stress`` and ``granperc.analysis.packing`` need
numpy only; the graph and search modules load numba when imported).
"""

from . import _moved
from .analysis._compute import NotComputedError
from ._version import __version__
from .errors import GranpercError, StateError, UndefinedError
from .state import FORMAT_VERSION, State, Wall, coerce_state, load_state

__all__ = [
    "__version__", "GranpercError", "StateError", "UndefinedError", "NotComputedError",
    "FORMAT_VERSION", "State", "Wall", "coerce_state", "load_state",
]

_moved.install()


def __getattr__(name):
    """Old attribute paths of moved submodules (``granperc.clusters``), with a DeprecationWarning."""
    return _moved.attribute(__name__, name)
