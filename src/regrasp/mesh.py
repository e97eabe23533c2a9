"""Per-object geometry: load and repair, decimate, segment, sample contacts.

The first four stages of the pipeline (DESIGN.md section 5) as pure functions:

- :func:`load_object` reads a mesh (obj, stl, ply, off, glb/gltf) or a point
  cloud (ply without faces, pcd, xyz/xyzn), repairs it and returns one closed
  surface with outward face normals, or raises :class:`ObjectError`;
- :func:`decimate` reduces it to a target face count, keeping it closed;
- :func:`convex_parts` / :func:`part_of_faces` decompose it into convex parts
  (CoACD) and label every face with its part; :func:`planar_facets` groups
  coplanar adjacent triangles into convex planar facets;
- :func:`sample_contacts` spreads contacts with **inward** unit normals over
  the surface and over the parts, reproducibly from a seed.

Choices that shape the results (each function's docstring has the details):

- **Multi-body meshes**: the largest closed body by volume is kept and the
  others are dropped and counted (a grasp holds one rigid body; a second
  shell is either junk, a loose part, or an inner wall of a hollow object,
  whose contacts would be unreachable or inside the kept body).
- **Point clouds**: normals are estimated where missing and oriented outward;
  the surface is a screened Poisson reconstruction (open3d), kept when it is
  closed and fits the points, else the convex hull of the points.

Tolerances are gathered below (they belong with :mod:`regrasp.constants`).
"""

import os
from dataclasses import dataclass, field

import numpy as np

#: A closed body whose volume is below ``VOLUME_RTOL * diagonal**3`` encloses no volume.
VOLUME_RTOL = 1e-6
#: Faces lower than ``DEGENERATE_RTOL * diagonal`` are dropped as degenerate.
DEGENERATE_RTOL = 1e-9
#: Point clouds need at least this many distinct points.
MIN_CLOUD_POINTS = 20
#: Normal estimation: search radius as a fraction of the bounding-box diagonal,
#: neighbour cap, and the median neighbour count below which a cloud is too sparse.
NORMAL_RADIUS_FRAC = 0.1
NORMAL_MAX_NN = 30
NORMAL_MIN_NEIGHBOURS = 5
#: Neighbours of the tangent-plane graph used to orient normals consistently.
ORIENT_K = 15
#: Default octree depth of the Poisson reconstruction.
POISSON_DEPTH = 8
#: A reconstructed surface fits a cloud when the 95th percentile of the distances
#: (points to surface and surface vertices to points) is below
#: ``SURFACE_FIT_FRAC * diagonal + SURFACE_FIT_SPACINGS * spacing``.
SURFACE_FIT_FRAC = 0.02
SURFACE_FIT_SPACINGS = 2.0
#: Decimation: attempts (the target grows by ``DECIMATE_GROWTH`` each time) and
#: the largest relative change of volume accepted.
DECIMATE_TRIES = 4
DECIMATE_GROWTH = 1.5
DECIMATE_VOLUME_RTOL = 0.1
#: A face centre within ``PART_CONTAIN_RTOL * diagonal`` outside a part is in it.
PART_CONTAIN_RTOL = 1e-3
#: Planar facets: default angle tolerance, plane distance tolerance (fraction of
#: the diagonal) and relative area slack of the convexity test.
FACET_ANGLE_TOL_DEG = 1.0
FACET_PLANE_RTOL = 1e-4
FACET_CONVEX_RTOL = 1e-6
#: Contact sampling: candidates drawn per contact before farthest point sampling.
OVERSAMPLE = 10

#: File extensions read as meshes (``ply`` without faces is read as a cloud).
MESH_FORMATS = ("obj", "stl", "ply", "off", "glb", "gltf")
#: File extensions read as point clouds.
CLOUD_FORMATS = ("ply", "pcd", "xyz", "xyzn")


class ObjectError(ValueError):
    """An object file that cannot be used; the message is ``"<file>: <reason>"``."""


class _Rejected(Exception):
    """Internal: a reason to reject the object, without the file name."""


@dataclass(frozen=True, eq=False)
class LoadedObject:
    """A loaded and repaired object.

    Attributes
    ----------
    path : str
        The file read.
    kind : str
        ``"mesh"`` or ``"cloud"``.
    mesh : trimesh.Trimesh
        One closed, winding-consistent body with outward face normals.
    surface : str
        Where ``mesh`` comes from: ``"input"`` (a mesh file), ``"poisson"`` or
        ``"convex_hull"`` (reconstructed from a cloud).
    extents : (3,) float64
        Axis-aligned bounding-box extents of ``mesh``.
    diagonal : float
        Length of the bounding-box diagonal.
    centroid : (3,) float64
        Volume centroid of ``mesh`` (uniform density).
    radius : float
        Largest distance from ``centroid`` to a vertex of ``mesh``.
    bodies_dropped : int
        Connected bodies of the input dropped (open, flat, or not the largest).
    points : (n, 3) float64 or None
        The cloud's distinct points (clouds only).
    normals : (n, 3) float64 or None
        The cloud's outward unit normals, read or estimated (clouds only).
    notes : tuple of str
        What the repair did, one line each.
    """

    path: str
    kind: str
    mesh: object
    surface: str
    extents: np.ndarray
    diagonal: float
    centroid: np.ndarray
    radius: float
    bodies_dropped: int = 0
    points: np.ndarray = None
    normals: np.ndarray = None
    notes: tuple = field(default_factory=tuple)


# --------------------------------------------------------------------------- load


