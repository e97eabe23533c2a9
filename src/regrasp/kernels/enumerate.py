"""Compiled enumeration of force-closure d-subsets (private; see switching).

The d-subsets of ``n`` contacts are enumerated in lexicographic order as a
*head* (the first ``d - 2`` ids) followed by a *tail* pair ``k < l``. Heads
are processed in parallel; each head owns a contiguous slice of the output,
``C(n - 1 - head[-1], 2)`` entries long. Within a head, the directions that
separated earlier subsets reject most later ones without an LP
(:func:`_head_range`).
"""

import numba as nb
import numpy as np
from numba import literally

from .closure import solve_grasp
from . import njit


@njit(nogil=True, inline="always")
def _products(Wt, p, y, D, M, sm, mx):
    """``(sm, mx)`` updated with the sum and the max of ``w(p, e) . y`` over contact p's M
    primitive wrenches."""
    for e in range(M):
        v = 0.0
        for i in range(D):
            v += Wt[p, i, e] * y[i]
        sm += v
        mx = max(mx, v)
    return sm, mx


@njit(nogil=True, inline="always")
def _separates(sm, mx, N, ratio):
    """Whether a direction ``y`` whose products with a grasp's N primitive wrenches sum
    to ``sm``, at most ``mx``, proves the grasp not force closure, in the kernel's own
    terms (docs/design.md §5): with ``mean = sm / N < 0``, ``y / (mx - mean)`` is feasible
    for ``x_j . y <= 1`` and reaches ``-m . y >= thr``, the LP's early stop
    (``ratio = (1 - thr) / thr``). With ``mx <= mean`` it is a ray of the unbounded LP."""
    mean = sm / N
    return mean < 0.0 and mx <= -mean * ratio


@njit(nogil=True, inline="always")
def _to_front(Y, s3, m3, q, y, sm, mx, D):
    """Entries ``0..q-1`` of the cache move one down and ``(y, sm, mx)`` (a direction, its
    sum and max over the head's contacts) takes entry 0."""
    for a in range(q, 0, -1):
        for i in range(D):
            Y[a, i] = Y[a - 1, i]
        s3[a] = s3[a - 1]
        m3[a] = m3[a - 1]
    for i in range(D):
        Y[0, i] = y[i]
    s3[0] = sm
    m3[0] = mx


@njit(nogil=True)
def _head_range(Wt, S, heads, offsets, h0, h1, status, depth, tol_depth, base, D, M, DG, C):
    """Decide the subsets of heads ``h0:h1``.

    Every subset the kernel finds not force closure leaves a separating direction (the
    point where its LP stopped, the ray of an unbounded LP, or the mean force of a pruned
    one); the last C of a head are kept, most recently useful first, and a later subset
    of the head that one of them separates (:func:`_separates`, checked on its own
    wrenches) is rejected with no LP (status 3). Verdicts are the kernel's: a kept
    direction proves exactly what the LP's early stop proves. The cache starts empty at
    every head, so a subset's verdict does not depend on how heads are split over
    threads or shards.
    """
    n = Wt.shape[0]
    dh = DG - 2
    N = DG * M
    DF = 3 if D == 6 else D - 1
    ratio = N * tol_depth / (1.0 - N * tol_depth)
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
    Y = np.zeros((max(C, 1), D))  # kept directions, their sums and maxima over g[:dh+1]
    s3 = np.zeros(max(C, 1))
    m3 = np.zeros(max(C, 1))
    yc = np.empty(D)
    for h in range(h0, h1):
        for a in range(dh):
            g[a] = heads[h, a]
        pos = offsets[h] - base
        last = heads[h, dh - 1]
        nc = 0
        for k in range(last + 1, n):
            g[dh] = k
            for q in range(nc):  # the kept directions over the new first d - 1 contacts
                sm, mx = 0.0, -np.inf
                for a in range(dh + 1):
                    sm, mx = _products(Wt, g[a], Y[q], D, M, sm, mx)
                s3[q] = sm
                m3[q] = mx
            for l in range(k + 1, n):
                g[dh + 1] = l
                hit = -1
                for q in range(nc):
                    sm, mx = _products(Wt, l, Y[q], D, M, s3[q], m3[q])
                    if _separates(sm, mx, N, ratio):
                        hit = q
                        break
                if hit >= 0:
                    status[pos] = 3
                    depth[pos] = 0.0
                    pos += 1
                    if hit > 0:  # most recently useful first
                        for i in range(D):
                            yc[i] = Y[hit, i]
                        _to_front(Y, s3, m3, hit, yc, s3[hit], m3[hit], D)
                    continue
                st, t = solve_grasp(Wt, S, g, D, M, DG, tol_depth, X, mc, c, y, r, s, d,
                                    tmp, pc, active, isact, Q, B)
                status[pos] = st
                depth[pos] = t
                pos += 1
                if C == 0 or (st != 0 and st != 2):
                    continue
                for attempt in range(2):  # the stop point or the ray; the mean force
                    for i in range(D):
                        if st == 2:
                            yc[i] = -mc[i] if i < DF else 0.0
                        else:
                            yc[i] = y[i] if attempt == 0 else d[i]
                    sm, mx = 0.0, -np.inf
                    for a in range(dh + 1):
                        sm, mx = _products(Wt, g[a], yc, D, M, sm, mx)
                    sl, ml = _products(Wt, l, yc, D, M, sm, mx)
                    if _separates(sl, ml, N, ratio):  # kept; the oldest one goes
                        _to_front(Y, s3, m3, min(nc, C - 1), yc, sm, mx, D)
                        nc = min(nc + 1, C)
                        break
                    if st == 2:
                        break


