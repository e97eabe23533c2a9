"""One-finger slide edges of a discrete switching graph, and slide regions (docs/design.md §9).

A one-finger slide keeps a hinge ``h = {a, b, c}`` and moves the fourth finger
from ``d`` to ``e`` along their path: the grasps ``h + d`` and ``h + e`` must
both be in the graph, the path must keep clear of ``a``, ``b`` and ``c``
(:data:`~regrasp.discrete.slides.paths.CLEARANCE`), and the slide must hold
(:meth:`~regrasp.discrete.slides.checks.Checker.one_finger`). The candidates of a path
are the hinges common to the grasps at its two ends, found by intersecting
sorted integer keys; nothing is a Python object per grasp.

A *slide region* is a set of grasps that one-finger slides connect (a node of the
switching graph in the method's own sense): a union-find over the slide edges.
"""

import numpy as np


class SlideEdges:
    """The valid one-finger slide edges of a graph.

    Attributes
    ----------
    a, b : (E,) int32
        Grasp rows at the two ends (``a`` holds the path's first contact).
    path : (E,) int32
        Path of the moving finger.
    candidates : int
        Candidate slides checked (both ends FC, clear of the hinge).
    region : (k,) int32
        Slide region of every grasp (0 the largest).
    """

    def __init__(self, a, b, path, candidates, k):
        self.a = np.asarray(a, np.int32)
        self.b = np.asarray(b, np.int32)
        self.path = np.asarray(path, np.int32)
        self.candidates = int(candidates)
        self.k = int(k)
        self.region = regions(self.a, self.b, k)
        self._csr = None

    def __len__(self):
        return len(self.a)

    def adjacency(self):
        """CSR of the slide edges by grasp: ``(start, other, path)``."""
        if self._csr is None:
            ends = np.concatenate([self.a, self.b]).astype(np.int64)
            other = np.concatenate([self.b, self.a])
            pid = np.concatenate([self.path, self.path])
            order = np.argsort(ends, kind="stable")
            start = np.searchsorted(ends[order], np.arange(self.k + 1)).astype(np.int64)
            self._csr = (start, other[order], pid[order], order % max(len(self.a), 1))
        return self._csr[:3]

    def edge_ids(self):
        """The edge (index into ``a``, ``b``, ``path``) of every entry of :meth:`adjacency`."""
        self.adjacency()
        return self._csr[3]

    def of(self, row, ids=False):
        """Other ends and paths of the slide edges at grasp ``row`` (and their edge ids)."""
        start, other, pid = self.adjacency()
        sl = slice(start[row], start[row + 1])
        return (other[sl], pid[sl], self._csr[3][sl]) if ids else (other[sl], pid[sl])


def regions(a, b, k, parent=None):
    """Components of ``k`` grasps under edges ``(a, b)``; 0 the largest, then by first member.

    ``parent`` is a union-find to start from (its roots, e.g. the switch components).
    A compiled union-find: no edge list is copied.
    """
    from ...kernels import enumerate as _enumerate

    if k == 0:
        return np.zeros(0, np.int32)
    parent = np.arange(k, dtype=np.int64) if parent is None else parent.astype(np.int64)
    from ..hinges import rank_roots

    return rank_roots(_enumerate.join_edges(parent, np.asarray(a), np.asarray(b)))[0]


