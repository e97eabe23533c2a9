"""Continuous switching graphs of polygons and polyhedra (regrasp.continuous)."""

import itertools

import numpy as np
import pytest
import trimesh

from regrasp import continuous as C
from regrasp.continuous import cones as CN
from regrasp.continuous import edges as ED
from regrasp.continuous import elements as EL
from regrasp.continuous import pieces as PC
from regrasp.continuous import rows as RW
from regrasp.geometry import mesh as meshmod
from regrasp.geometry import polygon as polymod

SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]
TRIANGLE = [[0, 0], [1, 0], [0.5, np.sqrt(3) / 2]]
RECTANGLE = [[0, 0], [2, 0], [2, 1], [0, 1]]
LSHAPE = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]


def poly(v):
    return C.polygon_elements(polymod.check_polygon(np.asarray(v, dtype=float)))


def solid(m):
    f = meshmod.planar_facets(m)
    return C.facet_elements(f.normals, f.polygons)


@pytest.fixture(scope="module")
def graphs():
    out = {name: C.build_graph(poly(v)) for name, v in
           (("square", SQUARE), ("triangle", TRIANGLE), ("L", LSHAPE))}
    out["cube"] = C.build_graph(solid(trimesh.creation.box((2, 2, 2))))
    out["ico"] = C.build_graph(solid(trimesh.creation.icosphere(0)))
    return out


def _witnesses_fc(g, reference):
    k = g.elements.fingers
    U = np.array([g.node_witness(n) for n in range(g.n_nodes)]).reshape(g.n_nodes, k, -1)
    fc_n, _ = C.exact_fc(g, g.tuples[g.node_tuple], U, reference=reference)
    fc_e, _ = C.exact_fc(g, g.edge_elements, g.edge_witness, reference=reference)
    return fc_n, fc_e


# --------------------------------------------------------------------------- sub-cones


def test_covering_radius_against_sampled_directions():
    rng = np.random.default_rng(0)
    dirs = CN._directions(3, 20000)
    for D, dirs in ((2, CN._directions(2, 20000)), (3, dirs)):
        axes = rng.normal(size=(300, D + 1, D))
        axes /= np.linalg.norm(axes, axis=2, keepdims=True)
        R = C.covering_radius(axes)
        sampled = np.arccos(np.clip(np.einsum("pkd,yd->pyk", axes, dirs).max(axis=2),
                                    -1, 1)).max(axis=1)
        spans = R < np.pi / 2
        assert spans.any() and (~spans).any()
        # exact where the axes positively span: never below the sampled value
        assert (R[spans] >= sampled[spans] - 1e-9).all()
        assert (R[spans] - sampled[spans]).max() < 0.03
        # where they do not, some direction is at least pi/2 from all of them
        assert (sampled[~spans] > np.pi / 2 - 0.03).all()


def test_compiled_choices_match_numpy_and_every_selection_spans():
    el = solid(trimesh.creation.icosphere(0))
    cones = C.cone_options(el, 0.5)
    tuples = np.array(list(itertools.combinations(range(len(el)), 4)))[::7]
    ok, combos = C.tuple_cones_reference(cones, tuples)
    which, choice = C.tuple_cones(cones, tuples)
    got = set(zip(which.tolist(), map(tuple, choice.tolist())))
    # the compiled choices are passing, and each tuple with a passing choice has one
    for t, c in got:
        row = np.flatnonzero((combos == np.array(c)).all(axis=1))[0]
        assert ok[t, row]
    assert set(which.tolist()) == set(np.flatnonzero(ok.any(axis=1)).tolist())
    # every choice of one vector from each sub-cone positively spans R^3
    rng = np.random.default_rng(1)
    for t, c in list(got)[:200]:
        ax = cones.axis[tuples[t], list(c)]
        th = cones.theta[list(c)]
        for _ in range(20):
            v = []
            for a, h in zip(ax, th):
                e1, e2 = (x[0] for x in meshmod_tangent(a))
                phi, rr = rng.uniform(0, 2 * np.pi), np.tan(h) * np.sqrt(rng.random())
                v.append(a + rr * (np.cos(phi) * e1 + np.sin(phi) * e2))
            v = np.array(v)
            minors = np.array([(-1) ** j * np.linalg.det(np.delete(v, j, axis=0))
                               for j in range(4)])
            assert (minors > 0).all() or (minors < 0).all()


def meshmod_tangent(a):
    from regrasp.grasp import contact

    return contact.tangent_basis(a[None])


def test_sub_cones_lie_inside_the_exact_friction_pyramid():
    from regrasp.grasp import contact

    el = solid(trimesh.creation.icosphere(0))
    mu, edges, margin = 0.5, 8, 0.01
    cones = C.cone_options(el, mu, edges, margin)
    rng = np.random.default_rng(2)
    pyr = contact.cone_edges(el.normal, mu=mu, edges=edges, margin=margin)  # (E, 8, 3)
    for e in range(0, len(el), 3):
        # facet normals of the exact pyramid: f inside iff all >= 0
        g = pyr[e]
        h = np.cross(g, np.roll(g, -1, axis=0))
        h *= np.sign(h @ el.normal[e])[:, None]
        for o in range(cones.axis.shape[1] + 1):
            # every sub-cone option, then the balance pyramid
            rows = cones.rows[e, o] if o < cones.axis.shape[1] else cones.balance[e]
            f = rng.normal(size=(4000, 3))
            f = f[(f @ rows.T >= 0).all(axis=1)]
            assert len(f) > 5
            assert ((f @ h.T) > -1e-12).all()


# --------------------------------------------------------------------------- closed forms


