"""Generated shapes and contact samples on them (tests, benchmarks, demos).

Every sampler returns ``points (n, dim)`` and **inward** unit ``normals (n, dim)``
and is reproducible from ``seed``.
"""

import numpy as np


def mesh(name):
    """A generated closed triangle mesh by name.

    Parameters
    ----------
    name : str
        One of :data:`MESHES`.

    Returns
    -------
    trimesh.Trimesh
    """
    import trimesh

    if name == "sphere":
        return trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    if name == "box":
        return trimesh.creation.box(extents=(2.0, 1.2, 0.8))
    if name == "cube":
        return trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    if name == "cylinder":
        return trimesh.creation.cylinder(radius=0.5, height=2.0, sections=32)
    if name == "capsule":
        return trimesh.creation.capsule(height=1.5, radius=0.4, count=(16, 16))
    if name == "ellipsoid":
        m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
        m.apply_scale((1.5, 1.0, 0.6))
        return m
    if name == "torus":
        return trimesh.creation.torus(major_radius=1.0, minor_radius=0.35,
                                      major_sections=32, minor_sections=16)
    if name == "tetrahedron":
        return regular_tetrahedron()
    raise ValueError(f"unknown shape {name!r}; known: {', '.join(MESHES)}")


MESHES = ("sphere", "box", "cube", "cylinder", "capsule", "ellipsoid", "torus", "tetrahedron")


def regular_tetrahedron(edge=1.0):
    """Regular tetrahedron centred at the origin.

    Returns
    -------
    trimesh.Trimesh
    """
    import trimesh

    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=np.float64)
    v *= edge / (2.0 * np.sqrt(2.0))
    faces = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    m = trimesh.Trimesh(v, faces, process=True)
    m.fix_normals()
    return m


def sample_mesh(surface, count, seed=0):
    """Contacts spread over a mesh surface, area-weighted.

    Parameters
    ----------
    surface : trimesh.Trimesh
        A closed mesh with outward face normals.
    count : int
    seed : int

    Returns
    -------
    points : (count, 3) float64
    normals : (count, 3) float64, inward unit normals
    faces : (count,) int64
    """
    rng = np.random.default_rng(seed)
    area = surface.area_faces
    faces = rng.choice(len(area), size=count, p=area / area.sum())
    tri = surface.triangles[faces]
    a, b = rng.random((2, count, 1))
    flip = (a + b) > 1
    a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
    points = tri[:, 0] + a * (tri[:, 1] - tri[:, 0]) + b * (tri[:, 2] - tri[:, 0])
    normals = -surface.face_normals[faces]
    return points, np.ascontiguousarray(normals), faces


def sample_shape(name, count, seed=0):
    """Contacts on a generated shape: ``(points, normals)``; see :func:`sample_mesh`."""
    points, normals, _ = sample_mesh(mesh(name), count, seed=seed)
    return points, normals


def polygon(name):
    """Vertices of a generated simple polygon, counter-clockwise.

    Returns
    -------
    (v, 2) float64
    """
    if name == "square":
        return np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64)
    if name == "triangle":
        a = np.pi / 2 + 2 * np.pi * np.arange(3) / 3
        return np.column_stack([np.cos(a), np.sin(a)])
    if name == "rectangle":
        return np.array([[0, 0], [3, 0], [3, 1], [0, 1]], dtype=np.float64)
    if name == "lshape":
        return np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=np.float64)
    if name == "hexagon":
        a = 2 * np.pi * np.arange(6) / 6
        return np.column_stack([np.cos(a), np.sin(a)])
    if name == "disc":
        a = 2 * np.pi * np.arange(64) / 64
        return np.column_stack([np.cos(a), np.sin(a)])
    raise ValueError(f"unknown polygon {name!r}; known: {', '.join(POLYGONS)}")


POLYGONS = ("square", "triangle", "rectangle", "lshape", "hexagon", "disc")


def sample_polygon(vertices, count, seed=0):
    """Contacts spread over a polygon's boundary, length-weighted.

    Parameters
    ----------
    vertices : (v, 2) float
        Counter-clockwise simple polygon.
    count : int
    seed : int

    Returns
    -------
    points : (count, 2) float64
    normals : (count, 2) float64, inward unit normals
    edges : (count,) int64
    """
    v = np.asanyarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        raise ValueError(f"vertices must be (v >= 3, 2), got {v.shape}")
    from .polygon import edges as polygon_edges

    rng = np.random.default_rng(seed)
    start, direction, length, normal = polygon_edges(v)
    edges = rng.choice(len(v), size=count, p=length / length.sum())
    u = rng.random(count)[:, None] * length[edges, None]
    points = start[edges] + u * direction[edges]
    normals = normal[edges]
    return points, normals, edges


def random_grasps(n, d, count, seed=0):
    """Random grasps: ``count`` rows of ``d`` distinct ascending contact ids.

    Returns
    -------
    (count, d) int64
    """
    rng = np.random.default_rng(seed)
    keys = rng.random((count, n))
    return np.sort(np.argpartition(keys, d, axis=1)[:, :d], axis=1).astype(np.int64)


def lshape_prism(size=1.0, depth=0.5):
    """A closed L-shaped prism (non-convex), as a trimesh with outward normals."""
    import trimesh

    outline = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=np.float64) * size
    m = len(outline)
    bottom = np.column_stack([outline, np.zeros(m)])
    top = np.column_stack([outline, np.full(m, depth)])
    vertices = np.vstack([bottom, top])
    cap = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 5], [3, 4, 5]])  # the L, counter-clockwise
    faces = [cap[:, ::-1], cap + m]
    for i in range(m):
        j = (i + 1) % m
        faces.append([[i, j, j + m], [i, j + m, i + m]])
    out = trimesh.Trimesh(vertices, np.vstack(faces), process=True)
    out.fix_normals()
    return out
