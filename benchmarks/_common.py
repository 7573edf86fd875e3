"""The names benchmarks/speed33.py imports from here: the repository's paths, and the library's machine
facts (:mod:`granperc.provenance`) and document writer (:mod:`granperc.outputs`). Every other
benchmark imports those from the library."""

import os
import sys

BENCH = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(BENCH)
if REPO not in sys.path:
    sys.path.insert(0, REPO)

from granperc.outputs import write_block  # noqa: E402,F401
from granperc.provenance import cpu_model, git_commit  # noqa: E402,F401
