"""granperc.campaign.carry on synthetic job directories and a real ledger (the YADE run that continues from a carried
checkpoint: tests/test_restart.py::test_checkpoints_carried_to_a_fresh_campaign_directory_continue_bit_identical)."""

import os

import pytest

from granperc.campaign import carry
from granperc.campaign.ledger import Ledger
from granperc.errors import GranpercError


def _campaign(d, statuses):
    os.makedirs(d)
    led = Ledger(str(d), create=True)
    led._tx([("INSERT INTO jobs(job, status, params, description) VALUES (?, ?, ?, ?)",
              (jid, st, '{"seed": "1"}', f"row-{jid}")) for jid, st in statuses.items()])
    led.close()
    return str(d)


def _job(camp, jid, files):
    d = os.path.join(camp, "states", jid)
    os.makedirs(d, exist_ok=True)
    for name, data in files.items():
        with open(os.path.join(d, name), "wb") as fh:
            fh.write(data)
    return d


def test_save_and_restore_carry_the_checkpoint_pair_of_unfinished_jobs(tmp_path):
    camp = _campaign(tmp_path / "camp", dict(a="running", b="done", c="pending", d="failed"))
    # a: killed between a checkpoint's .pkl and the removal of the older scene file; its .pkl names restart-200
    _job(camp, "a", {"T.restart-100.yade.gz": b"old", "T.restart-200.yade.gz": b"new",
                     "T.restart.pkl": b"\x80\x04...T.restart-200.yade.gz...", "T-before.npz": b"state",
                     "T-final.npz.tmp-77": b"half"})
    _job(camp, "b", {"T.restart.pkl": b"stale", "T.npz": b"final"})        # done: not carried
    _job(camp, "c", {"T-partial.npz": b"p"})                               # no checkpoint: nothing to carry
    _job(camp, "d", {"T.restart-5.yade.gz": b"x", "T.restart-9.yade.gz": b"y", "T.restart.pkl": b"names none"})
    dest = str(tmp_path / "carried")
    assert carry.save(camp, dest) == dict(saved=["a", "d"], unchanged=[], removed=[])
    man = carry.carried(dest)
    assert sorted(man["a"]["files"]) == ["T-before.npz", "T.restart-200.yade.gz", "T.restart.pkl"]
    assert man["a"]["step"] == 200 and man["a"]["params"] == {"seed": "1"} and man["a"]["description"] == "row-a"
    assert sorted(man["d"]["files"]) == ["T.restart-5.yade.gz", "T.restart-9.yade.gz", "T.restart.pkl"]
    assert carry.save(camp, dest) == dict(saved=[], unchanged=["a", "d"], removed=[])

    fresh = str(tmp_path / "fresh")   # another machine: no ledger yet
    assert carry.restore(dest, fresh) == dict(restored=["a", "d"], skipped=[])
    for jid in ("a", "d"):
        here = sorted(os.listdir(os.path.join(fresh, "states", jid)))
        assert here == sorted(man[jid]["files"])
    assert open(os.path.join(fresh, "states", "a", "T.restart-200.yade.gz"), "rb").read() == b"new"
    assert carry.restore(dest, fresh) == dict(restored=[], skipped=["a", "d"])   # the same step there already

    # a newer checkpoint replaces an older one; a job done in the target's ledger is left alone
    older = _campaign(tmp_path / "older", dict(a="running", d="done"))
    _job(older, "a", {"T.restart-100.yade.gz": b"old", "T.restart.pkl": b"T.restart-100.yade.gz"})
    assert carry.restore(dest, older) == dict(restored=["a"], skipped=["d"])
    assert sorted(os.listdir(os.path.join(older, "states", "a"))) == sorted(man["a"]["files"])

    # a carried file that changed is not restored, with a note naming it
    with open(os.path.join(dest, "d", "T.restart-9.yade.gz"), "wb") as fh:
        fh.write(b"z")
    notes = []
    assert carry.restore(dest, str(tmp_path / "third"), log=notes.append) == dict(restored=["a"], skipped=["d"])
    assert len(notes) == 1 and "T.restart-9.yade.gz" in notes[0] and "not used" in notes[0]

    # once a job is done, save drops its carried copy
    led = Ledger(camp)
    led.mark(["a"], "done")
    led.close()
    assert carry.save(camp, dest)["removed"] == ["a"] and sorted(carry.carried(dest)) == ["d"]
    with pytest.raises(GranpercError, match="not a campaign directory"):
        carry.save(str(tmp_path / "none"), dest)
