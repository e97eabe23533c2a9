"""Elements of the real surface (geometry.mesh.surface_facets) and cones narrowed by their
deviation (continuous.cones.cone_options(narrow=...)): the guarantee that a grasp of a
narrowed piece stays force closure on the real surface (docs/design.md §7)."""

import numpy as np
import pytest
import trimesh

from regrasp import continuous
from regrasp.continuous import transfer
from regrasp.continuous.elements import _sample_region
from regrasp.geometry import mesh as gmesh
from regrasp.grasp import closure, contact

FRICTION = dict(mu=0.5, cone_edges=8, margin=0.0)


def rounded_box(power=0.3, extents=(1.0, 0.8, 0.6)):
    """A box with rounded edges and corners (a superellipsoid from an icosphere)."""
    s = trimesh.creation.icosphere(subdivisions=3)
    v = np.sign(s.vertices) * np.abs(s.vertices) ** power
    return trimesh.Trimesh(v * np.asarray(extents), s.faces, process=True)


def bumpy_sphere():
    s = trimesh.creation.icosphere(subdivisions=3)
    v = s.vertices * (1.0 + 0.05 * np.sin(3 * s.vertices[:, [0]]) * np.cos(2 * s.vertices[:, [1]]))
    return trimesh.Trimesh(v * [1.0, 0.8, 0.7], s.faces, process=True)


def flat_capsule():
    c = trimesh.creation.capsule(height=1.2, radius=0.4, count=[16, 16])
    c.apply_scale((1.0, 0.7, 0.5))
    return c


def dome():
    """A half ellipsoid on a flat base: a facet of no deviation beside curved ones."""
    s = trimesh.creation.icosphere(subdivisions=3)
    v = s.vertices * [1.0, 0.8, 0.7]
    v[:, 2] = np.maximum(v[:, 2], -0.3)  # the base: every vertex below pressed onto it
    return trimesh.Trimesh(v, s.faces, process=True)


SHAPES = {"rounded box": rounded_box, "bumpy sphere": bumpy_sphere, "flat capsule": flat_capsule,
          "dome": dome}


def surface_graph(m, count, narrowed=True, deviation=10.0, margin=True):
    """The graph over the ``count`` largest surface elements of mesh ``m``, as the
    continuous stage builds it: each region cut to where its faces lie under it, a depth
    margin for their height (or not) and each cone narrowed by its element's deviation (or
    not); the narrowing (degrees, per element) and those elements' faces."""
    fac = gmesh.surface_facets(m, deviation)
    angle, _, faces = gmesh.facet_bounds(m, fac)
    el = continuous.facet_elements(fac.normals, fac.polygons, center=m.vertices.mean(axis=0))
    el, ids, _ = el.largest(count)
    faces = [faces[i] for i in ids]
    el, _ = transfer.landing_regions(el, m.vertices, m.faces, faces)
    if not margin:
        el.delta[:] = 0.0
    narrow = angle[ids] if narrowed else np.zeros(len(ids))
    g = continuous.build_graph(el, **FRICTION, narrow=np.radians(narrow), seed=0)
    return g, narrow, faces


def contained_grasps(g, samples, seed):
    """Uniform random grasps on random tuples that some piece of ``g`` holds:
    ``(elements (n, 4), u (n, 4, 2))``."""
    rng = np.random.default_rng(seed)
    el = g.elements
    ti = rng.integers(0, len(g.tuples), size=samples)
    elements = g.tuples[ti].astype(np.int64)
    u = _sample_region(el, elements.reshape(-1), rng).reshape(samples, el.fingers, 2)
    pt = g.pieces.tuple
    starts, ends = np.searchsorted(pt, ti), np.searchsorted(pt, ti, side="right")
    held = np.zeros(samples, bool)
    for p in range(int((ends - starts).max(initial=0))):
        has = np.flatnonzero(ends - starts > p)
        inside, _ = continuous.contains(g, starts[has] + p, u[has])
        held[has[inside]] = True
    return elements[held], u[held]


def landed_fc(g, faces, m, elements, u):
    """HiGHS on the grasps with every finger moved to the closest point of its element's
    own faces of ``m``, with that face's inward normal."""
    el = g.elements
    pts = el.world(elements, u).reshape(-1, 3)
    x, n, _, _ = transfer.to_surface(m.vertices, m.faces, pts, on=(elements.ravel(), faces))
    w = contact.primitive_wrenches(x, n, mu=FRICTION["mu"], edges=FRICTION["cone_edges"],
                                   margin=FRICTION["margin"], center=el.center,
                                   radius=el.radius)
    k = el.fingers
    return np.array([closure.fc_reference(contact.grasp_wrenches(
        w, np.arange(i * k, (i + 1) * k)))[0] for i in range(len(elements))])


