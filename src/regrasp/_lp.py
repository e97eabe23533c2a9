"""Compiled (numba) solver for many small dense LPs; see :mod:`regrasp.lp`.

Private: call :func:`regrasp.lp.chebyshev_batch`. Each problem is

    max c . x   s.t.   A x <= b,   x free,   with b > 0,

so ``x = 0`` is strictly feasible and a primal simplex needs no phase 1: a
crash walks from the origin to a vertex (the objective never decreasing),
then the simplex pivots between vertices (Dantzig's rule, Bland's after
:data:`constants.BLAND_AFTER` pivots). The problems must have a vertex (a
feasible set without lines) and a bounded objective; a problem without one
comes back with status 0, a numerical failure with status -1 (the caller
asks HiGHS). This is the continuous switching graph's workhorse: thousands
of LPs of 10 to 20 variables, where HiGHS' per-call cost would dominate.
"""

import numba as nb
import numpy as np

from . import constants

_PIVOT_EPS = constants.PIVOT_EPS
_LAMBDA_EPS = constants.LAMBDA_EPS
_BLAND_AFTER = constants.BLAND_AFTER
_MAX_PIVOTS = constants.MAX_PIVOTS
_BIG = 1e300
#: Rows whose coefficients have a norm below this are constant rows (the
#: problems are posed in units of the object's size, coefficients O(1)).
_ZERO_ROW = 1e-9


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _ratio(A, m, n, d, r, s, isact):
    """Ratio test along ``d``: s = A d; the first blocking non-active row."""
    best = _BIG
    jin = -1
    for j in range(m):
        t = 0.0
        for i in range(n):
            t += A[j, i] * d[i]
        s[j] = t
        if t > _PIVOT_EPS and not isact[j]:
            q = max(r[j], 0.0) / t
            if q < best:
                best = q
                jin = j
    return jin, best


