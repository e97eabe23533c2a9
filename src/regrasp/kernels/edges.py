"""Compiled (numba) kernels of the edge search (:mod:`regrasp.continuous.edges`).

Private: :mod:`regrasp.continuous.edges` calls these and keeps the HiGHS
reference (step by step) the tests compare them with. For candidate node
pairs: the cheap witness extension (:func:`edges_cheap`), then the joint
LPs of the piece pairs whose u-boxes overlap on the hinge
(:func:`edges_joint`, :func:`box_gap`), each pair searched in one go.

A candidate edge joins node a (tuple ta, finger da released) and node b
(tuple tb, finger db placed) whose other k - 1 elements agree; they are the
hinge, in slots 0 .. k - 2 (element order). The witness z has the layout
(hinge u, own u of a, own u of b, q_a, q_b). ``node_pieces (N, maxp)``
lists every node's pieces, widest first, -1 padded. The pieces' rows come
ragged: ``Ar[start[p]:start[p + 1]], br[...]`` (see
:func:`regrasp.kernels.pieces.ragged_fill`).
"""

import numba as nb
import numpy as np

from .enumerate import find
from .lp import cheb_one, cheb_work, fill_fixed, fill_pair, max_rows
from . import njit

_BIG = 1e300


@njit(nogil=True)
def _slot(i, drop):
    return i if i < drop else i - 1


