"""Restart checkpoints of long runs: ``O.save`` plus the stage's own state, and the run continued from them.

A scene with ``checkpointEvery = T > 0`` writes a restart checkpoint every T
time units (at the first stage-runner call at or past each multiple of T),
so a job killed by a batch system's walltime, a node failure or a signal
continues from its last checkpoint when it is run again, instead of from
the start. A checkpoint is two files next to the run's states:

* ``TAG.restart-<step>.yade.gz``: ``O.save`` of the scene (bodies, states,
  interactions with their shear history, engines, cell, ``O.tags``);
* ``TAG.restart.pkl``: what ``O.save`` does not keep (a pickle): the stage
  object's own state (phases, counters, controllers' histories, guard, the
  raining inserter's random generator, the walls' registry, the progress
  records of the run summaries), the permanent forces (not saved by YADE:
  the force-driven walls, a point force; :func:`yadescripts.forces.set_perm_force`), the CPU and
  wall seconds of the earlier segments, the parameters, a fingerprint of
  the code (the scene script and ``yadescripts/``) and the SHA-1 of the
  ``.yade.gz`` it goes with. It is written last, through a temporary name,
  so a kill at any moment leaves the previous complete pair.

**Bit-identical continuation.** ``O.load`` does not give back a scene that
steps exactly like the one that was saved: the loaded interaction container
and collider start from a fresh sort, so contact forces are summed in
another order and the round-off differences grow (a granular packing is
chaotic: a 400-grain bed saved, loaded and run 10^4 steps more ends with
positions up to 4.9 d_p from those of the same bed run on without the load;
docs/campaign.md, "Restart checkpoints"). A run with checkpoints
therefore continues, in its own process, from the checkpoint it has just
written: save, then ``O.load`` of that file and the pickled state, then on.
A run killed after a checkpoint and run again does the same load in a new
process, so it follows the uninterrupted run bit for bit (the tests compare
every array of the final states). A run with ``checkpointEvery = 0`` (the
default) never reloads; it differs from a run with checkpoints at round-off
level from the first checkpoint on, i.e. it is another member of the same
ensemble, which is why ``checkpointEvery`` is one of the parameters in a
state's name hash.

A checkpoint is used only when its parameters, its code fingerprint and
its ``.yade.gz`` checksum all match; otherwise the run starts from the
beginning with a one-line note. Every checkpoint file is removed when the
run ends (done, failed or refused): only a killed run leaves one.

Pickling: objects the scene script rebuilds identically (the parameter
table, functions and closures such as the inserter's grain factory) are
stored by their place in the stage's object graph and taken from the
freshly built stage on load (:func:`external_paths`); a stage holding a
YADE object (a body, an engine) cannot be checkpointed, since ``O.load``
replaces them; that is refused with the attribute's path.
"""

from __future__ import annotations

import glob
import hashlib
import io
import os
import pickle
import sys
import time
import types

#: name under which the running stage is reachable from the PyRunner's namespace (``__main__``);
#: :mod:`yadescripts.scene` uses it (defined here so that this module does not import the scene module)
RUNNER_NAME = "_granperc_stage"

#: pickle protocol of the stage state
PROTOCOL = 4
#: format version of ``TAG.restart.pkl``
VERSION = 1
#: attributes of a stage that the scene script rebuilds from the table and are not stored
REBUILT = ("t", "params", "cp", "out")


# ------------------------------------------------------------------ object graph paths
def _is_external(obj) -> bool:
    """Objects not pickled but taken from the rebuilt stage: functions, methods, modules, YADE tables."""
    if isinstance(obj, (types.FunctionType, types.MethodType, types.BuiltinFunctionType, types.ModuleType)):
        return True
    mod = type(obj).__module__ or ""
    return mod.startswith("yade.params")


def _is_yade_object(obj) -> bool:
    """A YADE wrapper object (a body, an engine, a material): stale after ``O.load``. Math types are data."""
    mod = type(obj).__module__ or ""
    name = type(obj).__name__
    if mod.startswith(("yade.wrapper", "yade._", "_yade")) or mod == "yade":
        return not name.startswith(("Vector", "Matrix", "Quaternion", "AlignedBox"))
    return False


def _children(obj):
    """(key, child) pairs of a container or an object with a ``__dict__``, in a fixed order."""
    if isinstance(obj, dict):
        return [(("k", k), v) for k, v in obj.items()]
    if isinstance(obj, (list, tuple)) or type(obj).__name__ == "deque":
        return [(("i", i), v) for i, v in enumerate(obj)]
    if isinstance(obj, (set, frozenset)):
        return []
    d = getattr(obj, "__dict__", None)
    if isinstance(d, dict) and not isinstance(obj, type):
        return [(("a", k), v) for k, v in d.items()]
    return []


