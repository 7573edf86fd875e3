"""Classical force chains (granperc.analysis.forcechains, Peters et al. 2005) and their comparison with the spanning
quasilinear clusters and the strong network (granperc.analysis.chaincompare).

Hand-made configurations whose chains are known (a loaded column, a zigzag on either side of the angle
tolerance, a square lattice under anisotropic load, a Y junction), random packings and a small YADE state
checked against a brute-force implementation written here (plain loops, closed-form 2D principal axes,
arccos angles), and the comparison's sets checked on the Y junction by hand and on random packings
against python-igraph reachability and ForcePercolation.
"""

import math

import numpy as np
import pytest

from conftest import needs_yade, run_scene
from granperc import State, Wall
from granperc.analysis._compute import NotComputedError
from granperc.analysis.chaincompare import (ChainComparison, ChainComparisonEnsemble, compare_one, force_threshold,
                                   spanning_cluster_contacts, spanning_path_contacts)
from granperc.errors import GranpercError, UndefinedError
from granperc.analysis.forcechains import ForceChains
from granperc.analysis.forceperc import ForcePercolation
from granperc.analysis.grainstress import GrainStress
from granperc.analysis.graph import TripletGraph
from granperc.analysis.stress import ContactStress
from granperc.generators.synthetic import jammed_packing

R = 0.5  # grain radius of the hand-made configurations (touching grains one unit apart)


