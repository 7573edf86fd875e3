#!/usr/bin/python3
"""SHA-1 of the state arrays every scene's default run writes (a refactoring must not change them).

    /usr/bin/python3 scripts/scene_checksums.py [-o checksums.json] [--scenes iso2d,shear2d] [--jobs 2]

Runs ``yade -n -x -j1 scenarios/NAME.py`` (the scene's small default, one
thread) for every scene into a temporary directory, then hashes, for every
state file the run wrote, the bytes of its arrays ``ids, pos, radius, mass,
wall, contacts, fn, ft, cpoint, dfn, force, box_lo, box_hi`` (metadata left
out: it holds CPU times and versions). Prints one line per scene and writes
the JSON ``{scene: {state file name: sha1}}``. Compare two such files with
``--compare A.json B.json``. About 2 minutes of CPU for the eight scenes.
"""

from __future__ import annotations

import argparse
import glob
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARRAYS = ("ids", "pos", "radius", "mass", "wall", "contacts", "fn", "ft", "cpoint", "dfn", "force",
          "box_lo", "box_hi")


def state_digest(path: str) -> str:
    """SHA-1 over the named arrays of a state file (dtype, shape and bytes of each)."""
    sys.path.insert(0, REPO)
    from granperc.state import load_state

    st = load_state(path)
    h = hashlib.sha1()
    for name in ARRAYS:
        a = getattr(st, name)
        if a is None:
            h.update(f"{name}:none;".encode())
            continue
        h.update(f"{name}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def run_scene(name: str, workdir: str) -> dict:
    out = os.path.join(workdir, name)
    os.makedirs(out, exist_ok=True)
    env = dict(os.environ, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE", PYTHONPATH=REPO)
    env.pop("YADE_BATCH", None)
    table = os.path.join(out, "params.table")
    with open(table, "w") as fh:
        fh.write(f"outdir\n'{out}'\n")
    env["YADE_BATCH"] = f"{table}:2"
    p = subprocess.run(["yade", "-n", "-x", "-j1", os.path.join(REPO, "scenarios", name + ".py")], cwd=out,
                       env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=1800)
    if p.returncode != 0:
        return {"error": f"exit {p.returncode}: {p.stdout.strip().splitlines()[-1] if p.stdout.strip() else ''}"}
    return {os.path.basename(f): state_digest(f) for f in sorted(glob.glob(os.path.join(out, "*.npz")))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--out", default=None, help="write the checksums to this JSON file")
    ap.add_argument("--scenes", default=None, help="comma-separated scene names (default: all)")
    ap.add_argument("--jobs", type=int, default=2, help="scenes run at once (default 2)")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"), help="compare two checksum files; exit 1 if they differ")
    args = ap.parse_args(argv)
    if args.compare:
        a, b = (json.load(open(p)) for p in args.compare)
        bad = 0
        for scene in sorted(set(a) | set(b)):
            same = a.get(scene) == b.get(scene)
            bad += not same
            print(f"{scene:13s} {'identical' if same else 'DIFFERENT'}  {len(a.get(scene, {}))} / "
                  f"{len(b.get(scene, {}))} state(s)")
        return 1 if bad else 0
    scenes = args.scenes.split(",") if args.scenes else sorted(
        os.path.basename(p)[:-3] for p in glob.glob(os.path.join(REPO, "scenarios", "*.py")))
    with tempfile.TemporaryDirectory(prefix="scene-checksums-") as work:
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as ex:
            results = dict(zip(scenes, ex.map(lambda s: run_scene(s, work), scenes)))
    for s, r in results.items():
        print(f"{s:13s} " + ("; ".join(f"{k} {v[:12]}" for k, v in r.items()) or "(no state)"))
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(results, fh, indent=1, sort_keys=True)
            fh.write("\n")
    return 1 if any("error" in r for r in results.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
