"""Compiled search of every grasp's critical friction (:mod:`regrasp.discrete.friction`).

Private: call :func:`regrasp.discrete.friction.mu_min`. Each grasp's primitive wrenches are
affine in the effective friction ``u = mu (1 - margin)``: ``W(u) = A + u B``. The search
keeps a bracket ``(lo, hi]`` of ``mu`` (not force closure at ``lo``, force closure at
``hi``) and tests points of it with the force-closure kernel of :mod:`.closure`. A test
starts from the optimal basis of the grasp's last force-closure test (nearby friction,
the same rows) and solves from scratch when that basis does not serve.

Which point: the LP depth of a force-closure test is a smooth measure of how far the
grasp is from losing closure, and it falls to 0 at the critical friction. Through the
last two force-closure tests, the secant's root predicts it; the search tests just above
the prediction, then just below the bracket's top, which closes the bracket in two tests
when the prediction is good. A prediction outside the bracket, or one that did not at
least halve it, gives way to bisection on ``log mu``; where the kernel cannot decide, the
next test moves to another point of the bracket. The bracket only ever moves to tested
points, so the result holds whatever the predictions were.
"""

import numba as nb
import numpy as np
from numba import literally

from . import njit
from .closure import _warm, solve_grasp


@njit(parallel=True)
def search(At, Bt, SA, SB, grasps, lo, hi, scale, rel, rounds, tol_depth, done, tests, D, M,
           DG):
    """Narrow every grasp's bracket ``lo[i] < mu* <= hi[i]`` (in place) until
    ``hi <= lo (1 + rel)`` or ``rounds`` tests; ``done[i]`` says it got there and
    ``tests[i]`` counts its tests. A test at ``mu`` uses ``u = mu * scale``
    (``scale = 1 - margin``).

    ``At, Bt`` are ``(n, D, M)``: the kernel layout of every contact's ``A`` and ``B``;
    ``SA, SB`` their sums over the edges; ``grasps (k, DG)`` the contacts of each grasp.
    """
    literally(D)
    literally(M)
    literally(DG)
    k = lo.shape[0]
    N = DG * M
    thr = 1.0 - N * tol_depth
    chunk = 64
    nchunks = (k + chunk - 1) // chunk
    for ch in nb.prange(nchunks):
        W = np.empty((DG, D, M))
        S = np.empty((DG, D))
        g = np.arange(DG)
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
        for i in range(ch * chunk, min(k, (ch + 1) * chunk)):
            a, b = lo[i], hi[i]
            frac = 0.5
            have = False
            n = 0
            # the last two force-closure tests (friction, depth): m1 < m2, the latest m1
            m1, f1, m2, f2 = -1.0, 0.0, -1.0, 0.0
            closing = False  # a prediction held: test just below the bracket's top next
            width = np.inf  # the bracket (log) at the last prediction, inf after a bisection
            while b > a * (1.0 + rel) and n < rounds:
                n += 1
                kind = 0  # 0 bisection, 1 prediction, 2 closing
                mu = 0.0
                if closing:
                    kind, mu = 2, b / (1.0 + rel)
                    closing = False
                elif m2 > 0.0 and f2 > f1 and np.log(b / a) <= 0.5 * width:
                    # the secant's root through the two, just above it, if in the bracket
                    guess = (m1 - f1 * (m2 - m1) / (f2 - f1)) * (1.0 + 0.5 * rel)
                    if guess > a and guess < b:
                        kind, mu = 1, guess
                        width = np.log(b / a)
                if kind == 0:
                    mu = np.exp((1.0 - frac) * np.log(a) + frac * np.log(b))
                    width = np.inf
                u = mu * scale
                for p in range(DG):
                    row = grasps[i, p]
                    for j in range(D):
                        S[p, j] = SA[row, j] + u * SB[row, j]
                        for e in range(M):
                            W[p, j, e] = At[row, j, e] + u * Bt[row, j, e]
                st = -2
                depth = 0.0
                if have:
                    st, depth = _warm(W, S, g, D, M, DG, thr, X, mc, c, y, act, Q, B, s2, r,
                                      s, d, active, isact)
                if st == -2:
                    st, depth = solve_grasp(W, S, g, D, M, DG, tol_depth, X, mc, c, y, r, s,
                                            d, tmp, pc, active, isact, Q, B)
                if st == 1:
                    closing = kind == 1
                    b = mu
                    have = True
                    for q in range(D):
                        act[q] = active[q]
                    m2, f2 = m1, f1
                    m1, f1 = mu, depth
                    frac = 0.5
                elif st == 0 or st == 2:
                    a = mu
                    frac = 0.5
                else:  # undecided: another point of the bracket next
                    frac = 0.3 if frac == 0.5 else 1.0 - frac
            lo[i], hi[i] = a, b
            done[i] = b <= a * (1.0 + rel)
            tests[i] = n
