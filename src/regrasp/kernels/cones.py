"""Compiled (numba) kernels of the sub-cone choices (:mod:`regrasp.continuous.cones`).

Private: :mod:`regrasp.continuous.cones` and :mod:`regrasp.continuous.pieces`
call these and keep the numpy references the tests compare them with.

* :func:`tuple_choices`: for every tuple of elements, the sub-cone choices
  whose cone axes have a covering radius small enough that every selection
  of one force from each sub-cone positively spans (:func:`_cover3`,
  :func:`_cover2`);
* :func:`hopeless`: the sound "some direction is clear of every cone" test
  that skips tuples no choice (and no balanced piece) can survive.
"""

import numba as nb
import numpy as np
from . import njit

_OTHERS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]], dtype=np.int64)


@njit(nogil=True)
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


@njit(parallel=True)
def hopeless(normals, tuples, dirs, thr, out):
    """:func:`_hopeless_one` of every tuple (T, k) into out (T,) bool."""
    for t in nb.prange(tuples.shape[0]):
        out[t] = _hopeless_one(normals, tuples[t], dirs, thr)


# ---------------------------------------------------------------------------
# sub-cone choices (see regrasp.continuous.cones.tuple_cones)


@njit(nogil=True)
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


@njit(nogil=True)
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


@njit(parallel=True)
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
