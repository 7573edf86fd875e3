"""Wall contacts, units, boxes and format detection of the readers of other programs' output (issue 32, items 2-4).

Real engines: the LIGGGHTS deck of tests/data/liggghts_walls (300 spheres, radii 4.5-5.5 mm, SI units, an open
box of five primitive ``fix wall/gran ... store_force yes`` planes) and the same deck with lengths x 128, both
run by Debian's LIGGGHTS (make_fixture.py); the LAMMPS deck of tests/data/lammps_walls (``fix wall/gran ...
contacts``, make_fixture.sh); a user's YADE script with ``utils.wall`` planes recorded by VTKRecorder. The counts
each engine reports itself (thermo lines of the logs, ``O.interactions``) are checked against the states.
"""

import filecmp
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import YADE, needs_yade
from granperc.io._readers import ReaderWarning
from granperc.errors import StateError
from granperc.io.formats import guess_format_why, read_state
from granperc.io.lammps import read_lammps
from granperc.io.liggghts import read_liggghts
from granperc.analysis.percolation import Percolation
from granperc.state import load_state

HERE = os.path.dirname(os.path.abspath(__file__))
LIG = os.path.join(HERE, "data", "liggghts_walls")
LMP = os.path.join(HERE, "data", "lammps_walls")
WALL_FIXES = ("floor", "xlo", "xhi", "ylo", "yhi")
WALL_FORCES = {"floor": "floor:z-", "xlo": "x-", "xhi": "x+", "ylo": "y-", "yhi": "y+"}
LMP_COLUMNS = {"id1": "c_pl[1]", "id2": "c_pl[2]", "fn": "c_pf[1]", "ftx": "c_pf[2]", "fty": "c_pf[3]",
               "ftz": "c_pf[4]"}
LMP_FIXES = {"floor": "floor:z-", "xwalls": "x"}


def lig(units):
    return [os.path.join(LIG, units, "atoms.dump"), os.path.join(LIG, units, "pairs.dump")]


def last_thermo(log, names):
    """The last thermo row of a LIGGGHTS/LAMMPS log as {column: value} (the engine's own numbers)."""
    lines = open(log).read().splitlines()
    head = [k for k, ln in enumerate(lines) if ln.split()[:1] == ["Step"]][-1]
    cols = lines[head].split()
    row = lines[head + 1].split()
    vals = dict(zip(cols, (float(v) for v in row)))
    return {n: vals[n] for n in names}


def granperc(*args):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "granperc.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=300)


def wall_args():
    return [a for w, s in WALL_FORCES.items() for a in ("--wall-force", f"{w}={s}")]


