"""Force-closure tests: the exact LP, a compiled batch kernel, and quality.

A grasp is force closure (FC) iff its primitive wrenches ``w_j`` (``N`` of
them, in ``R^D``) positively span wrench space, i.e. the origin lies in the
interior of their convex hull. The exact test (:func:`fc_reference`) is

- the wrench matrix has full rank ``D``, and
- the LP ``max t  s.t.  sum_j a_j w_j = 0, sum_j a_j = 1, a_j >= t``
  has optimum ``t* > DEPTH_TOL``.

``t*`` is the *LP depth*, a scale-free robustness score.

The fast kernel (:func:`fc_batch`) solves the same LP in its dual form. With
``m`` the centroid of the wrenches and ``x_j = w_j - m``,

    t* = (1 - gamma) / N,   gamma = max { -m . y  :  x_j . y <= 1 for all j },

``gamma`` being the gauge of ``-m`` in ``conv(x_j)``. This is a ``D``-variable
LP whose feasible set contains ``y = 0`` in its interior, so a primal simplex
starts without a phase 1: a crash walks from ``y = 0`` to a vertex (reaching
one proves the wrenches have full rank), then pivots to the optimum. The
objective only grows, so a grasp is rejected as soon as ``-m . y`` reaches 1.
Grasps the kernel cannot settle (cycling, a singular basis) are handed to the
reference LP, so every verdict is exact up to :data:`constants.AGREEMENT_BAND`.
"""

import functools
import os
import sys

import numpy as np

from .. import constants
from . import contact

# ---------------------------------------------------------------------------
# reference


def wrench_rank(wrenches):
    """Numerical rank of a stack of wrenches.

    Parameters
    ----------
    wrenches : (N, D) float

    Returns
    -------
    int
    """
    wrenches = np.asanyarray(wrenches, dtype=np.float64)
    if wrenches.ndim != 2:
        raise ValueError(f"wrenches must be (N, D), got {wrenches.shape}")
    s = np.linalg.svd(wrenches, compute_uv=False)
    if len(s) == 0 or s[0] == 0:
        return 0
    return int((s > constants.RANK_RTOL * s[0]).sum())


def _quiet_highs():
    """A new ``highspy.Highs`` with its output off and without its banner.

    HiGHS prints "Running HiGHS ... Copyright" to the C-level standard output from its
    constructor, whatever the options (it cannot be switched off on its own); that moment
    writes to the null device instead, so no CLI call or job log carries it.
    """
    import highspy

    sys.stdout.flush()
    saved, null = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        h = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)
    h.setOptionValue("output_flag", False)
    return h


class _LP:
    """A reusable highspy instance for the depth LP (one per process)."""

    _highs = None

    @classmethod
    def highs(cls):
        if cls._highs is None:
            h = _quiet_highs()
            # presolve costs more than it saves on LPs this small (0.7 ms against 1.2 ms
            # per depth LP; the optima agree to 1e-15); lp_depth retries with it on the
            # rare LP left unsolved without
            h.setOptionValue("presolve", "off")
            h.setOptionValue("primal_feasibility_tolerance", 1e-10)
            h.setOptionValue("dual_feasibility_tolerance", 1e-10)
            cls._highs = h
        return cls._highs


@functools.lru_cache(maxsize=16)
def _depth_lp(n, dim):
    """The depth LP of ``n`` wrenches in ``dim`` dimensions, values to be filled in.

    Rows: ``dim`` equality rows (``W a = 0``), one row ``sum a = 1``, ``n`` rows
    ``a_j - t >= 0``; columns ``a_1 .. a_n, t`` (column-wise sparse).
    """
    import highspy

    inf = highspy.kHighsInf
    index = np.empty((n, dim + 2), np.int32)
    index[:, :dim + 1] = np.arange(dim + 1)
    index[:, dim + 1] = dim + 1 + np.arange(n)
    lp = highspy.HighsLp()
    lp.num_col_ = n + 1
    lp.num_row_ = dim + 1 + n
    lp.sense_ = highspy.ObjSense.kMaximize
    lp.col_cost_ = np.r_[np.zeros(n), 1.0]
    lp.col_lower_ = np.full(n + 1, -inf)
    lp.col_upper_ = np.full(n + 1, inf)
    lp.row_lower_ = np.r_[np.zeros(dim), 1.0, np.zeros(n)]
    lp.row_upper_ = np.r_[np.zeros(dim), 1.0, np.full(n, inf)]
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.r_[np.arange(n + 1) * (dim + 2), n * (dim + 2) + n].astype(np.int32)
    lp.a_matrix_.index_ = np.concatenate([index.ravel(),
                                          np.arange(dim + 1, dim + 1 + n, dtype=np.int32)])
    return lp


