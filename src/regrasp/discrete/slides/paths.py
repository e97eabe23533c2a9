"""Neighbour paths between contacts and the finger states along them (docs/design.md §9).

A contact's neighbours are the ``neighbours`` contacts nearest to it by geodesic
distance, within ``radius`` (a fraction of the object's radius). Candidates come
from the heat-method distances (twice as many as wanted); their edge-flip paths
are computed and ranked by length, the exact geodesic length of the path found.
A pair is a slide path when either contact is among the other's neighbours.

Every path is sampled (:meth:`regrasp.discrete.slides.geodesics.Path.samples`) into *states*, a
position with a face and an inward normal, at spacing at most ``step``, both
sides of every edge crossing; the states of all paths are stored once, as
arrays, with their primitive wrenches after the contacts' own
(:attr:`SlidePaths.wrenches`), so that a sampled grasp is a row of contact or
state ids like any other grasp.
"""

import numpy as np

from ...grasp import contact

#: A moving finger must keep at least this far (a fraction of the object's radius) from
#: every other finger's contact: a path passing nearer is never a slide for a grasp that
#: holds that contact.
CLEARANCE = 0.01
#: Heat-method candidates per wanted neighbour.
OVERSAMPLE = 2


class SlidePaths:
    """The slide paths of a contact set on its mesh.

    Attributes
    ----------
    n : int
        Contacts.
    pairs : (P, 2) int32
        Contacts at the two ends of every path, ascending.
    length : (P,) float64
        Path lengths.
    paths : list of regrasp.discrete.slides.geodesics.Path
        From ``pairs[:, 0]`` to ``pairs[:, 1]``.
    start : (P + 1,) int64
        States of path ``p`` are ``start[p]:start[p + 1]``, in the path's direction; the
        first and last are the contacts themselves.
    pos, normal : (S, 3) float64
    face : (S,) int64
        Face of the mesh under every state.
    run : (S,) int64
        Consecutive states of one path with equal ``run`` lie in one face.
    frac : (S,) float64
        Arc-length fraction along the path.
    wrenches : (n + S, m, 6) float64
        Primitive wrenches of the contacts, then of every state.
    near : list of (k,) int32
        Contacts (other than its ends) that path ``p`` passes within ``CLEARANCE``.
    nbr_start, nbr_other, nbr_path : int64 arrays
        CSR by contact: the other end and the path of every path at contact ``i`` are
        ``nbr_other[nbr_start[i]:nbr_start[i + 1]]`` and ``nbr_path[...]``.
    """

    def __init__(self, points, normals, contact_faces, paths, step, friction, center, scale):
        self.n = n = len(points)
        self.step = float(step) * scale
        self.scale = float(scale)
        self.friction = dict(friction)
        #: the contacts, their inward unit normals and faces
        self.points = np.asarray(points, dtype=np.float64)
        self.normals = np.asarray(normals, dtype=np.float64)
        self.contact_faces = np.asarray(contact_faces, dtype=np.int64)
        self.paths = list(paths)
        self.pairs = np.array([(p.a, p.b) for p in self.paths], np.int32).reshape(-1, 2)
        self.length = np.array([p.length for p in self.paths], dtype=np.float64)
        samples = [p.samples(self.step) for p in self.paths]
        self.start = np.concatenate([[0], np.cumsum([len(s[0]) for s in samples])]).astype(
            np.int64)
        cat = (lambda i, shape: np.concatenate([s[i] for s in samples]) if samples
               else np.zeros(shape))
        self.frac = cat(0, (0,))
        self.pos = cat(1, (0, 3)).reshape(-1, 3)
        self.normal = cat(2, (0, 3)).reshape(-1, 3)
        self.face = cat(3, (0,)).astype(np.int64)
        self.run = cat(4, (0,)).astype(np.int64)
        self.center = np.asarray(center, dtype=np.float64)
        self.wrenches = self.state_wrenches(np.vstack([self.points, self.pos]),
                                            np.vstack([self.normals, self.normal]))
        self.near = [_near_contacts(p, self.points, CLEARANCE * scale) for p in self.paths]
        ends = np.concatenate([self.pairs, self.pairs[:, ::-1]]).astype(np.int64)
        pid = np.tile(np.arange(len(self.pairs)), 2)
        order = np.lexsort((ends[:, 1], ends[:, 0]))
        self.nbr_other = ends[order, 1]
        self.nbr_path = pid[order]
        self.nbr_start = np.searchsorted(ends[order, 0], np.arange(n + 1)).astype(np.int64)

    @classmethod
    def build(cls, surface, normals, neighbours, radius, step, friction, center, scale):
        """The slide paths of ``surface``'s contacts (see the module's docstring).

        Paths that run along a mesh edge between faces of different normals are left out
        (the normal there is ambiguous); ``along_edge`` counts them.
        """
        pairs = _neighbour_pairs(surface, int(neighbours), float(radius) * scale)
        paths = surface.paths([tuple(p) for p in pairs]) if len(pairs) else []
        kept = [p for p in paths if not p.along_edge]
        sp = cls(surface.contacts, normals, surface.contact_faces, kept, step, friction, center,
                 scale)
        sp.along_edge = len(paths) - len(kept)
        return sp

    def arrays(self):
        """The paths as arrays (for :func:`from_arrays`; the slides stage stores them)."""
        pts = [p.points for p in self.paths]
        return {
            "pairs": self.pairs,
            "point_start": np.concatenate([[0], np.cumsum([len(x) for x in pts])]),
            "path_points": np.concatenate(pts) if pts else np.zeros((0, 3)),
            "path_faces": (np.concatenate([p.faces for p in self.paths]) if pts
                           else np.zeros(0, np.int64)),
        }

    @classmethod
    def from_arrays(cls, arrays, points, normals, contact_faces, face_normals, step, friction,
                    center, scale):
        """The slide paths stored by :meth:`arrays`."""
        from .geodesics import Path

        ps, P, F = arrays["point_start"], arrays["path_points"], arrays["path_faces"]
        paths = []
        for i, (a, b) in enumerate(arrays["pairs"]):
            pts = P[ps[i]:ps[i + 1]]
            f = F[ps[i] - i:ps[i + 1] - i - 1]
            paths.append(Path(a, b, pts, f, face_normals[f]))
        return cls(points, normals, contact_faces, paths, step, friction, center, scale)

    def __len__(self):
        return len(self.pairs)

    def state_wrenches(self, points, normals):
        """Primitive wrenches of positions and normals in this object's frame."""
        f = self.friction
        return contact.primitive_wrenches(points, normals, mu=f["mu"], edges=f["cone_edges"],
                                          margin=f["margin"], center=self.center,
                                          radius=self.scale)

    def states(self, p, forward=True):
        """State ids (into ``pos`` etc.) of path ``p``, from ``pairs[p, 0]`` or reversed."""
        s = np.arange(self.start[p], self.start[p + 1])
        return s if forward else s[::-1]

    def neighbours(self, i):
        """Other ends and paths of the slide paths at contact ``i``."""
        lo, hi = self.nbr_start[i], self.nbr_start[i + 1]
        return self.nbr_other[lo:hi], self.nbr_path[lo:hi]

    def path_of(self, a, b):
        """Path id between contacts ``a`` and ``b`` (-1 when they are not neighbours)."""
        other, pid = self.neighbours(a)
        hit = np.flatnonzero(other == b)
        return int(pid[hit[0]]) if len(hit) else -1

    def forward(self, p, a):
        """Whether path ``p`` runs from contact ``a`` (else it runs to it)."""
        return int(self.pairs[p, 0]) == int(a)


