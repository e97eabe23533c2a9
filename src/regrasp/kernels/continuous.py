"""Compiled (numba) kernels of the continuous switching graph.

Private: :mod:`regrasp.continuous` calls these and keeps the numpy and
HiGHS references the tests compare them with. Three groups:

* sub-cone choices: the covering radius of the cone axes of every tuple
  (:func:`tuple_choices`) and the "hopeless" direction test;
* piece rows: the inequalities of every candidate piece, assembled from
  the element and cone arrays (:func:`fill_piece`), padded, ragged, or
  straight into its Chebyshev LP (:func:`cheb_pieces`);
* edges: for candidate node pairs, the cheap witness extension
  (:func:`edges_cheap`) and the joint LPs of box-overlapping piece pairs
  (:func:`edges_joint`), each pair searched in one go.

The geometry comes as one tuple ``geo = (region_A (E, R, d1), region_b (E,
R), basis (E, D, d1), origin (E, D), normal (E, D), cone_rows (E, O, h, D),
stresses (n, k, k), min_push)``; a piece as its elements ``tup (k,)``, kind,
sub-cone choice ``(k,)``, sides ``(k,)``, pair ``(2,)`` and weight row (see
:class:`regrasp.continuous.Pieces`).
"""

import numba as nb
import numpy as np

from .lp import cheb_one, cheb_work, fill_fixed, fill_pair, max_rows, simplex_work, solve_max, used_columns

_BIG = 1e300
_OTHERS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]], dtype=np.int64)

KIND_CONCURRENT = 0
KIND_PAIR = 1
KIND_BALANCED = 2


@nb.njit(cache=True, nogil=True)
def _hopeless_one(normals, tup, dirs, thr):
    """Some direction has a dot product of at most ``thr`` with every normal."""
    D = normals.shape[1]
    for y in range(dirs.shape[0]):
        allbelow = True
        for i in range(tup.shape[0]):
            v = 0.0
            for dd in range(D):
                v += dirs[y, dd] * normals[tup[i], dd]
            if v > thr:
                allbelow = False
                break
        if allbelow:
            return True
    return False


@nb.njit(cache=True, parallel=True)
def hopeless(normals, tuples, dirs, thr, out):
    """:func:`_hopeless_one` of every tuple (T, k) into out (T,) bool."""
    for t in nb.prange(tuples.shape[0]):
        out[t] = _hopeless_one(normals, tuples[t], dirs, thr)


# ---------------------------------------------------------------------------
# sub-cone choices (see regrasp.continuous.tuple_cones)


@nb.njit(cache=True, nogil=True)
def _cover3(ax):
    """Covering radius of 4 unit vectors in R^3 (pi when they do not positively span)."""
    m0 = m1 = m2 = m3 = 0.0
    big = 0.0
    for j in range(4):
        a, b, c = ax[_OTHERS[j, 0]], ax[_OTHERS[j, 1]], ax[_OTHERS[j, 2]]
        det = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
               + a[2] * (b[0] * c[1] - b[1] * c[0]))
        mj = det if j % 2 == 0 else -det
        if j == 0:
            m0 = mj
        elif j == 1:
            m1 = mj
        elif j == 2:
            m2 = mj
        else:
            m3 = mj
        big = max(big, abs(mj))
    pos = m0 > 0 and m1 > 0 and m2 > 0 and m3 > 0
    neg = m0 < 0 and m1 < 0 and m2 < 0 and m3 < 0
    small = min(min(abs(m0), abs(m1)), min(abs(m2), abs(m3)))
    if not (pos or neg) or small <= 1e-9 * max(big, 1e-300):
        return np.pi
    worst = 0.0
    for j in range(4):
        p, q, s = ax[_OTHERS[j, 0]], ax[_OTHERS[j, 1]], ax[_OTHERS[j, 2]]
        w0 = (q[1] - p[1]) * (s[2] - p[2]) - (q[2] - p[2]) * (s[1] - p[1])
        w1 = (q[2] - p[2]) * (s[0] - p[0]) - (q[0] - p[0]) * (s[2] - p[2])
        w2 = (q[0] - p[0]) * (s[1] - p[1]) - (q[1] - p[1]) * (s[0] - p[0])
        side = w0 * (ax[j, 0] - p[0]) + w1 * (ax[j, 1] - p[1]) + w2 * (ax[j, 2] - p[2])
        if side > 0:
            w0, w1, w2 = -w0, -w1, -w2
        nw = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if nw <= 1e-12:
            return np.pi
        cosang = (w0 * p[0] + w1 * p[1] + w2 * p[2]) / nw
        if cosang <= 1e-12:
            return np.pi
        worst = max(worst, np.arccos(min(cosang, 1.0)))
    return worst


