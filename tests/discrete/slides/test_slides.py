"""Finger slides for contact sets: checks, edges, certificates, plans (docs/design.md §9)."""

import itertools

import numpy as np
import pytest
import trimesh

from regrasp.grasp import closure, contact
from regrasp.discrete import search, switching
from regrasp.discrete.slides import geodesics
from regrasp.geometry.mesh import sample_contacts
from regrasp.discrete.slides import checks as check, edges, moves, paths, plans as splan

FRICTION = {"mu": 0.5, "cone_edges": 8, "margin": 0.01}
SLIDES = {"neighbours": 6, "radius": 0.8, "step": 0.05}


def cube():
    m = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    return m.subdivide().subdivide()


def build(mesh, points, normals, faces, cfg=SLIDES, spare=True, friction=FRICTION):
    center = np.zeros(3)
    radius = float(np.linalg.norm(points - center, axis=1).max())
    g = switching.SwitchingGraph.from_contacts(points, normals, center=center, radius=radius,
                                               **friction)
    s = geodesics.Surface(mesh.vertices, mesh.faces, points, faces)
    sp, e, stats = edges.build(g, s, normals, cfg, friction, center, radius, spare)
    return g, sp, e, stats


def exact(sp, pos, nor):
    w = sp.state_wrenches(pos, nor)
    return closure.fc_reference(w.reshape(-1, w.shape[-1]))


# --------------------------------------------------------------------------- the box


# less friction, so that the region is smaller than the top face
BOX_FRICTION = {"mu": 0.25, "cone_edges": 8, "margin": 0.01}
BOTTOM = np.array([[-0.53, -0.41, -1.0], [0.61, -0.33, -1.0], [0.03, 0.67, -1.0]])


def box_contacts():
    rng = np.random.default_rng(5)
    top = np.column_stack([rng.uniform(-0.93, 0.93, (40, 2)), np.ones(40)])
    p = np.vstack([BOTTOM, top])
    n = np.where(p[:, 2:] > 0, [0.0, 0.0, -1.0], [0.0, 0.0, 1.0])
    m = cube()
    _, _, face = trimesh.proximity.closest_point(m, p)
    return m, p, n, face


def region(xy):
    """The analytic necessary condition for a top finger with the three bottom ones.

    In a strictly positive equilibrium the bottom forces push up, so the top force's line
    meets the bottom plane at a strictly positive combination of the bottom contacts
    (moments about horizontal axes in that plane): inside the triangle. That line runs
    inside the top finger's pyramid, so it meets the plane inside the octagon of radius
    2 mu' around the finger. FC needs the two to overlap (by more than a sliver).
    """
    from shapely.geometry import Polygon

    mu = BOX_FRICTION["mu"] * (1 - BOX_FRICTION["margin"])
    u, v = contact.tangent_basis(np.array([[0.0, 0.0, -1.0]]))
    t = 2 * np.pi * np.arange(8) / 8
    ring = 2.0 * mu * (np.cos(t)[:, None] * u[0][:2] + np.sin(t)[:, None] * v[0][:2])
    tri = Polygon(BOTTOM[:, :2])
    return Polygon(xy + ring).intersection(tri).area > 0


@pytest.fixture(scope="module")
def box():
    m, p, n, face = box_contacts()
    g, sp, e, stats = build(m, p, n, face, friction=BOX_FRICTION)
    return m, p, n, g, sp, e, stats


def test_box_slides_stay_inside_the_analytic_force_closure_region(box):
    m, p, n, g, sp, e, stats = box
    hinge = (0, 1, 2)
    ab = np.c_[e.a, e.b]
    kept = [k for k in range(len(e)) if set(hinge) <= set(g.grasps[e.a[k]].tolist())]
    assert len(kept) >= 20 and stats["slide1_edges"] == len(e)
    inside = outside_seen = 0
    for k in kept:
        pid = int(e.path[k])
        states = sp.states(pid)
        for s in states:
            xy = sp.pos[s, :2]
            assert region(xy), (k, xy)  # an accepted slide never leaves the region
            inside += 1
        a, b = (int(x) for x in sp.pairs[pid])
        assert {a, b} == set(g.grasps[ab[k, 0]]) ^ set(g.grasps[ab[k, 1]])
    # top contacts outside the region exist, and none is in a grasp with the bottom three
    for c in range(3, len(p)):
        if not region(p[c, :2]):
            outside_seen += 1
            assert g.index([0, 1, 2, c]) < 0
    assert inside > 100 and outside_seen >= 3


