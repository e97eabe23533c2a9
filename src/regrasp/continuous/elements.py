"""The elements fingers are put on: polygon edges (2D) and convex planar facets (3D).

docs/design.md §7. A finger on element ``e`` sits at ``x = o_e + B_e u``
with local coordinates ``u`` in the element's (inset) region ``A_e u <=
b_e``. All geometry is normalised: coordinates are ``(x - centre) /
radius`` with the object's centre and radius, so tolerances are relative to
its size.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from ..grasp import contact

#: Fingers stay this far (a fraction of the element's size) from element borders.
INSET = 0.02
#: A facet region has at most this many sides (bigger facets are replaced by
#: an inscribed polygon: a little less area, fewer LP rows).
MAX_SIDES = 8


@dataclass
class Elements:
    """The edges (2D) or convex facets (3D) of an object, normalised.

    Attributes
    ----------
    dim : int
        2 or 3.
    origin : (E, D) float64
        A point of each element (normalised coordinates).
    basis : (E, D, D - 1) float64
        Orthonormal directions spanning each element.
    normal : (E, D) float64
        Inward unit normals.
    region_A, region_b : (E, R, D - 1), (E, R) float64
        The element's (inset) extent in local coordinates, ``A u <= b``;
        zero rows with ``b = 1`` pad.
    center : (D,) float64
    radius : float
        Normalisation: ``x_world = center + radius * x``.
    vertices : list of (v, D) float64
        Each element's vertices in world coordinates (an edge's two ends).
    delta : (E,) float64
        How far (normalised) a finger's real contact may lie from its position on the
        element (0: the element is the surface). The pieces keep a depth margin for it:
        their grasps hold with every finger moved anywhere within its element's
        ``delta`` (:func:`regrasp.kernels.pieces.fill_piece`).
    """

    dim: int
    origin: np.ndarray
    basis: np.ndarray
    normal: np.ndarray
    region_A: np.ndarray
    region_b: np.ndarray
    center: np.ndarray
    radius: float
    vertices: list = field(default_factory=list)
    delta: np.ndarray = None

    def __post_init__(self):
        if self.delta is None:
            self.delta = np.zeros(len(self.origin))
        self.delta = np.broadcast_to(np.asarray(self.delta, dtype=np.float64),
                                     (len(self.origin),)).copy()

    def __len__(self):
        return len(self.origin)

    @property
    def fingers(self):
        return self.dim + 1

    def world(self, elements, u):
        """World positions of fingers ``u (..., D - 1)`` on ``elements (...)``."""
        elements = np.asarray(elements)
        x = self.origin[elements] + np.einsum("...ij,...j->...i", self.basis[elements], u)
        return self.center + self.radius * x

    def local(self, elements, points):
        """Local coordinates of world points projected on their elements."""
        elements = np.asarray(elements)
        y = (np.asarray(points, dtype=np.float64) - self.center) / self.radius
        return np.einsum("...ij,...i->...j", self.basis[elements], y - self.origin[elements])

    def inside(self, elements, u, tol=1e-9):
        """Whether local coordinates lie in their elements' (inset) regions."""
        elements = np.asarray(elements)
        v = np.einsum("...rj,...j->...r", self.region_A[elements], u) - self.region_b[elements]
        return (v <= tol).all(axis=-1)

    def take(self, idx):
        """The elements ``idx`` only (same normalisation)."""
        idx = np.asarray(idx, dtype=np.int64)
        return Elements(self.dim, self.origin[idx], self.basis[idx], self.normal[idx],
                        self.region_A[idx], self.region_b[idx], self.center, self.radius,
                        [self.vertices[i] for i in idx], self.delta[idx])

    def sizes(self):
        """Length (2D) or area (3D) of every element, in world units."""
        out = np.zeros(len(self))
        for e, v in enumerate(self.vertices):
            v = np.asarray(v, dtype=np.float64)
            if self.dim == 2:
                out[e] = float(np.linalg.norm(v[1] - v[0]))
            else:
                out[e] = 0.5 * float(np.linalg.norm(np.cross(v - v[0], np.roll(v, -1, axis=0)
                                                             - v[0]).sum(axis=0)))
        return out

    def largest(self, count):
        """The ``count`` largest elements (all when there are no more).

        Returns
        -------
        elements : Elements
            Those elements, in their original order.
        ids : (m,) int64
            Their indices here.
        share : float
            Their share of the total length or area (1 when all are kept).
        """
        size = self.sizes()
        if len(self) <= count:
            return self, np.arange(len(self)), 1.0
        ids = np.sort(np.argsort(-size, kind="stable")[:count])
        share = float(size[ids].sum() / size.sum()) if size.sum() > 0 else 0.0
        return self.take(ids), ids, share

    def distance(self, points):
        """World distance of every point (P, D) to every element: (P, E)."""
        points = np.asarray(points, dtype=np.float64)
        out = np.empty((len(points), len(self)))
        for e, verts in enumerate(self.vertices):
            out[:, e] = _distance_to_element(points, verts, self.dim)
        return out


