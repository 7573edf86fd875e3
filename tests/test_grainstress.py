"""Per-grain Love-Weber stress (granperc.analysis.grainstress.GrainStress) against hand-computed cases,
a plain-loop reference, and the identity sum_p V_p sigma_p = V sigma of ContactStress."""

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from granperc import State, Wall
from granperc.analysis._compute import NotComputedError
from granperc.errors import UndefinedError
from granperc.analysis.grainstress import GrainStress, grain_volume
from granperc.analysis.stress import ContactStress
from granperc.generators.synthetic import jammed_packing

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def loop_stress(st):
    """Reference: sigma^p = -(1/V_p) sum_c (x_c - x_p) (x) f_c,p with one Python iteration per contact end."""
    dim = st.dim
    row = {int(i): k for k, i in enumerate(st.ids)}
    size = st.box_hi - st.box_lo
    out = np.zeros((st.n_particles, dim, dim))

    def mi(v):
        v = np.array(v, dtype=float)
        for ax in range(3):
            if st.periodic[ax]:
                v[ax] -= size[ax] * round(v[ax] / size[ax])
        return v

    for k in range(st.n_contacts):
        i, j = row[int(st.contacts[k, 0])], row[int(st.contacts[k, 1])]
        if st.wall[i] >= 0 and st.wall[j] >= 0:
            continue
        if st.fn[k] == 0 and not np.any(st.ft[k]):
            continue
        l = mi(st.pos[j] - st.pos[i])
        n = l / np.linalg.norm(l)
        f_i = -st.fn[k] * n + st.ft[k]
        for p, f in ((i, f_i), (j, -f_i)):
            if st.wall[p] >= 0:
                continue
            arm = mi(st.cpoint[k] - st.pos[p])
            for a in range(dim):
                for b in range(dim):
                    out[p, a, b] -= arm[a] * f[b]
    vol = np.where(np.full(st.n_particles, dim == 2), math.pi * st.radius ** 2, 4 / 3 * math.pi * st.radius ** 3)
    out /= vol[:, None, None]
    out[st.wall >= 0] = np.nan
    return out


def with_friction(st, seed, scale=0.3):
    """The state with random tangential forces |ft| ~ scale fn, in the contact plane (2D: the in-plane tangent)."""
    rng = np.random.default_rng(seed)
    l = st.branch_vectors()
    n = l / np.linalg.norm(l, axis=1)[:, None]
    if st.dim == 2:
        t = np.column_stack([-n[:, 1], n[:, 0], np.zeros(len(n))])
    else:
        t = np.cross(n, rng.normal(size=n.shape))
        t /= np.linalg.norm(t, axis=1)[:, None]
    st.ft = (scale * st.fn * rng.uniform(-1, 1, len(n)))[:, None] * t
    return st


def test_grain_between_two_walls_2d_and_3d():
    # a grain of radius R squeezed by two wall spheres along a direction e with force F:
    # sigma = (2 R F / V) e e, V = pi R^2 (2D) or 4/3 pi R^3 (3D)
    R, F = 0.6, 2.5
    e = np.array([math.cos(0.4), math.sin(0.4), 0.0])
    for dim, vol in ((2, math.pi * R ** 2), (3, 4 / 3 * math.pi * R ** 3)):
        c = np.array([5.0, 5.0, 0.0 if dim == 2 else 5.0])
        pos = np.array([c - (R + 0.5) * e, c, c + (R + 0.5) * e])
        st = State.from_arrays(pos, [0.5, R, 0.5], [[0, 1], [1, 2]], [F, F], dim=dim, wall=[0, -1, 1],
                               cpoint=[c - R * e, c + R * e],  # on the grain's surface (default: midpoints)
                               walls=[Wall("a", 1, -1), Wall("b", 1, 1)], box_lo=[0, 0, 0], box_hi=[10, 10, 10],
                               perc_axes=(1,))
        gs = GrainStress().compute(st)
        expect = 2 * R * F / vol * np.outer(e[:dim], e[:dim])
        assert gs.tensor[1] == pytest.approx(expect, abs=1e-12)
        assert gs.major[1] == pytest.approx(2 * R * F / vol)
        assert gs.principal[1, 1:] == pytest.approx(np.zeros(dim - 1), abs=1e-12)
        assert gs.major_direction[1] == pytest.approx(e[:dim])  # sign: first component positive
        assert gs.pressure[1] == pytest.approx(2 * R * F / vol / dim)
        assert np.all(np.isnan(gs.tensor[[0, 2]])) and np.all(np.isnan(gs.principal[[0, 2]]))
        assert gs.volume[1] == pytest.approx(vol)
        assert list(gs.n_loaded) == [0, 2, 0]  # counted on grains only


