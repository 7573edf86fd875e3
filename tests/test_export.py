"""granperc.export: the tables against the definitions, and every format read back by its real consumer.

* The per-contact thresholds, spanning flags and cluster ids are checked
  against a brute-force recomputation on an r grid (pure-Python BFS on G(r)
  for wall-to-wall paths, python-igraph weak components for the clusters),
  and on a hand-made chain whose answer is known.
* .vtp / .pvd: read by VTK's XML reader (the one ParaView uses; the .pvd is
  parsed as XML and each .vtp it names opened by the reader).
* GSD: read by the gsd package and by OVITO; the LAMMPS atom + local dump
  pair: by OVITO (Load trajectory modifier) and by granperc's own LAMMPS
  reader. OVITO runs in its own virtual environment (PyPI ``ovito`` brings
  its own numpy, which must not enter Debian's python): made once per
  machine in ``~/.cache/granperc-ovito-venv`` (``GRANPERC_OVITO_VENV``
  overrides), skipped only when pip cannot reach the package registry.
* CSV: pandas.
"""

import json
import os
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import ovito_venv, pip_unreachable
from granperc import export
from granperc.errors import GranpercError
from granperc.export import NEVER, StateExport, export_states, write_pvd
from granperc.analysis.graph import R_TOL, TripletGraph
from granperc.analysis.packing import PackingStats
from granperc.state import State, Wall, load_state
from granperc.generators.synthetic import jammed_packing

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# ------------------------------------------------------------------ fixtures
def bent_chain():
    """Bottom wall particle, grains g1 (0,1), g2 (0,2), g3 (0.6,2.8), top wall particle (0.6,3.8), and a
    dangling grain g4 (1,1) beside g1.

    Triplet linearities: 1 (w-g1-g2), 0.8 (g1-g2-g3), 0.8 (g2-g3-top), 0 (w-g1-g4, g4-g1-g2). So
    r_span = 0.8 and the four chain contacts have threshold 0.8; g1-g4 is on no wall-to-wall path
    (threshold -1) but is in the spanning cluster at r = 0 (weight-0 triplets) and alone at r > 0.
    """
    pos = np.array([[0, 0], [0, 1], [0, 2], [0.6, 2.8], [0.6, 3.8], [1, 1]], dtype=float)
    wall = np.array([0, -1, -1, -1, 1, -1])
    ids = np.array([10, 11, 12, 13, 14, 15])
    contacts = np.array([[10, 11], [11, 12], [12, 13], [13, 14], [11, 15]])
    return State.from_arrays(pos, np.full(6, 0.5), contacts, np.array([1.0, 2, 3, 4, 5]), ids=ids,
                             dim=2, box_lo=[-1, -0.5, -0.5], box_hi=[2, 4.3, 0.5], perc_axes=(1,), wall=wall,
                             walls=[Wall("y-", 1, -1), Wall("y+", 1, 1)],
                             ft=np.column_stack([np.arange(5) * 0.1, np.zeros(5), np.zeros(5)]))


@pytest.fixture(scope="module")
def packing():
    """A jammed 2D packing, periodic in x (contacts cross the boundary), walls y- and y+."""
    return jammed_packing(150, dim=2, seed=5)


@pytest.fixture(scope="module")
def packing3d():
    return jammed_packing(120, dim=3, seed=5)


@pytest.fixture(scope="module")
def exported(packing, tmp_path_factory):
    """The packing exported in every format (and a second state for the .pvd) through export_states."""
    d = tmp_path_factory.mktemp("export")
    other = jammed_packing(100, dim=2, seed=6)
    out = export_states([packing, other], str(d), formats=list(export.FORMATS), stems=["a", "b"])
    return d, StateExport().compute(packing), out


# ----------------------------------------------------- brute-force reference
def bfs(indptr, indices, weight, start, r):
    """(V,) bool: vertices reachable from the ``start`` mask in G(r) (edges weight >= r - R_TOL)."""
    seen = start.copy()
    stack = list(np.flatnonzero(start))
    while stack:
        a = stack.pop()
        for e in range(indptr[a], indptr[a + 1]):
            b = indices[e]
            if weight[e] >= r - R_TOL and not seen[b]:
                seen[b] = True
                stack.append(b)
    return seen