@nb.njit(cache=True, nogil=True, error_model="numpy")
def solve_max(A, b, c, m, n, x, r, s, d, tmp, pc, active, isact, Q, B):
    """One LP ``max c.x  s.t.  A[:m, :n] x <= b[:m]`` with ``b > 0``.

    Work arrays: x, d, tmp, pc (n,); r, s (m,); active (n,) int; isact (m,)
    bool; Q, B (n, n). On return ``x`` holds the optimal vertex.

    Returns
    -------
    status : int
        1 optimal, 0 unbounded or no vertex, -1 numerical failure.
    value : float
    """
    for j in range(m):
        r[j] = b[j]
        isact[j] = False
    cn2 = 0.0
    for i in range(n):
        x[i] = 0.0
        pc[i] = c[i]
        cn2 += c[i] * c[i]
    # ---- crash: from the origin to a vertex
    k = 0
    while k < n:
        dn2 = 0.0
        for i in range(n):
            d[i] = pc[i]
            dn2 += d[i] * d[i]
        zero_obj = dn2 <= 1e-22 * (1.0 + cn2)
        if zero_obj:
            # c lies in the span of the active rows: move in their null space
            best = 0.0
            for a in range(n):
                for i in range(n):
                    tmp[i] = 0.0
                tmp[a] = 1.0
                for q in range(k):
                    dot = Q[q, a]
                    for i in range(n):
                        tmp[i] -= dot * Q[q, i]
                n2 = 0.0
                for i in range(n):
                    n2 += tmp[i] * tmp[i]
                if n2 > best:
                    best = n2
                    for i in range(n):
                        d[i] = tmp[i]
            dn2 = best
        inv = 1.0 / np.sqrt(dn2)
        for i in range(n):
            d[i] *= inv
        jin, alpha = _ratio(A, m, n, d, r, s, isact)
        if jin < 0 and zero_obj:
            for i in range(n):
                d[i] = -d[i]
            jin, alpha = _ratio(A, m, n, d, r, s, isact)
        if jin < 0:
            return 0, 0.0  # unbounded, or a line in the feasible set
        for i in range(n):
            x[i] += alpha * d[i]
        for j in range(m):
            r[j] -= alpha * s[j]
        for q in range(k):
            r[active[q]] = 0.0
        r[jin] = 0.0
        if k == n - 1:
            active[k] = jin
            isact[jin] = True
            k += 1
            break
        for i in range(n):
            tmp[i] = A[jin, i]
        x2 = 0.0
        for i in range(n):
            x2 += tmp[i] * tmp[i]
        n2 = 0.0
        for _ in range(2):
            for q in range(k):
                dot = 0.0
                for i in range(n):
                    dot += Q[q, i] * tmp[i]
                for i in range(n):
                    tmp[i] -= dot * Q[q, i]
            n2 = 0.0
            for i in range(n):
                n2 += tmp[i] * tmp[i]
            if n2 > 0.01 * x2:
                break
        if n2 <= 1e-24 * (1.0 + x2):
            return -1, 0.0
        inv = 1.0 / np.sqrt(n2)
        dot = 0.0
        for i in range(n):
            Q[k, i] = tmp[i] * inv
            dot += Q[k, i] * pc[i]
        for i in range(n):
            pc[i] -= dot * Q[k, i]
        active[k] = jin
        isact[jin] = True
        k += 1
    # ---- basis inverse: A_act B = I (Gauss-Jordan with partial pivoting)
    for a in range(n):
        for i in range(n):
            Q[a, i] = A[active[a], i]
            B[a, i] = 1.0 if a == i else 0.0
    for col in range(n):
        piv = col
        pv = abs(Q[col, col])
        for a in range(col + 1, n):
            if abs(Q[a, col]) > pv:
                pv = abs(Q[a, col])
                piv = a
        if pv < 1e-13:
            return -1, 0.0
        if piv != col:
            for i in range(n):
                t = Q[col, i]
                Q[col, i] = Q[piv, i]
                Q[piv, i] = t
                t = B[col, i]
                B[col, i] = B[piv, i]
                B[piv, i] = t
        f = 1.0 / Q[col, col]
        for i in range(n):
            Q[col, i] *= f
            B[col, i] *= f
        for a in range(n):
            if a != col:
                f = Q[a, col]
                if f != 0.0:
                    for i in range(n):
                        Q[a, i] -= f * Q[col, i]
                        B[a, i] -= f * B[col, i]
    # B = A_act^{-1}: column a keeps the other active rows tight and raises
    # row a's value by one.
    # ---- simplex
    it = 0
    while True:
        bland = it >= _BLAND_AFTER
        kout = -1
        lmin = -_LAMBDA_EPS
        for a in range(n):
            lam = 0.0
            for i in range(n):
                lam += B[i, a] * c[i]
            if bland:
                if lam < -_LAMBDA_EPS and (kout < 0 or active[a] < active[kout]):
                    kout = a
            elif lam < lmin:
                lmin = lam
                kout = a
        if kout < 0:
            break  # optimal
        dn2 = 0.0
        for i in range(n):
            d[i] = -B[i, kout]
            dn2 += d[i] * d[i]
        inv = 1.0 / np.sqrt(dn2)
        for i in range(n):
            d[i] *= inv
        jin, alpha = _ratio(A, m, n, d, r, s, isact)
        if jin < 0:
            return 0, 0.0  # unbounded
        for i in range(n):
            x[i] += alpha * d[i]
        for j in range(m):
            r[j] -= alpha * s[j]
        for q in range(n):
            r[active[q]] = 0.0
        r[active[kout]] = alpha * inv
        r[jin] = 0.0
        uk = 0.0
        for i in range(n):
            uk += A[jin, i] * B[i, kout]
        if abs(uk) < 1e-14:
            return -1, 0.0
        for i in range(n):
            B[i, kout] /= uk
        for a in range(n):
            if a != kout:
                ua = 0.0
                for i in range(n):
                    ua += A[jin, i] * B[i, a]
                if ua != 0.0:
                    for i in range(n):
                        B[i, a] -= ua * B[i, kout]
        isact[active[kout]] = False
        active[kout] = jin
        isact[jin] = True
        it += 1
        if it > _MAX_PIVOTS:
            return -1, 0.0
    # ---- optimum: the vertex x = B b_act, checked against every row
    val = 0.0
    scale = 0.0
    for i in range(n):
        xi = 0.0
        for a in range(n):
            xi += B[i, a] * b[active[a]]
        x[i] = xi
        val += c[i] * xi
    for j in range(m):
        t = 0.0
        for i in range(n):
            t += A[j, i] * x[i]
        scale = max(scale, abs(b[j]))
        if t > b[j] + 1e-9 * (1.0 + scale):
            return -1, 0.0
    return 1, val


@nb.njit(cache=True, nogil=True)
def _range(A, b, c, m, n, lo, hi, status, value, xs):
    M = A.shape[1]
    N = A.shape[2]
    x = np.empty(N)
    d = np.empty(N)
    tmp = np.empty(N)
    pc = np.empty(N)
    r = np.empty(M)
    s = np.empty(M)
    active = np.empty(N, dtype=np.int64)
    isact = np.empty(M, dtype=np.bool_)
    Q = np.empty((N, N))
    B = np.empty((N, N))
    for p in range(lo, hi):
        st, v = solve_max(A[p], b[p], c[p], m[p], n[p], x, r, s, d, tmp, pc, active, isact, Q,
                          B)
        status[p] = st
        value[p] = v
        for i in range(n[p]):
            xs[p, i] = x[i]


