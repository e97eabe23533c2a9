"""Planar facets: coplanar adjacent triangles grouped into convex planar facets.

:func:`planar_facets` grows planar regions over the face adjacency
(:func:`_planar_regions`), splits every non-convex region into convex pieces
(:func:`_convex_pieces`) and gives every piece its polygon
(:func:`_piece_polygon`). The coarse model whose facets the continuous graph
uses is :mod:`regrasp.geometry.mesh.coarse`.
"""

from dataclasses import dataclass

import numpy as np

#: Planar facets: default angle tolerance, plane distance tolerance (fraction of
#: the diagonal) and relative area slack of the convexity test.
FACET_ANGLE_TOL_DEG = 1.0
FACET_PLANE_RTOL = 1e-4
FACET_CONVEX_RTOL = 1e-6
#: Facets of the surface itself (:func:`surface_facets`): plane distance tolerance (a
#: fraction of the diagonal) and relative area slack of the convexity test, by measurement
#: on the bundled scans (docs/design.md §7).
SURFACE_PLANE_RTOL = 0.02
SURFACE_CONVEX_RTOL = 0.1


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


@dataclass(frozen=True, eq=False)
class _Faces:
    """The per-face arrays of a mesh that the facet search reads."""

    normals: np.ndarray  # (F, 3) outward unit normals
    triangles: np.ndarray  # (F, 3, 3)
    area: np.ndarray  # (F,)
    faces: np.ndarray  # (F, 3) vertex indices
    vertices: np.ndarray  # (V, 3)

    @classmethod
    def of(cls, mesh):
        return cls(normals=np.asarray(mesh.face_normals, dtype=np.float64),
                   triangles=np.asarray(mesh.triangles, dtype=np.float64),
                   area=np.asarray(mesh.area_faces, dtype=np.float64),
                   faces=np.asarray(mesh.faces, dtype=np.int64),
                   vertices=np.asarray(mesh.vertices, dtype=np.float64))


def planar_facets(mesh, angle_tol_deg=FACET_ANGLE_TOL_DEG, plane_rtol=FACET_PLANE_RTOL,
                  min_area_frac=0.0, convex_rtol=FACET_CONVEX_RTOL, minimax=False):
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
    convex_rtol : float
        A piece counts as convex while its triangles' area is within this share of their
        convex hull's (a curved surface's projected triangles are never exactly convex).
    minimax : bool
        A facet's normal is the centre of the least cap holding its faces' normals
        (:func:`cap_centre`) instead of their area-weighted mean: the largest angle of a
        face to its facet is then least.

    Returns
    -------
    PlanarFacets
    """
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
    data = _Faces.of(mesh)
    label, regions, start, nbr = _planar_regions(mesh, data, angle_tol_deg, plane_rtol)
    min_area = min_area_frac * float(data.area.sum())
    found = []  # (inward normal, polygon, area, faces, region) of every facet
    for r, members in enumerate(regions):
        found += [facet + (r,) for facet in
                  _region_facets(members, data, start, nbr, label, min_area, convex_rtol,
                                 minimax)]
    face_facet = np.full(n_faces, -1, dtype=np.int64)
    for k, facet in enumerate(found):
        face_facet[facet[3]] = k
    return PlanarFacets(
        normals=np.array([f[0] for f in found], dtype=np.float64).reshape(-1, 3),
        polygons=[f[1] for f in found], areas=np.array([f[2] for f in found], dtype=np.float64),
        faces=[f[3] for f in found], region=np.array([f[4] for f in found], dtype=np.int64),
        face_facet=face_facet)


def surface_facets(mesh, max_deviation_deg):
    """Convex planar elements over patches of the (decimated) surface itself, for the
    continuous graph: regions of faces whose normals are within ``max_deviation_deg`` of
    their seed's (:func:`planar_facets` with :data:`SURFACE_PLANE_RTOL` and
    :data:`SURFACE_CONVEX_RTOL`), each with its polygon on the patch's middle plane. The
    bounds of each (:func:`regrasp.geometry.mesh.coarse.facet_bounds`) are what the
    graph's cones are narrowed by."""
    return planar_facets(mesh, angle_tol_deg=max_deviation_deg, plane_rtol=SURFACE_PLANE_RTOL,
                         convex_rtol=SURFACE_CONVEX_RTOL, minimax=True)


def cap_centre(normals, rounds=400):
    """A unit vector whose largest angle to the unit ``normals (m, 3)`` is about the least
    (Badoiu and Clarkson's iteration towards the farthest normal, from their mean: within
    about 1 / rounds of the least cap's radius; any unit vector gives exact bounds, the
    least only the smallest)."""
    n = np.asarray(normals, dtype=np.float64)
    c = n.mean(axis=0)
    c /= np.linalg.norm(c)
    best, worst = c, float((n @ c).min())
    for i in range(1, int(rounds)):
        c = c + (n[np.argmin(n @ c)] - c) / (i + 1)
        c /= np.linalg.norm(c)
        w = float((n @ c).min())
        if w > worst:
            best, worst = c, w
    return best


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