def brute_spanning(st, r):
    """(M,) bool in state row order: contacts on a wall-to-wall directed path of G(r), by definition.

    A directed contact x is on a low-to-high path when it is reachable from a contact touching the low
    boundary and reaches one touching the high boundary (searched on the reversed graph), on some
    percolation axis; a contact when one of its two directions is.
    """
    g = TripletGraph(order="state").compute(st)
    ptr, ind, w = g.indptr, g.indices, g.weight
    e = g.edges
    order = np.lexsort((e[:, 0], e[:, 1]))  # reversed graph in CSR form
    rptr = np.concatenate([[0], np.cumsum(np.bincount(e[:, 1], minlength=g.n_directed))])
    rind, rw = e[order, 0], w[order]
    on = np.zeros(g.n_directed, dtype=bool)
    for ax in st.perc_axes:
        lo, hi = g.touches(ax, -1), g.touches(ax, 1)
        for src, dst in ((lo, hi), (hi, lo)):
            on |= bfs(ptr, ind, w, src, r) & bfs(rptr, rind, rw, dst, r)
    out = np.zeros(st.n_contacts, dtype=bool)
    out[g.contact_rows] = on[0::2] | on[1::2]
    return out


def check_clusters_igraph(st, ex):
    """Our cluster ids against python-igraph's weak components of G(r) (directed contacts), projected."""
    g = TripletGraph(order="state").compute(st)
    comps = g.to_igraph(ex.r).connected_components(mode="weak")
    label = ex.contacts["cluster"].to_numpy()
    row = g.contact_rows
    seen_labels = {}
    for comp in comps:
        rows = set(int(row[v // 2]) for v in comp)
        labs = {int(label[k]) for k in rows}
        assert len(labs) == 1, "a weak component of G(r) is split over several exported clusters"
        lab = labs.pop()
        members = set(np.flatnonzero(label == lab).tolist())
        assert members == rows, "an exported cluster is not the projection of one weak component"
        seen_labels[lab] = rows
    assert set(seen_labels) == set(label[label >= 0].tolist())
    sizes = ex.contacts["cluster_size"].to_numpy()
    for lab, rows in seen_labels.items():
        assert np.all(sizes[list(rows)] == len(rows))
    counts = sorted((len(v) for v in seen_labels.values()), reverse=True)
    assert [len(seen_labels[k]) for k in sorted(seen_labels)] == counts  # ids by decreasing size


# ------------------------------------------------------------------ definitions
def test_bent_chain_known_answer():
    st = bent_chain()
    ex = StateExport().compute(st)
    C = ex.contacts
    assert ex.r == pytest.approx(0.8) and ex.r_span == pytest.approx(0.8) and ex.note == ""
    np.testing.assert_allclose(C["threshold"].to_numpy(), [0.8, 0.8, 0.8, 0.8, NEVER], atol=1e-12)
    assert C["spanning"].tolist() == [1, 1, 1, 1, 0]
    assert C["cluster_spans"].tolist() == [1, 1, 1, 1, 0]
    assert C["cluster"].tolist() == [0, 0, 0, 0, 1] and C["cluster_size"].tolist() == [4, 4, 4, 4, 1]
    assert ex.n_clusters == 2 and ex.n_spanning_clusters == 1
    # at r = 0 the dangling contact joins the spanning cluster but is still on no spanning path
    ex0 = StateExport(r=0).compute(st)
    assert ex0.contacts["cluster"].tolist() == [0] * 5
    assert ex0.contacts["cluster_spans"].tolist() == [1] * 5
    assert ex0.contacts["spanning"].tolist() == [1, 1, 1, 1, 0]
    # above r_span nothing spans
    ex9 = StateExport(r=0.9).compute(st)
    assert ex9.contacts["spanning"].sum() == 0 and ex9.contacts["cluster_spans"].sum() == 0
    P = ex.particles
    assert P["id"].tolist() == [10, 11, 12, 13, 14, 15]
    assert P["wall_name"].tolist() == ["y-", "", "", "", "y+", ""]
    # g4 has one contact: a rattler; the chain grains have two
    assert P["load_bearing"].tolist() == [1, 1, 1, 1, 1, 0]
    np.testing.assert_allclose(C["branch_length"], [1, 1, 1, 1, 1])
    np.testing.assert_allclose(C["ft_abs"], np.arange(5) * 0.1)


@pytest.mark.parametrize("which", ["packing", "packing3d"])
def test_thresholds_and_clusters_against_brute_force(which, request):
    st = request.getfixturevalue(which)
    ex = StateExport().compute(st)
    thr = ex.contacts["threshold"].to_numpy()
    in_graph = ex.contacts["in_graph"].to_numpy() == 1
    assert np.max(thr) == pytest.approx(ex.r_span, abs=1e-12)  # the largest threshold is r_span
    grid = np.round(np.arange(0, 1.0 + 1e-9, 0.02), 10)
    best = np.full(st.n_contacts, NEVER)
    for r in grid:
        on = brute_spanning(st, r)
        assert np.array_equal(on, in_graph & (thr >= r - R_TOL)), f"spanning set differs at r = {r}"
        best[on] = r
    # each contact's threshold is the largest grid r at which it is spanning, within the grid step
    has = best > NEVER
    assert np.array_equal(has, thr >= 0)
    assert np.all(thr[has] >= best[has] - R_TOL)
    assert np.all(thr[has] < best[has] + 0.02 + R_TOL)
    # clusters at r_span and at two other r; a cluster spans iff one of its contacts is on a path
    for r in (None, 0.3, 0.6):
        e = StateExport(r=r).compute(st)
        check_clusters_igraph(st, e)
        C = e.contacts
        on = brute_spanning(st, e.r)
        assert np.array_equal(C["spanning"].to_numpy() == 1, on)
        spans_by_label = C[C.cluster >= 0].groupby("cluster")["spanning"].max()
        assert np.array_equal(C["cluster_spans"].to_numpy()[C.cluster >= 0],
                              spans_by_label.loc[C.cluster[C.cluster >= 0]].to_numpy())
        assert e.n_spanning_clusters == int(spans_by_label.sum()) >= (1 if e.r <= e.r_span else 0)


def test_tables_match_state(packing):
    st = packing
    ex = StateExport().compute(st)
    P, C = ex.particles, ex.contacts
    assert list(P.columns) == list(export.PARTICLE_COLUMNS) and list(C.columns) == list(export.CONTACT_COLUMNS)
    np.testing.assert_array_equal(P[["x", "y", "z"]].to_numpy(), st.pos)
    np.testing.assert_array_equal(P["radius"], st.radius)
    np.testing.assert_array_equal(P["load_bearing"].to_numpy() == 0, PackingStats().compute(st).rattler)
    np.testing.assert_array_equal(C[["i", "j"]].to_numpy(), st.contacts)
    np.testing.assert_array_equal(C["fn"], st.fn)
    b = st.branch_vectors()
    np.testing.assert_array_equal(C[["branch_x", "branch_y", "branch_z"]].to_numpy(), b)
    np.testing.assert_allclose(C["branch_length"], np.linalg.norm(b, axis=1))
    assert np.all(C["branch_length"] < 1.3)  # minimum image: no contact spans the periodic box


def test_wall_wall_contacts_are_outside_the_graph():
    st = bent_chain()
    pos = np.vstack([st.pos, [[1.0, 0.0, 0.0]]])  # a second bottom-wall particle touching the first
    wall = np.r_[st.wall, 0]
    ids = np.r_[st.ids, 16]
    contacts = np.vstack([st.contacts, [[10, 16]]])
    st2 = State.from_arrays(pos, np.full(7, 0.5), contacts, np.r_[st.fn, 9.0], ids=ids, dim=2,
                            box_lo=st.box_lo, box_hi=st.box_hi, perc_axes=(1,), wall=wall, walls=st.walls)
    C = StateExport().compute(st2).contacts
    assert C["in_graph"].tolist() == [1, 1, 1, 1, 1, 0]
    assert C["cluster"].iloc[-1] == -1 and C["threshold"].iloc[-1] == NEVER and C["spanning"].iloc[-1] == 0
    assert C["cluster_size"].iloc[-1] == 0 and C["fn"].iloc[-1] == 9.0


def test_undefined_and_non_percolating_states():
    st = bent_chain()
    # no path: drop the top contact -> the top wall is touched by nothing: undefined, r = 0
    cut = State.from_arrays(st.pos, st.radius, st.contacts[[0, 1, 2, 4]], st.fn[[0, 1, 2, 4]], ids=st.ids,
                            dim=2, box_lo=st.box_lo, box_hi=st.box_hi, perc_axes=(1,), wall=st.wall,
                            walls=st.walls)
    ex = StateExport().compute(cut)
    assert np.isnan(ex.r_span) and ex.r == 0.0 and "y+" in ex.note and "r = 0" in ex.note
    assert ex.contacts["spanning"].sum() == 0 and np.all(ex.contacts["threshold"] == NEVER)
    assert ex.n_clusters == 1
    with pytest.raises(GranpercError, match="r: must be a number in"):
        StateExport(r=1.5)
    with pytest.raises(GranpercError, match="weight"):
        StateExport(weight="x")


# ---------------------------------------------------------------------- VTK
def read_vtp(path):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    rd = vtkXMLPolyDataReader()
    rd.SetFileName(str(path))
    rd.Update()
    assert rd.GetErrorCode() == 0
    out = rd.GetOutput()
    pts = vtk_to_numpy(out.GetPoints().GetData())
    pdata = {out.GetPointData().GetArrayName(k): out.GetPointData().GetAbstractArray(k)
             for k in range(out.GetPointData().GetNumberOfArrays())}
    point = {k: (vtk_to_numpy(a) if k != "wall_name" else [a.GetValue(q) for q in range(a.GetNumberOfValues())])
             for k, a in pdata.items()}
    cell = {out.GetCellData().GetArrayName(k): vtk_to_numpy(out.GetCellData().GetArray(k))
            for k in range(out.GetCellData().GetNumberOfArrays())}
    fd = out.GetFieldData()
    field = {}
    for k in range(fd.GetNumberOfArrays()):
        a = fd.GetAbstractArray(k)
        field[a.GetName()] = a.GetValue(0) if a.GetClassName() == "vtkStringArray" else a.GetTuple1(0)
    lines = out.GetLines()
    conn = vtk_to_numpy(lines.GetConnectivityArray()).reshape(-1, 2)
    assert np.array_equal(vtk_to_numpy(lines.GetOffsetsArray()), np.arange(0, 2 * len(conn) + 1, 2))
    return dict(n_lines=out.GetNumberOfLines(), n_cells=out.GetNumberOfCells(), points=pts, point=point,
                cell=cell, field=field, conn=conn)


def check_vtp(path, st, ex):
    v = read_vtp(path)
    n, m = st.n_particles, st.n_contacts
    q, img = ex.image_points()
    assert v["n_lines"] == v["n_cells"] == m
    assert len(v["points"]) == n + len(q)
    np.testing.assert_array_equal(v["points"][:n], st.pos)
    np.testing.assert_array_equal(v["points"][n:], img)
    pt = v["point"]
    np.testing.assert_array_equal(pt["image"], np.r_[np.zeros(n), np.ones(len(q))])
    np.testing.assert_array_equal(pt["id"][:n], st.ids)
    np.testing.assert_array_equal(pt["radius"][:n], st.radius)
    np.testing.assert_array_equal(pt["mass"][:n], st.mass)
    np.testing.assert_array_equal(pt["wall"][:n], st.wall)
    names = [st.walls[k].name if k >= 0 else "" for k in st.wall]
    assert pt["wall_name"][:n] == names
    np.testing.assert_array_equal(pt["load_bearing"][:n] == 0, PackingStats().compute(st).rattler)
    # each line joins the two particles of its contact (ids through the point data), and its
    # geometric vector is the contact's branch vector (image points for periodic crossings)
    ids = pt["id"]
    np.testing.assert_array_equal(ids[v["conn"]], st.contacts)
    b = v["points"][v["conn"][:, 1]] - v["points"][v["conn"][:, 0]]
    np.testing.assert_allclose(b, st.branch_vectors(), atol=1e-12)
    c = v["cell"]
    np.testing.assert_array_equal(c["i"], st.contacts[:, 0])
    np.testing.assert_array_equal(c["j"], st.contacts[:, 1])
    np.testing.assert_array_equal(c["fn"], st.fn)
    np.testing.assert_array_equal(c["ft"], st.ft)
    np.testing.assert_allclose(c["ft_abs"], np.linalg.norm(st.ft, axis=1))
    np.testing.assert_allclose(c["branch_length"], np.linalg.norm(st.branch_vectors(), axis=1))
    np.testing.assert_array_equal(c["cpoint"], st.cpoint)
    for name in export.CLUSTER_COLUMNS:
        np.testing.assert_array_equal(c[name], ex.contacts[name].to_numpy(), err_msg=name)
    assert v["field"]["r"] == ex.r and v["field"]["r_span"] == ex.r_span
    assert v["field"]["perc_axes"] == "y"
    return v


def test_vtk_read_by_vtk_xml_reader(exported, packing):
    d, ex, out = exported
    check_vtp(d / "a.vtp", packing, ex)
    assert len(ex.image_points()[0]) > 0  # the fixture has contacts across the periodic boundary


def test_pvd_collection(exported, packing):
    d, ex, out = exported
    root = ET.parse(d / "states.pvd").getroot()
    assert root.get("type") == "Collection"
    sets = root.find("Collection").findall("DataSet")
    assert [s.get("file") for s in sets] == ["a.vtp", "b.vtp"]
    assert [float(s.get("timestep")) for s in sets] == [0.0, 1.0]
    for s, st in zip(sets, [packing, None]):
        v = read_vtp(d / s.get("file"))
        if st is not None:
            check_vtp(d / s.get("file"), st, ex)
        assert v["n_lines"] == out["states"][[x.get("file") for x in sets].index(s.get("file"))]["contacts"]
    # write_pvd on its own: files relative to the collection
    p = write_pvd(d / "sub.pvd", [(0.5, d / "a.vtp")])
    assert ET.parse(p).getroot().find("Collection/DataSet").get("file") == "a.vtp"


def test_vtk_3d_and_chain(tmp_path, packing3d):
    for st in (packing3d, bent_chain()):
        ex = StateExport().compute(st)
        check_vtp(ex.write_vtk(tmp_path / "s.vtp"), st, ex)
    assert not [f for f in os.listdir(tmp_path) if ".tmp-" in f]


# ---------------------------------------------------------------------- GSD
def test_gsd_read_by_gsd(exported, packing):
    import gsd.hoomd

    d, ex, out = exported
    st = packing
    with gsd.hoomd.open(str(d / "a.gsd"), "rb") as traj:
        assert len(traj) == 1
        f = traj[0]
    centre = 0.5 * (st.box_lo + st.box_hi)
    assert f.particles.N == st.n_particles and f.bonds.N == st.n_contacts
    assert f.configuration.dimensions == 2
    np.testing.assert_allclose(f.configuration.box[:2], st.box_size[:2], rtol=1e-6)
    np.testing.assert_allclose(f.particles.position[:, :2], (st.pos - centre)[:, :2], atol=1e-4)
    np.testing.assert_allclose(f.particles.diameter, 2 * st.radius, rtol=1e-6)
    assert list(f.particles.types) == ["grain", "wall"] and list(f.bonds.types) == ["not_spanning", "spanning"]
    np.testing.assert_array_equal(f.particles.typeid, (st.wall >= 0).astype(int))
    np.testing.assert_array_equal(st.ids[f.bonds.group], st.contacts)
    np.testing.assert_array_equal(f.bonds.typeid, ex.contacts["spanning"])
    np.testing.assert_array_equal(f.log["particles/id"], st.ids)
    np.testing.assert_array_equal(f.log["bonds/fn"], st.fn)
    np.testing.assert_array_equal(f.log["bonds/threshold"], ex.contacts["threshold"])
    np.testing.assert_array_equal(f.log["bonds/cluster"], ex.contacts["cluster"])
    np.testing.assert_allclose(f.log["box_center"], centre)


# ---------------------------------------------------------------- LAMMPS dumps
def test_dump_local_read_by_granperc_lammps_reader(exported, packing):
    from granperc.io.lammps import read_lammps

    d, ex, out = exported
    st = packing
    wall_types = {k + 2: f"{w.name}:{'xyz'[w.axis]}{'-' if w.side < 0 else '+'}" for k, w in enumerate(st.walls)}
    back = read_lammps(d / "a.atoms.dump", d / "a.contacts.dump", wall_types=wall_types, perc_axes="y")
    for name in ("ids", "pos", "radius", "mass", "wall", "contacts", "fn", "ft", "cpoint", "periodic",
                 "box_lo", "box_hi"):
        np.testing.assert_array_equal(getattr(back, name), getattr(st, name), err_msg=name)
    assert [(w.name, w.axis, w.side) for w in back.walls] == [(w.name, w.axis, w.side) for w in st.walls]
    # the extra columns of the local dump
    lines = open(d / "a.contacts.dump").read().splitlines()
    cols = lines[8].split()[2:]
    data = np.array([r.split() for r in lines[9:]], dtype=float)
    assert len(data) == st.n_contacts
    for name in export.CLUSTER_COLUMNS + ("ft_abs", "branch_length"):
        np.testing.assert_array_equal(data[:, cols.index(name)], ex.contacts[name].to_numpy(), err_msg=name)


# ---------------------------------------------------------------------- CSV
def test_csv_read_by_pandas(exported, packing):
    import pandas as pd

    d, ex, out = exported
    C = pd.read_csv(d / "a.contacts.csv", float_precision="round_trip")
    P = pd.read_csv(d / "a.particles.csv", keep_default_na=False, float_precision="round_trip")
    assert list(C.columns) == list(export.CONTACT_COLUMNS)
    pd.testing.assert_frame_equal(C, ex.contacts, check_dtype=False)
    np.testing.assert_array_equal(C[["i", "j"]].to_numpy(), packing.contacts)
    np.testing.assert_array_equal(C[["ft_x", "ft_y", "ft_z"]].to_numpy(), packing.ft)
    np.testing.assert_array_equal(C[["cx", "cy", "cz"]].to_numpy(), packing.cpoint)
    np.testing.assert_array_equal(P[["x", "y", "z"]].to_numpy(), packing.pos)
    assert P["wall_name"].tolist() == ex.particles["wall_name"].tolist()


# --------------------------------------------------------------------- OVITO
OVITO_SCRIPT = textwrap.dedent('''
    import json, sys
    import numpy as np
    from ovito.io import import_file
    from ovito.modifiers import LoadTrajectoryModifier

    gsd_path, atoms, local, columns = sys.argv[1], sys.argv[2], sys.argv[3], json.loads(sys.argv[4])

    def bonds_of(data, id_prop):
        b = data.particles.bonds
        topo = np.asarray(b["Topology"])
        ids = np.asarray(data.particles[id_prop]) if id_prop else None
        pairs = ids[topo] if ids is not None else topo
        return b, pairs.tolist()

    out = {}
    d = import_file(gsd_path).compute()
    b = d.particles.bonds
    ids = np.asarray(d.particles["id"])
    out["gsd"] = dict(
        particles=d.particles.count, bonds=b.count,
        pairs=ids[np.asarray(b["Topology"])].tolist(),
        bond_types=[t.name for t in b["Bond Type"].types], bond_typeid=np.asarray(b["Bond Type"]).tolist(),
        particle_types=[t.name for t in d.particles["Particle Type"].types],
        particle_typeid=np.asarray(d.particles["Particle Type"]).tolist(),
        radius=np.asarray(d.particles["Radius"]).tolist(), position=np.asarray(d.particles["Position"]).tolist(),
        spanning=np.asarray(b["spanning"]).tolist(), cluster=np.asarray(b["cluster"]).tolist(),
        threshold=np.asarray(b["threshold"]).tolist(), fn=np.asarray(b["fn"]).tolist(),
        periodic_image=np.asarray(b["Periodic Image"]).tolist(), is2D=bool(d.cell.is2D),
        pbc=list(d.cell.pbc))

    p = import_file(atoms)
    mod = LoadTrajectoryModifier()
    p.modifiers.append(mod)
    mod.source.load(local, columns=columns)
    d = p.compute()
    b = d.particles.bonds
    ids = np.asarray(d.particles["Particle Identifier"])
    out["dump"] = dict(
        particles=d.particles.count, bonds=b.count, pairs=ids[np.asarray(b["Topology"])].tolist(),
        ids=ids.tolist(), position=np.asarray(d.particles["Position"]).tolist(),
        radius=np.asarray(d.particles["Radius"]).tolist(),
        load_bearing=np.asarray(d.particles["load_bearing"]).tolist(),
        spanning=np.asarray(b["spanning"]).tolist(), cluster=np.asarray(b["cluster"]).tolist(),
        threshold=np.asarray(b["threshold"]).tolist(), fn=np.asarray(b["fn"]).tolist(),
        ft_abs=np.asarray(b["ft_abs"]).tolist(), branch_length=np.asarray(b["branch_length"]).tolist(),
        pbc=list(d.cell.pbc))
    json.dump(out, sys.stdout)
''')


def ovito_python():
    """The python of OVITO's virtual environment (conftest.ovito_venv: made once per machine if missing)."""
    return os.path.join(ovito_venv(), "bin", "python")


def test_pip_unreachable_wording():
    assert pip_unreachable("ERROR: Could not find a version that satisfies the requirement ovito")
    assert pip_unreachable("WARNING: Retrying ... NewConnectionError ... Temporary failure in name resolution")
    assert not pip_unreachable("ERROR: ovito-3.1.whl is not a supported wheel on this platform.")


def test_ovito_reads_gsd_and_dump_local(exported, packing):
    py = ovito_python()
    d, ex, out = exported
    st, C = packing, ex.contacts
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "DISPLAY")}
    env["OVITO_GUI_MODE"] = "0"
    res = subprocess.run([py, "-c", OVITO_SCRIPT, str(d / "a.gsd"), str(d / "a.atoms.dump"),
                          str(d / "a.contacts.dump"), json.dumps(export.ovito_dump_columns())],
                         capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    o = json.loads(res.stdout)
    spanning = C["spanning"].to_numpy()
    for key in ("gsd", "dump"):
        r = o[key]
        assert r["particles"] == st.n_particles, key
        assert r["bonds"] == st.n_contacts, key
        np.testing.assert_array_equal(np.array(r["pairs"]), st.contacts, err_msg=key)
        # the spanning bonds are the ones granperc says, and they are not empty
        np.testing.assert_array_equal(np.array(r["spanning"]), spanning, err_msg=key)
        assert spanning.sum() > 0
        np.testing.assert_array_equal(np.array(r["cluster"]), C["cluster"], err_msg=key)
        # OVITO's text parser may round the last bit of a 17-digit float (the GSD values are binary)
        np.testing.assert_allclose(np.array(r["threshold"]), C["threshold"], rtol=1e-15, atol=0, err_msg=key)
        np.testing.assert_allclose(np.array(r["fn"]), st.fn, rtol=1e-15, atol=0, err_msg=key)
        np.testing.assert_allclose(np.array(r["radius"]), st.radius, rtol=1e-6, err_msg=key)
    g = o["gsd"]
    assert g["bond_types"] == ["not_spanning", "spanning"] and g["particle_types"] == ["grain", "wall"]
    np.testing.assert_array_equal(g["bond_typeid"], spanning)  # OVITO colours the spanning set by type
    np.testing.assert_array_equal(g["particle_typeid"], (st.wall >= 0).astype(int))
    centre = 0.5 * (st.box_lo + st.box_hi)
    np.testing.assert_allclose(np.array(g["position"])[:, :2], (st.pos - centre)[:, :2], atol=1e-4)
    assert g["is2D"]
    # OVITO finds the periodic crossings itself (minimum image): the bonds across x
    crossing = np.zeros(st.n_contacts, dtype=bool)
    crossing[ex.image_points()[0]] = True
    assert np.array_equal(np.any(np.array(g["periodic_image"]) != 0, axis=1), crossing)
    u = o["dump"]
    np.testing.assert_array_equal(u["ids"], st.ids)
    np.testing.assert_allclose(np.array(u["position"]), st.pos, rtol=1e-15, atol=1e-15)
    np.testing.assert_array_equal(u["load_bearing"], ex.particles["load_bearing"])
    np.testing.assert_allclose(u["ft_abs"], C["ft_abs"], rtol=1e-15, atol=1e-300)
    np.testing.assert_allclose(u["branch_length"], C["branch_length"], rtol=1e-15, atol=0)
    assert u["pbc"][:2] == [True, False]


# ---------------------------------------------------------------------- CLI
def run_cli(argv, monkeypatch, capsys):
    """``granperc`` main() (``granperc export`` is granperc.cli.cmd_export)."""
    from granperc import cli

    try:
        rc = cli.main(argv)
    except SystemExit as exc:  # argparse's own errors (exit status 2)
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_cli_export(tmp_path, packing, monkeypatch, capsys):
    a, b = tmp_path / "s1.npz", tmp_path / "s2.npz"
    packing.save(a)
    bent_chain().save(b)
    out = tmp_path / "out"
    rc, so, se = run_cli(["export", str(a), str(b), "--format", "all", "-o", str(out)], monkeypatch, capsys)
    assert rc == 0, se
    names = sorted(os.listdir(out))
    assert names == sorted(["run.json", "states.pvd", "s1.vtp", "s2.vtp", "s1.gsd", "s2.gsd", "s1.atoms.dump",
                            "s2.atoms.dump", "s1.contacts.dump", "s2.contacts.dump", "s1.contacts.csv",
                            "s2.contacts.csv", "s1.particles.csv", "s2.particles.csv"])
    run = json.load(open(out / "run.json"))
    assert run["formats"] == ["vtk", "gsd", "dump-local", "csv"]
    assert [s["name"] for s in run["states"]] == ["s1", "s2"] and run["states"][1]["r"] == pytest.approx(0.8)
    assert len(run["inputs"]) == 2 and "sha1" in run["inputs"][0]
    check_vtp(out / "s2.vtp", load_state(b), StateExport().compute(load_state(b)))
    # --r, one format; an existing result is replaced whole
    rc, so, se = run_cli(["export", str(b), "--format", "vtk", "--r", "0", "-o", str(out)], monkeypatch, capsys)
    assert rc == 0 and sorted(os.listdir(out)) == ["run.json", "s2.vtp"]
    v = read_vtp(out / "s2.vtp")
    assert v["field"]["r"] == 0.0 and v["cell"]["cluster"].tolist() == [0] * 5


def test_cli_bad_input(tmp_path, monkeypatch, capsys):
    st = tmp_path / "s.npz"
    bent_chain().save(st)
    bad = tmp_path / "bad.npz"
    bad.write_text("not a state")
    for argv, needle in (
        (["export", str(st), "--format", "png", "-o", str(tmp_path / "o1")], "--format"),
        (["export", str(st), "--r", "2", "-o", str(tmp_path / "o2")], "--r"),
        (["export", str(bad), "-o", str(tmp_path / "o3")], "none of the 1 input(s) is a usable state"),
        (["export", str(bad), str(st), "--strict", "-o", str(tmp_path / "o4")], "not a granperc state file"),
        (["export", str(st), "-o", str(st)], "exists and is not a directory"),
        (["export", str(st), str(st), "-o", str(tmp_path / "o5")], "same name"),
    ):
        rc, so, se = run_cli(argv, monkeypatch, capsys)
        assert rc == 2, (argv, se)
        errors = [line for line in se.splitlines() if line.startswith("granperc export: error: ")]
        assert len(errors) == 1 and needle in errors[0] and "Traceback" not in se, se
    # a bad file among good ones is skipped with a warning
    rc, so, se = run_cli(["export", str(bad), str(st), "-o", str(tmp_path / "o6")], monkeypatch, capsys)
    assert rc == 0 and "skipped" in se and os.path.exists(tmp_path / "o6" / "s.vtp")
    assert "exported 1 of 2" in so


def test_atomic_writes_leave_no_temporaries(tmp_path):
    ex = StateExport().compute(bent_chain())
    for fmt in export.FORMATS:
        ex.write(fmt, str(tmp_path), "x")
    assert not [f for f in os.listdir(tmp_path) if ".tmp-" in f]
    assert oct(os.stat(tmp_path / "x.gsd").st_mode & 0o777) == oct(os.stat(tmp_path / "x.vtp").st_mode & 0o777)


def test_import_has_no_side_effects():
    code = "import sys, granperc.export; print('vtkmodules' in sys.modules, 'gsd' in sys.modules)"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert res.stdout.split() == ["False", "False"]


def test_state_without_contacts(tmp_path):
    st = State.from_arrays(np.array([[0, 0], [3, 0.0]]), [0.5, 0.5], np.zeros((0, 2)), np.zeros(0), dim=2,
                           box_lo=[-1, -1, -0.5], box_hi=[4, 1, 0.5], perc_axes=(1,))
    ex = StateExport().compute(st)
    assert ex.r == 0.0 and "no contacts" in ex.note and ex.n_clusters == 0 and len(ex.contacts) == 0
    for fmt in export.FORMATS:
        ex.write(fmt, str(tmp_path), "z")
    v = read_vtp(tmp_path / "z.vtp")
    assert len(v["points"]) == 2 and v["n_lines"] == 0
