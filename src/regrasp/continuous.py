"""Continuous switching graphs of polygons (2D) and polyhedra (3D).

DESIGN.md section 4. A grasp puts ``k = D + 1`` fingers on a tuple of
distinct *elements* (polygon edges in 2D, convex planar facets in 3D); finger
``i`` sits at ``x_i = o_i + B_i u_i`` with local coordinates ``u_i`` inside
the element. The grasping set of a tuple is approximated from inside by a
union of convex *pieces*, each a polytope in a lifted space, from linear
sufficient conditions:

**Concurrent pieces.** Pick for every finger a sub-cone ``K_i`` of its
friction cone and a side ``s_i = +-1``; the piece is

    { (u, q) : s_i (q - x_i(u_i)) in K_i  for every finger i }

(``q`` is where the force lines meet). Its grasps are force closure when
*every* choice of one vector from each ``K_i`` positively spans ``R^D``:
then the finger forces along the lines ``x_i -> q`` lie in the sub-cones
(so, strictly inside the friction cones), meet at ``q`` and positively span
the forces with no torque about ``q``; tilting them inside the cones gives
torque of either sign, so the primitive wrenches positively span wrench
space. That "every choice" condition is what makes the positive span
linear: it depends only on the sub-cones, not on ``(u, q)``. It is checked
once per tuple and choice of sub-cones with circular cones: all choices
positively span iff the spherical caps of radius ``pi/2 - theta`` around the
cone axes cover the sphere (``theta`` the widest half-angle), i.e. the
covering radius of the axes is below ``pi/2 - theta``. The sub-cones are
the whole (shrunk) cone and, where that fails, cones of half the width
tilted to each side; a choice is kept only when no choice with more whole
cones passes (it would contain it).

**Balanced pieces.** For a fixed symmetric "stress" ``C`` (a push or pull
along the segment between every two contacts), the forces ``F_i = sum_j
C_ij (x_j - x_i)`` balance in force and torque whatever the contacts; the
piece is ``{ u : s F_i in K_i, n_i . s F_i >= MIN_PUSH }`` (linear in
``u``). Forces strictly inside the cones in equilibrium on contacts that are
not collinear are force closure (tuples whose cones could hold collinear
contacts get none). The stresses are fixed patterns (:func:`balance_stresses`)
and, in 3D, stresses fitted to random grasps of each tuple (:func:`_fitted`):
for 4 contacts in general position every equilibrium is a stress.

**Pair pieces (2D).** Two fingers whose joining segment lies inside both
(shrunk) cones are force closure on their own (Nguyen); the third finger is
free on its edge. These are polytopes in ``u`` alone.

The cones of the pieces are inscribed in the exact test's cones, shrunk by
:data:`SHRINK` on ``mu``, so every grasp of a closed piece is force closure
with a margin. Each piece's Chebyshev centre (:mod:`regrasp.lp`) decides
whether it has an interior and gives a point deep inside it.

A **node** is a connected part of one tuple's set: pieces join when their
projections on ``u`` meet (one LP over both lifted polytopes with ``u``
tied). An **edge** joins nodes on tuples that share ``k - 1`` elements
when some piece of one and some piece of the other have a common grasp of
the shared fingers (one LP over both lifted polytopes with the shared
coordinates tied); its solution is the witness switching grasp (the ``k -
1`` shared fingers, the released one and the placed one). A slide inside a
piece is a straight segment in the lifted space, so it stays in the piece:
plans are exact, and are still checked by the exact test at dense samples.

All geometry is normalised: coordinates are ``(x - centre) / radius`` with
the object's centre and radius, so tolerances are relative to its size.
"""

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import closure, constants, contact, lp
from .kernels import continuous as _continuous

#: Sub-cones use ``mu * (1 - margin) * SHRINK``: strictly inside the exact cone.
SHRINK = 0.97
#: Fingers stay this far (a fraction of the element's size) from element borders.
INSET = 0.02
#: A piece needs a Chebyshev radius above this (normalised units) to count.
MIN_RADIUS = 1e-6
#: Two closed pieces meet when their joint Chebyshev radius is above -TOUCH.
TOUCH = 1e-9
#: A facet region has at most this many sides (bigger facets are replaced by
#: an inscribed polygon: a little less area, fewer LP rows).
MAX_SIDES = 8
#: Facets of the sub-cone pyramids in 3D.
PYRAMID_SIDES = 6
#: LPs per compiled batch (bounds memory).
BATCH = 8192
#: Candidate node pairs handled at once when finding edges (bounds memory).
EDGE_CHUNK = 50000
#: Grasps given to the exact test at once (bounds memory).
EXACT_CHUNK = 100000

KIND_CONCURRENT = 0
KIND_PAIR = 1
KIND_BALANCED = 2
KIND_NAMES = {KIND_CONCURRENT: "concurrent", KIND_PAIR: "pair", KIND_BALANCED: "balanced"}
#: Balanced pieces are not built on tuples whose normals are all within
#: ``2 alpha + LINE_MARGIN`` of one line (where contacts could be collinear).
LINE_MARGIN = 0.05
#: Balanced pieces: a finger's force must have at least this normal part
#: (normalised units), so no finger's force vanishes (a marginal grasp).
MIN_PUSH = 1e-3


def balance_weights(k):
    """Affine weights ``w`` (rows sum to 1) of balanced pieces: ``q = sum w_i x_i``.

    The barycentre, each finger heavier, and each finger on the far side
    (one negative weight: ``q`` outside the contacts' simplex).
    """
    rows = [np.full(k, 1.0 / k)]
    for i in range(k):
        w = np.full(k, 0.5 / (k - 1) if k == 3 else 0.2)
        w[i] = 1.0 - w.sum() + w[i]
        rows.append(w)
    for i in range(k):
        w = np.full(k, 1.25 / (k - 1))
        w[i] = 1.0 - 1.25
        rows.append(w)
    return np.array(rows)


def balance_stresses(k):
    """Stress patterns ``S (n, k, k)`` of balanced pieces.

    Finger ``i`` pushes along ``g_i = s sum_j S[i, j] (x_j - x_i)``. Each
    pattern is a symmetric "stress" ``C`` (``C[i, j]`` the push or pull along
    the segment between contacts i and j) with its rows scaled by positive
    factors (``S = diag(d) C``, which changes no direction): then the forces
    ``sum_j C[i, j] (x_j - x_i)`` balance in force and, by symmetry, in
    torque, whatever the contacts.

    * The rank-one stresses ``C = w w^T`` of :func:`balance_weights`
      (forces through the common point ``q = sum w_i x_i``).
    * For 4 fingers, two pairs squeezing (each pairing of the fingers: 3
      patterns; they hold a box between opposite faces).
    """
    out = []
    for w in balance_weights(k):
        S = np.sign(w)[:, None] * w[None, :]
        np.fill_diagonal(S, 0.0)
        out.append(S)
    if k == 4:
        for a, b, c, d in ((0, 1, 2, 3), (0, 2, 1, 3), (0, 3, 1, 2)):
            C = np.zeros((k, k))
            C[a, b] = C[b, a] = C[c, d] = C[d, c] = 1.0
            out.append(C)
    return np.array(out)


# ---------------------------------------------------------------------------
# elements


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
                        [self.vertices[i] for i in idx])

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
    import trimesh

    c = verts.mean(axis=0)
    tris = np.array([[c, verts[i], verts[(i + 1) % len(verts)]] for i in range(len(verts))])
    best = np.full(len(points), np.inf)
    for tri in tris:
        p = trimesh.triangles.closest_point(np.repeat(tri[None], len(points), axis=0), points)
        best = np.minimum(best, np.linalg.norm(points - p, axis=1))
    return best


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
    from . import polygon as polymod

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


