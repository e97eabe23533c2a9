"""Tests of regrasp.report.figures: the report's coarse model panel."""

import numpy as np
import pytest
import trimesh

from regrasp.report import figures
from regrasp.pipeline.io import artifacts
from regrasp.geometry import shapes
from regrasp.geometry import mesh as M


def test_the_coarse_panel_colours_the_mesh_by_its_distance_to_the_model(tmp_path):
    surface = shapes.mesh("sphere")
    coarse, facets, note = M.coarse_model(surface)
    path = str(tmp_path / "coarse.ply")
    artifacts.write_mesh(path, coarse)
    plt = figures._plt()
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    mesh = (np.asarray(surface.vertices), np.asarray(surface.faces))
    figures._coarse_panel(ax, mesh, path, {"coarse_error": note.error,
                                           "coarse_method": note.method, "facets": len(facets)})
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    fig.canvas.draw()  # the collections as drawn (projected, in depth order)

    polys = [c for c in ax.collections if isinstance(c, Poly3DCollection)]
    lines = [c for c in ax.collections if isinstance(c, Line3DCollection)]
    # the mesh, coloured by distance alone (unshaded; drawn in depth order): the colours
    # are the colour map of the faces' distances, the farthest face black
    from matplotlib import colormaps

    painted = polys[-1].get_facecolor()
    assert len(painted) == len(surface.faces)
    dev = M.face_deviation(surface, artifacts.read_mesh(path))
    want = colormaps["magma_r"](dev / dev.max())
    np.testing.assert_allclose(np.sort(painted[:, :3].sum(axis=1)),
                               np.sort(want[:, :3].sum(axis=1)), atol=1e-6)
    assert np.allclose(painted[:, 3], 0.55)
    # the model's facet borders: one segment per edge between non-coplanar faces (trimesh's
    # face adjacency, the reference)
    sharp = coarse.face_adjacency_angles > np.radians(1.0)
    assert len(lines) == 1 and len(lines[0].get_segments()) == int(sharp.sum())
    assert _segments(figures.sharp_edges(coarse.vertices, coarse.faces)) \
        == _segments(coarse.vertices[coarse.face_adjacency_edges[sharp]])
    assert f"{note.error:.1%}" in ax.get_title() and f"{len(facets)} facets" in ax.get_title()
    plt.close(fig)
    # the distances given (the segment stage's labels) are the ones painted
    given = np.linspace(0.0, 0.2, len(surface.faces))
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    figures._coarse_panel(ax, mesh, path, {}, given)
    fig.canvas.draw()
    painted = [c for c in ax.collections if isinstance(c, Poly3DCollection)][-1].get_facecolor()
    want = colormaps["magma_r"](given / given.max())
    np.testing.assert_allclose(np.sort(painted[:, :3].sum(axis=1)),
                               np.sort(want[:, :3].sum(axis=1)), atol=1e-6)
    plt.close(fig)


def _segments(seg):
    """Segments as a set of endpoint pairs, either direction."""
    return {tuple(sorted((tuple(np.round(a, 9)), tuple(np.round(b, 9))))) for a, b in seg}


def test_sharp_edges_are_trimeshs_non_coplanar_adjacent_faces():
    cube = trimesh.creation.box((1.0, 2.0, 3.0))
    assert len(figures.sharp_edges(cube.vertices, cube.faces)) == 12  # not the diagonals
    rng = np.random.default_rng(0)
    for _ in range(5):
        hull = trimesh.convex.convex_hull(rng.normal(size=(30, 3)))
        sharp = hull.face_adjacency_angles > np.radians(1.0)
        assert _segments(figures.sharp_edges(hull.vertices, hull.faces)) \
            == _segments(hull.vertices[hull.face_adjacency_edges[sharp]])


def test_face_deviation_of_nested_boxes():
    inner = trimesh.creation.box((1.0, 1.0, 1.0)).subdivide()
    outer = trimesh.creation.box((1.2, 1.2, 1.2))
    dev = M.face_deviation(inner, outer)
    # every face centre of the inner box is 0.1 below a face of the outer one
    np.testing.assert_allclose(dev, 0.1 / np.sqrt(3), rtol=1e-5)


def test_the_facets_panel_gives_each_face_its_angle_and_draws_the_facets_borders():
    """Surface facets: a face's angle to its facet is what facet_bounds records as the
    facet's largest (exactly, at the facet's worst face), and the borders are the edges
    between two facets, each an edge of the mesh."""
    surface = shapes.mesh("sphere")
    fac = M.surface_facets(surface, 10.0)
    angle, _, faces = M.facet_bounds(surface, fac)
    v, f = np.asarray(surface.vertices), np.asarray(surface.faces)
    got = figures.face_angles(v, f, fac.face_facet)
    for k, under in enumerate(faces):
        assert got[under].max() == pytest.approx(angle[k], abs=1e-4)  # arccos near 0
    borders = figures.facet_borders(v, f, fac.face_facet)
    edges = {tuple(sorted(map(tuple, np.round(v[e], 12)))) for e in surface.edges_unique}
    assert len(borders) and all(tuple(sorted(map(tuple, np.round(s, 12)))) in edges
                                for s in borders)
    adj = surface.face_adjacency
    assert len(borders) == int((fac.face_facet[adj[:, 0]] != fac.face_facet[adj[:, 1]]).sum())
    plt = figures._plt()
    fig = plt.figure()
    figures._facets_panel(fig.add_subplot(projection="3d"), (v, f), fac.face_facet,
                          {"facets": len(fac)})
    fig.canvas.draw()
    plt.close(fig)
