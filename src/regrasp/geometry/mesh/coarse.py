"""The coarse polyhedral model of an object: its planar facets are the continuous graph's.

:func:`coarse_model` tries several closed polyhedra with at most ``max_facets``
convex planar facets (:func:`regrasp.geometry.mesh.facets.planar_facets`), measures how
far each parts from the surface (:func:`coarse_error`, the two-sided Hausdorff
distance sampled densely, as a fraction of the bounding-box diagonal) and keeps
the one with the fewest facets within the error bound (the one with the least
error when none is). The candidates:

- the surface itself, when it has at most ``max_facets`` facets (a box, a prism:
  error 0);
- quadric decimations to ``facet_faces`` faces and more, up to what ``max_facets``
  allows, by open3d (:func:`regrasp.geometry.mesh.decimation.decimate`) and by
  fast-simplification (:func:`_fast_quadric`);
- convex hulls of the surface's hull vertices chosen greedily, farthest outside
  first (:func:`_greedy_hull`), with a few facet budgets. Thin objects (a plate, a
  knife, a fork) are where they matter: open3d's decimation stops there at
  hundreds of faces (it refuses collapses that flip a face), and a hull of a
  nearly convex thin object stays exactly as thin as the object.
"""

import dataclasses

import numpy as np

from .facets import FACET_ANGLE_TOL_DEG, planar_facets

#: Faces wanted in the first decimation of the coarse model (more are tried when
#: its error exceeds the bound).
FACET_FACES = 24
#: Facets a coarse model may have (the continuous graph's ``max_facets``).
COARSE_MAX_FACETS = 40
#: Largest deviation from the surface a coarse model should keep (a fraction of the
#: bounding-box diagonal); when no candidate does, the least deviating is kept.
COARSE_ERROR = 0.05
#: Samples a side for the measured deviation (plus every vertex).
COARSE_SAMPLES = 20000
#: Decimation targets, as multiples of ``facet_faces``, tried in this order.
COARSE_TARGETS = (0.5, 0.75, 1.0, 4 / 3, 5 / 3, 2.0, 2.5, 3.0)


@dataclasses.dataclass(frozen=True)
class CoarseNote:
    """How a coarse model was chosen: ``method`` ("surface", "decimation" or "hull"),
    its ``error`` (:func:`coarse_error`), ``facets``, and ``tried`` (every candidate's
    ``(method, facets, error)``)."""

    method: str
    error: float
    facets: int
    tried: tuple


def coarse_error(surface, coarse, samples=COARSE_SAMPLES, seed=0):
    """Two-sided Hausdorff distance between two surfaces, a fraction of the diagonal.

    The largest distance from a point of either surface to the other one, over
    ``samples`` area-uniform points of each and all their vertices (so the measure
    is a lower bound of the exact distance, tight up to the sample spacing), divided
    by the bounding-box diagonal of ``surface``. Distances are exact point-to-triangle
    distances (open3d's ``RaycastingScene``, in single precision in the frame of the
    diagonal: about 1e-7 of the diagonal).
    """
    return _Deviation(surface, samples, seed).of(coarse)


class _Deviation:
    """:func:`coarse_error` from one surface to many candidates: the surface's samples
    and distance scene are made once."""

    def __init__(self, surface, samples=COARSE_SAMPLES, seed=0):
        self.lo, self.diag = _frame(surface.vertices)
        self.samples, self.seed = int(samples), seed
        if self.diag > 0:
            self.points = self._samples(surface)
            self.scene = _scene(self._unit(surface.vertices), surface.faces)

    def _unit(self, x):
        # the frame of the diagonal (single-precision distances lose nothing there)
        return (np.asarray(x, dtype=np.float64) - self.lo) / self.diag

    def _samples(self, mesh):
        import trimesh

        pts, _ = trimesh.sample.sample_surface(mesh, self.samples, seed=self.seed)
        return self._unit(np.vstack([pts, np.asarray(mesh.vertices)]))

    def of(self, coarse):
        if not self.diag > 0:
            return 0.0
        there = _scene(self._unit(coarse.vertices), coarse.faces)
        return max(float(_distance(there, self.points).max()),
                   float(_distance(self.scene, self._samples(coarse)).max()))


def face_deviation(surface, coarse):
    """Distance from every face centre of ``surface`` to ``coarse``, as a fraction of the
    diagonal of ``surface`` (where the two part: the report's coarse model panel)."""
    v = np.asarray(surface.vertices, dtype=np.float64)
    lo, diag = _frame(v)
    if not diag > 0:
        return np.zeros(len(surface.faces))
    centres = v[np.asarray(surface.faces)].mean(axis=1)
    return _distance(_scene((np.asarray(coarse.vertices) - lo) / diag, coarse.faces),
                     (centres - lo) / diag)