def _neighbour_pairs(surface, k, max_length):
    """The slide pairs: each contact's ``k`` nearest by path length within ``max_length``."""
    n = surface.n_contacts
    if n < 2 or k < 1:
        return np.zeros((0, 2), np.int64)
    heat = surface.distances()
    heat = 0.5 * (heat + heat.T)
    np.fill_diagonal(heat, np.inf)
    m = min(n - 1, OVERSAMPLE * k)
    cand = np.argsort(heat, axis=1, kind="stable")[:, :m]
    i = np.repeat(np.arange(n), m)
    j = cand.ravel()
    pairs = np.unique(np.column_stack([np.minimum(i, j), np.maximum(i, j)]), axis=0)
    paths = surface.paths([tuple(p) for p in pairs])
    length = np.array([p.length for p in paths])
    # each contact keeps its k shortest; a pair is kept when either end keeps it
    ends = np.concatenate([pairs, pairs[:, ::-1]])
    pid = np.tile(np.arange(len(pairs)), 2)
    order = np.lexsort((np.tile(length, 2), ends[:, 0]))
    first = np.searchsorted(ends[order, 0], ends[order, 0], side="left")
    keep = np.zeros(len(pairs), bool)
    keep[pid[order][np.arange(len(order)) - first < k]] = True
    keep &= length <= max_length
    return pairs[keep]


def _near_contacts(path, points, clearance):
    """Contacts (other than the ends) within ``clearance`` of a path's polyline."""
    a, b = path.points[:-1], path.points[1:]
    ab = b - a
    L2 = np.maximum((ab * ab).sum(axis=1), 1e-300)
    t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(axis=2) / L2, 0.0, 1.0)
    d = np.linalg.norm(points[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=2)
    near = np.flatnonzero(d.min(axis=1) < clearance)
    return near[(near != path.a) & (near != path.b)].astype(np.int32)