def test_square(graphs):
    g = graphs["square"]
    # four triples of edges; each holds (it contains an opposite pair) and is one node
    assert g.stats["tuples"] == 4
    assert g.n_nodes == 4
    assert len(np.unique(g.node_tuple)) == 4
    # any two triples share two edges, and the switches between them exist
    assert len(g.all_edges()) == 6
    assert g.stats["components"] == 1
    # the stored edges are a spanning forest
    assert len(g.edges) == g.n_nodes - g.stats["components"] == 3
    fc_n, fc_e = _witnesses_fc(g, reference=True)
    assert fc_n.all() and fc_e.all()


def test_equilateral_triangle_centre_grasp(graphs):
    g = graphs["triangle"]
    assert g.n_nodes == 1 and len(g.edges) == 0
    # fingers at the edge midpoints push through the incentre: force closure, and
    # inside the computed set (a concurrent grasp)
    el = g.elements
    mids = np.array([(el.vertices[e][0] + el.vertices[e][1]) / 2 for e in range(3)])
    u = el.local(np.arange(3), mids)
    inside, _ = C.contains(g, np.arange(len(g.pieces)), np.repeat(u[None], len(g.pieces), 0))
    assert inside.any()
    fc, _ = C.exact_fc(g, np.arange(3)[None], u[None], reference=True)
    assert fc[0]


def test_frictionless_rectangle_has_no_grasp():
    # three frictionless fingers never hold a polygon, and the exact test agrees
    g = C.build_graph(poly(RECTANGLE), mu=0.0)
    assert g.n_nodes == 0
    cov = C.coverage(g, samples=500, seed=0)
    assert cov["fc"] == 0 and cov["claimed"] == 0


def test_low_friction_rectangle():
    # with little friction the pairs that hold are the opposite edges only
    # (the joining segment must lie in both narrow cones), and every triple
    # holds through its opposite pair
    g = C.build_graph(poly(RECTANGLE), mu=0.05, max_pieces=64)
    assert g.n_nodes == 4
    pair = g.pieces.kind == C.KIND_PAIR
    t = g.tuples[g.pieces.tuple[pair]]
    pr = g.pieces.pair[pair].astype(int)
    a, b = t[np.arange(len(t)), pr[:, 0]], t[np.arange(len(t)), pr[:, 1]]
    assert (np.abs(a - b) == 2).all()  # edges 0-2 and 1-3 face each other
    assert set(g.pieces.tuple[pair].tolist()) == set(range(4))
    # adjacent edges never make a pair: the corner is too far from both cones
    ok, = np.nonzero(pair)
    assert len(ok) == 4
    cov = C.coverage(g, samples=3000, seed=1)
    assert cov["false_claims"] == 0


# --------------------------------------------------------------------------- invariants


@pytest.mark.parametrize("name", ["square", "triangle", "L", "cube", "ico"])
def test_every_witness_passes_the_exact_test(graphs, name):
    g = graphs[name]
    fc_n, fc_e = _witnesses_fc(g, reference=False)
    assert fc_n.all() and fc_e.all()
    # witnesses sit inside their elements' regions
    assert g.elements.inside(g.edge_elements, g.edge_witness, tol=1e-7).all()
    # HiGHS on a subset
    k = g.elements.fingers
    sel = np.arange(0, g.n_nodes, max(1, g.n_nodes // 30))
    U = np.array([g.node_witness(n) for n in sel]).reshape(len(sel), k, -1)
    fc, _ = C.exact_fc(g, g.tuples[g.node_tuple[sel]], U, reference=True)
    assert fc.all()


def test_no_false_claims_on_random_polygons_and_polyhedra():
    rng = np.random.default_rng(5)
    shapes = []
    for _ in range(4):
        # random star-shaped (often non-convex) polygons
        n = rng.integers(5, 9)
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        rad = rng.uniform(0.5, 1.5, n)
        shapes.append(poly(np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])))
    shapes.append(solid(trimesh.creation.cylinder(1, 2, sections=8)))
    shapes.append(solid(trimesh.convex.convex_hull(rng.normal(size=(12, 3)))))
    for el in shapes:
        for mu in (0.3, 0.7):
            g = C.build_graph(el, mu=mu)
            cov = C.coverage(g, samples=1500, seed=2)
            assert cov["false_claims"] == 0, (len(el), mu, cov)


def test_compiled_lps_give_the_graph_highs_gives():
    for el in (poly(LSHAPE), solid(trimesh.creation.box((2, 2, 2)))):
        a = C.build_graph(el)
        b = C.build_graph(el, reference=True)
        assert a.n_nodes == b.n_nodes
        assert np.array_equal(a.node_tuple, b.node_tuple)
        assert np.array_equal(a.edges, b.edges)
        assert np.array_equal(a.all_edges(), b.all_edges())
        assert np.allclose(a.pieces.radius, b.pieces.radius, atol=1e-8)


def test_lps_highs_cannot_settle_drop_pieces_never_the_graph(monkeypatch):
    # a Chebyshev LP that no HiGHS setting settles (lp.Unsolved) is counted and taken as an
    # empty polytope: the graph is built without that piece or join, every claim exact
    from regrasp.continuous import lp

    el = solid(trimesh.creation.box((2, 2, 2)))
    real, calls = lp.chebyshev_reference, [0]

    def flaky(A, b, cap=lp.CAP):
        calls[0] += 1
        if calls[0] % 5 == 0:
            raise lp.Unsolved("HiGHS could not solve the Chebyshev LP (test)")
        return real(A, b, cap)

    monkeypatch.setattr(lp, "chebyshev_reference", flaky)
    g = C.build_graph(el, reference=True)
    assert g.stats["lp_unsolved"] == calls[0] // 5 > 0
    assert g.n_nodes > 0 and len(g.edges) > 0
    fc_n, fc_e = _witnesses_fc(g, reference=True)
    assert fc_n.all() and fc_e.all()


