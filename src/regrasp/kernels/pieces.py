"""Compiled (numba) kernels of the pieces: their rows, Chebyshev LPs and boxes.

Private: :mod:`regrasp.continuous.rows`, :mod:`regrasp.continuous.pieces`
and :mod:`regrasp.continuous.edges` call these and keep the numpy and
HiGHS references the tests compare them with.

* :func:`fill_piece`: the inequalities of one candidate piece, assembled
  from the element and cone arrays; :func:`piece_rows` (padded),
  :func:`ragged_counts` and :func:`ragged_fill` (ragged: only rows with a
  non-zero coefficient) for many;
* :func:`cheb_pieces`: every piece's Chebyshev LP, rows assembled in place;
* :func:`piece_boxes`: the bounding boxes of the pieces' projections on the
  finger positions (edge search);
* :func:`fit_stresses`: the most robust stress of sampled grasps (fitted
  balanced pieces), after :func:`rotation_frees` has set aside the grasps a
  rotation proves stress-free.

The geometry comes as one tuple ``geo = (region_A (E, R, d1), region_b (E,
R), basis (E, D, d1), origin (E, D), normal (E, D), cone_rows (E, O + 1, h, D)
(every sub-cone option, then the balance pyramid of balanced and pair pieces),
stresses (n, k, k), min_push, delta (E,))``: ``delta`` how far (normalised) each
element's real contact may lie from the element (the rows keep that much to spare); a piece as its elements ``tup (k,)``, kind,
sub-cone choice ``(k,)``, sides ``(k,)``, pair ``(2,)`` and weight row (see
:class:`regrasp.continuous.Pieces`).
"""

import math

import numba as nb
import numpy as np

from .lp import cheb_one, cheb_work, simplex_work, solve_max, used_columns
from . import njit

KIND_CONCURRENT = 0
KIND_PAIR = 1
KIND_BALANCED = 2


