"""Critical friction: the least friction coefficient at which each grasp holds, and sweeps.

Force closure is monotone in ``mu``. The pyramid at ``mu2 > mu1`` contains the one at
``mu1``: an edge ``n + mu1 e`` is ``(mu1 / mu2) (n + mu2 e) + (1 - mu1 / mu2) n``, and the
normal ``n`` is the mean of the pyramid's edges. So a grasp that holds at ``mu1`` holds at
every larger ``mu``, and its critical friction ``mu_min`` is found by bisection.

:func:`mu_min` brackets each grasp first between the sweep's levels (tested with the
wrenches a graph built at that level uses, so a grasp counts at a level exactly when such
a graph holds it), then bisects on ``log mu`` with the compiled kernel
(:mod:`regrasp.kernels.friction`; HiGHS for a grasp it cannot finish), until the bracket
is within :data:`REL`. The value returned is the bracket's top: the grasp was
found force closure there, and not at ``mu_min / (1 + REL)``.

:func:`sweep` gives the graph at smaller frictions from ``mu_min`` alone: the grasps with
``mu_min <= mu``, their hinges and components (a union-find), with no re-enumeration.
"""

import math

import numpy as np

from ..grasp import closure, contact
from .. import constants

#: Relative width of the bracket :func:`mu_min` stops at.
REL = 2.0 ** -14
#: The bisection's floor, as a share of the graph's ``mu``. No grasp of 3 or 4 point
#: fingers holds without friction, but some hold at every positive friction (a 2D pinch
#: between parallel faces): force closure down to the floor counts as ``mu_min = 0``.
FLOOR = 2.0 ** -20
#: Grasps searched at once (a call of the compiled search, and the progress).
CHUNK = 1 << 18
#: Tests the compiled search may spend on a grasp before HiGHS finishes it.
KERNEL_ROUNDS = 80


def levels(sweep, mu):
    """The sweep's friction levels: its values up to ``mu``, and ``mu``, ascending."""
    return sorted({float(s) for s in sweep if 0 < float(s) <= float(mu)} | {float(mu)})


def mu_min(points, normals, grasps, mu, cone_edges, margin, center=None, radius=None,
           sweep=(), progress=None, counts=None):
    """The critical friction of every grasp, all force closure at ``mu``.

    Parameters
    ----------
    points, normals : (n, dim) float
        The contacts (inward normals), as for :func:`regrasp.grasp.contact.primitive_wrenches`.
    grasps : (k, d) int
        Grasps of the graph at ``mu`` (each force closure there).
    mu, cone_edges, margin, center, radius
        The graph's friction pyramid and frame.
    sweep : sequence of float
        Levels a grasp is tested at first, with the same wrenches as a graph built at
        that level (:func:`levels`).
    progress : callable or None
        ``progress(done, total)`` after every chunk.
    counts : dict or None
        Adds up the work: ``searched`` (grasps bisected), ``kernel_tests`` (their compiled
        tests), ``highs`` (grasps the kernel left to HiGHS).

    Returns
    -------
    (k,) float64
        ``mu_min``: force closure there (tested), not at ``mu_min / (1 + REL)``; 0 for a
        grasp that holds at every friction tested, down to ``mu * FLOOR``.
    """
    k = len(grasps)
    points, normals = contact.check_contacts(points, normals)
    center, radius = contact.frame(points, center, radius)
    out = np.full(k, float(mu))
    # the sweep's levels, from the top: the shared wrenches of a graph at that level
    below = [(s, contact.primitive_wrenches(points, normals, mu=s, edges=cone_edges,
                                            margin=margin, center=center, radius=radius))
             for s in reversed(levels(sweep, mu)[:-1])]
    A, B = _affine(points, normals, cone_edges, center, radius)
    for a in range(0, k, CHUNK):  # a chunk at a time: 40 bytes a grasp beyond the result
        b = min(k, a + CHUNK)
        g = np.ascontiguousarray(grasps[a:b], dtype=np.int64)
        hi = np.full(b - a, float(mu))
        lo = np.full(b - a, float(mu) * FLOOR)
        alive = np.arange(b - a)
        for s, w in below:
            if not len(alive):
                break
            fc, _ = closure.fc_batch(w, g[alive])
            lo[alive[~fc]] = s
            alive = alive[fc]
            hi[alive] = s
        lo, hi = _search(A, B, g, lo, hi, margin, counts)
        # force closure at every friction tested, down to the floor: a critical friction
        # of 0 (reached only in the limit, as by a 2D pinch between two parallel faces)
        hi[lo == float(mu) * FLOOR] = 0.0
        out[a:b] = hi
        if progress is not None:
            progress(b, k)
    return out