def _row_values(el, cones, tuples, pieces, z):
    """What the rows of pieces must evaluate to at points z (P, V), written
    from the definitions with world positions (not from the assembly):
    region rows ``A_e u - b_e``, then per finger ``-H g`` for the force
    direction g the piece's kind asks to be in the cone (``H g >= 0``), and
    for balanced pieces ``push - n . g``, each plus the depth margin of the elements'
    ``delta``: ``|H_r|`` times the most g can change with every contact moved by its
    delta. NaN marks padding rows."""
    k, D = el.fingers, el.dim
    d1 = D - 1
    R = el.region_A.shape[1]
    h = cones.rows.shape[2]
    h1 = h + 1
    P = len(pieces)
    out = np.full((P, k * (R + h1)), np.nan)
    tup = np.asarray(tuples)[pieces.tuple]
    for p in range(P):
        u = z[p, :k * d1].reshape(k, d1)
        q = z[p, k * d1:]
        x = (el.world(tup[p], u) - el.center) / el.radius  # normalised, as the rows
        for i in range(k):
            e = tup[p, i]
            r0 = i * (R + h1)
            real = el.region_A[e].any(axis=1)
            out[p, r0:r0 + R][real] = (el.region_A[e] @ u[i] - el.region_b[e])[real]
        kind = pieces.kind[p]
        dl = el.delta[tup[p]]
        for i in range(k):
            e = tup[p, i]
            rows = slice(i * (R + h1) + R, i * (R + h1) + R + h)
            if kind == C.KIND_CONCURRENT:
                H = cones.rows[e, pieces.choice[p, i]]
                g = pieces.sides[p, i] * (q - x[i])
                out[p, rows] = -H @ g + np.linalg.norm(H, axis=1) * dl[i]
            elif kind == C.KIND_PAIR and i in pieces.pair[p]:
                other = pieces.pair[p][1] if i == pieces.pair[p][0] else pieces.pair[p][0]
                H = cones.balance[e]
                out[p, rows] = (-H @ (x[other] - x[i])
                                + np.linalg.norm(H, axis=1) * (dl[i] + dl[other]))
            elif kind == C.KIND_BALANCED:
                S = pieces.stresses[pieces.weight[p]]
                H = cones.balance[e]
                g = pieces.sides[p, 0] * sum(S[i, j] * (x[j] - x[i]) for j in range(k))
                rho = sum(abs(S[i, j]) * (dl[i] + dl[j]) for j in range(k) if j != i)
                out[p, rows] = -H @ g + np.linalg.norm(H, axis=1) * rho
                out[p, i * (R + h1) + R + h] = C.MIN_PUSH - el.normal[e] @ g + rho
    return out


@pytest.mark.parametrize("margin", [False, True])
def test_compiled_piece_rows_match_their_definition(margin):
    rng = np.random.default_rng(3)
    for el in (poly(LSHAPE), solid(trimesh.convex.convex_hull(rng.normal(size=(12, 3))))):
        if margin:  # each element its own depth margin
            el.delta = rng.uniform(0.0, 0.05, size=len(el))
        cones = C.cone_options(el, 0.5)
        tuples = np.array(list(itertools.combinations(range(len(el)), el.fingers)))
        cand = PC._candidate_pieces(el, cones, tuples, 4, fixed=True)
        kinds = set(np.unique(cand.kind).tolist())
        assert kinds == ({C.KIND_CONCURRENT, C.KIND_PAIR, C.KIND_BALANCED} if el.dim == 2 else
                         {C.KIND_CONCURRENT, C.KIND_BALANCED})
        idx = rng.choice(len(cand), size=min(600, len(cand)), replace=False)
        sub = cand.take(idx)
        A, b = C.piece_rows(el, cones, tuples, sub)
        z = rng.normal(size=(len(sub), A.shape[2]))
        want = _row_values(el, cones, tuples, sub, z)
        got = np.einsum("pmv,pv->pm", A, z) - b
        pad = np.isnan(want)
        assert np.allclose(got[~pad], want[~pad], atol=1e-10)
        assert (~A[pad].any(axis=1)).all() and (b[pad] >= 1.0).all()
        # the ragged storage keeps exactly the non-zero rows, in order
        Ar, br, start = RW._ragged_rows(el, cones, tuples, sub)
        real = A.any(axis=2)
        assert np.array_equal(np.diff(start), real.sum(axis=1))
        assert np.array_equal(Ar, A[real]) and np.array_equal(br, b[real])
        # and the fused kernel gives the radii of the padded batch
        r, c, _ = RW._piece_cheb(el, cones, tuples, sub)
        r0, c0, _ = RW._solve(A, b)
        assert np.allclose(r, r0, atol=1e-12)


def test_balance_stresses_balance():
    from scipy.optimize import linprog

    # for random contacts, the directions g_i = sum_j S_ij (x_j - x_i) of every
    # pattern have positive magnitudes that balance in force and torque
    rng = np.random.default_rng(4)
    for k, D in ((3, 2), (4, 3)):
        for S in C.balance_stresses(k):
            x = rng.normal(size=(k, D))
            g = np.array([sum(S[i, j] * (x[j] - x[i]) for j in range(k)) for i in range(k)])
            if D == 2:
                tq = (x[:, 0] * g[:, 1] - x[:, 1] * g[:, 0])[None]
            else:
                tq = np.cross(x, g).T
            M = np.vstack([g.T, tq])  # wrench of each unit magnitude, (3 or 6, k)
            # magnitudes of at least 1 that balance them
            res = linprog(np.zeros(k), A_eq=M, b_eq=np.zeros(len(M)), bounds=[(1, None)] * k,
                          method="highs")
            assert res.status == 0, S
            assert np.abs(M @ res.x).max() < 1e-7