@njit(nogil=True)
def fill_piece(geo, tup, kind, choice, sides, pair, weight, A, b):
    """The rows of one piece over ``z = (u_1 .. u_k, q)`` into A (M, V), b (M,).

    Finger i owns rows ``i (R + h + 1) ..``: its element's region, then (a
    concurrent piece) ``s_i (q - x_i) in K_i``, (a pair piece, in finger
    a's block) ``x_b - x_a in K_a``, or (a balanced piece) ``g_i = s
    sign(w_i) (q - x_i) in K_i`` and ``n_i . g_i >= push`` with ``q = sum_j
    w_j x_j``. Rows left zero get ``b = max(b, 1)`` (padding).

    With ``delta`` every cone row keeps ``|row| rho`` to spare, ``rho`` the most that
    finger's force can change when every finger ``j`` moves by up to ``delta[e_j]``: a
    concurrent piece's ``delta[e_i]``, a pair's ``delta[e_a] + delta[e_b]``, a balanced
    piece's ``sum_j |S_ij| (delta[e_i] + delta[e_j])`` (also on the push row). Its
    forces at the moved contacts then stay in the cones (docs/design.md §7).
    """
    region_A, region_b, basis, origin, normal, crow, stress, push, delta = geo
    k = tup.shape[0]
    R = region_A.shape[1]
    d1 = region_A.shape[2]
    D = origin.shape[1]
    h = crow.shape[2]
    bal = crow.shape[1] - 1  # the balance pyramid
    h1 = h + 1
    M = A.shape[0]
    V = A.shape[1]
    qs = k * d1
    for i in range(M):
        b[i] = 0.0
        for j in range(V):
            A[i, j] = 0.0
    for i in range(k):
        e = tup[i]
        r0 = i * (R + h1)
        for r in range(R):
            for c in range(d1):
                A[r0 + r, i * d1 + c] = region_A[e, r, c]
            b[r0 + r] = region_b[e, r]
        if kind == KIND_CONCURRENT:
            s = float(sides[i])
            o = choice[i]
            for r in range(h):
                row = r0 + R + r
                for c in range(d1):
                    t = 0.0
                    for d in range(D):
                        t += crow[e, o, r, d] * basis[e, d, c]
                    A[row, i * d1 + c] = s * t
                t = 0.0
                nr = 0.0
                for d in range(D):
                    A[row, qs + d] = -s * crow[e, o, r, d]
                    t += crow[e, o, r, d] * origin[e, d]
                    nr += crow[e, o, r, d] * crow[e, o, r, d]
                b[row] = -s * t - math.sqrt(nr) * delta[e]
    if kind == KIND_PAIR:
        for side in range(2):
            fa = pair[side]
            fb = pair[1 - side]
            ea = tup[fa]
            eb = tup[fb]
            for r in range(h):
                row = fa * (R + h1) + R + r
                for c in range(d1):
                    ta = 0.0
                    tb = 0.0
                    for d in range(D):
                        ta += crow[ea, bal, r, d] * basis[ea, d, c]
                        tb += crow[ea, bal, r, d] * basis[eb, d, c]
                    A[row, fa * d1 + c] = ta
                    A[row, fb * d1 + c] = -tb
                t = 0.0
                nr = 0.0
                for d in range(D):
                    t += crow[ea, bal, r, d] * (origin[eb, d] - origin[ea, d])
                    nr += crow[ea, bal, r, d] * crow[ea, bal, r, d]
                b[row] = t - math.sqrt(nr) * (delta[ea] + delta[eb])
    elif kind == KIND_BALANCED:
        sg = float(sides[0])
        Hr = np.empty(D)
        for i in range(k):
            e = tup[i]
            # the most finger i's force changes with every contact moved by its delta
            rho = 0.0
            for j in range(k):
                if j != i:
                    rho += abs(stress[weight, i, j]) * (delta[e] + delta[tup[j]])
            for r in range(h1):
                row = i * (R + h1) + R + r
                nr = 0.0
                for d in range(D):
                    Hr[d] = crow[e, bal, r, d] if r < h else normal[e, d]
                    nr += Hr[d] * Hr[d]
                # -H g_i <= 0 with g_i = s sum_j S_ij (o_j + B_j u_j - o_i - B_i u_i)
                t = 0.0
                for j in range(k):
                    if j == i or stress[weight, i, j] == 0.0:
                        continue
                    coef = sg * stress[weight, i, j]
                    ej = tup[j]
                    for c in range(d1):
                        hb_j = 0.0
                        hb_i = 0.0
                        for d in range(D):
                            hb_j += Hr[d] * basis[ej, d, c]
                            hb_i += Hr[d] * basis[e, d, c]
                        A[row, j * d1 + c] -= coef * hb_j
                        A[row, i * d1 + c] += coef * hb_i
                    for d in range(D):
                        t += coef * Hr[d] * (origin[ej, d] - origin[e, d])
                if r == h:
                    t -= push
                b[row] = t - math.sqrt(nr) * rho
    # rows the piece's kind does not use pad (b = 1); rows it uses keep their
    # b even where the coefficients vanish (a constant row: the LP kernels
    # treat b < 0 as infeasible)
    for i in range(k):
        r0 = i * (R + h1) + R
        if kind == KIND_CONCURRENT:
            b[r0 + h] = 1.0
        elif kind == KIND_PAIR:
            if i != pair[0] and i != pair[1]:
                for r in range(h):
                    b[r0 + r] = 1.0
            b[r0 + h] = 1.0


@njit(parallel=True)
def piece_rows(geo, tup, kind, choice, sides, pair, weight, A, b):
    """:func:`fill_piece` of every piece into A (P, M, V), b (P, M)."""
    for p in nb.prange(tup.shape[0]):
        fill_piece(geo, tup[p], kind[p], choice[p], sides[p], pair[p], weight[p], A[p], b[p])


@njit(nogil=True)
def _real_row(A, i):
    """Whether row ``i`` of A has a non-zero coefficient (else it is padding)."""
    for j in range(A.shape[1]):
        if A[i, j] != 0.0:
            return True
    return False


@njit(nogil=True)
def _real_rows(A):
    n = 0
    for i in range(A.shape[0]):
        if _real_row(A, i):
            n += 1
    return n


