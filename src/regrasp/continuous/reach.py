"""Reaching a graph's pieces from a grasp they miss, through the grasp's own piece.

docs/design.md §7. The stored pieces of a tuple hold part of its grasping
set. A force-closure grasp ``u`` outside all of them usually still has a
stress that balances forces strictly inside its cones (for 4 contacts in
general position every equilibrium is a stress); the balanced piece of that
stress (:func:`own_pieces`, the same fit as :func:`.pieces._fitted`) is a
convex polytope of force-closure grasps that contains ``u``. When it meets a
stored piece of the tuple (one joint LP with the positions tied,
:func:`reach`), the straight slide from ``u`` to the meeting point stays in
the grasp's own piece, and from there the graph takes over: the grasp is
*held* by that piece's node. The meeting point is where the slide enters
the graph. A grasp whose own piece meets none *hops* towards the tuple's
widest stored piece, through the own pieces of waypoints, up to
:data:`HOPS` times (:func:`reach`).

Nothing is added to the graph: a node, as a set, is its stored pieces and
every grasp joined to them by such a trail of own pieces, and
:func:`reach` is the membership test of that set (sufficient: it tries one
stress per waypoint, the most robust, and one direction).
"""

import numpy as np

from . import lp
from ..kernels import pieces as _kpieces
from .pieces import FIT_MIN_RADIUS, _balanced, _concat, _geometry
from .rows import TOUCH, _joint_solve, _ragged_rows, lifted_dim, piece_rows


def own_pieces(graph, ti, u):
    """The balanced piece of each grasp's most robust stress.

    Parameters
    ----------
    ti : (G,) int
        Tuple index of each grasp.
    u : (G, k, D - 1) float
        Local positions on the tuple's elements.

    Returns
    -------
    ok : (G,) bool
        The grasp has a stress with forces strictly inside the balance cones
        (radius above :data:`.pieces.FIT_MIN_RADIUS`), and its piece
        contains the grasp (every row holds at ``u``, so the minimum push
        too).
    stresses : (G, k, k) float64
        Symmetric, zero diagonal (zero where not ``ok``).
    """
    el = graph.elements
    k, D = el.fingers, el.dim
    ti = np.asarray(ti, dtype=np.int64)
    G = len(ti)
    elements = np.ascontiguousarray(graph.tuples[ti], dtype=np.int64)
    u = np.asarray(u, dtype=np.float64).reshape(G, k, D - 1)
    x = el.origin[elements] + np.einsum("lkij,lkj->lki", el.basis[elements], u)
    npairs = k * (k - 1) // 2
    status = np.zeros(G, dtype=np.int8)
    radius = np.zeros(G)
    cvec = np.zeros((G, npairs))
    if G:
        _kpieces.fit_stresses(_geometry(el, graph.cones), graph.cones.balance_rays, elements,
                              np.ascontiguousarray(x), lp.CAP, status, radius, cvec)
    ok = (status == 1) & (radius > FIT_MIN_RADIUS)
    S = np.zeros((G, k, k))
    iu, ju = np.triu_indices(k, 1)
    S[:, iu, ju] = np.where(ok[:, None], cvec, 0.0)
    S[:, ju, iu] = S[:, iu, ju]
    idx = np.flatnonzero(ok)
    if len(idx):
        A, b = piece_rows(el, graph.cones, graph.tuples.astype(np.int64),
                          _balanced(ti[idx], S[idx]))
        U = k * (D - 1)
        slack = b - np.einsum("pmu,pu->pm", A[:, :, :U], u[idx].reshape(-1, U))
        norm = np.linalg.norm(A, axis=2)
        inside = np.where(norm > 0, slack / np.maximum(norm, 1e-300), np.where(slack >= 0, 1.0, -1.0))
        ok[idx] = inside.min(axis=1) > -TOUCH
        S[idx[~ok[idx]]] = 0.0
    return ok, S


#: Hops a grasp may take toward a stored piece through its own pieces.
HOPS = 8
#: A hop goes this share of the way to its own piece's border.
HOP_STEP = 0.9


