"""Edges of the continuous graph: switches between nodes on tuples sharing ``k - 1`` elements.

docs/design.md §7. An **edge** joins nodes on tuples that share ``k - 1``
elements (the *hinge*) when some piece of one and some piece of the other
have a common grasp of the shared fingers; its witness is that switching
grasp (the ``k - 1`` shared fingers, the released one and the placed one).
The search per candidate node pair (:func:`_edge_search`): first the cheap
witness extension (hold the hinge fingers at one piece's Chebyshev centre,
one LP per piece of the other node, both ways), then one LP over both
lifted polytopes with the hinge coordinates tied for every piece pair whose
u-boxes overlap on the hinge (:class:`_Boxes`, computed lazily), most
overlapping first. Compiled (:mod:`regrasp.kernels.edges`); HiGHS, step by
step the same way (:func:`_edge_reference`), for pairs where an LP needs it
and for all with ``reference``.
"""

import numpy as np

from . import lp
from ..kernels import edges as _kedges
from ..kernels import pieces as _kpieces
from .pieces import _geometry, _piece_args
from .rows import BATCH, TOUCH, _fixed_solve, _joint_solve, _row_shape, piece_rows

#: Candidate node pairs handled at once when finding edges (bounds memory).
EDGE_CHUNK = 50000


def find_edges(el, cones, tuples, pieces, ragged, piece_node, node_tuple, reference=False):
    """A spanning forest of the graph's edges, and so its exact components.

    The candidate node pairs (nodes on tuples sharing ``k - 1`` elements)
    are searched by :func:`spanning_forest`: a pair whose nodes are already
    joined is never searched, and the components are those of the whole
    graph. The other edges are not materialised: a plan finds
    the ones it needs (:func:`edges_of`).

    Returns
    -------
    arrays : tuple
        ``edges (G, 2)``, ``edge_elements (G, k + 1)``, ``edge_witness (G,
        k + 1, D - 1)``, ``edge_pieces (G, 2)``, ``edge_z (G, W)`` as in
        :class:`regrasp.continuous.ContinuousGraph`: the forest's edges.
    counts : dict
        ``candidate_pairs`` (every pair that could be an edge),
        ``searched_pairs``, ``pair_lps`` (all LPs of the search),
        ``joint_lps`` (those over two pieces), ``box_lps``, ``lp_fallback``
        (pairs HiGHS redid).
    hinges : _Hinges
        What :func:`edges_of` needs to search more edges later.
    """
    boxes = _Boxes(el, cones, tuples, pieces, reference)
    hinges = _Hinges(el, cones, tuples, pieces, ragged, piece_node, node_tuple, boxes, reference)
    hn, hdrop = hinges.hn, hinges.hdrop
    chunks = list(_candidate_pairs(hinges.bounds, hn, node_tuple))
    ca = np.concatenate([c[0] for c in chunks]) if chunks else np.zeros(0, np.int64)
    cb = np.concatenate([c[1] for c in chunks]) if chunks else np.zeros(0, np.int64)
    del chunks
    na, nb_ = np.ascontiguousarray(hn[ca]), np.ascontiguousarray(hn[cb])
    counts = {"candidate_pairs": len(ca), "searched_pairs": 0, "pair_lps": 0, "joint_lps": 0,
              "lp_fallback": 0}
    found_parts = []

    def search(idx):
        hit = []
        for lo in range(0, len(idx), EDGE_CHUNK):
            sub = idx[lo:lo + EDGE_CHUNK]
            res, nl, nj, fb, h = _edge_search(hinges.ctx, na[sub], nb_[sub], hdrop[ca[sub]],
                                              hdrop[cb[sub]])
            counts["searched_pairs"] += len(sub)
            counts["pair_lps"] += nl
            counts["joint_lps"] += nj
            counts["lp_fallback"] += fb
            found_parts.append(res)
            hit.append(sub[h])
        return np.concatenate(hit)

    spanning_forest(len(node_tuple), na, nb_, search)
    counts["box_lps"] = boxes.lps
    return _edge_arrays(el, tuples, node_tuple, found_parts), counts, hinges


