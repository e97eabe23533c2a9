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
:mod:`regrasp.kernels.lp` (assembled in place: zero rows and columns skipped) and
hands any problem it cannot settle to :func:`chebyshev_reference` (HiGHS),
which is also what the tests compare it with.
"""

import numpy as np

from ..kernels import lp as _lp

#: Default cap on the radius (problems are posed in units of the object's size).
CAP = 1.0


def chebyshev_batch(A, b, n=None, cap=CAP, reference=False):
    """Chebyshev radius and centre of each polytope ``A[p] z <= b[p]``.

    Parameters
    ----------
    A : (P, M, N) float
        Rows; zero rows pad, zero columns are unused variables. A row whose
        coefficients have a norm below ``_lp._ZERO_ROW`` is a constant row.
    b : (P, M) float
    n : (P,) int or None
        Variables used by each problem (the rest of its columns must be
        zero); checked when given, else found from the zero columns.
    cap : float
        Upper bound on the radius (> 0).
    reference : bool
        Solve every problem with HiGHS instead (for tests and benchmarks).

    Returns
    -------
    radius : (P,) float64
        ``r*``; ``-inf`` when a constant row fails (the polytope is empty), and for a
        problem no HiGHS attempt settles (:data:`unsolved` counts them).
    centre : (P, N) float64
        ``z*`` (zeros in unused columns).
    fallback : int
        How many problems the kernel handed to HiGHS.
    """
    global unsolved
    A = np.ascontiguousarray(A, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    P, M, N = A.shape
    if b.shape != (P, M):
        raise ValueError(f"b must be {(P, M)}, got {b.shape}")
    if not (np.isfinite(A).all() and np.isfinite(b).all()):
        raise ValueError("A and b must be finite")
    if n is not None and any(A[p, :, int(k):].any() for p, k in enumerate(n)):
        raise ValueError("columns beyond n must be zero")
    cap = float(cap)
    radius = np.zeros(P)
    centre = np.zeros((P, N))
    if P == 0:
        return radius, centre, 0
    if reference:
        todo = np.arange(P)
    else:
        status = np.zeros(P, dtype=np.int8)
        _lp.cheb_batch(A, b, cap, status, radius, centre)
        todo = np.flatnonzero(status != 1)
    for p in todo:
        used = np.flatnonzero(A[p].any(axis=0))
        real = np.linalg.norm(A[p][:, used], axis=1) > _lp._ZERO_ROW
        centre[p] = 0.0
        if (b[p][~real] < -_lp._ZERO_ROW).any():
            radius[p] = -np.inf
            continue
        try:
            radius[p], c = chebyshev_reference(A[p][real][:, used], b[p][real], cap)
        except Unsolved:  # counted, and taken as empty: a piece or join dropped
            unsolved += 1
            radius[p] = -np.inf
            continue
        if np.isfinite(radius[p]):
            centre[p, used] = c
        else:
            radius[p] = -np.inf
    return radius, centre, 0 if reference else len(todo)


#: HiGHS settings tried in turn on a Chebyshev LP whose status is neither optimal nor
#: infeasible (HiGHS's "Unknown" on badly scaled rows): as posed, then with every row
#: divided by its norm (the same polytope and optimum), then with presolve, then by the
#: interior point method.
ATTEMPTS = ("as posed", "rows normalised", "presolve", "ipm")


class Unsolved(RuntimeError):
    """A Chebyshev LP that HiGHS settled under none of :data:`ATTEMPTS`."""


#: Chebyshev LPs of this process that no attempt settled (:func:`chebyshev_batch` counts
#: each as an empty polytope: a piece or a join dropped, never a claim).
unsolved = 0


def _highs_max(A, b, c, options=None):
    """``max c.x  s.t.  A x <= b``, x free, by HiGHS: (model status, objective, x);
    ``options`` (HiGHS option names and values) hold for this solve only."""
    import highspy

    from ..grasp.closure import _LP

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
    saved = {k: h.getOptionValue(k)[1] for k in (options or {})}
    try:
        for k, v in (options or {}).items():
            h.setOptionValue(k, v)
        h.passModel(lp)
        h.run()
    finally:
        for k, v in saved.items():
            h.setOptionValue(k, v)
    status = h.getModelStatus()
    x = np.asarray(h.getSolution().col_value, dtype=np.float64)
    return status, h, x


def chebyshev_reference(A, b, cap=CAP):
    """The Chebyshev LP of one polytope, solved by HiGHS (each of :data:`ATTEMPTS` in
    turn until one gives optimal or infeasible).

    Parameters
    ----------
    A : (M, N) float
    b : (M,) float
    cap : float

    Returns
    -------
    radius : float
    centre : (N,) float64

    Raises
    ------
    Unsolved
        When no attempt settles it.
    """
    import highspy

    A = np.asarray(A, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    M, N = A.shape
    norm = np.linalg.norm(A, axis=1)
    seen = []
    for attempt in ATTEMPTS:
        s = norm if attempt != "as posed" else np.ones(M)
        full = np.zeros((M + 1, N + 1))
        full[:M, :N] = A / s[:, None]
        full[:M, N] = norm / s
        full[M, N] = 1.0
        options = {"presolve": "on"} if attempt == "presolve" else \
            {"solver": "ipm"} if attempt == "ipm" else None
        status, h, sol = _highs_max(full, np.r_[b / s, float(cap)],
                                    np.r_[np.zeros(N), 1.0], options)
        if status == highspy.HighsModelStatus.kOptimal:
            return float(sol[N]), sol[:N].copy()
        if status == highspy.HighsModelStatus.kInfeasible:
            return float("-inf"), np.zeros(N)
        seen.append(f"{attempt}: {h.modelStatusToString(status)}")
    raise Unsolved(f"HiGHS could not solve the Chebyshev LP ({'; '.join(seen)})")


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