class Levels:
    """The critical friction of grasps drawn from one table of contacts, each force closure
    at ``mu``: slide samples (a grasp a row of ids into the table), whose affine wrenches
    are made once.

    Parameters
    ----------
    points, normals : (n, 3) float
        The table: contacts and the states of slide paths (inward normals).
    mu, cone_edges, margin, center, radius
        The graph's friction pyramid and frame.
    """

    def __init__(self, points, normals, mu, cone_edges, margin, center, radius):
        points, normals = contact.check_contacts(points, normals)
        self.mu, self.margin = float(mu), float(margin)
        self.A, self.B = _affine(points, normals, cone_edges, np.asarray(center, float),
                                 float(radius))
        self._kernel = _layout(self.A, self.B)

    def __call__(self, rows):
        """``mu_min`` of every grasp ``rows`` (k, d): as :func:`mu_min` (its bracket's top,
        0 down to the floor), bisected from ``(mu * FLOOR, mu]``."""
        rows = np.ascontiguousarray(rows, dtype=np.int64)
        if not len(rows):
            return np.zeros(0)
        lo = np.full(len(rows), self.mu * FLOOR)
        lo, hi = _search(self.A, self.B, rows, lo, np.full(len(rows), self.mu), self.margin,
                         kernel=self._kernel)
        hi[lo == self.mu * FLOOR] = 0.0
        return hi


def states_mu(points, normals, mu, cone_edges, margin, center, radius):
    """The critical friction of every grasp of a slide: ``points``, ``normals`` (T, d, D),
    each state force closure at ``mu``; ``(T,)``."""
    T, d, D = points.shape
    lv = Levels(points.reshape(-1, D), normals.reshape(-1, D), mu, cone_edges, margin,
                center, radius)
    return lv(np.arange(T * d).reshape(T, d))


def _layout(A, B):
    """The compiled search's layout of the contacts' ``A`` and ``B``: each transposed, and
    each summed over the pyramid's edges."""
    At, Bt = (np.ascontiguousarray(x.transpose(0, 2, 1)) for x in (A, B))
    return At, Bt, np.ascontiguousarray(A.sum(axis=1)), np.ascontiguousarray(B.sum(axis=1))


def _search(A, B, grasps, lo, hi, margin, counts=None, kernel=None):
    """Every grasp's bracket ``(lo, hi]`` down to :data:`REL`: the compiled search
    (:mod:`regrasp.kernels.friction`) over the contacts' wrenches ``A + mu_eff B``, then
    HiGHS for the few it could not finish (the kernel undecided at every point it
    tried). ``kernel`` is :func:`_layout` of ``A`` and ``B`` when made already."""
    from ..kernels import call_literal, friction as _kernel

    lo, hi = lo.copy(), hi.copy()
    k, d = grasps.shape
    done = np.zeros(k, bool)
    tests = np.zeros(k, np.int64)
    call_literal(_kernel.search, *(kernel or _layout(A, B)), grasps, lo, hi, 1.0 - margin,
                 REL, KERNEL_ROUNDS, constants.DEPTH_TOL, done, tests, A.shape[2], A.shape[1],
                 d, literal=3)
    if counts is not None:
        for key, v in (("searched", k), ("kernel_tests", int(tests.sum())),
                       ("highs", int((~done).sum()))):
            counts[key] = counts.get(key, 0) + v
    for i in np.flatnonzero(~done):
        lo[i], hi[i] = _exact_search(A[grasps[i]], B[grasps[i]], lo[i], hi[i], 1.0 - margin)
    return lo, hi


def _exact_search(A, B, lo, hi, scale):
    """One grasp's bracket down to :data:`REL` by HiGHS (the reference)."""
    while hi > lo * (1.0 + REL):
        mid = math.exp(0.5 * math.log(lo) + 0.5 * math.log(hi))  # the kernel's midpoint
        if closure.fc_reference((A + mid * scale * B).reshape(-1, A.shape[-1]))[0]:
            hi = mid
        else:
            lo = mid
    return lo, hi