@njit(parallel=True)
def decide_heads(Wt, S, heads, offsets, base, status, depth, tol_depth, cache, D, M, DG):
    """Decide every subset whose head is in ``heads``.

    The subsets of head ``h`` go to ``status[offsets[h] - base:]``; heads may
    come in any order (shuffled, so that the static split of the parallel
    loop gives both threads the same work). ``cache``: separating directions
    kept per head (:func:`_head_range`; 0 runs an LP for every subset the force
    condition does not prune).
    """
    literally(D)
    literally(M)
    literally(DG)
    nh = heads.shape[0]
    for h in nb.prange(nh):
        _head_range(Wt, S, heads, offsets, h, h + 1, status, depth, tol_depth, base, D, M, DG,
                    cache)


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


@njit(nogil=True, inline="always")
def _hinge_rank(grasps, i, skip, comb, d):
    """Colex rank of row i's hinge without its ``skip``-th contact: ``sum_j C(id_j, j + 1)``
    over the other ids, ascending (a dense index in ``[0, C(n, d - 1))``)."""
    r = 0
    j = 0
    for c in range(d):
        if c != skip:
            j += 1
            r += comb[grasps[i, c], j]
    return r


@njit()
def join_hinges(grasps, base, comb, count, first, parent):
    """Rows of ``grasps`` are grasps ``base, base + 1, ...`` of a graph: each of their
    hinges is counted (``count``, by colex rank), and each grasp is joined in the
    union-find ``parent`` with the first grasp seen at each of its hinges (``first``, -1
    when none yet). Roots are the smallest ids of their components."""
    k, d = grasps.shape
    for i in range(k):
        gi = base + i
        for skip in range(d):
            h = _hinge_rank(grasps, i, skip, comb, d)
            count[h] += 1
            f = first[h]
            if f < 0:
                first[h] = gi
                continue
            ra = find(parent, f)
            rb = find(parent, gi)
            if ra < rb:
                parent[rb] = ra
            elif rb < ra:
                parent[ra] = rb


@njit()
def label_components(parent):
    """In place, every grasp's component label from the union-find ``parent`` (roots the
    smallest ids): 0 the largest component, ties by the smallest member. Returns the
    sizes, descending."""
    k = parent.shape[0]
    size = np.zeros(k, np.int32)
    for i in range(k):  # parent[i] <= i, so parent[parent[i]] is already a root
        parent[i] = parent[parent[i]]
        size[parent[i]] += 1
    roots = np.flatnonzero(size)
    key = np.empty(roots.shape[0], np.int64)  # size descending, then root
    for a in range(roots.shape[0]):
        key[a] = -np.int64(size[roots[a]]) * (k + 1) + roots[a]
    order = np.argsort(key)
    sizes = np.empty(roots.shape[0], np.int64)
    for a in range(roots.shape[0]):
        r = roots[order[a]]
        sizes[a] = size[r]
        size[r] = a  # the root's label
    for i in range(k):
        parent[i] = size[parent[i]]
    return sizes


@njit()
def hinge_degrees(grasps, comb, count, hist):
    """``hist[deg] += 1`` for every row's degree, ``sum over its hinges of (count - 1)``."""
    k, d = grasps.shape
    for i in range(k):
        deg = 0
        for skip in range(d):
            deg += count[_hinge_rank(grasps, i, skip, comb, d)] - 1
        hist[deg] += 1


@njit()
def lex_sorted(grasps):
    """Whether the rows are strictly increasing in lexicographic order."""
    k, d = grasps.shape
    for i in range(1, k):
        for c in range(d):
            if grasps[i, c] != grasps[i - 1, c]:
                if grasps[i, c] < grasps[i - 1, c]:
                    return False
                break
        else:
            return False
    return True
