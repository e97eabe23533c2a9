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

from .. import constants
from ..grasp import contact
from .hinges import HingeGroups, hinge_counts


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


def enumerate_grasps(wrenches, d, block=1 << 22, parallel=True, progress=None, span=None,
                     cache=constants.CERT_CACHE):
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
    cache : int
        Separating directions kept per head: a subset that one of them proves not
        force closure (exactly what the LP's early stop proves) needs no LP. 0 runs
        the LP on every subset the force condition does not prune (the reference the
        tests compare with).

    Returns
    -------
    grasps : (k, d) int32
        FC subsets, ascending ids, rows in lexicographic order.
    depth : (k,) float64
        LP depth of each.
    fc_tests : int
        Exact LP tests run (subsets rejected without one, by the force condition or a
        kept separating direction, excluded).
    """
    import numba

    from ..grasp import closure
    from ..kernels import call_literal, closure as _kernel, enumerate as _enumerate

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

    rows = _Rows(d)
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
                         status, depth, constants.DEPTH_TOL, int(cache), Wt.shape[1],
                         Wt.shape[2], d, literal=3)
            for pos in np.flatnonzero(status < 0):  # undecided by the kernel: exact LP
                g = _unrank(hd[h0:h1], offsets[h0:h1 + 1], n, int(pos) + base)
                fc, t = closure.fc_reference(contact.grasp_wrenches(wrenches, g))
                status[pos] = 1 if fc else 0
                depth[pos] = t if fc else 0.0
            pruned += int((status >= 2).sum())
            kfc = int((status == 1).sum())
            g = np.empty((kfc, d), np.int32)
            t = np.empty(kfc)
            _enumerate.compact_heads(hd[h0:h1], offsets[h0:h1 + 1], n, status, depth, g, t)
            rows.append(g, t)
            h0 = h1
            if progress is not None:
                progress(int(offsets[h1] - offsets[first]), total)
    finally:
        numba.set_num_threads(old_threads)
    grasps, depth = rows.join()
    return grasps, depth, total - pruned


class _Rows:
    """FC rows gathered in chunks of :attr:`CHUNK` rows, joined once at the end.

    A chunk (128 MB of grasps, 64 MB of depths) is above the allocator's mmap threshold,
    so each one goes back to the system as soon as it is copied into the result: the
    peak is the result and one chunk, where a list of the kernel's small blocks (kept
    by the allocator once freed) peaked at twice the result (3.5 GB for the 72 M grasps
    of 300 contacts).
    """

    CHUNK = 1 << 23

    def __init__(self, d):
        self.d = d
        self.chunks = []  # (grasps, depth, rows used)
        self.k = 0

    def append(self, g, t):
        at = 0
        while at < len(g):
            if not self.chunks or self.chunks[-1][2] == self.CHUNK:
                self.chunks.append([np.empty((self.CHUNK, self.d), np.int32),
                                    np.empty(self.CHUNK), 0])
            cg, ct, used = self.chunks[-1]
            m = min(len(g) - at, self.CHUNK - used)
            cg[used:used + m] = g[at:at + m]
            ct[used:used + m] = t[at:at + m]
            self.chunks[-1][2] = used + m
            at += m
        self.k += len(g)

    def join(self):
        grasps = np.empty((self.k, self.d), np.int32)
        depth = np.empty(self.k)
        at = 0
        while self.chunks:
            cg, ct, used = self.chunks.pop(0)
            grasps[at:at + used] = cg[:used]
            depth[at:at + used] = ct[:used]
            at += used
            del cg, ct
        return grasps, depth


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


def fc_share(wrenches, d, samples=400, seed=0):
    """The share of force-closure d-subsets, estimated from ``samples`` random ones decided
    by the exact test (HiGHS, no compiled kernel: about 0.2 s). What the graph's job will
    hold is ``C(n, d)`` times it (:func:`regrasp.pipeline.jobs.grasps_bound`).

    Returns
    -------
    share : float
    samples : int
        Subsets tested (0 when there are fewer than d contacts).
    """
    from ..grasp import closure

    n = len(wrenches)
    if n < d:
        return 0.0, 0
    rng = np.random.default_rng(seed)
    subsets = np.sort(np.array([rng.choice(n, d, replace=False) for _ in range(samples)]),
                      axis=1)
    fc, _ = closure.fc_reference_batch(wrenches, subsets)
    return float(fc.mean()), int(samples)


def _lex_sorted(grasps):
    from ..kernels import enumerate as _enumerate

    return _enumerate.lex_sorted(grasps)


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
        Built when first asked for (the search's neighbours); the components and the
        statistics come from :class:`HingeCounts`.
    params : dict
    fc_tests : int
        Exact LP tests run.
    pruned : int
        Subsets rejected without an LP (the force condition, or a separating
        direction kept from an earlier subset of the same head).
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
        #: each grasp's critical friction (:func:`regrasp.discrete.friction.mu_min`), when computed
        self.mu_min = None
        self._keys = self._groups = self._counts = None
        if len(self.grasps) > 1 and not _lex_sorted(self.grasps):
            order = np.argsort(self.keys)
            self.grasps, self.score, self._keys = (self.grasps[order], self.score[order],
                                                   self._keys[order])
            if component is not None:
                component = np.asarray(component)[order]
        if component is None:
            self._counts = hinge_counts(self.grasps, self.n_points)
            component = self._counts.labels
        self.component = np.asarray(component, dtype=np.int32)

    @property
    def keys(self):
        """:func:`grasp_keys` of the rows (ascending), computed once."""
        if self._keys is None:
            self._keys = grasp_keys(self.grasps, self.n_points)
        return self._keys

    @property
    def groups(self):
        """The :class:`HingeGroups` (the search's neighbours), built once when asked for."""
        if self._groups is None:
            self._groups = HingeGroups(self.grasps, self.n_points)
        return self._groups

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

    def __len__(self):
        return len(self.grasps)

    def score_order(self):
        """Rows by descending score (ties: ascending row), computed once."""
        if getattr(self, "_score_order", None) is None:
            self._score_order = np.lexsort((np.arange(len(self.score)), -self.score))
        return self._score_order

    def mu_order(self):
        """Rows by ascending ``mu_min`` (stable), computed once per ``mu_min`` array (it
        may be set again)."""
        kept = getattr(self, "_mu_order", None)
        if kept is None or kept[0] is not self.mu_min:
            kept = self._mu_order = (self.mu_min, np.argsort(self.mu_min, kind="stable"))
        return kept[1]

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
        keys = self.keys
        i = int(np.searchsorted(keys, key))
        if i < len(keys) and keys[i] == key:
            return i
        return -1

    def stats(self):
        """One row of statistics (docs/design.md §8), as a dict."""
        if self._counts is None:  # components given (read from a table)
            self._counts = hinge_counts(self.grasps, self.n_points)
        return stats_row(self.n_points, self._counts, self.fc_tests, self.pruned, self.params)


def stats_row(n_points, counts, fc_tests, pruned, params):
    """The statistics of :meth:`SwitchingGraph.stats` from a finished :class:`HingeCounts`
    (no time: that is :attr:`SwitchingGraph.seconds`, and the ``timings`` table's)."""
    row = {"n_points": int(n_points), "n_grasps": counts.k}
    row.update(counts.stats())
    row.update({"fc_tests": int(fc_tests), "pruned": int(pruned)})
    row.update(params)
    return row