# ------------------------------------------------------------------ LIGGGHTS
def test_liggghts_wall_contacts_match_the_engine():
    st = read_state(lig("si"), "liggghts", wall_forces=WALL_FORCES, perc_axes="xyz")
    eng = last_thermo(os.path.join(LIG, "si", "log.liggghts"), ["Atoms", "npair"] + [f"n{w}" for w in WALL_FIXES])
    wf = st.meta["liggghts"]["wall_forces"]
    assert st.n_grains == eng["Atoms"] == 300
    for w in WALL_FIXES:
        assert wf[w]["contacts"] == eng[f"n{w}"], w          # 28, 27, 33, 31, 31 at the last step
    n_wall = sum(wf[w]["contacts"] for w in WALL_FIXES)
    assert n_wall == 150 and st.n_particles == 300 + n_wall
    n_pair = st.n_contacts - n_wall
    assert 2 * n_pair == eng["npair"] == 1240                  # compute contact/atom, summed: 2 x the pairs
    # Z counts the wall contacts: (2 pairs + wall contacts) / grains
    ci = st.contact_index()
    per_grain = np.bincount(ci[st.wall[ci] < 0], minlength=st.n_particles)[st.wall < 0]
    assert per_grain.mean() == pytest.approx((eng["npair"] + n_wall) / 300, abs=1e-12)
    # each wall contact: a virtual particle at the mirror image of the centre through the contact point, on the
    # plane, so the branch vector is the plane's normal (into the packing) and the normal force its component
    virt = st.wall[ci[:, 1]] >= 0
    b = st.pos[ci[virt, 1]] - st.pos[ci[virt, 0]]
    c = st.cpoint[virt]
    assert np.allclose(st.pos[ci[virt, 0]] + 0.5 * b, c, rtol=0, atol=1e-12)
    k_floor = [w.name for w in st.walls].index("floor")
    floor = st.wall[ci[virt, 1]] == k_floor
    assert np.all(b[floor, 2] < 0) and np.allclose(b[floor, :2], 0, atol=1e-12)
    # the raw stored force: fn along the normal, ft the rest, the plane from the least-overlapping contact
    raw = read_liggghts(*lig("si"), wall_forces=WALL_FORCES, perc_axes="xyz")
    plane = raw.meta["liggghts"]["wall_forces"]["floor"]["plane"]
    assert -2e-5 < plane <= 0.0                               # the floor is z = 0 (overlap of the softest contact)
    fixed = read_liggghts(*lig("si"), wall_forces=dict(WALL_FORCES, floor="floor:z-@0.0"), perc_axes="xyz")
    assert fixed.meta["liggghts"]["wall_forces"]["floor"]["plane"] == 0.0
    assert np.array_equal(fixed.fn, raw.fn) and np.allclose(fixed.cpoint[:, 2][fixed.cpoint[:, 2] < 1e-3], 0.0,
                                                             atol=2e-5)
    # percolation counts the walls: both axes x and y span from wall to wall, z from the floor to the surface
    p = Percolation().compute(st)
    assert all(np.isfinite(p.r_span[a]) for a in (0, 1, 2))
    # without the wall forces the same state has no wall contact at all, and says which columns it did not read
    with pytest.warns(ReaderWarning, match=r"columns f_force_floor\[1\.\.3\], f_force_xhi\[1\.\.3\], .* look like "
                                           r"wall contacts that were not read"):
        bare = read_liggghts(*lig("si"), perc_axes="z")
    assert bare.n_contacts == n_pair and not bare.walls


def test_liggghts_mesh_walls_wall_gran_local():
    """The SI deck with its box as one mesh: compute wall/gran/local's contacts, on the planes, counted as LIGGGHTS."""
    d = os.path.join(LIG, "mesh")
    files = [os.path.join(d, "atoms.dump"), os.path.join(d, "pairs.dump")]
    st = read_state(files, "liggghts", wall_dump=os.path.join(d, "walls.dump"), perc_axes="xyz")
    rows = int(open(os.path.join(d, "walls.dump")).read().splitlines()[3])     # LIGGGHTS's own count (ENTRIES)
    eng = last_thermo(os.path.join(d, "log.liggghts"), ["Atoms", "npair"])
    rec = st.meta["liggghts"]["wall_forces"]["wall/gran/local"]
    assert rec["contacts"] == rows == 149 and sum(rec["per_wall"].values()) == rows
    assert rec["per_wall"] == {"z-": 28, "x-": 26, "x+": 33, "y-": 31, "y+": 31}
    assert st.n_grains == eng["Atoms"] == 300 and 2 * (st.n_contacts - rows) == eng["npair"]
    L = st.meta["units"]["length_unit"]
    ci = st.contact_index()
    virt = st.wall[ci[:, 1]] >= 0
    plane = {"z-": (2, 0.0), "x-": (0, 0.0), "x+": (0, 0.06), "y-": (1, 0.0), "y+": (1, 0.06)}
    for k, w in enumerate(st.walls):             # every contact point on its plane (the mesh's), to rounding
        a, at = plane[w.name]
        sel = st.wall[ci[virt, 1]] == k
        assert np.allclose(st.cpoint[virt][sel, a] * L, at, rtol=0, atol=1e-15), w.name
    p = Percolation().compute(st)
    assert all(np.isfinite(p.r_span[a]) for a in (0, 1, 2))
    with pytest.raises(StateError, match="columns, the keywords"):
        read_state(files, "liggghts", wall_dump=os.path.join(d, "walls.dump"), wall_keywords=["pos", "id", "force"],
                   perc_axes="z")
    # one mesh given as one wall: the floor's and the sides' contacts then all belong to it
    one = read_state(files, "liggghts", wall_dump=os.path.join(d, "walls.dump"), wall_meshes={0: "box:z-"},
                     perc_axes="z")
    assert [w.name for w in one.walls] == ["box"]


