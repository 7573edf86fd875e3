"""State file names that cannot collide, and the refusal to overwrite another run's state.

Every scene names its files through one :class:`Output` (docs/scenes.md, "File names"):

* the **tag** is the scene's readable base (``iso2d-L20-seed1``: scene name and
  the parameters it shows) when every other parameter except ``outdir`` is at
  its scene default; otherwise the base plus ``-p`` and the first
  :data:`HASH_DIGITS` hex digits of the SHA-1 of the parameters
  (:func:`param_hash`: ``json.dumps`` with sorted keys of every parameter but
  ``outdir``), e.g. ``iso2d-L20-seed1-p3fa2c1d9``. A parameter counts as shown
  by the base only when its ``%g`` text gives back its exact value.
  Every file of a run (final state, ``-partial``, snapshots, checkpoints,
  profiles) starts with the tag.
* **Refusal**: a state file at a target name that was made with other
  parameters (its metadata ``params``, without ``outdir``), or a file there
  that cannot be read as a state, is not overwritten: the scene exits 2 with
  one line naming the file and the first differing parameters. Same
  parameters: the file is rewritten (a rerun). :meth:`Output.check` does it
  before the run (right after the parameters are read, so no CPU is spent);
  :func:`may_write` again when a state is written
  (:func:`yadescripts.snapshot.export_state`), for a file that appeared during
  the run.
* ``outdir`` must be a directory or creatable (:func:`make_outdir`), else
  exit 2 with one line.

Inside a running simulation (a PyRunner) ``sys.exit`` does not end YADE, so a
refusal there is recorded and pauses the run; :func:`yadescripts.scene.run`
then exits 2 with the message (:func:`exit_refused`).

Importable without YADE (the names can be computed by any script).
"""

from __future__ import annotations

import glob
import hashlib
import json
import os

from .guard import die

#: hex digits of the parameter hash in a file name
HASH_DIGITS = 8
#: glob pattern of the hash part of a name (``-p`` and HASH_DIGITS hex digits)
HASH_GLOB = "-p" + "[0-9a-f]" * HASH_DIGITS
#: parameters left out of the hash and of the comparison with an existing state
IGNORED = ("outdir",)
#: how many differing parameters a refusal names
SHOWN_DIFFERENCES = 3

_ABSENT = object()
_refused = []


def canonical_json(params: dict) -> str:
    """``json.dumps`` (sorted keys) of ``params`` without ``outdir``: the text that is hashed."""
    return json.dumps({k: v for k, v in params.items() if k not in IGNORED}, sort_keys=True)


def param_hash(params: dict) -> str:
    """First :data:`HASH_DIGITS` hex digits of the SHA-1 of :func:`canonical_json` of ``params``."""
    return hashlib.sha1(canonical_json(params).encode("utf-8")).hexdigest()[:HASH_DIGITS]


def _shown_exactly(value) -> bool:
    """True when ``format(value, 'g')`` (the scenes' tag format) gives back ``value`` exactly."""
    if isinstance(value, float):
        try:
            return float(format(value, "g")) == value
        except ValueError:
            return False
    return True


def off_defaults(params: dict, defaults: dict, shown=()) -> list:
    """Names of the parameters (other than ``outdir`` and those the base tag shows) not at their default."""
    shown = {n for n in shown if n in params and _shown_exactly(params[n])}
    return sorted(k for k, v in params.items()
                  if k not in IGNORED and k not in shown and defaults.get(k, _ABSENT) != v)


def state_tag(base: str, params: dict, defaults: dict, shown=()) -> str:
    """The tag of a run: ``base`` at default parameters, else ``base-p<hash>``.

    Parameters
    ----------
    base : str
        The scene's readable tag, e.g. ``iso2d-L20-seed1``.
    params : dict
        Every parameter of the run.
    defaults : dict
        Every parameter's scene default.
    shown : sequence of str
        Parameters written into ``base`` (with ``%g``); they may differ from
        their defaults without a hash when ``%g`` shows their exact value.
    """
    return base if not off_defaults(params, defaults, shown) else f"{base}-p{param_hash(params)}"


def _fmt(v) -> str:
    return "absent" if v is _ABSENT else repr(v)


def differences(there: dict, here: dict) -> list:
    """[(name, value there, value here)] of the parameters that differ (sorted by name; ``outdir`` ignored)."""
    names = sorted((set(there) | set(here)) - set(IGNORED))
    return [(k, there.get(k, _ABSENT), here.get(k, _ABSENT)) for k in names
            if there.get(k, _ABSENT) != here.get(k, _ABSENT)]


def conflict(scene: str, path: str, params: dict):
    """Why ``path`` must not be overwritten by this run (a one-line reason), or None when it may be.

    None when nothing is at ``path`` or the state there was made by ``scene``
    with the same parameters (``outdir`` aside).
    """
    if not os.path.lexists(path):
        return None
    if os.path.isdir(path):
        return f"refusing to write {path}: it is a directory"
    from granperc.state import load_state
    try:
        st = load_state(path)
    except Exception as exc:  # any unreadable content: the file is not a state of ours
        why = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        return (f"refusing to overwrite {path}: it exists and cannot be read as a state ({why}); "
                f"use another outdir or delete it")
    there = st.meta.get("params")
    if not isinstance(there, dict):
        return (f"refusing to overwrite {path}: its metadata holds no scene parameters; "
                f"use another outdir or delete it")
    diff = differences(there, params)
    if st.meta.get("scene", scene) != scene:
        diff.insert(0, ("scene", st.meta.get("scene"), scene))
    if not diff:
        return None
    shown = "; ".join(f"{k} {_fmt(a)} there, {_fmt(b)} here" for k, a, b in diff[:SHOWN_DIFFERENCES])
    more = f"; and {len(diff) - SHOWN_DIFFERENCES} more" if len(diff) > SHOWN_DIFFERENCES else ""
    return (f"refusing to overwrite {path}, made with other parameters ({shown}{more}); "
            f"use another outdir or delete it")