def load_object(path, poisson_depth=POISSON_DEPTH):
    """Read, check and repair a mesh or point cloud file.

    Meshes are read with trimesh (a glb/gltf scene is concatenated with its
    node transforms applied), then repaired: duplicate vertices merged,
    degenerate and duplicate faces dropped, winding made consistent, holes of
    3 or 4 edges filled, normals turned outward per connected body (the
    equivalents in trimesh.repair need networkx, which is not a dependency,
    so small versions are used here). Of the bodies, those that
    are closed (watertight, winding-consistent) and enclose a volume are
    candidates and the **largest by volume is kept**; the others are dropped
    and counted in ``bodies_dropped`` (overlapping bodies are not merged: the
    union of overlapping shells is not computed).

    Point clouds (ply without faces, pcd with open3d; xyz/xyzn as text with 3
    columns, or 6 where columns 4-6 are taken as normals when they all have
    unit length) get normals estimated where missing (open3d hybrid KNN/radius
    search, radius ``NORMAL_RADIUS_FRAC`` of the bounding-box diagonal),
    oriented consistently (``orient_normals_consistent_tangent_plane``), then
    flipped as a whole to point away from the centroid on average. The surface
    is a screened Poisson reconstruction (open3d, ``poisson_depth``), repaired
    as a mesh; when it is not closed or does not fit the points (see
    ``SURFACE_FIT_FRAC``), the convex hull of the points is used instead, and
    ``surface`` says which. Size, centroid and radius are those of the surface.

    Parameters
    ----------
    path : str or os.PathLike
    poisson_depth : int
        Octree depth of the Poisson reconstruction (clouds only).

    Returns
    -------
    LoadedObject

    Raises
    ------
    ObjectError
        One line, ``"<path>: <reason>"``: missing, empty, unreadable or
        unsupported file; non-finite coordinates; a mesh that encloses no
        volume (open after repair, or volume ~0); too few points; a cloud too
        sparse to estimate normals.
    """
    path = os.fspath(path)
    try:
        return _load(path, int(poisson_depth))
    except _Rejected as exc:
        raise ObjectError(f"{path}: {exc}") from None


def _load(path, poisson_depth):
    if not os.path.isfile(path):
        raise _Rejected("no such file")
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if ext not in MESH_FORMATS + CLOUD_FORMATS:
        known = ", ".join(sorted(set(MESH_FORMATS + CLOUD_FORMATS)))
        raise _Rejected(f"unsupported format '.{ext}' (supported: {known})")
    if os.path.getsize(path) == 0:
        raise _Rejected("empty file")
    if ext in ("pcd", "xyz", "xyzn"):
        points, normals = _read_cloud(path, ext)
        return _from_cloud(path, points, normals, poisson_depth)
    vertices, faces = _read_mesh(path, ext)
    if len(faces) == 0:
        if ext != "ply":
            raise _Rejected("no faces: not a mesh")
        points, normals = _read_cloud(path, ext)
        return _from_cloud(path, points, normals, poisson_depth)
    mesh, dropped, notes = _repair(vertices, faces)
    return _describe(path, "mesh", mesh, "input", dropped, notes)


def _one_line(exc):
    text = " ".join(str(exc).split()) or "no message"
    return f"{type(exc).__name__}: {text[:160]}"


def _read_mesh(path, ext):
    """Vertices and faces of a mesh file, as stored (no processing)."""
    import trimesh

    try:
        geom = trimesh.load(path, file_type=ext, process=False)
    except Exception as exc:  # readers raise anything on a bad file
        raise _Rejected(f"unreadable ({_one_line(exc)})") from None
    if isinstance(geom, trimesh.Scene):
        if not geom.geometry:
            raise _Rejected("unreadable: no geometry found")
        if not any(isinstance(g, trimesh.Trimesh) for g in geom.geometry.values()):
            raise _Rejected("no faces: the scene holds no triangle mesh")
        geom = geom.to_mesh()
    vertices = np.asanyarray(getattr(geom, "vertices", np.zeros((0, 3))), dtype=np.float64)
    faces = np.asanyarray(getattr(geom, "faces", np.zeros((0, 3))), dtype=np.int64)
    if vertices.ndim != 2 or len(vertices) == 0:
        raise _Rejected("unreadable: no vertices found")
    faces = faces.reshape(-1, 3)
    return vertices, faces


def _read_cloud(path, ext):
    """Points ``(n, 3)`` and normals ``(n, 3)`` or None of a point cloud file."""
    if ext in ("xyz", "xyzn"):
        try:
            data = np.loadtxt(path, dtype=np.float64, ndmin=2, comments="#")
        except Exception as exc:
            raise _Rejected(f"unreadable ({_one_line(exc)})") from None
        if data.size == 0:
            raise _Rejected("unreadable: no points found")
        if data.shape[1] < 3:
            raise _Rejected(f"unreadable: {data.shape[1]} column(s), need x y z")
        points, normals = data[:, :3], None
        if data.shape[1] >= 6:
            cand = data[:, 3:6]
            with np.errstate(invalid="ignore"):
                unit = np.abs(np.linalg.norm(cand, axis=1) - 1.0) < 1e-3
            if ext == "xyzn" or unit.all():
                normals = cand
        return np.ascontiguousarray(points), normals
    import open3d as o3d

    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        cloud = o3d.io.read_point_cloud(path, format=ext)
    points = np.asarray(cloud.points, dtype=np.float64)
    if len(points) == 0:
        raise _Rejected("unreadable: no points found")
    normals = np.asarray(cloud.normals, dtype=np.float64) if cloud.has_normals() else None
    return points, normals