def external_paths(root) -> dict:
    """{id(obj): path} of every external object reachable from ``root`` (first path found, depth first).

    Raises ValueError naming the path of a YADE object (it would be stale after ``O.load``).
    """
    seen, out = set(), {}
    stack = [((), root)]
    while stack:
        path, obj = stack.pop()
        if id(obj) in seen or isinstance(obj, (str, bytes, int, float, complex, bool, type(None))):
            continue
        seen.add(id(obj))
        if _is_external(obj):
            out.setdefault(id(obj), path)
            continue
        if _is_yade_object(obj):
            raise ValueError("the stage holds a YADE object at " + path_text(path) +
                             f" ({type(obj).__name__}); keep ids instead (O.load replaces YADE objects)")
        for key, child in reversed(_children(obj)):
            stack.append((path + (key,), child))
    return out


def path_text(path) -> str:
    """``stage.rain.make_grain`` style text of a graph path (of :func:`dump_state`'s (stage, extra) root)."""
    s = "stage"
    if path and path[0][0] == "i" and path[0][1] in (0, 1):
        s, path = ("stage", "module state")[path[0][1]], path[1:]
    for kind, k in path:
        s += f".{k}" if kind == "a" else f"[{k!r}]"
    return s


def follow(root, path):
    """The object at ``path`` in ``root``'s graph (KeyError / IndexError / AttributeError if absent)."""
    obj = root
    for kind, k in path:
        obj = getattr(obj, k) if kind == "a" else obj[k]
    return obj


class _Pickler(pickle.Pickler):
    def __init__(self, fh, refs):
        super().__init__(fh, protocol=PROTOCOL)
        self.refs = refs

    def persistent_id(self, obj):
        return self.refs.get(id(obj)) if _is_external(obj) else None


class _Unpickler(pickle.Unpickler):
    def __init__(self, fh, fresh):
        super().__init__(fh)
        self.fresh = fresh

    def persistent_load(self, path):
        return follow(self.fresh, path)


def dump_state(stage_dict: dict, extra) -> bytes:
    """Pickle ``(stage_dict, extra)`` with external objects by their graph path (see module docstring)."""
    root = (stage_dict, extra)
    buf = io.BytesIO()
    _Pickler(buf, external_paths(root)).dump(root)
    return buf.getvalue()


def load_state(data: bytes, fresh_dict: dict, fresh_extra):
    """Unpickle :func:`dump_state`'s bytes, taking external objects from ``(fresh_dict, fresh_extra)``."""
    return _Unpickler(io.BytesIO(data), (fresh_dict, fresh_extra)).load()


# ------------------------------------------------------------------ files
def code_fingerprint(script=None) -> str:
    """SHA-1 of the scene script and of every ``yadescripts/*.py`` (a checkpoint of other code is not used)."""
    here = os.path.dirname(os.path.abspath(__file__))
    files = sorted(glob.glob(os.path.join(here, "*.py")))
    script = script if script is not None else getattr(sys.modules.get("__main__"), "__file__", None)
    if script and os.path.isfile(script):
        files.append(os.path.abspath(script))
    h = hashlib.sha1()
    for f in files:
        h.update(os.path.basename(f).encode() + b"\0")
        with open(f, "rb") as fh:
            h.update(hashlib.sha1(fh.read()).digest())
    return h.hexdigest()


def _sha1(path) -> str:
    h = hashlib.sha1()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def files_of(base) -> list:
    """Every checkpoint file of the run with tag path ``base`` (``OUTDIR/TAG``), temporaries included."""
    pats = [glob.escape(base) + ".restart-*.yade.gz", glob.escape(base) + ".restart.pkl",
            glob.escape(base) + ".restart.pkl.tmp-*", glob.escape(base) + ".restart-*.tmp-*"]
    return sorted({p for pat in pats for p in glob.glob(pat)})


def remove(base) -> None:
    """Remove every checkpoint file of the run ``base`` (the run has ended)."""
    for p in files_of(base):
        try:
            os.remove(p)
        except OSError:
            pass


#: CPU and wall seconds of the earlier segments of a continued run (0 for a run from the start)
EARLIER = dict(cpu_s=0.0, wall_s=0.0, segments=0)
_T0 = time.time()


def cpu_seconds() -> float:
    """CPU seconds of the run so far, earlier segments of a continued run included."""
    return time.process_time() + EARLIER["cpu_s"]


def wall_seconds() -> float:
    """Wall seconds of the run so far (since this process started), earlier segments included."""
    return time.time() - _T0 + EARLIER["wall_s"]