def border_grasps(g, count, seed):
    """Grasps on the borders of random pieces: from each piece's Chebyshev centre along a
    random direction of the finger positions to the last point inside (a row tight):
    ``(elements (n, 4), u (n, 4, 2), pieces (n,))``."""
    rng = np.random.default_rng(seed)
    el = g.elements
    U = el.fingers * (el.dim - 1)
    idx = rng.integers(0, len(g.pieces.tuple), size=count)
    sub = g.pieces.take(idx)
    A, b = continuous.piece_rows(el, g.cones, g.tuples, sub)
    z = sub.centre.copy()
    d = rng.normal(size=(count, U))
    ad = np.einsum("pmu,pu->pm", A[:, :, :U], d)
    slack = b - np.einsum("pmv,pv->pm", A, z)
    t = np.where(ad > 1e-12, slack / np.where(ad > 1e-12, ad, 1.0), np.inf).min(axis=1)
    z[:, :U] += (1.0 - 1e-9) * t[:, None] * d
    return (g.tuples[sub.tuple].astype(np.int64), z[:, :U].reshape(count, el.fingers, 2),
            idx)


def worst_moves(g, pieces, u):
    """For grasps ``u`` of balanced ``pieces``: the cone row of its balance pyramid that
    is tightest (``H_r . F_i / |H_r|`` least, ``F_i`` the piece's forces), and the move of
    every finger (normalised, each within its element's ``delta``) that lowers that row
    most; returns (moves (n, 4, 3), the forces at the moved contacts (n, 4, 3), the stress
    and elements of each)."""
    el = g.elements
    tup = g.tuples[pieces.tuple].astype(np.int64)
    x = (el.world(tup, u) - el.center) / el.radius
    S = pieces.stresses[pieces.weight] * pieces.sides[:, 0, None, None]
    H = g.cones.balance[tup]  # (n, 4, h, 3)
    Hn = H / np.linalg.norm(H, axis=3, keepdims=True)
    F = np.einsum("nij,njd->nid", S, x) - S.sum(axis=2)[:, :, None] * x
    slack = np.einsum("nird,nid->nir", Hn, F)
    n, k = len(u), el.fingers
    flat = slack.reshape(n, -1).argmin(axis=1)
    fi, r = flat // slack.shape[2], flat % slack.shape[2]
    h = Hn[np.arange(n), fi, r]  # (n, 3)
    dl = el.delta[tup]
    Si = S[np.arange(n), fi]  # (n, 4): row i of the stress
    sign = -np.sign(Si)
    sign[np.arange(n), fi] = np.sign(Si.sum(axis=1))
    moves = sign[:, :, None] * dl[:, :, None] * h[:, None, :]
    y = x + moves
    Fm = np.einsum("nij,njd->nid", S, y) - S.sum(axis=2)[:, :, None] * y
    return moves, Fm, S, tup


def moved_fc(g, narrow, elements, u, moves, rng):
    """HiGHS on the grasps with every finger moved by ``moves`` (normalised) and its
    normal turned by exactly its element's narrowing, in a random direction."""
    el = g.elements
    n = el.normal[elements].reshape(-1, 3)
    e1, e2 = contact.tangent_basis(n)
    phi = rng.uniform(0, 2 * np.pi, len(n))[:, None]
    t = np.radians(narrow[elements].reshape(-1, 1))
    turned = np.cos(t) * n + np.sin(t) * (np.cos(phi) * e1 + np.sin(phi) * e2)
    w = contact.primitive_wrenches(el.world(elements, u).reshape(-1, 3)
                                   + el.radius * moves.reshape(-1, 3), turned,
                                   mu=FRICTION["mu"], edges=FRICTION["cone_edges"],
                                   margin=FRICTION["margin"], center=el.center,
                                   radius=el.radius)
    k = el.fingers
    return np.array([closure.fc_reference(contact.grasp_wrenches(
        w, np.arange(i * k, (i + 1) * k)))[0] for i in range(len(elements))])