def spanning_forest(n, a, b, search):
    """A spanning forest of the pairs ``(a[i], b[i])`` of ``n`` vertices that
    ``search`` finds joined, searching as few as it can.

    In rounds: the pairs that would join two components of the union-find
    of what was found so far, a forest of them
    (:func:`regrasp.kernels.edges.forest_pick`), go to ``search(idx)``,
    which returns the positions among ``idx`` it found joined; a pair whose
    ends are already joined is never searched. When no pair joins two
    components any more, the components are those of every pair ``search``
    would find. Returns the positions found, in the order found.
    """
    a = np.ascontiguousarray(a, dtype=np.int64)
    b = np.ascontiguousarray(b, dtype=np.int64)
    parent = np.arange(n, dtype=np.int64)
    live = np.ones(len(a), dtype=bool)
    pick = np.zeros(len(a), dtype=bool)
    found = []
    while len(a):
        _kedges.forest_pick(parent, parent.copy(), a, b, live, pick)
        idx = np.flatnonzero(pick)
        if not len(idx):
            break
        live[idx] = False
        hit = np.asarray(search(idx), dtype=np.int64)
        _kedges.forest_join(parent, a[hit], b[hit])
        found.append(hit)
    return np.concatenate(found) if found else np.zeros(0, np.int64)


class _Hinges:
    """The hinge groups of the nodes and the search context, to find edges
    when a plan asks for them (:func:`edges_of`)."""

    def __init__(self, el, cones, tuples, pieces, ragged, piece_node, node_tuple, boxes,
                 reference):
        k, d1 = el.fingers, el.dim - 1
        self.hn, self.hdrop, self.bounds = _hinge_groups(tuples, node_tuple, len(el))
        # the hinge group of every (node, released finger)
        group = np.repeat(np.arange(len(self.bounds) - 1), np.diff(self.bounds))
        self.group_of = np.zeros((len(node_tuple), k), dtype=np.int64)
        self.group_of[self.hn, self.hdrop] = group
        self.node_tuple = node_tuple
        node_pieces = _node_pieces(piece_node, len(node_tuple))
        cols = np.array([[i * d1 + j for i in range(k) if i != drop for j in range(d1)]
                         for drop in range(k)], dtype=np.int64).reshape(k, (k - 1) * d1)
        self.ctx = (el, cones, tuples, pieces, boxes, node_pieces, cols, reference, ragged)
        self.cache = {}

    def neighbours(self, node):
        """Candidate partners of a node: (other node, own released finger,
        other's released finger), nodes on the node's own tuple left out."""
        k = self.group_of.shape[1]
        out_n, out_da, out_db = [], [], []
        for drop in range(k):
            g = self.group_of[node, drop]
            s_, e_ = self.bounds[g], self.bounds[g + 1]
            m = self.hn[s_:e_]
            keep = self.node_tuple[m] != self.node_tuple[node]
            out_n.append(m[keep])
            out_da.append(np.full(int(keep.sum()), drop, np.int64))
            out_db.append(self.hdrop[s_:e_][keep])
        return np.concatenate(out_n), np.concatenate(out_da), np.concatenate(out_db)


def edges_of(hinges, node):
    """Every edge of a node, searched now (and cached): a list of
    ``(other node, record)`` with ``record = (node_a, node_b, elements (k +
    1,), z (W,), pieces (2,))`` in the layout of the stored edges
    (``node_a < node_b``)."""
    if node in hinges.cache:
        return hinges.cache[node]
    other, da, db = hinges.neighbours(node)
    a = np.minimum(other, node)
    b = np.maximum(other, node)
    first = node < other
    d_a = np.where(first, da, db)
    d_b = np.where(first, db, da)
    out = []
    if len(other):
        res = _edge_search(hinges.ctx, a, b, d_a, d_b)[0]
        el, tuples, node_tuple = hinges.ctx[0], hinges.ctx[2], hinges.node_tuple
        e, ee, _, ep, ez = _edge_arrays(el, tuples, node_tuple, [res])
        for i in range(len(e)):
            o = int(e[i, 1]) if e[i, 0] == node else int(e[i, 0])
            out.append((o, (int(e[i, 0]), int(e[i, 1]), ee[i], ez[i], ep[i])))
    hinges.cache[node] = out
    return out


