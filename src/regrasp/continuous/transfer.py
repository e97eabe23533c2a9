"""Facet plans on the real surface: does a plan made on the coarse model still hold when
each finger touches the object's (decimated) mesh instead? (docs/design.md §7)

A robot touches the real surface, not the coarse model. For every grasp a facet plan
holds (its start, the grasp after every switch and slide, and the samples along every
slide), each finger moves to the closest point of the mesh among the faces that face the
way its facet does (normals within 90 degrees: the side of the object the finger is on,
so that on a plate or a blade it does not land on the far face, which is as close), takes
the inward normal of the face there, and the grasp is tested again by the exact test
(HiGHS). The plan *transfers* when every one of them is force closure.

A switch's five-finger moment needs no test of its own: it holds the grasps before and
after, and a superset of a force-closure grasp is force closure.
"""

import math

import numpy as np

from ..grasp import closure, contact
from .plans import SLIDE_SAMPLES


def plan_grasps(steps):
    """Every grasp a plan holds, in order: each step's grasp, and before a slide's end
    ``SLIDE_SAMPLES`` samples along it (straight within the facets, as the plan's own
    check samples it).

    Parameters
    ----------
    steps : list of (action, (k, dim) positions) or (action, positions, (k, dim) normals)
        A step's normals (its fingers' facets' inward normals) go with each grasp it
        yields (a slide's fingers stay on their facets).

    Returns
    -------
    list of (k, dim) float64, or of (positions, normals) when the steps carry normals
    """
    out, before = [], None
    ts = np.linspace(0.0, 1.0, SLIDE_SAMPLES + 2)[1:-1]
    for step in steps:
        action, pos = step[0], np.asarray(step[1], dtype=np.float64)
        wrap = (lambda x: x) if len(step) < 3 else (lambda x, extra=tuple(step[2:]): (x, *extra))
        if action == "slide" and before is not None and before.shape == pos.shape:
            out += [wrap((1 - t) * before + t * pos) for t in ts]
        out.append(wrap(pos))
        before = pos
    return out


def to_surface(vertices, faces, points, facing=None, on=None):
    """The closest point of a triangle mesh to each point, and the inward unit normal of
    its face there.

    With ``facing`` (an inward unit normal for each point, the finger's facet's), only
    faces whose inward normal is within 90 degrees of it count: the closest point on the
    finger's side of the object. With ``on = (element of each point, faces of each
    element)``, only its element's faces count (elements of the surface itself).

    The mesh is moved to a frame of unit size first (trimesh's closest points have
    absolute tolerances). Normals come from the triangle's corners (outward winding, so
    inward is ``-(b - a) x (c - a)``), as the sampled contacts' do.

    Returns
    -------
    closest (m, 3), normals (m, 3), distance (m,) float64, face (m,) int64
    """
    import trimesh

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    lo = v.min(axis=0)
    size = float((v.max(axis=0) - lo).max()) or 1.0
    y = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - lo) / size
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    inward = -cross / np.linalg.norm(cross, axis=1)[:, None]
    if on is not None:  # each point on its element's own faces
        label = np.asarray(on[0], dtype=np.int64).ravel()
        groups = [(np.asarray(on[1][e], dtype=np.int64), np.flatnonzero(label == e))
                  for e in np.unique(label)]
    elif facing is None:
        groups = [(np.arange(len(f)), np.arange(len(y)))]
    else:  # one sub-mesh per facing direction (a finger's facet)
        facing = np.asarray(facing, dtype=np.float64).reshape(-1, 3)
        dirs, which = np.unique(facing, axis=0, return_inverse=True)
        groups = [(np.flatnonzero(inward @ d > 0), np.flatnonzero(which.ravel() == g))
                  for g, d in enumerate(dirs)]
    closest, distance = np.empty_like(y), np.empty(len(y))
    face = np.empty(len(y), dtype=np.int64)
    for sub, pts in groups:
        mesh = trimesh.Trimesh((v - lo) / size, f[sub], process=False)
        c, d, t = _closest_point(mesh, y[pts])
        closest[pts], distance[pts], face[pts] = c, d, sub[t]
    return closest * size + lo, inward[face], distance * size, face


