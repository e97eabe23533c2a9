"""Compiled (numba) solver for many small dense LPs (docs/design.md §7); see :mod:`regrasp.continuous.lp`.

Private: call :func:`regrasp.continuous.lp.chebyshev_batch`. Each problem is

    max c . x   s.t.   A x <= b,   x free,   with b > 0,

so ``x = 0`` is strictly feasible and the primal simplex of :mod:`.simplex`
needs no phase 1: its crash walks from the origin to a vertex (the objective
never decreasing), its pivots go from vertex to vertex (Dantzig's rule,
Bland's after :data:`constants.BLAND_AFTER` pivots). What stays here: the
rows as ``A``'s rows (:func:`_products`, :func:`_row`), the start slacks
``b``, and the optimum ``x = B b_act`` checked against every row. The
problems must have a vertex (a feasible set without lines) and a bounded
objective; a problem without one comes back with status 0, a numerical
failure with status -1 (the caller asks HiGHS).

This is the continuous switching graph's workhorse (its Chebyshev LPs:
:func:`cheb_one` assembles each in place, zero rows and columns skipped,
:func:`fill_pair` and :func:`fill_fixed` the pairs and fixed variables of
the edge search): thousands of LPs of 10 to 20 variables, where HiGHS'
per-call cost would dominate.
"""

import numba as nb
import numpy as np

from . import simplex as _simplex
from . import njit

#: Rows whose coefficients have a norm below this are constant rows (the
#: problems are posed in units of the object's size, coefficients O(1)).
_ZERO_ROW = 1e-9


@njit(nogil=True, inline="always")
def _products(A, m, n, d, s):
    """s = A d over the first m rows (each row's rate of change along d): the
    simplex phases' ``products``, inlined."""
    for j in range(m):
        t = 0.0
        for i in range(n):
            t += A[j, i] * d[i]
        s[j] = t


@njit(nogil=True, inline="always")
def _row(A, n, j, out):
    """Row j of A into out: the simplex phases' ``row``, inlined."""
    for i in range(n):
        out[i] = A[j, i]


@njit(nogil=True, error_model="numpy", _nrt=False)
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
    st = _simplex.solve(_products, _row, A, c, m, n, False, 0.0, True, x, r, s, d, tmp, pc,
                        active, isact, Q, B)
    if st != 1:
        return st, 0.0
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


@njit(nogil=True)
def simplex_work(M, N):
    """Work arrays of :func:`solve_max` for up to M rows and N variables, in
    its order: x, r, s, d, tmp, pc, active, isact, Q, B."""
    return (np.empty(N), np.empty(M), np.empty(M), np.empty(N), np.empty(N), np.empty(N),
            np.empty(N, dtype=np.int64), np.empty(M, dtype=np.bool_), np.empty((N, N)),
            np.empty((N, N)))


@njit(nogil=True)
def _range(A, b, c, m, n, lo, hi, status, value, xs):
    x, r, s, d, tmp, pc, active, isact, Q, B = simplex_work(A.shape[1], A.shape[2])
    for p in range(lo, hi):
        st, v = solve_max(A[p], b[p], c[p], m[p], n[p], x, r, s, d, tmp, pc, active, isact, Q,
                          B)
        status[p] = st
        value[p] = v
        for i in range(n[p]):
            xs[p, i] = x[i]


@njit(parallel=True)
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
# Chebyshev LPs, assembled in place


@njit(nogil=True)
def cheb_work(M, N):
    """Work arrays of :func:`cheb_one` for up to M rows and N variables."""
    x, r, s, d, tmp, pc, active, isact, Q, B = simplex_work(M + 1, N + 1)
    return (np.zeros((M + 1, N + 1)), np.empty(M + 1), np.zeros(N + 1), x, d, tmp, pc, r, s,
            active, isact, Q, B, np.empty(N, dtype=np.int64), np.empty(M, dtype=np.int64),
            np.empty(M))


@njit(nogil=True)
def used_columns(A, cols):
    """The columns of A with a non-zero into ``cols``; returns how many."""
    n = 0
    for j in range(A.shape[1]):
        for i in range(A.shape[0]):
            if A[i, j] != 0.0:
                cols[n] = j
                n += 1
                break
    return n


