"""Geodesic paths between contacts on a triangle mesh (docs/design.md §9).

The contacts are inserted as vertices of the mesh (the face under each one is
split in three), so that the library's vertex-to-vertex paths start and end
exactly at them. Paths come from potpourri3d's edge-flip geodesics
(``EdgeFlipGeodesicSolver``: a locally shortest path, exactly straight
inside every face it crosses); which contacts are neighbours comes from its
heat-method distances (``MeshHeatMethodDistanceSolver``).

A :class:`Path` is a polyline whose segments each lie in one face of the
*original* mesh, with that face's inward normal; where two segments meet the
path crosses a mesh edge and the normal changes.
"""

import numpy as np

#: A contact nearer than this (barycentric) to an edge of its face is on the edge.
SPLIT_TOL = 1e-7
#: A contact farther than this (relative to the mesh's size) from its face's plane is off it.
ON_SURFACE_TOL = 1e-6
#: Faces whose inward normals have a dot product above this are coplanar.
COPLANAR = 1.0 - 1e-12
#: A segment whose midpoint is nearer than this (barycentric) to an edge of its face runs
#: along the edge.
ALONG_EDGE = 1e-6


class Path:
    """A geodesic path between two contacts.

    Attributes
    ----------
    a, b : int
        Contacts at its start and end.
    points : (m + 1, 3) float64
        Polyline, ``points[0]`` the contact ``a`` and ``points[-1]`` the contact ``b``.
    faces : (m,) int64
        Face of the original mesh under every segment.
    normals : (m, 3) float64
        Inward unit normal of every segment's face.
    along_edge : bool
        Some segment runs along a mesh edge between faces of different normals (the normal
        there is ambiguous: such a path is never a valid slide).
    """

    def __init__(self, a, b, points, faces, normals, along_edge=False):
        self.a, self.b = int(a), int(b)
        self.points = np.asarray(points, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.normals = np.asarray(normals, dtype=np.float64)
        self.along_edge = bool(along_edge)

    @property
    def seg_lengths(self):
        return np.linalg.norm(np.diff(self.points, axis=0), axis=1)

    @property
    def length(self):
        """Length of the polyline."""
        return float(self.seg_lengths.sum())

    def samples(self, step):
        """States along the path at spacing at most ``step``, both sides of every crossing.

        Every segment (one face) is cut into equal intervals no longer than ``step``. Where
        the path crosses an edge, the crossing point is a state twice: with the face and
        normal before it and with those after (also between coplanar faces, where the two
        are equal but the face id changes).

        Returns
        -------
        frac : (S,) float64
            Arc-length fraction of every state in [0, 1], non-decreasing.
        pos : (S, 3) float64
        normal : (S, 3) float64
        face : (S,) int64
        run : (S,) int64
            Segment of every state: consecutive states of one run lie in one face, on one
            straight line, with one normal.
        """
        lengths = self.seg_lengths
        total = lengths.sum()
        cum = np.concatenate([[0.0], np.cumsum(lengths)])
        frac, pos, normal, face, run = [], [], [], [], []
        r = 0
        for k, L in enumerate(lengths):
            m = max(1, int(np.ceil(L / step - 1e-12)))
            t = np.linspace(0.0, 1.0, m + 1)
            r += k > 0
            p = self.points[k] + t[:, None] * (self.points[k + 1] - self.points[k])
            p[0], p[-1] = self.points[k], self.points[k + 1]  # the ends exactly
            frac.append((cum[k] + t * L) / total if total > 0 else t)
            pos.append(p)
            normal.append(np.repeat(self.normals[k][None], len(t), axis=0))
            face.append(np.full(len(t), self.faces[k]))
            run.append(np.full(len(t), r))
        frac = np.concatenate(frac)
        frac[0], frac[-1] = 0.0, 1.0  # exactly, whatever the rounding of the sums
        return (frac, np.concatenate(pos), np.concatenate(normal), np.concatenate(face),
                np.concatenate(run))


class Surface:
    """A closed triangle mesh with the contacts inserted as vertices.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
        Outward-oriented triangles of a manifold mesh.
    points : (n, 3) float
        Contacts, each inside its face.
    contact_faces : (n,) int
        Face of every contact.

    Raises
    ------
    ValueError
        Non-finite coordinates, face ids out of range, a contact off its face or on a
        mesh edge, or a mesh the geodesic library cannot use (with the reason).
    """

    def __init__(self, vertices, faces, points, contact_faces):
        V = np.asarray(vertices, dtype=np.float64)
        F = np.asarray(faces, dtype=np.int64)
        P = np.asarray(points, dtype=np.float64)
        cf = np.asarray(contact_faces, dtype=np.int64)
        if V.ndim != 2 or V.shape[1] != 3 or not np.isfinite(V).all():
            raise ValueError("mesh vertices must be finite (V, 3) coordinates")
        if F.ndim != 2 or F.shape[1] != 3 or len(F) == 0 or F.min() < 0 or F.max() >= len(V):
            raise ValueError("mesh faces must be (F, 3) vertex ids in range")
        if P.shape != (len(cf), 3) or not np.isfinite(P).all():
            raise ValueError("contacts must be finite (n, 3) points with one face each")
        if len(cf) and (cf.min() < 0 or cf.max() >= len(F)):
            raise ValueError(f"contact faces must be in [0, {len(F)}), got "
                             f"[{cf.min()}, {cf.max()}]")
        self.vertices0, self.faces0 = V, F
        tri = V[F]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area2 = np.linalg.norm(n, axis=1)
        if (area2 <= 0).any():
            raise ValueError(f"the mesh has {int((area2 <= 0).sum())} faces of zero area")
        #: inward unit normal of every original face
        self.face_normals = -n / area2[:, None]
        self.size = float(np.ptp(V, axis=0).max())
        self.n_contacts = len(P)
        self.contacts = P
        self.contact_faces = cf
        self._refine(P, cf)
        self._flip = self._heat = self._scene = None

    # -- construction -------------------------------------------------------

    def _refine(self, P, cf):
        """Split the face under every contact into three (several contacts: in turn)."""
        V0, F0 = self.vertices0, self.faces0
        tri = V0[F0[cf]]
        off = np.abs(np.einsum("ij,ij->i", P - tri[:, 0], self.face_normals[cf]))
        bad = np.flatnonzero(off > ON_SURFACE_TOL * max(self.size, 1e-300))
        if len(bad):
            i = int(bad[0])
            raise ValueError(f"contact {i} is off the surface: {off[i]:.3g} from the plane of "
                             f"its face {int(cf[i])} ({len(bad)} contact(s) in all)")
        verts = [V0, P]
        base = len(V0)
        keep = np.ones(len(F0), bool)
        keep[cf] = False
        new_faces, origin = [F0[keep]], [np.flatnonzero(keep)]
        for f in np.unique(cf):
            subs = [tuple(F0[f])]
            for i in np.flatnonzero(cf == f):
                vi = base + int(i)
                for si, (a, b, c) in enumerate(subs):
                    lam = _barycentric(P[i], self._vertex(a), self._vertex(b), self._vertex(c))
                    if lam.min() >= -SPLIT_TOL:
                        break
                else:
                    raise ValueError(f"contact {int(i)} is not inside its face {int(f)}")
                if lam.min() < SPLIT_TOL:
                    raise ValueError(f"contact {int(i)} lies on an edge of its face {int(f)} "
                                     "(or on another contact's split): it cannot be a vertex "
                                     "of a geodesic path")
                subs[si:si + 1] = [(a, b, vi), (b, c, vi), (c, a, vi)]
            new_faces.append(np.asarray(subs, dtype=np.int64))
            origin.append(np.full(len(subs), f))
        self.vertices = np.concatenate(verts)
        self.faces = np.concatenate(new_faces)
        #: original face of every refined face
        self.origin = np.concatenate(origin)
        #: vertex of every contact in the refined mesh
        self.contact_vertex = base + np.arange(len(P))

    def _vertex(self, v):
        V0 = self.vertices0
        return V0[v] if v < len(V0) else self.contacts[v - len(V0)]

    def _unit(self):
        """The refined mesh's vertices in a frame of unit size: the geodesic library's
        paths go astray on a mesh 1e30 across (12,802 points instead of 35)."""
        return (self.vertices - self.vertices0.min(axis=0)) / max(self.size, 1e-300)

    def _solver(self):
        if self._flip is None:
            import potpourri3d as pp3d

            try:
                self._flip = pp3d.EdgeFlipGeodesicSolver(self._unit(), self.faces)
            except Exception as exc:  # the library raises RuntimeError/ValueError variants
                raise ValueError(f"the geodesic library cannot use this mesh ({exc})") from None
        return self._flip

    def _closest(self, x):
        """Face of the original mesh nearest each point, and the barycentrics there."""
        # open3d works in float32: in a frame of unit size, so that neither a mesh in
        # nanometres nor one in light years loses its distances
        lo = self.vertices0.min(axis=0)
        if self._scene is None:
            import open3d as o3d

            scene = o3d.t.geometry.RaycastingScene()
            unit = (self.vertices0 - lo) / max(self.size, 1e-300)
            scene.add_triangles(o3d.core.Tensor(unit.astype(np.float32)),
                                o3d.core.Tensor(self.faces0.astype(np.uint32)))
            self._scene = scene
        import open3d as o3d

        y = (np.asarray(x, dtype=np.float64) - lo) / max(self.size, 1e-300)
        ans = self._scene.compute_closest_points(o3d.core.Tensor(y.astype(np.float32)))
        face = ans["primitive_ids"].numpy().astype(np.int64)
        uv = ans["primitive_uvs"].numpy().astype(np.float64)
        return face, np.column_stack([1 - uv.sum(axis=1), uv])

    # -- queries ------------------------------------------------------------

    def distances(self, sources=None):
        """Heat-method geodesic distances from contacts to every contact.

        Returns
        -------
        (len(sources), n) float64
        """
        import potpourri3d as pp3d

        if self._heat is None:
            try:
                self._heat = pp3d.MeshHeatMethodDistanceSolver(self._unit(), self.faces)
            except Exception as exc:
                raise ValueError(f"the geodesic library cannot use this mesh ({exc})") from None
        src = np.arange(self.n_contacts) if sources is None else np.asarray(sources)
        out = np.empty((len(src), self.n_contacts))
        for r, s in enumerate(src):
            d = self._heat.compute_distance(int(self.contact_vertex[s])) * self.size
            out[r] = d[self.contact_vertex]
        return out

    def path(self, a, b):
        """The edge-flip geodesic path from contact ``a`` to contact ``b``.

        Raises
        ------
        ValueError
            When the library returns no path or a path that leaves the surface.
        """
        return self.paths([(a, b)])[0]

    def paths(self, pairs):
        """:meth:`path` for many pairs, with one closest-face query for all segments."""
        solver = self._solver()
        polys = []
        for a, b in pairs:
            try:
                pts = np.asarray(solver.find_geodesic_path(int(self.contact_vertex[a]),
                                                           int(self.contact_vertex[b])))
                pts = pts * self.size + self.vertices0.min(axis=0)
            except Exception as exc:
                raise ValueError(f"no geodesic path from contact {a} to {b} ({exc})") from None
            if pts.ndim != 2 or len(pts) < 2 or not np.isfinite(pts).all():
                raise ValueError(f"no geodesic path from contact {a} to {b}")
            pts[0], pts[-1] = self.contacts[a], self.contacts[b]  # exactly at the contacts
            keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 0]
            keep[-1] = True
            polys.append(pts[keep])
        mids = np.concatenate([0.5 * (p[1:] + p[:-1]) for p in polys])
        face, lam = self._closest(mids)
        out, k = [], 0
        for (a, b), pts in zip(pairs, polys):
            m = len(pts) - 1
            f, lm = face[k:k + m], lam[k:k + m]
            k += m
            # segments on a mesh edge: ambiguous normal unless the faces there are coplanar
            along = False
            for s in np.flatnonzero(lm.min(axis=1) < ALONG_EDGE):
                along |= not self._flat_at(0.5 * (pts[s] + pts[s + 1]), f[s])
            pts, f = _merge_same_face(pts, f)
            out.append(Path(a, b, pts, f, self.face_normals[f], along))
        return out

    def _flat_at(self, x, f):
        """Whether every face touching point ``x`` (near face ``f``) is coplanar with ``f``."""
        tri = self.vertices0[self.faces0]
        d = np.linalg.norm(tri.mean(axis=1) - x, axis=1)
        near = np.flatnonzero(d <= d[f] + np.ptp(tri[f], axis=0).max() * 2)
        lam = np.array([_barycentric(x, *tri[g]) for g in near])
        touching = near[lam.min(axis=1) >= -ALONG_EDGE]
        dots = self.face_normals[touching] @ self.face_normals[f]
        return bool((dots >= COPLANAR).all())


def _merge_same_face(pts, faces):
    """Drop polyline vertices between consecutive segments in one face (they are collinear)."""
    same = np.r_[False, faces[1:] == faces[:-1]]
    keep = np.r_[True, ~same[1:], True] if len(faces) > 1 else np.ones(len(pts), bool)
    return pts[keep], faces[~same]


def _barycentric(x, a, b, c):
    """Barycentric coordinates of ``x`` (projected) in triangle ``abc``."""
    v0, v1, v2 = b - a, c - a, x - a
    d00, d01, d11 = v0 @ v0, v0 @ v1, v1 @ v1
    d20, d21 = v2 @ v0, v2 @ v1
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.array([1.0 - v - w, v, w])