@njit(parallel=True)
def ragged_counts(geo, tup, kind, choice, sides, pair, weight, M, V, counts):
    """Rows with a non-zero coefficient of every piece."""
    P = tup.shape[0]
    chunk = 64
    for ch in nb.prange((P + chunk - 1) // chunk):
        A = np.zeros((M, V))
        b = np.zeros(M)
        for p in range(ch * chunk, min(P, ch * chunk + chunk)):
            fill_piece(geo, tup[p], kind[p], choice[p], sides[p], pair[p], weight[p], A, b)
            counts[p] = _real_rows(A)


@njit(parallel=True)
def ragged_fill(geo, tup, kind, choice, sides, pair, weight, M, start, Ar, br):
    """The non-zero rows of every piece into ``Ar[start[p]:start[p+1]]``."""
    P = tup.shape[0]
    V = Ar.shape[1]
    chunk = 64
    for ch in nb.prange((P + chunk - 1) // chunk):
        A = np.zeros((M, V))
        b = np.zeros(M)
        for p in range(ch * chunk, min(P, ch * chunk + chunk)):
            fill_piece(geo, tup[p], kind[p], choice[p], sides[p], pair[p], weight[p], A, b)
            row = start[p]
            for i in range(M):
                if _real_row(A, i):
                    for j in range(V):
                        Ar[row, j] = A[i, j]
                    br[row] = b[i]
                    row += 1


@njit(parallel=True)
def cheb_pieces(geo, tup, kind, choice, sides, pair, weight, M, V, cap, status, radius, centre):
    """The Chebyshev LP of every piece, assembled in place (status as
    :func:`regrasp.kernels.lp.cheb_one`)."""
    P = tup.shape[0]
    chunk = 32
    for ch in nb.prange((P + chunk - 1) // chunk):
        A = np.zeros((M, V))
        b = np.zeros(M)
        work = cheb_work(M, V)
        for p in range(ch * chunk, min(P, ch * chunk + chunk)):
            fill_piece(geo, tup[p], kind[p], choice[p], sides[p], pair[p], weight[p], A, b)
            status[p], radius[p] = cheb_one(A, b, cap, work, centre[p])


# ---------------------------------------------------------------------------
# fitted stresses


#: Status of a grasp :func:`fit_stresses` proves stress-free without its LP.
NO_STRESS = 2


@njit(nogil=True)
def rotation_frees(rays, tup, x, t):
    """Whether a rotation about the line through two of grasp ``t``'s contacts moves
    every other contact into its cone's dual (3D): then the grasp has no
    equilibrium forces strictly inside the cones, so its stresses' Chebyshev
    radius is 0.

    ``rays (E, R, 3)``: rays of every element's cone, its extreme rays among
    them. The rotation about the line through ``x_i`` and ``x_j`` (direction
    ``u``) moves ``x_m`` at ``w_m = u x (x_m - x_i)``, and ``x_i``, ``x_j`` not
    at all. When every ``w_m`` (or every ``-w_m``) has ``w_m . g >= 0`` for
    every ray ``g`` of its cone, and one is not zero, then for equilibrium
    forces ``F`` (a stress) ``sum_m w_m . F_m = 0`` (a rigid motion does no
    work on balanced forces), while every term is positive for forces
    strictly inside the cones (Gordan's alternative to the LP's interior).
    """
    k = tup.shape[1]
    R = rays.shape[1]
    for i in range(k):
        for j in range(i + 1, k):
            u0 = x[t, j, 0] - x[t, i, 0]
            u1 = x[t, j, 1] - x[t, i, 1]
            u2 = x[t, j, 2] - x[t, i, 2]
            pos = True
            neg = True
            moved = False
            for m in range(k):
                if m == i or m == j:
                    continue
                d0 = x[t, m, 0] - x[t, i, 0]
                d1 = x[t, m, 1] - x[t, i, 1]
                d2 = x[t, m, 2] - x[t, i, 2]
                w0 = u1 * d2 - u2 * d1
                w1 = u2 * d0 - u0 * d2
                w2 = u0 * d1 - u1 * d0
                if w0 * w0 + w1 * w1 + w2 * w2 > 1e-18:
                    moved = True
                e = tup[t, m]
                for r in range(R):
                    v = rays[e, r, 0] * w0 + rays[e, r, 1] * w1 + rays[e, r, 2] * w2
                    if v < 0.0:
                        pos = False
                    elif v > 0.0:
                        neg = False
                if not (pos or neg):
                    break
            if moved and (pos or neg):
                return True
    return False


@njit(parallel=True)
def fit_stresses(geo, rays, tup, x, cap, status, radius, cvec):
    """The most robust stress of grasps: for every grasp ``x (L, k, D)``
    (normalised positions on the elements ``tup (L, k)``), the Chebyshev
    centre ``c`` of ``{c in [-1, 1]^pairs : F_i(c) in K_i, n_i . F_i >= 0}``
    with ``F_i = sum_j c_ij (x_j - x_i)`` (``K_i`` the balance pyramid, the
    last cone option).

    cvec (L, pairs) in the order (0,1), (0,2), .. (k-2,k-1); radius > 0
    means the grasp has forces strictly inside the cones in equilibrium.
    ``rays (E, R, 3)``, the balance pyramids' rays (3D; ``R = 0``: none), let
    :func:`rotation_frees` prove a grasp stress-free first: status
    :data:`NO_STRESS`, radius 0 and no LP.

    With the elements' depth margins ``delta`` (:func:`fill_piece`), a stress found
    is fitted again with its signs kept and every cone row keeping ``|H_r| sum_j
    |c_ij| (delta_i + delta_j)`` to spare (linear in ``c`` there): the most robust
    stress whose balanced piece holds the grasp with its margin; radius 0 when none.
    """
    region_A, region_b, basis, origin, normal, crow, stress, push, delta = geo
    L = tup.shape[0]
    k = tup.shape[1]
    D = x.shape[2]
    h = crow.shape[2]
    bal = crow.shape[1] - 1  # the balance pyramid
    npairs = k * (k - 1) // 2
    M = k * (h + 1) + 2 * npairs
    screen = D == 3 and rays.shape[1] > 0
    margined = delta.max() > 1e-9 if delta.shape[0] else False
    pi = np.zeros(npairs, dtype=np.int64)
    pj = np.zeros(npairs, dtype=np.int64)
    q = 0
    for i in range(k):
        for j in range(i + 1, k):
            pi[q] = i
            pj[q] = j
            q += 1
    chunk = 64
    for ch in nb.prange((L + chunk - 1) // chunk):
        A = np.zeros((M, npairs))
        b = np.zeros(M)
        work = cheb_work(M, npairs)
        F = np.zeros((k, D, npairs))
        A2 = np.zeros((M + npairs, npairs))
        b2 = np.zeros(M + npairs)
        work2 = cheb_work(M + npairs, npairs)
        c2 = np.zeros(npairs)
        sig = np.zeros(npairs)
        for t in range(ch * chunk, min(L, ch * chunk + chunk)):
            if screen and rotation_frees(rays, tup, x, t):
                status[t] = NO_STRESS
                radius[t] = 0.0
                for q in range(npairs):
                    cvec[t, q] = 0.0
                continue
            for i in range(k):
                for d in range(D):
                    for p in range(npairs):
                        F[i, d, p] = 0.0
            p = 0
            for i in range(k):
                for j in range(i + 1, k):
                    for d in range(D):
                        F[i, d, p] = x[t, j, d] - x[t, i, d]
                        F[j, d, p] = x[t, i, d] - x[t, j, d]
                    p += 1
            row = 0
            for i in range(k):
                e = tup[t, i]
                for r in range(h + 1):
                    for q in range(npairs):
                        v = 0.0
                        for d in range(D):
                            hd = crow[e, bal, r, d] if r < h else normal[e, d]
                            v -= hd * F[i, d, q]
                        A[row, q] = v
                    b[row] = 0.0
                    row += 1
            for q in range(npairs):
                for q2 in range(npairs):
                    A[row, q2] = 0.0
                    A[row + 1, q2] = 0.0
                A[row, q] = 1.0
                A[row + 1, q] = -1.0
                b[row] = 1.0
                b[row + 1] = 1.0
                row += 2
            status[t], radius[t] = cheb_one(A, b, cap, work, cvec[t])
            if not margined or status[t] != 1 or radius[t] <= 0.0:
                continue
            # again with the depth margin, the signs of the stress kept: with
            # sigma_q c_q = |c_q| >= 0, finger i's rows keep |H_r| sum_j |c_ij|
            # (delta_i + delta_j) to spare, linear in c
            # (not for margins of rounding size: the fit only picks the stress, and the
            # piece's own rows keep every margin)
            live = False
            for i in range(k):
                if delta[tup[t, i]] > 1e-9:
                    live = True
            if not live:
                continue
            for q in range(npairs):
                sig[q] = 1.0 if cvec[t, q] >= 0.0 else -1.0
            row = 0
            for i in range(k):
                e = tup[t, i]
                for r in range(h + 1):
                    nr = 0.0
                    for d in range(D):
                        hd = crow[e, bal, r, d] if r < h else normal[e, d]
                        nr += hd * hd
                    nr = math.sqrt(nr)
                    for q in range(npairs):
                        v = A[row, q]
                        if pi[q] == i or pj[q] == i:
                            v += nr * (delta[tup[t, pi[q]]] + delta[tup[t, pj[q]]]) * sig[q]
                        A2[row, q] = v
                    b2[row] = 0.0
                    row += 1
            for r in range(2 * npairs):
                for q in range(npairs):
                    A2[row + r, q] = A[row + r, q]
                b2[row + r] = b[row + r]
            row += 2 * npairs
            for q in range(npairs):
                for q2 in range(npairs):
                    A2[row, q2] = 0.0
                A2[row, q] = -sig[q]
                b2[row] = 0.0
                row += 1
            st2, r2 = cheb_one(A2, b2, cap, work2, c2)
            if st2 == 1 and r2 > 0.0:
                radius[t] = r2
                for q in range(npairs):
                    cvec[t, q] = c2[q]
            else:
                radius[t] = 0.0


# ---------------------------------------------------------------------------
# boxes


@njit(parallel=True)
def piece_boxes(geo, tup, kind, choice, sides, pair, weight, M, V, U, centre, status, box):
    """Bounding box of every piece's projection on its first ``U`` variables
    (the finger positions): 2U LPs per piece from its Chebyshev centre,
    rows assembled in place. box (P, U, 2); status (P,) 1 where every LP
    was solved (else the caller asks the reference)."""
    P = tup.shape[0]
    chunk = 16
    for ch in nb.prange((P + chunk - 1) // chunk):
        A = np.zeros((M, V))
        b = np.zeros(M)
        W = np.zeros((M, V))
        c = np.zeros(V)
        x, r, s, d, tmp, pc, active, isact, Q, B = simplex_work(M, V)
        cols = np.empty(V, dtype=np.int64)
        for p in range(ch * chunk, min(P, ch * chunk + chunk)):
            fill_piece(geo, tup[p], kind[p], choice[p], sides[p], pair[p], weight[p], A, b)
            n = used_columns(A, cols)
            # shift to the centre: the origin becomes strictly feasible
            for i in range(M):
                t = b[i]
                for jj in range(n):
                    W[i, jj] = A[i, cols[jj]]
                    t -= A[i, cols[jj]] * centre[p, cols[jj]]
                b[i] = t
            status[p] = 1
            for j in range(U):
                jj = -1
                for q in range(n):
                    if cols[q] == j:
                        jj = q
                if jj < 0:
                    status[p] = -1
                    break
                for side in range(2):
                    for q in range(n):
                        c[q] = 0.0
                    c[jj] = 1.0 if side == 1 else -1.0
                    st, v = solve_max(W, b, c, M, n, x, r, s, d, tmp, pc, active, isact, Q, B)
                    if st != 1:
                        status[p] = st if st != 1 else -1
                        break
                    if side == 0:
                        box[p, j, 0] = centre[p, j] - v
                    else:
                        box[p, j, 1] = centre[p, j] + v
                if status[p] != 1:
                    break