@pytest.mark.parametrize("name", ["flat capsule", "bumpy sphere"])
def test_pieces_hold_with_every_finger_moved_within_its_depth_margin(name):
    """The certificate itself, where it is tight: on the borders of 400 random pieces,
    every finger moved within its element's ``delta`` the way that most lowers the
    tightest cone row, the piece's own forces at the moved contacts stay in every
    balance pyramid, and the grasps, each normal also turned by the whole narrowing, are
    force closure by HiGHS. On the borders of pieces built without the margin, that move
    takes the forces out of the pyramids."""
    m = SHAPES[name]()
    rng = np.random.default_rng(5)
    g, narrow, _ = surface_graph(m, 10)
    assert g.elements.delta.max() > 0
    assert (g.pieces.kind == continuous.KIND_BALANCED).all()
    tol = 1e-9
    out0 = 0
    for graph in (g, surface_graph(m, 10, margin=False)[0]):
        elements, u, idx = border_grasps(graph, 400, seed=6)
        graph.elements.delta[:] = g.elements.delta  # moved as far either way
        moves, F, _, tup = worst_moves(graph, graph.pieces.take(idx), u)
        rows = np.einsum("nird,nid->nir", graph.cones.balance[tup], F)
        push = np.einsum("nid,nid->ni", graph.elements.normal[tup], F)
        if graph is g:
            assert (rows >= -tol).all() and (push >= continuous.MIN_PUSH - tol).all()
            fc = moved_fc(g, narrow, elements, u, moves, rng)
            assert fc.all(), f"{int((~fc).sum())} of {len(fc)} fail"
        else:
            out0 = int((rows < -tol).any(axis=(1, 2)).sum())
    assert out0 >= 100, out0


def test_landing_regions_lie_over_their_faces_within_delta():
    """Every point of a cut region lies over one of its element's faces (shapely, in the
    element's plane) and the closest point of those faces is at most ``delta`` from it
    (trimesh, 2,000 random points an element); the regions of a box's own faces are not
    cut and get no margin."""
    import shapely
    from shapely.geometry import Polygon

    rng = np.random.default_rng(7)
    cuts = 0
    for make in (flat_capsule, dome):
        m = make()
        fac = gmesh.surface_facets(m, 10.0)
        _, _, faces = gmesh.facet_bounds(m, fac)
        el = continuous.facet_elements(fac.normals, fac.polygons, center=m.vertices.mean(axis=0))
        el, ids, _ = el.largest(10)
        faces = [faces[i] for i in ids]
        cut, kept = transfer.landing_regions(el, m.vertices, m.faces, faces)
        assert (kept > 0).all() and cut.delta.max() > 0
        cuts += int((kept < 1).sum())
        for e in range(len(el)):
            u = _sample_region(cut, np.full(2000, e), rng)
            pts = cut.world(np.full(2000, e), u)
            tri = (np.asarray(m.triangles)[faces[e]] - cut.center) / cut.radius - cut.origin[e]
            under = shapely.union_all([Polygon(t) for t in tri @ cut.basis[e]])
            assert shapely.covers(under, shapely.points(u)).all()
            _, _, dist, _ = transfer.to_surface(m.vertices, m.faces, pts,
                                                on=(np.full(2000, e), faces))
            assert dist.max() <= cut.delta[e] * cut.radius * (1 + 1e-6) + 1e-12
    assert cuts >= 1
    box = trimesh.creation.box((1.0, 0.8, 0.6))
    fac = gmesh.surface_facets(box, 10.0)
    _, _, faces = gmesh.facet_bounds(box, fac)
    el = continuous.facet_elements(fac.normals, fac.polygons)
    cut, kept = transfer.landing_regions(el, box.vertices, box.faces, faces)
    assert (kept == 1).all() and np.abs(cut.delta).max() <= 1e-11
    assert np.array_equal(cut.region_b, el.region_b)


def test_every_face_under_a_surface_element_is_within_its_bounds():
    """Checked by sampling: 20 random points a face, against the recorded largest angle
    and distance; and the angle stays near the growing's tolerance."""
    rng = np.random.default_rng(0)
    for make in SHAPES.values():
        m = make()
        fac = gmesh.surface_facets(m, 10.0)
        angle, dist, faces = gmesh.facet_bounds(m, fac)
        assert len(fac) >= 8 and angle.max() <= 20.0 + 1e-9
        fn = np.asarray(m.face_normals)
        for f in np.argsort(-fac.areas)[:20]:
            tri = np.asarray(m.triangles)[faces[f]]
            ang = np.degrees(np.arccos(np.clip(fn[faces[f]] @ -fac.normals[f], -1, 1)))
            assert ang.max() <= angle[f] + 1e-9
            b = rng.dirichlet(np.ones(3), size=(len(tri), 20))
            pts = np.einsum("fsk,fkd->fsd", b, tri).reshape(-1, 3)
            d = gmesh.coarse.polygon_distance(pts, fac.polygons[f], -fac.normals[f])
            assert d.max() <= dist[f] * (1 + 1e-9) + 1e-12


