"""Geodesic paths between contacts on a mesh (regrasp.discrete.slides.geodesics; docs/design.md §9)."""

import numpy as np
import pytest
import trimesh

from regrasp.discrete.slides import geodesics as surface
from regrasp.geometry.mesh import sample_contacts


def cube(subdivisions=2):
    m = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    for _ in range(subdivisions):
        m = m.subdivide()
    return m


def on_cube(points):
    """Inward normals and faces of points on the cube's sides (by the side they are on)."""
    m = cube()
    _, _, face = trimesh.proximity.closest_point(m, points)
    return m, face


@pytest.fixture(scope="module")
def sphere_surface():
    m = trimesh.creation.icosphere(subdivisions=4)
    p, n, face, _, _ = sample_contacts(m, 40, seed=3)
    return m, surface.Surface(m.vertices, m.faces, p, face), p


def test_paths_start_and_end_at_the_contacts_and_lie_in_their_faces(sphere_surface):
    m, s, p = sphere_surface
    pairs = [(0, 1), (2, 7), (5, 30), (11, 12), (39, 0)]
    for (a, b), path in zip(pairs, s.paths(pairs)):
        assert (path.points[0] == p[a]).all() and (path.points[-1] == p[b]).all()
        assert len(path.faces) == len(path.points) - 1
        assert np.allclose(path.normals, -m.face_normals[path.faces], atol=1e-12)
        # both ends of every segment lie in the segment's face
        for k, f in enumerate(path.faces):
            tri = m.triangles[f][None]
            for x in (path.points[k], path.points[k + 1]):
                bary = trimesh.triangles.points_to_barycentric(tri, x[None])[0]
                assert bary.min() > -1e-7, (a, b, k)
                assert abs((x - tri[0, 0]) @ m.face_normals[f]) < 1e-9
        assert path.faces[0] == s.contact_faces[a] and path.faces[-1] == s.contact_faces[b]
        assert not path.along_edge


def test_path_lengths_match_the_librarys_heat_distances(sphere_surface):
    """Edge-flip path lengths against potpourri3d's own heat-method distances (within
    the heat method's accuracy) and the great circle of the unit sphere."""
    _, s, p = sphere_surface
    heat = s.distances()
    pairs = [(i, j) for i in range(0, 40, 3) for j in range(1, 40, 7) if i != j]
    lengths = np.array([pp.length for pp in s.paths(pairs)])
    h = np.array([0.5 * (heat[i, j] + heat[j, i]) for i, j in pairs])
    arc = np.array([np.arccos(np.clip(p[i] @ p[j] / np.linalg.norm(p[i]) / np.linalg.norm(p[j]),
                                      -1, 1)) for i, j in pairs])
    rel = np.abs(lengths - h) / lengths
    assert np.median(rel) < 0.03 and rel.max() < 0.1
    # the polyhedron's geodesics are a little shorter than the sphere's great circles
    assert (np.abs(lengths - arc) / arc < 0.02).all()


def test_paths_on_a_cube_are_the_unfolded_straight_lines():
    m = cube()
    # one face: a straight segment; two faces across an edge: the unfolded segment
    p = np.array([[0.31, -0.17, 1.0], [-0.43, 0.61, 1.0], [0.83, 0.11, 1.0], [1.0, 0.29, 0.57]])
    _, _, face = trimesh.proximity.closest_point(m, p)
    s = surface.Surface(m.vertices, m.faces, p, face)
    same, across = s.paths([(0, 1), (2, 3)])
    assert same.length == pytest.approx(np.linalg.norm(p[0] - p[1]), rel=1e-12)
    assert len(np.unique(same.faces)) >= 2  # it crosses (coplanar) triangles of the side
    # unfold the side x = 1 into the top: (1, y, z) -> (1 + (1 - z), y, 1)
    unfolded = np.array([1.0 + (1.0 - p[3, 2]), p[3, 1], 1.0])
    assert across.length == pytest.approx(np.linalg.norm(p[2] - unfolded), rel=1e-9)
    normals = {tuple(np.round(n, 9)) for n in across.normals}
    assert normals == {(0.0, 0.0, -1.0), (-1.0, 0.0, 0.0)}


def test_bad_contacts_and_meshes_are_errors_with_their_reason():
    m = cube()
    p = np.array([[0.31, -0.17, 1.0], [-0.43, 0.61, 1.0]])
    _, _, face = trimesh.proximity.closest_point(m, p)
    off = p + [0.0, 0.0, 0.01]
    with pytest.raises(ValueError, match="contact 0 is off the surface"):
        surface.Surface(m.vertices, m.faces, off, face)
    with pytest.raises(ValueError, match="not inside its face"):
        surface.Surface(m.vertices, m.faces, p, face[::-1] + 1)
    edge = m.triangles[face[0]][:2].mean(axis=0)  # the middle of an edge of its face
    with pytest.raises(ValueError, match="lies on an edge"):
        surface.Surface(m.vertices, m.faces, edge[None], face[:1])
    with pytest.raises(ValueError, match="finite"):
        surface.Surface(m.vertices, m.faces, np.full((1, 3), np.nan), face[:1])
    # two cubes sharing an edge: not manifold, the geodesic library refuses it
    a, b = trimesh.creation.box(), trimesh.creation.box()
    b.apply_translation([1.0, 1.0, 0.0])
    both = trimesh.util.concatenate([a, b])
    both.merge_vertices()
    q = both.triangles[0].mean(axis=0)[None]
    s = surface.Surface(both.vertices, both.faces, q, [0])
    with pytest.raises(ValueError, match="geodesic library cannot use this mesh"):
        s.path(0, 0)