def _running() -> bool:
    """True inside a running YADE simulation (where ``sys.exit`` would not end the process)."""
    try:
        from yade import O
    except ImportError:
        return False
    return bool(O.running)


def refuse(scene: str, msg: str) -> None:
    """Exit 2 with ``granperc: error: scene: msg``; inside a running simulation record it and pause.

    The recorded refusal is turned into the exit by :func:`exit_refused`
    (called by :func:`yadescripts.scene.run` after ``O.wait()``).
    """
    if not _running():
        die(f"{scene}: {msg}")
    from yade import O
    if not _refused:
        _refused.append(f"{scene}: {msg}")
    O.pause()


def refused() -> bool:
    """True once a write was refused during the run."""
    return bool(_refused)


def exit_refused() -> None:
    """After ``O.wait()``: if a write was refused, exit 2 with its one-line message."""
    if _refused:
        die(_refused[0])


def may_write(scene: str, path: str, params: dict) -> bool:
    """True when ``path`` may be written with a state of ``params``; else :func:`refuse` and False."""
    why = conflict(scene, path, params)
    if why is None:
        return True
    refuse(scene, why)
    return False


def make_outdir(scene: str, outdir) -> str:
    """Create ``outdir`` (and its parents) if needed; exit 2 with one line if it cannot be a directory."""
    if not isinstance(outdir, str) or not outdir:
        die(f"{scene}: parameter outdir = {outdir!r} is invalid: must be a non-empty path string")
    if os.path.exists(outdir) and not os.path.isdir(outdir):
        die(f"{scene}: parameter outdir = {outdir!r} is invalid: it exists and is not a directory")
    try:
        os.makedirs(outdir, exist_ok=True)
    except OSError as exc:
        die(f"{scene}: parameter outdir = {outdir!r} is invalid: cannot create the directory "
            f"({exc.strerror or exc})")
    if not os.access(outdir, os.W_OK | os.X_OK):
        die(f"{scene}: parameter outdir = {outdir!r} is invalid: the directory is not writable")
    return outdir


def find_states(outdir: str, base: str, suffix: str = "") -> list:
    """Sorted paths of the states ``base[-p<hash>]suffix.npz`` in ``outdir`` (readable or hashed tag)."""
    pats = [glob.escape(base) + suffix + ".npz", glob.escape(base) + HASH_GLOB + suffix + ".npz"]
    return sorted({p for pat in pats for p in glob.glob(os.path.join(glob.escape(outdir), pat))})


class Output:
    """The files of one scene run: the output directory, the tag and the check of existing states.

    Creating it makes ``params['outdir']`` (:func:`make_outdir`), computes
    :attr:`tag` (:func:`state_tag`) and refuses existing states of other
    parameters at the names the run will write (:meth:`check`); it prints
    one line ``[scene] files: OUTDIR/TAG (suffixes)``.

    Parameters
    ----------
    scene : str
        Scene name.
    params : dict
        The run's parameters (:func:`yadescripts.params.read_params`).
    defaults : dict
        The scene's defaults as given to ``read_params`` (model and run-wide
        defaults are added here the same way).
    base : str
        Readable tag, e.g. ``f"iso2d-L{L:g}-seed{seed}"``.
    shown : sequence of str
        Parameters written into ``base``.
    writes : sequence of str
        Suffixes of the states the run may write (``""``: TAG.npz,
        ``"-partial"``; glob patterns such as ``"-strain*"`` allowed).
    """

    def __init__(self, scene, params, defaults, base, shown=(), writes=("",)):
        from .params import full_defaults
        self.scene, self.params = scene, params
        self.outdir = make_outdir(scene, params.get("outdir"))
        self.tag = state_tag(base, params, full_defaults(defaults), shown)
        self.writes = tuple(writes)
        self.check(self.writes)
        print(f"[{scene}] files: {self.path('')} ({', '.join(s + '.npz' for s in self.writes)})")

    def path(self, suffix: str = "", ext: str = "") -> str:
        """``OUTDIR/TAG`` + suffix + ext, e.g. ``path('-partial', '.npz')``."""
        return os.path.join(self.outdir, self.tag + suffix + ext)

    def state(self, suffix: str = "") -> str:
        """Path of the state ``OUTDIR/TAG<suffix>.npz``."""
        return self.path(suffix, ".npz")

    def check(self, suffixes) -> None:
        """Exit 2 if a state the run may write (``TAG<suffix>.npz``, globs allowed) exists with other params."""
        for suf in suffixes:
            if any(c in suf for c in "*?["):   # a pattern: every existing file it matches
                paths = sorted(glob.glob(glob.escape(self.path()) + suf + ".npz"))
            else:
                paths = [self.state(suf)]
            for path in paths:
                why = conflict(self.scene, path, self.params)
                if why is not None:
                    die(f"{self.scene}: {why}")
