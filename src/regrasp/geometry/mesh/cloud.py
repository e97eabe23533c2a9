"""From a point cloud to a closed surface: normals, orientation, Poisson, convex hull.

Normals are estimated where missing (open3d hybrid KNN/radius search),
oriented consistently over the tangent-plane graph, then flipped as a whole
to point away from the centroid on average. The surface is a screened
Poisson reconstruction (open3d), repaired as a mesh and kept when it is
closed and fits the points (:func:`_fit_error`); otherwise the convex hull
of the points is used. :func:`_convex_hull` (outward faces of the hull of
points) also closes CoACD's parts (:mod:`regrasp.geometry.mesh.parts`).
"""

import numpy as np

from ...errors import Rejected
from .repair import _check_finite, _repair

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


def _from_cloud(points, normals, poisson_depth):
    """Orient a cloud's normals and reconstruct its closed surface.

    Returns
    -------
    mesh : trimesh.Trimesh
        One closed body with outward normals.
    surface : str
        ``"poisson"`` or ``"convex_hull"``.
    dropped : int
        Bodies of the surface dropped by the repair.
    notes : list of str
    points : (n, 3) float64
        The distinct points, in file order.
    normals : (n, 3) float64
        Their outward unit normals.
    """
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
        raise Rejected(
            f"too few points: {len(points)} distinct (need at least {MIN_CLOUD_POINTS})")
    diag = float(np.linalg.norm(np.ptp(points, axis=0)))
    tree = cKDTree(points)
    spacing = float(np.median(tree.query(points, k=2)[0][:, 1]))
    normals = _outward_normals(points, normals, tree, diag, notes)

    tol = SURFACE_FIT_FRAC * diag + SURFACE_FIT_SPACINGS * spacing
    try:
        mesh, dropped, repair_notes = _poisson(points, normals, poisson_depth)
        fit = _fit_error(mesh, points, tree)
        if fit > tol:
            raise Rejected(f"Poisson surface is {fit:.3g} from the points (tolerance {tol:.3g})")
        notes += repair_notes
        surface = "poisson"
    except Rejected as exc:
        vertices, faces = _convex_hull(points)
        mesh, dropped, repair_notes = _repair(vertices, faces)
        notes += [f"convex hull used: {exc}"] + repair_notes
        surface = "convex_hull"
    return mesh, surface, dropped, notes, points, normals


def _outward_normals(points, normals, tree, diag, notes):
    """Unit normals of a cloud, read or estimated, pointing outward on average.

    ``normals`` is None or as read; what is done is appended to ``notes``.
    """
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
            raise Rejected(
                f"point cloud too sparse for normals: a median of {median:g} neighbours "
                f"within radius {radius:.3g} (need {NORMAL_MIN_NEIGHBOURS})"
            )
        normals = _estimate_normals(points, radius)
        notes.append("estimated normals")
    outward = np.einsum("ij,ij->i", normals, points - points.mean(axis=0))
    if outward.mean() < 0:
        normals = -normals
        notes.append("flipped normals to point outward")
    return np.ascontiguousarray(normals)


def _convex_hull(points):
    """Vertices and outward faces of the convex hull of ``(n, 3)`` points."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except QhullError:
        raise Rejected("encloses no volume: the points are (nearly) coplanar") from None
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
        raise Rejected("point cloud too sparse for normals: estimation failed")
    return normals / norm[:, None]


def _poisson(points, normals, depth):
    """Screened Poisson surface of an oriented cloud, repaired (see :func:`_repair`)."""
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
        raise Rejected("Poisson reconstruction returned no surface")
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