@njit(parallel=True)
def edges_cheap(Ar, br, start, centre, node_pieces, ca, cb, da, db, k, d1, cap, touch,
                status, wit, wp, nlps):
    """The witness-extension test of every candidate pair.

    Forward: the widest piece of node a gives its Chebyshev centre; with
    the hinge fingers held there, one LP per piece of node b (widest first)
    over b's own finger and ``q``. Then backward, from b into a. The first
    LP whose radius is above ``-touch`` is the edge's witness.

    status (G,) int8: 1 found, 0 not found, -1 an LP needs HiGHS. wit (G,
    W), wp (G, 2) pieces of a and b, nlps (G,) LPs solved.
    """
    G = ca.shape[0]
    V = Ar.shape[1]
    U = k * d1
    D = V - U
    own_a = (k - 1) * d1
    own_b = k * d1
    width = d1 + D
    M = max_rows(start)
    maxp = node_pieces.shape[1]
    chunk = 64
    for ch in nb.prange((G + chunk - 1) // chunk):
        A = np.zeros((M, width))
        b = np.ones(M)
        work = cheb_work(M, width)
        cen = np.zeros(width)
        fixval = np.zeros(V)
        freemap = np.zeros(V, dtype=np.int64)
        hinge = np.zeros((k - 1) * d1)
        for g in range(ch * chunk, min(G, ch * chunk + chunk)):
            status[g] = 0
            n = 0
            for direction in range(2):
                if status[g] != 0:
                    break
                if direction == 0:
                    src, dst, ds, dd = ca[g], cb[g], da[g], db[g]
                else:
                    src, dst, ds, dd = cb[g], ca[g], db[g], da[g]
                ps = node_pieces[src, 0]
                for i in range(k):
                    if i != ds:
                        for j in range(d1):
                            hinge[_slot(i, ds) * d1 + j] = centre[ps, i * d1 + j]
                for i in range(k):
                    for j in range(d1):
                        if i == dd:
                            freemap[i * d1 + j] = j
                        else:
                            freemap[i * d1 + j] = -1
                            fixval[i * d1 + j] = hinge[_slot(i, dd) * d1 + j]
                for c in range(D):
                    freemap[U + c] = d1 + c
                for t in range(maxp):
                    pd = node_pieces[dst, t]
                    if pd < 0:
                        break
                    fill_fixed(Ar, br, start, pd, fixval, freemap, A, b)
                    st, r = cheb_one(A, b, cap, work, cen)
                    n += 1
                    if st != 1:
                        status[g] = -1
                        break
                    if r > -touch:
                        status[g] = 1
                        for j in range(own_a):
                            wit[g, j] = hinge[j]
                        src_own = own_a if direction == 0 else own_b
                        dst_own = own_b if direction == 0 else own_a
                        src_q = own_b + d1 if direction == 0 else own_b + d1 + D
                        dst_q = own_b + d1 + D if direction == 0 else own_b + d1
                        for j in range(d1):
                            wit[g, src_own + j] = centre[ps, ds * d1 + j]
                            wit[g, dst_own + j] = cen[j]
                        for c in range(D):
                            wit[g, src_q + c] = centre[ps, U + c]
                            wit[g, dst_q + c] = cen[d1 + c]
                        wp[g, 0] = ps if direction == 0 else pd
                        wp[g, 1] = pd if direction == 0 else ps
                        break
            nlps[g] = n


@njit(nogil=True)
def box_gap(box, p1, p2, cols1, cols2):
    """How far the u-boxes of pieces p1 and p2 overlap on the hinge
    (negative: apart), the hinge columns of each given."""
    gap = _BIG
    for c in range(cols1.shape[0]):
        lo = max(box[p1, cols1[c], 0], box[p2, cols2[c], 0])
        hi = min(box[p1, cols1[c], 1], box[p2, cols2[c], 1])
        gap = min(gap, hi - lo)
    return gap


@njit(parallel=True)
def edges_joint(Ar, br, start, box, node_pieces, cols, ca, cb, da, db, k, d1, cap, touch,
                status, wit, wp, nlps):
    """Joint LPs of every candidate pair's piece pairs, most overlapping first.

    A piece pair is tried when the u-boxes of its pieces overlap on the
    hinge (``box (P, U, 2)``; ``cols[drop]`` the hinge columns of a tuple
    without finger ``drop``); its LP has the rows of both pieces with the
    hinge coordinates tied. The first with radius above ``-touch`` is the
    witness. Outputs as :func:`edges_cheap`.
    """
    G = ca.shape[0]
    V = Ar.shape[1]
    U = k * d1
    D = V - U
    own_a = (k - 1) * d1
    own_b = k * d1
    width = (k + 1) * d1 + 2 * D
    M = 2 * max_rows(start)
    maxp = node_pieces.shape[1]
    chunk = 16
    for ch in nb.prange((G + chunk - 1) // chunk):
        A = np.zeros((M, width))
        b = np.ones(M)
        work = cheb_work(M, width)
        cen = np.zeros(width)
        map_a = np.zeros(V, dtype=np.int64)
        map_b = np.zeros(V, dtype=np.int64)
        gaps = np.zeros(maxp * maxp)
        q1 = np.zeros(maxp * maxp, dtype=np.int64)
        q2 = np.zeros(maxp * maxp, dtype=np.int64)
        for g in range(ch * chunk, min(G, ch * chunk + chunk)):
            status[g] = 0
            # box-overlapping piece pairs, most overlapping first (stable)
            m = 0
            for s in range(maxp):
                p1 = node_pieces[ca[g], s]
                if p1 < 0:
                    break
                for t in range(maxp):
                    p2 = node_pieces[cb[g], t]
                    if p2 < 0:
                        break
                    gap = box_gap(box, p1, p2, cols[da[g]], cols[db[g]])
                    if gap >= -1e-9:
                        j = m
                        while j > 0 and gaps[j - 1] < gap:
                            gaps[j] = gaps[j - 1]
                            q1[j] = q1[j - 1]
                            q2[j] = q2[j - 1]
                            j -= 1
                        gaps[j] = gap
                        q1[j] = p1
                        q2[j] = p2
                        m += 1
            for i in range(k):
                for j in range(d1):
                    map_a[i * d1 + j] = own_a + j if i == da[g] else _slot(i, da[g]) * d1 + j
                    map_b[i * d1 + j] = own_b + j if i == db[g] else _slot(i, db[g]) * d1 + j
            for c in range(D):
                map_a[U + c] = own_b + d1 + c
                map_b[U + c] = own_b + d1 + D + c
            n = 0
            for t in range(m):
                fill_pair(Ar, br, start, q1[t], q2[t], map_a, map_b, A, b)
                st, r = cheb_one(A, b, cap, work, cen)
                n += 1
                if st != 1:
                    status[g] = -1
                    break
                if r > -touch:
                    status[g] = 1
                    for j in range(width):
                        wit[g, j] = cen[j]
                    wp[g, 0] = q1[t]
                    wp[g, 1] = q2[t]
                    break
            nlps[g] = n


@njit(nogil=True)
def forest_pick(parent, trial, a, b, live, pick):
    """Candidate pairs that would grow a spanning forest.

    For the ``live`` pairs ``(a[i], b[i])`` in order: a pair whose nodes the
    union-find ``parent`` (the edges found) already joins is no longer live;
    otherwise ``pick[i]`` when ``trial`` (a copy of ``parent`` that the
    picks join tentatively, thrown away after) does not join them yet.
    """
    for i in range(a.shape[0]):
        pick[i] = False
        if not live[i]:
            continue
        if find(parent, a[i]) == find(parent, b[i]):
            live[i] = False
            continue
        ra = find(trial, a[i])
        rb = find(trial, b[i])
        if ra != rb:
            pick[i] = True
            trial[ra] = rb


@njit(nogil=True)
def forest_join(parent, a, b):
    """Join the found edges ``(a[i], b[i])`` in the union-find ``parent``."""
    for i in range(a.shape[0]):
        ra = find(parent, a[i])
        rb = find(parent, b[i])
        if ra != rb:
            parent[ra] = rb