@nb.njit(cache=True, nogil=True)
def _cover2(ax):
    """Covering radius of 3 unit vectors in R^2: half the largest angular gap."""
    a0 = np.arctan2(ax[0, 1], ax[0, 0])
    a1 = np.arctan2(ax[1, 1], ax[1, 0])
    a2 = np.arctan2(ax[2, 1], ax[2, 0])
    lo = min(a0, min(a1, a2))
    hi = max(a0, max(a1, a2))
    mid = a0 + a1 + a2 - lo - hi
    g = max(mid - lo, max(hi - mid, lo + 2 * np.pi - hi))
    return g / 2


@nb.njit(cache=True, parallel=True)
def tuple_choices(axis, theta, tuples, combos, contains, limit, slack, dirs, lean, out):
    """For every tuple, up to ``limit`` passing, non-dominated sub-cone choices.

    axis (E, O, D), theta (O,), tuples (T, k), combos (C, k) in the order
    to try, contains (C, C) bool, out (T, limit) int64 filled with combo ids
    or -1. A tuple is skipped when one of ``dirs`` (unit rows) makes an
    angle of at least ``pi/2 + lean`` with every normal (``lean``: the most
    any option's cone leans past its normal), which no choice survives.
    """
    T, k = tuples.shape
    C = combos.shape[0]
    D = axis.shape[2]
    thr = -np.sin(lean)
    for t in nb.prange(T):
        ax = np.empty((k, D))
        nk = 0
        hopeless = _hopeless_one(axis[:, 0], tuples[t], dirs, thr)
        for c in range(C):
            if hopeless:
                break
            if nk >= limit:
                break
            dominated = False
            for j in range(nk):
                if contains[out[t, j], c]:
                    dominated = True
                    break
            if dominated:
                continue
            tm = 0.0
            for i in range(k):
                o = combos[c, i]
                tm = max(tm, theta[o])
                for d in range(D):
                    ax[i, d] = axis[tuples[t, i], o, d]
            R = _cover3(ax) if D == 3 else _cover2(ax)
            if R < np.pi / 2 - tm - slack:
                out[t, nk] = c
                nk += 1
        for j in range(nk, limit):
            out[t, j] = -1




# ---------------------------------------------------------------------------
# piece rows


