"""Chebyshev centres of many small polytopes: a compiled batch and HiGHS.

The continuous switching graph (:mod:`regrasp.continuous`) asks one
question thousands of times: does the polytope ``{z : A z <= b}`` have an
interior, and where is a point deep inside it? Both come from the Chebyshev
LP

    max r   s.t.   a_j . z + |a_j| r <= b_j   (every row j),   r <= cap,

whose optimum ``r*`` is the radius of the largest ball inside the polytope
(capped) and whose ``z*`` is its centre. ``r* > 0`` means a full-dimensional
polytope, ``r* = 0`` a flat one, ``r* < 0`` an empty one (``-r*`` is then how
far the rows are from agreeing).

:func:`chebyshev_batch` solves padded batches with the compiled simplex of
:mod:`regrasp._lp` and hands any problem it cannot settle to
:func:`chebyshev_reference` (HiGHS), which is also what the tests compare it
with. Rows whose ``a_j`` is zero are padding (their ``b_j`` must be >= 0).
"""

import numpy as np

from . import _lp

#: Default cap on the radius (problems are posed in units of the object's size).
CAP = 1.0


def _augment(A, b, cap):
    """Shifted augmented problem for the kernel: (A', b', r0)."""
    P, M, N = A.shape
    norm = np.linalg.norm(A, axis=2)
    real = norm > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(real, b / np.where(real, norm, 1.0), np.inf)
    r0 = np.minimum(ratio.min(axis=1), cap) - 1.0
    Aa = np.zeros((P, M + 1, N + 1))
    Aa[:, :M, :N] = A
    Aa[:, :M, N] = norm
    Aa[:, M, N] = 1.0
    ba = np.empty((P, M + 1))
    ba[:, :M] = b - norm * r0[:, None]
    ba[:, M] = cap - r0
    return Aa, ba, r0