def _frame(vertices):
    """The lowest corner and the diagonal of the bounding box."""
    v = np.asarray(vertices, dtype=np.float64)
    return v.min(axis=0), float(np.linalg.norm(np.ptp(v, axis=0)))


def _scene(vertices, faces):
    """An open3d ``RaycastingScene`` of a triangle surface (single precision)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(vertices, dtype=np.float32)),
                        o3d.core.Tensor(np.asarray(faces, dtype=np.uint32)))
    return scene


def _distance(scene, points):
    """Distance of every point to the scene's surface (exact per triangle)."""
    import open3d as o3d

    return scene.compute_distance(
        o3d.core.Tensor(np.asarray(points, dtype=np.float32))).numpy().astype(np.float64)


def _greedy_hull(points, budgets):
    """Convex polyhedra with at most ``b`` facets (each ``b`` of ``budgets``) inside the
    hull of ``points``.

    Starts from four extreme hull vertices (farthest from the centroid, farthest
    from it, farthest from their line, farthest from their plane) and adds the hull
    vertex farthest outside the current hull. A budget's polyhedron is the last one
    before the first with more than ``b`` planar facets (one sequence serves every
    budget). Returns ``{b: hull}``: closed trimeshes with outward normals, None when even
    the first has more facets or is flat.
    """
    import trimesh

    hull = trimesh.convex.convex_hull(np.asarray(points, dtype=np.float64))
    p = np.asarray(hull.vertices)
    i0 = int(np.argmax(np.linalg.norm(p - p.mean(axis=0), axis=1)))
    i1 = int(np.argmax(np.linalg.norm(p - p[i0], axis=1)))
    d = p[i1] - p[i0]
    off = (p - p[i0]) - np.outer((p - p[i0]) @ d / (d @ d), d)
    i2 = int(np.argmax(np.linalg.norm(off, axis=1)))
    i3 = int(np.argmax(np.abs((p - p[i0]) @ np.cross(d, p[i2] - p[i0]))))
    chosen = [i0, i1, i2, i3]
    best, open_ = dict.fromkeys(budgets), set(budgets)
    scale = float(np.linalg.norm(hull.extents))
    while open_ and len(set(chosen)) == len(chosen):
        try:
            h = trimesh.convex.convex_hull(p[chosen])
        except Exception:  # qhull: flat or degenerate start (scipy's QhullError)
            break
        k = len(planar_facets(h)) if h.is_watertight and h.volume > 0 else None
        open_ -= {b for b in open_ if k is None or k > b}
        for b in open_:
            best[b] = h
        outside = (p @ h.face_normals.T - np.einsum("ij,ij->i", h.triangles[:, 0],
                                                     h.face_normals)).max(axis=1)
        j = int(np.argmax(outside))
        if outside[j] <= 1e-9 * scale:  # every hull vertex is in: the hull itself
            break
        chosen.append(j)
    return best


def _cut_hull(points, budgets):
    """Convex polyhedra with at most ``b`` facets (each ``b`` of ``budgets``) around the
    hull of ``points``.

    Starts from the oriented bounding box (trimesh) and cuts it, again and again, by the
    plane of the hull facet that its farthest vertex lies farthest outside of (scipy's
    halfspace intersection). A budget's polyhedron is the last one before the first with
    more than ``b`` facets, within ``4 b`` cuts (one sequence serves every budget). It
    holds the hull, touches it on every facet and keeps the hull's large facets, a
    plate's two faces for one, in their planes. Returns ``{b: hull}``: closed trimeshes
    with outward normals, or None.
    """
    import trimesh
    from scipy.spatial import HalfspaceIntersection, QhullError

    hull = trimesh.convex.convex_hull(np.asarray(points, dtype=np.float64))
    hf = planar_facets(hull)
    normals = -np.asarray(hf.normals)  # outward
    offsets = np.array([n @ poly[0] for n, poly in zip(normals, hf.polygons)])
    to_box, _ = trimesh.bounds.oriented_bounds(hull)
    rot = np.linalg.inv(to_box)[:3, :3]
    box_n = np.vstack([rot.T, -rot.T])  # rows: the box's axes, both ways
    box_d = (box_n @ hull.vertices.T).max(axis=1)
    planes = [np.hstack([box_n, -box_d[:, None]])]
    inner = hull.vertices.mean(axis=0)
    scale = float(np.linalg.norm(hull.extents))
    best, open_ = dict.fromkeys(budgets), set(budgets)
    for cut in range(4 * max(budgets)):
        open_ -= {b for b in open_ if cut >= 4 * b}
        if not open_:
            break
        h = np.vstack(planes)
        try:
            corners = HalfspaceIntersection(h, inner).intersections
            poly = trimesh.convex.convex_hull(corners)
        except (QhullError, ValueError):
            break
        k = len(planar_facets(poly))
        open_ -= {b for b in open_ if k > b}
        for b in open_:
            best[b] = poly
        gap = corners @ normals.T - offsets  # how far every corner is outside each plane
        i, j = np.unravel_index(np.argmax(gap), gap.shape)
        if gap[i, j] <= 1e-9 * scale:  # the hull itself
            break
        planes.append(np.hstack([normals[j], -offsets[j]])[None])
    return best