def test_fitted_stresses_match_highs_and_their_grasps_are_force_closure():
    from regrasp.continuous import lp
    from regrasp.kernels import pieces as _kpieces

    rng = np.random.default_rng(8)
    el = solid(trimesh.creation.box((2, 2, 2)))
    cones = C.cone_options(el, 0.5)
    tuples = np.array(list(itertools.combinations(range(len(el)), 4)))
    which = rng.integers(0, len(tuples), 300)
    elements = tuples[which]
    u = EL._sample_region(el, elements.reshape(-1), rng).reshape(300, 4, 2)
    x = el.origin[elements] + np.einsum("lkij,lkj->lki", el.basis[elements], u)
    st = np.zeros(300, np.int8)
    r = np.zeros(300)
    cv = np.zeros((300, 6))
    # without the rotation screen: every grasp gets its LP
    _kpieces.fit_stresses(PC._geometry(el, cones), np.zeros((len(el), 0, 3)),
                          np.ascontiguousarray(elements), np.ascontiguousarray(x), lp.CAP, st,
                          r, cv)
    assert (st == 1).all()
    pairs = list(itertools.combinations(range(4), 2))
    for t in range(60):
        # the same LP written out: -H F_i(c) <= 0, -n . F_i(c) <= 0, |c| <= 1
        rows = []
        for i in range(4):
            Fc = np.zeros((3, 6))
            for p_, (a, b) in enumerate(pairs):
                if i in (a, b):
                    Fc[:, p_] = x[t, b if i == a else a] - x[t, i]
            H = np.vstack([cones.balance[elements[t, i]], el.normal[elements[t, i]]])
            rows.append(-H @ Fc)
        A = np.vstack(rows + [np.eye(6), -np.eye(6)])
        b = np.r_[np.zeros(4 * (cones.balance.shape[1] + 1)), np.ones(12)]
        ref, _ = lp.chebyshev_reference(A, b)
        assert abs(ref - r[t]) < 1e-9
    # a stress with forces strictly inside the (shrunk) cones: force closure
    good = r > C.FIT_MIN_RADIUS
    assert good.sum() > 50
    g = C.build_graph(el)
    fc, _ = C.exact_fc(g, elements[good], u[good], reference=True)
    assert fc.all()


def test_fitted_stresses_with_depth_margins_match_highs_and_hold_their_grasps():
    """With elements' depth margins, a fitted stress is the Chebyshev centre (HiGHS, the LP
    written out with the first fit's signs kept) of the stresses whose forces keep
    ``|H_r| sum_j |c_ij| (delta_i + delta_j)`` to spare, so its balanced piece, margin
    included, holds the grasp it was fitted to; without margins it is the plain fit."""
    from regrasp.continuous import lp
    from regrasp.kernels import pieces as _kpieces

    rng = np.random.default_rng(9)
    el = solid(trimesh.creation.box((2, 2, 2)))
    cones = C.cone_options(el, 0.5)
    tuples = np.array(list(itertools.combinations(range(len(el)), 4)))
    n = 300
    elements = np.ascontiguousarray(tuples[rng.integers(0, len(tuples), n)])
    u = EL._sample_region(el, elements.reshape(-1), rng).reshape(n, 4, 2)
    x = np.ascontiguousarray(el.origin[elements]
                             + np.einsum("lkij,lkj->lki", el.basis[elements], u))
    out = []
    for delta in (np.zeros(len(el)), rng.uniform(0.0, 0.03, len(el))):
        el.delta = delta
        st, r, cv = np.zeros(n, np.int8), np.zeros(n), np.zeros((n, 6))
        _kpieces.fit_stresses(PC._geometry(el, cones), np.zeros((len(el), 0, 3)), elements, x,
                              lp.CAP, st, r, cv)
        out.append((st, r, cv))
    (st0, r0, c0), (st1, r1, c1) = out
    assert (st0 == 1).all() and (st1 == 1).all()
    assert (r1 <= r0 + 1e-12).all() and ((r1 > C.FIT_MIN_RADIUS).sum() > 30)
    assert ((r0 > C.FIT_MIN_RADIUS) & (r1 <= 0)).any()  # the margin costs some grasps
    pairs = list(itertools.combinations(range(4), 2))
    h = cones.balance.shape[1]
    for t in np.flatnonzero(r1 > C.FIT_MIN_RADIUS)[:40]:
        A, b = _stress_lp(el, cones, elements[t], x[t])
        sig = np.where(c0[t] >= 0, 1.0, -1.0)
        for i in range(4):
            H = np.vstack([cones.balance[elements[t, i]], el.normal[elements[t, i]]])
            for q, (a, c) in enumerate(pairs):
                if i in (a, c):
                    A[i * (h + 1):(i + 1) * (h + 1), q] += (np.linalg.norm(H, axis=1) * sig[q]
                                                          * el.delta[elements[t, [a, c]]].sum())
        A = np.vstack([A, -np.diag(sig)])
        b = np.r_[b, np.zeros(6)]
        ref, _ = lp.chebyshev_reference(A, b)
        assert abs(ref - r1[t]) < 1e-9
        # the piece of that stress holds its grasp with the margin (fill_piece's rows)
        S = np.zeros((4, 4))
        S[np.triu_indices(4, 1)] = c1[t]
        S = S + S.T
        for i in range(4):
            F = sum(S[i, j] * (x[t, j] - x[t, i]) for j in range(4))
            rho = sum(abs(S[i, j]) * (el.delta[elements[t, i]] + el.delta[elements[t, j]])
                      for j in range(4) if j != i)
            H = cones.balance[elements[t, i]]
            assert (H @ F >= np.linalg.norm(H, axis=1) * rho - 1e-12).all()