def test_si_and_dp_units_give_the_same_r_span():
    """The SI deck and the same deck with every length x 128: one r_span per axis, to float rounding."""
    si = read_state(lig("si"), "liggghts", wall_forces=WALL_FORCES, perc_axes="xyz")
    dp = read_state(lig("dp"), "liggghts", wall_forces=WALL_FORCES, perc_axes="xyz")
    assert si.meta["units"]["length_unit"] == pytest.approx(0.0098233333, rel=1e-6)    # the mean diameter, m
    assert dp.meta["units"]["length_unit"] == pytest.approx(128 * si.meta["units"]["length_unit"], rel=1e-15)
    assert np.mean(2 * si.radius[si.wall < 0]) == pytest.approx(1.0, abs=1e-15)
    assert np.allclose(si.pos, dp.pos, rtol=0, atol=1e-13) and np.allclose(si.box_hi, dp.box_hi, atol=1e-13)
    # forces stay in the input's unit (N, and N x 128 in the scaled deck: mass and time kept)
    assert np.allclose(dp.fn, 128 * si.fn, rtol=1e-14, atol=0)
    r_si, r_dp = Percolation().compute(si).r_span, Percolation().compute(dp).r_span
    for a in (0, 1, 2):
        assert np.isfinite(r_si[a]) and abs(r_si[a] - r_dp[a]) <= 1e-12, (a, r_si[a], r_dp[a])
    # the floor-only axis z: bounded by the grains (free surface), not by the LIGGGHTS domain (z up to 0.3 m)
    assert si.meta["units"]["box_bounded_by_particles"] == ["z+"]
    g = si.wall < 0
    assert si.box_hi[2] == pytest.approx(np.max(si.pos[g, 2] + si.radius[g]), abs=1e-12)
    assert si.box_hi[2] < 10                                    # d_p; the domain top would be 30.5 d_p
    # in the input's lengths the 1-unit band is 1 m: the whole bed, refused (it gave r_span = 1.0 silently)
    with pytest.raises(StateError, match="covers the whole box"):
        read_state(lig("si"), "liggghts", wall_forces=WALL_FORCES, perc_axes="z", length_unit="input")
    # a given length unit: 1 cm
    cm = read_state(lig("si"), "liggghts", wall_forces=WALL_FORCES, perc_axes="z", length_unit=0.01)
    assert np.allclose(cm.pos, si.pos * si.meta["units"]["length_unit"] / 0.01, rtol=1e-14, atol=1e-13)


def test_liggghts_fixture_regenerates(tmp_path):
    if shutil.which("liggghts") is None:
        pytest.fail("liggghts not found: run `bash install.sh` first")
    subprocess.run([sys.executable, os.path.join(LIG, "make_fixture.py"), str(tmp_path)], check=True, timeout=300)
    assert filecmp.cmp(tmp_path / "box.stl", os.path.join(LIG, "box.stl"), shallow=False)
    for n in ("si", "dp", "mesh"):
        assert filecmp.cmp(tmp_path / f"in.pour-{n}", os.path.join(LIG, f"in.pour-{n}"), shallow=False), n
        for f in ("atoms.dump", "pairs.dump") + (("walls.dump",) if n == "mesh" else ()):
            assert filecmp.cmp(tmp_path / n / f, os.path.join(LIG, n, f), shallow=False), (n, f)
    # the scaled run is the SI run times powers of two, bit for bit (why the scale is 128, not 100)
    a, b = (read_liggghts(*lig(n), wall_forces=WALL_FORCES, perc_axes="xyz") for n in ("si", "dp"))
    assert np.array_equal(a.pos * 128, b.pos) and np.array_equal(a.fn * 128, b.fn)