@nb.njit(cache=True, nogil=True)
def fill_piece(geo, tup, kind, choice, sides, pair, weight, A, b):
    """The rows of one piece over ``z = (u_1 .. u_k, q)`` into A (M, V), b (M,).

    Finger i owns rows ``i (R + h + 1) ..``: its element's region, then (a
    concurrent piece) ``s_i (q - x_i) in K_i``, (a pair piece, in finger
    a's block) ``x_b - x_a in K_a``, or (a balanced piece) ``g_i = s
    sign(w_i) (q - x_i) in K_i`` and ``n_i . g_i >= push`` with ``q = sum_j
    w_j x_j``. Rows left zero get ``b = max(b, 1)`` (padding).
    """
    region_A, region_b, basis, origin, normal, crow, stress, push = geo
    k = tup.shape[0]
    R = region_A.shape[1]
    d1 = region_A.shape[2]
    D = origin.shape[1]
    h = crow.shape[2]
    h1 = h + 1
    M = A.shape[0]
    V = A.shape[1]
    qs = k * d1
    for i in range(M):
        b[i] = 0.0
        for j in range(V):
            A[i, j] = 0.0
    for i in range(k):
        e = tup[i]
        r0 = i * (R + h1)
        for r in range(R):
            for c in range(d1):
                A[r0 + r, i * d1 + c] = region_A[e, r, c]
            b[r0 + r] = region_b[e, r]
        if kind == KIND_CONCURRENT:
            s = float(sides[i])
            o = choice[i]
            for r in range(h):
                row = r0 + R + r
                for c in range(d1):
                    t = 0.0
                    for d in range(D):
                        t += crow[e, o, r, d] * basis[e, d, c]
                    A[row, i * d1 + c] = s * t
                t = 0.0
                for d in range(D):
                    A[row, qs + d] = -s * crow[e, o, r, d]
                    t += crow[e, o, r, d] * origin[e, d]
                b[row] = -s * t
    if kind == KIND_PAIR:
        for side in range(2):
            fa = pair[side]
            fb = pair[1 - side]
            ea = tup[fa]
            eb = tup[fb]
            for r in range(h):
                row = fa * (R + h1) + R + r
                for c in range(d1):
                    ta = 0.0
                    tb = 0.0
                    for d in range(D):
                        ta += crow[ea, 0, r, d] * basis[ea, d, c]
                        tb += crow[ea, 0, r, d] * basis[eb, d, c]
                    A[row, fa * d1 + c] = ta
                    A[row, fb * d1 + c] = -tb
                t = 0.0
                for d in range(D):
                    t += crow[ea, 0, r, d] * (origin[eb, d] - origin[ea, d])
                b[row] = t
    elif kind == KIND_BALANCED:
        sg = float(sides[0])
        Hr = np.empty(D)
        for i in range(k):
            e = tup[i]
            for r in range(h1):
                row = i * (R + h1) + R + r
                for d in range(D):
                    Hr[d] = crow[e, 0, r, d] if r < h else normal[e, d]
                # -H g_i <= 0 with g_i = s sum_j S_ij (o_j + B_j u_j - o_i - B_i u_i)
                t = 0.0
                for j in range(k):
                    if j == i or stress[weight, i, j] == 0.0:
                        continue
                    coef = sg * stress[weight, i, j]
                    ej = tup[j]
                    for c in range(d1):
                        hb_j = 0.0
                        hb_i = 0.0
                        for d in range(D):
                            hb_j += Hr[d] * basis[ej, d, c]
                            hb_i += Hr[d] * basis[e, d, c]
                        A[row, j * d1 + c] -= coef * hb_j
                        A[row, i * d1 + c] += coef * hb_i
                    for d in range(D):
                        t += coef * Hr[d] * (origin[ej, d] - origin[e, d])
                if r == h:
                    t -= push
                b[row] = t
    # rows the piece's kind does not use pad (b = 1); rows it uses keep their
    # b even where the coefficients vanish (a constant row: the LP kernels
    # treat b < 0 as infeasible)
    for i in range(k):
        r0 = i * (R + h1) + R
        if kind == KIND_CONCURRENT:
            b[r0 + h] = 1.0
        elif kind == KIND_PAIR:
            if i != pair[0] and i != pair[1]:
                for r in range(h):
                    b[r0 + r] = 1.0
            b[r0 + h] = 1.0


@nb.njit(cache=True, parallel=True)
def piece_rows(geo, tup, kind, choice, sides, pair, weight, A, b):
    """:func:`fill_piece` of every piece into A (P, M, V), b (P, M)."""
    for p in nb.prange(tup.shape[0]):
        fill_piece(geo, tup[p], kind[p], choice[p], sides[p], pair[p], weight[p], A[p], b[p])


@nb.njit(cache=True, nogil=True)
def _real_rows(A):
    n = 0
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            if A[i, j] != 0.0:
                n += 1
                break
    return n