def _stress_lp(el, cones, elements, x):
    """The stress fit of one grasp as a dense LP (as the kernel poses it)."""
    pairs = list(itertools.combinations(range(4), 2))
    rows = []
    for i in range(4):
        Fc = np.zeros((3, 6))
        for p_, (a, b) in enumerate(pairs):
            if i in (a, b):
                Fc[:, p_] = x[b if i == a else a] - x[i]
        H = np.vstack([cones.balance[elements[i]], el.normal[elements[i]]])
        rows.append(-H @ Fc)
    A = np.vstack(rows + [np.eye(6), -np.eye(6)])
    b = np.r_[np.zeros(4 * (cones.balance.shape[1] + 1)), np.ones(12)]
    return A, b


def test_pyramid_rays_are_the_balance_pyramids_edges():
    el = solid(trimesh.convex.convex_hull(np.random.default_rng(3).normal(size=(12, 3))))
    for edges in (3, 5, 8, 12):
        cones = C.cone_options(el, 0.5, cone_edges=edges)
        rays = cones.balance_rays
        # in the cone, on two of its facets, and every pyramid edge among them
        dots = np.einsum("ehd,erd->ehr", cones.balance, rays)
        assert dots.min() > -1e-12
        assert ((np.abs(dots) < 1e-12).sum(axis=1) >= 2).all()
        m = min(edges, CN.PYRAMID_SIDES) if edges <= CN.PYRAMID_SIDES else CN.PYRAMID_SIDES
        for e in range(len(el)):
            assert len(np.unique(np.round(rays[e], 9), axis=0)) == m


def test_rotation_screen_sets_aside_only_grasps_without_a_stress():
    """Grasps the screen proves stress-free have Chebyshev radius 0 by HiGHS, and every
    other grasp gets the same stress as without the screen."""
    from regrasp.continuous import lp
    from regrasp.kernels import pieces as _kpieces

    rng = np.random.default_rng(21)
    screened = 0
    for shape in range(6):
        pts = rng.normal(size=(10 + shape, 3)) * rng.uniform(0.3, 1.5, size=3)
        el = solid(trimesh.convex.convex_hull(pts))
        cones = C.cone_options(el, rng.uniform(0.2, 0.8))
        tuples = np.array(list(itertools.combinations(range(len(el)), 4)))
        n = 400
        elements = np.ascontiguousarray(tuples[rng.integers(0, len(tuples), n)])
        u = EL._sample_region(el, elements.reshape(-1), rng).reshape(n, 4, 2)
        x = np.ascontiguousarray(el.origin[elements]
                                 + np.einsum("lkij,lkj->lki", el.basis[elements], u))
        out = []
        for rays in (np.zeros((len(el), 0, 3)), cones.balance_rays):
            st, r, cv = np.zeros(n, np.int8), np.zeros(n), np.zeros((n, 6))
            _kpieces.fit_stresses(PC._geometry(el, cones), rays, elements, x, lp.CAP, st, r, cv)
            out.append((st, r, cv))
        (st0, r0, c0), (st1, r1, c1) = out
        cut = st1 == _kpieces.NO_STRESS
        assert not (st0 == _kpieces.NO_STRESS).any()
        assert np.array_equal(st0[~cut], st1[~cut]) and np.array_equal(r0[~cut], r1[~cut])
        assert np.array_equal(c0[~cut], c1[~cut])
        assert (r1[cut] == 0).all() and (c1[cut] == 0).all()
        for t in np.flatnonzero(cut)[:40]:
            ref, _ = lp.chebyshev_reference(*_stress_lp(el, cones, elements[t], x[t]))
            assert ref < 1e-9
        screened += int(cut.sum())
    assert screened > 300


def test_fitted_stresses_are_the_same_with_the_screen():
    el = solid(trimesh.convex.convex_hull(np.random.default_rng(5).normal(size=(11, 3))))
    cones = C.cone_options(el, 0.5)
    tuples = np.array(list(itertools.combinations(range(len(el)), 4)))
    live = np.arange(len(tuples))
    a = PC._fitted(el, cones, tuples, live, 6, np.random.default_rng(1))
    b = PC._fitted(el, cones, tuples, live, 6, np.random.default_rng(1), screen=False)
    assert len(a[0]) > 20
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_compiled_boxes_match_highs():
    from regrasp.continuous import lp

    rng = np.random.default_rng(12)
    for el in (poly(LSHAPE), solid(trimesh.convex.convex_hull(rng.normal(size=(9, 3))))):
        g = C.build_graph(el, mu=0.7)
        P = len(g.pieces)
        idx = rng.choice(P, size=min(40, P), replace=False)
        U = el.fingers * (el.dim - 1)
        box = np.zeros((P, U, 2))
        ED._boxes(el, g.cones, g.tuples, g.pieces, box, np.zeros(P, bool), idx)
        A, b = C.piece_rows(el, g.cones, g.tuples, g.pieces.take(idx))
        for t in range(len(idx)):
            used = A[t].any(axis=0)
            for j in range(U):
                for side, sgn in ((0, -1.0), (1, 1.0)):
                    c = np.zeros(used.sum())
                    c[j] = sgn
                    v, _ = lp._maximize_reference(A[t][:, used], b[t], c, used.sum())
                    assert abs(sgn * v - box[idx[t], j, side]) < 1e-8


def _edge_records(g, lazy=False):
    """The stored edges as (node_a, node_b, elements, z, pieces) records, or
    (``lazy``) every edge that :meth:`edges_of` finds."""
    if lazy:
        return {(r[0], r[1]): r for n in range(g.n_nodes) for _, r in g.edges_of(n)}.values()
    return [(int(a), int(b), g.edge_elements[e], g.edge_z[e], g.edge_pieces[e])
            for e, (a, b) in enumerate(g.edges)]