def test_each_element_s_balance_cone_lies_in_the_exact_pyramid_of_every_normal_it_allows():
    """The construction itself: every extreme ray of element e's narrowed balance cone lies
    in the exact test's pyramid about every normal at e's narrowing from e's normal (200
    random ones an element), for narrowings that differ from element to element."""
    m = dome()
    g, narrow, _ = surface_graph(m, 10)
    assert narrow.max() - narrow.min() > 5  # a flat base beside curved elements
    rays = g.cones.balance_rays
    el = g.elements
    rng = np.random.default_rng(4)
    for e in range(len(el)):
        n = np.repeat(el.normal[e][None], 200, axis=0)
        e1, e2 = contact.tangent_basis(n)
        phi = rng.uniform(0, 2 * np.pi, (200, 1))
        t = np.radians(narrow[e])
        turned = np.cos(t) * n + np.sin(t) * (np.cos(phi) * e1 + np.sin(phi) * e2)
        edges = contact.cone_edges(turned, FRICTION["mu"], FRICTION["cone_edges"],
                                   FRICTION["margin"])
        h = np.cross(edges, np.roll(edges, -1, axis=1))  # the pyramid's facets
        h *= np.sign(np.einsum("pkd,pd->pk", h, turned))[:, :, None]
        r = rays[e] / np.linalg.norm(rays[e], axis=1, keepdims=True)
        assert (np.einsum("pkd,rd->prk", h, r) >= -1e-12).all(), e


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_narrowed_pieces_hold_with_any_normal_within_the_narrowing(name):
    """Every grasp a narrowed piece holds stays force closure (HiGHS) with each finger's
    normal turned to anywhere at exactly its element's narrowing from its element's."""
    m = SHAPES[name]()
    g, narrow, _ = surface_graph(m, 10)
    assert narrow.max() > 0
    elements, u = contained_grasps(g, 6000, seed=1)
    assert len(elements) >= 100
    el = g.elements
    rng = np.random.default_rng(2)
    n = el.normal[elements].reshape(-1, 3)
    e1, e2 = contact.tangent_basis(n)
    phi = rng.uniform(0, 2 * np.pi, len(n))[:, None]
    t = np.radians(narrow[elements].reshape(-1, 1))
    turned = np.cos(t) * n + np.sin(t) * (np.cos(phi) * e1 + np.sin(phi) * e2)
    w = contact.primitive_wrenches(el.world(elements, u).reshape(-1, 3), turned,
                                   mu=FRICTION["mu"], edges=FRICTION["cone_edges"],
                                   margin=FRICTION["margin"], center=el.center,
                                   radius=el.radius)
    fc = [closure.fc_reference(contact.grasp_wrenches(w, np.arange(4 * i, 4 * i + 4)))[0]
          for i in range(len(elements))]
    assert all(fc), f"{len(fc) - sum(fc)} of {len(fc)} fail"


@pytest.mark.parametrize("samples, least, shapes", [
    (3000, 150, ("rounded box", "dome")),
    pytest.param(24000, 10000, tuple(SHAPES), marks=pytest.mark.slow)])
def test_narrowed_pieces_land_on_the_real_surface_and_unnarrowed_ones_do_not(samples, least,
                                                                             shapes):
    """The guarantee as a robot meets it: grasps of narrowed pieces on four curved shapes,
    each finger moved to the closest point of its element's faces with that face's normal,
    are force closure by HiGHS, with no failure. The same graphs with cones not narrowed
    (and no depth margin) hold grasps of which some fail there (few of the random ones, deep in their pieces;
    plans, whose switches sit at the pieces' borders, fail far more often: the stage's
    transfer share, docs/design.md §7). The default case: two shapes, 150 grasps or more;
    the slow one: all four, 10,000 or more."""
    held = unheld = total = 0
    for seed, make in enumerate(SHAPES[name] for name in shapes):
        m = make()
        g, _, faces = surface_graph(m, 10)
        elements, u = contained_grasps(g, samples, seed=seed)
        fc = landed_fc(g, faces, m, elements, u)
        assert fc.all(), f"{int((~fc).sum())} of {len(fc)} fail"
        total += len(fc)
        g0, _, faces0 = surface_graph(m, 10, narrowed=False, margin=False)
        elements, u = contained_grasps(g0, 1000, seed=seed)
        fc0 = landed_fc(g0, faces0, m, elements, u)
        held += int(fc0.sum())
        unheld += int((~fc0).sum())
    assert total >= least
    assert unheld >= 1, (held, unheld)