def test_cli_guesses_liggghts_and_units(tmp_path):
    si, dp = tmp_path / "si.npz", tmp_path / "dp.npz"
    p = granperc("convert", *lig("si"), "-o", si, *wall_args(), "--perc-axes", "z", "--quiet")
    assert p.returncode == 0, p.stderr
    first = p.stdout.splitlines()[0]
    assert first.startswith("format liggghts (guessed: the contact dump ") and "c_cpgl[1..21]" in first
    assert "450 particles (300 grains), 770 contacts, 5 wall(s)" in p.stdout
    assert granperc("convert", *lig("dp"), "-o", dp, "--format", "liggghts", *wall_args(), "--perc-axes", "z",
                    "--quiet").returncode == 0
    r = [Percolation().compute(load_state(f)).r_span[2] for f in (si, dp)]
    assert abs(r[0] - r[1]) <= 1e-12 and 0.3 < r[0] < 0.95
    # analyze --format reads the same, with --boundary-width (d_p) and --length-unit
    out = tmp_path / "an"
    p = granperc("analyze", "--format", "liggghts", *lig("si"), *lig("dp"), *wall_args(), "--perc-axes", "z",
                 "--boundary-width", "1", "-o", out, "--no-clusters", "--quiet")
    assert p.returncode == 0, p.stderr
    rows = [ln.split(",") for ln in open(out / "rspan.csv").read().splitlines()[1:]]
    assert [float(x[2]) for x in rows] == pytest.approx([r[0], r[0]], abs=1e-12)
    p = granperc("analyze", "--format", "liggghts", *lig("si"), *wall_args(), "--perc-axes", "z",
                 "--length-unit", "input", "-o", tmp_path / "an2", "--no-clusters", "--quiet")
    assert p.returncode == 2 and "covers the whole box" in p.stderr and "(length units)" in p.stderr
    # a wide band: warned about (share of the grains), the state still read
    p = granperc("convert", *lig("si"), "-o", tmp_path / "w.npz", *wall_args(), "--perc-axes", "z",
                 "--boundary-width", "3", "--quiet")
    assert p.returncode == 0 and re.search(r"warning: .*boundary z\+: its band of width 3 .* holds \d+% of the "
                                           r"grains", p.stderr), p.stderr
    # without wall forces, the 1 m LIGGGHTS domain and no floor: one line, exit 2
    p = granperc("convert", *lig("si"), "-o", tmp_path / "x.npz", "--perc-axes", "z", "--length-unit", "input")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "overlap" in p.stderr
    # --box (input units): the z+ side given, so not bounded by the particles
    p = granperc("convert", *lig("si"), "-o", tmp_path / "b.npz", *wall_args(), "--perc-axes", "z",
                 "--box=-,-,-,-,-,0.07", "--quiet")
    assert p.returncode == 0, p.stderr
    b = load_state(tmp_path / "b.npz")
    assert b.box_hi[2] == pytest.approx(0.07 / b.meta["units"]["length_unit"], rel=1e-14)
    assert b.meta["units"]["box_bounded_by_particles"] == []
    m = os.path.join(LIG, "mesh")
    p = granperc("analyze", "--format", "liggghts", os.path.join(m, "atoms.dump"), os.path.join(m, "pairs.dump"),
                 "--wall-dump", os.path.join(m, "walls.dump"), "--perc-axes", "z", "-o", tmp_path / "am",
                 "--no-clusters", "--quiet")
    assert p.returncode == 0, p.stderr
    assert 0.3 < float(open(tmp_path / "am" / "rspan.csv").read().splitlines()[1].split(",")[2]) < 0.95
    p = granperc("convert", *lig("si"), "-o", tmp_path / "c.npz", "--box", "1,2,3", "--quiet")
    assert p.returncode == 2 and "expected six values" in p.stderr
    # the same dumps read as LAMMPS: the error says they look like LIGGGHTS's
    p = granperc("convert", *lig("si"), "-o", tmp_path / "l.npz", "--format", "lammps", "--perc-axes", "z")
    assert p.returncode == 2 and "patom1" in p.stderr and "--format liggghts" in p.stderr
    assert guess_format_why([os.path.join(HERE, "data", "liggghts", "atoms.dump"),
                             os.path.join(HERE, "data", "liggghts", "pairs.dump")])[0] == "liggghts"