# ------------------------------------------------------------------ configurations
def spectators(n, x0=20.0):
    """Positions of n unloaded grains far from everything (they lower the mean stress)."""
    return [[x0 + 1.5 * (k % 6), 1.5 * (k // 6)] for k in range(n)]


def column(n=6, F=2.0, tilt=30.0, n_spec=3):
    """n grains on a straight line at ``tilt`` degrees, pressed by a wall particle at each end with force F.

    Rows: grains 0..n-1 along the line, walls n (low) and n + 1 (high), then spectators.
    """
    e = np.array([math.cos(math.radians(tilt)), math.sin(math.radians(tilt))])
    pos = [5 + k * e for k in range(n)] + [5 - e, 5 + n * e] + spectators(n_spec)
    contacts = [[n, 0]] + [[k, k + 1] for k in range(n - 1)] + [[n - 1, n + 1]]
    wall = [-1] * n + [0, 1] + [-1] * n_spec
    return State.from_arrays(pos, np.full(len(pos), R), contacts, np.full(len(contacts), F), dim=2, wall=wall,
                             walls=[Wall("y-", 1, -1), Wall("y+", 1, 1)], box_lo=[-5, -5, -0.5],
                             box_hi=[40, 40, 0.5], perc_axes=(1,))


def zigzag(beta, n=9, F=1.0):
    """n grains, grain k at (k cos beta, (k mod 2) sin beta): links at +-beta to x; every contact force F."""
    b = math.radians(beta)
    pos = [[k * math.cos(b), (k % 2) * math.sin(b)] for k in range(n)]
    contacts = [[k, k + 1] for k in range(n - 1)]
    return State.from_arrays(pos, np.full(n, R), contacts, np.full(n - 1, F), dim=2, box_lo=[-2, -2, -0.5],
                             box_hi=[n + 2, 3, 0.5], perc_axes=(1,))


def lattice(nx=5, ny=4, F=3.0, f=1.0):
    """nx x ny square lattice, vertical contacts F (walls of particles below and above), horizontal f."""
    pos, wall, contacts, fn = [], [], [], []
    idx = lambda i, j: j * nx + i  # noqa: E731
    for j in range(ny):
        for i in range(nx):
            pos.append([i + 0.5, j + 1.0])
            wall.append(-1)
    for i in range(nx):
        pos.append([i + 0.5, 0.0]); wall.append(0)      # noqa: E702
    for i in range(nx):
        pos.append([i + 0.5, ny + 1.0]); wall.append(1)  # noqa: E702
    for j in range(ny):
        for i in range(nx):
            if i + 1 < nx:
                contacts.append([idx(i, j), idx(i + 1, j)]); fn.append(f)      # noqa: E702
            if j + 1 < ny:
                contacts.append([idx(i, j), idx(i, j + 1)]); fn.append(F)      # noqa: E702
    for i in range(nx):
        contacts.append([nx * ny + i, idx(i, 0)]); fn.append(F)                # noqa: E702
        contacts.append([idx(i, ny - 1), nx * ny + nx + i]); fn.append(F)      # noqa: E702
    return State.from_arrays(pos, np.full(len(pos), R), contacts, fn, dim=2, wall=wall,
                             walls=[Wall("y-", 1, -1), Wall("y+", 1, 1)], box_lo=[-1, -1, -0.5],
                             box_hi=[nx + 1, ny + 2, 0.5], perc_axes=(1,))


def y_junction(k=4, a_deg=25.0, b_deg=38.0, n_spec=30):
    """A Y: stem of k grains below the junction grain J, arms A (a_deg right of vertical) and B (b_deg left).

    J at the origin; stem grains at (0, -i), i = 1..k, on a wall particle of wall 'y-'; arm A grains at
    J + i a ending on a particle of wall 'y+'; arm B at J + i b ending on wall 'x-' (not a percolation
    boundary: perc axis y). Forces balance J: F_B = 1, F_A sin a = F_B sin b, F_s = F_A cos a + F_B cos b.
    Rows: J 0, stem 1..k, A k+1..2k, B 2k+1..3k, walls 3k+1 (stem), 3k+2 (A), 3k+3 (B), spectators.
    """
    a, b = math.radians(a_deg), math.radians(b_deg)
    va, vb = np.array([math.sin(a), math.cos(a)]), np.array([-math.sin(b), math.cos(b)])
    FB = 1.0
    FA = FB * math.sin(b) / math.sin(a)
    FS = FA * math.cos(a) + FB * math.cos(b)
    pos = [[0.0, 0.0]] + [[0.0, -float(i)] for i in range(1, k + 1)] + [list(i * va) for i in range(1, k + 1)] \
        + [list(i * vb) for i in range(1, k + 1)] + [[0.0, -(k + 1.0)], list((k + 1) * va), list((k + 1) * vb)] \
        + spectators(n_spec)
    stem = [0] + list(range(1, k + 1)) + [3 * k + 1]
    arm_a = [0] + list(range(k + 1, 2 * k + 1)) + [3 * k + 2]
    arm_b = [0] + list(range(2 * k + 1, 3 * k + 1)) + [3 * k + 3]
    contacts, fn = [], []
    for chain, force in ((stem, FS), (arm_a, FA), (arm_b, FB)):
        for p, q in zip(chain[:-1], chain[1:]):
            contacts.append([p, q])
            fn.append(force)
    wall = [-1] * (3 * k + 1) + [0, 1, 2] + [-1] * n_spec
    st = State.from_arrays(pos, np.full(len(pos), R), contacts, fn, dim=2, wall=wall,
                           walls=[Wall("y-", 1, -1), Wall("y+", 1, 1), Wall("x-", 0, -1)],
                           box_lo=[-10, -10, -0.5], box_hi=[40, 10, 0.5], perc_axes=(1,))
    return st, dict(FA=FA, FB=FB, FS=FS, k=k)


def with_friction(st, seed, scale=0.3):
    """The state with random in-plane tangential forces |ft| <= scale fn (2D)."""
    rng = np.random.default_rng(seed)
    l = st.branch_vectors()
    n = l / np.linalg.norm(l, axis=1)[:, None]
    t = np.column_stack([-n[:, 1], n[:, 0], np.zeros(len(n))])
    st.ft = (scale * st.fn * rng.uniform(-1, 1, len(n)))[:, None] * t
    return st


# ------------------------------------------------------------------ brute force (2D)
def brute_chains(st, threshold=1.0, angle=45.0, min_length=3, mean_over="all"):
    """The Peters et al. criterion of docs/method.md by plain loops: {tuple of grain rows} of the chains.

    Its own stress sum, closed-form 2D principal axes, arccos angles, dictionaries of best choices and a
    walk over an adjacency dict; shares nothing with granperc.analysis.forcechains but the State.
    """
    n = st.n_particles
    row = {int(i): k for k, i in enumerate(st.ids)}
    size = st.box_hi - st.box_lo

    def mi(v):
        v = np.array(v, dtype=float)
        for ax in range(3):
            if st.periodic[ax]:
                v[ax] -= size[ax] * round(v[ax] / size[ax])
        return v

    S = [np.zeros((2, 2)) for _ in range(n)]
    nload = [0] * n
    pairs = []
    for k in range(st.n_contacts):
        i, j = row[int(st.contacts[k, 0])], row[int(st.contacts[k, 1])]
        pairs.append((i, j))
        if (st.wall[i] >= 0 and st.wall[j] >= 0) or (st.fn[k] == 0 and not np.any(st.ft[k])):
            continue
        l = mi(st.pos[j] - st.pos[i])
        f = -st.fn[k] * l / np.linalg.norm(l) + st.ft[k]
        for p, fp in ((i, f), (j, -f)):
            if st.wall[p] < 0:
                arm = mi(st.cpoint[k] - st.pos[p])
                for a in range(2):
                    for b in range(2):
                        S[p][a, b] -= arm[a] * fp[b]
                nload[p] += 1
    s1, d = {}, {}
    for p in range(n):
        if st.wall[p] >= 0:
            continue
        a, b = S[p][0, 0] / (math.pi * st.radius[p] ** 2), S[p][1, 1] / (math.pi * st.radius[p] ** 2)
        c = 0.5 * (S[p][0, 1] + S[p][1, 0]) / (math.pi * st.radius[p] ** 2)
        s1[p] = 0.5 * (a + b) + math.hypot(0.5 * (a - b), c)
        phi = 0.5 * math.atan2(2 * c, a - b)
        d[p] = np.array([math.cos(phi), math.sin(phi)])
    pool = [p for p in s1 if mean_over == "all" or nload[p] > 0]
    thr = threshold * sum(s1[p] for p in pool) / len(pool)
    cand = {p for p in s1 if s1[p] > 0 and s1[p] >= thr * (1 - 1e-12)}
    best = {}
    aligned = []
    for k, (i, j) in enumerate(pairs):
        if i not in cand or j not in cand or not st.fn[k] > 0:
            continue
        u = mi(st.pos[j] - st.pos[i])[:2]
        u = u / np.linalg.norm(u)
        ends = []
        for p, q, up in ((i, j, u), (j, i, -u)):
            c = float(d[p] @ up)
            ends.append((p, q, c >= 0, math.degrees(math.acos(min(1.0, abs(c))))))
        if all(e[3] <= angle + 1e-9 for e in ends):
            aligned.append(ends)
            for p, q, sense, ang in ends:
                if (p, sense) not in best or (ang, q) < best[(p, sense)]:
                    best[(p, sense)] = (ang, q)
    adj = {}
    for (p, q, sp, _), (q2, p2, sq, _) in aligned:
        if best[(p, sp)][1] == q and best[(q, sq)][1] == p:
            adj.setdefault(p, []).append((q, sp))
            adj.setdefault(q, []).append((p, sq))
    seen, chains = set(), set()
    starts = sorted(p for p in adj if len(adj[p]) == 1) + sorted(p for p in adj if len(adj[p]) == 2)
    for s in starts:
        if s in seen:
            continue
        path, seen_here = [s], {s}
        seen.add(s)
        nbrs = sorted(adj[s], key=lambda t: not t[1])  # a closed loop starts towards its + sense
        cur = s
        nxt = nbrs[0][0]
        while nxt is not None and nxt not in seen:
            path.append(nxt)
            seen.add(nxt)
            seen_here.add(nxt)
            prev, cur = cur, nxt
            nxt = next((q for q, _ in adj[cur] if q != prev and q not in seen), None)
        if len(path) >= min_length:
            chains.add(tuple(path))
    return chains, s1


def as_set(fc):
    return {tuple(int(v) for v in c) for c in fc.chains}


# ------------------------------------------------------------------ hand-made chains
def test_a_loaded_column_is_one_chain_of_all_its_grains():
    F = 2.0
    for tilt in (30.0, 90.0, -60.0):
        st = column(6, F=F, tilt=tilt)
        fc = ForceChains().compute(st)
        assert [c.tolist() for c in fc.chains] == [[0, 1, 2, 3, 4, 5]]
        assert fc.length.tolist() == [6]
        assert fc.straightness[0] == pytest.approx(1.0, abs=1e-12)
        assert fc.path_length[0] == pytest.approx(5.0) and fc.end_to_end[0] == pytest.approx(5.0)
        assert fc.mean_stress[0] == pytest.approx(2 * F * R / (math.pi * R ** 2))  # two contacts of arm R
        assert fc.orientation[0] == pytest.approx(tilt % 180.0, abs=1e-9)
        assert fc.links[0].tolist() == [1, 2, 3, 4, 5]  # state rows of the grain-grain contacts
        assert fc.chain_of.tolist() == [0] * 6 + [-1] * 5
        assert fc.contact_mask.tolist() == [False] + [True] * 5 + [False]
    # all grains at the mean (no unloaded grain): they still qualify (relative slack 1e-12)
    fc = ForceChains().compute(column(6, n_spec=0))
    assert as_set(fc) == {(0, 1, 2, 3, 4, 5)}
    assert fc.mean_major == pytest.approx(2 * 2.0 / (math.pi * R))
    assert fc.as_dict()["chain_grain_fraction"] == 1.0
    # a stricter threshold or a longer minimum length removes it
    assert ForceChains(threshold=1.01).compute(column(6, n_spec=0)).n_chains == 0
    assert ForceChains(min_length=7).compute(column(6)).n_chains == 0


def test_zigzag_either_side_of_the_angle_tolerance():
    # interior grains: sigma ~ n1 n1 + n2 n2 with links at +-beta: for beta < 45 the major axis is along
    # the chain, at beta to both links, one forward and one backward; end grains (one contact) carry
    # s1 = F R / V, below the mean, interior ones (1 + |cos 2 beta|) F R / V, above it
    fc = ForceChains().compute(zigzag(40.0))
    assert [c.tolist() for c in fc.chains] == [[1, 2, 3, 4, 5, 6, 7]]
    assert fc.straightness[0] == pytest.approx(math.cos(math.radians(40.0)))
    assert fc.mean_stress[0] == pytest.approx((1 + math.cos(math.radians(80.0))) / (math.pi * R))
    # the same zigzag with a 35 degree tolerance: no link is aligned
    fc35 = ForceChains(angle=35.0).compute(zigzag(40.0))
    assert fc35.n_chains == 0 and not fc35.aligned.any()
    # beta = 50: the major axis turns across the chain; both links of an interior grain are then within
    # 40 degrees of it but on the same side, so no grain continues a chain through itself
    fc50 = ForceChains().compute(zigzag(50.0))
    assert fc50.aligned[1:-1].all() and fc50.n_chains == 0
    assert ForceChains(min_length=2).compute(zigzag(50.0)).length.max() == 2


def test_square_lattice_under_vertical_load_gives_its_columns():
    fc = ForceChains().compute(lattice(5, 4, F=3.0, f=1.0))
    assert sorted(c.tolist() for c in fc.chains) == [[i, i + 5, i + 10, i + 15] for i in range(5)]
    assert fc.straightness == pytest.approx(np.ones(5))
    assert fc.orientation == pytest.approx(np.full(5, 90.0))
    # the horizontal contacts are perpendicular to the major axis: never aligned
    hz = np.array([abs(st_b[1]) < 1e-12 for st_b in lattice(5, 4).branch_vectors()])
    assert not fc.aligned[hz].any()


def test_y_junction_splits_into_the_straighter_branch_and_the_other_arm():
    st, p = y_junction()
    k = p["k"]
    fc = ForceChains().compute(st)
    stem_j_a = list(range(k, 0, -1)) + [0] + list(range(k + 1, 2 * k + 1))
    arm_b = list(range(2 * k + 1, 3 * k + 1))
    assert [c.tolist() for c in fc.chains] == [stem_j_a, arm_b]
    # straightness of stem + A: |k a + k e_y| / 2k = cos(a / 2)
    assert fc.straightness[0] == pytest.approx(math.cos(math.radians(25.0 / 2)))
    assert fc.straightness[1] == pytest.approx(1.0)
    assert fc.mean_stress[1] == pytest.approx(2 * p["FB"] / (math.pi * R))
    gs = GrainStress().compute(st)
    # J's major axis leans towards A (it carries the larger force): closer to A than to B, both within 45
    dj = gs.major_direction[0]
    ang = lambda v: math.degrees(math.acos(abs(dj @ v)))  # noqa: E731
    va = np.array([math.sin(math.radians(25)), math.cos(math.radians(25))])
    vb = np.array([-math.sin(math.radians(38)), math.cos(math.radians(38))])
    assert ang(va) < ang(vb) < 45.0
    # the link J-b1 is aligned at both ends, but not J's best choice upwards
    jb = int(np.flatnonzero((st.contacts[:, 0] == 0) & (st.contacts[:, 1] == 2 * k + 1))[0])
    assert fc.aligned[jb] and not fc.contact_mask[jb]
    # the same chains from a precomputed GrainStress
    assert as_set(ForceChains().compute(gs)) == as_set(fc)
    # mean over the loaded grains only (the 30 spectators left out): the arms fall below it, the stem and J
    # remain, one chain
    fl = ForceChains(mean_over="loaded").compute(st)
    assert [c.tolist() for c in fl.chains] == [list(range(0, k + 1))]  # from its lower-row end, J
    assert fl.mean_major > fc.mean_major


@pytest.mark.parametrize("seed", [1, 2])
def test_random_packings_match_the_brute_force(seed):
    st = with_friction(jammed_packing(220, dim=2, seed=seed), seed)
    for kw in (dict(), dict(threshold=0.8, angle=30.0), dict(threshold=1.3, angle=60.0, min_length=4),
               dict(mean_over="loaded")):
        fc = ForceChains(**kw).compute(st)
        ref, s1 = brute_chains(st, **kw)
        assert as_set(fc) == ref, kw
        assert fc.n_chains > 3
        for c, ms in zip(fc.chains, fc.mean_stress):
            assert ms == pytest.approx(np.mean([s1[int(p)] for p in c]), rel=1e-9)
    g = st.wall < 0
    assert GrainStress().compute(st).major[g] == pytest.approx(np.array([s1[p] for p in np.flatnonzero(g)]),
                                                               rel=1e-9)


def test_bad_settings_and_undefined_states():
    for kw in (dict(threshold=0), dict(threshold="x"), dict(angle=0), dict(angle=90), dict(min_length=1),
               dict(min_length=2.5), dict(mean_over="some")):
        with pytest.raises(GranpercError):
            ForceChains(**kw)
    with pytest.raises(NotComputedError, match="ForceChains.chains: call compute"):
        ForceChains().chains
    free = State.from_arrays([[0, 0], [3, 0]], [0.5, 0.5], np.zeros((0, 2)), [], dim=2, box_lo=[-1, -1, -0.5],
                             box_hi=[4, 1, 0.5], perc_axes=(1,))
    with pytest.raises(UndefinedError, match="force-bearing"):
        ForceChains(mean_over="loaded").compute(free)
    with pytest.raises(UndefinedError, match="not compressive"):
        ForceChains().compute(free)
    with pytest.raises(NotComputedError):
        ForceChains().compute(GrainStress())


# ------------------------------------------------------------------ the comparison
def test_comparison_on_the_y_junction_by_hand():
    st, p = y_junction()
    k = p["k"]
    cmp = ChainComparison(r_c=0.75).compute(st)
    # r_span: the turn from the stem into arm A at J
    assert cmp.r_span == pytest.approx(math.cos(math.radians(25.0)))
    # F_c: the weakest contact of the only wall-to-wall path (arm A) over the mean of all 3 (k + 1) contacts
    mean = (p["FS"] + p["FA"] + p["FB"]) / 3
    assert cmp.F_c == pytest.approx(p["FA"] / mean)
    rows = {name: set(np.flatnonzero(mask).tolist()) for name, mask in cmp.sets.items()}
    pair = {tuple(sorted(map(int, c))): q for q, c in enumerate(st.contacts)}
    stem_a = {pair[tuple(sorted(x))] for x in zip([0] + list(range(1, k)), range(1, k + 1))} | \
        {pair[tuple(sorted(x))] for x in zip([0] + list(range(k + 1, 2 * k)), range(k + 1, 2 * k + 1))}
    arm_b = {pair[tuple(sorted(x))] for x in zip([0] + list(range(2 * k + 1, 3 * k)), range(2 * k + 1, 3 * k + 1))}
    jb = pair[(0, 2 * k + 1)]
    assert rows["span"] == stem_a == rows["span_path"] == rows["rc_path"] == rows["strong"]
    assert rows["rc"] == stem_a | arm_b          # at r = 0.75 < cos 38 the stem's clusters turn into B
    assert rows["chains"] == stem_a | (arm_b - {jb})
    n_a, n_c = 2 * k, 3 * k - 1
    d = cmp.as_dict()
    assert d["n_contacts_span"] == n_a and d["n_contacts_rc"] == 3 * k and d["n_contacts_chains"] == n_c
    assert d["n_chains"] == 2
    assert d["frac_span_in_chains"] == 1.0 and d["frac_chains_in_span"] == pytest.approx(n_a / n_c)
    assert d["jaccard_span_chains"] == pytest.approx(n_a / n_c)
    assert d["frac_rc_in_chains"] == pytest.approx(n_c / (3 * k)) and d["frac_chains_in_rc"] == 1.0
    assert d["jaccard_span_strong"] == 1.0 and d["jaccard_rc_chains"] == pytest.approx(n_c / (3 * k))
    # over grains: span holds stem + J + A (2k + 1), chains and rc also B (3k + 1)
    assert d["n_grains_span"] == 2 * k + 1 and d["n_grains_chains"] == 3 * k + 1
    assert d["grain_frac_chains_in_span"] == pytest.approx((2 * k + 1) / (3 * k + 1))
    assert d["grain_jaccard_rc_chains"] == 1.0
    # orientation of the chain links: k at 90 degrees (stem), k at 65 (A), k - 1 at 128 (B), 10-degree bins
    h = cmp.orientation["chains"]
    expect = np.zeros(18)
    expect[9], expect[6], expect[12] = k / n_c, k / n_c, (k - 1) / n_c
    assert h == pytest.approx(expect)
    # fabric of the span set: closed-form eigenvalue gap of <n n>
    th = np.radians([90.0] * k + [65.0] * k)
    xx, yy, xy = np.mean(np.cos(th) ** 2), np.mean(np.sin(th) ** 2), np.mean(np.cos(th) * np.sin(th))
    assert cmp.anisotropy["span"] == pytest.approx(2 * math.hypot(xx - yy, 2 * xy))
    assert cmp.major_angle["span"] == pytest.approx(math.degrees(0.5 * math.atan2(2 * xy, xx - yy)) % 180)
    # every contact of the graph as the universe: the two wall contacts of the path join span
    d_all = ChainComparison(contacts="all").compute(st).as_dict()
    assert d_all["n_contacts_span"] == 2 * k + 2 and d_all["n_contacts"] == 3 * (k + 1)
    # r_c above r_span: empty sets, said in the notes; a fixed force cut
    hi = ChainComparison(r_c=0.95, F=0.0).compute(st)
    assert not hi.sets["rc"].any() and any("r_c = 0.95" in n for n in hi.notes)
    assert hi.F_cut == 0.0 and np.count_nonzero(hi.sets["strong"]) == 3 * k
    assert math.isnan(hi.as_dict()["frac_rc_in_span"])


def test_comparison_on_a_column_is_all_ones():
    st = column(6, tilt=90.0)
    d = compare_one(st, r_c=0.5, orientation=True)
    assert d["r_span"] == 1.0 and d["F_c"] == pytest.approx(1.0)
    for key, v in d.items():
        if key.startswith(("frac_", "jaccard_", "grain_frac_", "grain_jaccard_")):
            assert v == 1.0, key
    assert d["orientation"]["chains"][9] == 1.0 and len(d["theta_edges"]) == 19


@pytest.mark.parametrize("seed", [3, 4])
def test_comparison_sets_match_brute_force_on_random_packings(seed):
    from granperc.export import contact_thresholds

    st = with_friction(jammed_packing(150, dim=2, seed=seed, periodic_x=bool(seed % 2)), seed)
    g = TripletGraph().compute(st)
    thr = contact_thresholds(g)
    ig_cache = {}
    lo, hi = g.touches(1, -1), g.touches(1, 1)
    for r in (0.3, 0.55, 0.7, 0.85):
        # wall-to-wall paths: the `spanning` column of granperc export
        assert np.array_equal(spanning_path_contacts(g, r), thr >= r - 1e-9)
        # spanning clusters by definition: every seed whose reachable set touches both walls, united
        G = ig_cache.setdefault(r, g.to_igraph(r))
        union = np.zeros(g.n_directed, dtype=bool)
        for x in range(g.n_directed):
            reach = np.array(G.subcomponent(x, mode="out"))
            if lo[reach].any() and hi[reach].any():
                union[reach] = True
        assert np.array_equal(spanning_cluster_contacts(g, r), union[0::2] | union[1::2]), r
    # F_c: the subnetwork spans just below it and not just above it, and no force value above it spans
    fcut = force_threshold(g)
    mean = float(np.mean(g.force))
    perc = ForcePercolation(F=[fcut * (1 - 1e-9), fcut * (1 + 1e-9)]).compute(g).percolates
    assert perc.tolist() == [True, False]
    above = np.unique(g.force[g.force > fcut * mean * (1 + 1e-9)]) / mean
    assert not ForcePercolation(F=above[:40]).compute(g).percolates.any()
    assert np.any(np.isclose(g.force / mean, fcut, rtol=1e-12))  # F_c is the force of a contact


def test_ensemble_table_summary_and_figure(tmp_path):
    st1, _ = y_junction()
    st2 = column(6, tilt=90.0)
    ens = ChainComparisonEnsemble(r_c=0.75).compute([st1, st2], names=["y", "column"])
    t = ens.table
    assert t["state"].tolist() == ["y", "column"]
    col = t["frac_chains_in_span"].to_numpy()
    assert ens.summary.loc["frac_chains_in_span", "mean"] == pytest.approx(col.mean())
    assert ens.summary.loc["frac_chains_in_span", "se"] == pytest.approx(col.std(ddof=1) / math.sqrt(2))
    assert ens.summary.loc["n_chains", "n"] == 2
    assert ens.orientation["chains"].sum() == pytest.approx(1.0)
    figs = ens.save(str(tmp_path), inputs=[])
    assert figs == ["compare_chains.png"]
    for name in ("compare_chains.csv", "compare_chains_summary.csv", "orientation.csv", "run.json",
                 "compare_chains.png"):
        assert (tmp_path / name).stat().st_size > 0
    # a state whose comparison is undefined is skipped with its reason
    free = State.from_arrays([[0, 0], [3, 0]], [0.5, 0.5], np.zeros((0, 2)), [], dim=2, box_lo=[-1, -1, -0.5],
                             box_hi=[4, 1, 0.5], perc_axes=(1,))
    ens2 = ChainComparisonEnsemble(strict=False).compute([free, st2], names=["free", "column"])
    assert ens2.n_used == 1 and ens2.skipped[0][0] == "free" and "no contacts" in ens2.skipped[0][1]


def test_plot_chain_comparison_draws_each_set(tmp_path):
    from matplotlib.collections import LineCollection

    from granperc import plot

    st, p = y_junction()
    k = p["k"]
    cmp = ChainComparison(r_c=0.75).compute(st)
    ax = plot.plot_chain_comparison(cmp, sets=("rc", "strong", "chains"))
    lcs = [c for c in ax.collections if isinstance(c, LineCollection)]
    # the grey universe, then one collection per set with as many segments as the set has contacts
    assert [len(c.get_segments()) for c in lcs] == [int(cmp.universe.sum()), 3 * k, 2 * k, 3 * k - 1]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0].endswith(f"({3 * k})") and labels[2].endswith(f"({3 * k - 1})")
    plot.savefig(ax, str(tmp_path / "y.png"))
    assert (tmp_path / "y.png").stat().st_size > 0
    with pytest.raises(GranpercError, match="no set"):
        plot.plot_chain_comparison(ChainComparison().compute(st), sets=("rc",))


def test_comparison_settings_are_checked():
    for kw in (dict(r_c=1.5), dict(r_c="a"), dict(F=-1), dict(contacts="walls"), dict(n_theta=0),
               dict(angle=95)):
        with pytest.raises(GranpercError):
            ChainComparison(**kw)
    # no percolation axis with contacts at both walls
    st = zigzag(20.0)
    with pytest.raises(UndefinedError, match="undefined on every percolation axis"):
        ChainComparison().compute(st)


# ------------------------------------------------------------------ a YADE state
@pytest.fixture(scope="module")
def yade_state(tmp_path_factory):
    from granperc import load_state

    out = tmp_path_factory.mktemp("iso2d")
    r = run_scene("iso2d", dict(L=8.0, tRamp=3.0, tMax=200.0, reportDt=2.0, maxOverlap=0.05, keStop=1e-4,
                                keGrains="bearing", seed=1), out, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:]
    paths = sorted(out.glob("*.npz"))
    assert len(paths) == 1
    return load_state(str(paths[0]))


@needs_yade
def test_yade_state_stress_identity_chains_and_comparison(yade_state):
    st = yade_state
    assert np.any(st.ft != 0)  # frictional
    gs = GrainStress().compute(st)
    cs = ContactStress().compute(st)
    assert np.abs(gs.total() - cs.tensor * cs.volume).max() <= 1e-9 * np.abs(cs.tensor * cs.volume).max()
    for kw in (dict(), dict(angle=30.0), dict(mean_over="loaded")):
        fc = ForceChains(**kw).compute(gs)
        assert as_set(fc) == brute_chains(st, **kw)[0], kw
    d = compare_one(st)
    assert d["frac_span_path_in_span"] == 1.0      # paths are part of the clusters
    assert 0 < d["F_c"] and 0 < d["r_span"] <= 1
    g = TripletGraph().compute(st)
    assert ForcePercolation(F=[d["F_c"] * (1 - 1e-9), d["F_c"] * (1 + 1e-9)]).compute(g).percolates.tolist() \
        == [True, False]


def test_cli_compare_chains(tmp_path, capsys):
    import pandas as pd

    from granperc.cli import main

    st1, _ = y_junction()
    paths = [st1.save(str(tmp_path / "y.npz")), column(6, tilt=90.0).save(str(tmp_path / "col.npz"))]
    out = tmp_path / "cmp"
    assert main(["compare-chains", *paths, "-o", str(out), "--r-c", "0.75", "--quiet"]) == 0
    t = pd.read_csv(out / "compare_chains.csv")
    assert t["state"].tolist() == paths
    assert t["frac_chains_in_span"].tolist() == pytest.approx([8 / 11, 1.0])
    sm = pd.read_csv(out / "compare_chains_summary.csv", index_col="quantity")
    assert sm.loc["frac_chains_in_span", "mean"] == pytest.approx((8 / 11 + 1) / 2)
    assert sm.loc["frac_chains_in_span", "se"] == pytest.approx(abs(1 - 8 / 11) / 2)
    assert (out / "compare_chains.png").stat().st_size > 0 and (out / "run.json").exists()
    printed = capsys.readouterr().out
    assert "frac_chains_in_span" in printed and "2 of 2 state(s)" in printed
    assert main(["compare-chains", paths[0], "-o", str(tmp_path / "bad"), "--r-c", "2"]) == 2
    assert "--r-c must be a number in [0, 1]" in capsys.readouterr().err


def test_export_writes_the_grain_stress_and_chains(tmp_path):
    import pandas as pd

    from granperc.export import PARTICLE_COLUMNS, STRESS_COLUMNS, StateExport

    st, p = y_junction()
    k = p["k"]
    ex = StateExport().compute(st)
    ex.write("csv", str(tmp_path), "y")
    P = pd.read_csv(tmp_path / "y.particles.csv", float_precision="round_trip")
    C = pd.read_csv(tmp_path / "y.contacts.csv")
    assert tuple(P.columns) == PARTICLE_COLUMNS and PARTICLE_COLUMNS[-len(STRESS_COLUMNS):] == STRESS_COLUMNS
    gs = GrainStress().compute(st)
    fc = ForceChains().compute(gs)
    g = st.wall < 0
    assert P["s1"].to_numpy()[g] == pytest.approx(gs.major[g]) and P["s2"].to_numpy()[g] == pytest.approx(
        gs.principal[g, 1])
    assert np.isnan(P["s3"]).all() and (P["s_zz"][g] == 0).all() and np.isnan(P["s1"][~g]).all()
    assert P[["s_xx", "s_xy", "s_yy"]].to_numpy()[1] == pytest.approx(  # a stem grain: 2 F_s R / V along y
        [0.0, 0.0, 2 * p["FS"] / (math.pi * R)], abs=1e-12)
    assert P["chain"].tolist() == fc.chain_of.tolist()
    assert P["highly_stressed"].tolist() == fc.candidate.astype(int).tolist()
    # contacts: the chain each one links, -1 for the wall contacts and J-b1
    assert sorted(C["chain"].value_counts().items()) == [(-1, 4), (0, 2 * k), (1, k - 1)]