def test_box_slide_that_must_leave_the_region_is_rejected(box):
    m, p, n, g, sp, e, stats = box
    ins = [c for c in range(3, len(p)) if g.index([0, 1, 2, c]) >= 0]
    a, b = ins[0], ins[1]
    # a detour over the top face through a point outside the region
    far = np.array([0.95, 0.95, 1.0]) if not region([0.95, 0.95]) else np.array([-0.95, 0.95, 1])
    assert not region(far[:2])
    pts = np.array([p[a], far, p[b]])
    mids = 0.5 * (pts[1:] + pts[:-1])
    _, _, faces = trimesh.proximity.closest_point(m, mids)
    # split the detour at the faces it crosses is not needed: the top is one plane
    detour = geodesics.Path(a, b, pts, faces, -m.face_normals[faces])
    straight = next(q for q in sp.paths if {q.a, q.b} == {a, b}) if sp.path_of(a, b) >= 0 \
        else None
    test = paths.SlidePaths(p, n, sp.contact_faces, [detour] + ([straight] if straight else []),
                            SLIDES["step"], BOX_FRICTION, sp.center, sp.scale)
    chk = check.Checker(test)
    ok = chk.one_finger(np.array([[0, 1, 2]] * len(test)), np.arange(len(test)))
    assert not ok[0]
    if straight is not None:
        assert ok[1]  # the straight slide between the same contacts holds (a convex region)
    # HiGHS agrees where it fails: exactly the samples outside the region are not FC
    for s in test.states(0):
        pos = np.vstack([p[[0, 1, 2]], test.pos[s]])
        nor = np.vstack([n[[0, 1, 2]], test.normal[s]])
        fc, _ = exact(test, pos, nor)
        if not region(test.pos[s, :2]):
            assert not fc


# --------------------------------------------------------------------------- fast paths


@pytest.fixture(scope="module", params=[0, 1])
def sphere(request):
    m = trimesh.creation.icosphere(subdivisions=3)
    m.apply_scale([1.0, 0.8, 0.6])
    p, n, face, _, _ = sample_contacts(m, 18, seed=request.param)
    g, sp, e, stats = build(m, p, n, face, cfg={"neighbours": 4, "radius": 1.0, "step": 0.1})
    return m, p, n, g, sp, e, stats


def test_one_finger_slide_edges_hold_under_highs_at_every_state(sphere):
    """The compiled check (with merged crossings) never claims a slide HiGHS rejects."""
    m, p, n, g, sp, e, stats = sphere
    assert len(e) > 50
    rng = np.random.default_rng(0)
    for k in rng.choice(len(e), size=40, replace=False):
        ga, gb = g.grasps[e.a[k]], g.grasps[e.b[k]]
        hinge = np.intersect1d(ga, gb)
        pid = int(e.path[k])
        assert set(np.setxor1d(ga, gb)) == set(sp.pairs[pid].tolist())
        for s in sp.states(pid):
            pos = np.vstack([p[hinge], sp.pos[s]])
            nor = np.vstack([n[hinge], sp.normal[s]])
            assert exact(sp, pos, nor)[0], (k, s)
        assert not np.isin(hinge, sp.near[pid]).any()


def test_slides_whose_fixed_fingers_hold_alone_hold_at_every_state(sphere):
    """A candidate whose three fixed fingers are FC alone is valid untested: HiGHS agrees."""
    m, p, n, g, sp, e, stats = sphere
    ca, cb, hinge, pid = edges.one_finger_candidates(g, sp)
    held = check.Checker(sp)._hinges_hold(hinge)
    assert 0 < held.sum() < len(held) and stats["slide1_held"] == held.sum()
    edge = set(zip(e.a.tolist(), e.b.tolist()))
    rng = np.random.default_rng(1)
    for k in rng.choice(np.flatnonzero(held), size=30, replace=False):
        assert closure.fc_reference(sp.wrenches[hinge[k]].reshape(-1, 6))[0]
        assert (int(ca[k]), int(cb[k])) in edge
        for s in sp.states(int(pid[k])):
            pos = np.vstack([p[hinge[k]], sp.pos[s]])
            nor = np.vstack([n[hinge[k]], sp.normal[s]])
            assert exact(sp, pos, nor)[0], (k, s)
    # with and without the fixed fingers' certificates, the same verdicts
    ref = check.Checker(sp, shortcuts=False)
    assert (ref.one_finger(hinge, pid) == check.Checker(sp).one_finger(hinge, pid)).all()
    assert ref.held == ref.states_held == 0


