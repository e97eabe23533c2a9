"""Hinges of the discrete switching graph: what joins its grasps.

A hinge is a (d-1)-subset of contacts; every grasp through it is one switch from every other
(docs/design.md §6). Edges are never materialised:

- :class:`HingeCounts` indexes hinges densely (colex ranks) for the tables: components by a
  union-find, ``|E| = sum_h C(|K(h)|, 2)``, degrees; streamed over blocks of grasps.
- :class:`HingeGroups` sorts the hinge keys once into CSR groups, for the search's
  neighbours.
"""

import math

import numpy as np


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


class HingeCounts:
    """Hinge counts, components and degrees of a graph's grasps, fed in blocks of rows.

    The streamed counterpart of :class:`HingeGroups` for what the tables record: every
    hinge is a dense index (its colex rank in ``[0, C(n, d - 1))``), so nothing is
    sorted and the memory is 4 bytes per grasp (the union-find, then the labels) plus 8
    per possible hinge, whatever the number of blocks (a sharded graph's shards).

    Use: :meth:`add` every block in grasp order, :meth:`components` once, then
    :meth:`degrees` every block again (degrees need every hinge's final count), then
    :meth:`stats`.
    """

    def __init__(self, n, d, k):
        self.n, self.d, self.k = int(n), int(d), int(k)
        x = np.arange(self.n + 1, dtype=np.int64)
        self._comb = np.zeros((self.n + 1, d), np.int64)  # C(x, j)
        for j in range(d):
            self._comb[:, j] = [math.comb(int(v), j) for v in x]
        hinges = math.comb(self.n, d - 1)
        self.count = np.zeros(hinges, np.int32)
        self._first = np.full(hinges, -1, np.int32)
        self._parent = np.arange(self.k, dtype=np.int32)
        self._at = 0
        self._hist = np.zeros(d * self.n + 1, np.int64)
        self.labels = self.sizes = None

    def add(self, grasps):
        """Count the hinges of the next rows and join them with the grasps seen so far."""
        from ..kernels import enumerate as _enumerate

        g = np.ascontiguousarray(grasps, dtype=np.int32).reshape(-1, self.d)
        if self._at + len(g) > self.k:
            raise ValueError(f"more than the {self.k} grasps announced")
        _enumerate.join_hinges(g, self._at, self._comb, self.count, self._first, self._parent)
        self._at += len(g)

    def components(self):
        """Every grasp's component (0 the largest, ties by the smallest member) and the
        sizes, descending; the union-find becomes the labels, in place.

        Returns
        -------
        labels : (k,) int32
        sizes : (C,) int64
        """
        from ..kernels import enumerate as _enumerate

        if self._at != self.k:
            raise ValueError(f"{self._at} of {self.k} grasps were added")
        if self.labels is None:
            self._first = None
            self.sizes = _enumerate.label_components(self._parent)
            self.labels, self._parent = self._parent, None
        return self.labels, self.sizes

    def degrees(self, grasps):
        """Add the degrees of these rows (a second pass, after :meth:`components`)."""
        from ..kernels import enumerate as _enumerate

        g = np.ascontiguousarray(grasps, dtype=np.int32).reshape(-1, self.d)
        _enumerate.hinge_degrees(g, self._comb, self.count, self._hist)

    def stats(self):
        """``n_edges``, ``n_hinges``, ``n_components``, ``largest_component`` and the
        degree statistics of :meth:`SwitchingGraph.stats`."""
        c = self.count.astype(np.int64)
        hist = self._hist
        if hist.sum() != self.k:
            raise ValueError(f"degrees of {hist.sum()} of {self.k} grasps were added")
        row = {"n_edges": int((c * (c - 1) // 2).sum()), "n_hinges": int((c > 0).sum())}
        if self.k == 0:
            return dict(row, n_components=0, largest_component=0, degree_min=0,
                        degree_median=0.0, degree_mean=0.0, degree_max=0)
        values = np.flatnonzero(hist)
        cum = np.cumsum(hist)
        lo = int(np.searchsorted(cum, (self.k - 1) // 2, side="right"))
        hi = int(np.searchsorted(cum, self.k // 2, side="right"))
        return dict(row, n_components=int(len(self.sizes)),
                    largest_component=int(self.sizes[0]),
                    degree_min=int(values[0]), degree_median=(lo + hi) / 2,
                    degree_mean=float((hist * np.arange(len(hist))).sum() / self.k),
                    degree_max=int(values[-1]))


def hinge_counts(grasps, n):
    """:class:`HingeCounts` of one block holding every grasp, finished."""
    grasps = np.asarray(grasps)
    hc = HingeCounts(n, grasps.shape[1], len(grasps))
    hc.add(grasps)
    hc.components()
    hc.degrees(grasps)
    return hc