def chebyshev_batch(A, b, n=None, cap=CAP, reference=False):
    """Chebyshev radius and centre of each polytope ``A[p] z <= b[p]``.

    Parameters
    ----------
    A : (P, M, N) float
        Rows, zero rows for padding.
    b : (P, M) float
    n : (P,) int or None
        Variables actually used by each problem (the rest of its columns
        must be zero); all N when None.
    cap : float
        Upper bound on the radius (> 0).
    reference : bool
        Solve every problem with HiGHS instead (for tests and benchmarks).

    Returns
    -------
    radius : (P,) float64
        ``r*`` (``-inf`` when HiGHS finds the LP infeasible, which the
        Chebyshev LP never is unless a padding row has ``b < 0``).
    centre : (P, N) float64
        ``z*`` (zeros beyond ``n[p]``).
    fallback : int
        How many problems the kernel handed to HiGHS.
    """
    A = np.asarray(A, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    P, M, N = A.shape
    if b.shape != (P, M):
        raise ValueError(f"b must be {(P, M)}, got {b.shape}")
    if not (np.isfinite(A).all() and np.isfinite(b).all()):
        raise ValueError("A and b must be finite")
    cap = float(cap)
    n = np.full(P, N, dtype=np.int64) if n is None else np.asarray(n, dtype=np.int64)
    radius = np.zeros(P)
    centre = np.zeros((P, N))
    if P == 0:
        return radius, centre, 0
    norm = np.linalg.norm(A, axis=2)
    # a zero row with b < 0 is a constant constraint that fails: empty
    empty = ((norm == 0) & (b < 0)).any(axis=1)
    if empty.any():
        b = np.where((norm == 0) & (b < 0), 1.0, b)
    if reference:
        todo = np.arange(P)
    else:
        Aa, ba, r0 = _augment(A, b, cap)
        # the kernel sees the variables 0..n-1 and r: move r to column n
        if (n != N).any():
            idx = np.arange(N + 1)[None, :].repeat(P, axis=0)
            cols = np.where(idx < n[:, None], idx, np.where(idx == n[:, None], N, idx - 1))
            Aa = np.take_along_axis(Aa, cols[:, None, :], axis=2)
        c = np.zeros((P, N + 1))
        c[np.arange(P), n] = 1.0
        status, value, x = _lp.solve_batch(Aa, ba, c, np.full(P, M + 1), n + 1)
        ok = status == 1
        radius[ok] = r0[ok] + value[ok]
        mask = np.arange(N)[None, :] < n[:, None]
        centre[ok] = np.where(mask[ok], x[ok, :N], 0.0)
        todo = np.flatnonzero(~ok)
    todo = todo[~empty[todo]]
    for p in todo:
        k = int(n[p])
        radius[p], centre[p, :k] = chebyshev_reference(A[p, :, :k], b[p], cap)
    radius[empty] = -np.inf
    centre[empty] = 0.0
    return radius, centre, 0 if reference else len(todo)


def _highs_max(A, b, c):
    """``max c.x  s.t.  A x <= b``, x free, by HiGHS: (model status, objective, x)."""
    import highspy

    from .closure import _LP

    A = np.asarray(A, dtype=np.float64)
    M, N = A.shape
    inf = highspy.kHighsInf
    lp = highspy.HighsLp()
    lp.num_col_ = N
    lp.num_row_ = M
    lp.sense_ = highspy.ObjSense.kMaximize
    lp.col_cost_ = np.asarray(c, dtype=np.float64)
    lp.col_lower_ = np.full(N, -inf)
    lp.col_upper_ = np.full(N, inf)
    lp.row_lower_ = np.full(M, -inf)
    lp.row_upper_ = np.asarray(b, dtype=np.float64)
    cols = A.T
    nz = cols != 0
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.r_[0, np.cumsum(nz.sum(axis=1))].astype(np.int32)
    lp.a_matrix_.index_ = np.nonzero(nz)[1].astype(np.int32)
    lp.a_matrix_.value_ = cols[nz].astype(np.float64)
    h = _LP.highs()
    h.clearSolver()
    h.passModel(lp)
    h.run()
    status = h.getModelStatus()
    x = np.asarray(h.getSolution().col_value, dtype=np.float64)
    return status, h, x


def chebyshev_reference(A, b, cap=CAP):
    """The Chebyshev LP of one polytope, solved by HiGHS.

    Parameters
    ----------
    A : (M, N) float
    b : (M,) float
    cap : float

    Returns
    -------
    radius : float
    centre : (N,) float64
    """
    import highspy

    A = np.asarray(A, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    M, N = A.shape
    full = np.zeros((M + 1, N + 1))
    full[:M, :N] = A
    full[:M, N] = np.linalg.norm(A, axis=1)
    full[M, N] = 1.0
    status, h, sol = _highs_max(full, np.r_[b, float(cap)], np.r_[np.zeros(N), 1.0])
    if status == highspy.HighsModelStatus.kOptimal:
        return float(sol[N]), sol[:N].copy()
    if status == highspy.HighsModelStatus.kInfeasible:
        return float("-inf"), np.zeros(N)
    raise RuntimeError(f"HiGHS could not solve the Chebyshev LP: {h.modelStatusToString(status)}")


def maximize_batch(A, b, c, n=None):
    """``max c[p] . z  s.t.  A[p] z <= b[p]`` for problems whose origin is
    strictly feasible (``b > 0``) and whose feasible sets are bounded.

    Parameters
    ----------
    A : (P, M, N) float
    b : (P, M) float, > 0
    c : (P, N) float
    n : (P,) int or None
        Variables used (the rest of the columns zero).

    Returns
    -------
    value : (P,) float64
    x : (P, N) float64
    """
    A = np.ascontiguousarray(A, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    c = np.ascontiguousarray(c, dtype=np.float64)
    P, M, N = A.shape
    n = np.full(P, N, dtype=np.int64) if n is None else np.asarray(n, dtype=np.int64)
    status, value, x = _lp.solve_batch(A, b, c, np.full(P, M), n)
    for p in np.flatnonzero(status != 1):
        value[p], x[p] = _maximize_reference(A[p, :, :n[p]], b[p], c[p, :n[p]], N)
    return value, x


def _maximize_reference(A, b, c, N):
    import highspy

    status, h, sol = _highs_max(A, b, c)
    if status != highspy.HighsModelStatus.kOptimal:
        raise RuntimeError(f"HiGHS could not solve an LP: {h.modelStatusToString(status)}")
    x = np.zeros(N)
    x[:len(sol)] = sol
    return float(h.getInfo().objective_function_value), x
