"""The inequalities of pieces and the Chebyshev LPs over them.

docs/design.md §7. A piece's rows are over ``z = (u_1 .. u_k, q)``
(:func:`piece_rows`, padded to one shape, or ragged: only the rows with a
non-zero coefficient, :func:`_ragged_rows`). Each piece's Chebyshev centre
(:mod:`regrasp.continuous.lp`) decides whether it has an interior and gives a point
deep inside it (:func:`_piece_cheb`); over ragged rows, pieces with some
variables fixed (:func:`_fixed_solve`) and pairs of pieces with some
variables tied (:func:`_joint_solve`) are solved the same way. Compiled,
with HiGHS for any LP the kernel cannot settle (and for all with
``reference``).
"""

import numpy as np

from . import lp
from ..kernels import lp as _lp
from ..kernels import pieces as _kpieces
from .pieces import _geometry, _piece_args

#: LPs per compiled batch (bounds memory).
BATCH = 8192
#: Two closed pieces meet when their joint Chebyshev radius is above -TOUCH.
TOUCH = 1e-9


def lifted_dim(el):
    """Variables of a piece: ``k (D - 1)`` positions, then ``D`` for ``q``."""
    return el.fingers * (el.dim - 1) + el.dim


def _row_shape(el, cones):
    """Rows and variables of a piece (padded)."""
    R = el.region_A.shape[1]
    h = cones.rows.shape[2]
    return el.fingers * (R + h + 1), lifted_dim(el)


def piece_rows(el, cones, tuples, pieces):
    """The inequalities of pieces over ``z = (u_1 .. u_k, q)``.

    Finger ``i`` owns the rows ``i (R + h + 1) ..``: its element's region,
    then (a concurrent piece) ``s_i (q - x_i) in K_i``; (a pair piece, in
    finger a's block) ``x_b - x_a in K_a``; (a balanced piece, stress ``S``
    of :func:`.pieces.balance_stresses`) ``g_i = s sum_j S_ij (x_j - x_i) in K_i``
    and ``n_i . g_i >= MIN_PUSH``. Assembled by
    :func:`regrasp.kernels.pieces.fill_piece`.

    Returns
    -------
    A : (P, M, V) float64, b : (P, M) float64
        Rows a piece's kind does not use are zero with ``b = 1``; a used row
        whose coefficients vanish is a constant row (infeasible when ``b <
        0``). Pair pieces leave the ``q`` columns zero.
    """
    M, V = _row_shape(el, cones)
    P = len(pieces)
    A = np.zeros((P, M, V))
    b = np.zeros((P, M))
    if P:
        _kpieces.piece_rows(_geometry(el, cones, pieces.stresses), *_piece_args(tuples, pieces),
                            A, b)
    return A, b


def _piece_cheb(el, cones, tuples, pieces, reference=False):
    """Chebyshev radius and centre of every piece: (radius, centre, fallback).

    Compiled with the rows assembled in place; HiGHS for any the kernel
    cannot settle (and for all with ``reference``).
    """
    M, V = _row_shape(el, cones)
    P = len(pieces)
    radius = np.zeros(P)
    centre = np.zeros((P, V))
    if reference:
        todo = np.arange(P)
    else:
        status = np.zeros(P, dtype=np.int8)
        if P:
            _kpieces.cheb_pieces(_geometry(el, cones, pieces.stresses),
                                 *_piece_args(tuples, pieces), M, V, lp.CAP, status, radius,
                                 centre)
        todo = np.flatnonzero(status != 1)
    for lo in range(0, len(todo), BATCH):
        idx = todo[lo:lo + BATCH]
        A, b = piece_rows(el, cones, tuples, pieces.take(idx))
        radius[idx], centre[idx], _ = _solve(A, b, reference=True)
    return radius, centre, 0 if reference else len(todo)


def _solve(A, b, reference=False):
    """Chebyshev LPs in object units (:func:`lp.chebyshev_batch`): radius, centre, fallback."""
    return lp.chebyshev_batch(A, b, cap=lp.CAP, reference=reference)


