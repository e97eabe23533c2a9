"""The primal simplex shared by the two compiled solvers: the force-closure
kernel (:mod:`regrasp.kernels.closure`, one depth LP per grasp, docs/design.md
§5) and the small dense LPs (:mod:`regrasp.kernels.lp`, Chebyshev centres of
the continuous graph, docs/design.md §7).

Both solve ``max c . x  s.t.  row_j . x <= b_j`` (j < m) over n free
variables with every ``b_j > 0``, so ``x = 0`` is strictly feasible and no
phase 1 is needed. :func:`solve` runs the phases, each inlined into the
caller (numba ``inline="always"``) so that sizes the caller knows at compile
time (the FC kernel's wrench dimension) stay known:

- **crash** (:func:`crash`): from ``x = 0`` to a vertex, the objective never
  decreasing; serves both kernels' start, and its failures are answers
  (unbounded: not force closure; no vertex: rank deficient). Steps:
  :func:`crash_direction` (with :func:`null_direction`), :func:`ratio`,
  :func:`step`, :func:`orthogonalise` and :func:`add_row`.
- **basis** (:func:`basis`, :func:`invert`): the inverse ``B`` of the n
  active rows at that vertex, which the pivots keep up to date.
- **pivots** (:func:`pivots`): vertex to vertex until optimal. Pricing and
  Bland's switch (:func:`leaving`), the edge (:func:`direction`), the ratio
  test (:func:`ratio`), the move (:func:`step`), the basis update
  (:func:`replace`, :func:`swap`); the termination checks (optimal,
  unbounded, the caller's early stop, a singular pivot,
  :data:`constants.MAX_PIVOTS`).

What stays with each caller: how its rows are stored (the ``products`` and
``row`` functions it passes in), the start slacks ``r = b``, the early stop
(the FC kernel stops once the objective proves the grasp not force closure)
and the optimum, recomputed from ``B`` and checked against the caller's own
tolerance.
"""

import numpy as np

from .. import constants
from . import njit

_LAMBDA_EPS = constants.LAMBDA_EPS
_PIVOT_EPS = constants.PIVOT_EPS
_BLAND_AFTER = constants.BLAND_AFTER
_MAX_PIVOTS = constants.MAX_PIVOTS
_BIG = 1e300
#: Fast-math flags of the loops over all m rows (the ratio test, the FC
#: kernel's products): they run millions of times, and reassociation lets the
#: short dot products and the min reduction vectorise (no inf/nan
#: assumptions). Only functions compiled on their own (not inlined) keep them.
FASTMATH = {'reassoc', 'contract', 'nsz', 'arcp'}


@njit(nogil=True, inline="always")
def solve(products, row, R, c, m, n, stop, thr, relative, x, r, s, d, tmp, pc, active, isact,
          Q, B):
    """The LP ``max c . x  s.t.  row_j . x <= b_j`` (j < m, n variables) from
    ``x = 0``: :func:`crash`, :func:`basis`, :func:`pivots`.

    The rows are the caller's: ``products(R, m, n, d, s)`` writes
    ``s_j = row_j . d`` for every row, ``row(R, n, j, out)`` copies row j into
    out (numba dispatchers; the calls are direct). The caller sets the start:
    ``r`` the slacks ``b`` of the m rows, ``isact`` all False.

    Parameters
    ----------
    stop, thr
        With ``stop`` (a constant of the caller), give up as soon as the
        objective reaches ``thr``.
    relative
        The crash's Gram-Schmidt breakdown test is relative to the new row's
        norm (else absolute).
    x, d, tmp, pc : (n,) work; r, s : (m,) work; active : (n,) int work;
    isact : (m,) bool work; Q, B : (n, n) work.

    Returns
    -------
    status : int
        1 optimal (``B`` the inverse of the optimal vertex's active rows
        ``active``), 0 unbounded, no vertex (a line in the feasible set) or
        the early stop, -1 a numerical failure (a dependent row, a singular
        basis or pivot, more than :data:`constants.MAX_PIVOTS` pivots).
    """
    st = crash(products, row, R, c, m, n, stop, thr, relative, x, r, s, d, tmp, pc, active,
               isact, Q)
    if st != 1:
        return st
    if not basis(row, R, n, active, tmp, Q, B):
        return -1
    return pivots(products, row, R, c, m, n, stop, thr, x, r, s, d, tmp, active, isact, B)


