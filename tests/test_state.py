"""Saved states: round trip, derived quantities and every malformed input of SPEC section 3."""

import json
import zipfile

import numpy as np
import pytest

from granperc import State, StateError, Wall, load_state, coerce_state
from granperc.state import FORMAT_VERSION


def chain_state(periodic_x=False, **kw):
    """Three grains along x between two wall particles; box 10 wide."""
    pos = [[-1.0, 0], [0.0, 0], [1.0, 0], [2.0, 0], [3.0, 0]]
    wall = [0, -1, -1, -1, 1]
    args = dict(
        pos=pos, radius=[0.5] * 5, contacts=[[10, 11], [11, 12], [12, 13], [13, 14]],
        fn=[1.0, 2.0, 3.0, 4.0], ids=[10, 11, 12, 13, 14], wall=wall,
        walls=[Wall("x-", 0, -1), Wall("x+", 0, 1)], dim=2,
        box_lo=[-1.5, -5, -1], box_hi=[3.5, 5, 1], perc_axes=[0],
        meta={"scene": "test", "params": {"L": 5}},
    )
    args.update(kw)
    return State.from_arrays(**args)


def test_round_trip_keeps_every_field(tmp_path):
    st = chain_state(dfn=[0.1, -0.2, 0.3, 0.0], force=np.arange(15.0).reshape(5, 3))
    path = st.save(tmp_path / "s")
    assert path.endswith(".npz")
    back = load_state(path)
    for name in ("ids", "pos", "radius", "mass", "wall", "contacts", "fn", "ft", "cpoint",
                 "box_lo", "box_hi", "periodic", "gravity", "dfn", "force"):
        np.testing.assert_array_equal(getattr(back, name), getattr(st, name), err_msg=name)
    assert back.walls == st.walls and back.dim == 2 and back.perc_axes == (0,)
    assert back.meta["scene"] == "test" and back.meta["params"] == {"L": 5}
    assert "granperc_version" in back.meta
    assert coerce_state(path).n_contacts == 4


def test_defaults_mass_and_contact_point():
    st = chain_state()
    # SPEC: mass of a grain of diameter d is d^3 -> d = 1 gives 1
    np.testing.assert_allclose(st.mass, 1.0)
    np.testing.assert_allclose(st.cpoint[:, 0], [-0.5, 0.5, 1.5, 2.5])
    assert st.n_grains == 3 and st.n_particles == 5


def test_minimum_image_across_periodic_boundary():
    # two grains at x = 0.4 and x = 9.6 in a periodic box of 10: branch vector -0.8, not +9.2
    st = State.from_arrays(pos=[[0.4, 0], [9.6, 0]], radius=[0.5, 0.5], contacts=[[0, 1]], fn=[1],
                           dim=2, box_lo=[0, 0, -1], box_hi=[10, 10, 1], periodic=[True, False, False],
                           perc_axes=[1])
    np.testing.assert_allclose(st.branch_vectors()[0], [-0.8, 0, 0], atol=1e-12)
    np.testing.assert_allclose(st.cpoint[0, 0], 0.0, atol=1e-12)


def test_empty_contact_list_is_valid(tmp_path):
    st = chain_state(contacts=np.zeros((0, 2), int), fn=[])
    back = load_state(st.save(tmp_path / "empty.npz"))
    assert back.n_contacts == 0 and back.ft.shape == (0, 3)


@pytest.mark.parametrize("change, message", [
    (dict(pos=[[0, 0], [1, 0], [np.nan, 0], [2, 0], [3, 0]]), "pos: non-finite"),
    (dict(radius=[0.5, 0.5, -0.5, 0.5, 0.5]), "radius: must be > 0"),
    (dict(contacts=[[10, 11], [11, 99]], fn=[1, 1]), "do not exist"),
    (dict(contacts=[[10, 11], [11, 11]], fn=[1, 1]), "in contact with itself"),
    (dict(contacts=[[10, 11], [11, 10]], fn=[1, 1]), "listed twice"),
    (dict(fn=[1, 2, 3]), "fn: expected shape (4,)"),
    (dict(wall=[0, -1, -1, -1, 5]), "wall: indices"),
    (dict(perc_axes=[2]), "perc_axes"),
    (dict(periodic=[True, False, False]), "bounds periodic axis x"),
    (dict(dim=4), "dim"),
    (dict(ids=[1, 1, 2, 3, 4]), "not unique"),
    (dict(fn=[1, np.inf, 1, 1]), "fn: non-finite"),
])
def test_malformed_states_name_the_problem(change, message):
    with pytest.raises(StateError) as exc:
        chain_state(**change)
    assert message in str(exc.value)


def test_coincident_particles_rejected():
    with pytest.raises(StateError, match="coincident particles: ids 11 and 12"):
        chain_state(pos=[[-1.0, 0], [0.0, 0], [0.0, 0], [2.0, 0], [3.0, 0]],
                    contacts=[[10, 11], [11, 12]], fn=[1, 1])


def test_2d_state_must_be_planar():
    with pytest.raises(StateError, match="one z plane"):
        chain_state(pos=[[-1.0, 0, 0], [0.0, 0, 0.3], [1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0]])


def _rewrite(path, out, **changes):
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    np.savez(out, **arrays)
    return out


def test_file_level_errors(tmp_path):
    good = chain_state().save(tmp_path / "good.npz")
    with pytest.raises(StateError, match="no such file"):
        load_state(tmp_path / "missing.npz")
    (tmp_path / "garbage.npz").write_bytes(b"not a zip at all")
    with pytest.raises(StateError, match="not a granperc state file"):
        load_state(tmp_path / "garbage.npz")
    with pytest.raises(StateError, match="unknown state format version 99"):
        load_state(_rewrite(good, tmp_path / "v99.npz", format_version=np.array(99)))
    with pytest.raises(StateError, match="missing field"):
        load_state(_rewrite(good, tmp_path / "nofn.npz", fn=None))
    with pytest.raises(StateError, match="not a granperc state file"):
        load_state(_rewrite(good, tmp_path / "other.npz", format=np.array("something-else")))
    with pytest.raises(StateError, match="NaN|non-finite"):
        pos = np.zeros((5, 3)); pos[:, 0] = np.arange(5); pos[3, 1] = np.nan
        load_state(_rewrite(good, tmp_path / "nan.npz", pos=pos))
    with pytest.raises(StateError, match="meta_json"):
        load_state(_rewrite(good, tmp_path / "badjson.npz", meta_json=np.array("{not json")))
    # the error names the file
    with pytest.raises(StateError, match="nofn.npz"):
        load_state(tmp_path / "nofn.npz")


def test_no_pickle_in_files(tmp_path):
    path = chain_state().save(tmp_path / "s.npz")
    with zipfile.ZipFile(path) as z:
        assert "meta_json.npy" in z.namelist()
    with np.load(path, allow_pickle=False) as d:
        assert json.loads(str(d["meta_json"]))["scene"] == "test"
        assert int(d["format_version"]) == FORMAT_VERSION


def test_coerce_rejects_other_types():
    with pytest.raises(TypeError, match="expected a granperc State"):
        coerce_state(42)