def _ragged_rows(el, cones, tuples, pieces):
    """Every piece's rows without padding: (rows (R, V), b (R,), start (P + 1,))."""
    M, V = _row_shape(el, cones)
    P = len(pieces)
    geo, args = _geometry(el, cones, pieces.stresses), _piece_args(tuples, pieces)
    counts = np.zeros(P, dtype=np.int64)
    if P:
        _kpieces.ragged_counts(geo, *args, M, V, counts)
    start = np.r_[0, np.cumsum(counts)].astype(np.int64)
    Ar = np.zeros((int(start[-1]), V))
    br = np.zeros(int(start[-1]))
    if P:
        _kpieces.ragged_fill(geo, *args, M, start, Ar, br)
    return Ar, br, start


def _ragged_cheb(m, width, reference, kernel, dense):
    """Chebyshev LPs of ``m`` problems over ragged piece rows: ``kernel(status,
    radius, centre)`` solves them compiled, and ``dense(t)`` gives problem t
    as (A, b) for HiGHS, which takes those the kernel cannot settle (all with
    ``reference``). Returns radius, centre (m, width), fallback."""
    radius = np.zeros(m)
    centre = np.zeros((m, width))
    if m == 0:
        return radius, centre, 0
    if reference:
        todo = np.arange(m)
    else:
        status = np.zeros(m, dtype=np.int8)
        kernel(status, radius, centre)
        todo = np.flatnonzero(status != 1)
    for t in todo:
        A, b = dense(t)
        r_, c_, _ = _solve(A[None], b[None], reference=True)
        radius[t], centre[t] = r_[0], c_[0]
    return radius, centre, 0 if reference else len(todo)


def _fixed_solve(ragged, piece, fixval, freemap, width, reference=False):
    """Chebyshev LPs of pieces with some variables fixed (``freemap`` -1)."""
    Ar, br, start = ragged
    piece = np.ascontiguousarray(piece, dtype=np.int64)
    fixval = np.ascontiguousarray(fixval, dtype=np.float64)
    freemap = np.ascontiguousarray(freemap, dtype=np.int64)

    def dense(t):
        p = piece[t]
        rows = Ar[start[p]:start[p + 1]]
        free = freemap[t] >= 0
        A = np.zeros((len(rows), width))
        A[:, freemap[t][free]] = rows[:, free]
        return A, br[start[p]:start[p + 1]] - rows[:, ~free] @ fixval[t][~free]

    return _ragged_cheb(len(piece), width, reference,
                        lambda st, r, c: _lp.cheb_fixed(Ar, br, start, piece, fixval, freemap,
                                                        int(width), lp.CAP, st, r, c), dense)


def _joint_solve(ragged, pa, pb, map_a, map_b, width, reference=False):
    """Joint Chebyshev LPs of piece pairs (rows of both, columns by the maps)."""
    Ar, br, start = ragged
    pa = np.ascontiguousarray(pa, dtype=np.int64)
    pb = np.ascontiguousarray(pb, dtype=np.int64)
    map_a = np.ascontiguousarray(map_a, dtype=np.int64)
    map_b = np.ascontiguousarray(map_b, dtype=np.int64)

    def dense(t):
        blocks = []
        for p, mp in ((pa[t], map_a[t]), (pb[t], map_b[t])):
            blk = np.zeros((start[p + 1] - start[p], width))
            keep = mp >= 0
            blk[:, mp[keep]] = Ar[start[p]:start[p + 1]][:, keep]
            blocks.append(blk)
        return (np.vstack(blocks),
                np.concatenate([br[start[p]:start[p + 1]] for p in (pa[t], pb[t])]))

    return _ragged_cheb(len(pa), width, reference,
                        lambda st, r, c: _lp.cheb_pairs(Ar, br, start, pa, pb, map_a, map_b,
                                                        int(width), lp.CAP, st, r, c), dense)