def _check_finite(values, what):
    """Reject rows of ``values`` (called ``what``, plural) with NaN or inf."""
    bad = ~np.isfinite(values).all(axis=1)
    if bad.any():
        raise _Rejected(
            f"{int(bad.sum())} of {len(values)} {what} have non-finite (NaN/inf) "
            f"coordinates (first: row {int(np.flatnonzero(bad)[0])})"
        )


def _open_edges(mesh):
    """Face edges of a mesh whose edge is not shared by exactly two faces."""
    import trimesh

    groups = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=2)
    return len(mesh.edges_sorted) - 2 * len(groups)


def _clean(mesh):
    """Merge vertices, drop degenerate/duplicate faces, in place; return the mesh."""
    diag = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0))) if len(mesh.vertices) else 0.0
    mesh.merge_vertices()
    if len(mesh.faces):
        mesh.update_faces(mesh.nondegenerate_faces(height=DEGENERATE_RTOL * max(diag, 1e-300)))
    if len(mesh.faces):
        mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    return mesh


def _fix_winding(mesh):
    """Make the winding of every connected body consistent, in place.

    A breadth-first traversal of the face adjacency flips every face whose
    shared edge runs the same way as in its already-visited neighbour (what
    ``trimesh.repair.fix_winding`` does, without networkx).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    if len(mesh.faces) == 0 or mesh.is_winding_consistent:
        return mesh
    faces = np.asarray(mesh.faces, dtype=np.int64).copy()
    adj = np.asarray(mesh.face_adjacency, dtype=np.int64)
    edge = np.asarray(mesh.face_adjacency_edges, dtype=np.int64)
    if len(adj) == 0:
        return mesh

    def forward(f):
        # does face f run along the shared edge from edge[:, 0] to edge[:, 1]?
        tri = faces[f]
        nxt = np.roll(tri, -1, axis=1)
        return ((tri == edge[:, :1]) & (nxt == edge[:, 1:])).any(axis=1)

    same = forward(adj[:, 0]) == forward(adj[:, 1])  # inconsistent pair
    n = len(faces)
    rows = np.concatenate([adj[:, 0], adj[:, 1]])
    cols = np.concatenate([adj[:, 1], adj[:, 0]])
    vals = np.concatenate([same, same]).astype(np.int8) + 1
    graph = coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
    _, labels = connected_components(graph, directed=False)
    flip = np.zeros(n, dtype=bool)
    for root in np.unique(labels, return_index=True)[1]:
        order, pred = breadth_first_order(graph, root, directed=False)
        if len(order) < 2:
            continue
        child = order[1:]
        parent = pred[child]
        swap = (np.asarray(graph[parent, child]).ravel() == 2).tolist()
        # parents come before their children in breadth-first order
        for f, p, s in zip(child.tolist(), parent.tolist(), swap):
            flip[f] = flip[p] ^ s
    if flip.any():
        faces[flip] = faces[flip][:, ::-1]
        mesh.faces = faces
    return mesh


def _fill_small_holes(mesh):
    """Close boundary loops of 3 or 4 edges with new faces, in place.

    Returns the number of faces added.
    """
    import trimesh

    edges = np.asarray(mesh.edges, dtype=np.int64)
    single = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    if len(single) == 0:
        return 0
    # a hole face runs along the boundary edges in reverse
    hole = edges[single][:, ::-1]
    starts, counts = np.unique(hole[:, 0], return_counts=True)
    simple = set(starts[counts == 1].tolist())
    succ = {int(a): int(b) for a, b in hole if int(a) in simple}
    new, done = [], set()
    for a in list(succ):
        if a in done:
            continue
        loop = [a]
        while len(loop) <= 5 and succ.get(loop[-1]) is not None and succ[loop[-1]] != a:
            loop.append(succ[loop[-1]])
        if succ.get(loop[-1]) != a or len(loop) not in (3, 4):
            continue
        done.update(loop)
        if len(loop) == 3:
            new.append(loop)
            continue
        a, b, c, d = loop
        v = mesh.vertices
        if np.linalg.norm(v[a] - v[c]) <= np.linalg.norm(v[b] - v[d]):  # shorter diagonal
            new += [[a, b, c], [a, c, d]]
        else:
            new += [[b, c, d], [b, d, a]]
    if new:
        mesh.faces = np.vstack([mesh.faces, np.array(new, dtype=np.int64)])
    return len(new)


def _repair(vertices, faces):
    """Repair a triangle soup into its largest closed body.

    Returns
    -------
    mesh : trimesh.Trimesh
    dropped : int
        Bodies dropped.
    notes : list of str
    """
    import trimesh

    _check_finite(vertices, "vertices")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise _Rejected("unreadable: face indices out of range")
    notes = []
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    n_v, n_f = len(mesh.vertices), len(mesh.faces)
    _clean(mesh)
    if len(mesh.faces) == 0:
        raise _Rejected("encloses no volume: every face is degenerate")
    if len(mesh.vertices) < n_v or len(mesh.faces) < n_f:
        notes.append(
            f"merged {n_v - len(mesh.vertices)} vertices, dropped "
            f"{n_f - len(mesh.faces)} degenerate/duplicate faces"
        )
    if not mesh.is_watertight:
        _fix_winding(mesh)
        before = len(mesh.faces)
        if _fill_small_holes(mesh):
            _clean(mesh)
        if len(mesh.faces) > before:
            notes.append(f"filled small holes with {len(mesh.faces) - before} faces")
    bodies = mesh.split(only_watertight=False, repair=False)
    kept, volumes, flat, open_edges = [], [], [], 0
    # the volume of a flat body comes with a 0/0 centroid: no warning for it
    with np.errstate(invalid="ignore", divide="ignore"):
        for body in bodies:
            _fix_winding(body)
            if not (body.is_watertight and body.is_winding_consistent):
                open_edges += _open_edges(body)
                continue
            volume = float(body.volume)
            if volume < 0:
                body.invert()
                volume = -volume
            diag = float(np.linalg.norm(body.extents))
            if volume <= VOLUME_RTOL * diag**3:
                flat.append((volume, diag))
                continue
            kept.append(body)
            volumes.append(volume)
    if not kept:
        if flat:
            volume, diag = max(flat, key=lambda vd: vd[1])
            raise _Rejected(
                f"encloses no volume: volume {volume:.3g} is ~0 for a bounding-box "
                f"diagonal of {diag:.3g}"
            )
        raise _Rejected(
            f"encloses no volume: not watertight after repair ({open_edges} open or "
            f"non-manifold edge(s))"
        )
    best = int(np.argmax(volumes))
    dropped = len(bodies) - 1
    if dropped:
        notes.append(
            f"kept the largest closed body of {len(bodies)} (volume {volumes[best]:.6g}); "
            f"dropped {len(kept) - 1} smaller closed, {len(flat)} flat and "
            f"{len(bodies) - len(kept) - len(flat)} open bodies"
        )
    return kept[best], dropped, notes


def _describe(path, kind, mesh, surface, dropped, notes, points=None, normals=None):
    extents = np.asarray(mesh.extents, dtype=np.float64)
    centroid = np.asarray(mesh.center_mass, dtype=np.float64)
    radius = float(np.linalg.norm(mesh.vertices - centroid, axis=1).max())
    return LoadedObject(
        path=path, kind=kind, mesh=mesh, surface=surface, extents=extents,
        diagonal=float(np.linalg.norm(extents)), centroid=centroid, radius=radius,
        bodies_dropped=int(dropped), points=points, normals=normals, notes=tuple(notes),
    )


def _from_cloud(path, points, normals, poisson_depth):
    """Orient a cloud's normals and reconstruct its closed surface."""
    from scipy.spatial import cKDTree

    points = np.asanyarray(points, dtype=np.float64)
    _check_finite(points, "points")
    notes = []
    if normals is not None:
        normals = np.asanyarray(normals, dtype=np.float64)
        _check_finite(normals, "normals")
    index = np.sort(np.unique(points, axis=0, return_index=True)[1])  # keep file order
    points = points[index]
    if normals is not None:
        normals = normals[index]
    if len(points) < MIN_CLOUD_POINTS:
        raise _Rejected(
            f"too few points: {len(points)} distinct (need at least {MIN_CLOUD_POINTS})")
    diag = float(np.linalg.norm(np.ptp(points, axis=0)))
    tree = cKDTree(points)
    spacing = float(np.median(tree.query(points, k=2)[0][:, 1]))
    if normals is not None:
        norm = np.linalg.norm(normals, axis=1)
        if (norm < 1e-9).any():
            notes.append(f"{int((norm < 1e-9).sum())} normals have zero length: re-estimated all")
            normals = None
        else:
            normals = normals / norm[:, None]
    radius = NORMAL_RADIUS_FRAC * diag
    if normals is None:
        neighbours = tree.query_ball_point(points, r=radius, return_length=True) - 1
        median = float(np.median(neighbours))
        if median < NORMAL_MIN_NEIGHBOURS:
            raise _Rejected(
                f"point cloud too sparse for normals: a median of {median:g} neighbours "
                f"within radius {radius:.3g} (need {NORMAL_MIN_NEIGHBOURS})"
            )
        normals = _estimate_normals(points, radius)
        notes.append("estimated normals")
    outward = np.einsum("ij,ij->i", normals, points - points.mean(axis=0))
    if outward.mean() < 0:
        normals = -normals
        notes.append("flipped normals to point outward")
    normals = np.ascontiguousarray(normals)

    tol = SURFACE_FIT_FRAC * diag + SURFACE_FIT_SPACINGS * spacing
    try:
        mesh, dropped, repair_notes = _poisson(points, normals, poisson_depth)
        fit = _fit_error(mesh, points, tree)
        if fit > tol:
            raise _Rejected(f"Poisson surface is {fit:.3g} from the points (tolerance {tol:.3g})")
        notes += repair_notes
        surface = "poisson"
    except _Rejected as exc:
        vertices, faces = _convex_hull(points)
        mesh, dropped, repair_notes = _repair(vertices, faces)
        notes += [f"convex hull used: {exc}"] + repair_notes
        surface = "convex_hull"
    return _describe(path, "cloud", mesh, surface, dropped, notes, points, normals)