def _edge_witnesses_in_both_pieces(g, lazy=False, sample=None):
    """Every edge's witness z satisfies the rows of both its pieces, and its
    switching grasp passes the exact test (HiGHS) with either finger set; with
    ``sample``, that many edges drawn at random (seeded) are checked."""
    el = g.elements
    k, D = el.fingers, el.dim
    d1 = D - 1
    bad = 0
    records = list(_edge_records(g, lazy))
    if sample is not None and sample < len(records):
        pick = np.random.default_rng(0).choice(len(records), sample, replace=False)
        records = [records[i] for i in np.sort(pick)]
    for na, nb, ee, z_, pp in records:
        ta = g.tuples[g.node_tuple[na]]
        tb = g.tuples[g.node_tuple[nb]]
        da = int(np.flatnonzero(ta == ee[k - 1])[0])
        db = int(np.flatnonzero(tb == ee[k])[0])
        maps = ED._hinge_maps(k, d1, D, da, db)
        for side in range(2):
            A, b = C.piece_rows(el, g.cones, g.tuples, g.pieces.take(pp[side:side + 1]))
            z = z_[maps[side]]
            bad += int((A[0] @ z > b[0] + 1e-7).any())
        w = z_[:(k + 1) * d1].reshape(k + 1, d1)
        fc, _ = C.exact_fc(g, np.array([ee[:k], np.r_[ee[:k - 1], ee[k]]]),
                           np.array([w[:k], np.r_[w[:k - 1], w[k:]]]), reference=True)
        bad += int((~fc).sum())
    return bad


@pytest.mark.slow
def test_compiled_edge_search_gives_the_edges_highs_gives():
    # a polyhedron with more pieces per node than the cube: the cheap and
    # joint kernels, the lazy boxes and HiGHS must agree on every edge
    # (the hull of 7 points: 10 facets, 127 stored edges, 1,063 in all; HiGHS finds
    # every edge of the hull of 9 in 32 s, of this one in 6 s)
    rng = np.random.default_rng(11)
    el = solid(trimesh.convex.convex_hull(rng.normal(size=(7, 3))))
    a = C.build_graph(el, mu=0.7, adapt=False)
    b = C.build_graph(el, mu=0.7, reference=True, adapt=False)
    assert a.stats["edges"] > 100
    assert np.array_equal(a.node_tuple, b.node_tuple)
    assert np.array_equal(a.edges, b.edges)
    every = a.all_edges()
    assert np.array_equal(every, b.all_edges())
    assert a.hinges.ctx[4].lps > 0  # the joint search ran, with its boxes
    # the forest spans: its components are those of every edge
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    adj = coo_matrix((np.ones(len(every)), (every[:, 0], every[:, 1])), shape=(a.n_nodes,) * 2)
    assert connected_components(adj, directed=False)[0] == a.stats["components"]
    assert {tuple(e) for e in a.edges.tolist()} <= {tuple(e) for e in every.tolist()}
    for g in (a, b):
        # every stored edge (the forest), and 300 of those the lazy search finds (HiGHS
        # checks each edge's switch twice: 12 ms an edge)
        assert _edge_witnesses_in_both_pieces(g) == 0
        assert _edge_witnesses_in_both_pieces(g, lazy=True, sample=300) == 0


def _claimed_by_node(g, node, elements, u):
    """Whether grasps (G, k) on the node's tuple lie in some piece of the node."""
    pieces = np.flatnonzero(g.piece_node == node)
    G = len(u)
    got = np.zeros(G, dtype=bool)
    for p in pieces:
        inside, _ = C.contains(g, np.full(G, p), u)
        got |= inside
    return got


def test_edges_against_brute_force_sampling():
    # on the L-shape: for every pair of nodes on triples sharing two edges,
    # sample 4-finger grasps; a sample whose two sub-grasps lie in the two
    # nodes proves an edge, which the graph must have
    g = C.build_graph(poly(LSHAPE))
    el = g.elements
    rng = np.random.default_rng(3)
    edges = {tuple(e) for e in g.all_edges().tolist()}
    for a, b in itertools.combinations(range(g.n_nodes), 2):
        ta, tb = g.tuples[g.node_tuple[a]], g.tuples[g.node_tuple[b]]
        if len(set(ta) & set(tb)) != 2:
            continue
        four = sorted(set(ta) | set(tb))
        u4 = EL._sample_region(el, np.repeat(np.array(four)[None], 3000, 0).ravel(),
                              rng).reshape(3000, 4, 1)
        ia = [four.index(e) for e in ta]
        ib = [four.index(e) for e in tb]
        both = _claimed_by_node(g, a, ta, u4[:, ia]) & _claimed_by_node(g, b, tb, u4[:, ib])
        if both.any():
            assert (a, b) in edges
    # and every edge's witness lies in both nodes
    for a, b, ee, z, _ in _edge_records(g, lazy=True):
        w = z[:4].reshape(4, 1)
        ta, tb = g.tuples[g.node_tuple[a]], g.tuples[g.node_tuple[b]]
        pos = {int(e): w[i] for i, e in enumerate(ee[:2])}
        ua = np.array([pos.get(int(e), w[2]) for e in ta])[None]
        ub = np.array([pos.get(int(e), w[3]) for e in tb])[None]
        assert _claimed_by_node(g, a, ta, ua)[0]
        assert _claimed_by_node(g, b, tb, ub)[0]


