"""Compiled candidate moves of the slide search (private; see :mod:`regrasp.discrete.slides.plans`).

A grasp is looked up by its integer key (:func:`regrasp.discrete.switching.grasp_keys` of its
sorted contacts) in the graph's sorted keys, a one-finger slide edge by the key
``a k + b`` in the sorted keys of both directions. Nothing here allocates per grasp of
the graph.
"""

import numpy as np

from . import njit


@njit(nogil=True)
def _find(keys, key):
    """Index of ``key`` in the sorted ``keys``, -1 when absent."""
    i = np.searchsorted(keys, key)
    if i < keys.shape[0] and keys[i] == key:
        return i
    return -1


@njit(nogil=True)
def _row(keys, n, a, b, c, d):
    """Graph row of the grasp ``{a, b, c, d}`` (any order), -1 when it is not FC."""
    v = np.empty(4, np.int64)
    v[0], v[1], v[2], v[3] = a, b, c, d
    v.sort()
    return _find(keys, ((v[0] * n + v[1]) * n + v[2]) * n + v[3])


@njit(nogil=True)
def _joined(edge_keys, k, a, b):
    """Whether grasp rows ``a`` and ``b`` share a one-finger slide edge."""
    return edge_keys.shape[0] > 0 and _find(edge_keys, a * k + b) >= 0


@njit()
def two_finger_moves(g, row, nbr_start, nbr_other, nbr_path, keys, n, edge_keys, k):
    """Candidate two-finger slides from grasp ``row`` (contacts ``g``, 4 of them).

    Every pair of slide paths at two different fingers whose ends make an FC grasp,
    in the order finger, path, second finger, path; a pair that two one-finger slide
    edges make (either finger first) is left out.

    Returns
    -------
    rows : (c,) int64
        Graph rows reached.
    moves : (c, 2, 3) int64
        ``(from contact, to contact, path)`` of the two moving fingers.
    """
    d = g.shape[0]
    cap = 0
    for fi in range(d):
        for fj in range(fi + 1, d):
            cap += (nbr_start[g[fi] + 1] - nbr_start[g[fi]]) * (
                nbr_start[g[fj] + 1] - nbr_start[g[fj]])
    rows = np.empty(cap, np.int64)
    moves = np.empty((cap, 2, 3), np.int64)
    rest = np.empty(2, np.int64)
    m = 0
    for fi in range(d):
        for x in range(nbr_start[g[fi]], nbr_start[g[fi] + 1]):
            e = nbr_other[x]
            if (g == e).any():
                continue
            for fj in range(fi + 1, d):
                q = 0
                for r in range(d):
                    if r != fi and r != fj:
                        rest[q] = g[r]
                        q += 1
                for y in range(nbr_start[g[fj]], nbr_start[g[fj] + 1]):
                    f = nbr_other[y]
                    if f == e or (g == f).any():
                        continue
                    to = _row(keys, n, rest[0], rest[1], e, f)
                    if to < 0:
                        continue
                    # the same slide as one finger after the other: nothing new
                    mid = _row(keys, n, rest[0], rest[1], e, g[fj])
                    if mid >= 0 and _joined(edge_keys, k, row, mid) and _joined(
                            edge_keys, k, mid, to):
                        continue
                    mid = _row(keys, n, rest[0], rest[1], f, g[fi])
                    if mid >= 0 and _joined(edge_keys, k, row, mid) and _joined(
                            edge_keys, k, mid, to):
                        continue
                    rows[m] = to
                    moves[m, 0, 0], moves[m, 0, 1], moves[m, 0, 2] = g[fi], e, nbr_path[x]
                    moves[m, 1, 0], moves[m, 1, 1], moves[m, 1, 2] = g[fj], f, nbr_path[y]
                    m += 1
    return rows[:m], moves[:m]
