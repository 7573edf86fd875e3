"""Carry an interrupted campaign's restart checkpoints to another machine, and back into a campaign.

A job of a scene with ``checkpointEvery > 0`` that is killed (a walltime, a
node failure, the end of a session on a machine whose disk is not kept)
leaves a restart checkpoint in its state directory
(``DIR/states/JOB/TAG.restart.pkl`` and ``TAG.restart-STEP.yade.gz``,
:mod:`yadescripts.restart`). :func:`save` copies those directories, for the
jobs that are not done, to a small directory that can travel (a repository,
a shared file system); :func:`restore` puts them back into a campaign
directory (a fresh one on another machine, or the same one), where the
job's next run continues from the checkpoint (:func:`~granperc.campaign.jobs.clean_outdir`
keeps a directory holding one), bit for bit as the uninterrupted run
(docs/campaign.md, "Restart checkpoints").

Layout of the carried directory: ``DEST/JOB/`` holds the job's files (the
checkpoint pair and the states the run wrote before it, no temporaries) and
``carry.json``: the job id, its description and parameters, each file's
size and SHA-1, the checkpoint's step, when and where it was saved. Job ids
are hashes of (script path, row parameters) (:func:`~granperc.campaign.jobs.job_id`),
so a campaign made again from the same tables and scripts at the same paths
has the same ids. Restore into a campaign directory at the same path as the
one saved (a fresh machine with the same checkout path, or a cluster's
scratch with the same mount point): a checkpoint's parameters include its
run's ``outdir``. The scene itself decides whether a checkpoint is used: it
checks the checkpoint's parameters, code fingerprint and scene-file
checksum, and otherwise runs from the start with a one-line note.

Each ``DEST/JOB`` is written under a temporary name and renamed, so a kill
leaves the previous complete copy; :func:`restore` checks every file
against ``carry.json`` and copies through temporary names, the ``.pkl``
last. A checkpoint being replaced while it is copied (the scene writes the
``.yade.gz``, then the ``.pkl``, then removes the older ``.yade.gz``) is
seen by the ``.pkl``'s inode and time before and after the copy, and
copied again.

Costs: O(bytes of the checkpoints) reads and writes; a 2D box of 2500 grains
checkpoints in about 1 MB.
"""

from __future__ import annotations

import glob
import json
import os
import re
import shutil
import socket
import time
from typing import Dict, List, Optional

from ..errors import GranpercError
from ..provenance import sha1_file as _sha1

__all__ = ["save", "restore", "carried", "save_noted", "restore_noted", "CARRY_NAME", "DONE"]

#: the manifest of a carried job directory
CARRY_NAME = "carry.json"
#: ledger statuses of jobs whose checkpoints are not carried (their states are results; the scene removed them)
DONE = ("done", "partial")
_STEP = re.compile(r"\.restart-(\d+)\.yade\.gz$")


def _is_tmp(name) -> bool:
    from ..outputs import TMP_INFIX
    return TMP_INFIX in name


def _checkpoint_step(files) -> Optional[int]:
    """The step of the newest ``*.restart-STEP.yade.gz`` among ``files`` (names), None if there is none."""
    steps = [int(m.group(1)) for m in map(_STEP.search, files) if m]
    return max(steps) if steps else None


def _has_checkpoint(d) -> bool:
    try:
        return any(n.endswith(".restart.pkl") for n in os.listdir(d))
    except OSError:
        return False


def _pkl_stamp(d):
    st = [os.stat(p) for p in sorted(glob.glob(os.path.join(glob.escape(d), "*.restart.pkl")))]
    return tuple((s.st_ino, s.st_mtime_ns, s.st_size) for s in st)