def _planar_regions(mesh, data, angle_tol_deg, plane_rtol):
    """Coplanar adjacent faces, grown from the largest face not yet in a region.

    Returns
    -------
    label : (F,) int64
        Region of every face.
    regions : list of (r_i,) int64
        Sorted faces of every region.
    start, nbr : CSR neighbour lists over the nearly flat edges (:func:`_face_neighbours`).
    """
    cos_tol = np.cos(np.radians(angle_tol_deg))
    plane_tol = plane_rtol * float(np.linalg.norm(mesh.extents))
    # two faces within the tolerance of a seed are within twice of each other
    flat = np.asarray(mesh.face_adjacency_angles) <= np.radians(2 * angle_tol_deg) + 1e-12
    start, nbr = _face_neighbours(mesh, flat)
    label = np.full(len(data.area), -1, dtype=np.int64)
    regions = []
    for seed in np.argsort(-data.area, kind="stable"):
        if label[seed] >= 0:
            continue
        r = len(regions)
        label[seed] = r
        members = [seed]
        if start[seed + 1] > start[seed]:
            n0 = data.normals[seed]
            d0 = n0 @ data.triangles[seed, 0]
            stack = [seed]
            while stack:
                f = stack.pop()
                cand = nbr[start[f]:start[f + 1]]
                cand = cand[label[cand] < 0]
                if len(cand) == 0:
                    continue
                ok = (data.normals[cand] @ n0 >= cos_tol) & (
                    np.abs(data.triangles[cand] @ n0 - d0).max(axis=1) <= plane_tol)
                for g in cand[ok]:
                    label[g] = r
                    members.append(g)
                    stack.append(g)
        regions.append(np.array(sorted(members), dtype=np.int64))
    return label, regions, start, nbr


def _region_facets(members, data, start, nbr, label, min_area,
                   convex_rtol=FACET_CONVEX_RTOL, minimax=False):
    """The convex facets of one planar region of at least ``min_area``.

    Returns a list of ``(inward normal, polygon, area, faces)``.
    """
    if len(members) == 1:  # a lone triangle: its own convex facet
        f = members[0]
        if data.area[f] >= min_area:
            return [(0.0 - data.normals[f], data.triangles[f].copy(), float(data.area[f]),
                     members)]
        return []
    normal = (data.normals[members] * data.area[members, None]).sum(axis=0)
    normal /= np.linalg.norm(normal)
    u = np.cross(normal, np.eye(3)[np.argmin(np.abs(normal))])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    tri2 = np.stack([data.triangles[members] @ u, data.triangles[members] @ v], axis=-1)
    e1, e2 = tri2[:, 1] - tri2[:, 0], tri2[:, 2] - tri2[:, 0]
    a2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])

    def convex(local):
        # the triangles ``local`` make a convex polygon: their area is their hull's
        pts = tri2[local].reshape(-1, 2)
        s = a2[local].sum()
        return abs(_hull_area(pts) - s) <= convex_rtol * s

    if convex(np.arange(len(members))):
        pieces = [np.arange(len(members))]
    else:
        pieces = _convex_pieces(members, start, nbr, label, a2, convex)
    out = []
    for local in pieces:
        fid = members[local]
        piece_area = float(data.area[fid].sum())
        if piece_area < min_area:
            continue
        n, ring = _piece_polygon(data, fid, u, v, minimax)
        out.append((0.0 - n, np.ascontiguousarray(ring), piece_area, fid))  # 0.0 - x: no -0
    return out


def _hull_area(pts):
    """Area of the convex hull of 2D points (0 when they are collinear)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(pts).volume
    except QhullError:
        return 0.0


def _piece_polygon(data, fid, u, v, minimax=False):
    """Outward unit normal and polygon of a convex piece (faces ``fid``).

    The piece's vertices are projected on its mean plane (with ``minimax``, the plane
    whose normal is the :func:`cap_centre` of the faces' normals, midway between its
    farthest vertices on either side);
    ``u, v`` span the region's plane. The polygon runs counter-clockwise about the
    outward normal.
    """
    from scipy.spatial import ConvexHull

    n = (data.normals[fid] * data.area[fid, None]).sum(axis=0)
    n /= np.linalg.norm(n)
    if minimax and len(fid) > 1:
        n = cap_centre(data.normals[fid])
    vid = np.unique(data.faces[fid])
    pts = data.vertices[vid]
    h = pts @ n
    # with minimax, the plane midway between the farthest vertices on either side: the
    # least largest distance of the faces from a plane of that normal
    d = float(0.5 * (h.min() + h.max()) if minimax else np.mean(h))
    pts = pts - (pts @ n - d)[:, None] * n
    if len(fid) == 1:
        return n, pts[np.searchsorted(vid, data.faces[fid[0]])]
    ring = pts[ConvexHull(np.column_stack([pts @ u, pts @ v])).vertices]
    if np.cross(ring[1] - ring[0], ring[2] - ring[0]) @ n < 0:
        ring = ring[::-1]  # counter-clockwise about the outward normal
    return n, ring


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
    return _merge_pieces(pieces, neighbours, convex)


def _merge_pieces(pieces, neighbours, convex):
    """Merge adjacent pieces (lists of local faces) while their union is convex."""
    merged = True
    while merged and len(pieces) > 1:
        merged = False
        owner = np.empty(len(neighbours), dtype=np.int64)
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
