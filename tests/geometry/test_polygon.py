import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from regrasp.grasp import closure, contact
from regrasp.geometry import polygon, shapes
from regrasp.discrete import switching

L_WKT = "POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))"


def test_check_polygon_orients_counter_clockwise_and_cleans():
    sq = shapes.polygon("square")
    assert np.allclose(polygon.check_polygon(sq[::-1]), sq[::-1][::-1])
    # repeated closing vertex, a duplicate and a collinear vertex are dropped
    messy = np.array([[0, 0], [0.5, 0], [1, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
    v = polygon.check_polygon(messy)
    assert len(v) == 4 and Polygon(v).area == pytest.approx(1.0)
    assert Polygon(v).exterior.is_ccw


@pytest.mark.parametrize("vertices,message", [
    ([[0, 0], [1, 0]], "at least 3"),
    ([[0, 0], [1, 0], [2, 0]], "non-collinear"),
    ([[0, 0], [1, 1], [1, 0], [0, 1]], "not a simple polygon"),
    ([[0, 0], [1, np.nan], [0, 1]], "non-finite"),
])
def test_check_polygon_rejects(vertices, message):
    with pytest.raises(ValueError, match=message):
        polygon.check_polygon(np.asarray(vertices, float))


def test_edges_have_inward_normals():
    v = polygon.check_polygon(shapes.polygon("lshape"))
    start, direction, length, normal = polygon.edges(v)
    poly = Polygon(v)
    mid = start + 0.5 * length[:, None] * direction
    assert np.allclose(np.linalg.norm(direction, axis=1), 1)
    assert np.allclose((direction * normal).sum(1), 0)
    for p, n in zip(mid, normal):
        assert poly.contains(Point(p + 1e-3 * n)) and not poly.contains(Point(p - 1e-3 * n))


def test_sample_boundary_on_edges_inward_and_seeded():
    v = polygon.check_polygon(shapes.polygon("lshape"))
    p, n, e = polygon.sample_boundary(v, 40, seed=3)
    p2, _, _ = polygon.sample_boundary(v, 40, seed=3)
    assert np.array_equal(p, p2)
    poly = Polygon(v)
    assert max(poly.exterior.distance(Point(x)) for x in p) < 1e-12
    for x, nn in zip(p, n):
        assert poly.contains(Point(x + 1e-4 * nn))
    # spread evenly: one contact per stratum of the perimeter
    assert len(np.unique(e)) == len(v)
    # the sampled set feeds the discrete 3-finger graph, checked by the exact test
    graph = switching.SwitchingGraph.from_contacts(p[:14], n[:14], mu=0.3)
    w = contact.primitive_wrenches(p[:14], n[:14], mu=0.3)
    for g in graph.grasps[:: max(1, len(graph) // 40)]:
        assert closure.fc_reference(contact.grasp_wrenches(w, g))[0]


def test_read_wkt_and_svg(tmp_path):
    (tmp_path / "l.wkt").write_text(L_WKT)
    v = polygon.read_polygon(tmp_path / "l.wkt")
    assert len(v) == 6 and Polygon(v).area == pytest.approx(3.0)
    multi = "MULTIPOLYGON (((0 0, 1 0, 1 1, 0 0)), ((5 5, 9 5, 9 9, 5 9, 5 5)))"
    (tmp_path / "m.wkt").write_text(multi)
    assert Polygon(polygon.read_polygon(tmp_path / "m.wkt")).area == pytest.approx(16.0)
    svgs = {
        "poly": '<polygon points="0,0 2,0 2,1 1,1 1,2 0,2"/>',
        "path": '<path d="M 0 0 L 2 0 L 2 1 L 1 1 L 1 2 L 0 2 Z"/>',
        "rel": '<path d="m0,0 h2 v1 h-1 v1 h-1 z"/>',
    }
    for name, body in svgs.items():
        f = tmp_path / f"{name}.svg"
        f.write_text(f'<svg xmlns="http://www.w3.org/2000/svg">{body}</svg>')
        w = polygon.read_polygon(f)
        assert Polygon(w).area == pytest.approx(3.0), name
        # y is flipped: the L's notch ends up at (1..2, -1..-2)
        assert Polygon(w).equals(Polygon([(x, -y) for x, y in
                                          [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]]))
    f = tmp_path / "r.svg"
    f.write_text('<svg><rect x="1" y="1" width="3" height="2"/></svg>')
    assert Polygon(polygon.read_polygon(f)).area == pytest.approx(6.0)


@pytest.mark.parametrize("name,content,message", [
    ("e.wkt", "", "empty file"),
    ("g.wkt", "POLYGON ((0 0, 1", "not WKT"),
    ("p.wkt", "POINT (1 2)", "expected a POLYGON"),
    ("b.wkt", "POLYGON ((0 0, 1 1, 1 0, 0 1, 0 0))", "not a simple polygon"),
    ("c.svg", '<svg><path d="M0 0 C 1 1 2 2 3 0 Z"/></svg>', "curves"),
    ("n.svg", "<svg><circle r='1'/></svg>", "no polygon"),
    ("x.svg", "<svg><polygon", "not SVG"),
    ("t.txt", "POLYGON ((0 0, 1 0, 1 1, 0 0))", "unsupported"),
])
def test_read_polygon_errors_name_the_file(tmp_path, name, content, message):
    f = tmp_path / name
    f.write_text(content)
    with pytest.raises(polygon.PolygonError, match=message) as err:
        polygon.read_polygon(f)
    assert str(f) in str(err.value)
    with pytest.raises(polygon.PolygonError, match="cannot read"):
        polygon.read_polygon(tmp_path / "missing.wkt")