@nb.njit(cache=True, parallel=True)
def ragged_counts(geo, tup, kind, choice, sides, pair, weight, M, V, counts):
    """Rows with a non-zero coefficient of every piece."""
    P = tup.shape[0]
    chunk = 64
    for ch in nb.prange((P + chunk - 1) // chunk):
        A = np.zeros((M, V))
        b = np.zeros(M)
        for p in range(ch * chunk, min(P, ch * chunk + chunk)):
            fill_piece(geo, tup[p], kind[p], choice[p], sides[p], pair[p], weight[p], A, b)
            counts[p] = _real_rows(A)


@nb.njit(cache=True, parallel=True)
def ragged_fill(geo, tup, kind, choice, sides, pair, weight, M, start, Ar, br):
    """The non-zero rows of every piece into ``Ar[start[p]:start[p+1]]``."""
    P = tup.shape[0]
    V = Ar.shape[1]
    chunk = 64
    for ch in nb.prange((P + chunk - 1) // chunk):
        A = np.zeros((M, V))
        b = np.zeros(M)
        for p in range(ch * chunk, min(P, ch * chunk + chunk)):
            fill_piece(geo, tup[p], kind[p], choice[p], sides[p], pair[p], weight[p], A, b)
            row = start[p]
            for i in range(M):
                real = False
                for j in range(V):
                    if A[i, j] != 0.0:
                        real = True
                        break
                if real:
                    for j in range(V):
                        Ar[row, j] = A[i, j]
                    br[row] = b[i]
                    row += 1


@nb.njit(cache=True, parallel=True)
def cheb_pieces(geo, tup, kind, choice, sides, pair, weight, M, V, cap, status, radius, centre):
    """The Chebyshev LP of every piece, assembled in place (status as
    :func:`regrasp.kernels.lp.cheb_one`)."""
    P = tup.shape[0]
    chunk = 32
    for ch in nb.prange((P + chunk - 1) // chunk):
        A = np.zeros((M, V))
        b = np.zeros(M)
        work = cheb_work(M, V)
        for p in range(ch * chunk, min(P, ch * chunk + chunk)):
            fill_piece(geo, tup[p], kind[p], choice[p], sides[p], pair[p], weight[p], A, b)
            status[p], radius[p] = cheb_one(A, b, cap, work, centre[p])


# ---------------------------------------------------------------------------
# edges
#
# A candidate edge joins node a (tuple ta, finger da released) and node b
# (tuple tb, finger db placed) whose other k - 1 elements agree; they are the
# hinge, in slots 0 .. k - 2 (element order). The witness z has the layout
# (hinge u, own u of a, own u of b, q_a, q_b). ``node_pieces (N, maxp)``
# lists every node's pieces, widest first, -1 padded.


@nb.njit(cache=True, nogil=True)
def _slot(i, drop):
    return i if i < drop else i - 1


@nb.njit(cache=True, parallel=True)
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


@nb.njit(cache=True, nogil=True)
def box_gap(box, p1, p2, cols1, cols2):
    """How far the u-boxes of pieces p1 and p2 overlap on the hinge
    (negative: apart), the hinge columns of each given."""
    gap = _BIG
    for c in range(cols1.shape[0]):
        lo = max(box[p1, cols1[c], 0], box[p2, cols2[c], 0])
        hi = min(box[p1, cols1[c], 1], box[p2, cols2[c], 1])
        gap = min(gap, hi - lo)
    return gap


@nb.njit(cache=True, parallel=True)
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


# ---------------------------------------------------------------------------
# fitted stresses


@nb.njit(cache=True, parallel=True)
def fit_stresses(geo, tup, x, cap, status, radius, cvec):
    """The most robust stress of grasps: for every grasp ``x (L, k, D)``
    (normalised positions on the elements ``tup (L, k)``), the Chebyshev
    centre ``c`` of ``{c in [-1, 1]^pairs : F_i(c) in K_i, n_i . F_i >= 0}``
    with ``F_i = sum_j c_ij (x_j - x_i)`` (whole sub-cones, option 0).

    cvec (L, pairs) in the order (0,1), (0,2), .. (k-2,k-1); radius > 0
    means the grasp has forces strictly inside the cones in equilibrium.
    """
    region_A, region_b, basis, origin, normal, crow, stress, push = geo
    L = tup.shape[0]
    k = tup.shape[1]
    D = x.shape[2]
    h = crow.shape[2]
    npairs = k * (k - 1) // 2
    M = k * (h + 1) + 2 * npairs
    chunk = 64
    for ch in nb.prange((L + chunk - 1) // chunk):
        A = np.zeros((M, npairs))
        b = np.zeros(M)
        work = cheb_work(M, npairs)
        F = np.zeros((k, D, npairs))
        for t in range(ch * chunk, min(L, ch * chunk + chunk)):
            for i in range(k):
                for d in range(D):
                    for p in range(npairs):
                        F[i, d, p] = 0.0
            p = 0
            for i in range(k):
                for j in range(i + 1, k):
                    for d in range(D):
                        F[i, d, p] = x[t, j, d] - x[t, i, d]
                        F[j, d, p] = x[t, i, d] - x[t, j, d]
                    p += 1
            row = 0
            for i in range(k):
                e = tup[t, i]
                for r in range(h + 1):
                    for q in range(npairs):
                        v = 0.0
                        for d in range(D):
                            hd = crow[e, 0, r, d] if r < h else normal[e, d]
                            v -= hd * F[i, d, q]
                        A[row, q] = v
                    b[row] = 0.0
                    row += 1
            for q in range(npairs):
                for q2 in range(npairs):
                    A[row, q2] = 0.0
                    A[row + 1, q2] = 0.0
                A[row, q] = 1.0
                A[row + 1, q] = -1.0
                b[row] = 1.0
                b[row + 1] = 1.0
                row += 2
            status[t], radius[t] = cheb_one(A, b, cap, work, cvec[t])



@nb.njit(cache=True, parallel=True)
def piece_boxes(geo, tup, kind, choice, sides, pair, weight, M, V, U, centre, status, box):
    """Bounding box of every piece's projection on its first ``U`` variables
    (the finger positions): 2U LPs per piece from its Chebyshev centre,
    rows assembled in place. box (P, U, 2); status (P,) 1 where every LP
    was solved (else the caller asks the reference)."""
    P = tup.shape[0]
    chunk = 16
    for ch in nb.prange((P + chunk - 1) // chunk):
        A = np.zeros((M, V))
        b = np.zeros(M)
        W = np.zeros((M, V))
        c = np.zeros(V)
        x, r, s, d, tmp, pc, active, isact, Q, B = simplex_work(M, V)
        cols = np.empty(V, dtype=np.int64)
        for p in range(ch * chunk, min(P, ch * chunk + chunk)):
            fill_piece(geo, tup[p], kind[p], choice[p], sides[p], pair[p], weight[p], A, b)
            n = used_columns(A, cols)
            # shift to the centre: the origin becomes strictly feasible
            for i in range(M):
                t = b[i]
                for jj in range(n):
                    W[i, jj] = A[i, cols[jj]]
                    t -= A[i, cols[jj]] * centre[p, cols[jj]]
                b[i] = t
            status[p] = 1
            for j in range(U):
                jj = -1
                for q in range(n):
                    if cols[q] == j:
                        jj = q
                if jj < 0:
                    status[p] = -1
                    break
                for side in range(2):
                    for q in range(n):
                        c[q] = 0.0
                    c[jj] = 1.0 if side == 1 else -1.0
                    st, v = solve_max(W, b, c, M, n, x, r, s, d, tmp, pc, active, isact, Q, B)
                    if st != 1:
                        status[p] = st if st != 1 else -1
                        break
                    if side == 0:
                        box[p, j, 0] = centre[p, j] - v
                    else:
                        box[p, j, 1] = centre[p, j] + v
                if status[p] != 1:
                    break