def _hinge_groups(tuples, node_tuple, E):
    """Every node once per finger it could release, grouped by the hinge
    (the other ``k - 1`` elements): node ``hn``, released finger ``hdrop``,
    and the group bounds (``hn[bounds[i]:bounds[i + 1]]`` share a hinge)."""
    k = tuples.shape[1]
    N = len(node_tuple)
    hk, hn, hdrop = [], [], []
    for drop in range(k):
        rest = np.delete(tuples[node_tuple], drop, axis=1)
        key = np.zeros(N, dtype=np.int64)
        for j in range(k - 1):
            key = key * E + rest[:, j]
        hk.append(key)
        hn.append(np.arange(N))
        hdrop.append(np.full(N, drop))
    hk, hn, hdrop = np.concatenate(hk), np.concatenate(hn), np.concatenate(hdrop)
    order = np.lexsort((hn, hk))
    hk, hn, hdrop = hk[order], hn[order], hdrop[order]
    bounds = np.r_[0, np.flatnonzero(np.diff(hk)) + 1, len(hk)] if len(hk) else np.zeros(1, int)
    return hn, hdrop, bounds


def _node_pieces(piece_node, N):
    """The pieces of every node, widest first, -1 padded: (N, most pieces)."""
    P = len(piece_node)
    npc = np.bincount(piece_node, minlength=N) if P else np.zeros(0, int)
    maxp = int(npc.max()) if N else 0
    node_pieces = np.full((N, max(maxp, 1)), -1, dtype=np.int64)
    if P:
        ordp = np.argsort(piece_node, kind="stable")
        firstp = np.r_[0, np.cumsum(npc)[:-1]]
        node_pieces[piece_node[ordp], np.arange(P) - firstp[piece_node[ordp]]] = ordp
    return node_pieces


def _candidate_pairs(bounds, hn, node_tuple):
    """Node pairs through every hinge, in chunks of about :data:`EDGE_CHUNK`
    (memory stays bounded): positions ``(ca, cb)`` in the hinge groups of
    :func:`_hinge_groups`, pairs of nodes on one tuple left out."""
    pending = []
    npend = 0
    for s_, e_ in zip(bounds[:-1], bounds[1:]):
        if e_ - s_ > 1:
            i, j = np.triu_indices(e_ - s_, k=1)
            pending.append((s_ + i, s_ + j))
            npend += len(i)
        if npend >= EDGE_CHUNK or (e_ == bounds[-1] and npend):
            ca = np.concatenate([x[0] for x in pending])
            cb = np.concatenate([x[1] for x in pending])
            pending, npend = [], 0
            ok = node_tuple[hn[ca]] != node_tuple[hn[cb]]
            yield ca[ok], cb[ok]


def _edge_arrays(el, tuples, node_tuple, found_parts):
    """The graph's edge arrays from the found pairs of :func:`_edge_search`."""
    k, D = el.fingers, el.dim
    d1 = D - 1
    if found_parts:
        cand_a, cand_b, drop_a, drop_b, wit, wp = (np.concatenate(x) for x in zip(*found_parts))
    else:
        W = (k + 1) * d1 + 2 * D
        cand_a = cand_b = drop_a = drop_b = np.zeros(0, np.int64)
        wit, wp = np.zeros((0, W)), np.zeros((0, 2), np.int64)
    ta, tb = tuples[node_tuple[cand_a]], tuples[node_tuple[cand_b]]
    G = len(cand_a)
    shared = ta[np.arange(k)[None, :] != drop_a[:, None]].reshape(G, k - 1)
    edges = np.column_stack([cand_a, cand_b]).astype(np.int64).reshape(G, 2)
    edge_elements = np.column_stack([shared, ta[np.arange(G), drop_a],
                                     tb[np.arange(G), drop_b]]).astype(np.int64)
    edge_witness = wit[:, :(k + 1) * d1].reshape(G, k + 1, d1)
    edge_pieces = wp.astype(np.int64).reshape(G, 2)
    return edges, edge_elements, edge_witness, edge_pieces, wit


def _boxes(el, cones, tuples, pieces, box, done, which, reference=False):
    """Bounding boxes of pieces' projections on ``u`` into ``box (P, U, 2)``:
    those of ``which`` not yet ``done`` (computed lazily: only pairs the
    cheap edge test leaves need them). Compiled with the rows assembled in
    place (:func:`regrasp.kernels.pieces.piece_boxes`); :func:`_boxes_reference`
    for any piece it cannot settle, and for all with ``reference``.
    Returns how many pieces it computed."""
    U = el.fingers * (el.dim - 1)
    todo = np.unique(np.asarray(which, dtype=np.int64))
    todo = todo[(todo >= 0)]
    todo = todo[~done[todo]]
    done[todo] = True
    if not len(todo):
        return 0
    sub = pieces.take(todo)
    if reference:
        bad = np.arange(len(todo))
    else:
        M, V = _row_shape(el, cones)
        status = np.zeros(len(todo), dtype=np.int8)
        out = np.zeros((len(todo), U, 2))
        _kpieces.piece_boxes(_geometry(el, cones, pieces.stresses), *_piece_args(tuples, sub),
                             M, V, U, np.ascontiguousarray(sub.centre), status, out)
        box[todo] = out
        bad = np.flatnonzero(status != 1)
    if len(bad):
        box[todo[bad]] = _boxes_reference(el, cones, tuples, sub.take(bad))
    return len(todo)