@nb.njit(cache=True, parallel=True)
def _batch(A, b, c, m, n, status, value, xs):
    k = A.shape[0]
    chunk = 64
    nchunks = (k + chunk - 1) // chunk
    for ch in nb.prange(nchunks):
        lo = ch * chunk
        _range(A, b, c, m, n, lo, min(k, lo + chunk), status, value, xs)


def solve_batch(A, b, c, m, n):
    """Solve padded problems: A (P, M, N), b (P, M), c (P, N), sizes m, n (P,).

    Returns status (P,) int8, value (P,), x (P, N).
    """
    P, _, N = A.shape
    status = np.zeros(P, dtype=np.int8)
    value = np.zeros(P)
    xs = np.zeros((P, N))
    if P:
        _batch(np.ascontiguousarray(A, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64),
               np.ascontiguousarray(c, dtype=np.float64), np.asarray(m, dtype=np.int64),
               np.asarray(n, dtype=np.int64), status, value, xs)
    return status, value, xs


# ---------------------------------------------------------------------------
# sub-cone choices (see regrasp.continuous.tuple_cones)


@nb.njit(cache=True, nogil=True)
def _cover3(ax):
    """Covering radius of 4 unit vectors in R^3 (pi when they do not positively span)."""
    m = np.empty(4)
    big = 0.0
    for j in range(4):
        r = [i for i in range(4) if i != j]
        a, b, c = ax[r[0]], ax[r[1]], ax[r[2]]
        det = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
               + a[2] * (b[0] * c[1] - b[1] * c[0]))
        m[j] = det if j % 2 == 0 else -det
        big = max(big, abs(m[j]))
    pos = True
    neg = True
    small = _BIG
    for j in range(4):
        pos = pos and m[j] > 0
        neg = neg and m[j] < 0
        small = min(small, abs(m[j]))
    if not (pos or neg) or small <= 1e-9 * max(big, 1e-300):
        return np.pi
    worst = 0.0
    for j in range(4):
        r = [i for i in range(4) if i != j]
        p, q, s = ax[r[0]], ax[r[1]], ax[r[2]]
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
    ang = np.empty(3)
    for i in range(3):
        ang[i] = np.arctan2(ax[i, 1], ax[i, 0])
    ang.sort()
    g = max(ang[1] - ang[0], ang[2] - ang[1], ang[0] + 2 * np.pi - ang[2])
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
        hopeless = False
        for y in range(dirs.shape[0]):
            allbelow = True
            for i in range(k):
                v = 0.0
                for dd in range(D):
                    v += dirs[y, dd] * axis[tuples[t, i], 0, dd]
                if v > thr:
                    allbelow = False
                    break
            if allbelow:
                hopeless = True
                break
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
# Chebyshev LPs, assembled in place


@nb.njit(cache=True, nogil=True)
def _cheb_range(A, b, cap, lo, hi, status, radius, centre):
    M = A.shape[1]
    N = A.shape[2]
    W = np.zeros((M + 1, N + 1))
    bw = np.empty(M + 1)
    cw = np.zeros(N + 1)
    x = np.empty(N + 1)
    d = np.empty(N + 1)
    tmp = np.empty(N + 1)
    pc = np.empty(N + 1)
    r = np.empty(M + 1)
    s = np.empty(M + 1)
    active = np.empty(N + 1, dtype=np.int64)
    isact = np.empty(M + 1, dtype=np.bool_)
    Q = np.empty((N + 1, N + 1))
    B = np.empty((N + 1, N + 1))
    cols = np.empty(N, dtype=np.int64)
    rows = np.empty(M, dtype=np.int64)
    norm = np.empty(M)
    for p in range(lo, hi):
        # used columns and real rows
        n = 0
        for j in range(N):
            used = False
            for i in range(M):
                if A[p, i, j] != 0.0:
                    used = True
                    break
            if used:
                cols[n] = j
                n += 1
        m = 0
        empty = False
        r0 = cap
        for i in range(M):
            t = 0.0
            for j in range(n):
                v = A[p, i, cols[j]]
                t += v * v
            t = np.sqrt(t)
            if t > _ZERO_ROW:
                rows[m] = i
                norm[m] = t
                r0 = min(r0, b[p, i] / t)
                m += 1
            elif b[p, i] < -_ZERO_ROW:
                # a constant row (rounding may leave ~1e-17 coefficients) that fails
                empty = True
        for j in range(N):
            centre[p, j] = 0.0
        if empty:
            status[p] = 1
            radius[p] = -np.inf
            continue
        r0 -= 1.0
        for a in range(m):
            i = rows[a]
            for j in range(n):
                W[a, j] = A[p, i, cols[j]]
            W[a, n] = norm[a]
            bw[a] = b[p, i] - norm[a] * r0
        for j in range(n):
            W[m, j] = 0.0
            cw[j] = 0.0
        W[m, n] = 1.0
        bw[m] = cap - r0
        cw[n] = 1.0
        st, v = solve_max(W, bw, cw, m + 1, n + 1, x, r, s, d, tmp, pc, active, isact, Q, B)
        cw[n] = 0.0
        if st == 1 and not (r0 + v <= cap + 1e-9):
            st = -1  # numerical breakdown: let the reference decide
        status[p] = st
        if st == 1:
            radius[p] = r0 + v
            for j in range(n):
                centre[p, cols[j]] = x[j]