# ---------------------------------------------------------------------------
# sub-cones


@dataclass
class Cones:
    """Sub-cones of every element's friction cone.

    Attributes
    ----------
    axis : (E, O, D) float64
        Unit axis of option ``o`` (0: the whole shrunk cone; then tilted
        ones).
    theta : (O,) float64
        Half-angles.
    rows : (E, O, h, D) float64
        ``f`` is in the sub-cone iff ``rows @ f >= 0``.
    contains : (O, O) bool
        ``contains[a, b]``: option a's cone contains option b's.
    """

    axis: np.ndarray
    theta: np.ndarray
    rows: np.ndarray
    contains: np.ndarray
    alpha: float


#: Tilted sub-cones as (tilt, half-angle) in units of the whole cone's
#: half-angle: a half cone touching the normal, and a narrower one clear of
#: it (needed where the forces must all lean, like four fingers on a cube's
#: sides).
TILTS_2D = ((0.5, 0.5), (0.6, 0.4))
TILTS_3D = ((0.6, 0.4),)


def cone_options(el, mu, cone_edges=constants.CONE_EDGES, margin=constants.MARGIN,
                 shrink=SHRINK, sides=PYRAMID_SIDES):
    """The sub-cones of :func:`tuple_cones` for every element.

    The whole cone has half-angle ``alpha = atan(shrink * mu_eff * cos(pi /
    m))``: inside the circle inscribed in the exact test's ``m``-sided
    pyramid (2D: ``atan(shrink * mu_eff)``). The other options are tilted
    by ``beta`` towards either side (2D) or the four tangent directions (3D)
    with half-angle ``theta``, ``beta + theta = alpha`` (:data:`TILTS_2D`,
    :data:`TILTS_3D`). In 3D each circular sub-cone is replaced by an
    inscribed ``sides``-sided pyramid, so it lies inside the circle.
    """
    mu_eff = float(mu) * (1.0 - float(margin))
    n = el.normal
    E, D = n.shape
    if D == 2:
        alpha = math.atan(shrink * mu_eff)
        tangents = [np.column_stack([-n[:, 1], n[:, 0]])]
        tangents.append(-tangents[0])
        tilts = TILTS_2D
    else:
        alpha = math.atan(shrink * mu_eff * math.cos(math.pi / int(cone_edges)))
        u, v = el.basis[:, :, 0], el.basis[:, :, 1]
        tangents = [u, v, -u, -v]
        tilts = TILTS_3D
    opts = [(-1, 0.0, alpha)]
    for bt, th in tilts:
        for d in range(len(tangents)):
            opts.append((d, bt * alpha, th * alpha))
    O = len(opts)
    theta = np.array([o[2] for o in opts])
    axis = np.empty((E, O, D))
    for o, (d, beta, _) in enumerate(opts):
        axis[:, o] = n if d < 0 else math.cos(beta) * n + math.sin(beta) * tangents[d]
    # containment, from the angles between axes (the same for every element)
    contains = np.zeros((O, O), dtype=bool)
    a0 = axis[0] if E else np.zeros((O, D))
    for i in range(O):
        for j in range(O):
            ang = float(np.arccos(np.clip(a0[i] @ a0[j], -1.0, 1.0)))
            contains[i, j] = ang + theta[j] <= theta[i] + 1e-9
    if D == 2:
        rows = np.zeros((E, O, 2, 2))
        for o in range(O):
            a = axis[:, o]
            at = np.column_stack([-a[:, 1], a[:, 0]])
            g1 = math.cos(theta[o]) * a - math.sin(theta[o]) * at
            g2 = math.cos(theta[o]) * a + math.sin(theta[o]) * at
            rows[:, o, 0] = np.column_stack([-g1[:, 1], g1[:, 0]])   # cross(g1, f) >= 0
            rows[:, o, 1] = np.column_stack([g2[:, 1], -g2[:, 0]])   # cross(f, g2) >= 0
        return Cones(axis, theta, rows, contains, alpha)
    rows = np.zeros((E, O, sides, 3))
    phi = 2 * np.pi * np.arange(sides) / sides
    for o in range(O):
        a = axis[:, o]
        e1, e2 = contact.tangent_basis(a)
        tan = math.tan(theta[o])
        g = a[:, None, :] + tan * (np.cos(phi)[None, :, None] * e1[:, None, :]
                                   + np.sin(phi)[None, :, None] * e2[:, None, :])
        h = np.cross(g, np.roll(g, -1, axis=1))
        h *= np.sign(np.einsum("ekd,ed->ek", h, a))[:, :, None]
        rows[:, o] = h / np.linalg.norm(h, axis=2, keepdims=True)
    return Cones(axis, theta, rows, contains, alpha)