def reach(graph, ti, u, reference=False, hops=HOPS, exclude=None, stresses=False):
    """Where grasps missed by the pieces enter the graph through their own pieces.

    A grasp's own piece (:func:`own_pieces`) is tried against the stored
    pieces of its tuple, widest first (one joint LP each; the first that
    meets it is kept). When none does, the grasp *hops*: it slides inside
    its own piece straight towards the centre of the tuple's widest stored
    piece, :data:`HOP_STEP` of the way to the piece's border (or to the
    centre, when the piece holds it: then the grasp has arrived), and the
    waypoint's own piece is tried in turn, up to ``hops`` times. Every
    slide of the trail lies in one convex piece of force-closure grasps (the
    waypoint is strictly inside the piece it leaves and inside its own), so
    the whole trail is force closure.

    Parameters
    ----------
    ti : (G,) int
        Tuple index of each grasp.
    u : (G, k, D - 1) float
    reference : bool
        HiGHS for every joint LP.
    hops : int
    exclude : (G,) int or None
        A node per grasp whose pieces do not count (its target is then the
        widest piece of the tuple's first other node); with ``graph.piece_node``.
    stresses : bool
        Also return, per grasp, the stresses (h, k, k) of the own pieces of
        its trail, the grasp's first (for :func:`bridges`).

    Returns
    -------
    piece : (G,) int64
        The stored piece reached, -1 where none is.
    z : (G, V) float64
        The meeting point as a lifted point of that piece (positions, then
        its concurrency point).
    trail : list of (h, k (D - 1)) float64
        Per grasp, the waypoints after it (none when its own piece met a
        stored piece at once); the last slide goes from the last waypoint
        (or the grasp) to the positions of ``z``.
    """
    el = graph.elements
    k, d1 = el.fingers, el.dim - 1
    U = k * d1
    ti = np.asarray(ti, dtype=np.int64)
    G = len(ti)
    cur = np.asarray(u, dtype=np.float64).reshape(G, U).copy()
    piece = np.full(G, -1, dtype=np.int64)
    z = np.zeros((G, lifted_dim(el)))
    trail = [[] for _ in range(G)]
    pt = graph.pieces.tuple
    first = np.searchsorted(pt, ti)
    act = np.flatnonzero(np.searchsorted(pt, ti, side="right") > first)
    ex = None if exclude is None else np.asarray(exclude, dtype=np.int64)
    if ex is not None:
        # the target: the widest piece not of the excluded node
        for i in act:
            own = graph.piece_node[first[i]] == ex[i]
            while own and first[i] + 1 < len(pt) and pt[first[i] + 1] == ti[i]:
                first[i] += 1
                own = graph.piece_node[first[i]] == ex[i]
        act = act[graph.piece_node[first[act]] != ex[act]]
    used = [[] for _ in range(G)]
    for hop in range(hops + 1):
        if not len(act):
            break
        p, zz, ok, S = _meet(graph, ti[act], cur[act], reference,
                             None if ex is None else ex[act])
        for i in np.flatnonzero(ok):
            used[act[i]].append(S[i])
        hit = p >= 0
        piece[act[hit]] = p[hit]
        z[act[hit]] = zz[hit]
        go = ok & ~hit
        act, S = act[go], S[go]
        if hop == hops or not len(act):
            break
        # a hop towards the widest stored piece's centre, inside the own piece
        target = graph.pieces.centre[first[act]]
        d = target[:, :U] - cur[act]
        pieces = _balanced(ti[act], S)
        A, b = piece_rows(el, graph.cones, graph.tuples.astype(np.int64), pieces)
        Ad = np.einsum("pmu,pu->pm", A[:, :, :U], d)
        slack = b - np.einsum("pmu,pu->pm", A[:, :, :U], cur[act])
        with np.errstate(divide="ignore", invalid="ignore"):
            tmax = np.where(Ad > 1e-15, slack / Ad, np.inf).min(axis=1)
        there = tmax >= 1.0
        for i, g in enumerate(act):
            if there[i]:
                trail[g].append(target[i, :U].copy())
            else:
                trail[g].append(cur[g] + HOP_STEP * tmax[i] * d[i])
        # the centre is in its stored piece: arrived
        piece[act[there]] = first[act[there]]
        z[act[there]] = target[there]
        cur[act[~there]] = cur[act[~there]] + (HOP_STEP * tmax[~there])[:, None] * d[~there]
        act = act[~there]
    for g in np.flatnonzero(piece < 0):
        trail[g] = []
        used[g] = []
    trail = [np.array(t).reshape(-1, U) for t in trail]
    if stresses:
        k = el.fingers
        return piece, z, trail, [np.array(t).reshape(-1, k, k) for t in used]
    return piece, z, trail