class Restart:
    """The restart checkpoints of one stage (see the module docstring).

    Parameters
    ----------
    stage : yadescripts.scene.Stage
        The running stage; its ``__dict__`` (less :data:`REBUILT`) is the stored state.
    every : float
        ``checkpointEvery`` [time units]; 0: no checkpoints.
    """

    def __init__(self, stage, every):
        self.stage = stage
        self.every = float(every)
        self.base = stage.out.path()
        self.pkl = self.base + ".restart.pkl"
        self.next = self.every
        self.due = False
        self.written = 0

    # ------------------------------------------------------------- in the PyRunner
    def poll(self) -> None:
        """In the stage runner: at or past the next multiple of ``every``, ask for a checkpoint (pauses the run)."""
        from yade import O
        from . import guard
        if self.every <= 0 or not O.running or guard.failed():
            return
        if O.time >= self.next:
            while self.next <= O.time:
                self.next += self.every
            self.due = True
            O.pause()  # the current step completes; scene.run then saves between two steps

    # ------------------------------------------------------------- between steps
    def _extra(self):
        from . import progress_lines, walls
        return dict(walls=walls._WALLS, records=progress_lines.RECORDS)

    def _stage_dict(self):
        return {k: v for k, v in self.stage.__dict__.items() if k not in REBUILT and k != "restart"}

    def write_and_reload(self) -> str:
        """Write a checkpoint, then continue from it (``O.load``): the path the continued run will take too."""
        from yade import O
        from granperc.outputs import atomic_write
        self.due = False
        from .forces import PERM_FORCES
        forces = dict(PERM_FORCES)
        yade_file = f"{self.base}.restart-{O.iter}.yade.gz"
        tmp = f"{self.base}.restart-{O.iter}.tmp-{os.getpid()}.yade.gz"
        O.save(tmp)
        os.replace(tmp, yade_file)
        record = dict(version=VERSION, scene=self.stage.scene, params=self.stage.params, code=code_fingerprint(),
                      yade=os.path.basename(yade_file), yade_sha1=_sha1(yade_file), iter=int(O.iter),
                      time=float(O.time), cpu_s=cpu_seconds(), wall_s=wall_seconds(),
                      segments=EARLIER["segments"], perm_forces=forces, next=self.next, written=self.written + 1,
                      state=dump_state(self._stage_dict(), self._extra()))
        atomic_write(self.pkl, lambda fh: pickle.dump(record, fh, protocol=PROTOCOL))
        for old in glob.glob(glob.escape(self.base) + ".restart-*.yade.gz"):
            if old != yade_file:
                os.remove(old)
        self.written += 1
        self._load_scene(yade_file, forces)
        return yade_file

    def _load_scene(self, yade_file, forces) -> None:
        import __main__
        from yade import O
        O.load(yade_file)
        from .forces import PERM_FORCES, set_perm_force
        PERM_FORCES.clear()
        for i, f in forces.items():
            set_perm_force(i, f)
        setattr(__main__, RUNNER_NAME, self.stage)

    # ------------------------------------------------------------- at the start of a run
    def read(self):
        """The checkpoint record if a usable one exists, else None (with a one-line note saying why not)."""
        scene = self.stage.scene
        if not os.path.exists(self.pkl):
            stale = files_of(self.base)
            if stale:
                remove(self.base)
            return None
        try:
            with open(self.pkl, "rb") as fh:
                rec = pickle.load(fh)
            why = None
            if not isinstance(rec, dict) or rec.get("version") != VERSION:
                why = "another checkpoint format"
            elif rec["params"] != self.stage.params:
                diff = sorted(k for k in set(rec["params"]) | set(self.stage.params)
                              if rec["params"].get(k) != self.stage.params.get(k))
                why = f"other parameters ({', '.join(diff[:3])})"
            elif rec["code"] != code_fingerprint():
                why = "made by other code (the scene script or yadescripts changed)"
            else:
                yf = os.path.join(os.path.dirname(self.pkl), rec["yade"])
                if not os.path.isfile(yf) or _sha1(yf) != rec["yade_sha1"]:
                    why = f"its scene file {rec['yade']} is missing or changed"
        except Exception as exc:  # a damaged pickle: start again
            why = f"unreadable ({type(exc).__name__})"
        if why is not None:
            gone = self.remove_earlier_states()
            print(f"[{scene}] restart checkpoint {self.pkl} not used: {why}; running from the start"
                  + (f" ({gone} earlier state file(s) of this run removed)" if gone else ""))
            sys.stdout.flush()
            remove(self.base)
            return None
        return rec

    def remove_earlier_states(self) -> int:
        """Remove the states (and run summaries) this run writes, left by the killed run: a run from the start
        writes its own; one it would not write again must not stay. Returns how many files went."""
        n = 0
        for suf in getattr(self.stage.out, "writes", ("",)):
            for p in glob.glob(glob.escape(self.base) + suf + ".npz"):
                for f in (p, p[:-4] + ".summary.json"):
                    try:
                        os.remove(f)
                        n += 1
                    except OSError:
                        pass
        return n

    def resume(self) -> bool:
        """Continue from the last usable checkpoint, if any: load the scene and the stage state. True if so."""
        rec = self.read()
        if rec is None:
            return False
        from . import progress_lines, walls
        stage_dict, extra = load_state(rec["state"], self._stage_dict(), self._extra())
        self.stage.__dict__.update(stage_dict)
        walls._WALLS[:] = extra["walls"]
        progress_lines.RECORDS[:] = extra["records"]
        EARLIER.update(cpu_s=rec["cpu_s"], wall_s=rec["wall_s"], segments=rec["segments"] + 1)
        self.next, self.written = rec["next"], rec["written"]
        self._load_scene(os.path.join(os.path.dirname(self.pkl), rec["yade"]), rec["perm_forces"])
        print(f"[{self.stage.scene}] continuing from the restart checkpoint at t = {rec['time']:.6g}, step "
              f"{rec['iter']} ({rec['yade']}; {rec['cpu_s']:.1f} CPU s before)")
        sys.stdout.flush()
        return True