@njit(nogil=True)
def cheb_one(A, b, cap, work, centre):
    """The Chebyshev LP of ``A (M, N) z <= b`` (zero rows and columns skipped).

    Writes the centre into ``centre`` (N,) and returns (status, radius):
    status 1 solved (radius -inf when a constant row fails), else the caller
    asks HiGHS.
    """
    W, bw, cw, x, d, tmp, pc, r, s, active, isact, Q, B, cols, rows, norm = work
    M = A.shape[0]
    N = A.shape[1]
    # used columns and real rows
    n = used_columns(A, cols)
    m = 0
    empty = False
    r0 = cap
    for i in range(M):
        t = 0.0
        for j in range(n):
            v = A[i, cols[j]]
            t += v * v
        t = np.sqrt(t)
        if t > _ZERO_ROW:
            rows[m] = i
            norm[m] = t
            r0 = min(r0, b[i] / t)
            m += 1
        elif b[i] < -_ZERO_ROW:
            # a constant row (rounding may leave ~1e-17 coefficients) that fails
            empty = True
    for j in range(N):
        centre[j] = 0.0
    if empty:
        return 1, -np.inf
    r0 -= 1.0
    for a in range(m):
        i = rows[a]
        for j in range(n):
            W[a, j] = A[i, cols[j]]
        W[a, n] = norm[a]
        bw[a] = b[i] - norm[a] * r0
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
    if st != 1:
        return st, 0.0
    for j in range(n):
        centre[cols[j]] = x[j]
    return 1, r0 + v


@njit(nogil=True)
def _cheb_range(A, b, cap, lo, hi, status, radius, centre):
    work = cheb_work(A.shape[1], A.shape[2])
    for p in range(lo, hi):
        status[p], radius[p] = cheb_one(A[p], b[p], cap, work, centre[p])


@njit(parallel=True)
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


# ---------------------------------------------------------------------------
# LPs over ragged rows: ``Ar[start[p]:start[p+1]], br[...]`` are problem p's rows


@njit(nogil=True)
def max_rows(start):
    out = 0
    for p in range(start.shape[0] - 1):
        out = max(out, start[p + 1] - start[p])
    return out


@njit(nogil=True)
def _padding(A, b):
    """Every row a padding row (zero, b = 1)."""
    for i in range(A.shape[0]):
        b[i] = 1.0
        for j in range(A.shape[1]):
            A[i, j] = 0.0


@njit(nogil=True)
def fill_pair(Ar, br, start, pa, pb, map_a, map_b, A, b):
    """Rows of pieces pa and pb into A (M, width), b (M,): variable v of pa
    goes to column ``map_a[v]`` (of pb: ``map_b[v]``; -1 drops it)."""
    _padding(A, b)
    V = Ar.shape[1]
    row = 0
    for side in range(2):
        p = pa if side == 0 else pb
        for rr in range(start[p], start[p + 1]):
            for v in range(V):
                c = map_a[v] if side == 0 else map_b[v]
                if c >= 0:
                    A[row, c] += Ar[rr, v]
            b[row] = br[rr]
            row += 1


@njit(nogil=True)
def fill_fixed(Ar, br, start, p, fixval, freemap, A, b):
    """Rows of piece p into A (M, width), b (M,): variable v goes to column
    ``freemap[v]``, or is fixed at ``fixval[v]`` where the map is -1."""
    _padding(A, b)
    V = Ar.shape[1]
    row = 0
    for rr in range(start[p], start[p + 1]):
        rhs = br[rr]
        for v in range(V):
            c = freemap[v]
            if c >= 0:
                A[row, c] += Ar[rr, v]
            else:
                rhs -= Ar[rr, v] * fixval[v]
        b[row] = rhs
        row += 1


@njit(parallel=True)
def cheb_pairs(Ar, br, start, pa, pb, map_a, map_b, width, cap, status, radius, centre):
    """Joint Chebyshev LPs of piece pairs (:func:`fill_pair`)."""
    k = pa.shape[0]
    chunk = 32
    nchunks = (k + chunk - 1) // chunk
    M = 2 * max_rows(start)
    for ch in nb.prange(nchunks):
        lo = ch * chunk
        A = np.zeros((M, width))
        b = np.ones(M)
        work = cheb_work(M, width)
        for t in range(lo, min(k, lo + chunk)):
            fill_pair(Ar, br, start, pa[t], pb[t], map_a[t], map_b[t], A, b)
            status[t], radius[t] = cheb_one(A, b, cap, work, centre[t])


@njit(parallel=True)
def cheb_fixed(Ar, br, start, piece, fixval, freemap, width, cap, status, radius, centre):
    """Chebyshev LPs of single pieces with some variables fixed (:func:`fill_fixed`)."""
    k = piece.shape[0]
    chunk = 32
    nchunks = (k + chunk - 1) // chunk
    M = max_rows(start)
    for ch in nb.prange(nchunks):
        lo = ch * chunk
        A = np.zeros((M, width))
        b = np.ones(M)
        work = cheb_work(M, width)
        for t in range(lo, min(k, lo + chunk)):
            fill_fixed(Ar, br, start, piece[t], fixval[t], freemap[t], A, b)
            status[t], radius[t] = cheb_one(A, b, cap, work, centre[t])