def test_tangential_force_makes_the_tensor_asymmetric():
    # grain at the origin, one contact at +x (arm R e_x) whose force on the grain is -fn e_x + t e_y,
    # balanced by a wall at -x pushing +fn e_x: sigma_xx = 2 R fn / V, sigma_xy = -R t / V, sigma_yx = 0
    R, fn, t = 0.5, 2.0, 0.7
    st = State.from_arrays([[0, 0], [1, 0], [-1, 0]], [R, R, R], [[0, 1], [2, 0]], [fn, fn],
                           ft=[[t, 0, 0], [0, 0, 0]], dim=2, wall=[-1, 0, 1],
                           walls=[Wall("x+", 0, 1), Wall("x-", 0, -1)], box_lo=[-3, -3, -1], box_hi=[3, 3, 1],
                           perc_axes=(0,))
    st.ft[0] = [0, t, 0]
    gs = GrainStress().compute(st)
    V = math.pi * R ** 2
    assert gs.tensor[0] == pytest.approx(np.array([[2 * R * fn / V, -R * t / V], [0.0, 0.0]]), abs=1e-12)
    # principal values of the symmetric part [[a, c], [c, 0]]: a/2 +- sqrt(a^2/4 + c^2)
    a, c = 2 * R * fn / V, -R * t / (2 * V)
    assert gs.principal[0] == pytest.approx([a / 2 + math.hypot(a / 2, c), a / 2 - math.hypot(a / 2, c)])


def test_square_lattice_interior_is_isotropic():
    n, f = 4, 1.5
    ij = np.array([(i, j) for j in range(n) for i in range(n)])
    idx = ij[:, 1] * n + ij[:, 0]
    right = ((ij[:, 0] + 1) % n) + ij[:, 1] * n
    up = ij[:, 0] + ((ij[:, 1] + 1) % n) * n
    inner = ij[:, 1] < n - 1
    contacts = np.vstack([np.column_stack([idx, right]), np.column_stack([idx[inner], up[inner]])])
    st = State.from_arrays(ij + 0.5, np.full(n * n, 0.5), contacts, np.full(len(contacts), f), dim=2,
                           box_lo=[0, 0, -0.5], box_hi=[n, n, 0.5], periodic=(True, False, False), perc_axes=(1,))
    gs = GrainStress().compute(st)
    s = 2 * 0.5 * f / (math.pi * 0.25)  # two contacts of arm 1/2 and force f per axis over pi R^2
    interior = (ij[:, 1] > 0) & (ij[:, 1] < n - 1)
    assert gs.tensor[interior] == pytest.approx(np.broadcast_to(s * np.eye(2), (interior.sum(), 2, 2)), abs=1e-12)
    edge = ij[:, 1] == 0  # one vertical contact: sigma_yy = s / 2
    assert gs.tensor[edge][:, 1, 1] == pytest.approx(np.full(edge.sum(), s / 2))
    assert gs.total() == pytest.approx(ContactStress().compute(st).tensor * 16.0)


@pytest.mark.parametrize("dim,n,seed", [(2, 150, 1), (2, 120, 2), (3, 120, 3)])
def test_matches_the_loop_reference_and_the_contact_stress(dim, n, seed):
    st = with_friction(jammed_packing(n, dim=dim, seed=seed), seed)
    gs = GrainStress().compute(st)
    ref = loop_stress(st)
    g = st.wall < 0
    scale = float(np.nanmax(np.abs(ref)))
    assert np.abs(gs.tensor[g] - ref[g]).max() <= 1e-12 * scale
    assert np.all(np.isnan(gs.tensor[~g]))
    cs = ContactStress().compute(st)
    # sum over grains of V_p sigma_p = V sigma (the two ends of a grain-grain contact give its branch form;
    # the wall contacts enter both with the contact point)
    assert np.abs(gs.total() - cs.tensor * cs.volume).max() <= 1e-10 * np.abs(cs.tensor * cs.volume).max()
    # principal values and directions: sym v = s v, orthonormal, decreasing
    sym = 0.5 * (gs.tensor[g] + np.swapaxes(gs.tensor[g], 1, 2))
    for k in range(dim):
        v, s = gs.directions[g][:, k], gs.principal[g][:, k]
        assert np.abs(np.einsum("pij,pj->pi", sym, v) - s[:, None] * v).max() <= 1e-9 * scale
    assert np.all(np.diff(gs.principal[g], axis=1) <= 1e-12 * scale)
    assert np.einsum("pki,pli->pkl", gs.directions[g], gs.directions[g]) == pytest.approx(
        np.broadcast_to(np.eye(dim), (g.sum(), dim, dim)), abs=1e-12)