def _recount_coverage(g, samples, seed):
    """The exact test (HiGHS) and the claims (every piece on the grasp's
    tuple asked) of the grasps :func:`C.coverage` samples (drawn as it draws
    them): (fc, claimed), (samples,) bool each."""
    el = g.elements
    rng = np.random.default_rng(seed)
    ti = rng.integers(0, len(g.tuples), size=samples)
    elements = g.tuples[ti].astype(np.int64)
    u = EL._sample_region(el, elements.reshape(-1), rng).reshape(samples, el.fingers, -1)
    fc, _ = C.exact_fc(g, elements, u, reference=True)
    s, p = np.nonzero(ti[:, None] == g.pieces.tuple[None, :])
    inside, _ = C.contains(g, p, u[s])
    claimed = np.bincount(s[inside], minlength=samples) > 0
    # the others, one at a time: where the grasp's trail of own pieces meets a
    # stored piece, the meeting point is in that piece and every slide of the
    # trail is force closure all the way (HiGHS)
    k, d1 = el.fingers, el.dim - 1
    for t in np.flatnonzero(~claimed):
        piece, z, trail = C.reach(g, ti[t:t + 1], u[t:t + 1])
        if piece[0] < 0:
            continue
        assert g.pieces.tuple[piece[0]] == ti[t]
        meet = z[0, :k * d1].reshape(1, k, d1)
        assert C.contains(g, piece, meet)[0][0]
        way = np.vstack([u[t].reshape(1, -1), trail[0], meet.reshape(1, -1)])
        s_ = np.linspace(0, 1, 9)[:, None]
        path = np.concatenate([(1 - s_) * a + s_ * b for a, b in zip(way[:-1], way[1:])])
        fc_path, _ = C.exact_fc(g, np.repeat(elements[t:t + 1], len(path), 0),
                                path.reshape(-1, k, d1), reference=True)
        assert fc_path.all()
        claimed[t] = True
    return fc, claimed


_RECOUNTS = {}


def _recounted(graphs, name, samples, seed):
    """:func:`_recount_coverage` of ``graphs[name]``, once per module: the cube's serves
    both the coverage test and its floor (read-only arrays)."""
    key = (name, samples, seed)
    if key not in _RECOUNTS:
        fc, claimed = _recount_coverage(graphs[name], samples, seed)
        fc.flags.writeable = claimed.flags.writeable = False
        _RECOUNTS[key] = fc, claimed
    return _RECOUNTS[key]


# slow: over 10 s (fast suite under 3 minutes); CI runs it
@pytest.mark.slow
def test_cube_coverage(graphs):
    g = graphs["cube"]
    cov = C.coverage(g, samples=2000, seed=0)
    assert cov["false_claims"] == 0
    assert cov["fc"] > 500
    # 7.5 % when written with pieces alone (0.8 % with concurrent and
    # rank-one pieces only); 78 % with the balance pyramid and own pieces
    assert cov["coverage"] > 0.05
    assert cov["contained"] <= cov["covered"]
    # the counts are those of its samples, recounted here one grasp at a time
    fc, claimed = _recounted(graphs, "cube", 2000, 0)
    assert cov["fc"] == fc.sum() and cov["claimed"] == claimed.sum()
    assert cov["covered"] == (fc & claimed).sum()
    assert cov["coverage"] == (fc & claimed).sum() / fc.sum()
    # two sides of a cube never balance four fingers alone: no tuple without
    # an opposite pair of faces holds
    for t in g.tuples[g.node_tuple]:
        n = g.elements.normal[t]
        assert (n @ n.T < -0.99).any()


def test_no_false_claims_on_ten_thousand_samples_of_a_random_polyhedron():
    # the compiled exact test (HiGHS where undecided) on 10,000 uniform grasps
    # of a polyhedron no other test uses: none that the graph holds fails it
    rng = np.random.default_rng(2026)
    g = C.build_graph(solid(trimesh.convex.convex_hull(rng.normal(size=(14, 3)) * [1, 0.8, 0.6])))
    cov = C.coverage(g, samples=10000, seed=4)
    assert cov["samples"] == 10000 and cov["fc"] > 1000
    assert cov["false_claims"] == 0
    assert cov["covered"] > cov["contained"]  # own pieces and hops hold more


# slow: over 10 s (fast suite under 3 minutes); CI runs it
@pytest.mark.slow
@pytest.mark.parametrize("name", ["cube", "ico"])
def test_solid_coverage_floor_from_the_own_piece_guarantee(graphs, name):
    # a grasp whose own piece (its most robust stress) holds the centre of a
    # stored piece of its tuple meets that piece, so the graph must hold it:
    # decided here by evaluating the own piece's rows at the centres, not by
    # the joint LPs of reach; every such sample must be held
    g = graphs[name]
    el = g.elements
    k, d1 = el.fingers, el.dim - 1
    n = 2000
    rng = np.random.default_rng(0)
    ti = rng.integers(0, len(g.tuples), size=n)
    elements = g.tuples[ti].astype(np.int64)
    u = EL._sample_region(el, elements.reshape(-1), rng).reshape(n, k, d1)
    fc, claimed = _recounted(graphs, name, n, 0)
    ok, S = C.own_pieces(g, ti, u)
    idx = np.flatnonzero(ok)
    A, b = C.piece_rows(el, g.cones, g.tuples, PC._balanced(ti[idx], S[idx]))
    floor = np.zeros(n, dtype=bool)
    pt = g.pieces.tuple
    for j, t in enumerate(idx):
        lo, hi = np.searchsorted(pt, ti[t]), np.searchsorted(pt, ti[t], side="right")
        c = g.pieces.centre[lo:hi, :k * d1]
        inside = (c @ A[j][:, :k * d1].T <= b[j][None] - 1e-9).all(axis=1)
        floor[t] = inside.any()
    assert floor.sum() > 20
    assert fc[floor].all() and claimed[floor].all()


def test_bridging_pieces_join_nodes_and_are_force_closure():
    # the regular tetrahedron's one tuple: its pieces fall into several
    # nodes; trails of own pieces between them are stored and join some
    from regrasp.geometry import shapes

    g = C.build_graph(solid(shapes.regular_tetrahedron()))
    nb = g.stats["bridge_pieces"]
    assert nb >= 1
    P = len(g.pieces)
    # every piece's centre, the bridges' too, passes the exact test
    k, d1 = g.elements.fingers, g.elements.dim - 1
    u = g.pieces.centre[:, :k * d1].reshape(P, k, d1)
    fc, _ = C.exact_fc(g, g.tuples[g.pieces.tuple], u, reference=True)
    assert fc.all()
    # a bridge piece is never a node of its own: it joins a node's pieces
    sizes = np.bincount(g.piece_node)
    bridged = np.flatnonzero(g.pieces.weight >= len(g.pieces.stresses) - nb)
    assert (sizes[g.piece_node[bridged]] >= 2).all()
    # every join point lies in both of its pieces
    for (a, b), z in g.joins.items():
        for p_, zz in zip((a, b), slide_join(g, a, b)):
            assert C.contains(g, [p_], zz[None, :k * d1].reshape(1, k, d1))[0][0]


