"""Steps shared by the compiled simplex solvers (:mod:`regrasp.kernels.closure` for
the force-closure test, :mod:`regrasp.kernels.lp` for the small dense LPs).

Both keep the inverse ``B`` of the active rows (``n x n``) and pivot one
active row for another; these helpers are inlined into each (numba
``inline="always"``), so sizes the callers know at compile time stay known.
"""

import numba as nb
import numpy as np

from .. import constants

_LAMBDA_EPS = constants.LAMBDA_EPS
_PIVOT_EPS = constants.PIVOT_EPS
_BIG = 1e300
#: Fast-math flags of the loops over all rows (ratio test, products): they
#: run millions of times, and reassociation lets the short dot products and
#: the min reduction vectorise (no inf/nan assumptions).
FASTMATH = {'reassoc', 'contract', 'nsz', 'arcp'}


@nb.njit(cache=True, nogil=True, inline="always")
def invert(Q, B, n):
    """``B = Q^{-1}`` for the ``n x n`` active rows in ``Q`` (Gauss-Jordan with
    partial pivoting; Q is overwritten). False when Q is singular."""
    for a in range(n):
        for i in range(n):
            B[a, i] = 1.0 if a == i else 0.0
    for col in range(n):
        piv = col
        pv = abs(Q[col, col])
        for a in range(col + 1, n):
            if abs(Q[a, col]) > pv:
                pv = abs(Q[a, col])
                piv = a
        if pv < 1e-13:
            return False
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
    return True


@nb.njit(cache=True, nogil=True, inline="always")
def leaving(B, c, n, active, bland):
    """The active row to release (its multiplier ``c . B[:, a]`` most
    negative, or with ``bland`` the lowest-numbered negative one); -1 at the
    optimum. Column a of B keeps the other active rows tight and raises row
    a's value by one."""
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
    return kout


@nb.njit(cache=True, nogil=True, inline="always")
def direction(B, kout, n, d):
    """The unit edge direction ``d`` that releases active row kout; returns
    ``1 / |B[:, kout]|``."""
    dn2 = 0.0
    for i in range(n):
        d[i] = -B[i, kout]
        dn2 += d[i] * d[i]
    inv = 1.0 / np.sqrt(dn2)
    for i in range(n):
        d[i] *= inv
    return inv


@nb.njit(cache=True, nogil=True, inline="always")
def replace(B, row, kout, n):
    """Update B when active row kout is replaced by ``row``; False when the
    pivot is too small."""
    uk = 0.0
    for i in range(n):
        uk += row[i] * B[i, kout]
    if abs(uk) < 1e-14:
        return False
    for i in range(n):
        B[i, kout] /= uk
    for a in range(n):
        if a != kout:
            ua = 0.0
            for i in range(n):
                ua += row[i] * B[i, a]
            if ua != 0.0:
                for i in range(n):
                    B[i, a] -= ua * B[i, kout]
    return True


@nb.njit(cache=True, nogil=True, inline="always")
def null_direction(Q, k, n, tmp, d):
    """Into d, the coordinate axis with the largest part orthogonal to the
    first k rows of Q (orthonormal), that part; returns its squared norm."""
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
    return best


@nb.njit(cache=True, nogil=True, inline="always")
def orthogonalise(Q, k, n, tmp):
    """Gram-Schmidt ``tmp`` against the first k rows of Q (twice when the
    cancellation was severe); returns (|tmp|^2 after, |tmp|^2 before)."""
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
    return n2, x2


@nb.njit(cache=True, nogil=True, inline="always")
def add_row(Q, k, n, tmp, n2, pc):
    """Row k of Q becomes ``tmp / sqrt(n2)`` (orthogonalised), and ``pc`` is
    projected off it."""
    inv = 1.0 / np.sqrt(n2)
    dot = 0.0
    for i in range(n):
        Q[k, i] = tmp[i] * inv
        dot += Q[k, i] * pc[i]
    for i in range(n):
        pc[i] -= dot * Q[k, i]


@nb.njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def ratio(m, r, s, isact):
    """Ratio test: the non-active row j < m with ``s_j > 0`` that blocks first
    along the edge (``s_j``: row j's rate of change, ``r_j``: its slack), and
    the step length; (-1, 0.0) when no row blocks.

    Branch-free over the rows (random data would mispredict every branch);
    ties go to the smallest row index, which Bland's rule needs. Not inlined
    by numba: compiled on its own with the fast-math flags (LLVM inlines it),
    which its callers do not have. error_model='numpy': a division by zero
    gives inf instead of raising.
    """
    best = _BIG
    for j in range(m):
        sj = s[j]
        rj = max(r[j], 0.0)
        ok = (sj > _PIVOT_EPS) & (not isact[j])
        q = rj / sj if ok else _BIG
        best = min(best, q)
    if best >= _BIG:
        return -1, 0.0
    for j in range(m):
        sj = s[j]
        hit = (sj > _PIVOT_EPS) & (not isact[j]) & (max(r[j], 0.0) / sj == best)
        if hit:
            return j, best
    return -1, 0.0


@nb.njit(cache=True, nogil=True, inline="always")
def crash_direction(pc, Q, k, n, cn2, tmp, d):
    """The crash's next unit direction into d: the objective projected off
    the k active rows (``pc``), or, when that vanishes (the objective lies in
    their span), the null-space direction of :func:`null_direction`. Returns
    True in the second case (the objective is flat along d, so either sign
    may be taken)."""
    dn2 = 0.0
    for i in range(n):
        d[i] = pc[i]
        dn2 += d[i] * d[i]
    flat = dn2 <= 1e-22 * (1.0 + cn2)
    if flat:
        dn2 = null_direction(Q, k, n, tmp, d)
    inv = 1.0 / np.sqrt(dn2)
    for i in range(n):
        d[i] *= inv
    return flat


@nb.njit(cache=True, nogil=True, inline="always")
def step(x, d, alpha, c, n, r, s, m, active, k, jin):
    """Move ``x`` by ``alpha`` along d: the slacks follow (``r -= alpha s``),
    the k active rows and the entering row jin are set exactly tight.
    Returns the objective ``c . x`` at the new point."""
    obj = 0.0
    for i in range(n):
        x[i] += alpha * d[i]
        obj += c[i] * x[i]
    for j in range(m):
        r[j] -= alpha * s[j]  # active rows have s_j = 0 up to rounding
    for q in range(k):
        r[active[q]] = 0.0
    r[jin] = 0.0
    return obj


@nb.njit(cache=True, nogil=True, inline="always")
def swap(active, isact, kout, jin):
    """Row jin takes the place of active row kout."""
    isact[active[kout]] = False
    active[kout] = jin
    isact[jin] = True
