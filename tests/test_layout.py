"""The layout's limits (docs/design.md, "The layout's limits"): a small top floor, short modules, one name per file.

* ``granperc/`` holds at most :data:`TOP_LEVEL_MAX` modules directly (the rest lives in subpackages);
* no module of the package (any depth), of ``yadescripts/``, ``scenarios/``, ``benchmarks/`` or
  ``studies/`` is longer than :data:`MODULE_MAX_LINES` lines;
* no two Python files of the repository share a name (``__init__.py``, ``__main__.py`` and
  ``conftest.py`` excepted), so a name in a traceback or a review says which file it is;
* ``benchmarks/`` (what times something) stays under :data:`BENCHMARKS_MAX_LINES` lines of Python and
  ``studies/`` (the study pipelines) under :data:`STUDIES_MAX_LINES`.

The files are the repository's: tracked, or new and not ignored (``git ls-files --cached --others
--exclude-standard``), so caches and records of runs are not counted. Each failure names the offenders.
"""

import collections
import os
import subprocess

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOP_LEVEL_MAX = 15
MODULE_MAX_LINES = 800
LINE_LIMITED = ("granperc", "yadescripts", "scenarios", "benchmarks", "studies")
SHARED_NAMES = {"__init__.py", "__main__.py", "conftest.py"}
BENCHMARKS_MAX_LINES = 4500
STUDIES_MAX_LINES = 6500


@pytest.fixture(scope="module")
def py_files():
    """The repository's Python files (paths relative to the root, '/'-separated) that exist."""
    try:
        out = subprocess.run(["git", "-C", REPO, "ls-files", "--cached", "--others", "--exclude-standard",
                              "-z", "--", "*.py"], capture_output=True, text=True, timeout=60, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"not a git checkout ({exc})")
    return sorted({p for p in out.split("\0") if p and os.path.isfile(os.path.join(REPO, p))})


def _lines(path):
    with open(os.path.join(REPO, path), "rb") as fh:
        return sum(1 for _ in fh)


def _under(path, top):
    return path.startswith(top + "/")


def test_the_top_level_of_granperc_is_small(py_files):
    top = [p for p in py_files if _under(p, "granperc") and p.count("/") == 1]
    assert len(top) <= TOP_LEVEL_MAX, (f"granperc/ holds {len(top)} modules directly (at most {TOP_LEVEL_MAX}): "
                                       + ", ".join(os.path.basename(p) for p in top))


def test_no_module_is_over_the_line_limit(py_files):
    long = sorted(((_lines(p), p) for p in py_files if any(_under(p, d) for d in LINE_LIMITED)), reverse=True)
    over = [f"{p} ({n} lines)" for n, p in long if n > MODULE_MAX_LINES]
    assert not over, f"modules over {MODULE_MAX_LINES} lines:\n  " + "\n  ".join(over)


def test_no_two_files_share_a_name(py_files):
    by_name = collections.defaultdict(list)
    for p in py_files:
        if os.path.basename(p) not in SHARED_NAMES:
            by_name[os.path.basename(p)].append(p)
    twice = [f"{name}: {', '.join(paths)}" for name, paths in sorted(by_name.items()) if len(paths) > 1]
    assert not twice, "Python files that share a name:\n  " + "\n  ".join(twice)


@pytest.mark.parametrize("folder, limit", [("benchmarks", BENCHMARKS_MAX_LINES), ("studies", STUDIES_MAX_LINES)])
def test_the_folder_is_under_its_line_budget(py_files, folder, limit):
    files = [p for p in py_files if _under(p, folder)]
    if not files and folder == "studies":
        pytest.skip("no studies/ yet")
    sizes = sorted(((_lines(p), p) for p in files), reverse=True)
    total = sum(n for n, _ in sizes)
    assert total < limit, (f"{folder}/ holds {total} lines of Python (under {limit}); the largest: "
                           + ", ".join(f"{p} ({n})" for n, p in sizes[:8]))