def test_states_that_hold_with_two_fixed_fingers_hold_under_highs(sphere):
    """A state certified by two fixed fingers and the moving one alone is FC (HiGHS)."""
    m, p, n, g, sp, e, stats = sphere
    ca, cb, hinge, pid = edges.one_finger_candidates(g, sp)
    chk = check.Checker(sp)
    rest = np.flatnonzero(~chk._hinges_hold(hinge))[:400]
    h, q = hinge[rest], pid[rest]
    cand = np.repeat(np.arange(len(q)), chk.counts[q])
    k = np.arange(len(cand)) - (np.cumsum(chk.counts[q]) - chk.counts[q])[cand]
    held = chk._pairs_hold(h, q, cand, k)
    assert 0 < held.sum() < len(held)
    item = chk.flat[chk.offset[q[cand]] + k]
    rng = np.random.default_rng(2)
    for r in rng.choice(np.flatnonzero(held), size=40, replace=False):
        w = chk.wrenches[np.r_[h[cand[r]], item[r]]]
        assert closure.fc_reference(w.reshape(-1, 6))[0]
        # and some two of the fixed fingers with the moving one are FC by HiGHS too
        assert any(closure.fc_reference(chk.wrenches[np.r_[h[cand[r]][[a, b]], item[r]]]
                                        .reshape(-1, 6))[0]
                   for a, b in ((0, 1), (0, 2), (1, 2)))
    assert stats["slide1_states_held"] > 0


def test_candidates_are_every_hinge_common_to_both_ends(sphere):
    m, p, n, g, sp, e, stats = sphere
    got = {(min(a, b), max(a, b)) for a, b in zip(e.a.tolist(), e.b.tolist())}
    rows = {tuple(r): i for i, r in enumerate(g.grasps.tolist())}
    want = set()
    for pid, (a, b) in enumerate(sp.pairs.tolist()):
        for r, gr in enumerate(g.grasps.tolist()):
            if a in gr and b not in gr:
                h = sorted(set(gr) - {a})
                other = rows.get(tuple(sorted(h + [b])))
                if other is not None and not np.isin(h, sp.near[pid]).any():
                    want.add((min(r, other), max(r, other)))
    assert got <= want
    assert stats["slide1_candidates"] == len(want)


def test_fc_few_and_fc_status_match_the_reference():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(30, 3))
    w = contact.primitive_wrenches(pts, -pts / np.linalg.norm(pts, axis=1)[:, None])
    rows = np.array([rng.choice(30, 4, replace=False) for _ in range(400)])
    ref, depth = closure.fc_reference_batch(w, rows)
    fc, d = closure.fc_few(w, rows)
    st = closure.fc_status(w, rows)
    assert (fc == ref).all() and np.allclose(d[fc], depth[fc], atol=1e-9)
    assert not ((st == 1) & ~ref).any() and ((st == 1) == ref)[st >= 0].all()


def test_certified_slides_are_fc_at_dense_points(sphere):
    m, p, n, g, sp, e, stats = sphere
    rng = np.random.default_rng(1)
    certified = 0
    for k in rng.choice(len(e), size=12, replace=False):
        ga, gb = g.grasps[e.a[k]], g.grasps[e.b[k]]
        pid = int(e.path[k])
        frm = int(np.setdiff1d(ga, gb)[0])
        st = moves.slide_states(sp, ga, [(frm, int(np.setdiff1d(gb, ga)[0]), pid)])
        fc, depth, ok, extra = moves.certify(sp, st)
        assert fc.all()
        if not ok:
            continue
        certified += 1
        for i in range(len(st) - 1):
            if (st.run[i] != st.run[i + 1]).any():
                continue
            for lam in np.linspace(0, 1, 25):
                pos = st.pos[i] + lam * (st.pos[i + 1] - st.pos[i])
                assert exact(sp, pos, st.normal[i])[0], (k, i, lam)
    assert certified >= 10


def test_wrenches_are_affine_along_a_stretch_in_one_face(sphere):
    """What the certificate's bisection relies on: between consecutive states in one face,
    the wrenches at any point are the ends' interpolation (so a midpoint's are their mean)."""
    m, p, n, g, sp, e, stats = sphere
    rng = np.random.default_rng(4)
    checked = 0
    for k in rng.choice(len(e), size=20, replace=False):
        ga, gb = g.grasps[e.a[k]], g.grasps[e.b[k]]
        frm = int(np.setdiff1d(ga, gb)[0])
        st = moves.slide_states(sp, ga, [(frm, int(np.setdiff1d(gb, ga)[0]), int(e.path[k]))])
        for i in range(len(st) - 1):
            if (st.run[i] != st.run[i + 1]).any():
                continue
            w0 = sp.state_wrenches(st.pos[i], st.normal[i])
            w1 = sp.state_wrenches(st.pos[i + 1], st.normal[i + 1])
            for lam in (0.5, 0.25, 0.9):
                w = sp.state_wrenches(st.pos[i] + lam * (st.pos[i + 1] - st.pos[i]),
                                      st.normal[i])
                assert np.abs(w - ((1 - lam) * w0 + lam * w1)).max() < 1e-12
                checked += 1
    assert checked > 100


