"""Compiled search of every grasp's critical friction (:mod:`regrasp.friction`).

Private: call :func:`regrasp.friction.mu_min`. Each grasp's primitive wrenches are
affine in the effective friction ``u = mu (1 - margin)``: ``W(u) = A + u B``. The search
keeps a bracket ``(lo, hi]`` of ``mu`` (not force closure at ``lo``, force closure at
``hi``) and tests a point of it on ``log mu``, with the force-closure kernel of :mod:`.closure`. A test
starts from the optimal basis of the grasp's last force-closure test (nearby friction,
the same rows) and solves from scratch when that basis does not serve. Where the kernel
cannot decide, the next test moves to another point of the bracket.
"""

import numba as nb
import numpy as np
from numba import literally

from . import njit
from .closure import _warm, solve_grasp


@njit(parallel=True)
def search(At, Bt, SA, SB, grasps, lo, hi, scale, rel, rounds, tol_depth, done, D, M, DG):
    """Narrow every grasp's bracket ``lo[i] < mu* <= hi[i]`` (in place) until
    ``hi <= lo (1 + rel)`` or ``rounds`` tests; ``done[i]`` says it got there. A test at
    ``mu`` uses ``u = mu * scale`` (``scale = 1 - margin``).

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
            while b > a * (1.0 + rel) and n < rounds:
                n += 1
                mu = np.exp((1.0 - frac) * np.log(a) + frac * np.log(b))
                u = mu * scale
                for p in range(DG):
                    row = grasps[i, p]
                    for j in range(D):
                        S[p, j] = SA[row, j] + u * SB[row, j]
                        for e in range(M):
                            W[p, j, e] = At[row, j, e] + u * Bt[row, j, e]
                st = -2
                if have:
                    st, _ = _warm(W, S, g, D, M, DG, thr, X, mc, c, y, act, Q, B, s2, r, s,
                                  d, active, isact)
                if st == -2:
                    st, _ = solve_grasp(W, S, g, D, M, DG, tol_depth, X, mc, c, y, r, s, d,
                                        tmp, pc, active, isact, Q, B)
                if st == 1:
                    b = mu
                    have = True
                    for q in range(D):
                        act[q] = active[q]
                    frac = 0.5
                elif st == 0 or st == 2:
                    a = mu
                    frac = 0.5
                else:  # undecided: another point of the bracket next
                    frac = 0.3 if frac == 0.5 else 1.0 - frac
            lo[i], hi[i] = a, b
            done[i] = b <= a * (1.0 + rel)
