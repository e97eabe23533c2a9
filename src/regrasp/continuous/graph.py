"""The continuous switching graph: nodes of connected pieces, edges, components.

docs/design.md §7. A **node** is a connected part of one tuple's grasping
set: its pieces join when their projections on ``u`` meet (one LP over both
lifted polytopes with ``u`` tied; the solution is kept as the join). The
edges between nodes come from :mod:`regrasp.continuous.edges`. A slide
inside a piece is a straight segment in the lifted space, so it stays in
the piece: plans (:mod:`regrasp.continuous.plans`) are exact.
"""

import functools
import math
import time
from dataclasses import dataclass

import numpy as np

from .. import constants
from .cones import PYRAMID_SIDES, SHRINK, Cones, cone_options
from .edges import edges_of, find_edges, spanning_forest
from .elements import Elements
from .pieces import FIT_SAMPLES, Pieces, _balanced, _candidate_pieces, _concat
from .reach import bridges
from .rows import TOUCH, _joint_solve, _piece_cheb, _ragged_rows, lifted_dim

#: A piece needs a Chebyshev radius above this (normalised units) to count.
MIN_RADIUS = 1e-6
#: Objects with few tuples get more effort per tuple (:func:`effort`): up to
#: this many fitted grasps and pieces in all, and at most
#: :data:`MOST_FIT` and :data:`MOST_PIECES` per tuple.
FIT_BUDGET = 2 ** 19
PIECE_BUDGET = 2 ** 16
MOST_FIT = 64
MOST_PIECES = 16