def _convex_hull(points):
    """Vertices and outward faces of the convex hull of ``(n, 3)`` points."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except QhullError:
        raise _Rejected("encloses no volume: the points are (nearly) coplanar") from None
    used, faces = np.unique(hull.simplices, return_inverse=True)
    faces = faces.reshape(-1, 3)
    vertices = points[used]
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    inward = np.einsum("ij,ij->i", normal, hull.equations[:, :3]) < 0
    faces[inward] = faces[inward][:, ::-1]
    return vertices, faces


def _estimate_normals(points, radius):
    """Consistently oriented unit normals of a cloud (sign still arbitrary)."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius,
                                                                    max_nn=NORMAL_MAX_NN))
        try:
            cloud.orient_normals_consistent_tangent_plane(ORIENT_K)
            normals = np.asarray(cloud.normals, dtype=np.float64)
        except RuntimeError:
            # disconnected neighbour graph: orient each normal away from the centroid
            normals = np.asarray(cloud.normals, dtype=np.float64)
            side = np.einsum("ij,ij->i", normals, points - points.mean(axis=0))
            normals = np.where(side[:, None] < 0, -normals, normals)
    norm = np.linalg.norm(normals, axis=1)
    if not (np.isfinite(norm).all() and (norm > 1e-9).all()):
        raise _Rejected("point cloud too sparse for normals: estimation failed")
    return normals / norm[:, None]