def test_far_particle_refused_or_warned(tmp_path):
    atoms, pairs = lig("si")
    text = open(atoms).read().splitlines()
    head = [k for k, ln in enumerate(text) if ln.startswith("ITEM: ATOMS")][0]
    st = read_liggghts(atoms, pairs, perc_axes="z")
    in_contact = set(st.contacts.reshape(-1).tolist())
    rows = text[head + 1:]
    ids = [int(r.split()[0]) for r in rows]
    k = next(q for q, i in enumerate(ids) if i in in_contact)
    bad = rows[k].split()
    bad[2] = "1e6"                                     # a typo in the dump: x = 1e6 m, the particle keeps contacts
    bad_text = text[:head + 1] + rows[:k] + [" ".join(bad)] + rows[k + 1:]
    # the box of a LIGGGHTS dump holds its atoms: widen it so the typo passes the dump's own box
    (tmp_path / "a.dump").write_text("\n".join(bad_text).replace("-0.002 0.062\n-0.002 0.062",
                                                                 "-0.002 2000000\n-0.002 0.062", 1) + "\n")
    with pytest.raises(StateError, match=rf"particle id {ids[k]} at .* is in a contact but .* d_p from every other"):
        read_state([tmp_path / "a.dump", pairs], "liggghts", perc_axes="z")
    # far without contacts: a warning naming it
    far = rows[-1].split()
    far[2], far[3], far[4] = "0.03", "0.03", "0.25"
    lone = int(far[0])
    keep = [ln for ln in open(pairs).read().splitlines()]
    ph = [q for q, ln in enumerate(keep) if ln.startswith("ITEM: ENTRIES")][0]
    body = [ln for ln in keep[ph + 1:] if lone not in (int(float(ln.split()[6])), int(float(ln.split()[7])))]
    keep[3] = str(len(body))
    (tmp_path / "p.dump").write_text("\n".join(keep[:ph + 1] + body) + "\n")
    (tmp_path / "a2.dump").write_text("\n".join(text[:head + 1] + rows[:-1] + [" ".join(far)]) + "\n")
    with pytest.warns(ReaderWarning, match=rf"1 particle\(s\) without contacts more than 3 d_p from every other "
                                           rf"particle \(first: id {lone} "):
        read_state([tmp_path / "a2.dump", tmp_path / "p.dump"], "liggghts", perc_axes="xy")


# ------------------------------------------------------------------ LAMMPS
def test_lammps_wall_fix_contacts_match_the_engine(tmp_path):
    if shutil.which("lmp") is None:
        pytest.fail("lmp (LAMMPS) not found: run `bash install.sh` first")
    subprocess.run(["sh", os.path.join(LMP, "make_fixture.sh"), str(tmp_path)], check=True, timeout=300)
    for f in ("atoms.dump", "pairs.dump"):
        assert filecmp.cmp(tmp_path / f, os.path.join(LMP, f), shallow=False), f
    files = [os.path.join(LMP, "atoms.dump"), os.path.join(LMP, "pairs.dump")]
    st = read_state(files, "lammps", wall_fixes=LMP_FIXES, columns=LMP_COLUMNS, perc_axes="xz")
    eng = last_thermo(os.path.join(LMP, "log.lammps"), ["Atoms", "c_ncont", "c_nfloor", "c_nxw"])
    info = st.meta["lammps"]["wall_fixes"]
    assert st.n_grains == eng["Atoms"] == 304
    assert info["floor"]["contacts"] == eng["c_nfloor"] == 29 and info["xwalls"]["contacts"] == eng["c_nxw"] == 69
    n_wall = 29 + 69
    assert 2 * (st.n_contacts - n_wall) == eng["c_ncont"] == 1638
    names = [w.name for w in st.walls]
    assert names == ["floor", "x-", "x+"]
    ci = st.contact_index()
    virt = st.wall[ci[:, 1]] >= 0
    # the contact point is LAMMPS's own (f_ID[5..7]): on the plane, halfway to the virtual particle
    k_xp = names.index("x+")
    on_xp = st.wall[ci[virt, 1]] == k_xp
    assert np.allclose(st.cpoint[virt][on_xp, 0], 6.0 / st.meta["units"]["length_unit"], rtol=1e-14)
    assert np.allclose(st.pos[ci[virt, 0]] + 0.5 * (st.pos[ci[virt, 1]] - st.pos[ci[virt, 0]]), st.cpoint[virt],
                       atol=1e-12)
    per_grain = np.bincount(ci[st.wall[ci] < 0], minlength=st.n_particles)[st.wall < 0]
    assert per_grain.mean() == pytest.approx((eng["c_ncont"] + n_wall) / 304, abs=1e-12)
    p = Percolation().compute(st)
    assert np.isfinite(p.r_span[0]) and np.isfinite(p.r_span[2])
    # without the wall fixes the x axis has no wall and z no floor (and the unread columns are named)
    with pytest.warns(ReaderWarning, match=r"f_floor\[1\.\.7\], f_xwalls\[1\.\.7\] look like wall contacts"):
        with pytest.raises(StateError, match="no axis has walls on both sides"):
            read_lammps(*files, columns=LMP_COLUMNS)
    # a one-sided spec that the contacts contradict
    with pytest.raises(StateError, match="touches it on the other side"):
        read_lammps(*files, columns=LMP_COLUMNS, wall_fixes={"floor": "z-", "xwalls": "x-"}, perc_axes="z")
    p = granperc("convert", *files, "-o", tmp_path / "l.npz", "--format", "lammps", "--perc-axes", "xz", "--quiet",
                 "--contact-columns", ",".join(f"{k}={v}" for k, v in LMP_COLUMNS.items()),
                 "--wall-fix", "floor=floor:z-", "--wall-fix", "xwalls=x")
    assert p.returncode == 0, p.stderr
    assert load_state(tmp_path / "l.npz").n_contacts == st.n_contacts


