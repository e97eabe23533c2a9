"""Switch-and-slide plans on a continuous switching graph.

docs/design.md §7. A query gives a start and a goal grasp as finger
positions on the object. Each is snapped to its nearest elements (edges or
facets) and located in a piece of the graph. The node path with the fewest
switches comes from an A* search over the graph's edges (searched as it reaches them); it
becomes steps:

- ``slide``: the fingers move along a straight segment in the lifted space
  of one convex piece (positions and concurrency point), from the current
  grasp to the next waypoint: a point shared with the next piece of the
  same node, or the switching grasp of the next edge. Both ends lie in the
  closed convex piece, so the whole segment does.
- ``switch``: at an edge's witness grasp the spare finger is placed on the
  new element, then the old finger is lifted.

Every grasp a plan outputs passes the exact wrench-space test (HiGHS), and
every slide is also checked at dense samples along it (the compiled
kernel, HiGHS where it is undecided).
"""

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from .. import continuous as C

#: Why a query end that is force closure cannot be planned: the pieces miss it.
MISSED = ("force closure, but outside the computed grasping sets (the sufficient "
          "conditions miss it)")
#: Samples per slide checked by the exact test.
SLIDE_SAMPLES = 16
#: Node expansions of the fewest-switch search before it takes the stored
#: spanning forest's path.
MAX_EXPANSIONS = 2000


@dataclass
class Step:
    """One plan step: the grasp after it (elements ascending, positions in that order)."""

    action: str
    elements: np.ndarray
    positions: np.ndarray  # (f, 3) world
    release: int = -1
    place: int = -1
    depth: float = float("nan")


@dataclass
class SlidePlan:
    found: bool
    reason: str = ""
    steps: list = field(default_factory=list)
    start_elements: np.ndarray = None
    goal_elements: np.ndarray = None
    verified: bool = False
    switches: int = 0
    slides: int = 0