def _poisson(points, normals, depth):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.normals = o3d.utility.Vector3dVector(normals)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        # one thread: the result is then reproducible (it varies with the thread count)
        surface, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
            cloud, depth=depth, n_threads=1)
    vertices = np.asarray(surface.vertices, dtype=np.float64)
    faces = np.asarray(surface.triangles, dtype=np.int64)
    if len(faces) == 0 or not np.isfinite(vertices).all():
        raise _Rejected("Poisson reconstruction returned no surface")
    return _repair(vertices, faces)


def _fit_error(mesh, points, tree):
    """95th percentile of point-to-surface and vertex-to-point distances."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
    to_surface = scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()
    to_points = tree.query(mesh.vertices)[0]
    return float(max(np.percentile(to_surface, 95), np.percentile(to_points, 95)))


# ----------------------------------------------------------------------- decimate


def _is_closed(mesh):
    return bool(mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0)


def decimate(mesh, target_faces, volume_rtol=None):
    """Quadric decimation to about ``target_faces`` faces, keeping the mesh closed.

    open3d's ``simplify_quadric_decimation`` is run on ``target_faces``; its
    result is cleaned (merged vertices, degenerate faces dropped, normals
    fixed) and accepted when it is closed, has as many bodies as the input and
    its volume is within ``DECIMATE_VOLUME_RTOL`` of the input's. Otherwise the
    target grows by ``DECIMATE_GROWTH`` (``DECIMATE_TRIES`` attempts) and, if
    no attempt is accepted, the input is returned unchanged.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed mesh.
    target_faces : int
        Wanted face count (>= 4).
    volume_rtol : float or None
        Accepted relative volume change (``DECIMATE_VOLUME_RTOL`` when None);
        coarse polyhedral models need a looser one.

    Returns
    -------
    decimated : trimesh.Trimesh
        A new mesh (a copy of the input when it is returned unchanged).
    note : str
        One line saying what was done, e.g. ``"decimated 16384 -> 2000 faces"``.
    """
    import open3d as o3d
    import trimesh

    target = int(target_faces)
    if target < 4:
        raise ValueError(f"target_faces must be >= 4, got {target_faces}")
    if len(mesh.faces) == 0 or not _is_closed(mesh):
        raise ValueError("mesh must be closed (watertight) with outward normals")
    n = len(mesh.faces)
    if n <= target:
        return mesh.copy(), f"kept {n} faces (at or below the target {target})"
    volume = float(mesh.volume)
    bodies = int(mesh.body_count)
    rtol = DECIMATE_VOLUME_RTOL if volume_rtol is None else float(volume_rtol)
    source = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(np.asarray(mesh.vertices, dtype=np.float64)),
        o3d.utility.Vector3iVector(np.asarray(mesh.faces, dtype=np.int32)))
    attempt, why = target, ""
    for _ in range(DECIMATE_TRIES):
        out = source.simplify_quadric_decimation(target_number_of_triangles=attempt)
        result = _clean(trimesh.Trimesh(np.asarray(out.vertices), np.asarray(out.triangles),
                                        process=False))
        if len(result.faces):
            _fix_winding(result)
            if result.is_watertight and result.volume < 0:
                result.invert()
        if not (len(result.faces) and _is_closed(result)):
            why = "not closed"
        elif result.body_count != bodies:
            why = f"{result.body_count} bodies instead of {bodies}"
        elif abs(result.volume - volume) > rtol * abs(volume):
            why = f"volume changed by {abs(result.volume / volume - 1):.0%}"
        else:
            note = f"decimated {n} -> {len(result.faces)} faces"
            if attempt != target:
                note += f" (target {target} failed, used {attempt})"
            return result, note
        attempt = int(np.ceil(attempt * DECIMATE_GROWTH))
        if attempt >= n:
            break
    return mesh.copy(), (f"decimation to {target} faces failed ({why} at {len(result.faces)} "
                         f"faces); kept the input ({n} faces)")


# ------------------------------------------------------------------------ segment


def convex_parts(mesh, threshold=0.05, max_convex_hull=-1, preprocess_mode="auto",
                 resolution=2000, preprocess_resolution=50, seed=0):
    """Approximate convex decomposition with CoACD.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed mesh.
    threshold : float
        CoACD concavity threshold in (0, 1] (smaller: more, tighter parts).
    max_convex_hull : int
        Largest number of parts, or -1 for no limit.
    preprocess_mode : str
        ``"auto"``, ``"on"`` or ``"off"`` (CoACD's manifold pre-processing).
    resolution : int
        CoACD's sampling resolution for the concavity metric.
    preprocess_resolution : int
        Voxel resolution of the pre-processing.
    seed : int
        Random seed of CoACD's search (same seed, same parts).

    Returns
    -------
    list of trimesh.Trimesh
        Convex, closed parts with outward normals, largest volume first.
    """
    import coacd
    import trimesh

    threshold = float(threshold)
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold must be in (0, 1], got {threshold}")
    max_convex_hull = int(max_convex_hull)
    if max_convex_hull == 0 or max_convex_hull < -1:
        raise ValueError(f"max_convex_hull must be -1 or >= 1, got {max_convex_hull}")
    if preprocess_mode not in ("auto", "on", "off"):
        raise ValueError(f"preprocess_mode must be 'auto', 'on' or 'off', got {preprocess_mode!r}")
    if int(resolution) < 1 or int(preprocess_resolution) < 1:
        raise ValueError("resolution and preprocess_resolution must be >= 1")
    if len(mesh.faces) == 0:
        raise ValueError("mesh has no faces")
    coacd.set_log_level("off")
    result = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64),
                   np.asarray(mesh.faces, dtype=np.int32)),
        threshold=threshold, max_convex_hull=max_convex_hull,
        preprocess_mode=preprocess_mode, preprocess_resolution=int(preprocess_resolution),
        resolution=int(resolution), seed=int(seed))
    parts = []
    for v, _ in result:
        try:
            vertices, faces = _convex_hull(np.asarray(v, dtype=np.float64))
        except _Rejected:  # a flat part
            continue
        part = trimesh.Trimesh(vertices, faces, process=True)
        if part.volume > 0:
            parts.append(part)
    if not parts:
        raise ValueError("CoACD returned no convex part with a volume")
    order = np.argsort([-p.volume for p in parts], kind="stable")
    return [parts[i] for i in order]


def part_of_faces(mesh, parts):
    """The convex part each face of a mesh belongs to.

    A face belongs to a part that contains its centre (within
    ``PART_CONTAIN_RTOL`` of the diagonal), the one whose boundary is nearest
    the centre when several do (the surface of a piece lies on its hull); a
    centre in no part goes to the part whose supporting planes it is least
    outside of.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        F faces.
    parts : sequence of trimesh.Trimesh
        Convex parts (``convex_parts``), P of them.

    Returns
    -------
    (F,) int64
        Part index in ``[0, P)`` of every face.
    """
    if len(parts) == 0:
        raise ValueError("parts is empty")
    centres = np.asarray(mesh.triangles_center, dtype=np.float64)
    tol = PART_CONTAIN_RTOL * float(np.linalg.norm(mesh.extents))
    score = np.empty((len(centres), len(parts)))
    least = np.full(len(centres), np.inf)
    least_part = np.zeros(len(centres), dtype=np.int64)
    for p, part in enumerate(parts):
        normals = np.asarray(part.face_normals, dtype=np.float64)
        offsets = np.einsum("ij,ij->i", normals, part.triangles[:, 0])
        # signed distance to the boundary inside a convex polytope (a lower bound outside)
        depth = (centres @ normals.T - offsets).max(axis=1)
        score[:, p] = np.where(depth <= tol, np.abs(depth), np.inf)
        better = depth < least
        least = np.where(better, depth, least)
        least_part = np.where(better, p, least_part)
    face_part = np.argmin(score, axis=1).astype(np.int64)
    none = ~np.isfinite(score).any(axis=1)
    face_part[none] = least_part[none]
    return face_part


def _face_neighbours(mesh, mask_edges=None):
    """CSR neighbour lists of faces over (selected) shared edges."""
    adj = np.asarray(mesh.face_adjacency, dtype=np.int64)
    if mask_edges is not None:
        adj = adj[mask_edges]
    pairs = np.concatenate([adj, adj[:, ::-1]])
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    pairs = pairs[order]
    start = np.searchsorted(pairs[:, 0], np.arange(len(mesh.faces) + 1))
    return start, pairs[:, 1]


@dataclass(frozen=True, eq=False)
class PlanarFacets:
    """Convex planar facets of a mesh (see :func:`planar_facets`).

    Attributes
    ----------
    normals : (k, 3) float64
        Inward unit normal of every facet.
    polygons : list of (m_i, 3) float64
        Vertices of every facet, a convex polygon in its plane, ordered
        counter-clockwise seen from outside (right-handed about ``-normals``).
    areas : (k,) float64
        Facet areas (sum of its triangles).
    faces : list of (f_i,) int64
        Mesh faces of every facet.
    region : (k,) int64
        Planar region (coplanar adjacent triangles) each facet was split from.
    face_facet : (F,) int64
        Facet of every mesh face, -1 where none (facets smaller than the minimum area).
    """

    normals: np.ndarray
    polygons: list
    areas: np.ndarray
    faces: list
    region: np.ndarray
    face_facet: np.ndarray

    def __len__(self):
        return len(self.areas)


def planar_facets(mesh, angle_tol_deg=FACET_ANGLE_TOL_DEG, plane_rtol=FACET_PLANE_RTOL,
                  min_area_frac=0.0):
    """Groups of coplanar adjacent triangles, split into convex planar facets.

    Planar regions grow from the largest face not yet in a region, across
    shared edges, taking faces whose normal is within ``angle_tol_deg`` of the
    seed's and whose vertices are within ``plane_rtol`` of the diagonal from
    the seed's plane (so a region never bends, however fine the mesh).
    A convex region is one facet; otherwise it is split by its triangles:
    greedily grown convex pieces (a triangle joins when the union stays
    convex: its area equals that of its convex hull), then adjacent pieces
    merged while their union is convex. The split is not minimal.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed mesh with outward normals, F faces.
    angle_tol_deg : float
        Angle between face normals still counted as coplanar, in [0, 90).
    plane_rtol : float
        Distance from the plane still counted as in it, as a fraction of the
        bounding-box diagonal (>= 0). Scanned meshes need a looser value.
    min_area_frac : float
        Facets with less than this fraction of the surface area are dropped
        (their faces get -1 in ``face_facet``).

    Returns
    -------
    PlanarFacets
    """
    from scipy.spatial import ConvexHull, QhullError

    angle_tol_deg = float(angle_tol_deg)
    if not 0.0 <= angle_tol_deg < 90.0:
        raise ValueError(f"angle_tol_deg must be in [0, 90), got {angle_tol_deg}")
    plane_rtol = float(plane_rtol)
    if not plane_rtol >= 0.0:
        raise ValueError(f"plane_rtol must be >= 0, got {plane_rtol}")
    min_area_frac = float(min_area_frac)
    if not 0.0 <= min_area_frac < 1.0:
        raise ValueError(f"min_area_frac must be in [0, 1), got {min_area_frac}")
    n_faces = len(mesh.faces)
    if n_faces == 0:
        raise ValueError("mesh has no faces")
    face_normals = np.asarray(mesh.face_normals, dtype=np.float64)
    triangles = np.asarray(mesh.triangles, dtype=np.float64)
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    cos_tol = np.cos(np.radians(angle_tol_deg))
    plane_tol = plane_rtol * float(np.linalg.norm(mesh.extents))
    # two faces within the tolerance of a seed are within twice of each other
    flat = np.asarray(mesh.face_adjacency_angles) <= np.radians(2 * angle_tol_deg) + 1e-12
    start, nbr = _face_neighbours(mesh, flat)

    label = np.full(n_faces, -1, dtype=np.int64)
    regions = []
    for seed in np.argsort(-area, kind="stable"):
        if label[seed] >= 0:
            continue
        r = len(regions)
        label[seed] = r
        members = [seed]
        if start[seed + 1] > start[seed]:
            n0 = face_normals[seed]
            d0 = n0 @ triangles[seed, 0]
            stack = [seed]
            while stack:
                f = stack.pop()
                cand = nbr[start[f]:start[f + 1]]
                cand = cand[label[cand] < 0]
                if len(cand) == 0:
                    continue
                ok = (face_normals[cand] @ n0 >= cos_tol) & (
                    np.abs(triangles[cand] @ n0 - d0).max(axis=1) <= plane_tol)
                for g in cand[ok]:
                    label[g] = r
                    members.append(g)
                    stack.append(g)
        regions.append(np.array(sorted(members), dtype=np.int64))

    def hull_area(pts):
        try:
            return ConvexHull(pts).volume
        except QhullError:
            return 0.0

    out_normals, polygons, areas, facet_faces, facet_region = [], [], [], [], []
    total = float(area.sum())
    for r, members in enumerate(regions):
        if len(members) == 1:  # a lone triangle: its own convex facet
            f = members[0]
            if area[f] >= min_area_frac * total:
                out_normals.append(0.0 - face_normals[f])
                polygons.append(triangles[f].copy())
                areas.append(float(area[f]))
                facet_faces.append(members)
                facet_region.append(r)
            continue
        normal = (face_normals[members] * area[members, None]).sum(axis=0)
        normal /= np.linalg.norm(normal)
        u = np.cross(normal, np.eye(3)[np.argmin(np.abs(normal))])
        u /= np.linalg.norm(u)
        v = np.cross(normal, u)
        tri2 = np.stack([triangles[members] @ u, triangles[members] @ v], axis=-1)
        e1, e2 = tri2[:, 1] - tri2[:, 0], tri2[:, 2] - tri2[:, 0]
        a2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])

        def convex(local):
            pts = tri2[local].reshape(-1, 2)
            s = a2[local].sum()
            return abs(hull_area(pts) - s) <= FACET_CONVEX_RTOL * s

        if convex(np.arange(len(members))):
            pieces = [np.arange(len(members))]
        else:
            pieces = _convex_pieces(members, start, nbr, label, a2, convex)
        for local in pieces:
            fid = members[local]
            piece_area = float(area[fid].sum())
            if piece_area < min_area_frac * total:
                continue
            n = (face_normals[fid] * area[fid, None]).sum(axis=0)
            n /= np.linalg.norm(n)
            vid = np.unique(faces[fid])
            pts = vertices[vid]
            d = float(np.mean(pts @ n))
            pts = pts - (pts @ n - d)[:, None] * n
            if len(fid) == 1:
                ring = pts[np.searchsorted(vid, faces[fid[0]])]
            else:
                ring = pts[ConvexHull(np.column_stack([pts @ u, pts @ v])).vertices]
                if np.cross(ring[1] - ring[0], ring[2] - ring[0]) @ n < 0:
                    ring = ring[::-1]  # counter-clockwise about the outward normal
            out_normals.append(0.0 - n)  # 0.0 - x: no negative zeros
            polygons.append(np.ascontiguousarray(ring))
            areas.append(piece_area)
            facet_faces.append(fid)
            facet_region.append(r)
    face_facet = np.full(n_faces, -1, dtype=np.int64)
    for k, fid in enumerate(facet_faces):
        face_facet[fid] = k
    return PlanarFacets(
        normals=np.array(out_normals, dtype=np.float64).reshape(-1, 3), polygons=polygons,
        areas=np.array(areas, dtype=np.float64), faces=facet_faces,
        region=np.array(facet_region, dtype=np.int64), face_facet=face_facet)


def _convex_pieces(members, start, nbr, label, a2, convex):
    """Split a planar region (its faces ``members``) into convex pieces.

    Returns a list of arrays of local indices into ``members``.
    """
    local_of = {int(f): i for i, f in enumerate(members)}
    region = label[members[0]]
    neighbours = []
    for f in members:
        cand = nbr[start[f]:start[f + 1]]
        neighbours.append([local_of[int(g)] for g in cand[label[cand] == region]])
    free = np.ones(len(members), dtype=bool)
    pieces = []
    for seed in np.argsort(-a2, kind="stable"):
        if not free[seed]:
            continue
        free[seed] = False
        piece = [seed]
        frontier = [g for g in neighbours[seed] if free[g]]
        rejected = []
        while frontier:
            g = frontier.pop(0)
            if not free[g] or g in piece:
                continue
            if convex(np.array(piece + [g])):
                piece.append(g)
                free[g] = False
                # a rejected face may fit now that the piece has grown
                frontier = rejected + frontier + [h for h in neighbours[g] if free[h]]
                rejected = []
            elif g not in rejected:
                rejected.append(g)
        pieces.append(sorted(piece))
    merged = True
    while merged and len(pieces) > 1:
        merged = False
        owner = np.empty(len(members), dtype=np.int64)
        for k, piece in enumerate(pieces):
            owner[piece] = k
        for k in range(len(pieces)):
            touching = sorted({int(owner[h]) for g in pieces[k] for h in neighbours[g]} - {k})
            for j in touching:
                union = pieces[k] + pieces[j]
                if convex(np.array(union)):
                    pieces[k] = sorted(union)
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return [np.array(p, dtype=np.int64) for p in pieces]


# ------------------------------------------------------------------------- sample


def _shares(count, part_area):
    """Contacts per part: area-proportional, at least one per part if count allows.

    Parameters
    ----------
    count : int
    part_area : (P,) float

    Returns
    -------
    (P,) int64, summing to ``count``
    """
    total = part_area.sum()
    quota = count * part_area / total
    n = np.floor(quota).astype(np.int64)
    positive = part_area > 0
    if count >= positive.sum():
        n[positive & (n == 0)] = 1
    # remove from the most over-served parts, add to the most under-served
    while n.sum() > count:
        excess = np.where(n > 1, n - quota, -np.inf)
        n[np.argmax(excess)] -= 1
    while n.sum() < count:
        n[np.argmax(np.where(positive, quota - n, -np.inf))] += 1
    return n


def sample_contacts(mesh, count, seed=0, face_part=None, face_facet=None):
    """Contacts with inward normals spread evenly over a surface and its parts.

    Every part gets an area-proportional share of ``count`` (at least one per
    part of positive area when ``count`` allows; when it does not, the largest
    parts get one each). ``OVERSAMPLE`` times as many candidates as contacts
    are drawn uniformly by area within each part, then contacts are chosen by
    farthest point sampling over all candidates, a part dropping out once it
    has its share: points are spread like blue noise and every prefix of the
    result is itself spread evenly. Same ``seed``, same arrays.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed mesh with outward face normals, F faces.
    count : int
        Contacts wanted (>= 1).
    seed : int
    face_part : (F,) int or None
        Part of every face (``part_of_faces``); None for one part.
    face_facet : (F,) int or None
        Facet of every face (``PlanarFacets.face_facet``); None for -1.

    Returns
    -------
    points : (count, 3) float64
        On the surface, in farthest-point order.
    normals : (count, 3) float64
        Inward unit normals (the face normals negated).
    face : (count,) int64
    part : (count,) int64
    facet : (count,) int64
    """
    count = int(count)
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    n_faces = len(mesh.faces)
    if n_faces == 0:
        raise ValueError("mesh has no faces")
    if not _is_closed(mesh):
        raise ValueError("mesh must be closed (watertight) with outward normals")
    area = np.asarray(mesh.area_faces, dtype=np.float64)

    def per_face(values, name, default):
        if values is None:
            return np.full(n_faces, default, dtype=np.int64)
        values = np.asanyarray(values)
        if values.shape != (n_faces,):
            raise ValueError(f"{name} must be ({n_faces},), got {values.shape}")
        if not np.issubdtype(values.dtype, np.integer):
            raise ValueError(f"{name} must be integer, got {values.dtype}")
        return values.astype(np.int64)

    face_part = per_face(face_part, "face_part", 0)
    face_facet = per_face(face_facet, "face_facet", -1)
    if face_part.min() < 0:
        raise ValueError("face_part must be >= 0")
    part_area = np.bincount(face_part, weights=area)
    shares = _shares(count, part_area)

    rng = np.random.default_rng(seed)
    cand_face, cand_part = [], []
    for p in np.flatnonzero(shares):
        faces_p = np.flatnonzero(face_part == p)
        weights = area[faces_p] / area[faces_p].sum()
        m = OVERSAMPLE * int(shares[p])
        cand_face.append(faces_p[rng.choice(len(faces_p), size=m, p=weights)])
        cand_part.append(np.full(m, p, dtype=np.int64))
    cand_face = np.concatenate(cand_face)
    cand_part = np.concatenate(cand_part)
    tri = np.asarray(mesh.triangles, dtype=np.float64)[cand_face]
    a, b = rng.random((2, len(cand_face), 1))
    fold = (a + b) > 1
    a, b = np.where(fold, 1 - a, a), np.where(fold, 1 - b, b)
    cand = tri[:, 0] + a * (tri[:, 1] - tri[:, 0]) + b * (tri[:, 2] - tri[:, 0])

    left = shares.copy()
    eligible = np.ones(len(cand), dtype=bool)
    dist = np.full(len(cand), np.inf)
    chosen = np.empty(count, dtype=np.int64)
    for i in range(count):
        j = int(np.argmax(np.where(eligible, dist, -1.0)))
        chosen[i] = j
        eligible[j] = False
        p = cand_part[j]
        left[p] -= 1
        if left[p] == 0:
            eligible[cand_part == p] = False
        dist = np.minimum(dist, ((cand - cand[j]) ** 2).sum(axis=1))
    face = cand_face[chosen]
    normals = -np.asarray(mesh.face_normals, dtype=np.float64)[face]
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    return (np.ascontiguousarray(cand[chosen]), np.ascontiguousarray(normals), face,
            cand_part[chosen], face_facet[face])