def covering_radius(axes):
    """Covering radius of ``k = D + 1`` unit vectors on the sphere ``S^(D-1)``.

    Parameters
    ----------
    axes : (..., k, D) float, unit rows

    Returns
    -------
    (...,) float64
        The largest angle from any direction to its nearest axis; ``pi`` (or
        more than ``pi / 2``) when the axes do not positively span.
    """
    axes = np.asarray(axes, dtype=np.float64)
    D = axes.shape[-1]
    if D == 2:
        ang = np.sort(np.arctan2(axes[..., 1], axes[..., 0]), axis=-1)
        gaps = np.diff(np.concatenate([ang, ang[..., :1] + 2 * np.pi], axis=-1), axis=-1)
        return gaps.max(axis=-1) / 2
    k = axes.shape[-2]
    # positive span first: the null vector of the 3 x 4 matrix of axes
    # (signed 3 x 3 minors) must have entries of one strict sign; a flat or
    # one-sided set of axes makes the face orientations below meaningless
    minors = np.stack([(-1) ** j * np.linalg.det(np.delete(axes, j, axis=-2))
                       for j in range(k)], axis=-1)
    big = np.abs(minors).max(axis=-1)
    spans = (((minors > 0).all(axis=-1) | (minors < 0).all(axis=-1))
             & (np.abs(minors).min(axis=-1) > 1e-9 * np.maximum(big, 1e-300)))
    worst = np.where(spans, 0.0, np.pi)
    for j in range(k):
        others = [i for i in range(k) if i != j]
        p, q, r = (axes[..., i, :] for i in others)
        w = np.cross(q - p, r - p)
        # outward: away from the omitted axis
        side = np.einsum("...d,...d->...", w, axes[..., j, :] - p)
        w = np.where((side > 0)[..., None], -w, w)
        nw = np.linalg.norm(w, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cosang = np.einsum("...d,...d->...", w, p) / nw
        ang = np.where((nw > 1e-12) & (cosang > 1e-12), np.arccos(np.clip(cosang, -1, 1)), np.pi)
        worst = np.maximum(worst, ang)
    return worst


def tuple_cones(cones, tuples, limit=None, slack=1e-9):
    """Sub-cone choices of every tuple whose every selection positively spans.

    Parameters
    ----------
    cones : Cones
    tuples : (T, k) int
    limit : int or None
        At most this many choices per tuple (the widest first); all when None.
    slack : float
        Angle kept in hand on the covering condition.

    Returns
    -------
    which : (C,) int64
        Tuple of each kept choice.
    choice : (C, k) int8
        Option of each finger. Choices are tried widest first, and one is
        dropped when a kept choice contains it (each of its cones contains
        the other's).
    """
    tuples = np.asarray(tuples, dtype=np.int64)
    T, k = tuples.shape
    O = cones.axis.shape[1]
    combos = np.array(np.meshgrid(*[np.arange(O)] * k, indexing="ij")).reshape(k, -1).T
    # widest first, so that a choice is met after every choice containing it
    order = np.argsort(-cones.theta[combos].sum(axis=1), kind="stable")
    combos = np.ascontiguousarray(combos[order], dtype=np.int64)
    Cn = len(combos)
    contains = np.ones((Cn, Cn), dtype=bool)
    for i in range(k):
        contains &= cones.contains[combos[:, None, i], combos[None, :, i]]
    np.fill_diagonal(contains, False)
    limit = Cn if limit is None else max(1, min(int(limit), Cn))
    out = np.empty((T, limit), dtype=np.int64)
    if T:
        # how far past pi/2 from its normal a passing choice can reach
        beta = np.arccos(np.clip(cones.axis[0] @ cones.axis[0, 0], -1.0, 1.0))
        lean = float((beta - cones.theta).max())
        _continuous.tuple_choices(np.ascontiguousarray(cones.axis), np.ascontiguousarray(cones.theta),
                          tuples, combos, contains, limit, float(slack),
                          _directions(cones.axis.shape[2]), lean, out)
    ti, j = np.nonzero(out >= 0)
    return ti.astype(np.int64), combos[out[ti, j]].astype(np.int8)


def _directions(D, count=400):
    """Well-spread unit directions (a Fibonacci sphere in 3D, a circle in 2D)."""
    i = np.arange(count) + 0.5
    if D == 2:
        a = 2 * np.pi * i / count
        return np.column_stack([np.cos(a), np.sin(a)])
    z = 1 - 2 * i / count
    phi = np.pi * (1 + 5 ** 0.5) * i
    rr = np.sqrt(1 - z * z)
    return np.column_stack([rr * np.cos(phi), rr * np.sin(phi), z])


def tuple_cones_reference(cones, tuples, slack=1e-9):
    """Every passing choice of every tuple, by numpy (for tests): a (T, C) bool
    over the combos of :func:`tuple_cones`' order, and those combos."""
    tuples = np.asarray(tuples, dtype=np.int64)
    T, k = tuples.shape
    O = cones.axis.shape[1]
    combos = np.array(np.meshgrid(*[np.arange(O)] * k, indexing="ij")).reshape(k, -1).T
    order = np.argsort(-cones.theta[combos].sum(axis=1), kind="stable")
    combos = combos[order]
    theta_max = cones.theta[combos].max(axis=1)
    ax = cones.axis[tuples[:, None, :], combos[None, :, :]]
    return covering_radius(ax) < (np.pi / 2 - theta_max - slack)[None, :], combos


# ---------------------------------------------------------------------------
# pieces


@dataclass
class Pieces:
    """Convex pieces of the grasping sets.

    Attributes
    ----------
    tuple : (P,) int64
        Tuple index.
    kind : (P,) int8
        ``KIND_CONCURRENT`` or ``KIND_PAIR``.
    choice : (P, k) int8
        Sub-cone options (concurrent).
    sides : (P, k) int8
        ``+1`` when the lines meet ahead of the finger, ``-1`` behind (concurrent).
    pair : (P, 2) int8
        The two fingers of a pair piece (``-1`` otherwise).
    weight : (P,) int64
        Row of ``stresses`` of a balanced piece (``-1`` otherwise); its
        global sign is ``sides[:, 0]``.
    stresses : (n, k, k) float64
        Stress patterns of the balanced pieces: :func:`balance_stresses`,
        then the stresses fitted to sampled grasps (:func:`_fitted`).
    radius : (P,) float64
        Chebyshev radius.
    centre : (P, V) float64
        Chebyshev centre ``(u, q)``.
    """

    tuple: np.ndarray
    kind: np.ndarray
    choice: np.ndarray
    sides: np.ndarray
    pair: np.ndarray
    weight: np.ndarray
    stresses: np.ndarray = None
    radius: np.ndarray = None
    centre: np.ndarray = None

    def __len__(self):
        return len(self.tuple)

    def take(self, idx):
        f = {name: getattr(self, name) for name in
             ("tuple", "kind", "choice", "sides", "pair", "weight", "radius", "centre")}
        return Pieces(**{k: (None if v is None else v[idx]) for k, v in f.items()},
                      stresses=self.stresses)


def _hopeless(normals, tuples, lean):
    """Tuples (T, k) of elements with ``normals (E, D)`` whose cones, leaning
    at most ``lean`` past their normals, cannot balance: some direction is
    at least ``pi/2 + lean`` from every normal (a sound test: it only rejects
    with a witness direction)."""
    tuples = np.ascontiguousarray(tuples, dtype=np.int64)
    out = np.zeros(len(tuples), dtype=bool)
    if len(tuples):
        _continuous.hopeless(np.ascontiguousarray(normals, dtype=np.float64), tuples,
                             _directions(normals.shape[1]), -math.sin(lean), out)
    return out


def _line_prone(normals, alpha, margin=LINE_MARGIN):
    """Tuples (T, k, D) where balanced forces could all lie on one line.

    Balanced forces in equilibrium inside the cones are force closure unless
    the contacts are collinear (3D), and then every force is along that line,
    so every cone contains the line's direction or its opposite: every pair
    of normals is within ``2 alpha`` of parallel or antiparallel. Tuples where
    that holds (with ``margin`` to spare) get no balanced pieces. In 2D the
    only degenerate case (coincident contacts) cannot happen on distinct edges.
    """
    T, k, D = normals.shape
    if D == 2 or T == 0:
        return np.zeros(T, dtype=bool)
    dots = np.abs(np.einsum("tid,tjd->tij", normals, normals))
    return (dots >= math.cos(min(2 * alpha + margin, np.pi / 2))).all(axis=(1, 2))


#: Grasps sampled per tuple to fit stresses to (:func:`_fitted`), in 3D (in
#: 2D the fixed pieces already hold nearly every grasp, and fitted ones would
#: only crowd them out of the widest few).
FIT_SAMPLES = 8
#: A fitted stress needs a Chebyshev radius above this (in stress space).
FIT_MIN_RADIUS = 1e-3


def _fitted(el, cones, tuples, live, samples, rng):
    """Stresses fitted to sampled grasps of the ``live`` tuples.

    For ``samples`` uniform random grasps of every live tuple, the most
    robust stress that balances forces strictly inside the whole sub-cones
    (:func:`regrasp.kernels.continuous.fit_stresses`). Every 4 contacts in general
    position have their equilibria exactly the stresses (6 of each), so a
    grasp with equilibrium forces inside the cones always has one, and the
    piece of that stress holds the grasp and the grasps around it.

    Returns
    -------
    which : (F,) int64
        Tuple of each fitted stress.
    stresses : (F, k, k) float64
        Symmetric stresses (zero diagonal).
    """
    k, D = el.fingers, el.dim
    L = len(live) * samples
    if L == 0:
        return np.zeros(0, np.int64), np.zeros((0, k, k))
    which = np.repeat(live, samples)
    elements = tuples[which]
    u = _sample_region(el, elements.reshape(-1), rng).reshape(L, k, D - 1)
    x = el.origin[elements] + np.einsum("lkij,lkj->lki", el.basis[elements], u)
    npairs = k * (k - 1) // 2
    status = np.zeros(L, dtype=np.int8)
    radius = np.zeros(L)
    cvec = np.zeros((L, npairs))
    _continuous.fit_stresses(_geometry(el, cones), np.ascontiguousarray(elements),
                             np.ascontiguousarray(x), lp.CAP, status, radius, cvec)
    ok = np.flatnonzero((status == 1) & (radius > FIT_MIN_RADIUS))
    S = np.zeros((len(ok), k, k))
    iu, ju = np.triu_indices(k, 1)
    S[:, iu, ju] = cvec[ok]
    S[:, ju, iu] = cvec[ok]
    return which[ok], S


def _candidate_pieces(el, cones, tuples, max_choices=None, fit_samples=None, seed=0):
    """Every candidate piece (before its LP)."""
    k = el.fingers
    fit_samples = 0 if el.dim == 2 else FIT_SAMPLES if fit_samples is None else int(fit_samples)
    which, choice = tuple_cones(cones, tuples, max_choices)
    signs = np.array(np.meshgrid(*[[1, -1]] * k, indexing="ij")).reshape(k, -1).T.astype(np.int8)
    S = len(signs)
    C = len(which)
    parts = [Pieces(np.repeat(which, S), np.full(C * S, KIND_CONCURRENT, np.int8),
                    np.repeat(choice, S, axis=0), np.tile(signs, (C, 1)),
                    np.full((C * S, 2), -1, np.int8), np.full(C * S, -1, np.int64))]
    T = len(tuples)
    live = np.flatnonzero(~_hopeless(cones.axis[:, 0], tuples, cones.alpha)
                          & ~_line_prone(el.normal[tuples], cones.alpha)) if T else \
        np.zeros(0, np.int64)
    table = balance_stresses(k)
    nw = len(table)
    # the rank-one patterns with either global sign, the others pushing only
    pat = np.r_[np.arange(nw), np.arange(len(balance_weights(k)))]
    psign = np.r_[np.ones(nw, np.int8), -np.ones(len(balance_weights(k)), np.int8)]
    L = len(live) * len(pat)
    bsides = np.zeros((L, k), np.int8)
    bsides[:, 0] = np.tile(psign, len(live))
    parts.append(Pieces(np.repeat(live, len(pat)), np.full(L, KIND_BALANCED, np.int8),
                        np.zeros((L, k), np.int8), bsides, np.full((L, 2), -1, np.int8),
                        np.tile(pat.astype(np.int64), len(live))))
    fw, fs = _fitted(el, cones, tuples, live, fit_samples, np.random.default_rng(seed))
    F = len(fw)
    fsides = np.zeros((F, k), np.int8)
    fsides[:, 0] = 1
    parts.append(Pieces(fw, np.full(F, KIND_BALANCED, np.int8), np.zeros((F, k), np.int8),
                        fsides, np.full((F, 2), -1, np.int8), nw + np.arange(F, dtype=np.int64)))
    table = np.concatenate([table, fs])
    if el.dim == 2:
        pairs = np.array([(i, j) for i in range(k) for j in range(i + 1, k)], dtype=np.int8)
        n = T * len(pairs)
        parts.append(Pieces(np.repeat(np.arange(T), len(pairs)), np.full(n, KIND_PAIR, np.int8),
                            np.zeros((n, k), np.int8), np.zeros((n, k), np.int8),
                            np.tile(pairs, (T, 1)), np.full(n, -1, np.int64)))
    out = Pieces(*[np.concatenate([getattr(p, f) for p in parts]) for f in
                   ("tuple", "kind", "choice", "sides", "pair", "weight")], stresses=table)
    # grouped by tuple (stable: the kinds keep their order within a tuple)
    return out.take(np.argsort(out.tuple, kind="stable"))


def lifted_dim(el):
    """Variables of a piece: ``k (D - 1)`` positions, then ``D`` for ``q``."""
    return el.fingers * (el.dim - 1) + el.dim


def _geometry(el, cones, stresses=None):
    """The element and cone arrays of the compiled kernels (:mod:`regrasp.kernels.continuous`)."""
    f = np.ascontiguousarray
    if stresses is None:
        stresses = balance_stresses(el.fingers)
    return (f(el.region_A, dtype=np.float64), f(el.region_b, dtype=np.float64),
            f(el.basis, dtype=np.float64), f(el.origin, dtype=np.float64),
            f(el.normal, dtype=np.float64), f(cones.rows, dtype=np.float64),
            f(stresses, dtype=np.float64), float(MIN_PUSH))


def _piece_args(tuples, pieces):
    """A piece batch as the compiled kernels take it."""
    f = np.ascontiguousarray
    return (f(np.asarray(tuples, dtype=np.int64)[pieces.tuple]), f(pieces.kind, dtype=np.int8),
            f(pieces.choice, dtype=np.int8), f(pieces.sides, dtype=np.int8),
            f(pieces.pair, dtype=np.int8), f(pieces.weight, dtype=np.int64))


def _row_shape(el, cones):
    """Rows and variables of a piece (padded)."""
    R = el.region_A.shape[1]
    h = cones.rows.shape[2]
    return el.fingers * (R + h + 1), lifted_dim(el)


def piece_rows(el, cones, tuples, pieces):
    """The inequalities of pieces over ``z = (u_1 .. u_k, q)``.

    Finger ``i`` owns the rows ``i (R + h + 1) ..``: its element's region,
    then (a concurrent piece) ``s_i (q - x_i) in K_i``; (a pair piece, in
    finger a's block) ``x_b - x_a in K_a``; (a balanced piece, stress ``S``
    of :func:`balance_stresses`) ``g_i = s sum_j S_ij (x_j - x_i) in K_i``
    and ``n_i . g_i >= MIN_PUSH``. Assembled by
    :func:`regrasp.kernels.continuous.fill_piece`.

    Returns
    -------
    A : (P, M, V) float64, b : (P, M) float64
        Rows a piece's kind does not use are zero with ``b = 1``; a used row
        whose coefficients vanish is a constant row (infeasible when ``b <
        0``). Pair pieces leave the ``q`` columns zero.
    """
    M, V = _row_shape(el, cones)
    P = len(pieces)
    A = np.zeros((P, M, V))
    b = np.zeros((P, M))
    if P:
        _continuous.piece_rows(_geometry(el, cones, pieces.stresses), *_piece_args(tuples, pieces), A, b)
    return A, b


def _piece_cheb(el, cones, tuples, pieces, reference=False):
    """Chebyshev radius and centre of every piece: (radius, centre, fallback).

    Compiled with the rows assembled in place; HiGHS for any the kernel
    cannot settle (and for all with ``reference``).
    """
    M, V = _row_shape(el, cones)
    P = len(pieces)
    radius = np.zeros(P)
    centre = np.zeros((P, V))
    if reference:
        todo = np.arange(P)
    else:
        status = np.zeros(P, dtype=np.int8)
        if P:
            _continuous.cheb_pieces(_geometry(el, cones, pieces.stresses), *_piece_args(tuples, pieces), M, V,
                                    lp.CAP, status, radius, centre)
        todo = np.flatnonzero(status != 1)
    for lo in range(0, len(todo), BATCH):
        idx = todo[lo:lo + BATCH]
        A, b = piece_rows(el, cones, tuples, pieces.take(idx))
        radius[idx], centre[idx], _ = _solve(A, b, reference=True)
    return radius, centre, 0 if reference else len(todo)


def _solve(A, b, reference=False):
    """Chebyshev LPs in object units (:func:`lp.chebyshev_batch`): radius, centre, fallback."""
    return lp.chebyshev_batch(A, b, cap=lp.CAP, reference=reference)


# ---------------------------------------------------------------------------
# the graph


@dataclass
class ContinuousGraph:
    """Nodes, edges and components of an object's continuous switching graph.

    Attributes
    ----------
    elements : Elements
    cones : Cones
    mu, cone_edges, margin : float, int, float
    tuples : (T, k) int32
        Every tuple of distinct elements, ascending.
    pieces : Pieces
        Pieces with an interior, grouped by tuple, with ``node`` ids.
    piece_node : (P,) int64
    node_tuple : (N,) int64
    node_piece : (N,) int64
        The node's widest piece (its witness is that piece's centre).
    node_component : (N,) int64
    edges : (G, 2) int64
        ``node_a < node_b``.
    edge_witness : (G, k + 1, D - 1) float64 and edge_elements (G, k + 1)
        The switching grasp: the ``k - 1`` shared fingers, then node a's own
        finger, then node b's.
    edge_pieces : (G, 2) int64
        The two pieces the witness lies in.
    edge_z : (G, (k + 1) (D - 1) + 2 D) float64
        The whole LP solution: shared, own a, own b positions, then ``q_a``
        and ``q_b``.
    joins : list of (piece_a, piece_b, z) per node-internal join
        ``z = (u, q_a, q_b)``.
    stats : dict
    """

    elements: Elements
    cones: Cones
    mu: float
    cone_edges: int
    margin: float
    tuples: np.ndarray
    pieces: Pieces
    piece_node: np.ndarray
    node_tuple: np.ndarray
    node_piece: np.ndarray
    node_component: np.ndarray
    edges: np.ndarray
    edge_elements: np.ndarray
    edge_witness: np.ndarray
    edge_pieces: np.ndarray
    edge_z: np.ndarray
    joins: dict
    stats: dict

    @property
    def n_nodes(self):
        return len(self.node_tuple)

    @functools.cached_property
    def adjacency(self):
        """Node adjacency, symmetric CSR; entry ``g + 1`` for edge ``g``."""
        from scipy.sparse import csr_matrix

        N, G = self.n_nodes, len(self.edges)
        a, b = self.edges[:, 0], self.edges[:, 1]
        ids = np.arange(1, G + 1)
        return csr_matrix((np.r_[ids, ids], (np.r_[a, b], np.r_[b, a])), shape=(N, N))

    @functools.cached_property
    def join_neighbours(self):
        """Pieces joined to each piece inside a node: dict piece -> list of pieces."""
        out = {}
        for p, q in self.joins:
            out.setdefault(p, []).append(q)
            out.setdefault(q, []).append(p)
        return out

    def node_witness(self, node):
        """Local coordinates (k, D - 1) of a node's witness grasp."""
        el = self.elements
        z = self.pieces.centre[self.node_piece[node]]
        return z[:el.fingers * (el.dim - 1)].reshape(el.fingers, el.dim - 1)

    def positions(self, elements, u):
        """World positions (..., 3) of fingers (zero z in 2D)."""
        x = self.elements.world(elements, u)
        if self.elements.dim == 2:
            x = np.concatenate([x, np.zeros(x.shape[:-1] + (1,))], axis=-1)
        return x


def _components(n, a, b):
    """Connected components of ``n`` vertices joined by the pairs ``(a, b)``,
    numbered in the order of their smallest vertex."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if n == 0:
        return np.zeros(0, dtype=np.int64)
    a = np.asarray(a, dtype=np.int64)
    g = coo_matrix((np.ones(len(a), dtype=np.int8), (a, np.asarray(b, dtype=np.int64))),
                   shape=(n, n))
    _, lab = connected_components(g, directed=False)
    first = np.full(lab.max() + 1, n, dtype=np.int64)
    np.minimum.at(first, lab, np.arange(n))
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))
    return rank[lab]


def _ragged_rows(el, cones, tuples, pieces):
    """Every piece's rows without padding: (rows (R, V), b (R,), start (P + 1,))."""
    M, V = _row_shape(el, cones)
    P = len(pieces)
    geo, args = _geometry(el, cones, pieces.stresses), _piece_args(tuples, pieces)
    counts = np.zeros(P, dtype=np.int64)
    if P:
        _continuous.ragged_counts(geo, *args, M, V, counts)
    start = np.r_[0, np.cumsum(counts)].astype(np.int64)
    Ar = np.zeros((int(start[-1]), V))
    br = np.zeros(int(start[-1]))
    if P:
        _continuous.ragged_fill(geo, *args, M, start, Ar, br)
    return Ar, br, start


def _ragged_cheb(m, width, reference, kernel, dense):
    """Chebyshev LPs of ``m`` problems over ragged piece rows: ``kernel(status,
    radius, centre)`` solves them compiled, and ``dense(t)`` gives problem t
    as (A, b) for HiGHS, which takes those the kernel cannot settle (all with
    ``reference``). Returns radius, centre (m, width), fallback."""
    radius = np.zeros(m)
    centre = np.zeros((m, width))
    if m == 0:
        return radius, centre, 0
    if reference:
        todo = np.arange(m)
    else:
        status = np.zeros(m, dtype=np.int8)
        kernel(status, radius, centre)
        todo = np.flatnonzero(status != 1)
    for t in todo:
        A, b = dense(t)
        r_, c_, _ = _solve(A[None], b[None], reference=True)
        radius[t], centre[t] = r_[0], c_[0]
    return radius, centre, 0 if reference else len(todo)


def _fixed_solve(ragged, piece, fixval, freemap, width, reference=False):
    """Chebyshev LPs of pieces with some variables fixed (``freemap`` -1)."""
    from .kernels import lp as _lp

    Ar, br, start = ragged
    piece = np.ascontiguousarray(piece, dtype=np.int64)
    fixval = np.ascontiguousarray(fixval, dtype=np.float64)
    freemap = np.ascontiguousarray(freemap, dtype=np.int64)

    def dense(t):
        p = piece[t]
        rows = Ar[start[p]:start[p + 1]]
        free = freemap[t] >= 0
        A = np.zeros((len(rows), width))
        A[:, freemap[t][free]] = rows[:, free]
        return A, br[start[p]:start[p + 1]] - rows[:, ~free] @ fixval[t][~free]

    return _ragged_cheb(len(piece), width, reference,
                        lambda st, r, c: _lp.cheb_fixed(Ar, br, start, piece, fixval, freemap,
                                                        int(width), lp.CAP, st, r, c), dense)


def _joint_solve(ragged, pa, pb, map_a, map_b, width, reference=False):
    """Joint Chebyshev LPs of piece pairs (rows of both, columns by the maps)."""
    from .kernels import lp as _lp

    Ar, br, start = ragged
    pa = np.ascontiguousarray(pa, dtype=np.int64)
    pb = np.ascontiguousarray(pb, dtype=np.int64)
    map_a = np.ascontiguousarray(map_a, dtype=np.int64)
    map_b = np.ascontiguousarray(map_b, dtype=np.int64)

    def dense(t):
        blocks = []
        for p, mp in ((pa[t], map_a[t]), (pb[t], map_b[t])):
            blk = np.zeros((start[p + 1] - start[p], width))
            keep = mp >= 0
            blk[:, mp[keep]] = Ar[start[p]:start[p + 1]][:, keep]
            blocks.append(blk)
        return (np.vstack(blocks),
                np.concatenate([br[start[p]:start[p + 1]] for p in (pa[t], pb[t])]))

    return _ragged_cheb(len(pa), width, reference,
                        lambda st, r, c: _lp.cheb_pairs(Ar, br, start, pa, pb, map_a, map_b,
                                                        int(width), lp.CAP, st, r, c), dense)


def _boxes(el, cones, tuples, pieces, box, done, which, reference=False):
    """Bounding boxes of pieces' projections on ``u`` into ``box (P, U, 2)``:
    those of ``which`` not yet ``done`` (computed lazily: only pairs the
    cheap edge test leaves need them). Compiled with the rows assembled in
    place (:func:`regrasp.kernels.continuous.piece_boxes`); :func:`_boxes_reference`
    for any piece it cannot settle, and for all with ``reference``.
    Returns how many pieces it computed."""
    U = el.fingers * (el.dim - 1)
    todo = np.unique(np.asarray(which, dtype=np.int64))
    todo = todo[(todo >= 0)]
    todo = todo[~done[todo]]
    done[todo] = True
    if not len(todo):
        return 0
    sub = pieces.take(todo)
    if reference:
        bad = np.arange(len(todo))
    else:
        M, V = _row_shape(el, cones)
        status = np.zeros(len(todo), dtype=np.int8)
        out = np.zeros((len(todo), U, 2))
        _continuous.piece_boxes(_geometry(el, cones, pieces.stresses), *_piece_args(tuples, sub),
                                M, V, U, np.ascontiguousarray(sub.centre), status, out)
        box[todo] = out
        bad = np.flatnonzero(status != 1)
    if len(bad):
        box[todo[bad]] = _boxes_reference(el, cones, tuples, sub.take(bad))
    return len(todo)


def _boxes_reference(el, cones, tuples, pieces):
    """:func:`_boxes` by numpy and :func:`lp.maximize_batch` (HiGHS where
    its kernel fails): (P, U, 2)."""
    U = el.fingers * (el.dim - 1)
    P = len(pieces)
    box = np.zeros((P, U, 2))
    step = max(1, BATCH // (2 * U))
    for lo in range(0, P, step):
        idx = np.arange(lo, min(P, lo + step))
        sub = pieces.take(idx)
        A, b = piece_rows(el, cones, tuples, sub)
        z0 = sub.centre
        # shift to the Chebyshev centre: the origin becomes strictly feasible
        b = b - np.einsum("pmv,pv->pm", A, z0)
        used = A.any(axis=1)
        order = np.argsort(~used, axis=1, kind="stable")
        A = np.take_along_axis(A, order[:, None, :], axis=2)
        nv = used.sum(axis=1)
        p, V = len(idx), A.shape[2]
        # objectives +-e_j for j < U (u columns come first in every layout)
        c = np.zeros((p, 2 * U, V))
        for j in range(U):
            c[:, 2 * j, j] = -1.0
            c[:, 2 * j + 1, j] = 1.0
        val, _ = lp.maximize_batch(np.repeat(A, 2 * U, axis=0), np.repeat(b, 2 * U, axis=0),
                                   c.reshape(p * 2 * U, V), np.repeat(nv, 2 * U))
        val = val.reshape(p, U, 2)
        box[idx, :, 0] = z0[:, :U] - val[:, :, 0]
        box[idx, :, 1] = z0[:, :U] + val[:, :, 1]
    return box


def _hinge_maps(k, d1, D, drop_a, drop_b):
    """Column maps of a candidate edge (witness layout: hinge u, own u of a,
    own u of b, q_a, q_b): variable v of a's pieces goes to ``map_a[v]``, of
    b's to ``map_b[v]``."""
    U = k * d1
    maps = []
    for drop, own, q in ((drop_a, (k - 1) * d1, (k + 1) * d1),
                         (drop_b, k * d1, (k + 1) * d1 + D)):
        mp = np.empty(U + D, dtype=np.int64)
        for i in range(k):
            base = own if i == drop else (i if i < drop else i - 1) * d1
            mp[i * d1:(i + 1) * d1] = base + np.arange(d1)
        mp[U:] = q + np.arange(D)
        maps.append(mp)
    return maps


def _edge_reference(ctx, na, nb, da, db):
    """One candidate edge by HiGHS, step by step as
    :func:`regrasp.kernels.continuous.edges_cheap` then ``edges_joint`` do it.

    Returns (found, witness z, (piece a, piece b), LPs).
    """
    el, cones, tuples, pieces, boxes, node_pieces, cols, reference, ragged = ctx
    k, D = el.fingers, el.dim
    d1 = D - 1
    U = k * d1
    W = (k + 1) * d1 + 2 * D
    map_a, map_b = _hinge_maps(k, d1, D, da, db)
    lps = 0
    for forward in (True, False):
        src, dst, ds, dd = (na, nb, da, db) if forward else (nb, na, db, da)
        src_map, dst_map = (map_a, map_b) if forward else (map_b, map_a)
        ps = node_pieces[src, 0]
        z = np.zeros(W)
        z[src_map] = pieces.centre[ps]
        fixval = np.zeros(U + D)
        freemap = np.full(U + D, -1, dtype=np.int64)
        own = dst_map[dd * d1:(dd + 1) * d1]
        for v in range(U):
            if dst_map[v] < (k - 1) * d1:
                fixval[v] = z[dst_map[v]]
        freemap[dd * d1:(dd + 1) * d1] = np.arange(d1)
        freemap[U:] = d1 + np.arange(D)
        for pd in node_pieces[dst]:
            if pd < 0:
                break
            r, c, _ = _fixed_solve(ragged, np.array([pd]), fixval[None], freemap[None], d1 + D,
                                   reference=True)
            lps += 1
            if r[0] > -TOUCH:
                z[own] = c[0, :d1]
                z[dst_map[U:]] = c[0, d1:]
                return True, z, ((ps, pd) if forward else (pd, ps)), lps
    pa_ = node_pieces[na][node_pieces[na] >= 0]
    pb_ = node_pieces[nb][node_pieces[nb] >= 0]
    box = boxes.get(np.r_[pa_, pb_])
    pairs = []
    for p1 in pa_:
        for p2 in pb_:
            lo = np.maximum(box[p1, cols[da], 0], box[p2, cols[db], 0])
            hi = np.minimum(box[p1, cols[da], 1], box[p2, cols[db], 1])
            gap = float((hi - lo).min())
            if gap >= -1e-9:
                pairs.append((gap, p1, p2))
    pairs.sort(key=lambda t: -t[0])  # stable: most overlapping first
    for _, p1, p2 in pairs:
        r, c, _ = _joint_solve(ragged, np.array([p1]), np.array([p2]), map_a[None], map_b[None],
                               W, reference=True)
        lps += 1
        if r[0] > -TOUCH:
            return True, c[0], (p1, p2), lps
    return False, np.zeros(W), (-1, -1), lps


class _Boxes:
    """Pieces' u-boxes, computed when first asked for."""

    def __init__(self, el, cones, tuples, pieces, reference=False):
        self.args = (el, cones, tuples, pieces)
        self.reference = reference
        U = el.fingers * (el.dim - 1)
        self.box = np.zeros((len(pieces), U, 2))
        self.done = np.zeros(len(pieces), dtype=bool)
        self.lps = 0

    def get(self, which):
        n = _boxes(*self.args, self.box, self.done, which, self.reference)
        self.lps += 2 * self.box.shape[1] * n
        return self.box


def _edge_search(ctx, ca, cb, da, db):
    """Edges among candidate node pairs: the cheap witness extension, then
    joint LPs of box-overlapping piece pairs (compiled; HiGHS for pairs
    where an LP needs it, and for all with ``reference``).

    Returns the found pairs (ca, cb, da, db, witness z, pieces), the LPs
    solved, the joint LPs among them and the pairs HiGHS redid.
    """
    el, cones, tuples, pieces, boxes, node_pieces, cols, reference, ragged = ctx
    k, D = el.fingers, el.dim
    d1 = D - 1
    W = (k + 1) * d1 + 2 * D
    G = len(ca)
    f = np.ascontiguousarray
    ca, cb, da, db = (f(x, dtype=np.int64) for x in (ca, cb, da, db))
    status = np.zeros(G, dtype=np.int8)
    wit = np.zeros((G, W))
    wp = np.full((G, 2), -1, dtype=np.int64)
    nl = np.zeros(G, dtype=np.int64)
    joint = 0
    Ar, br, start = ragged
    if reference:
        todo = np.arange(G)
    else:
        if G:
            _continuous.edges_cheap(Ar, br, start, pieces.centre, node_pieces, ca, cb, da, db, k,
                                    d1, lp.CAP, TOUCH, status, wit, wp, nl)
        rest = np.flatnonzero(status == 0)
        if len(rest):
            box = boxes.get(np.r_[node_pieces[ca[rest]].ravel(), node_pieces[cb[rest]].ravel()])
            s2 = np.zeros(len(rest), dtype=np.int8)
            w2 = np.zeros((len(rest), W))
            p2 = np.full((len(rest), 2), -1, dtype=np.int64)
            n2 = np.zeros(len(rest), dtype=np.int64)
            _continuous.edges_joint(Ar, br, start, box, node_pieces, cols, f(ca[rest]),
                                    f(cb[rest]), f(da[rest]), f(db[rest]), k, d1, lp.CAP, TOUCH,
                                    s2, w2, p2, n2)
            status[rest], wit[rest], wp[rest] = s2, w2, p2
            nl[rest] += n2
            joint = int(n2.sum())
        todo = np.flatnonzero(status < 0)
    for g in todo:
        found, z, pp, n = _edge_reference(ctx, ca[g], cb[g], da[g], db[g])
        status[g] = 1 if found else 0
        wit[g], wp[g] = z, pp
        nl[g] += n
    hit = np.flatnonzero(status == 1)
    return ((ca[hit], cb[hit], da[hit], db[hit], wit[hit], wp[hit]), int(nl.sum()), joint,
            0 if reference else len(todo))


def build_graph(el, mu=constants.MU, cone_edges=constants.CONE_EDGES, margin=constants.MARGIN,
                shrink=SHRINK, max_choices=4, max_pieces=4, reference=False, max_tuples=None,
                fit_samples=None, seed=0):
    """Pieces, nodes, edges and components of an object's continuous graph.

    Parameters
    ----------
    el : Elements
    mu, cone_edges, margin
        The friction model of the exact test (:func:`contact.cone_edges`).
    shrink : float
        Sub-cones use ``shrink`` times the exact cone's friction.
    max_choices : int
        Sub-cone choices tried per tuple (widest first), each with every
        choice of sides.
    max_pieces : int
        Pieces kept per tuple (the widest, by Chebyshev radius).
    reference : bool
        Solve every Chebyshev LP with HiGHS (slow; for tests and benchmarks).
    max_tuples : int or None
        Refuse objects with more tuples than this (ValueError).
    fit_samples : int or None
        Random grasps per tuple that balanced stresses are fitted to (3D
        only; :data:`FIT_SAMPLES` when None, 0 for none).
    seed : int
        Seed of those random grasps.

    Returns
    -------
    ContinuousGraph
    """
    from itertools import combinations

    t0 = time.perf_counter()
    k, D = el.fingers, el.dim
    d1 = D - 1
    E = len(el)
    if E < k:
        raise ValueError(f"{k} fingers need at least {k} elements, got {E}")
    T = math.comb(E, k)
    if max_tuples is not None and T > max_tuples:
        raise ValueError(f"{E} elements give {T} tuples, more than max_tuples={max_tuples}")
    tuples = np.fromiter((e for c in combinations(range(E), k) for e in c), dtype=np.int64,
                         count=T * k).reshape(T, k)
    cones = cone_options(el, mu, cone_edges, margin, shrink)
    cand = _candidate_pieces(el, cones, tuples, max_choices, fit_samples, seed)
    radius, centre, fallback = _piece_cheb(el, cones, tuples, cand, reference)
    lps = len(cand)
    keep = np.flatnonzero(radius > MIN_RADIUS)
    # widest first; radii equal to 1e-9 (symmetric patterns) tie, and the
    # first candidate wins (so rounding cannot change which pieces are kept)
    keep = keep[np.lexsort((keep, -np.round(radius[keep], 9), cand.tuple[keep]))]
    # the widest max_pieces of every tuple
    tk = cand.tuple[keep]
    first = np.r_[0, np.flatnonzero(np.diff(tk)) + 1] if len(tk) else np.zeros(0, int)
    rank = np.arange(len(tk)) - np.repeat(first, np.diff(np.r_[first, len(tk)]))
    keep = keep[rank < max_pieces]
    pieces = cand.take(keep)
    pieces.radius = radius[keep]
    pieces.centre = np.ascontiguousarray(centre[keep])
    P = len(pieces)
    t1 = time.perf_counter()

    # ---- nodes: pieces of one tuple that meet (pieces are grouped by tuple)
    V = lifted_dim(el)
    U = k * d1
    ia, ib = [], []
    for off in range(1, max(int(max_pieces), 1)):
        same = np.flatnonzero(pieces.tuple[:-off] == pieces.tuple[off:]) if P > off else []
        ia.append(np.asarray(same, dtype=np.int64))
        ib.append(np.asarray(same, dtype=np.int64) + off)
    pa_all = np.concatenate(ia) if ia else np.zeros(0, np.int64)
    pb_all = np.concatenate(ib) if ib else np.zeros(0, np.int64)
    ragged = _ragged_rows(el, cones, tuples, pieces)
    joins = {}
    hit = np.zeros(0, np.int64)
    if len(pa_all):
        base = np.arange(V)
        map_a = base  # u then q_a
        map_b = np.where(base < U, base, base + D)  # u then q_b
        r, c, fb = _joint_solve(ragged, pa_all, pb_all, np.repeat(map_a[None], len(pa_all), 0),
                                np.repeat(map_b[None], len(pa_all), 0), U + 2 * D, reference)
        lps += len(pa_all)
        fallback += fb
        hit = np.flatnonzero(r > -TOUCH)
        joins = dict(zip(zip(pa_all[hit].tolist(), pb_all[hit].tolist()), c[hit]))
    # node ids in the order of their widest (smallest) piece
    piece_node = _components(P, pa_all[hit], pb_all[hit])
    N = int(piece_node.max()) + 1 if P else 0
    node_piece = np.full(N, P, dtype=np.int64)
    np.minimum.at(node_piece, piece_node, np.arange(P))
    node_tuple = pieces.tuple[node_piece]
    t2 = time.perf_counter()

    # ---- edges: nodes on tuples sharing k - 1 elements
    boxes = _Boxes(el, cones, tuples, pieces, reference)
    hk, hn, hdrop = [], [], []
    for drop in range(k):
        rest = np.delete(tuples[node_tuple], drop, axis=1)
        key = np.zeros(N, dtype=np.int64)
        for j in range(k - 1):
            key = key * E + rest[:, j]
        hk.append(key)
        hn.append(np.arange(N))
        hdrop.append(np.full(N, drop))
    hk, hn, hdrop = np.concatenate(hk), np.concatenate(hn), np.concatenate(hdrop)
    order = np.lexsort((hn, hk))
    hk, hn, hdrop = hk[order], hn[order], hdrop[order]
    bounds = np.r_[0, np.flatnonzero(np.diff(hk)) + 1, len(hk)] if len(hk) else np.zeros(1, int)
    # pieces of every node, padded, widest first
    npc = np.bincount(piece_node, minlength=N) if P else np.zeros(0, int)
    maxp = int(npc.max()) if N else 0
    node_pieces = np.full((N, max(maxp, 1)), -1, dtype=np.int64)
    if P:
        ordp = np.argsort(piece_node, kind="stable")
        firstp = np.r_[0, np.cumsum(npc)[:-1]]
        node_pieces[piece_node[ordp], np.arange(P) - firstp[piece_node[ordp]]] = ordp
    cols = np.array([[i * d1 + j for i in range(k) if i != drop for j in range(d1)]
                     for drop in range(k)], dtype=np.int64).reshape(k, (k - 1) * d1)
    ctx = (el, cones, tuples, pieces, boxes, node_pieces, cols, reference, ragged)
    # node pairs through every hinge, in chunks (memory stays bounded)
    found_parts = []
    pending = []
    npend = 0
    candidate_pairs = 0
    pair_lps = 0
    joint_lps = 0
    for s_, e_ in zip(bounds[:-1], bounds[1:]):
        if e_ - s_ > 1:
            i, j = np.triu_indices(e_ - s_, k=1)
            pending.append((s_ + i, s_ + j))
            npend += len(i)
        if npend >= EDGE_CHUNK or (e_ == bounds[-1] and npend):
            ca = np.concatenate([x[0] for x in pending])
            cb = np.concatenate([x[1] for x in pending])
            pending, npend = [], 0
            ok = node_tuple[hn[ca]] != node_tuple[hn[cb]]
            ca, cb = ca[ok], cb[ok]
            res, nl, nj, fb = _edge_search(ctx, hn[ca], hn[cb], hdrop[ca], hdrop[cb])
            candidate_pairs += len(ca)
            pair_lps += nl
            joint_lps += nj
            fallback += fb
            found_parts.append(res)
    lps += pair_lps + boxes.lps
    if found_parts:
        cand_a, cand_b, drop_a, drop_b, wit, wp = (np.concatenate(x) for x in zip(*found_parts))
    else:
        W = (k + 1) * d1 + 2 * D
        cand_a = cand_b = drop_a = drop_b = np.zeros(0, np.int64)
        wit, wp = np.zeros((0, W)), np.zeros((0, 2), np.int64)
    G0 = candidate_pairs
    ta, tb = tuples[node_tuple[cand_a]], tuples[node_tuple[cand_b]]
    G = len(cand_a)
    shared = ta[np.arange(k)[None, :] != drop_a[:, None]].reshape(G, k - 1)
    edges = np.column_stack([cand_a, cand_b]).astype(np.int64).reshape(G, 2)
    edge_elements = np.column_stack([shared, ta[np.arange(G), drop_a],
                                     tb[np.arange(G), drop_b]]).astype(np.int64)
    edge_witness = wit[:, :(k + 1) * d1].reshape(G, k + 1, d1)
    edge_z = wit
    edge_pieces = wp.astype(np.int64).reshape(G, 2)
    # ---- components
    node_component = _components(N, edges[:, 0], edges[:, 1])
    t3 = time.perf_counter()
    sizes = np.bincount(node_component) if N else np.zeros(0, int)
    stats = {
        "elements": E, "tuples": T, "tuples_with_pieces": int(len(np.unique(pieces.tuple))),
        "candidate_pieces": len(cand), "pieces": P,
        "nodes": N, "edges": G, "components": int(len(sizes)),
        "largest_component": int(sizes.max()) if N else 0,
        "candidate_pairs": int(G0), "pair_lps": int(pair_lps), "joint_lps": int(joint_lps),
        "box_lps": int(boxes.lps),
        "lps": int(lps), "lp_fallback": int(fallback),
        "seconds_pieces": t1 - t0, "seconds_nodes": t2 - t1,
        "seconds_edges": t3 - t2, "seconds": t3 - t0,
    }
    return ContinuousGraph(el, cones, float(mu), int(cone_edges), float(margin),
                           tuples.astype(np.int32), pieces, piece_node.astype(np.int64),
                           node_tuple, node_piece, node_component.astype(np.int64), edges,
                           edge_elements, edge_witness, edge_pieces, edge_z, joins, stats)


# ---------------------------------------------------------------------------
# exact checks


def exact_fc(graph, elements, u, reference=False):
    """The exact wrench-space test of grasps given by elements and local positions.

    Parameters
    ----------
    elements : (G, f) int
    u : (G, f, D - 1) float
    reference : bool
        HiGHS for every grasp (else the compiled kernel, HiGHS where it is
        undecided).

    Returns
    -------
    fc : (G,) bool
    depth : (G,) float64
    """
    el = graph.elements
    elements = np.asarray(elements, dtype=np.int64)
    G, f = elements.shape
    if G == 0:
        return np.zeros(0, bool), np.zeros(0)
    if G > EXACT_CHUNK:
        # in chunks: the primitive wrenches of millions of grasps would not fit
        parts = [exact_fc(graph, elements[lo:lo + EXACT_CHUNK], u[lo:lo + EXACT_CHUNK], reference)
                 for lo in range(0, G, EXACT_CHUNK)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    pts = el.world(elements, u).reshape(G * f, el.dim)
    nrm = el.normal[elements].reshape(G * f, el.dim)
    w = contact.primitive_wrenches(pts, nrm, mu=graph.mu, edges=graph.cone_edges,
                                   margin=graph.margin, center=el.center, radius=el.radius)
    grasps = np.arange(G * f, dtype=np.int64).reshape(G, f)
    if reference:
        out = [closure.fc_reference(contact.grasp_wrenches(w, g)) for g in grasps]
        return np.array([o[0] for o in out]), np.array([o[1] for o in out])
    return closure.fc_batch(w, grasps)


# ---------------------------------------------------------------------------
# membership, coverage


def contains(graph, pieces_idx, u):
    """Whether grasps lie in pieces: ``u (G, k, D - 1)`` on the pieces' tuples.

    Returns
    -------
    inside : (G,) bool
    q : (G, D) float64
        A concurrency point that proves it (Chebyshev centre over ``q``).
    """
    el = graph.elements
    k, d1 = el.fingers, el.dim - 1
    U = k * d1
    pieces_idx = np.asarray(pieces_idx, dtype=np.int64)
    G = len(pieces_idx)
    inside = np.zeros(G, dtype=bool)
    q = np.zeros((G, el.dim))
    for lo in range(0, G, BATCH):
        sl = slice(lo, lo + BATCH)
        A, b = piece_rows(el, graph.cones, graph.tuples, graph.pieces.take(pieces_idx[sl]))
        b = b - np.einsum("pmu,pu->pm", A[:, :, :U], np.asarray(u[sl]).reshape(-1, U))
        A[:, :, :U] = 0.0
        r, c, _ = _solve(A, b)
        inside[sl] = r > -TOUCH
        q[sl] = c[:, U:]
    return inside, q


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


def coverage(graph, samples=2000, seed=0):
    """How much of the force-closure grasps the computed sets contain.

    Samples uniform random tuples and uniform positions on their elements
    (inside the inset regions), runs the exact test, and asks which sampled
    grasps some piece of the graph contains.

    Returns
    -------
    dict
        ``samples``, ``fc`` (exact test says force closure), ``claimed`` (in
        some piece), ``covered`` (both), ``false_claims`` (claimed, exact test
        says no: must be 0), ``coverage`` = covered / fc (NaN without FC
        samples).
    """
    el = graph.elements
    rng = np.random.default_rng(seed)
    T = len(graph.tuples)
    ti = rng.integers(0, T, size=samples)
    elements = graph.tuples[ti].astype(np.int64)
    u = _sample_region(el, elements.reshape(-1), rng).reshape(samples, el.fingers, el.dim - 1)
    fc, _ = exact_fc(graph, elements, u)
    claimed = np.zeros(samples, dtype=bool)
    # pieces of each sampled tuple
    pt = graph.pieces.tuple
    starts = np.searchsorted(pt, ti)
    ends = np.searchsorted(pt, ti, side="right")
    owner = np.repeat(np.arange(samples), ends - starts)
    pidx = np.concatenate([np.arange(s, e) for s, e in zip(starts, ends)]) if len(owner) else \
        np.zeros(0, np.int64)
    if len(owner):
        inside, _ = contains(graph, pidx, u[owner])
        np.logical_or.at(claimed, owner, inside)
    n_fc = int(fc.sum())
    covered = int((claimed & fc).sum())
    return {"samples": int(samples), "fc": n_fc, "claimed": int(claimed.sum()),
            "covered": covered, "false_claims": int((claimed & ~fc).sum()),
            "coverage": covered / n_fc if n_fc else float("nan")}