# ------------------------------------------------------------------ YADE VTK
YADE_SCRIPT = '''
import random, sys
from yade import O, utils, VTKRecorder, PyRunner
from yade.wrapper import (FrictMat, ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb, Bo1_Wall_Aabb,
                          InteractionLoop, Ig2_Sphere_Sphere_ScGeom, Ig2_Wall_Sphere_ScGeom,
                          Ip2_FrictMat_FrictMat_FrictPhys, Law2_ScGeom_FrictPhys_CundallStrack, NewtonIntegrator,
                          Sphere)
out = sys.argv[1]
random.seed(3)
O.materials.append(FrictMat(young=1e6, poisson=0.3, frictionAngle=0.5, density=2600))
O.bodies.append([utils.wall(0.0, axis=2, sense=1), utils.wall(0.0, axis=0, sense=1),
                 utils.wall(0.04, axis=0, sense=-1), utils.wall(0.0, axis=1, sense=1),
                 utils.wall(0.04, axis=1, sense=-1)])
for k in range(4):
    for i in range(4):
        for j in range(4):
            O.bodies.append(utils.sphere((0.005 + 0.01 * i, 0.005 + 0.01 * j, 0.006 + 0.011 * k),
                                         0.0045 + 0.001 * random.random()))
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Wall_Aabb()]),
             InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom()],
                             [Ip2_FrictMat_FrictMat_FrictPhys()], [Law2_ScGeom_FrictPhys_CundallStrack()]),
             NewtonIntegrator(gravity=(0, 0, -9.81), damping=0.4)]
O.dt = 0.5 * utils.PWaveTimeStep()
O.run(4000, True)


def count():
    ss = sw = 0
    for I in O.interactions:
        if I.isReal:
            a, b = O.bodies[I.id1], O.bodies[I.id2]
            if isinstance(a.shape, Sphere) and isinstance(b.shape, Sphere):
                ss += 1
            else:
                sw += 1
    print(f"walls_scene: sphere-sphere {ss} sphere-wall {sw}", flush=True)


O.engines = O.engines + [PyRunner(command="count()", iterPeriod=1),
                         VTKRecorder(fileName=out + "/w-", recorders=["spheres", "intr", "ids"], iterPeriod=1)]
O.run(1, True)
'''


