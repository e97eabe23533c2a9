"""Compiled enumeration of force-closure d-subsets (private; see switching).

The d-subsets of ``n`` contacts are enumerated in lexicographic order as a
*head* (the first ``d - 2`` ids) followed by a *tail* pair ``k < l``. Heads
are processed in parallel; each head owns a contiguous slice of the output,
``C(n - 1 - head[-1], 2)`` entries long.
"""

import numba as nb
import numpy as np
from numba import literally

from .closure import solve_grasp
from . import njit


@njit(nogil=True)
def _head_range(Wt, S, heads, offsets, h0, h1, status, depth, tol_depth, base, D, M, DG):
    n = Wt.shape[0]
    dh = DG - 2
    N = DG * M
    X = np.empty((D, N))
    mc = np.empty(D + 1)
    c = np.empty(D + 1)
    y = np.empty(D + 1)
    d = np.empty(D + 1)
    tmp = np.empty(D)
    pc = np.empty(D)
    r = np.empty(N)
    s = np.empty(N)
    active = np.empty(D, dtype=np.int64)
    isact = np.empty(N, dtype=np.bool_)
    Q = np.empty((D, D))
    B = np.empty((D, D))
    g = np.empty(DG, dtype=np.int64)
    for h in range(h0, h1):
        for a in range(dh):
            g[a] = heads[h, a]
        pos = offsets[h] - base
        last = heads[h, dh - 1]
        for k in range(last + 1, n):
            g[dh] = k
            for l in range(k + 1, n):
                g[dh + 1] = l
                st, t = solve_grasp(Wt, S, g, D, M, DG, tol_depth, X, mc, c, y, r, s, d,
                                    tmp, pc, active, isact, Q, B)
                status[pos] = st
                depth[pos] = t
                pos += 1


@njit(parallel=True)
def decide_heads(Wt, S, heads, offsets, base, status, depth, tol_depth, D, M, DG):
    """Decide every subset whose head is in ``heads``.

    The subsets of head ``h`` go to ``status[offsets[h] - base:]``; heads may
    come in any order (shuffled, so that the static split of the parallel
    loop gives both threads the same work).
    """
    literally(D)
    literally(M)
    literally(DG)
    nh = heads.shape[0]
    for h in nb.prange(nh):
        _head_range(Wt, S, heads, offsets, h, h + 1, status, depth, tol_depth, base, D, M, DG)


@njit()
def compact_heads(heads, offsets, n, status, depth, out, out_depth):
    """Write the subsets with status 1, in order; returns how many."""
    dh = heads.shape[1]
    base = offsets[0]
    cnt = 0
    for h in range(heads.shape[0]):
        pos = offsets[h] - base
        last = heads[h, dh - 1]
        for k in range(last + 1, n):
            for l in range(k + 1, n):
                if status[pos] == 1:
                    for a in range(dh):
                        out[cnt, a] = heads[h, a]
                    out[cnt, dh] = k
                    out[cnt, dh + 1] = l
                    out_depth[cnt] = depth[pos]
                    cnt += 1
                pos += 1
    return cnt


@njit(nogil=True)
def find(parent, a):
    """Root of ``a`` in a union-find forest, halving the path on the way."""
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@njit()
def union_find_components(members, starts, k):
    """Components of grasps joined through shared hinges.

    Parameters
    ----------
    members : (total,) int32
        Grasp ids grouped by hinge.
    starts : (groups + 1,) int64
        Group boundaries in ``members``.
    k : int
        Number of grasps.

    Returns
    -------
    root : (k,) int64
        A representative grasp of each grasp's component (its smallest id).
    """
    parent = np.arange(k)
    for h in range(starts.shape[0] - 1):
        a = members[starts[h]]
        for p in range(starts[h] + 1, starts[h + 1]):
            ra = find(parent, a)
            rb = find(parent, members[p])
            if ra < rb:
                parent[rb] = ra
            elif rb < ra:
                parent[ra] = rb
    for i in range(k):
        parent[i] = find(parent, i)
    return parent


@njit()
def join_edges(parent, a, b):
    """Join the edges ``(a[i], b[i])`` into the union-find ``parent``, then point every
    element at its root (the smallest id of its component). Returns ``parent``."""
    for i in range(a.shape[0]):
        ra = find(parent, a[i])
        rb = find(parent, b[i])
        if ra < rb:
            parent[rb] = ra
        elif rb < ra:
            parent[ra] = rb
    for i in range(parent.shape[0]):
        parent[i] = find(parent, i)
    return parent