def effort(tuples, fit_samples, max_pieces):
    """Fitted grasps and pieces per tuple for an object with ``tuples`` tuples.

    The configured values are the least (and 0 fitted grasps stays 0); an
    object with few tuples gets up to :data:`FIT_BUDGET` fitted grasps and
    :data:`PIECE_BUDGET` pieces in all (a 12-facet solid has 495 tuples, a 40-facet one 91,390), so its
    build costs about what a big object's does and holds more.
    """
    T = max(int(tuples), 1)
    fit = int(fit_samples)
    # no fitted stresses stays none (2D, or fit_samples 0)
    return (fit and max(fit, min(MOST_FIT, FIT_BUDGET // T)),
            max(int(max_pieces), min(MOST_PIECES, PIECE_BUDGET // T)))


@dataclass
class ContinuousGraph:
    """Nodes, edges and components of an object's continuous switching graph.

    Attributes
    ----------
    elements : Elements
    cones : Cones
    mu, cone_edges, margin : float, int, float
    tuples : (T, k) int32
        Every tuple of distinct elements, ascending.
    pieces : Pieces
        Pieces with an interior, grouped by tuple, with ``node`` ids.
    piece_node : (P,) int64
    node_tuple : (N,) int64
    node_piece : (N,) int64
        The node's widest piece (its witness is that piece's centre).
    node_component : (N,) int64
    edges : (G, 2) int64
        ``node_a < node_b``: a spanning forest of the graph's edges (one
        tree per component; :func:`.edges.find_edges`). The other edges are
        not materialised: :meth:`edges_of` searches a node's edges when a
        plan needs them.
    edge_witness : (G, k + 1, D - 1) float64 and edge_elements (G, k + 1)
        The switching grasp: the ``k - 1`` shared fingers, then node a's own
        finger, then node b's.
    edge_pieces : (G, 2) int64
        The two pieces the witness lies in.
    edge_z : (G, (k + 1) (D - 1) + 2 D) float64
        The whole LP solution: shared, own a, own b positions, then ``q_a``
        and ``q_b``.
    joins : dict (piece_a, piece_b) -> z, one per node-internal join
        ``z = (u, q_a, q_b)``.
    stats : dict
    hinges : the hinge groups and search context of :meth:`edges_of`
    """

    elements: Elements
    cones: Cones
    mu: float
    cone_edges: int
    margin: float
    tuples: np.ndarray
    pieces: Pieces
    piece_node: np.ndarray
    node_tuple: np.ndarray
    node_piece: np.ndarray
    node_component: np.ndarray
    edges: np.ndarray
    edge_elements: np.ndarray
    edge_witness: np.ndarray
    edge_pieces: np.ndarray
    edge_z: np.ndarray
    joins: dict
    stats: dict
    hinges: object = None

    @property
    def n_nodes(self):
        return len(self.node_tuple)

    @functools.cached_property
    def adjacency(self):
        """Node adjacency, symmetric CSR; entry ``g + 1`` for edge ``g``."""
        from scipy.sparse import csr_matrix

        N, G = self.n_nodes, len(self.edges)
        a, b = self.edges[:, 0], self.edges[:, 1]
        ids = np.arange(1, G + 1)
        return csr_matrix((np.r_[ids, ids], (np.r_[a, b], np.r_[b, a])), shape=(N, N))

    def edges_of(self, node):
        """Every edge of a node (searched when first asked, then cached): a
        list of ``(other node, (node_a, node_b, elements, z, pieces))``."""
        return edges_of(self.hinges, int(node))

    def all_edges(self):
        """Every edge of the graph, searched now: (G, 2) int64 node pairs,
        ``node_a < node_b``, sorted. Costs an edge search per candidate
        pair: for tests and small objects (the build stores a spanning
        forest only)."""
        pairs = {(min(n, o), max(n, o)) for n in range(self.n_nodes) for o, _ in
                 self.edges_of(n)}
        return np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)

    @functools.cached_property
    def join_neighbours(self):
        """Pieces joined to each piece inside a node: dict piece -> list of pieces."""
        out = {}
        for p, q in self.joins:
            out.setdefault(p, []).append(q)
            out.setdefault(q, []).append(p)
        return out

    def node_witness(self, node):
        """Local coordinates (k, D - 1) of a node's witness grasp."""
        el = self.elements
        z = self.pieces.centre[self.node_piece[node]]
        return z[:el.fingers * (el.dim - 1)].reshape(el.fingers, el.dim - 1)

    def node_witnesses(self):
        """Every node's tuple (N, k) and the local coordinates (N, k, D - 1) of its witness."""
        el = self.elements
        k, d1 = el.fingers, el.dim - 1
        tup = self.tuples[self.node_tuple] if self.n_nodes else np.zeros((0, k), np.int32)
        u = self.pieces.centre[self.node_piece][:, :k * d1].reshape(-1, k, d1)
        return tup, u

    def positions(self, elements, u):
        """World positions (..., 3) of fingers (zero z in 2D)."""
        x = self.elements.world(elements, u)
        if self.elements.dim == 2:
            x = np.concatenate([x, np.zeros(x.shape[:-1] + (1,))], axis=-1)
        return x


def _components(n, a, b):
    """Connected components of ``n`` vertices joined by the pairs ``(a, b)``,
    numbered in the order of their smallest vertex."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if n == 0:
        return np.zeros(0, dtype=np.int64)
    a = np.asarray(a, dtype=np.int64)
    g = coo_matrix((np.ones(len(a), dtype=np.int8), (a, np.asarray(b, dtype=np.int64))),
                   shape=(n, n))
    _, lab = connected_components(g, directed=False)
    first = np.full(lab.max() + 1, n, dtype=np.int64)
    np.minimum.at(first, lab, np.arange(n))
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))
    return rank[lab]


def build_graph(el, mu=constants.MU, cone_edges=constants.CONE_EDGES, margin=constants.MARGIN,
                shrink=SHRINK, max_choices=4, max_pieces=2, reference=False, max_tuples=None,
                fit_samples=None, seed=0, balance="pyramid", sides=None, fixed=None,
                adapt=True, narrow=0.0):
    """Pieces, nodes, edges and components of an object's continuous graph.

    Parameters
    ----------
    el : Elements
    mu, cone_edges, margin
        The friction model of the exact test (:func:`contact.cone_edges`).
    shrink : float
        Sub-cones use ``shrink`` times the exact cone's friction.
    max_choices : int
        Sub-cone choices tried per tuple (widest first), each with every
        choice of sides.
    max_pieces : int
        Pieces kept per tuple (the widest, by Chebyshev radius); with
        ``adapt``, raised for objects with few tuples (:func:`effort`).
    reference : bool
        Solve every Chebyshev LP with HiGHS (slow; for tests and benchmarks).
    max_tuples : int or None
        Refuse objects with more tuples than this (ValueError).
    fit_samples : int or None
        Random grasps per tuple that balanced stresses are fitted to (3D
        only; :data:`.pieces.FIT_SAMPLES` when None, 0 for none); with
        ``adapt``, raised for objects with few tuples (:func:`effort`).
    seed : int
        Seed of those random grasps.
    balance, sides, fixed
        The cone of balanced pieces, the sides of the sub-cone pyramids
        (:func:`.cones.cone_options`) and whether concurrent and fixed
        pattern pieces are built (None: in 2D only); ``"circle"``, 6 and
        True were the representation before, kept for benchmarks.
    adapt : bool
        Raise the effort per tuple of objects with few tuples.
    narrow : float or (E,) float
        Radians the cones are narrowed by, one for all elements or one each (3D;
        :func:`.cones.cone_options`): the pieces then hold with each finger's normal
        anywhere within its element's ``narrow`` of the element's normal.

    Returns
    -------
    ContinuousGraph
    """
    from . import lp

    t0 = time.perf_counter()
    unsolved0 = lp.unsolved
    tuples = _tuples(el, max_tuples)
    cones = cone_options(el, mu, cone_edges, margin, shrink,
                         PYRAMID_SIDES if sides is None else int(sides), balance, narrow)
    fit_samples = 0 if el.dim == 2 else FIT_SAMPLES if fit_samples is None else fit_samples
    if adapt:
        fit_samples, max_pieces = effort(len(tuples), fit_samples, max_pieces)
    cand = _candidate_pieces(el, cones, tuples, max_choices, fit_samples, seed, fixed)
    pieces, fallback = _widest_pieces(el, cones, tuples, cand, max_pieces, reference)
    t1 = time.perf_counter()
    ragged = _ragged_rows(el, cones, tuples, pieces)
    piece_node, node_tuple, node_piece, joins, join_lps, join_fallback = _nodes(
        el, pieces, ragged, max_pieces, reference)
    # own pieces that bridge a tuple's nodes, then the nodes again
    bt, bs = bridges(el, cones, tuples, pieces, piece_node, node_piece)
    n_bridges = 0
    if len(bt):
        del ragged, joins
        pieces, n_bridges, fb = _with_bridges(el, cones, tuples, pieces, bt, bs, reference)
        fallback += fb
        ragged = _ragged_rows(el, cones, tuples, pieces)
        piece_node, node_tuple, node_piece, joins, more_lps, more_fallback = _nodes(
            el, pieces, ragged, max_pieces, reference)
        join_lps += more_lps
        join_fallback += more_fallback
    t2 = time.perf_counter()
    arrays, counts, hinges = find_edges(el, cones, tuples, pieces, ragged, piece_node,
                                        node_tuple, reference)
    edges, edge_elements, edge_witness, edge_pieces, edge_z = arrays
    node_component = _components(len(node_tuple), edges[:, 0], edges[:, 1])
    t3 = time.perf_counter()
    counts["lps"] = len(cand) + join_lps + counts["pair_lps"] + counts["box_lps"]
    counts["lp_fallback"] += fallback + join_fallback
    stats = _stats(el, tuples, cand, pieces, node_component, len(edges), counts,
                   (t0, t1, t2, t3))
    stats.update(fit_samples=int(fit_samples), max_pieces=int(max_pieces),
                 bridge_pieces=int(n_bridges), lp_unsolved=lp.unsolved - unsolved0)
    return ContinuousGraph(el, cones, float(mu), int(cone_edges), float(margin),
                           tuples.astype(np.int32), pieces, piece_node.astype(np.int64),
                           node_tuple, node_piece, node_component.astype(np.int64), edges,
                           edge_elements, edge_witness, edge_pieces, edge_z, joins, stats,
                           hinges)


def _tuples(el, max_tuples=None):
    """Every tuple of ``k`` distinct elements, ascending: (T, k) int64."""
    from itertools import combinations

    k, E = el.fingers, len(el)
    if E < k:
        raise ValueError(f"{k} fingers need at least {k} elements, got {E}")
    T = math.comb(E, k)
    if max_tuples is not None and T > max_tuples:
        raise ValueError(f"{E} elements give {T} tuples, more than max_tuples={max_tuples}")
    return np.fromiter((e for c in combinations(range(E), k) for e in c), dtype=np.int64,
                       count=T * k).reshape(T, k)


def _widest_pieces(el, cones, tuples, cand, max_pieces, reference=False):
    """The candidates with an interior, the widest ``max_pieces`` of every
    tuple, with their Chebyshev radii and centres: (pieces, LP fallback)."""
    radius, centre, fallback = _piece_cheb(el, cones, tuples, cand, reference)
    keep = np.flatnonzero(radius > MIN_RADIUS)
    # widest first; radii equal to 1e-9 (symmetric patterns) tie, and the
    # first candidate wins (so rounding cannot change which pieces are kept)
    keep = keep[np.lexsort((keep, -np.round(radius[keep], 9), cand.tuple[keep]))]
    # the widest max_pieces of every tuple
    tk = cand.tuple[keep]
    first = np.r_[0, np.flatnonzero(np.diff(tk)) + 1] if len(tk) else np.zeros(0, int)
    rank = np.arange(len(tk)) - np.repeat(first, np.diff(np.r_[first, len(tk)]))
    keep = keep[rank < max_pieces]
    pieces = cand.take(keep)
    pieces.radius = radius[keep]
    pieces.centre = np.ascontiguousarray(centre[keep])
    return pieces, fallback


def _with_bridges(el, cones, tuples, pieces, bt, bs, reference=False):
    """The pieces with the bridging pieces ``(tuple bt, stress bs)`` of
    :func:`.reach.bridges` added (those with an interior), after the pieces
    of their tuple (whose first stays the widest): (pieces, added, LP
    fallback)."""
    new = _balanced(bt, bs, pieces.stresses)
    radius, centre, fallback = _piece_cheb(el, cones, tuples, new, reference)
    ok = np.flatnonzero(radius > MIN_RADIUS)
    new.radius, new.centre = radius, centre
    new = new.take(ok)
    both = _concat([pieces, new], new.stresses)
    order = np.lexsort((np.arange(len(both)), both.tuple))
    return both.take(order), len(ok), fallback


def _nodes(el, pieces, ragged, max_pieces, reference=False):
    """Nodes: the pieces of one tuple that meet (pieces are grouped by tuple),
    joined by a spanning forest of the meetings (one LP over both pieces
    with ``u`` tied each).

    Returns piece_node, node_tuple, node_piece (node ids in the order of
    their widest, i.e. smallest, piece), the joins ``{(pa, pb): z}``, the
    join LPs solved and the LP fallback.
    """
    k, D = el.fingers, el.dim
    U = k * (D - 1)
    V = lifted_dim(el)
    P = len(pieces)
    ia, ib = [], []
    most = int(np.bincount(pieces.tuple).max()) if P else 0
    for off in range(1, max(most, 1)):
        same = np.flatnonzero(pieces.tuple[:-off] == pieces.tuple[off:]) if P > off else []
        ia.append(np.asarray(same, dtype=np.int64))
        ib.append(np.asarray(same, dtype=np.int64) + off)
    pa_all = np.concatenate(ia) if ia else np.zeros(0, np.int64)
    pb_all = np.concatenate(ib) if ib else np.zeros(0, np.int64)
    joins = {}
    base = np.arange(V)
    map_a = base  # u then q_a
    map_b = np.where(base < U, base, base + D)  # u then q_b
    # a spanning forest of the joins: a pair already joined through others is
    # never solved (the components are the same)
    lps = [0, 0]

    def search(idx):
        r, c, fb = _joint_solve(ragged, pa_all[idx], pb_all[idx],
                                np.repeat(map_a[None], len(idx), 0),
                                np.repeat(map_b[None], len(idx), 0), U + 2 * D, reference)
        lps[0] += len(idx)
        lps[1] += fb
        meet = r > -TOUCH
        joins.update(zip(zip(pa_all[idx[meet]].tolist(), pb_all[idx[meet]].tolist()), c[meet]))
        return idx[meet]

    hit = spanning_forest(P, pa_all, pb_all, search)
    solved, fallback = lps
    fa, fb_ = pa_all[hit], pb_all[hit]
    piece_node = _components(P, fa, fb_)
    N = int(piece_node.max()) + 1 if P else 0
    node_piece = np.full(N, P, dtype=np.int64)
    np.minimum.at(node_piece, piece_node, np.arange(P))
    return piece_node, pieces.tuple[node_piece], node_piece, joins, solved, fallback


def _stats(el, tuples, cand, pieces, node_component, n_edges, counts, times):
    """The graph's ``stats`` row (counts of every stage, LPs, seconds)."""
    t0, t1, t2, t3 = times
    N = len(node_component)
    sizes = np.bincount(node_component) if N else np.zeros(0, int)
    return {
        "elements": len(el), "tuples": len(tuples),
        "tuples_with_pieces": int(len(np.unique(pieces.tuple))),
        "candidate_pieces": len(cand), "pieces": len(pieces),
        "nodes": N, "edges": n_edges, "components": int(len(sizes)),
        "largest_component": int(sizes.max()) if N else 0,
        "candidate_pairs": int(counts["candidate_pairs"]),
        "searched_pairs": int(counts["searched_pairs"]), "pair_lps": int(counts["pair_lps"]),
        "joint_lps": int(counts["joint_lps"]), "box_lps": int(counts["box_lps"]),
        "lps": int(counts["lps"]), "lp_fallback": int(counts["lp_fallback"]),
        "seconds_pieces": t1 - t0, "seconds_nodes": t2 - t1,
        "seconds_edges": t3 - t2, "seconds": t3 - t0,
    }