def _fast_quadric(surface, target):
    """Quadric decimation by trimesh's ``simplify_quadric_decimation`` (the
    fast-simplification package), cleaned and outward; None when it is not closed.

    It collapses what open3d's decimation refuses (open3d stops at hundreds of faces on
    some hollow and thin objects) but makes non-manifold sheets of thin objects, which
    the closedness check drops.
    """
    from .repair import _clean, _fix_winding, _is_closed

    out = surface.simplify_quadric_decimation(face_count=int(target))
    out = _clean(out)
    if not (len(out.faces) and _is_closed(out)):
        return None
    _fix_winding(out)
    if out.is_watertight and out.volume < 0:
        out.invert()
    return out


def _candidates(surface, facet_faces, max_facets):
    """``(method, mesh)`` of every candidate coarse model (:mod:`regrasp.geometry.mesh.coarse`)."""
    from .decimation import decimate

    n = len(surface.faces)
    seen = set()
    for m in COARSE_TARGETS:
        target = max(4, int(round(facet_faces * m)))
        if target in seen or target >= n:
            continue
        seen.add(target)
        cand, _ = decimate(surface, target, volume_rtol=np.inf)
        if len(cand.faces) < n:
            yield "decimation", cand
        cand = _fast_quadric(surface, target)
        if cand is not None:
            yield "decimation", cand
    budgets = sorted({max(4, max_facets // 4), max(4, max_facets // 2), max_facets})
    inside, around = _greedy_hull(surface.vertices, budgets), _cut_hull(surface.vertices, budgets)
    for budget in budgets:
        for hull in (inside[budget], around[budget]):
            if hull is not None:
                yield "hull", hull


def coarse_model(surface, facet_faces=FACET_FACES, max_facets=COARSE_MAX_FACETS,
                 max_error=COARSE_ERROR, angle_tol_deg=FACET_ANGLE_TOL_DEG, min_area_frac=0.0,
                 seed=0):
    """A coarse polyhedral model of a surface, its planar facets and how it was chosen.

    Every candidate (this module's docstring) that is closed, has one body and at most
    ``max_facets`` facets is measured by :func:`coarse_error`; the one with the fewest
    facets within ``max_error`` is kept (ties: the smaller error), or, when none is
    within it, the one with the least error. The surface is kept as it is when its own
    facets are at most ``max_facets`` (error 0), and when no candidate qualifies (then
    its facets may exceed ``max_facets``: the continuous graph uses the largest).
    ``face_facet`` labels the faces of ``surface``: every face gets the facet of the
    coarse face nearest its centre (``trimesh.proximity.closest_point``).

    Parameters
    ----------
    surface : trimesh.Trimesh
        A closed mesh with outward normals, F faces.
    facet_faces : int
        Faces of the first (coarsest but one) decimation tried (>= 4).
    max_facets : int
        Facets a coarse model may have (>= 4).
    max_error : float
        Deviation bound, a fraction of the diagonal (> 0).
    angle_tol_deg, min_area_frac : float
        As in :func:`regrasp.geometry.mesh.facets.planar_facets`.
    seed : int
        Seed of the error's surface samples.

    Returns
    -------
    coarse : trimesh.Trimesh
        The coarse model (``surface`` itself when it is kept).
    facets : PlanarFacets
        Facets of ``coarse`` (``faces`` index the faces of ``coarse``);
        ``face_facet`` is ``(F,)``, the facet of every face of ``surface``.
    note : CoarseNote
    """
    facet_faces, max_facets, max_error = int(facet_faces), int(max_facets), float(max_error)
    if facet_faces < 4 or max_facets < 4:
        raise ValueError(f"facet_faces and max_facets must be >= 4, got {facet_faces}, "
                         f"{max_facets}")
    if not max_error > 0:
        raise ValueError(f"max_error must be > 0, got {max_error}")

    def facets_of(m):
        return planar_facets(m, angle_tol_deg=angle_tol_deg, min_area_frac=min_area_frac)

    own = facets_of(surface)
    if len(own) <= max_facets:
        return surface, own, CoarseNote("surface", 0.0, len(own), (("surface", len(own), 0.0),))
    tried = []  # (facets, error, order, method, mesh, PlanarFacets)
    deviation = _Deviation(surface, seed=seed)
    for method, cand in _candidates(surface, facet_faces, max_facets):
        if not (cand.is_watertight and cand.body_count == 1 and cand.volume > 0):
            continue
        f = facets_of(cand)
        if len(f) <= max_facets:
            tried.append((len(f), deviation.of(cand), len(tried), method, cand, f))
    summary = tuple((t[3], t[0], t[1]) for t in tried)
    if not tried:
        return surface, own, CoarseNote("surface", 0.0, len(own), summary)
    within = [t for t in tried if t[1] <= max_error]
    k, err, _, method, coarse, facets = (min(within) if within else
                                          min(tried, key=lambda t: (t[1], t[0], t[2])))
    import trimesh.proximity

    _, _, tri = trimesh.proximity.closest_point(coarse, surface.triangles_center)
    facets = dataclasses.replace(facets, face_facet=np.asarray(facets.face_facet)[tri])
    return coarse, facets, CoarseNote(method, err, k, summary)


def polygon_distance(points, polygon, normal=None):
    """Distance of every point (n, 3) to a convex planar polygon (m, 3) with ``normal``
    (None: the ring's own, Newell's): the distance to its plane and, where a point's
    projection falls outside it, to its boundary too (exact)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    poly = np.asarray(polygon, dtype=np.float64)
    if normal is None:
        normal = np.cross(poly, np.roll(poly, -1, axis=0)).sum(axis=0)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    u = poly[1] - poly[0]
    u = u - (u @ n) * n
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    c = poly[0]
    h = (p - c) @ n
    q = np.column_stack([(p - c) @ u, (p - c) @ v])
    r = np.column_stack([(poly - c) @ u, (poly - c) @ v])
    a, b = r, np.roll(r, -1, axis=0)
    ab = b - a
    # the projection is inside where it is on one side of every edge (either orientation)
    side = ab[None, :, 0] * (q[:, None, 1] - a[None, :, 1]) - \
        ab[None, :, 1] * (q[:, None, 0] - a[None, :, 0])
    inside = (side >= -1e-15).all(axis=1) | (side <= 1e-15).all(axis=1)
    t = np.clip(((q[:, None] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0, 1)
    near = a[None] + t[..., None] * ab[None]
    e = np.where(inside, 0.0, np.linalg.norm(q[:, None] - near, axis=-1).min(axis=1))
    return np.hypot(h, e)


def facet_bounds(surface, facets):
    """How far the surface under each facet departs from it: the largest angle (degrees)
    between the outward normal of a face under the facet and the facet's own, and the
    largest distance of a point of those faces to the facet's polygon (exact: the
    distance to a convex set is convex, so it is largest at a vertex), and the faces.

    A face is under the facet ``facets.face_facet`` gives it (the facet of the coarse face
    nearest its centre). A facet with no face under it has bounds 0.

    Returns
    -------
    max_angle_deg : (k,) float64
    max_distance : (k,) float64
        In the units of ``surface``.
    faces : list of (f_i,) int64
    """
    V = np.asarray(surface.vertices, dtype=np.float64)
    F = np.asarray(surface.faces, dtype=np.int64)
    fn = np.asarray(surface.face_normals, dtype=np.float64)
    k = len(facets.normals)
    angle, dist, faces = np.zeros(k), np.zeros(k), []
    ff = np.asarray(facets.face_facet)
    for f in range(k):
        under = np.flatnonzero(ff == f)
        faces.append(under)
        if not len(under):
            continue
        out = -np.asarray(facets.normals[f], dtype=np.float64)
        cos = np.clip(fn[under] @ out, -1.0, 1.0)
        angle[f] = float(np.degrees(np.arccos(cos.min())))
        verts = V[np.unique(F[under])]
        dist[f] = float(polygon_distance(verts, facets.polygons[f], out).max())
    return angle, dist, faces
