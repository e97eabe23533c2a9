"""Compiled (numba) force-closure kernel (docs/design.md §5); see :mod:`regrasp.grasp.closure`.

Private: call :func:`regrasp.grasp.closure.fc_batch`. The kernel solves, for each
grasp with centred wrenches ``x_j = w_j - m`` and ``c = -m``,

    gamma = max c . y  s.t.  x_j . y <= 1  (j < N),

by the dense primal simplex of :mod:`.simplex` over the ``D`` free
variables ``y``, started at the interior point ``y = 0``. What each phase
serves:

- pruning (here): the cheap necessary condition, the force parts in an open
  half-space, rejects a grasp with no LP (status 2);
- gathering (here): the centred wrenches ``X (D, N)``, a row per column, so
  that the products ``x_j . d`` over all rows (:func:`_dots`) vectorise;
- crash, basis, pivots (:func:`.simplex.solve`): reaching a vertex proves
  full rank (a crash that cannot is status 0); the objective only grows, so
  the grasp is rejected as soon as ``c . y >= 1`` (up to the depth
  tolerance; status 0); a cycle, a singular basis or too many pivots are
  status -1;
- optimum (here): the vertex recomputed as ``B 1`` and checked against every
  row; ``t* = (1 - gamma) / N`` (status 1), or -1 when it drifted off the
  feasible set.

Status: 1 force closure, 0 not, -1 undecided (the caller asks the reference
LP), 2 not force closure by the pruning (no LP run).

The sizes (wrench dimension ``D``, cone edges ``M``, fingers ``DG``) reach
the kernels as numba literals: each combination is compiled once (and
cached), with fixed trip counts that LLVM unrolls and vectorises; this is
several times faster than loops over run-time sizes.
"""

import numba as nb
import numpy as np
from numba import literally

from . import simplex as _simplex
from . import call_literal, njit

# The helpers below take many arrays and run millions of times: _nrt=False
# drops the reference counting of their array arguments (they never allocate),
# which otherwise costs more than the arithmetic. error_model='numpy': a
# division by zero gives inf instead of raising.
_FM = _simplex.FASTMATH


@njit(nogil=True, fastmath=_FM, error_model="numpy", _nrt=False)
def _dots(X, N, D, v, s):
    """s_j = x_j . v for every row j (X is (D, N), rows are columns): the
    simplex phases' ``products``, compiled on its own with the fast-math
    flags."""
    for j in range(N):
        t = 0.0
        for i in range(D):
            t += X[i, j] * v[i]
        s[j] = t


@njit(nogil=True, inline="always")
def _row(X, D, j, out):
    """Row j (column j of X) into out; inlined into the simplex phases."""
    for i in range(D):
        out[i] = X[i, j]


@njit(nogil=True, error_model="numpy", _nrt=False)
def solve_grasp(Wt, S, g, D, M, DG, tol_depth, X, mc, c, y, r, s, d, tmp, pc, active, isact, Q,
                B):
    """Depth LP of one grasp.

    Parameters
    ----------
    Wt : (n, D, m) float64
        Primitive wrenches, edges last.
    D, M, DG : int
        Wrench dimension, cone edges and fingers: compile-time constants
        (numba literals), so every loop has a fixed trip count.
    S : (n, D) float64
        Sum of each contact's primitive wrenches.
    g : (dg,) int64
        The grasp's contact ids.
    mc, c, y, d : (D + 1,) work; tmp, pc : (D,) work; r, s : (N,) work;
    active : (D,) int work; isact : (N,) bool work; Q, B : (D, D) work.

    Returns
    -------
    status : int
        1 force closure, 0 not, 2 not (pruned: the forces lie in an open
        half-space), -1 undecided.
    depth : float
        ``t*`` when status is 1, else 0.
    """
    m = M
    dg = DG
    N = DG * M
    thr = 1.0 - N * tol_depth
    for i in range(D):
        t = 0.0
        for a in range(dg):
            t += S[g[a], i]
        mc[i] = t / N
        c[i] = -mc[i]
    # cheap necessary condition: the force parts must positively span. When
    # every force f_j has f_j . fbar > 0 (fbar: their mean), they lie in an
    # open half-space and the grasp is not force closure.
    DF = 3 if D == 6 else D - 1
    fn = 0.0
    for i in range(DF):
        fn += mc[i] * mc[i]
    if fn > 1e-24:
        tol = 1e-12 * np.sqrt(fn)
        inside = True
        for a in range(dg):
            p = g[a]
            for e in range(m):
                v = 0.0
                for i in range(DF):
                    v += Wt[p, i, e] * mc[i]
                inside = inside & (v > tol)
        if inside:
            return 2, 0.0
    # gather the centred wrenches: X[:, a * m + e] = w(g[a], e) - mean
    for a in range(dg):
        p = g[a]
        for i in range(D):
            mi = mc[i]
            for e in range(m):
                X[i, a * m + e] = Wt[p, i, e] - mi
    for j in range(N):
        r[j] = 1.0
        isact[j] = False
    # ---- crash, basis inverse, pivots (docs/design.md §5): unbounded, or all
    # rows in a proper subspace (rank deficient), is not force closure either
    # way; the objective reaching thr proves it too
    st = _simplex.solve(_dots, _row, X, c, N, D, True, thr, False, y, r, s, d, tmp, pc, active,
                        isact, Q, B)
    if st != 1:
        return st, 0.0

    # ---- optimum: recompute the vertex y = B 1 and check it exactly
    gamma = 0.0
    for i in range(D):
        yi = 0.0
        for a in range(D):
            yi += B[i, a]
        y[i] = yi
        gamma += c[i] * yi
    _dots(X, N, D, y, s)
    for j in range(N):
        if s[j] > 1.0 + 1e-9:
            return -1, 0.0  # drifted off the feasible set: let the reference decide
    if gamma < thr:
        return 1, (1.0 - gamma) / N
    return 0, 0.0