def test_two_finger_candidates_are_every_pair_of_paths_to_an_fc_grasp(sphere):
    """The compiled candidates against a brute force over sets of contacts."""
    m, p, n, g, sp, e, stats = sphere
    sg = splan.SlideGraph(g, sp, e)
    row_of = {frozenset(r.tolist()): i for i, r in enumerate(g.grasps)}
    joined = {frozenset(x) for x in zip(e.a.tolist(), e.b.tolist())}
    checked = 0
    for row in range(0, len(g.grasps), max(1, len(g.grasps) // 150)):
        gs = g.grasps[row].tolist()
        want = []
        # in the kernel's order: finger, its path, a later finger, its path
        for i in range(4):
            for (ea, pa), j in itertools.product(zip(*sp.neighbours(gs[i])), range(i + 1, 4)):
                stay = [gs[r] for r in range(4) if r not in (i, j)]
                for fb, pb in zip(*sp.neighbours(gs[j])):
                    ea, fb = int(ea), int(fb)
                    if ea in gs or fb in gs or ea == fb:
                        continue
                    to = row_of.get(frozenset(stay + [ea, fb]))
                    if to is None:
                        continue
                    # one finger after the other, along two one-finger slide edges
                    via = [row_of.get(frozenset(stay + x)) for x in ([ea, gs[j]], [fb, gs[i]])]
                    if any(v is not None and {row, v} in joined and {v, to} in joined
                           for v in via):
                        continue
                    want.append((to, gs[i], ea, int(pa), gs[j], fb, int(pb)))
        rows, mv = sg.two_finger_moves(row)
        got = [(int(t),) + tuple(int(x) for x in mm.ravel()) for t, mm in zip(rows, mv)]
        assert got == want, row
        checked += len(want)
    assert checked > 100


def test_two_finger_slides_hold_at_every_state(sphere):
    m, p, n, g, sp, e, stats = sphere
    sg = splan.SlideGraph(g, sp, e)
    found = 0
    for row in range(0, len(g.grasps), max(1, len(g.grasps) // 200)):
        targets, mv = sg.two_finger_moves(row)
        for t, mm in zip(targets[:4], mv[:4]):
            ok = sg.two_finger_valid(row, mm)
            st = moves.slide_states(sp, g.grasps[row], [tuple(int(x) for x in r) for r in mm])
            fc, _ = moves.sampled_fc(sp, st, exact=True)
            if ok:
                found += 1
                assert fc.all()
                assert sorted(st.pos[-1].tolist()) == sorted(p[g.grasps[t]].tolist())
    assert found >= 5


# --------------------------------------------------------------------------- plans


def test_plans_mix_slides_and_switches_and_never_lift_more(sphere):
    m, p, n, g, sp, e, stats = sphere
    sg = splan.SlideGraph(g, sp, e)
    for s, t in search.random_queries(g, 8, seed=2):
        r = splan.plan(sg, int(s), int(t))
        base = search.min_switches(g, int(s), int(t))
        assert r.found == (base >= 0)
        if not r.found:
            continue
        assert r.lifts() <= base
        rows = [st.row for st in r.steps]
        assert rows[0] == s and rows[-1] == t
        for a, st in zip(rows, r.steps[1:]):
            before, after = set(g.grasps[a].tolist()), set(g.grasps[st.row].tolist())
            if st.kind == "switch":
                assert len(before - after) == 1 and st.release in before
            else:
                moved = {m_[0] for m_ in st.moves}
                assert before - after == moved
                assert after - before == {m_[1] for m_ in st.moves}


def test_four_finger_hand_slides_only_and_names_a_needed_lift():
    m = trimesh.creation.icosphere(subdivisions=3)
    m.apply_scale([1.0, 0.8, 0.6])
    p, n, face, _, _ = sample_contacts(m, 18, seed=0)
    # few, short slides: several slide regions
    g, sp, e, stats = build(m, p, n, face, cfg={"neighbours": 2, "radius": 0.7, "step": 0.1})
    reg = e.region
    assert stats["slide_regions"] == reg.max() + 1 >= 2
    sg = splan.SlideGraph(g, sp, e, spare_finger=False, two_finger=False)
    big = np.flatnonzero(reg == 0)
    r = splan.plan(sg, int(big[0]), int(big[-1]))
    assert r.found and r.lifts() == 0 and r.slides() >= 1
    assert all(st.kind == "slide" for st in r.steps[1:])
    other = np.flatnonzero((reg != 0) & (g.component == g.component[big[0]]))
    assert len(other)
    r = splan.plan(sg, int(big[0]), int(other[0]))
    assert not r.found and "needs a finger lift" in r.reason
    # with a spare finger the same query is answered, with a lift
    sg2 = splan.SlideGraph(g, sp, e, spare_finger=True, two_finger=False)
    r2 = splan.plan(sg2, int(big[0]), int(other[0]))
    assert r2.found and r2.lifts() >= 1