def test_identity_across_a_periodic_boundary():
    # a 3-grain periodic ring along x (period 3); the contact across the boundary has its point stored
    # unwrapped, outside the box (x = 3): the arms are minimum images
    st = State.from_arrays([[0.5, 1.0], [1.5, 1.0], [2.5, 1.0]], [0.5] * 3, [[0, 1], [1, 2], [2, 0]],
                           [1.0, 2.0, 3.0], dim=2, cpoint=[[1.0, 1.0, 0], [2.0, 1.0, 0], [3.0, 1.0, 0]],
                           box_lo=[0, 0, -0.5], box_hi=[3, 2, 0.5], periodic=(True, False, False), perc_axes=(1,))
    gs = GrainStress().compute(st)
    V = math.pi * 0.25
    assert gs.tensor[:, 0, 0] == pytest.approx([0.5 * 4 / V, 0.5 * 3 / V, 0.5 * 5 / V])
    assert gs.tensor[:, 1, 1] == pytest.approx([0, 0, 0], abs=1e-12)
    cs = ContactStress().compute(st)
    assert gs.total() == pytest.approx(cs.tensor * cs.volume)


def test_fields_and_volume():
    st = jammed_packing(60, dim=3, seed=4)
    gs = GrainStress().compute(st)
    f = gs.fields()
    assert list(f) == ["s_xx", "s_xy", "s_xz", "s_yy", "s_yz", "s_zz", "s1", "s2", "s3", "s_dir_x", "s_dir_y",
                       "s_dir_z", "s_p"]
    g = st.wall < 0
    assert f["s1"][g] == pytest.approx(gs.major[g])
    assert (f["s1"] + f["s2"] + f["s3"])[g] == pytest.approx(3 * f["s_p"][g])
    assert grain_volume([1.0], 2)[0] == pytest.approx(math.pi)
    assert grain_volume([1.0], 3)[0] == pytest.approx(4 * math.pi / 3)


def test_errors():
    with pytest.raises(NotComputedError, match="GrainStress.major: call compute"):
        GrainStress().major
    walls_only = State.from_arrays([[0.5, 0.5]], [0.5], np.zeros((0, 2)), [], wall=[0], walls=[Wall("y-", 1, -1)],
                                   dim=2, box_lo=[0, 0, -0.5], box_hi=[1, 1, 0.5], periodic=(True, False, False),
                                   perc_axes=(1,))
    with pytest.raises(UndefinedError, match="no grains"):
        GrainStress().compute(walls_only)
    st = State.from_arrays([[0.5, 0.5], [0.5, 0.5]], [0.5, 0.5], [[0, 1]], [1.0], dim=2, box_lo=[0, 0, -0.5],
                           box_hi=[2, 2, 0.5], periodic=(True, False, False), perc_axes=(1,), validate=False)
    with pytest.raises(UndefinedError, match="coincident"):
        GrainStress().compute(st)


def test_grainstress_and_forcechains_import_and_compute_without_numba():
    code = textwrap.dedent("""
        import sys
        sys.modules["numba"] = None  # import numba now fails
        import numpy as np
        from granperc import State
        from granperc.analysis.grainstress import GrainStress
        from granperc.analysis.forcechains import ForceChains
        pos = [[0.5, 0.5 + k] for k in range(4)] + [[3.5, 0.5], [3.5, 2.5], [3.5, 4.5], [4.5, 1.5]]
        st = State.from_arrays(pos, [0.5] * 8, [[0, 1], [1, 2], [2, 3]], [1.0, 1.0, 1.0], dim=2,
                               box_lo=[0, 0, -0.5], box_hi=[5, 5, 0.5], perc_axes=(1,))
        fc = ForceChains().compute(st)
        print("CHAINS", [c.tolist() for c in fc.chains], GrainStress().compute(st).major[1])
        assert not any(m.split(".")[0] in ("numba", "llvmlite") and sys.modules[m] is not None for m in sys.modules)
    """)
    env = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # grains 1 and 2 carry two unit forces along y (s1 = 2 R F / (pi R^2) = 4/pi), grains 0 and 3 one (2/pi);
    # the mean over the eight grains (four unloaded) is 12/(8 pi) < 2/pi: all four qualify, one chain
    assert "CHAINS [[0, 1, 2, 3]]" in proc.stdout