def _closest_point(mesh, points):
    """The closest point of a mesh to each point, its distance and face: the least over
    trimesh's candidate faces (:func:`trimesh.proximity.nearby_faces`; of faces as close
    within rounding, the one facing the point most, as trimesh does). Not
    :func:`trimesh.proximity.closest_point`, which takes two candidates whose squared
    distances differ by less than an absolute ``1e-8`` as a tie and keeps the one whose
    normal faces the point: a point 3e-4 from the surface then lands up to 5 % farther
    than the closest one."""
    import trimesh

    cand = trimesh.proximity.nearby_faces(mesh, points)
    count = np.array([len(c) for c in cand], dtype=np.int64)
    flat = np.concatenate(cand).astype(np.int64)
    query = np.repeat(np.asarray(points, dtype=np.float64), count, axis=0)
    close = trimesh.triangles.closest_point(mesh.triangles[flat], query)
    d2 = ((close - query) ** 2).sum(axis=1)
    start = np.r_[0, np.cumsum(count)[:-1]]
    # the least of each point's candidates; on a tie (the closest point on an edge or a
    # corner, within rounding) the face whose outward normal points most at the point
    facing = np.einsum("ij,ij->i", mesh.face_normals[flat], query - close)
    best = np.empty(len(count), dtype=np.int64)
    for i, (a, n) in enumerate(zip(start, count)):
        d = d2[a:a + n]
        tie = np.flatnonzero(d <= d.min() * (1 + 1e-9) + 1e-30)
        best[i] = a + tie[np.argmax(facing[a:a + n][tie])]
    return close[best], np.sqrt(d2[best]), flat[best]


def transfer(vertices, faces, plans, mu, cone_edges, margin, center, radius, on=None):
    """Check facet plans on the real surface.

    Parameters
    ----------
    vertices, faces
        The decimated mesh (outward winding).
    plans : list of list of (action, (k, 3) positions[, (k, 3) normals])
        Each plan's steps (``facet_plans`` rows in step order), with the inward normals
        of the fingers' facets: each finger then moves to the closest point on its own
        side of the object (:func:`to_surface`).
    mu, cone_edges, margin, center, radius
        The friction pyramid and the wrench frame of the plans' own checks.
    on : list of (f_i,) int or None
        Each facet's mesh faces (elements of the surface): the steps then carry each
        finger's facet id last, and a finger lands on its facet's own faces.

    Returns
    -------
    transfers : (p,) bool
        Every grasp of the plan is force closure on the mesh (HiGHS).
    depth : (p,) float64
        The weakest LP depth over those grasps (negative: not force closure there).
    moved : (p,) float64
        The farthest any finger of the plan moved to reach the mesh.
    """
    grasps = [plan_grasps(steps) for steps in plans]
    flat = [g for gs in grasps for g in gs]
    transfers = np.ones(len(plans), dtype=bool)
    depth = np.full(len(plans), np.inf)
    moved = np.zeros(len(plans))
    if not flat:
        return transfers, depth, moved
    oriented = isinstance(flat[0], tuple)
    k = (flat[0][0] if oriented else flat[0]).shape[0]
    points, normals, dist, _ = to_surface(
        vertices, faces, np.concatenate([g[0] if oriented else g for g in flat]),
        np.concatenate([g[1] for g in flat]) if oriented else None,
        None if on is None else (np.concatenate([g[2] for g in flat]), on))
    w = contact.primitive_wrenches(points, normals, mu=mu, edges=cone_edges, margin=margin,
                                   center=center, radius=radius)
    start = closure.WarmStart()  # a plan's grasps differ little from one to the next
    row = 0
    for p, gs in enumerate(grasps):
        for _ in gs:
            ids = np.arange(row, row + k)
            fc, d = closure.fc_reference(contact.grasp_wrenches(w, ids), start=start)
            transfers[p] &= bool(fc)
            depth[p] = min(depth[p], float(d))
            moved[p] = max(moved[p], float(dist[ids].max()))
            row += k
    return transfers, depth, moved