def snap(graph, points):
    """Nearest distinct elements of finger points and the local coordinates there.

    Parameters
    ----------
    points : (k, D) or (k, 3) float
        World positions (a zero third coordinate is dropped in 2D).

    Returns
    -------
    elements : (k,) int64 ascending
    u : (k, D - 1) float64 in that order
    distance : float
        The largest distance of a finger from its element.
    """
    el = graph.elements
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[0] != el.fingers or pts.shape[1] not in (el.dim, 3):
        raise ValueError(f"a grasp needs {el.fingers} points with {el.dim} coordinates, "
                         f"got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise ValueError("grasp positions must be finite")
    pts = pts[:, :el.dim]
    dist = el.distance(pts)
    # greedy distinct assignment, closest pairs first
    order = np.dstack(np.unravel_index(np.argsort(dist, axis=None), dist.shape))[0]
    chosen = np.full(len(pts), -1)
    used = set()
    for f, e in order:
        if chosen[f] < 0 and e not in used:
            chosen[f] = e
            used.add(e)
    srt = np.argsort(chosen)
    elements = chosen[srt].astype(np.int64)
    u = el.local(elements, pts[srt])
    return elements, u, float(dist[np.arange(len(pts)), chosen].max())


def locate(graph, elements, u):
    """The pieces of the graph that contain a grasp.

    Returns
    -------
    list of (piece, z)
        ``z`` the lifted point (positions and a concurrency point).
    """
    ti = _tuple_index(graph, elements)
    if ti < 0:
        return []
    pt = graph.pieces.tuple
    idx = np.arange(np.searchsorted(pt, ti), np.searchsorted(pt, ti, side="right"))
    if not len(idx):
        return []
    inside, q = C.contains(graph, idx, np.repeat(u[None], len(idx), axis=0))
    out = []
    for p, ok, qq in zip(idx, inside, q):
        if ok:
            out.append((int(p), np.r_[u.reshape(-1), qq]))
    return out


def _tuple_index(graph, elements):
    t = graph.tuples
    key = np.asarray(elements, dtype=np.int64)
    E = len(graph.elements)
    enc = np.zeros(len(t), dtype=np.int64)
    for j in range(t.shape[1]):
        enc = enc * E + t[:, j]
    want = 0
    for e in key:
        want = want * E + int(e)
    i = np.searchsorted(enc, want)
    return int(i) if i < len(enc) and enc[i] == want else -1


def _edge_keeps(graph, rec, forward, keep):
    """Whether an edge's witness grasps keep ``keep`` (world positions (f, 3) -> bool): the
    grasp before the switch, the ``k + 1`` fingers of its landing, and the grasp after."""
    el = graph.elements
    k, d1 = el.fingers, el.dim - 1
    (_, ea, za), (_, eb, zb), _, pl = _edge_points(graph, rec, forward)
    ua, ub = za[:k * d1].reshape(k, d1), zb[:k * d1].reshape(k, d1)
    landing = np.vstack([ua, ub[list(eb).index(pl)][None]])
    return bool(keep(graph.positions(ea, ua)) and keep(graph.positions(eb, ub)) and
                keep(graph.positions(np.r_[ea, pl], landing)))


def _node_path(graph, start, goal, keep=None):
    """Fewest-switch node path: [(node, next node, edge record)...], None when unreachable.

    A* over the graph's edges, each node's searched when the search first
    expands it (:meth:`continuous.ContinuousGraph.edges_of`), with the bound
    "elements of the goal's tuple not yet held" (a switch places one
    element: admissible and consistent). With ``keep``, only edges whose witness
    grasps keep it (:func:`_edge_keeps`). After :data:`MAX_EXPANSIONS`
    expansions it takes the path in the stored spanning forest instead (a
    valid plan, perhaps with more switches).
    """
    import heapq

    if start == goal:
        return []
    tuples = graph.tuples[graph.node_tuple]
    want = tuples[goal]
    k = tuples.shape[1]

    def bound(n):
        return k - int(np.isin(tuples[n], want).sum())

    best = {start: 0}
    prev = {}
    heap = [(bound(start), 0, start)]
    expansions = 0
    while heap and expansions < MAX_EXPANSIONS:
        _, neg, n = heapq.heappop(heap)
        if n == goal:
            path = []
            while n != start:
                p, rec = prev[n]
                path.append((p, n, rec))
                n = p
            return path[::-1]
        if -neg > best[n]:
            continue
        expansions += 1
        for o, rec in graph.edges_of(n):
            if keep is not None and not _edge_keeps(graph, rec, rec[0] == n, keep):
                continue
            if best[n] + 1 < best.get(o, np.inf):
                best[o] = best[n] + 1
                prev[o] = (n, rec)
                heapq.heappush(heap, (best[o] + bound(o), -best[o], o))
    if keep is not None and not heap:  # every switch path breaks ``keep``
        return None
    return _forest_path(graph, start, goal)


def _forest_path(graph, start, goal):
    """The node path in the stored spanning forest, None when unreachable."""
    from scipy.sparse.csgraph import breadth_first_order

    adj = graph.adjacency
    _, pred = breadth_first_order(adj, start, directed=False, return_predecessors=True)
    if goal != start and pred[goal] < 0:
        return None
    path = []
    n = goal
    while n != start:
        p = int(pred[n])
        g = int(adj[p, n]) - 1
        rec = (int(graph.edges[g, 0]), int(graph.edges[g, 1]), graph.edge_elements[g],
               graph.edge_z[g], graph.edge_pieces[g])
        path.append((p, n, rec))
        n = p
    return path[::-1]


def _piece_path(graph, a, b):
    """Pieces of one node from a to b, through their joins: [a, .., b], None when not joined."""
    if a == b:
        return [a]
    nbr = graph.join_neighbours
    prev = {a: -1}
    dq = deque([a])
    while dq:
        p = dq.popleft()
        if p == b:
            break
        for q in nbr.get(p, []):
            if q not in prev:
                prev[q] = p
                dq.append(q)
    if b not in prev:
        return None
    path = [b]
    while path[-1] != a:
        path.append(prev[path[-1]])
    return path[::-1]


def _join_point(graph, p, q):
    """The lifted points of a join of pieces p and q: (z in p, z in q)."""
    el = graph.elements
    U = el.fingers * (el.dim - 1)
    D = el.dim
    key = (min(p, q), max(p, q))
    z = graph.joins[key]
    za = np.r_[z[:U], z[U:U + D]]
    zb = np.r_[z[:U], z[U + D:U + 2 * D]]
    return (za, zb) if p < q else (zb, za)


def _edge_points(graph, rec, forward):
    """Lifted points of an edge's witness in its two pieces, in travel order
    (``rec = (node_a, node_b, elements, z, pieces)``)."""
    el = graph.elements
    k, d1, D = el.fingers, el.dim - 1, el.dim
    _, _, ee, z, pieces = rec
    shared, own_a, own_b = ee[:k - 1], ee[k - 1], ee[k]
    upos = {int(e): z[i * d1:(i + 1) * d1] for i, e in enumerate(shared)}
    qa = z[(k + 1) * d1:(k + 1) * d1 + D]
    qb = z[(k + 1) * d1 + D:]

    def lifted(own, uo, q):
        els = np.sort(np.r_[shared, own])
        uu = dict(upos)
        uu[int(own)] = uo
        return els, np.r_[np.concatenate([uu[int(e)] for e in els]), q]

    ea, za = lifted(own_a, z[(k - 1) * d1:k * d1], qa)
    eb, zb = lifted(own_b, z[k * d1:(k + 1) * d1], qb)
    pa, pb = pieces
    if forward:
        return (int(pa), ea, za), (int(pb), eb, zb), int(own_a), int(own_b)
    return (int(pb), eb, zb), (int(pa), ea, za), int(own_b), int(own_a)


def plan(graph, start, goal, max_snap=None, reach=True, keep=None):
    """A switch-and-slide plan between two grasps given as positions.

    Parameters
    ----------
    graph : continuous.ContinuousGraph
    start, goal : (k, D) or (k, 3) float
        World finger positions.
    max_snap : float or None
        Refuse fingers farther than this from their element (world units);
        1 % of the object's radius when None.
    reach : bool
        Hold an end no piece contains through its own piece
        (:func:`continuous.reach.reach`); False asks the stored pieces only
        (as before; for benchmarks).
    keep : callable or None
        World positions (f, 3) -> bool: the node search takes only switches whose grasps
        keep it (the hand's constraints; the plan's slides are not checked here).

    Returns
    -------
    SlidePlan
    """
    if max_snap is None:
        max_snap = 0.01 * graph.elements.radius
    ends = []
    known = {}
    for name, pts in (("start", start), ("goal", goal)):
        elements, piece, z, own, why = _end(graph, name, pts, max_snap, reach)
        known[f"{name}_elements"] = elements
        if why:
            return SlidePlan(False, why, **known)
        ends.append((elements, piece, z, own))
    (se, sp, sz, sown), (ge, gp, gz, gown) = ends
    sn, gn = int(graph.piece_node[sp]), int(graph.piece_node[gp])
    out = SlidePlan(False, start_elements=se, goal_elements=ge)
    if graph.node_component[sn] != graph.node_component[gn]:
        out.reason = "start and goal are in different components"
        return out
    path = _node_path(graph, sn, gn, keep)
    if path is None:  # only where ``keep`` cuts the component
        out.reason = "no switch path whose grasps keep the hand constraints"
        return out
    segments = _segments(graph, path, (se, sp, sz), (gp, gz))
    # an end held through its own pieces slides along its trail to where it
    # meets the graph (each slide inside one own piece)
    if sown is not None:
        way = sown + [sz]
        segments[:0] = [("slide", -1, a, b, se) for a, b in zip(way[:-1], way[1:])]
        sz = sown[0]
    if gown is not None:
        way = [gz] + gown[::-1]
        segments += [("slide", -1, a, b, ge) for a, b in zip(way[:-1], way[1:])]
    steps, checks, wide, dense = _steps(graph, segments, se, sz)
    out.switches = sum(s.action == "switch" for s in steps)
    out.slides = sum(s.action == "slide" for s in steps)
    # a plan that fails its exact re-check is kept (steps and all), not found
    out.reason = _verify(graph, steps, checks, wide, dense)
    out.found = out.verified = not out.reason
    out.steps = steps
    return out


def _end(graph, name, pts, max_snap, reach=True):
    """Snap one end of a query to the object and locate it in the graph.

    Returns (elements, piece, z, own, reason): the lifted point ``z`` in the
    first piece that contains the grasp; or, for a grasp no piece contains,
    where its trail of own pieces meets a piece (:func:`continuous.reach.reach`),
    with ``own`` the grasp and its waypoints (lifted points) to slide along;
    or piece -1 with the reason why there is none.
    """
    elements, u, dist = snap(graph, pts)
    if dist > max_snap:
        return elements, -1, None, None, \
            f"{name} grasp is {dist:.3g} from the object's boundary"
    where = locate(graph, elements, u)
    if where:
        return elements, where[0][0], where[0][1], None, ""
    ti = _tuple_index(graph, elements) if reach else -1
    if ti >= 0:
        piece, z, trail = C.reach(graph, np.array([ti]), u[None])
        if piece[0] >= 0:
            q = np.zeros(graph.elements.dim)
            own = [np.r_[w, q] for w in np.vstack([u.reshape(1, -1), trail[0]])]
            return elements, int(piece[0]), z[0], own, ""
    fc, _ = C.exact_fc(graph, elements[None], u[None], reference=True)
    why = MISSED if fc[0] else "not force closure"
    return elements, -1, None, None, f"{name} grasp is {why}"


def _segments(graph, path, start, goal):
    """The lifted trajectory along a node path, from ``start = (elements,
    piece, z)`` to ``goal = (piece, z)``: ``("slide", piece, z0, z1,
    elements)`` inside one piece, through the joins of a node's pieces, and
    ``("switch", elements, z, release, place, z before, elements before)``
    at every edge's witness."""
    segments = []
    cur_el, cur_piece, cur_z = start

    def slide_to(piece_to, z_to):
        nonlocal cur_piece, cur_z
        chain = _piece_path(graph, cur_piece, piece_to)
        if chain is None:
            raise RuntimeError("pieces of one node are not joined")
        for p, q in zip(chain[:-1], chain[1:]):
            zp, zq = _join_point(graph, p, q)
            segments.append(("slide", p, cur_z, zp, cur_el))
            cur_piece, cur_z = q, zq
        segments.append(("slide", cur_piece, cur_z, z_to, cur_el))
        cur_z = z_to

    for a, b, rec in path:
        forward = rec[0] == a
        (pa, ea, za), (pb, eb, zb), rel, pl = _edge_points(graph, rec, forward)
        slide_to(pa, za)
        segments.append(("switch", eb, zb, rel, pl, za, ea))
        cur_piece, cur_z, cur_el = pb, zb, eb
    slide_to(*goal)
    return segments


def _steps(graph, segments, se, sz):
    """The plan's steps from the start grasp ``(se, sz)`` along the segments
    (slides that do not move the fingers left out), and the grasps to check:
    every step's, the ``k + 1`` finger grasp of every switch, and dense
    samples along every slide, each as (elements list, positions list)."""
    el = graph.elements
    k, d1 = el.fingers, el.dim - 1
    U = k * d1
    steps = [Step("start", se, graph.positions(se, sz[:U].reshape(k, d1)))]
    checks = ([se], [sz[:U].reshape(k, d1)])
    wide = ([], [])
    dense = ([], [])
    for seg in segments:
        if seg[0] == "slide":
            _, p, z0, z1, els = seg
            if np.allclose(z0[:U], z1[:U], atol=1e-12):
                continue
            u1 = z1[:U].reshape(k, d1)
            steps.append(Step("slide", els, graph.positions(els, u1)))
            checks[0].append(els)
            checks[1].append(u1)
            for t in np.linspace(0.0, 1.0, SLIDE_SAMPLES + 2)[1:-1]:
                dense[0].append(els)
                dense[1].append(((1 - t) * z0[:U] + t * z1[:U]).reshape(k, d1))
        else:
            _, eb, zb, rel, pl, za, ea = seg
            # the k + 1 finger grasp in between, then the grasp after the switch
            ua = za[:U].reshape(k, d1)
            ub = zb[:U].reshape(k, d1)
            wide[0].append(np.r_[ea, pl])
            wide[1].append(np.vstack([ua, ub[list(eb).index(pl)][None]]))
            steps.append(Step("switch", eb, graph.positions(eb, ub), release=rel, place=pl))
            checks[0].append(eb)
            checks[1].append(ub)
    return steps, checks, wide, dense


def _verify(graph, steps, checks, wide, dense):
    """The exact re-check of a plan: every step's grasp and every switch's
    ``k + 1`` finger grasp by HiGHS (the steps get their depths), the slides'
    samples by the compiled test (HiGHS where it is undecided).

    Returns "" when every check passes, else the reason naming the first
    step that failed.
    """
    fc, depth = C.exact_fc(graph, np.array(checks[0]), np.array(checks[1]), reference=True)
    for s, d in zip(steps, depth):
        s.depth = float(d)
    failures = [(i, f"step {i} ({steps[i].action}): its grasp fails the exact "
                    "force-closure test (HiGHS)") for i in np.flatnonzero(~fc)]
    if wide[0]:
        fcw, _ = C.exact_fc(graph, np.array(wide[0]), np.array(wide[1]), reference=True)
        at = [i for i, s in enumerate(steps) if s.action == "switch"]
        failures += [(at[j], f"step {at[j]} (switch): the {len(wide[0][j])}-finger grasp "
                             "before the lift fails the exact force-closure test (HiGHS)")
                     for j in np.flatnonzero(~fcw)]
    if dense[0]:
        fcd, _ = C.exact_fc(graph, np.array(dense[0]), np.array(dense[1]))
        at = [i for i, s in enumerate(steps) if s.action == "slide"]
        ts = np.linspace(0.0, 1.0, SLIDE_SAMPLES + 2)[1:-1]
        failures += [(at[j // SLIDE_SAMPLES], f"step {at[j // SLIDE_SAMPLES]} (slide): the "
                      f"grasp {ts[j % SLIDE_SAMPLES]:.0%} of the way fails the exact "
                      "force-closure test") for j in np.flatnonzero(~fcd)]
    return min(failures)[1] if failures else ""