@njit(nogil=True)
def _batch_range(Wt, S, grasps, lo, hi, status, depth, tol_depth, D, M, DG):
    # The work arrays are spelled out (here and in _enumerate._head_range):
    # handing them over as one tuple (*buf) measured 25% slower.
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
    for g in range(lo, hi):
        st, t = solve_grasp(Wt, S, grasps[g], D, M, DG, tol_depth, X, mc, c, y, r, s, d,
                            tmp, pc, active, isact, Q, B)
        status[g] = st
        depth[g] = t


@njit()
def depth_coefficients(Wt, S, g, tol_depth, out, D, M, DG):
    """The depth LP of one grasp and its equilibrium coefficients.

    With the optimal basis ``B`` of the active rows and the multipliers
    ``lam = B^T c`` (the dual solution), ``sum_j (lam_j + t*) w_j = 0`` with every
    coefficient ``>= t* = (1 - gamma) / N`` and their sum 1: ``out[a * M + e]`` for
    contact ``g[a]``'s edge ``e``. Returns (status, depth) as :func:`solve_grasp`;
    ``out`` is set only when the status is 1.
    """
    literally(D)
    literally(M)
    literally(DG)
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
    st, t = solve_grasp(Wt, S, g, D, M, DG, tol_depth, X, mc, c, y, r, s, d, tmp, pc, active,
                        isact, Q, B)
    if st != 1:
        return st, 0.0
    for j in range(N):
        out[j] = t
    for a in range(D):
        v = 0.0
        for i in range(D):
            v += B[i, a] * c[i]
        out[active[a]] += v
    return st, t


@njit(parallel=True)
def _batch_parallel(Wt, S, grasps, status, depth, tol_depth, D, M, DG):
    literally(D)
    literally(M)
    literally(DG)
    k = grasps.shape[0]
    chunk = 256
    nchunks = (k + chunk - 1) // chunk
    for ch in nb.prange(nchunks):
        lo = ch * chunk
        hi = min(k, lo + chunk)
        _batch_range(Wt, S, grasps, lo, hi, status, depth, tol_depth, D, M, DG)


@njit()
def _batch_serial(Wt, S, grasps, status, depth, tol_depth, D, M, DG):
    literally(D)
    literally(M)
    literally(DG)
    _batch_range(Wt, S, grasps, 0, grasps.shape[0], status, depth, tol_depth, D, M, DG)


@njit(nogil=True, error_model="numpy", _nrt=False)
def _warm(Wt, S, g, D, M, DG, thr, X, mc, c, y, act, Q, B, tmp, r, s, d, active, isact):
    """Decide a grasp from another's optimal basis ``act`` (the same rows, new wrenches).

    The basis is rebuilt from the grasp's own centred wrenches. When its vertex
    ``y = B 1`` is feasible (every row ``x_j . y <= 1``) it is a start as good as the
    crash's: when its multipliers ``B^T c`` are all >= 0 it is optimal already, else the
    pivots of :func:`.simplex.pivots` go on from it. Either way the optimum is checked as
    :func:`solve_grasp` checks its own, so the verdict is the one a full solve reaches.
    Returns (status, depth) with the optimal rows in ``active``; status -2 when the
    vertex is not feasible here or the pivots fail numerically (the caller solves from
    scratch).
    """
    N = DG * M
    for i in range(D):
        t = 0.0
        for a in range(DG):
            t += S[g[a], i]
        mc[i] = t / N
        c[i] = -mc[i]
    for a in range(DG):
        p = g[a]
        for i in range(D):
            mi = mc[i]
            for e in range(M):
                X[i, a * M + e] = Wt[p, i, e] - mi
    for a in range(D):
        for i in range(D):
            Q[a, i] = X[i, act[a]]
    if not _simplex.invert(Q, B, D):
        return -2, 0.0
    for i in range(D):
        yi = 0.0
        for a in range(D):
            yi += B[i, a]
        y[i] = yi
    _dots(X, N, D, y, tmp)
    for j in range(N):  # primal feasibility of the vertex
        if tmp[j] > 1.0 + 1e-9:
            return -2, 0.0
    optimal = True
    for a in range(D):  # dual feasibility: the multipliers B^T c
        v = 0.0
        for i in range(D):
            v += B[i, a] * c[i]
        if v < 0.0:
            optimal = False
    for a in range(D):
        active[a] = act[a]
    if not optimal:
        # pivots from this vertex: slacks 1 - x_j . y (the active rows tight)
        for j in range(N):
            r[j] = 1.0 - tmp[j]
            isact[j] = False
        for a in range(D):
            r[active[a]] = 0.0
            isact[active[a]] = True
        st = _simplex.pivots(_dots, _row, X, c, N, D, True, thr, y, r, s, d, tmp, active,
                             isact, B)
        if st == 0:  # unbounded, or the objective reached thr: not FC
            return 0, 0.0
        if st != 1:
            return -2, 0.0  # a numerical failure: the caller solves from scratch
        for i in range(D):  # the optimum, recomputed and checked as solve_grasp does
            yi = 0.0
            for a in range(D):
                yi += B[i, a]
            y[i] = yi
        _dots(X, N, D, y, s)
        for j in range(N):
            if s[j] > 1.0 + 1e-9:
                return -2, 0.0
    gamma = 0.0
    for i in range(D):
        gamma += c[i] * y[i]
    if gamma < thr:
        return 1, (1.0 - gamma) / N
    return 0, 0.0