class WarmStart:
    """The optimal basis of the last depth LP that :func:`lp_depth` solved with it.

    The LPs of a sequence that differ little (the samples of one slide) start the simplex
    from the last one's optimal basis: 3 iterations instead of dozens, about half the
    time. The answer is the same optimum, whatever the start; a start of another size is
    ignored, and one that HiGHS cannot use is dropped (solved cold).
    """

    def __init__(self):
        self.basis, self.shape = None, None


def lp_depth(wrenches, solution=False, start=None):
    """The LP depth ``t*`` of a stack of wrenches, solved by HiGHS.

    ``max t  s.t.  sum a_j w_j = 0, sum a_j = 1, a_j - t >= 0`` with ``a`` and
    ``t`` free.

    Parameters
    ----------
    wrenches : (N, D) float
    solution : bool
    start : WarmStart or None
        Start from its basis, and keep this LP's optimal basis in it.

    Returns
    -------
    float
        ``t*``; ``-inf`` when the LP is infeasible (origin outside the
        affine hull of the wrenches).
    a : (N,) float64
        With ``solution``: the optimal coefficients (``sum a_j w_j = 0``,
        ``sum a = 1``, every ``a_j >= t*``); None when infeasible.
    """
    import highspy

    w = np.asanyarray(wrenches, dtype=np.float64)
    if w.ndim != 2 or len(w) == 0:
        raise ValueError(f"wrenches must be (N, D) with N > 0, got {w.shape}")
    n, dim = w.shape
    lp = _depth_lp(n, dim)
    # column j: its wrench (rows 0..D-1), 1 in the sum row, 1 in its own row a_j - t
    value = np.empty((n, dim + 2))
    value[:, :dim] = w
    value[:, dim:] = 1.0
    lp.a_matrix_.value_ = np.concatenate([value.ravel(), np.full(n, -1.0)])

    h = _LP.highs()
    h.clearSolver()
    h.passModel(lp)
    warm = start is not None and start.shape == (n, dim)
    if warm:
        h.setBasis(start.basis)
    h.run()
    status = h.getModelStatus()
    if warm and status not in (highspy.HighsModelStatus.kOptimal,
                               highspy.HighsModelStatus.kInfeasible):
        h.clearSolver()  # cold, as without a start
        h.passModel(lp)
        h.run()
        status = h.getModelStatus()
    if start is not None:
        optimal = status == highspy.HighsModelStatus.kOptimal
        start.basis, start.shape = (h.getBasis(), (n, dim)) if optimal else (None, None)
    if status not in (highspy.HighsModelStatus.kOptimal, highspy.HighsModelStatus.kInfeasible):
        # without presolve HiGHS leaves a few degenerate LPs unsolved ("Unknown"): again
        # with it
        h.setOptionValue("presolve", "on")
        try:
            h.clearSolver()
            h.passModel(lp)
            h.run()
            status = h.getModelStatus()
        finally:
            h.setOptionValue("presolve", "off")
    if status == highspy.HighsModelStatus.kOptimal:
        t = float(h.getInfo().objective_function_value)
        if solution:
            return t, np.asarray(h.getSolution().col_value[:n], dtype=np.float64)
        return t
    if status == highspy.HighsModelStatus.kInfeasible:
        return (float("-inf"), None) if solution else float("-inf")
    raise RuntimeError(f"HiGHS could not solve the depth LP: {h.modelStatusToString(status)}")