def _scene_files_of_checkpoints(d, names) -> set:
    """The ``.restart-STEP.yade.gz`` files that the ``.restart.pkl`` files among ``names`` go with.

    A kill between the two writes of a checkpoint leaves one scene file too many (the newer one, before its
    ``.pkl``; or the older one, before its removal). The ``.pkl`` stores its scene file's name as a string,
    which is found in its bytes without unpickling it (that would import the scene's classes); where the
    bytes name none or several of them, every scene file is kept.
    """
    gz = [n for n in names if _STEP.search(n) and not _is_tmp(n)]
    keep = set()
    for pkl in (n for n in names if n.endswith(".restart.pkl")):
        with open(os.path.join(d, pkl), "rb") as fh:
            data = fh.read()
        named = [n for n in gz if n.encode() in data]
        keep.update(named if len(named) == 1 else gz)
    return keep


def _copy_job(src, tmp, tries=5) -> Dict[str, dict]:
    """Copy the files of job directory ``src`` (no temporaries) into the new directory ``tmp``; {name: size, sha1}.
    Copied again while the checkpoint changed during the copy."""
    for _ in range(tries):
        before = _pkl_stamp(src)
        shutil.rmtree(tmp, ignore_errors=True)
        os.makedirs(tmp)
        files = {}
        try:
            names = sorted(os.listdir(src))
            scene_files = _scene_files_of_checkpoints(src, names)
            for name in names:
                p = os.path.join(src, name)
                if _is_tmp(name) or not os.path.isfile(p) or (_STEP.search(name) and name not in scene_files):
                    continue
                shutil.copy2(p, os.path.join(tmp, name))
                files[name] = dict(bytes=os.path.getsize(os.path.join(tmp, name)), sha1=_sha1(os.path.join(tmp, name)))
        except FileNotFoundError:   # a file replaced or removed while copied
            continue
        if before and _pkl_stamp(src) == before:
            return files
    raise GranpercError(f"{src}: the restart checkpoint kept changing while it was copied ({tries} tries)")


def _replace_dir(tmp, dest) -> None:
    """Put directory ``tmp`` at ``dest`` (replacing it): a kill leaves either the old or the new one at ``dest``."""
    old = None
    if os.path.exists(dest):
        old = f"{dest}.old-{os.getpid()}"
        os.replace(dest, old)
    os.replace(tmp, dest)
    if old:
        shutil.rmtree(old, ignore_errors=True)


def carried(src) -> Dict[str, dict]:
    """{job id: the manifest} of the carried directory ``src`` (complete entries only; none if it does not exist)."""
    out = {}
    if not os.path.isdir(src):
        return out
    for jid in sorted(os.listdir(src)):
        f = os.path.join(src, jid, CARRY_NAME)
        if ".old-" in jid or ".tmp-" in jid or not os.path.isfile(f):
            continue
        try:
            with open(f) as fh:
                out[jid] = json.load(fh)
        except (OSError, ValueError) as exc:
            raise GranpercError(f"{f}: unreadable carry manifest ({exc})") from None
    return out


def save(campaign_dir, dest) -> Dict[str, List[str]]:
    """Copy the restart checkpoints of the campaign's jobs that are not done to ``dest``; drop the done ones'.

    Parameters
    ----------
    campaign_dir : str
        A campaign directory (its ledger names the jobs and their statuses).
    dest : str
        The carried directory (created); ``dest/JOB/`` per job with a checkpoint.

    Returns
    -------
    dict
        ``saved`` (job ids copied: new or newer checkpoints), ``unchanged`` (the same files already there),
        ``removed`` (carried entries of jobs that are now done).
    """
    from .ledger import LEDGER_NAME, Ledger
    if not os.path.isfile(os.path.join(campaign_dir, LEDGER_NAME)):
        raise GranpercError(f"{campaign_dir}: not a campaign directory (no {LEDGER_NAME})")
    led = Ledger(campaign_dir)
    try:
        rows = led.jobs()
    finally:
        led.close()
    have = carried(dest)
    out = dict(saved=[], unchanged=[], removed=[])
    for jid, row in sorted(rows.items()):
        d = os.path.join(campaign_dir, "states", jid)
        if row["status"] in DONE:
            if jid in have:
                shutil.rmtree(os.path.join(dest, jid))
                out["removed"].append(jid)
            continue
        if not _has_checkpoint(d):
            continue
        os.makedirs(dest, exist_ok=True)
        tmp = os.path.join(dest, f"{jid}.tmp-{os.getpid()}")
        try:
            files = _copy_job(d, tmp)
            if jid in have and have[jid].get("files") == files:
                out["unchanged"].append(jid)
                continue
            manifest = dict(job=jid, description=row.get("description"), script=row.get("script"),
                            params=row.get("params") or {}, step=_checkpoint_step(files), files=files,
                            saved=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), host=socket.gethostname())
            with open(os.path.join(tmp, CARRY_NAME), "w") as fh:
                json.dump(manifest, fh, indent=1, sort_keys=True)
                fh.write("\n")
            _replace_dir(tmp, os.path.join(dest, jid))
            tmp = None
            out["saved"].append(jid)
        finally:
            if tmp:
                shutil.rmtree(tmp, ignore_errors=True)
    return out