def landing_regions(el, vertices, faces, on, steps=30):
    """Elements of the surface that a finger can land from with a known bound.

    A finger at ``x`` on element ``e`` lands at the closest point of ``e``'s own mesh
    faces ``on[e]`` (:func:`to_surface`). When ``x`` lies over one of those faces (in the
    projection on the element's plane), the point of the face straight over ``x`` is no
    farther than the height between them, so the landing moves the finger no farther.
    So each element's region is first cut down (by half-planes at the notches of the
    faces' outline, or shrunk about a point deep in the covered part, whichever keeps
    more: :func:`_cut_region`) until the faces' projection covers it; then its ``delta`` is
    set to the largest height of the faces' parts over the region (normalised; exact: each
    face's part over the region is a convex polygon, and a height is largest at one of its
    corners; the surface facets' planes lie midway between their farthest vertices). The
    depth margin the pieces then keep (:func:`regrasp.kernels.pieces.fill_piece`) makes
    every grasp of the graph hold at the landed contacts, the narrowed cones covering the
    faces' normals.

    Parameters
    ----------
    el : Elements
        3D elements whose planes the faces lie over.
    vertices, faces
        The decimated mesh.
    on : list of (f_e,) int
        Each element's faces.

    Returns
    -------
    elements : Elements
        With the regions cut down and ``delta`` set.
    kept : (E,) float64
        The share of each region's area kept (1: the faces covered it; 0: no part of it).
    """
    import shapely

    v = (np.asarray(vertices, dtype=np.float64) - el.center) / el.radius
    f = np.asarray(faces, dtype=np.int64)
    out = el.take(np.arange(len(el)))
    E, R = el.region_A.shape[:2]
    out.region_A = np.concatenate([el.region_A, np.zeros((E, MAX_CUTS, 2))], axis=1)
    out.region_b = np.concatenate([el.region_b, np.ones((E, MAX_CUTS))], axis=1)
    kept = np.ones(len(el))
    for e in range(len(el)):
        tri = v[f[np.asarray(on[e], dtype=np.int64)]]  # (t, 3, 3)
        rel = tri - el.origin[e]
        height = rel @ el.normal[e]  # (t, 3)
        loc = rel @ el.basis[e]  # (t, 3, 2)
        cross = ((loc[:, 1, 0] - loc[:, 0, 0]) * (loc[:, 2, 1] - loc[:, 0, 1])
                 - (loc[:, 1, 1] - loc[:, 0, 1]) * (loc[:, 2, 0] - loc[:, 0, 0]))
        flat = np.abs(cross) > 0
        polys = shapely.polygons(np.concatenate([loc, loc[:, :1]], axis=1)[flat])
        cover = shapely.union_all(polys)
        region = _region_polygon(el.region_A[e], el.region_b[e])
        if not region.is_empty and not _covers(cover, region):
            cut = _cut_region(region, cover, el.region_A[e], el.region_b[e], steps)
            if cut is None:
                kept[e] = 0.0
                out.region_A[e] = 0.0
                out.region_A[e, 0, 0] = 1.0
                out.region_b[e] = 1.0
                out.region_b[e, 0] = -1.0  # empty
                continue
            A, b, region = cut
            kept[e] = region.area / _region_polygon(el.region_A[e], el.region_b[e]).area
            out.region_A[e] = 0.0
            out.region_b[e] = 1.0
            out.region_A[e, :len(A)] = A
            out.region_b[e, :len(A)] = b
        # the heights of the faces' parts over the region: at the corners of each
        # part (affine on a face), and every corner of a face flat in projection
        clip = shapely.intersection(polys, region)
        xy, which = shapely.get_coordinates(clip, return_index=True)
        M = np.concatenate([loc, np.ones((len(loc), 3, 1))], axis=2)
        coef = np.linalg.solve(M[flat], height[flat][:, :, None])[:, :, 0]  # h = a . (u, 1)
        hs = np.concatenate([np.einsum("ij,ij->i", np.c_[xy, np.ones(len(xy))],
                                       coef[which]),
                             height[~flat].ravel()])
        if len(hs) == 0:
            continue
        # (a hair over: the landing's own rounding)
        out.delta[e] = float(np.abs(hs).max()) * (1 + 1e-9) + 1e-12
    used = out.region_A.any(axis=(0, 2))
    last = int(np.flatnonzero(used).max(initial=R - 1)) + 1
    out.region_A, out.region_b = out.region_A[:, :last].copy(), out.region_b[:, :last].copy()
    return out, kept


