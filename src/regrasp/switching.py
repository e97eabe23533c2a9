"""The discrete switching graph of a contact set.

- Node: a force-closure d-subset of the contacts (d = 4 in 3D, 3 in 2D).
- Hinge: a (d-1)-subset ``h``; ``K(h)`` is the set of contacts ``p`` such that
  ``h + {p}`` is FC. All nodes through one hinge form a clique (one finger
  switch: place the spare on the new contact, lift the old one).
- Edges are never materialised: ``|E| = sum_h C(|K(h)|, 2)`` and connected
  components come from a union-find over the hinge groups.

Memory is planned: grasps are an ``(k, d) int32`` array sorted
lexicographically, hinges an ``(k * d,)`` grouping of grasp ids.
"""

import math
import time

import numpy as np

from . import constants, contact


def heads(n, d):
    """Enumeration heads: the first ``d - 2`` ids of every d-subset.

    Parameters
    ----------
    n : int
        Contacts.
    d : int
        Subset size (3 or 4).

    Returns
    -------
    heads : (H, d - 2) int64
        Lexicographic.
    counts : (H,) int64
        Subsets per head, ``C(n - 1 - head[-1], 2)``.
    """
    if d == 3:
        h = np.arange(n, dtype=np.int64)[:, None]
    elif d == 4:
        i, j = np.triu_indices(n, k=1)
        h = np.column_stack([i, j]).astype(np.int64)
    else:
        raise ValueError(f"subset size must be 3 or 4, got {d}")
    rest = n - 1 - h[:, -1]
    return np.ascontiguousarray(h), rest * (rest - 1) // 2