def _meet(graph, ti, u, reference=False, exclude=None):
    """Whether each grasp's own piece meets a stored piece of its tuple (not
    of its ``exclude`` node).

    Returns piece (-1 where none), the meeting point z, whether the grasp
    has an own piece (ok) and its stress.
    """
    el = graph.elements
    k, d1, D = el.fingers, el.dim - 1, el.dim
    U, V = k * d1, lifted_dim(el)
    G = len(ti)
    piece = np.full(G, -1, dtype=np.int64)
    z = np.zeros((G, V))
    ok, S = own_pieces(graph, ti, u)
    todo = np.flatnonzero(ok)
    pt = graph.pieces.tuple
    lo = np.searchsorted(pt, ti[todo])
    hi = np.searchsorted(pt, ti[todo], side="right")
    todo, lo, hi = todo[hi > lo], lo[hi > lo], hi[hi > lo]
    if not len(todo):
        return piece, z, ok, S
    # the own pieces after the stored pieces they are tried against
    stored = np.concatenate([np.arange(a, b) for a, b in zip(lo, hi)])
    if exclude is not None:
        keep = graph.piece_node[stored] != np.repeat(exclude[todo], hi - lo)
        cnt = np.bincount(np.repeat(np.arange(len(todo)), hi - lo)[keep], minlength=len(todo))
        stored = stored[keep]
        todo = todo[cnt > 0]
        lo = np.zeros(len(todo), np.int64)
        hi = cnt[cnt > 0]
        if not len(todo):
            return piece, z, ok, S
    n = len(todo)
    own = _balanced(ti[todo], S[todo], graph.pieces.stresses)
    # grasps of one tuple try the same stored pieces: their rows once
    distinct, where = np.unique(stored, return_inverse=True)
    sub = graph.pieces.take(distinct)
    sub.radius = sub.centre = None
    both = _concat([sub, own], own.stresses)
    ragged = _ragged_rows(el, graph.cones, graph.tuples.astype(np.int64), both)
    counts = hi - lo
    pa = np.repeat(len(distinct) + np.arange(n), counts)  # own piece
    # (stored is grouped by grasp, in tuple order: widest first)
    pb = where.reshape(-1).astype(np.int64)               # stored piece (in ``sub``)
    cols = np.arange(V)
    map_a = np.repeat(cols[None], len(pa), 0)                        # u, q_own
    map_b = np.repeat(np.where(cols < U, cols, cols + D)[None], len(pa), 0)  # u, q_stored
    r, c, _ = _joint_solve(ragged, pa, pb, map_a, map_b, U + 2 * D, reference)
    hit = r > -TOUCH
    owner = np.repeat(np.arange(n), counts)
    # the first (widest) stored piece that meets each own piece
    first = np.full(n, len(pa), dtype=np.int64)
    np.minimum.at(first, owner[hit], np.flatnonzero(hit))
    got = np.flatnonzero(first < len(pa))
    j = first[got]
    piece[todo[got]] = stored[j]
    z[todo[got]] = np.concatenate([c[j, :U], c[j, U + D:U + 2 * D]], axis=1)
    return piece, z, ok, S


def bridges(el, cones, tuples, pieces, piece_node, node_piece, hops=HOPS):
    """Own pieces that join a tuple's nodes: for every node but a tuple's
    first (widest), the trail of own pieces from its witness (its widest
    piece's centre) that reaches a piece of another node of the tuple
    (:func:`reach` with the node excluded). The trail's pieces share its
    waypoints, the first holds the witness and the last meets that piece,
    so once they are stored the node joins them (one LP each) and the two
    nodes become one.

    Returns (tuple (B,) int64, stresses (B, k, k)) of the bridging pieces.
    """
    from types import SimpleNamespace

    k, d1 = el.fingers, el.dim - 1
    U = k * d1
    N = len(node_piece)
    ntup = pieces.tuple[node_piece] if N else np.zeros(0, np.int64)
    first = np.r_[True, ntup[1:] != ntup[:-1]] if N else np.zeros(0, bool)
    todo = np.flatnonzero(~first)
    if not len(todo):
        return np.zeros(0, np.int64), np.zeros((0, k, k))
    ctx = SimpleNamespace(elements=el, cones=cones, tuples=tuples, pieces=pieces,
                          piece_node=piece_node)
    piece, _, _, used = reach(ctx, ntup[todo], pieces.centre[node_piece[todo], :U]
                              .reshape(-1, k, d1), hops=hops, exclude=todo, stresses=True)
    got = np.flatnonzero(piece >= 0)
    if not len(got):
        return np.zeros(0, np.int64), np.zeros((0, k, k))
    counts = np.array([len(used[g]) for g in got])
    return (np.repeat(ntup[todo[got]], counts).astype(np.int64),
            np.concatenate([used[g] for g in got]))