def fc_reference(wrenches, start=None):
    """Exact force-closure test of one grasp (rank check + HiGHS LP).

    Parameters
    ----------
    wrenches : (N, D) float
        The grasp's primitive wrenches (see :func:`contact.grasp_wrenches`).
    start : WarmStart or None
        The LP starts from its basis (:func:`lp_depth`): the same answer, sooner for a
        sequence of similar grasps.

    Returns
    -------
    fc : bool
    depth : float
        The LP depth ``t*`` (``-inf`` when the LP is infeasible).
    """
    w = np.asanyarray(wrenches, dtype=np.float64)
    depth = lp_depth(w, start=start)
    full = wrench_rank(w) == w.shape[1]
    return bool(full and depth > constants.DEPTH_TOL), depth


def fc_reference_batch(wrenches, grasps):
    """:func:`fc_reference` over many grasps of one contact set.

    Parameters
    ----------
    wrenches : (n, m, D) float
        From :func:`contact.primitive_wrenches`.
    grasps : (k, d) int

    Returns
    -------
    fc : (k,) bool
    depth : (k,) float64
    """
    grasps = _check_grasps(grasps, len(wrenches))
    fc = np.zeros(len(grasps), dtype=bool)
    depth = np.zeros(len(grasps))
    for i, g in enumerate(grasps):
        fc[i], depth[i] = fc_reference(contact.grasp_wrenches(wrenches, g))
    return fc, depth


def fc_qhull(wrenches):
    """Force closure through qhull: is the origin inside the hull's interior?

    Parameters
    ----------
    wrenches : (N, D) float

    Returns
    -------
    bool
    """
    from scipy.spatial import ConvexHull, QhullError

    w = np.asanyarray(wrenches, dtype=np.float64)
    try:
        hull = ConvexHull(w)
    except QhullError:
        return False  # flat hull: not full-dimensional
    return bool((hull.equations[:, -1] < -constants.DEPTH_TOL).all())


def ferrari_canny(wrenches):
    """Ferrari-Canny epsilon quality of a grasp (qhull).

    The radius of the largest origin-centred ball inside the convex hull of
    the primitive wrenches (the L1 grasp metric); 0 when the grasp is not
    force closure.

    Parameters
    ----------
    wrenches : (N, D) float

    Returns
    -------
    float
    """
    from scipy.spatial import ConvexHull, QhullError

    w = np.asanyarray(wrenches, dtype=np.float64)
    if w.ndim != 2 or len(w) <= w.shape[1]:
        return 0.0
    try:
        hull = ConvexHull(w)
    except QhullError:
        return 0.0
    # equations: unit outward normal . x + offset <= 0 inside
    eps = float(-hull.equations[:, -1].max())
    return max(eps, 0.0)


# ---------------------------------------------------------------------------
# compiled kernel


def _check_grasps(grasps, n):
    grasps = np.asanyarray(grasps)
    if grasps.ndim != 2:
        raise ValueError(f"grasps must be (k, d), got {grasps.shape}")
    if not np.issubdtype(grasps.dtype, np.integer):
        raise ValueError(f"grasps must be integer contact ids, got {grasps.dtype}")
    grasps = np.ascontiguousarray(grasps, dtype=np.int64)
    if grasps.size and (grasps.min() < 0 or grasps.max() >= n):
        raise ValueError(f"grasp contact ids must be in [0, {n}), got "
                         f"[{grasps.min()}, {grasps.max()}]")
    return grasps


def fc_batch(wrenches, grasps, parallel=True):
    """Decide force closure of many grasps of one contact set at once.

    Parameters
    ----------
    wrenches : (n, m, D) float
        Primitive wrenches of the contacts (:func:`contact.primitive_wrenches`).
    grasps : (k, d) int
        Contact ids of each grasp.
    parallel : bool
        Use every core (numba threads).

    Returns
    -------
    fc : (k,) bool
        Exact verdicts, up to the tolerance band
        :data:`constants.AGREEMENT_BAND` around depth 0.
    depth : (k,) float64
        The LP depth ``t*`` for FC grasps, 0 for the others.
    """
    wrenches = np.ascontiguousarray(wrenches, dtype=np.float64)
    if wrenches.ndim != 3:
        raise ValueError(f"wrenches must be (n, m, D), got {wrenches.shape}")
    grasps = _check_grasps(grasps, len(wrenches))
    from ..kernels import closure as _kernel  # numba compiles (or loads its cache) on first use

    status = np.empty(len(grasps), dtype=np.int8)
    depth = np.empty(len(grasps), dtype=np.float64)
    _kernel.fc_batch_kernel(wrenches, grasps, status, depth, constants.DEPTH_TOL, parallel)
    undecided = np.flatnonzero(status < 0)
    for i in undecided:  # rare: cycling or a singular basis
        fc, t = fc_reference(contact.grasp_wrenches(wrenches, grasps[i]))
        status[i] = fc
        depth[i] = t if fc else 0.0
    return status == 1, depth