@needs_yade
def test_yade_vtk_plane_walls_named_not_dropped_silently(tmp_path):
    script = tmp_path / "walls_scene.py"
    script.write_text(YADE_SCRIPT)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.run([YADE, "-n", "-x", "-j1", str(script), str(tmp_path)], cwd=str(tmp_path), env=env,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300)
    m = re.search(r"walls_scene: sphere-sphere (\d+) sphere-wall (\d+)", p.stdout)
    assert m, p.stdout[-3000:]
    n_ss, n_sw = int(m.group(1)), int(m.group(2))
    assert n_sw > 20                                  # the walls carry the bed
    vtu = next(tmp_path.glob("w-spheres.*.vtu"))
    vtp = next(f for f in tmp_path.glob("w-intrs.*.vtp") if "_" not in f.name.split("intrs")[1])
    with pytest.warns(ReaderWarning, match=r"5 bodies of the scene are neither spheres of .* nor clumps \(place 0 "
                                           r"at .*\): Walls, Facets or Boxes"):
        st = read_state([vtu, vtp], perc_axes="z")
    assert st.n_contacts == n_ss and st.meta["yade_vtk"]["non_sphere_bodies"] == 5
    assert st.meta["yade_vtk"]["non_sphere_places"] == [0, 1, 2, 3, 4]
    p = granperc("convert", vtu, vtp, "-o", tmp_path / "y.npz", "--perc-axes", "z", "--quiet")
    assert p.returncode == 0 and "warning:" in p.stderr and "5 bodies of the scene" in p.stderr
    assert p.stdout.startswith("format yade-vtk (guessed: a .vtu and a .vtp file")


VTU = """<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">
  <UnstructuredGrid><Piece NumberOfPoints="{n}" NumberOfCells="0">
    <PointData><DataArray type="Float64" Name="radii" format="ascii">{radii}</DataArray>
      <DataArray type="Int32" Name="clumpId" format="ascii">{clump}</DataArray></PointData>
    <Points><DataArray type="Float32" NumberOfComponents="3" format="ascii">{points}</DataArray></Points>
  </Piece></UnstructuredGrid></VTKFile>
"""
VTP = """<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">
  <PolyData><Piece NumberOfPoints="{n}" NumberOfLines="{m}">
    <CellData><DataArray type="Float64" Name="forceN" format="ascii">{fn}</DataArray></CellData>
    <Points><DataArray type="Float32" NumberOfComponents="3" format="ascii">{points}</DataArray></Points>
    <Lines><DataArray type="Int64" Name="connectivity" format="ascii">{conn}</DataArray>
      <DataArray type="Int64" Name="offsets" format="ascii">{offs}</DataArray></Lines>
  </Piece></PolyData></VTKFile>
"""


def test_yade_vtk_floor_only_axis_bounded_by_the_spheres(tmp_path, recwarn):
    """A column of 3 grains on a floor of 2 wall spheres (a clump, place 5): the box's top is the grains', not the floor's."""
    spheres = [(0, 0, 0), (1, 0, 0), (0.5, 0.9, 0), (0.5, 1.9, 0), (0.5, 2.9, 0)]
    places = spheres + [(0.5, 0, 0)]                       # place 5: the floor clump's own body
    lines = [(0, 2), (1, 2), (2, 3), (3, 4)]
    s, i = tmp_path / "f-spheres.1.vtu", tmp_path / "f-intrs.1.vtp"
    s.write_text(VTU.format(n=5, radii="0.5 0.5 0.5 0.5 0.5", clump="5 5 -1 -1 -1",
                            points=" ".join(str(v) for p in spheres for v in p)))
    i.write_text(VTP.format(n=6, m=4, fn="1 1 1 1", points=" ".join(str(v) for p in places for v in p),
                            conn=" ".join(str(v) for ln in lines for v in ln), offs="2 4 6 8"))
    st = read_state([s, i], wall_types={5: "floor:y-"}, perc_axes="y", length_unit="input")
    assert not [w for w in recwarn if "of the scene" in str(w.message)]              # the clump is no plane wall
    assert st.box_lo[1] == -0.5 and st.box_hi[1] == pytest.approx(3.4, abs=1e-6)   # was [-0.5, 0.5]
    assert st.meta["yade_vtk"]["non_sphere_bodies"] == 0
    from granperc.io.yade_vtk import read_yade_vtk

    raw = read_yade_vtk(s, i, wall_types={5: "floor:y-"}, perc_axes="y")               # the reader's own box, too
    assert raw.box_hi[1] == pytest.approx(3.4, abs=1e-6)
    p = Percolation().compute(st)
    assert np.isfinite(p.r_span[1])                                                # floor to the free surface