def _distance_to_element(points, verts, dim):
    if dim == 2:
        a, b = verts
        ab = b - a
        t = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
        return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)
    from ..geometry.mesh.coarse import polygon_distance

    return polygon_distance(points, verts)


def polygon_elements(vertices, inset=INSET):
    """The edges of a counter-clockwise simple polygon (:func:`polygon.check_polygon`).

    Parameters
    ----------
    vertices : (v, 2) float
    inset : float
        Fingers keep this fraction of the edge length from its ends.

    Returns
    -------
    Elements
    """
    from ..geometry import polygon as polymod

    v = np.asarray(vertices, dtype=np.float64)
    start, direction, length, normal = polymod.edges(v)
    center = v.mean(axis=0)
    radius = float(np.linalg.norm(v - center, axis=1).max())
    L = length / radius
    E = len(v)
    region_A = np.zeros((E, 2, 1))
    region_A[:, 0, 0] = -1.0
    region_A[:, 1, 0] = 1.0
    region_b = np.column_stack([-inset * L, (1.0 - inset) * L])
    verts = [np.array([v[i], v[(i + 1) % E]]) for i in range(E)]
    return Elements(2, (start - center) / radius, direction[:, :, None].copy(), normal,
                    region_A, region_b, center, radius, verts)


def _fewer_sides(ring, sides):
    """Drop the vertices of a convex ring (ccw) that lose the least area, down to ``sides``."""
    ring = list(map(tuple, ring))
    while len(ring) > sides:
        n = len(ring)
        best, drop = None, 0
        for i in range(n):
            a, b, c = np.array(ring[i - 1]), np.array(ring[i]), np.array(ring[(i + 1) % n])
            area = abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
            if best is None or area < best:
                best, drop = area, i
        ring.pop(drop)
    return np.array(ring)


def facet_elements(normals, polygons, inset=INSET, center=None, radius=None):
    """Convex planar facets of a polyhedral model.

    Parameters
    ----------
    normals : (E, 3) float
        Inward unit normals.
    polygons : list of (v, 3) float
        Each facet's vertices (a convex planar polygon, any order).
    inset : float
        Fingers keep this fraction of the facet's size (square root of its
        area) from its border.
    center, radius
        Normalisation; the vertices' mean and largest distance when None.

    Returns
    -------
    Elements
    """
    from scipy.spatial import ConvexHull, QhullError

    normals = np.asarray(normals, dtype=np.float64)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    polygons = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in polygons]
    allv = np.concatenate(polygons) if polygons else np.zeros((0, 3))
    if center is None:
        center = allv.mean(axis=0)
    if radius is None:
        radius = float(np.linalg.norm(allv - center, axis=1).max())
    u, v = contact.tangent_basis(normals)
    basis = np.stack([u, v], axis=2)
    origin, rows = [], []
    for e, poly in enumerate(polygons):
        y = (poly - center) / radius
        o = y.mean(axis=0)
        loc = (y - o) @ basis[e]
        try:
            hull = ConvexHull(loc)
            if len(hull.vertices) > MAX_SIDES:
                # an inscribed polygon with fewer sides (fewer LP rows; conservative)
                hull = ConvexHull(_fewer_sides(loc[hull.vertices], MAX_SIDES))
        except QhullError:
            hull = None
        origin.append(o)
        if hull is None:
            rows.append(np.array([[1.0, 0.0, -1.0], [-1.0, 0.0, -1.0]]))  # empty
            continue
        eq = hull.equations  # n . p + off <= 0, n unit
        size = math.sqrt(max(hull.volume, 0.0))
        eq = eq.copy()
        eq[:, 2] += inset * size
        rows.append(eq)
    R = max((len(r) for r in rows), default=1)
    E = len(polygons)
    region_A = np.zeros((E, R, 2))
    region_b = np.ones((E, R))
    for e, eq in enumerate(rows):
        region_A[e, :len(eq)] = eq[:, :2]
        region_b[e, :len(eq)] = -eq[:, 2]
    return Elements(3, np.asarray(origin).reshape(E, 3), basis, normals, region_A, region_b,
                    np.asarray(center, dtype=np.float64), float(radius), polygons)


def _sample_region(el, elements, rng):
    """Uniform local positions inside the (inset) regions of ``elements (n,)``."""
    d1 = el.dim - 1
    n = len(elements)
    out = np.zeros((n, d1))
    todo = np.arange(n)
    # bounding boxes of the regions from their vertices
    lo = np.zeros((len(el), d1))
    hi = np.zeros((len(el), d1))
    for e in range(len(el)):
        loc = el.local(np.full(len(el.vertices[e]), e), el.vertices[e])
        lo[e], hi[e] = loc.min(axis=0), loc.max(axis=0)
    while len(todo):
        e = elements[todo]
        cand = lo[e] + rng.random((len(todo), d1)) * (hi[e] - lo[e])
        ok = el.inside(e, cand)
        out[todo[ok]] = cand[ok]
        todo = todo[~ok]
    return out