def _contact_hinges(grasps, n):
    """For every contact: rows holding it and the keys of their other three contacts (sorted).

    Returns ``start`` (CSR by contact), ``rows`` (int32) and ``keys`` (int64): contact
    ``i``'s grasps are ``rows[start[i]:start[i + 1]]``, the rest of each encoded
    ``a n^2 + b n + c``, ascending.
    """
    k, d = grasps.shape
    G = grasps.astype(np.int64)
    keys = np.empty(k * d, np.int64)
    for r in range(d):
        rest = [c for c in range(d) if c != r]
        keys[r::d] = (G[:, rest[0]] * n + G[:, rest[1]]) * n + G[:, rest[2]]
    who = grasps.ravel()
    order = np.lexsort((keys, who))
    keys = keys[order]
    rows = (order // d).astype(np.int32)
    start = np.searchsorted(who[order], np.arange(n + 1))
    return start, rows, keys


def one_finger_candidates(graph, sp, paths=None, _index=None):
    """Every candidate one-finger slide: both ends in the graph, the path clear of the hinge.

    Parameters
    ----------
    paths : iterable of int, optional
        Only these paths (all when None).

    Returns
    -------
    a, b : (c,) int64
        Grasp rows at the path's first and second contact.
    hinge : (c, 3) int64
    path : (c,) int64
    """
    G = graph.grasps
    n = graph.n_points
    start, rows, keys = _index if _index is not None else _contact_hinges(G, n)
    ca, cb, hinge, pid = [], [], [], []
    for p in (range(len(sp.pairs)) if paths is None else paths):
        d, e = sp.pairs[p]
        kd, ke = keys[start[d]:start[d + 1]], keys[start[e]:start[e + 1]]
        common, id_, ie = np.intersect1d(kd, ke, assume_unique=True, return_indices=True)
        if not len(common):
            continue
        h = np.column_stack([common // (n * n), (common // n) % n, common % n])
        near = sp.near[p]
        if len(near):
            clear = ~np.isin(h, near).any(axis=1)
            h, id_, ie = h[clear], id_[clear], ie[clear]
        ca.append(rows[start[d] + id_])
        cb.append(rows[start[e] + ie])
        hinge.append(h)
        pid.append(np.full(len(h), p, np.int64))
    if not ca:
        z = np.zeros(0, np.int64)
        return z, z, np.zeros((0, 3), np.int64), z
    return np.concatenate(ca), np.concatenate(cb), np.concatenate(hinge), np.concatenate(pid)


#: Candidate slides checked at a time (bounds the memory of the edge build).
CANDIDATES = 1 << 20


def one_finger_edges(graph, sp, checker, progress=None):
    """Every valid one-finger slide edge of ``graph`` on the paths ``sp``.

    Paths are taken in groups of about :data:`CANDIDATES` candidates, checked, and only
    the valid edges kept (three int32 each), so the memory is the graph's and the edges'.
    ``progress(done, total)`` follows the paths checked.

    Returns
    -------
    SlideEdges
    """
    index = _contact_hinges(graph.grasps, graph.n_points)
    start, _, _ = index
    d, e = sp.pairs[:, 0], sp.pairs[:, 1]
    # a path's candidates are at most the grasps at its sparser end
    size = np.minimum(np.diff(start)[d], np.diff(start)[e]) if len(sp.pairs) else np.zeros(0)
    out_a, out_b, out_p, total = [], [], [], 0
    lo = 0
    while lo < len(sp.pairs):
        hi = lo + 1
        acc = size[lo]
        while hi < len(sp.pairs) and acc + size[hi] <= CANDIDATES:
            acc += size[hi]
            hi += 1
        ca, cb, hinge, pid = one_finger_candidates(graph, sp, range(lo, hi), index)
        total += len(pid)
        ok = checker.one_finger(hinge, pid)
        out_a.append(ca[ok].astype(np.int32))
        out_b.append(cb[ok].astype(np.int32))
        out_p.append(pid[ok].astype(np.int32))
        lo = hi
        if progress is not None:
            progress(lo, len(sp.pairs))
    cat = (lambda x: np.concatenate(x) if x else np.zeros(0, np.int32))
    return SlideEdges(cat(out_a), cat(out_b), cat(out_p), total, len(graph.grasps))


#: The slide columns of the ``stats`` table (null when slides are off or rejected).
STATS = [
    ("slides_status", "string"), ("slides_reason", "string"),
    ("slide_neighbours", "int64"), ("slide_radius", "float64"), ("slide_step", "float64"),
    ("slide_paths", "int64"), ("slide_paths_along_edge", "int64"), ("slide_states", "int64"),
    ("slide1_candidates", "int64"), ("slide1_edges", "int64"), ("slide1_tests", "int64"),
    ("slide1_undecided", "int64"), ("slide1_held", "int64"),
    ("slide1_states_held", "int64"), ("slide_regions", "int64"),
    ("slide_largest_region", "int64"), ("slide_components", "int64"),
    ("slide_merged_components", "int64"),
]


def build(graph, surface, normals, cfg, friction, center, scale, spare_finger=True,
          progress=None):
    """Slide paths, checker and one-finger slide edges of a graph, with their statistics.

    ``cfg`` is the ``slides`` config section (``neighbours``, ``radius``, ``step``);
    ``progress`` as :func:`one_finger_edges`'s.

    Returns
    -------
    sp : SlidePaths
    edges : SlideEdges
    stats : dict
        The :data:`STATS` columns, and the times of the ``paths`` and the ``edges``
        (``paths_seconds``, ``edges_seconds``: not columns; the ``timings`` table's).
    """
    import time

    from .checks import Checker
    from .paths import SlidePaths

    t0 = time.perf_counter()
    sp = SlidePaths.build(surface, normals, cfg["neighbours"], cfg["radius"], cfg["step"],
                          friction, center, scale)
    checker = Checker(sp)
    t1 = time.perf_counter()
    e = one_finger_edges(graph, sp, checker, progress)
    comps = components_with(graph, e) if spare_finger else e.region
    n_comp = int(comps.max()) + 1 if len(comps) else 0
    n_reg = int(e.region.max()) + 1 if len(e.region) else 0
    stats = {
        "slides_status": "ok", "slides_reason": None,
        "slide_neighbours": int(cfg["neighbours"]), "slide_radius": float(cfg["radius"]),
        "slide_step": float(cfg["step"]),
        "slide_paths": len(sp), "slide_paths_along_edge": int(sp.along_edge),
        "slide_states": int(len(sp.pos)),
        "slide1_candidates": e.candidates, "slide1_edges": len(e),
        "slide1_tests": checker.tests, "slide1_undecided": checker.undecided,
        "slide1_held": checker.held, "slide1_states_held": checker.states_held,
        "slide_regions": n_reg,
        "slide_largest_region": int(np.bincount(e.region).max()) if n_reg else 0,
        "slide_components": n_comp,
        "slide_merged_components": (int(graph.component.max()) + 1 - n_comp
                                    if spare_finger and len(comps) else 0),
        "paths_seconds": t1 - t0, "edges_seconds": time.perf_counter() - t1,
    }
    return sp, e, stats


def components_with(graph, e):
    """Components under switches and one-finger slides together.

    A one-finger slide keeps a hinge, so it joins two grasps a switch joins too: with a
    spare finger these are the switch components (computed, not assumed).
    """
    from ...kernels import enumerate as _enumerate

    gr = graph.groups
    k = len(graph.grasps)
    if k == 0:
        return np.zeros(0, np.int32)
    root = _enumerate.union_find_components(gr.members, gr.starts, k)
    return regions(e.a, e.b, k, parent=root)
