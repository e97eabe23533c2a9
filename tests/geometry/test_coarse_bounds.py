"""The bounds of a coarse model's facets (regrasp.geometry.mesh.facet_bounds), by sampling."""

import numpy as np
import pytest
import trimesh

from regrasp.geometry import mesh as meshmod


def _curved():
    capsule = trimesh.creation.capsule(height=2.0, radius=0.25, count=[24, 24])
    capsule.apply_scale((1.0, 0.6, 0.08))  # the flattened capsule of the continuous issue
    ell = trimesh.creation.icosphere(subdivisions=3)
    ell.apply_scale((1.0, 0.7, 0.4))
    torus = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=24,
                                   minor_sections=12)
    return {"capsule": capsule, "ellipsoid": ell, "torus": torus}


def _to_polygon(points, polygon, normal):
    """A reference distance to a convex planar polygon: its plane, and shapely in the plane."""
    from shapely.geometry import Point, Polygon

    n = normal / np.linalg.norm(normal)
    u = polygon[1] - polygon[0]
    u -= (u @ n) * n
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    c = polygon[0]
    ring = Polygon(np.column_stack([(polygon - c) @ u, (polygon - c) @ v]))
    h = (points - c) @ n
    e = np.array([ring.distance(Point(x, y)) for x, y in
                  np.column_stack([(points - c) @ u, (points - c) @ v])])
    return np.hypot(h, e)


@pytest.mark.parametrize("name", ["capsule", "ellipsoid", "torus"])
def test_every_face_under_a_facet_is_within_its_recorded_bounds(name):
    # 20 random points of every face (and its corners) are within max_distance of the
    # facet's polygon by an independent distance (shapely in the plane), and every face's
    # normal within max_angle_deg of the facet's; the bounds are attained (up to the
    # sampling), so they are not loose
    m = _curved()[name]
    coarse, facets, _ = meshmod.coarse_model(m, max_facets=40, max_error=0.05)
    angle, dist, faces = meshmod.facet_bounds(m, facets)
    rng = np.random.default_rng(3)
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    assert sorted(np.concatenate(faces).tolist()) == sorted(
        np.flatnonzero(facets.face_facet >= 0).tolist())
    seen_angle, seen_dist = np.zeros(len(faces)), np.zeros(len(faces))
    for f, under in enumerate(faces):
        if not len(under):
            continue
        out = -facets.normals[f]
        cos = np.clip(m.face_normals[under] @ out, -1, 1)
        ang = np.degrees(np.arccos(cos))
        assert ang.max() <= angle[f] + 1e-9
        seen_angle[f] = ang.max()
        b = rng.dirichlet(np.ones(3), size=(len(under), 20))
        pts = np.einsum("fsk,fkd->fsd", b, V[F[under]]).reshape(-1, 3)
        pts = np.vstack([pts, V[F[under]].reshape(-1, 3)])
        d = _to_polygon(pts, np.asarray(facets.polygons[f]), out)
        assert d.max() <= dist[f] * (1 + 1e-9) + 1e-12, (f, d.max(), dist[f])
        seen_dist[f] = d.max()
    assert np.allclose(seen_angle, angle) and np.allclose(seen_dist, dist, rtol=1e-6)
    # the departure the coarse model hides on a curved object: tens of degrees
    assert angle.max() > 20