def restore(src, campaign_dir, log=print) -> Dict[str, List[str]]:
    """Put the carried checkpoints of ``src`` into ``campaign_dir``'s job directories, where they are newer.

    A job already done in the campaign's ledger is left alone, and so is a job directory holding a checkpoint at
    the same or a later step. A carried entry whose files do not match its manifest is skipped with a note (the
    job then runs from the start). The files are copied through temporary names, the ``.pkl`` last.

    Returns
    -------
    dict
        ``restored``, ``skipped`` (job ids; the reason is logged for damaged ones).
    """
    from .ledger import LEDGER_NAME, Ledger
    rows = {}
    if os.path.isfile(os.path.join(campaign_dir, LEDGER_NAME)):
        led = Ledger(campaign_dir)
        try:
            rows = led.jobs()
        finally:
            led.close()
    out = dict(restored=[], skipped=[])
    for jid, man in carried(src).items():
        d = os.path.join(campaign_dir, "states", jid)
        if rows.get(jid, {}).get("status") in DONE:
            out["skipped"].append(jid)
            continue
        if _has_checkpoint(d):
            here = _checkpoint_step(os.listdir(d))
            if here is not None and man.get("step") is not None and here >= man["step"]:
                out["skipped"].append(jid)
                continue
        bad = []
        for name, f in man["files"].items():
            p = os.path.join(src, jid, name)
            if not os.path.isfile(p) or os.path.getsize(p) != f["bytes"] or _sha1(p) != f["sha1"]:
                bad.append(name)
        if bad:
            log(f"{os.path.join(src, jid)}: carried checkpoint not used: {', '.join(bad[:2])} missing or changed")
            out["skipped"].append(jid)
            continue
        if os.path.isdir(d):
            shutil.rmtree(d)
        os.makedirs(d)
        for name in sorted(man["files"], key=lambda n: n.endswith(".restart.pkl")):
            tmp = os.path.join(d, f".{name}.tmp-{os.getpid()}")
            shutil.copy2(os.path.join(src, jid, name), tmp)
            os.replace(tmp, os.path.join(d, name))
        out["restored"].append(jid)
    return out


def save_noted(campaign_dir, dest, label, log=print):
    """:func:`save` when ``campaign_dir`` has a ledger (else nothing), with one line through ``log`` when it
    saved or removed something (``label`` starts it). Returns :func:`save`'s dict or None."""
    from .ledger import LEDGER_NAME
    if not os.path.isfile(os.path.join(campaign_dir, LEDGER_NAME)):
        return None
    r = save(campaign_dir, dest)
    if r["saved"] or r["removed"]:
        log(f"{label}: restart checkpoints of {len(r['saved'])} unfinished job(s) saved, {len(r['unchanged'])} "
            f"unchanged, {len(r['removed'])} of done ones removed ({dest})")
    return r


def restore_noted(src, campaign_dir, label, log=print):
    """:func:`restore`, with one line through ``log`` when jobs will continue from carried checkpoints."""
    r = restore(src, campaign_dir, log=lambda m: log(f"{label}: {m}"))
    if r["restored"]:
        log(f"{label}: {len(r['restored'])} job(s) continue from their carried restart checkpoints ({src})")
    return r