@nb.njit(cache=True, parallel=True)
def cheb_batch(A, b, cap, status, radius, centre):
    """Chebyshev LPs of padded problems (zero rows and columns ignored).

    status 1: solved (radius -inf when a zero row has b < 0); else the
    caller asks HiGHS.
    """
    k = A.shape[0]
    chunk = 32
    nchunks = (k + chunk - 1) // chunk
    for ch in nb.prange(nchunks):
        lo = ch * chunk
        _cheb_range(A, b, cap, lo, min(k, lo + chunk), status, radius, centre)


@nb.njit(cache=True, nogil=True)
def _pair_range(Ar, br, start, pa, pb, map_a, map_b, width, cap, lo, hi, status, radius,
                centre):
    """Joint Chebyshev LPs of piece pairs: rows of pa and pb (ragged storage
    ``Ar[start[p]:start[p+1]]``) placed on joint columns by the maps."""
    maxrows = 0
    for p in range(start.shape[0] - 1):
        maxrows = max(maxrows, start[p + 1] - start[p])
    M = 2 * maxrows
    V = Ar.shape[1]
    A = np.zeros((1, M, width))
    b = np.ones((1, M))
    st = np.zeros(1, dtype=np.int8)
    rad = np.zeros(1)
    cen = np.zeros((1, width))
    for t in range(lo, hi):
        for i in range(M):
            b[0, i] = 1.0
            for j in range(width):
                A[0, i, j] = 0.0
        row = 0
        for side in range(2):
            p = pa[t] if side == 0 else pb[t]
            for rr in range(start[p], start[p + 1]):
                for v in range(V):
                    c = map_a[t, v] if side == 0 else map_b[t, v]
                    if c >= 0:
                        A[0, row, c] += Ar[rr, v]
                b[0, row] = br[rr]
                row += 1
        _cheb_range(A, b, cap, 0, 1, st, rad, cen)
        status[t] = st[0]
        radius[t] = rad[0]
        for j in range(width):
            centre[t, j] = cen[0, j]


@nb.njit(cache=True, parallel=True)
def cheb_pairs(Ar, br, start, pa, pb, map_a, map_b, width, cap, status, radius, centre):
    k = pa.shape[0]
    chunk = 32
    nchunks = (k + chunk - 1) // chunk
    for ch in nb.prange(nchunks):
        lo = ch * chunk
        _pair_range(Ar, br, start, pa, pb, map_a, map_b, width, cap, lo, min(k, lo + chunk),
                    status, radius, centre)


@nb.njit(cache=True, nogil=True)
def _fixed_range(Ar, br, start, piece, fixval, freemap, width, cap, lo, hi, status, radius,
                 centre):
    """Chebyshev LPs of single pieces with some variables fixed: variable v
    of the piece goes to column ``freemap[t, v]``, or is fixed at
    ``fixval[t, v]`` where the map is -1."""
    maxrows = 0
    for p in range(start.shape[0] - 1):
        maxrows = max(maxrows, start[p + 1] - start[p])
    V = Ar.shape[1]
    A = np.zeros((1, maxrows, width))
    b = np.ones((1, maxrows))
    st = np.zeros(1, dtype=np.int8)
    rad = np.zeros(1)
    cen = np.zeros((1, width))
    for t in range(lo, hi):
        for i in range(maxrows):
            b[0, i] = 1.0
            for j in range(width):
                A[0, i, j] = 0.0
        p = piece[t]
        row = 0
        for rr in range(start[p], start[p + 1]):
            rhs = br[rr]
            for v in range(V):
                c = freemap[t, v]
                if c >= 0:
                    A[0, row, c] += Ar[rr, v]
                else:
                    rhs -= Ar[rr, v] * fixval[t, v]
            b[0, row] = rhs
            row += 1
        _cheb_range(A, b, cap, 0, 1, st, rad, cen)
        status[t] = st[0]
        radius[t] = rad[0]
        for j in range(width):
            centre[t, j] = cen[0, j]


@nb.njit(cache=True, parallel=True)
def cheb_fixed(Ar, br, start, piece, fixval, freemap, width, cap, status, radius, centre):
    k = piece.shape[0]
    chunk = 32
    nchunks = (k + chunk - 1) // chunk
    for ch in nb.prange(nchunks):
        lo = ch * chunk
        _fixed_range(Ar, br, start, piece, fixval, freemap, width, cap, lo, min(k, lo + chunk),
                     status, radius, centre)