def _affine(points, normals, cone_edges, center, radius):
    """The primitive wrenches of each contact as ``A + mu_eff B``: ``A`` of the normal
    force, ``B`` of the pyramid's tangential part (both ``(n, m, D)``)."""
    unit = contact.cone_edges(normals, mu=1.0, edges=cone_edges, margin=0.0)
    n = np.broadcast_to(normals[:, None, :], unit.shape)
    arm = (points - center)[:, None, :]

    def wrench(f):
        if points.shape[1] == 2:
            torque = (arm[..., 0] * f[..., 1] - arm[..., 1] * f[..., 0])[..., None]
        else:
            torque = np.cross(np.broadcast_to(arm, f.shape), f)
        return np.concatenate([f, torque / radius], axis=-1)

    return wrench(n), wrench(unit - n)


def sweep(n_points, d, blocks, mu_levels, top=None):
    """The graph at each friction level, from the grasps' ``mu_min``.

    Parameters
    ----------
    n_points, d : int
        Contacts and fingers.
    blocks : callable
        ``blocks()`` iterates ``(grasps, mu_min)`` over the graph's rows (called twice per
        level, so a sharded graph is read a shard at a time).
    mu_levels : sequence of float
    top : (float, dict) or None
        A level whose graph is the whole graph, and its statistics (``n_grasps n_edges
        n_components largest_component``): that row is taken from them.

    Returns
    -------
    dict of column -> list
        The ``sweep`` table: ``mu n_grasps n_edges n_components largest_component``. The
        memory beyond the blocks is 4 bytes per grasp at the level and 4 per possible hinge.
    """
    from .hinges import HingeCounts

    keys = ("n_grasps", "n_edges", "n_components", "largest_component")
    cols = {c: [] for c in ("mu",) + keys}
    for s in mu_levels:
        cols["mu"].append(float(s))
        if top is not None and s == top[0]:
            for key in keys:
                cols[key].append(int(top[1][key]))
            continue
        k = sum(int((np.asarray(m) <= s).sum()) for _, m in blocks())
        hc = HingeCounts(n_points, d, k)
        for g, m in blocks():
            for a in range(0, len(g), CHUNK):  # no copy of a whole block
                hc.add(np.asarray(g[a:a + CHUNK])[np.asarray(m[a:a + CHUNK]) <= s])
        _, sizes = hc.components()
        c = hc.count.astype(np.int64)
        for key, v in (("n_grasps", k), ("n_edges", int((c * (c - 1) // 2).sum())),
                       ("n_components", len(sizes)),
                       ("largest_component", int(sizes[0]) if len(sizes) else 0)):
            cols[key].append(v)
    return cols


def at_friction(graph, mu, points, normals, center=None, radius=None):
    """The sub-graph of ``graph`` at a smaller friction ``mu``, from its ``mu_min``.

    Its grasps are those with ``mu_min <= mu`` (every one force closure at ``mu``), their
    scores the LP depths at ``mu``, and their components those of the sub-graph.

    Raises
    ------
    ValueError
        The graph has no ``mu_min``, or ``mu`` is above its friction.
    """
    from . import switching

    if graph.mu_min is None:
        raise ValueError("the graph has no mu_min (a grasps table from before it, or "
                         "written without it): build it again")
    p = dict(graph.params)
    if not 0 < mu <= p["mu"]:
        raise ValueError(f"friction {mu} is not in (0, {p['mu']}], the graph's friction")
    keep = graph.mu_min <= mu
    w = contact.primitive_wrenches(points, normals, mu=mu, edges=p["cone_edges"],
                                   margin=p["margin"], center=center, radius=radius)
    fc, depth = closure.fc_batch(w, graph.grasps[keep])
    if not fc.all():  # mu_min was found force closure at mu_min <= mu: never expected
        raise RuntimeError(f"{int((~fc).sum())} grasps with mu_min <= {mu} are not force "
                           f"closure at {mu}")
    sub = switching.SwitchingGraph(graph.n_points, graph.grasps[keep], depth,
                                   params=dict(p, mu=float(mu)))
    sub.mu_min = graph.mu_min[keep]
    return sub