def shard_spans(n, d, shards):
    """Rank ranges ``[lo, hi)`` of ``shards`` nearly equal parts of the ``C(n, d)`` subsets.

    The cuts are at equal shares of the ranks; :func:`enumerate_grasps` with ``span``
    decides the heads that start in the range, so the parts together are every subset
    once, in rank order.
    """
    shards = int(shards)
    if shards < 1:
        raise ValueError(f"shards must be >= 1, got {shards}")
    total = math.comb(int(n), d)
    cuts = [total * i // shards for i in range(shards + 1)]
    return list(zip(cuts[:-1], cuts[1:]))


def enumerate_grasps(wrenches, d, block=1 << 22, parallel=True, progress=None, span=None):
    """Every force-closure d-subset of a contact set, decided exactly.

    Parameters
    ----------
    wrenches : (n, m, D) float
        Primitive wrenches (:func:`contact.primitive_wrenches`).
    d : int
        Fingers per grasp.
    block : int
        Subsets decided per parallel batch (bounds memory: 9 bytes each).
    parallel : bool
    progress : callable, optional
        ``progress(done, total)`` after every block (subsets decided so far, of all).
    span : (lo, hi), optional
        Only the heads whose first subset's rank is in ``[lo, hi)`` (a shard of
        :func:`shard_spans`): their subsets, in rank order.

    Returns
    -------
    grasps : (k, d) int32
        FC subsets, ascending ids, rows in lexicographic order.
    depth : (k,) float64
        LP depth of each.
    fc_tests : int
        Exact LP tests run (subsets pruned by the force condition excluded).
    """
    import numba

    from . import closure
    from .kernels import call_literal, closure as _kernel, enumerate as _enumerate

    wrenches = np.ascontiguousarray(wrenches, dtype=np.float64)
    n = len(wrenches)
    if n < d:
        return np.zeros((0, d), np.int32), np.zeros(0), 0
    Wt, S = _kernel.layout(wrenches)
    hd, counts = heads(n, d)
    keep = counts > 0
    hd, counts = hd[keep], counts[keep]
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    first, last = 0, len(hd)
    if span is not None:  # the heads that start in the rank range
        first, last = (int(np.searchsorted(offsets[:-1], x, side="left")) for x in span)
    total = int(offsets[last] - offsets[first])
    rng = np.random.default_rng(0)

    out_g, out_t = [], []
    pruned = 0
    threads = numba.get_num_threads() if parallel else 1
    old_threads = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        h0 = first
        while h0 < last:
            h1 = int(np.searchsorted(offsets, offsets[h0] + block, side="right")) - 1
            h1 = max(h1, h0 + 1)
            h1 = min(h1, last)
            base = int(offsets[h0])
            size = int(offsets[h1] - base)
            status = np.empty(size, np.int8)
            depth = np.empty(size)
            perm = rng.permutation(h1 - h0) + h0
            call_literal(_enumerate.decide_heads, Wt, S, hd[perm], offsets[perm], base,
                         status, depth, constants.DEPTH_TOL, Wt.shape[1], Wt.shape[2], d,
                         literal=3)
            for pos in np.flatnonzero(status < 0):  # undecided by the kernel: exact LP
                g = _unrank(hd[h0:h1], offsets[h0:h1 + 1], n, int(pos) + base)
                fc, t = closure.fc_reference(contact.grasp_wrenches(wrenches, g))
                status[pos] = 1 if fc else 0
                depth[pos] = t if fc else 0.0
            pruned += int((status == 2).sum())
            kfc = int((status == 1).sum())
            g = np.empty((kfc, d), np.int32)
            t = np.empty(kfc)
            _enumerate.compact_heads(hd[h0:h1], offsets[h0:h1 + 1], n, status, depth, g, t)
            out_g.append(g)
            out_t.append(t)
            h0 = h1
            if progress is not None:
                progress(int(offsets[h1] - offsets[first]), total)
    finally:
        numba.set_num_threads(old_threads)
    if not out_g:
        return np.zeros((0, d), np.int32), np.zeros(0), 0
    return np.concatenate(out_g), np.concatenate(out_t), total - pruned


def _unrank(hd, offsets, n, pos):
    """The subset at flat position ``pos`` of an enumeration block."""
    h = int(np.searchsorted(offsets, pos, side="right")) - 1
    rest = pos - int(offsets[h])
    last = int(hd[h, -1])
    for k in range(last + 1, n):
        row = n - 1 - k
        if rest < row:
            return np.r_[hd[h], k, k + 1 + rest].astype(np.int64)
        rest -= row
    raise IndexError(pos)


def hinge_keys(grasps, n):
    """Integer keys of the d hinges of every grasp.

    Parameters
    ----------
    grasps : (k, d) int
        Ascending ids.
    n : int
        Contacts.

    Returns
    -------
    (k, d) int32 or int64
        Column ``r`` encodes the grasp without its ``r``-th contact; int32
        whenever ``n ** (d - 1)`` fits (half the memory, faster sorting).
    """
    g = np.asarray(grasps)
    k, d = g.shape
    dtype = np.int32 if n ** (d - 1) < 2 ** 31 else np.int64
    g = g.astype(dtype, copy=False)
    keys = np.zeros((k, d), dtype)
    for r in range(d):
        key = keys[:, r]
        for c in range(d):
            if c != r:
                key *= n
                key += g[:, c]
    return keys


def grasp_keys(grasps, n):
    """Integer key of each grasp (lexicographic rank order preserved).

    Parameters
    ----------
    grasps : (k, d) int
    n : int

    Returns
    -------
    (k,) int64
    """
    g = np.asarray(grasps, dtype=np.int64)
    key = np.zeros(len(g), np.int64)
    for c in range(g.shape[1]):
        key = key * n + g[:, c]
    return key


class HingeGroups:
    """Grasps grouped by hinge, as CSR arrays.

    Attributes
    ----------
    starts : (H + 1,) int64
        Group ``h`` is ``members[starts[h]:starts[h + 1]]``.
    members : (k * d,) int32
        Grasp ids, grouped by hinge (ascending within a group).
    hinge_of : (k, d) int32
        Group of the hinge of grasp ``i`` without its ``r``-th contact.
    sizes : (H,) int64
        ``|K(h)|`` of every hinge that has at least one FC completion.
    """

    def __init__(self, grasps, n):
        grasps = np.asarray(grasps)
        k, d = grasps.shape
        # memory is planned: about 4 + 8 + 4 + 4 bytes per (grasp, finger) at
        # the peak, temporaries freed as soon as they are used
        keys = hinge_keys(grasps, n).ravel()
        order = np.argsort(keys, kind="stable")
        keys = keys[order]  # sorted keys
        new = np.empty(len(keys), bool)
        new[:1] = True
        np.not_equal(keys[1:], keys[:-1], out=new[1:])
        del keys
        self.starts = np.append(np.flatnonzero(new), len(new)).astype(np.int64)
        group = np.cumsum(new, dtype=np.int32)
        group -= 1
        del new
        hinge_of = np.empty(k * d, np.int32)
        hinge_of[order] = group
        del group
        self.hinge_of = hinge_of.reshape(k, d)
        order //= d
        self.members = order.astype(np.int32)
        del order
        self.sizes = np.diff(self.starts)

    def n_edges(self):
        """Edges of the switching graph: ``sum_h C(|K(h)|, 2)``."""
        s = self.sizes
        return int((s * (s - 1) // 2).sum())

    def degrees(self):
        """Degree of every grasp: ``sum over its hinges of (|K(h)| - 1)``.

        Returns
        -------
        (k,) int64
        """
        return (self.sizes[self.hinge_of] - 1).sum(axis=1)

    def neighbours(self, i):
        """Neighbours of grasp ``i`` and the finger position each one releases.

        Returns
        -------
        nbrs : (deg,) int32
        released : (deg,) int8
            Position in grasp ``i`` of the contact that is lifted.
        """
        out, rel = [], []
        for r, h in enumerate(self.hinge_of[i]):
            mem = self.members[self.starts[h]:self.starts[h + 1]]
            mem = mem[mem != i]
            out.append(mem)
            rel.append(np.full(len(mem), r, np.int8))
        return np.concatenate(out), np.concatenate(rel)


def components(groups, k):
    """Connected components of the switching graph.

    Parameters
    ----------
    groups : HingeGroups
    k : int
        Grasps.

    Returns
    -------
    labels : (k,) int32
        Component of every grasp; 0 is the largest, ties broken by the
        smallest grasp id.
    sizes : (C,) int64
        Grasps per component, descending.
    """
    from .kernels import enumerate as _enumerate

    if k == 0:
        return np.zeros(0, np.int32), np.zeros(0, np.int64)
    root = _enumerate.union_find_components(groups.members, groups.starts, k)
    return rank_roots(root)


def rank_roots(root):
    """Component labels from union-find roots: 0 the largest, ties by the smallest member.

    Returns
    -------
    labels : (k,) int32
    sizes : (C,) int64
        Members per component, descending.
    """
    uniq, first, inv, counts = np.unique(root, return_index=True, return_inverse=True,
                                         return_counts=True)
    order = np.lexsort((first, -counts))
    rank = np.empty(len(uniq), np.int64)
    rank[order] = np.arange(len(uniq))
    return rank[inv].astype(np.int32), counts[order].astype(np.int64)


def graph_wrenches(points, normals, mu=constants.MU, cone_edges=constants.CONE_EDGES,
                   margin=constants.MARGIN, center=None, radius=None):
    """The primitive wrenches a graph is enumerated over, its fingers and its ``params``.

    Raises ValueError for bad contacts or fewer contacts than fingers.
    """
    points, normals = contact.check_contacts(points, normals)
    dim = points.shape[1]
    d = contact.fingers(dim)
    if len(points) < d:
        raise ValueError(f"a {dim}D grasp needs {d} contacts, got {len(points)}")
    w = contact.primitive_wrenches(points, normals, mu=mu, edges=cone_edges, margin=margin,
                                   center=center, radius=radius)
    params = {"dim": dim, "mu": float(mu), "cone_edges": int(cone_edges) if dim == 3 else 2,
              "margin": float(margin)}
    return w, d, params


class SwitchingGraph:
    """The discrete switching graph of a contact set (thin layer over arrays).

    Attributes
    ----------
    n_points : int
    dim : int
        2 or 3.
    grasps : (k, d) int32
        FC grasps, ascending ids, lexicographic rows.
    score : (k,) float64
        LP depth of each grasp.
    component : (k,) int32
    groups : HingeGroups
    params : dict
    fc_tests : int
        Exact LP tests run.
    pruned : int
        Subsets rejected by the cheap force condition (no LP).
    seconds : float
    """

    def __init__(self, n_points, grasps, score, params=None, fc_tests=0, seconds=0.0,
                 component=None, pruned=0):
        self.n_points = int(n_points)
        self.grasps = np.ascontiguousarray(grasps, dtype=np.int32)
        if self.grasps.ndim != 2 or self.grasps.shape[1] not in (3, 4):
            raise ValueError(f"grasps must be (k, 3) or (k, 4), got {self.grasps.shape}")
        self.d = self.grasps.shape[1]
        self.dim = 3 if self.d == 4 else 2
        self.score = np.asarray(score, dtype=np.float64)
        self.params = dict(params or {})
        self.fc_tests = int(fc_tests)
        self.pruned = int(pruned)
        self.seconds = float(seconds)
        self._keys = grasp_keys(self.grasps, self.n_points)
        if len(self._keys) > 1 and not (np.diff(self._keys) > 0).all():
            order = np.argsort(self._keys)
            self.grasps, self.score, self._keys = (self.grasps[order], self.score[order],
                                                   self._keys[order])
            if component is not None:
                component = np.asarray(component)[order]
        self.groups = HingeGroups(self.grasps, self.n_points)
        if component is None:
            component, _ = components(self.groups, len(self.grasps))
        self.component = np.asarray(component, dtype=np.int32)

    @classmethod
    def from_contacts(cls, points, normals, mu=constants.MU, cone_edges=constants.CONE_EDGES,
                      margin=constants.MARGIN, center=None, radius=None, parallel=True,
                      progress=None):
        """Build the graph of a contact set.

        Parameters
        ----------
        points : (n, dim) float
        normals : (n, dim) float
            Inward normals.
        mu, cone_edges, margin, center, radius
            See :func:`contact.primitive_wrenches`.
        progress : callable, optional
            See :func:`enumerate_grasps`.

        Returns
        -------
        SwitchingGraph
        """
        t0 = time.perf_counter()
        w, d, params = graph_wrenches(points, normals, mu, cone_edges, margin, center, radius)
        grasps, depth, tests = enumerate_grasps(w, d, parallel=parallel, progress=progress)
        g = cls(len(w), grasps, depth, params=params, fc_tests=tests,
                pruned=math.comb(len(w), d) - tests)
        g.seconds = time.perf_counter() - t0
        return g

    @classmethod
    def from_shards(cls, n_points, grasps, depth, params, fc_tests, seconds=0.0):
        """The graph of shards' grasps (:func:`shard_spans`), concatenated in shard order:
        the same rows as :meth:`from_contacts`, whose hinge groups and components are
        built once over all of them."""
        d = np.asarray(grasps).shape[1]
        return cls(n_points, grasps, depth, params=params, fc_tests=fc_tests,
                   pruned=math.comb(int(n_points), d) - int(fc_tests), seconds=seconds)

    def __len__(self):
        return len(self.grasps)

    def score_order(self):
        """Rows by descending score (ties: ascending row), computed once."""
        if getattr(self, "_score_order", None) is None:
            self._score_order = np.lexsort((np.arange(len(self.score)), -self.score))
        return self._score_order

    def index(self, grasp):
        """Row of a grasp (any order of ids), or -1 when it is not FC.

        Parameters
        ----------
        grasp : (d,) int

        Returns
        -------
        int
        """
        g = np.sort(np.asarray(grasp, dtype=np.int64))
        if g.shape != (self.d,):
            raise ValueError(f"a grasp has {self.d} contacts, got {len(g)}")
        if g.min() < 0 or g.max() >= self.n_points:
            raise ValueError(f"contact ids must be in [0, {self.n_points}), got {g.tolist()}")
        if len(np.unique(g)) != self.d:
            raise ValueError(f"a grasp needs {self.d} distinct contacts, got {g.tolist()}")
        key = grasp_keys(g[None], self.n_points)[0]
        i = int(np.searchsorted(self._keys, key))
        if i < len(self._keys) and self._keys[i] == key:
            return i
        return -1

    def stats(self):
        """One row of statistics (docs/design.md §8), as a dict."""
        deg = self.groups.degrees() if len(self.grasps) else np.zeros(1, np.int64)
        sizes = np.bincount(self.component) if len(self.grasps) else np.zeros(1, np.int64)
        row = {
            "n_points": self.n_points,
            "n_grasps": len(self.grasps),
            "n_edges": self.groups.n_edges(),
            "n_hinges": len(self.groups.sizes),
            "n_components": int(len(np.unique(self.component))),
            "largest_component": int(sizes.max()),
            "degree_min": int(deg.min()),
            "degree_median": float(np.median(deg)),
            "degree_mean": float(deg.mean()),
            "degree_max": int(deg.max()),
            "fc_tests": self.fc_tests,
            "pruned": self.pruned,
            "seconds": self.seconds,
        }
        for k, v in self.params.items():
            row[k] = v
        return row