def _boxes_reference(el, cones, tuples, pieces):
    """:func:`_boxes` by numpy and :func:`lp.maximize_batch` (HiGHS where
    its kernel fails): (P, U, 2)."""
    U = el.fingers * (el.dim - 1)
    P = len(pieces)
    box = np.zeros((P, U, 2))
    step = max(1, BATCH // (2 * U))
    for lo in range(0, P, step):
        idx = np.arange(lo, min(P, lo + step))
        sub = pieces.take(idx)
        A, b = piece_rows(el, cones, tuples, sub)
        z0 = sub.centre
        # shift to the Chebyshev centre: the origin becomes strictly feasible
        b = b - np.einsum("pmv,pv->pm", A, z0)
        used = A.any(axis=1)
        order = np.argsort(~used, axis=1, kind="stable")
        A = np.take_along_axis(A, order[:, None, :], axis=2)
        nv = used.sum(axis=1)
        p, V = len(idx), A.shape[2]
        # objectives +-e_j for j < U (u columns come first in every layout)
        c = np.zeros((p, 2 * U, V))
        for j in range(U):
            c[:, 2 * j, j] = -1.0
            c[:, 2 * j + 1, j] = 1.0
        val, _ = lp.maximize_batch(np.repeat(A, 2 * U, axis=0), np.repeat(b, 2 * U, axis=0),
                                   c.reshape(p * 2 * U, V), np.repeat(nv, 2 * U))
        val = val.reshape(p, U, 2)
        box[idx, :, 0] = z0[:, :U] - val[:, :, 0]
        box[idx, :, 1] = z0[:, :U] + val[:, :, 1]
    return box


def _hinge_maps(k, d1, D, drop_a, drop_b):
    """Column maps of a candidate edge (witness layout: hinge u, own u of a,
    own u of b, q_a, q_b): variable v of a's pieces goes to ``map_a[v]``, of
    b's to ``map_b[v]``."""
    U = k * d1
    maps = []
    for drop, own, q in ((drop_a, (k - 1) * d1, (k + 1) * d1),
                         (drop_b, k * d1, (k + 1) * d1 + D)):
        mp = np.empty(U + D, dtype=np.int64)
        for i in range(k):
            base = own if i == drop else (i if i < drop else i - 1) * d1
            mp[i * d1:(i + 1) * d1] = base + np.arange(d1)
        mp[U:] = q + np.arange(D)
        maps.append(mp)
    return maps


def _edge_reference(ctx, na, nb, da, db):
    """One candidate edge by HiGHS, step by step as
    :func:`regrasp.kernels.edges.edges_cheap` then ``edges_joint`` do it.

    Returns (found, witness z, (piece a, piece b), LPs).
    """
    el, cones, tuples, pieces, boxes, node_pieces, cols, reference, ragged = ctx
    k, D = el.fingers, el.dim
    d1 = D - 1
    U = k * d1
    W = (k + 1) * d1 + 2 * D
    map_a, map_b = _hinge_maps(k, d1, D, da, db)
    lps = 0
    for forward in (True, False):
        src, dst, ds, dd = (na, nb, da, db) if forward else (nb, na, db, da)
        src_map, dst_map = (map_a, map_b) if forward else (map_b, map_a)
        ps = node_pieces[src, 0]
        z = np.zeros(W)
        z[src_map] = pieces.centre[ps]
        fixval = np.zeros(U + D)
        freemap = np.full(U + D, -1, dtype=np.int64)
        own = dst_map[dd * d1:(dd + 1) * d1]
        for v in range(U):
            if dst_map[v] < (k - 1) * d1:
                fixval[v] = z[dst_map[v]]
        freemap[dd * d1:(dd + 1) * d1] = np.arange(d1)
        freemap[U:] = d1 + np.arange(D)
        for pd in node_pieces[dst]:
            if pd < 0:
                break
            r, c, _ = _fixed_solve(ragged, np.array([pd]), fixval[None], freemap[None], d1 + D,
                                   reference=True)
            lps += 1
            if r[0] > -TOUCH:
                z[own] = c[0, :d1]
                z[dst_map[U:]] = c[0, d1:]
                return True, z, ((ps, pd) if forward else (pd, ps)), lps
    pa_ = node_pieces[na][node_pieces[na] >= 0]
    pb_ = node_pieces[nb][node_pieces[nb] >= 0]
    box = boxes.get(np.r_[pa_, pb_])
    pairs = []
    for p1 in pa_:
        for p2 in pb_:
            lo = np.maximum(box[p1, cols[da], 0], box[p2, cols[db], 0])
            hi = np.minimum(box[p1, cols[da], 1], box[p2, cols[db], 1])
            gap = float((hi - lo).min())
            if gap >= -1e-9:
                pairs.append((gap, p1, p2))
    pairs.sort(key=lambda t: -t[0])  # stable: most overlapping first
    for _, p1, p2 in pairs:
        r, c, _ = _joint_solve(ragged, np.array([p1]), np.array([p2]), map_a[None], map_b[None],
                               W, reference=True)
        lps += 1
        if r[0] > -TOUCH:
            return True, c[0], (p1, p2), lps
    return False, np.zeros(W), (-1, -1), lps


class _Boxes:
    """Pieces' u-boxes, computed when first asked for."""

    def __init__(self, el, cones, tuples, pieces, reference=False):
        self.args = (el, cones, tuples, pieces)
        self.reference = reference
        U = el.fingers * (el.dim - 1)
        self.box = np.zeros((len(pieces), U, 2))
        self.done = np.zeros(len(pieces), dtype=bool)
        self.lps = 0

    def get(self, which):
        n = _boxes(*self.args, self.box, self.done, which, self.reference)
        self.lps += 2 * self.box.shape[1] * n
        return self.box


def _edge_search(ctx, ca, cb, da, db):
    """Edges among candidate node pairs: the cheap witness extension, then
    joint LPs of box-overlapping piece pairs (compiled; HiGHS for pairs
    where an LP needs it, and for all with ``reference``).

    Returns the found pairs (ca, cb, da, db, witness z, pieces), the LPs
    solved, the joint LPs among them, the pairs HiGHS redid and the
    positions of the found pairs.
    """
    el, cones, tuples, pieces, boxes, node_pieces, cols, reference, ragged = ctx
    k, D = el.fingers, el.dim
    d1 = D - 1
    W = (k + 1) * d1 + 2 * D
    G = len(ca)
    f = np.ascontiguousarray
    ca, cb, da, db = (f(x, dtype=np.int64) for x in (ca, cb, da, db))
    status = np.zeros(G, dtype=np.int8)
    wit = np.zeros((G, W))
    wp = np.full((G, 2), -1, dtype=np.int64)
    nl = np.zeros(G, dtype=np.int64)
    joint = 0
    Ar, br, start = ragged
    if reference:
        todo = np.arange(G)
    else:
        if G:
            _kedges.edges_cheap(Ar, br, start, pieces.centre, node_pieces, ca, cb, da, db, k,
                                    d1, lp.CAP, TOUCH, status, wit, wp, nl)
        rest = np.flatnonzero(status == 0)
        if len(rest):
            box = boxes.get(np.r_[node_pieces[ca[rest]].ravel(), node_pieces[cb[rest]].ravel()])
            s2 = np.zeros(len(rest), dtype=np.int8)
            w2 = np.zeros((len(rest), W))
            p2 = np.full((len(rest), 2), -1, dtype=np.int64)
            n2 = np.zeros(len(rest), dtype=np.int64)
            _kedges.edges_joint(Ar, br, start, box, node_pieces, cols, f(ca[rest]),
                                    f(cb[rest]), f(da[rest]), f(db[rest]), k, d1, lp.CAP, TOUCH,
                                    s2, w2, p2, n2)
            status[rest], wit[rest], wp[rest] = s2, w2, p2
            nl[rest] += n2
            joint = int(n2.sum())
        todo = np.flatnonzero(status < 0)
    for g in todo:
        found, z, pp, n = _edge_reference(ctx, ca[g], cb[g], da[g], db[g])
        status[g] = 1 if found else 0
        wit[g], wp[g] = z, pp
        nl[g] += n
    hit = np.flatnonzero(status == 1)
    return ((ca[hit], cb[hit], da[hit], db[hit], wit[hit], wp[hit]), int(nl.sum()), joint,
            0 if reference else len(todo), hit)