def fc_status(wrenches, grasps, parallel=True, runs=False, depths=False):
    """The compiled kernel's own verdicts, no HiGHS: 1 FC, 0 or 2 not, -1 undecided.

    For callers that decide the undecided grasps their own way (the slide edges ask
    HiGHS; a sufficient check may count them as not FC). With
    ``runs``, consecutive grasps with the same first ``d - 1`` contacts start from
    the optimal basis of the one before (a slide's states): kept when still optimal,
    pivoted on when still feasible, the optimum checked as a full solve's; the same
    verdicts, fewer pivots. With ``depths``, also the LP depth of every FC grasp (0 for
    the others).
    """
    wrenches = np.ascontiguousarray(wrenches, dtype=np.float64)
    grasps = _check_grasps(grasps, len(wrenches))
    from ..kernels import closure as _kernel

    status = np.empty(len(grasps), dtype=np.int8)
    depth = np.empty(len(grasps), dtype=np.float64)
    if runs:
        _kernel.fc_runs_kernel(wrenches, grasps, status, depth, constants.DEPTH_TOL)
    else:
        _kernel.fc_batch_kernel(wrenches, grasps, status, depth, constants.DEPTH_TOL, parallel)
    return (status, depth) if depths else status


def depth_coefficients(wrenches):
    """The compiled kernel's LP depth of one grasp, with coefficients that prove it.

    Parameters
    ----------
    wrenches : (d, m, D) float
        The grasp's primitive wrenches, contact by contact.

    Returns
    -------
    depth : float or None
        ``t*``; None when the kernel does not find the grasp FC (or cannot decide).
    a : (d * m,) float64 or None
        ``sum_j a_j w_j = 0`` (rows of ``wrenches.reshape(-1, D)``), ``sum a = 1``,
        every ``a_j >= t*``, as computed: a caller that relies on them checks the
        residual itself (the slide certificate does).
    """
    from ..kernels import call_literal, closure as _kernel

    w = np.ascontiguousarray(wrenches, dtype=np.float64)
    d, m, D = w.shape
    Wt, S = _kernel.layout(w)
    out = np.empty(d * m)
    st, t = call_literal(_kernel.depth_coefficients, Wt, S, np.arange(d, dtype=np.int64),
                         constants.DEPTH_TOL, out, D, m, d, literal=3)
    return (float(t), out) if st == 1 else (None, None)


def fc_few(wrenches, grasps):
    """:func:`fc_batch` for a few grasps at a time, serial.

    The same compiled kernel with run-time sizes: :func:`fc_batch` dispatches on the
    sizes as numba literals, which costs about 5 ms per call, more than a small batch
    takes (slide checks during a plan search call this thousands of times).
    """
    wrenches = np.ascontiguousarray(wrenches, dtype=np.float64)
    if wrenches.ndim != 3:
        raise ValueError(f"wrenches must be (n, m, D), got {wrenches.shape}")
    grasps = _check_grasps(grasps, len(wrenches))
    from ..kernels import closure as _kernel

    k = len(grasps)
    status = np.empty(k, dtype=np.int8)
    depth = np.empty(k, dtype=np.float64)
    if k:
        Wt, S = _kernel.layout(wrenches)
        _kernel._batch_range(Wt, S, grasps, 0, k, status, depth, constants.DEPTH_TOL,
                             Wt.shape[1], Wt.shape[2], grasps.shape[1])
    for i in np.flatnonzero(status < 0):
        fc, t = fc_reference(contact.grasp_wrenches(wrenches, grasps[i]))
        status[i] = fc
        depth[i] = t if fc else 0.0
    return status == 1, depth