@njit(parallel=True)
def _batch_warm(Wt, S, grasps, status, depth, tol_depth, D, M, DG):
    """:func:`_batch_parallel` for runs of grasps that differ a little from one to the next
    (a slide's states with its fixed fingers): each grasp first tries the optimal basis of
    the one before it in the same run (the same first ``DG - 1`` contacts)."""
    literally(D)
    literally(M)
    literally(DG)
    k = grasps.shape[0]
    N = DG * M
    thr = 1.0 - N * tol_depth
    chunk = 256
    nchunks = (k + chunk - 1) // chunk
    for ch in nb.prange(nchunks):
        lo = ch * chunk
        hi = min(k, lo + chunk)
        X = np.empty((D, N))
        mc = np.empty(D + 1)
        c = np.empty(D + 1)
        y = np.empty(D + 1)
        d = np.empty(D + 1)
        tmp = np.empty(D)
        pc = np.empty(D)
        r = np.empty(N)
        s = np.empty(N)
        s2 = np.empty(N)
        active = np.empty(D, dtype=np.int64)
        act = np.empty(D, dtype=np.int64)
        isact = np.empty(N, dtype=np.bool_)
        Q = np.empty((D, D))
        B = np.empty((D, D))
        have = False
        for g in range(lo, hi):
            if have:
                for a in range(DG - 1):
                    if grasps[g, a] != grasps[g - 1, a]:
                        have = False
            st = -2
            t = 0.0
            if have:
                st, t = _warm(Wt, S, grasps[g], D, M, DG, thr, X, mc, c, y, act, Q, B, s2, r,
                              s, d, active, isact)
                if st == 1:  # its optimal rows (pivoted to, or the same)
                    for a in range(D):
                        act[a] = active[a]
            if st == -2:
                st, t = solve_grasp(Wt, S, grasps[g], D, M, DG, tol_depth, X, mc, c, y, r, s,
                                    d, tmp, pc, active, isact, Q, B)
                have = st == 1
                if have:
                    for a in range(D):
                        act[a] = active[a]
            status[g] = st
            depth[g] = t


def fc_runs_kernel(W, grasps, status, depth, tol_depth):
    """:func:`fc_batch_kernel` (parallel) warm-started along runs of similar grasps."""
    if len(grasps) == 0:
        return
    Wt, S = layout(W)
    call_literal(_batch_warm, Wt, S, grasps, status, depth, tol_depth, Wt.shape[1],
                 Wt.shape[2], grasps.shape[1], literal=3)


def layout(W):
    """Kernel layout of primitive wrenches (n, m, D): ``Wt (n, D, m)``, ``S (n, D)``."""
    W = np.asarray(W, dtype=np.float64)
    return np.ascontiguousarray(W.transpose(0, 2, 1)), np.ascontiguousarray(W.sum(axis=1))


def fc_batch_kernel(W, grasps, status, depth, tol_depth, parallel=True):
    """Fill ``status`` (int8) and ``depth`` (float64) for every grasp."""
    if len(grasps) == 0:
        return
    Wt, S = layout(W)
    sizes = (Wt.shape[1], Wt.shape[2], grasps.shape[1])
    if parallel:
        call_literal(_batch_parallel, Wt, S, grasps, status, depth, tol_depth, *sizes,
                     literal=3)
    else:
        call_literal(_batch_serial, Wt, S, grasps, status, depth, tol_depth, *sizes,
                     literal=3)