def slide_join(g, a, b):
    from regrasp.continuous import plans as slide

    return slide._join_point(g, a, b)


def test_square_coverage_floor_from_the_pair_guarantee(graphs):
    # two fingers on opposite sides whose segment lies in both (shrunk) cones
    # are force closure on their own (Nguyen), and every triple of the
    # square's sides holds one opposite pair, whose pair piece is stored:
    # every sampled grasp meeting that closed-form condition must be held
    g = graphs["square"]
    el = g.elements
    assert (g.pieces.kind == C.KIND_PAIR).sum() >= len(g.tuples)
    rng = np.random.default_rng(0)
    n = 3000
    ti = rng.integers(0, len(g.tuples), size=n)
    elements = g.tuples[ti].astype(np.int64)
    u = EL._sample_region(el, elements.reshape(-1), rng).reshape(n, 3, 1)
    x = el.world(elements, u)  # (n, 3, 2), the unit square
    tan = C.SHRINK * 0.5 * (1 - 0.01)  # the graph's mu and margin (defaults)
    floor = np.zeros(n, dtype=bool)
    for i, j in itertools.combinations(range(3), 2):
        d = x[:, j] - x[:, i]
        opposite = (el.normal[elements[:, i]] * el.normal[elements[:, j]]).sum(axis=1) < -0.99
        across = np.abs(d).max(axis=1)  # 1 between opposite sides
        along = np.abs(d).min(axis=1)
        floor |= opposite & (along < 0.999 * tan * across)
    fc, claimed = _recount_coverage(g, samples=n, seed=0)
    assert floor.sum() > 300
    assert fc[floor].all() and claimed[floor].all()
    cov = C.coverage(g, samples=n, seed=0)
    assert cov["covered"] >= floor.sum()


def test_polygon_coverage_is_high(graphs):
    for name in ("square", "L"):
        cov = C.coverage(graphs[name], samples=3000, seed=0)
        assert cov["false_claims"] == 0
        assert cov["coverage"] > 0.9


def test_element_checks():
    with pytest.raises(ValueError, match="at least 4 elements"):
        C.build_graph(C.facet_elements(np.eye(3), [np.eye(3)] * 3))
    with pytest.raises(ValueError, match="max_tuples"):
        C.build_graph(poly(LSHAPE), max_tuples=5)


def test_balanced_pieces_skip_tuples_whose_contacts_could_be_collinear():
    alpha = 0.4
    # normals all near the x axis (four walls crossed by one line, as through
    # a torus' hole): collinear contacts with forces along the line are
    # balanced but not force closure, so these tuples get no balanced pieces
    n = np.array([[1, 0, 0], [-1, 0.1, 0], [1, 0, 0.1], [-1, -0.1, 0]], float)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert PC._line_prone(n[None], alpha)[0]
    cube_sides = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], float)
    assert not PC._line_prone(cube_sides[None], alpha)[0]


@pytest.mark.slow
def test_coarse_torus_plans_pass_the_exact_test():
    # a non-convex solid where a line crosses four facets: every witness and
    # every plan grasp must still be force closure
    from regrasp.continuous import plans as slide

    m = trimesh.creation.torus(1.0, 0.45, major_sections=6, minor_sections=4)
    g = C.build_graph(solid(m))
    assert g.n_nodes > 0
    fc_n, fc_e = _witnesses_fc(g, reference=False)
    assert fc_n.all() and fc_e.all()
    assert C.coverage(g, samples=2000, seed=0)["false_claims"] == 0
    rng = np.random.default_rng(0)
    plans = []
    for _ in range(8):
        a, b = rng.choice(g.n_nodes, size=2, replace=False)
        r = slide.plan(g, g.positions(g.tuples[g.node_tuple[a]], g.node_witness(a)),
                       g.positions(g.tuples[g.node_tuple[b]], g.node_witness(b)))
        if g.node_component[a] != g.node_component[b]:
            assert not r.found and "different components" in r.reason
            continue
        # witnesses of one component: there is a plan, and it passed its checks
        assert r.found and r.verified, r.reason
        plans.append(r)
    # plans that switch and slide were examined (8 of 8 when written: one component)
    assert len(plans) >= 4
    assert all(r.switches >= 1 for r in plans) and sum(r.slides for r in plans) >= 1
    # and every step's grasp passes the exact test (HiGHS), again, here
    for r in plans:
        els = np.array([s.elements for s in r.steps])
        u = np.array([g.elements.local(s.elements, s.positions) for s in r.steps])
        fc, _ = C.exact_fc(g, els, u, reference=True)
        assert fc.all()


def test_coverage_interval_is_the_wilson_interval():
    from scipy.stats import binomtest

    from regrasp.continuous.coverage import wilson_interval

    for k, n in ((0, 10), (3, 10), (10, 10), (57, 1133), (1, 2000)):
        ci = binomtest(k, n).proportion_ci(0.95, method="wilson")
        assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12), (k, n)
    assert all(np.isnan(wilson_interval(0, 0)))
    # it holds the true share about 95 % of the time (seeded binomial draws)
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(2000):
        k = rng.binomial(300, 0.2)
        low, high = wilson_interval(k, 300)
        hits += low <= 0.2 <= high
    assert 0.93 <= hits / 2000 <= 0.97
