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

from . import closure, constants, contact

#: Relative width of the bracket :func:`mu_min` stops at.
REL = 2.0 ** -14
#: The bisection's floor, as a share of the graph's ``mu``. No grasp of 3 or 4 point
#: fingers holds without friction, but some hold at every positive friction (a 2D pinch
#: between parallel faces): force closure down to the floor counts as ``mu_min = 0``.
FLOOR = 2.0 ** -20
#: Grasps searched by one call of the compiled search.
CHUNK = 1 << 18
#: Tests the compiled search may spend on a grasp before HiGHS finishes it.
KERNEL_ROUNDS = 80


def levels(sweep, mu):
    """The sweep's friction levels: its values up to ``mu``, and ``mu``, ascending."""
    return sorted({float(s) for s in sweep if 0 < float(s) <= float(mu)} | {float(mu)})


def mu_min(points, normals, grasps, mu, cone_edges, margin, center=None, radius=None,
           sweep=(), progress=None):
    """The critical friction of every grasp, all force closure at ``mu``.

    Parameters
    ----------
    points, normals : (n, dim) float
        The contacts (inward normals), as for :func:`regrasp.contact.primitive_wrenches`.
    grasps : (k, d) int
        Grasps of the graph at ``mu`` (each force closure there).
    mu, cone_edges, margin, center, radius
        The graph's friction pyramid and frame.
    sweep : sequence of float
        Levels a grasp is tested at first, with the same wrenches as a graph built at
        that level (:func:`levels`).
    progress : callable or None
        ``progress(done, total)`` after every chunk.

    Returns
    -------
    (k,) float64
        ``mu_min``: force closure there (tested), not at ``mu_min / (1 + REL)``; 0 for a
        grasp that holds at every friction tested, down to ``mu * FLOOR``.
    """
    grasps = np.asarray(grasps, dtype=np.int64)
    k = len(grasps)
    points, normals = contact.check_contacts(points, normals)
    center, radius = contact.frame(points, center, radius)
    out = np.full(k, float(mu))
    lo = np.full(k, float(mu) * FLOOR)
    if k == 0:
        return out
    # the sweep's levels, from the top: the shared wrenches of a graph at that level
    alive = np.arange(k)
    for s in reversed(levels(sweep, mu)[:-1]):
        if not len(alive):
            break
        w = contact.primitive_wrenches(points, normals, mu=s, edges=cone_edges,
                                       margin=margin, center=center, radius=radius)
        fc, _ = closure.fc_batch(w, grasps[alive])
        lo[alive[~fc]] = s
        alive = alive[fc]
        out[alive] = s
    for a in range(0, k, CHUNK):  # in chunks, for the progress
        b = min(k, a + CHUNK)
        got_lo, out[a:b] = _search(points, normals, grasps[a:b], lo[a:b], out[a:b],
                                   cone_edges, margin, center, radius)
        # force closure at every friction tested, down to the floor: a critical friction
        # of 0 (reached only in the limit, as by a 2D pinch between two parallel faces)
        out[a:b][got_lo == float(mu) * FLOOR] = 0.0
        if progress is not None:
            progress(b, k)
    return out


def _search(points, normals, grasps, lo, hi, cone_edges, margin, center, radius):
    """Every grasp's bracket ``(lo, hi]`` down to :data:`REL`: the compiled search
    (:mod:`regrasp.kernels.friction`), then HiGHS for the few it could not finish (the
    kernel undecided at every point it tried)."""
    from .kernels import call_literal, friction as _kernel

    lo, hi = lo.copy(), hi.copy()
    k, d = grasps.shape
    A, B = _affine(points, normals, cone_edges, center, radius)
    At, Bt = (np.ascontiguousarray(x.transpose(0, 2, 1)) for x in (A, B))
    done = np.zeros(k, bool)
    call_literal(_kernel.search, At, Bt, np.ascontiguousarray(A.sum(axis=1)),
                 np.ascontiguousarray(B.sum(axis=1)), np.ascontiguousarray(grasps), lo, hi,
                 1.0 - margin, REL, KERNEL_ROUNDS, constants.DEPTH_TOL, done, A.shape[2],
                 A.shape[1], d, literal=3)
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


def sweep(n_points, d, blocks, mu_levels):
    """The graph at each friction level, from the grasps' ``mu_min``.

    Parameters
    ----------
    n_points, d : int
        Contacts and fingers.
    blocks : callable
        ``blocks()`` iterates ``(grasps, mu_min)`` over the graph's rows (called once per
        level, so a sharded graph is read a shard at a time).
    mu_levels : sequence of float

    Returns
    -------
    dict of column -> list
        The ``sweep`` table: ``mu n_grasps n_edges n_components largest_component``.
    """
    from .hinges import HingeCounts

    cols = {c: [] for c in ("mu", "n_grasps", "n_edges", "n_components", "largest_component")}
    for s in mu_levels:
        k = sum(int((m <= s).sum()) for _, m in blocks())
        hc = HingeCounts(n_points, d, k)
        for g, m in blocks():
            hc.add(np.asarray(g)[np.asarray(m) <= s])
        _, sizes = hc.components()
        c = hc.count.astype(np.int64)
        for key, v in (("mu", float(s)), ("n_grasps", k),
                       ("n_edges", int((c * (c - 1) // 2).sum())),
                       ("n_components", len(sizes)),
                       ("largest_component", int(sizes[0]) if len(sizes) else 0)):
            cols[key].append(v)
    return cols


def rounds(rel=REL, floor=FLOOR):
    """Bisection rounds from the floor to the bracket width (for the benchmark)."""
    return math.ceil(math.log2(math.log(1.0 / floor) / math.log1p(rel)))
