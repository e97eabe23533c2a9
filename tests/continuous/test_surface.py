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


def surface_graph(m, count, narrowed=True, deviation=10.0):
    """The graph over the ``count`` largest surface elements of mesh ``m``, each cone
    narrowed by its element's deviation (or not), the narrowing (degrees, per element) and
    those elements' faces."""
    fac = gmesh.surface_facets(m, deviation)
    angle, _, faces = gmesh.facet_bounds(m, fac)
    el = continuous.facet_elements(fac.normals, fac.polygons, center=m.vertices.mean(axis=0))
    el, ids, _ = el.largest(count)
    narrow = angle[ids] if narrowed else np.zeros(len(ids))
    g = continuous.build_graph(el, **FRICTION, narrow=np.radians(narrow), seed=0)
    return g, narrow, [faces[i] for i in ids]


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
    (2000, 150, ("rounded box", "dome")),
    pytest.param(24000, 10000, tuple(SHAPES), marks=pytest.mark.slow)])
def test_narrowed_pieces_land_on_the_real_surface_and_unnarrowed_ones_do_not(samples, least,
                                                                             shapes):
    """The guarantee as a robot meets it: grasps of narrowed pieces on four curved shapes,
    each finger moved to the closest point of its element's faces with that face's normal,
    are force closure by HiGHS, with no failure. The same graphs with cones not narrowed
    hold grasps of which some fail there (few of the random ones, deep in their pieces;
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
        g0, _, faces0 = surface_graph(m, 10, narrowed=False)
        elements, u = contained_grasps(g0, 1000, seed=seed)
        fc0 = landed_fc(g0, faces0, m, elements, u)
        held += int(fc0.sum())
        unheld += int((~fc0).sum())
    assert total >= least
    assert unheld >= 1, (held, unheld)