@njit(nogil=True, inline="always")
def crash(products, row, R, c, m, n, stop, thr, relative, x, r, s, d, tmp, pc, active, isact,
          Q):
    """Crash phase: from ``x = 0`` to a vertex, the objective ``c . x`` never
    decreasing. Each step moves along the objective projected off the rows
    met so far (kept orthonormal in Q), or along their null space when the
    objective lies in their span, until a new row blocks. Status as
    :func:`solve`'s (1: a vertex, its rows in ``active``)."""
    cn2 = 0.0
    for i in range(n):
        x[i] = 0.0
        pc[i] = c[i]
        cn2 += c[i] * c[i]
    k = 0
    while k < n:
        flat = crash_direction(pc, Q, k, n, cn2, tmp, d)
        products(R, m, n, d, s)
        jin, alpha = ratio(m, r, s, isact)
        if jin < 0 and flat:
            for i in range(n):
                d[i] = -d[i]
            for j in range(m):
                s[j] = -s[j]
            jin, alpha = ratio(m, r, s, isact)
        if jin < 0:
            return 0
        obj = step(x, d, alpha, c, n, r, s, m, active, k, jin)
        if stop and obj >= thr:
            return 0
        if k == n - 1:
            # a vertex: the basis inverse needs no orthonormal basis
            active[k] = jin
            isact[jin] = True
            return 1
        row(R, n, jin, tmp)
        n2, x2 = orthogonalise(Q, k, n, tmp)
        if n2 <= (1e-24 * (1.0 + x2) if relative else 1e-24):
            return -1
        add_row(Q, k, n, tmp, n2, pc)
        active[k] = jin
        isact[jin] = True
        k += 1
    return 1


@njit(nogil=True, inline="always")
def basis(row, R, n, active, tmp, Q, B):
    """Basis phase: ``B`` = the inverse of the n active rows (Q is the
    working copy); False when they are singular."""
    for a in range(n):
        row(R, n, active[a], tmp)
        for i in range(n):
            Q[a, i] = tmp[i]
    return invert(Q, B, n)


@njit(nogil=True, inline="always")
def pivots(products, row, R, c, m, n, stop, thr, x, r, s, d, tmp, active, isact, B):
    """Pivot phase: vertex to vertex until no active row's multiplier is
    negative (Dantzig's rule, Bland's after :data:`constants.BLAND_AFTER`
    pivots, so that a cycle ends). Status as :func:`solve`'s."""
    it = 0
    while True:
        kout = leaving(B, c, n, active, it >= _BLAND_AFTER)
        if kout < 0:
            return 1
        inv = direction(B, kout, n, d)
        products(R, m, n, d, s)
        jin, alpha = ratio(m, r, s, isact)
        if jin < 0:
            return 0
        obj = step(x, d, alpha, c, n, r, s, m, active, n, jin)
        r[active[kout]] = alpha * inv  # row kout . d = -inv
        if stop and obj >= thr:
            return 0
        row(R, n, jin, tmp)
        if not replace(B, tmp, kout, n):
            return -1
        swap(active, isact, kout, jin)
        it += 1
        if it > _MAX_PIVOTS:
            return -1


# ---------------------------------------------------------------------------
# Crash steps


@njit(nogil=True, inline="always")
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


@njit(nogil=True, inline="always")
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


@njit(nogil=True, inline="always")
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


@njit(nogil=True, inline="always")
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


# ---------------------------------------------------------------------------
# Basis steps


@njit(nogil=True, inline="always")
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


# ---------------------------------------------------------------------------
# Pivot steps (the ratio test and the move serve the crash too)


@njit(nogil=True, inline="always")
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


@njit(nogil=True, inline="always")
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


@njit(nogil=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def ratio(m, r, s, isact):
    """Ratio test: the non-active row j < m with ``s_j > 0`` that blocks first
    along the edge (``s_j``: row j's rate of change, ``r_j``: its slack), and
    the step length; (-1, 0.0) when no row blocks.

    Branch-free over the rows (random data would mispredict every branch);
    ties go to the smallest row index, which Bland's rule needs. A function
    of its own, not inlined: it keeps the fast-math flags its callers lack
    (measured: the LP kernel solves 10-50% more LPs per second with it than
    with its former branching loop). error_model='numpy': a division by zero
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


@njit(nogil=True, inline="always")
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


@njit(nogil=True, inline="always")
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


@njit(nogil=True, inline="always")
def swap(active, isact, kout, jin):
    """Row jin takes the place of active row kout."""
    isact[active[kout]] = False
    active[kout] = jin
    isact[jin] = True