#: A region cut down to where its faces lie under it gets at most this many new sides.
MAX_CUTS = 4


def _covers(cover, region):
    """Whether ``cover`` covers ``region`` up to rounding (what is left out has no area
    above 1e-14 of the region's: shapely's ``covers`` fails on shared borders)."""
    rest = region.difference(cover)
    return rest.is_empty or rest.area <= 1e-14 * region.area


def _cut_region(region, cover, A, b, steps):
    """The larger of two convex parts of ``region`` (``A u <= b``) that ``cover`` covers:
    the region cut by up to :data:`MAX_CUTS` half-planes, each through the uncovered point
    nearest a pole of the covered part and square to the way there (a notch in the
    faces' outline is cut off at its deepest point), and the region shrunk about that pole
    (by bisection, ``steps``). Returns (rows, b, polygon), or None when no part is covered."""
    from shapely import affinity
    from shapely.geometry import Point, Polygon
    from shapely.ops import nearest_points, polylabel

    inner = region.intersection(cover)
    if inner.is_empty or inner.area <= 0:
        return None
    part = max(getattr(inner, "geoms", [inner]), key=lambda g: g.area)
    c = np.asarray(polylabel(part, tolerance=1e-4 * math.sqrt(part.area)).coords[0])
    real = np.flatnonzero(A.any(axis=1))
    best = None
    rows, rhs, poly = list(A[real]), list(b[real]), region
    for _ in range(MAX_CUTS):
        rest = poly.difference(cover)
        if rest.is_empty or rest.area <= 1e-14 * poly.area:
            best = (np.array(rows), np.array(rhs), poly)
            break
        p = np.asarray(nearest_points(rest, Point(c))[0].coords[0])
        a = p - c
        if a @ a <= 1e-24:
            break
        rows.append(a)
        rhs.append(float(a @ p))
        w = a / math.sqrt(a @ a)  # the half-plane w . u <= w . p, as a polygon
        t = np.array([-w[1], w[0]]) * 16.0
        poly = poly.intersection(Polygon([p + t, p + t - 16.0 * w, p - t - 16.0 * w, p - t]))
    lo, hi = 0.0, 1.0
    for _ in range(steps):
        s = 0.5 * (lo + hi)
        if _covers(cover, affinity.scale(region, s, s, origin=tuple(c))):
            lo = s
        else:
            hi = s
    if best is None or lo * lo * region.area > best[2].area:
        # u in c + s (R - c)  <=>  A u <= s b + (1 - s) A c
        best = (A[real], lo * b[real] + (1.0 - lo) * (A[real] @ c),
                affinity.scale(region, lo, lo, origin=tuple(c)))
    return best


def _region_polygon(A, b):
    """The polygon ``{u : A u <= b}`` (zero rows ignored) of a bounded 2D region."""
    from shapely.geometry import Polygon, box

    region = box(-4.0, -4.0, 4.0, 4.0)
    for a, c in zip(A, b):
        if not a.any():
            continue
        t = np.array([-a[1], a[0]])
        p = a * c / (a @ a)
        region = region.intersection(Polygon([p + 16 * t, p + 16 * t - 16 * a,
                                              p - 16 * t - 16 * a, p - 16 * t]))
    return region
