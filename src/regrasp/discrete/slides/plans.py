"""Plans that mix finger switches and slides on a discrete graph (docs/design.md §9).

Moves from a grasp:
- a **switch** (only with a spare finger): a grasp sharing a hinge, one lift;
- a **one-finger slide**: an edge of :class:`~regrasp.discrete.slides.edges.SlideEdges`, no lift;
- a **two-finger slide**: two fingers move along their paths at once to a grasp of
  the graph; checked lazily (:func:`~regrasp.discrete.slides.moves.two_finger_ok`) only
  when the search takes it off the queue.

The objective ``lifts`` is the fewest lifts, then the shortest total slide length
(the sum of the moving fingers' path lengths). It is a lazy A* over the grasps with
the cost ``(lifts, length)`` in lexicographic order (the length in whole multiples of
:data:`COST_QUANTUM` of the object's radius) and the bound ``(h_lift, h_len)``:
``h_lift`` the lifts between the slide regions of the grasp and of the goal (a BFS
over regions joined by switches: exact for switches and one-finger slides), and
``h_len`` the least total straight-line distance that the fingers not lifted must
slide to reach the goal's contacts (any matching). Two-finger slides can join slide
regions without a lift, so with them ``h_lift`` may overestimate: the plan is then
lift-minimal over switches and one-finger slides, and takes the two-finger slides
the search meets.
"""

import heapq
import itertools

import numpy as np

from ..search import _lands, constraints
from .levels import SlideLevels
from .moves import slide_states, two_finger_ok

#: Grasps a search may take off its queue before it gives up.
MAX_EXPANSIONS = 5000
#: The same across switch components, where only a two-finger slide can join the ends.
CROSS_EXPANSIONS = 500
#: The search's length cost counts whole multiples of this share of the object's radius.
#: Then the sums of one set of slides are equal bit for bit in any order and any units, and
#: a tie between equally long plans breaks the same way in metres and in millimetres.
COST_QUANTUM = 1e-12

_SWITCHES = "switches"  # a queue entry that stands for a grasp's switch moves
_PERMS = np.array(list(itertools.permutations(range(4))), np.int64)


class Move:
    """One step of a plan: ``kind`` ``start``, ``switch`` or ``slide``."""

    def __init__(self, kind, row, moves=(), release=-1, place=-1):
        self.kind = kind
        self.row = int(row)
        self.moves = list(moves)  # slides: (from contact, to contact, path)
        self.release, self.place = int(release), int(place)


class SlidePlan:
    """The answer to one query with slides."""

    def __init__(self, found, steps=(), reason="", expansions=0, checks=0):
        self.found = bool(found)
        self.steps = list(steps)
        self.reason = reason
        self.expansions = int(expansions)
        self.checks = int(checks)

    def lifts(self):
        return sum(s.kind == "switch" for s in self.steps)

    def slides(self):
        return sum(s.kind == "slide" for s in self.steps)

    def length(self, sp):
        return float(sum(sp.length[p] for s in self.steps for _, _, p in s.moves))


class SlideGraph(SlideLevels):
    """A switching graph with its slide paths and one-finger slide edges."""

    def __init__(self, graph, sp, edges, spare_finger=True, two_finger=True, hand=None):
        self.graph, self.sp, self.edges = graph, sp, edges
        #: the hand's constraints (:class:`regrasp.grasp.hand.Hand`; None: none), the grasps
        #: they allow and the contact pairs two fingers may hold at once
        self.hand = hand if hand is not None and hand.active else None
        self.allowed, self.far = constraints(graph, self.hand, sp.points)
        #: each one-finger slide edge's samples keep the constraints (1), break them (0),
        #: or are not checked yet (-1)
        self.edge_ok = np.full(len(edges), -1 if self.hand else 1, np.int8)
        #: each path's length in the search's cost: whole quanta, as float64 (exact)
        self.cost = np.rint(sp.length / (sp.scale * COST_QUANTUM))
        self.spare_finger = bool(spare_finger)
        self.two_finger = bool(two_finger)
        self._region_adj = None
        self._edge_keys = None
        self._two_cache = {}
        k = len(graph.grasps)
        #: search state reused by every search (valid where stamped with its number)
        self.best_l = np.zeros(k, np.int64)
        self.best_d = np.zeros(k)
        self.seen = np.zeros(k, np.int64)
        self.done = np.zeros(k, np.int64)
        self._searches = 0
        self.two_checked = 0
        self.two_valid = 0
        #: each one-finger slide edge's level (:meth:`slide_levels`; nan until computed), and
        #: bounds on it from tests at one friction (:meth:`slides_within`)
        self.edge_level = np.full(len(edges), np.nan)
        self.edge_lo = np.zeros(len(edges))
        self.edge_hi = np.full(len(edges), np.inf)
        #: slide samples tested at one friction
        self.samples_tested = 0
        self._levels = None
        self._route = None
        self._two_level = {}

        #: slide samples whose critical friction was computed (the robust objective's work)
        self.samples_levelled = 0

    def new_search(self):
        """The number of a new search (stamps its entries in the reused arrays)."""
        self._searches += 1
        return self._searches

    def region_adjacency(self):
        """CSR of the regions that one switch joins (regions sharing a hinge)."""
        if self._region_adj is None:
            gr = self.graph.groups
            reg = self.edges.region
            R = int(reg.max()) + 1 if len(reg) else 0
            h = np.repeat(np.arange(len(gr.sizes), dtype=np.int64), gr.sizes)
            key = np.unique(h * max(R, 1) + reg[gr.members])  # (hinge, region) pairs, sorted
            pairs = np.column_stack([key // max(R, 1), key % max(R, 1)])
            # regions of one hinge form a clique
            starts = np.searchsorted(pairs[:, 0], np.arange(len(gr.sizes) + 1))
            big = np.diff(starts) > 1
            a, b = [], []
            for hh in np.flatnonzero(big):
                rs = pairs[starts[hh]:starts[hh + 1], 1]
                i, j = np.triu_indices(len(rs), 1)
                a.append(rs[i])
                b.append(rs[j])
            if a:
                e = np.unique(np.column_stack([np.concatenate(a), np.concatenate(b)]), axis=0)
                e = np.concatenate([e, e[:, ::-1]])
            else:
                e = np.zeros((0, 2), np.int64)
            e = e[np.argsort(e[:, 0], kind="stable")]
            self._region_adj = (np.searchsorted(e[:, 0], np.arange(R + 1)), e[:, 1])
        return self._region_adj

    def region_lifts(self, goal_region):
        """Lifts from every region to ``goal_region`` (BFS; -1 unreachable)."""
        start, other = self.region_adjacency()
        R = len(start) - 1
        dist = np.full(R, -1, np.int64)
        dist[goal_region] = 0
        frontier = np.array([goal_region])
        level = 0
        while len(frontier):
            level += 1
            nb = np.concatenate([other[start[r]:start[r + 1]] for r in frontier])
            nb = np.unique(nb[dist[nb] < 0])
            dist[nb] = level
            frontier = nb
        return dist

    def two_finger_moves(self, row):
        """Candidate two-finger slides from grasp ``row``.

        Returns
        -------
        target : (c,) int64
            Graph rows reached.
        moves : (c, 2, 3) int64
            ``(from contact, to contact, path)`` of the two moving fingers.
        """
        from ...kernels import slides as _kernel

        sp = self.sp
        return _kernel.two_finger_moves(self.graph.grasps[row].astype(np.int64), int(row),
                                        sp.nbr_start, sp.nbr_other, sp.nbr_path,
                                        self.graph.keys, self.graph.n_points,
                                        self.edge_keys(), len(self.graph.grasps))

    def edge_keys(self):
        """Sorted keys ``a k + b`` of the one-finger slide edges, both directions."""
        if self._edge_keys is None:
            k = len(self.graph.grasps)
            ea, eb = self.edges.a.astype(np.int64), self.edges.b.astype(np.int64)
            self._edge_keys = np.sort(np.concatenate([ea * k + eb, eb * k + ea]))
        return self._edge_keys

    def hinge_arrays(self):
        """The hinge CSR arrays of the switches (none without a spare finger)."""
        if not self.spare_finger:
            k = len(self.graph.grasps)
            return (np.zeros((k, 0), np.int32), np.zeros(1, np.int64), np.zeros(0, np.int32))
        gr = self.graph.groups
        return gr.hinge_of, gr.starts, gr.members

    def route_arrays(self):
        """The slide CSR of the compiled searches: ``start, other, edge id`` by grasp, and
        each edge's cost."""
        if self._route is None:
            start, other, _ = self.edges.adjacency()
            self._route = (start, other.astype(np.int64),
                           self.edges.edge_ids().astype(np.int64),
                           self.cost[self.edges.path])
        return self._route

    def two_finger_valid(self, row, moves):
        moves = [tuple(int(x) for x in m) for m in moves]
        key = (row, tuple(sorted((a, b) for a, b, _ in moves)))
        if key not in self._two_cache:
            self.two_checked += 1
            ok = two_finger_ok(self.sp, self.graph.grasps[row], moves)
            if ok and self.hand is not None:
                st = slide_states(self.sp, self.graph.grasps[row], moves)
                ok = bool(self.hand.grasps_ok(st.pos).all())
            self.two_valid += ok
            self._two_cache[key] = ok
        return self._two_cache[key]


def _finger_distances(sp, cost, goal):
    """Shortest slide distance (over the path graph, in the search's ``cost`` of each path)
    from every contact to each goal contact."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    a, b = sp.pairs[:, 0], sp.pairs[:, 1]
    m = coo_matrix((cost, (a, b)), shape=(sp.n, sp.n))
    return dijkstra(m, directed=False, indices=np.asarray(goal)).T  # (n, 4), inf unreachable


def _len_bounds(dist, rows_grasps, lifts):
    """Least total sliding to the goal when ``lifts`` fingers may jump, per row.

    ``dist[c, j]`` is the path-graph distance from contact ``c`` to goal contact ``j``;
    every finger that does not jump slides at least that far to the goal contact it
    ends on (any matching of fingers to goal contacts).
    """
    d = dist[rows_grasps]  # (m, 4, 4)
    c = d[:, np.arange(4)[None, :], _PERMS]  # (m, 24, 4)
    c = np.sort(np.where(np.isfinite(c), c, 1e300), axis=2)
    keep = np.maximum(0, 4 - np.asarray(lifts))
    mask = np.arange(4)[None, None, :] < keep[:, None, None]
    return (c * mask).sum(axis=2).min(axis=1)


def plan(sg, s, g, max_expansions=MAX_EXPANSIONS, level=None, w=None):
    """Fewest lifts, then shortest slide length, from grasp row ``s`` to row ``g``.

    With ``level``, only through grasps whose ``w`` (their critical friction, 0 at ``s`` and
    ``g``) and slides whose level (:meth:`SlideGraph.slide_levels`,
    :meth:`SlideGraph.two_finger_level`) are at most ``level``.

    Returns
    -------
    SlidePlan
    """
    G, sp = sg.graph.grasps, sg.sp
    if s == g:
        return SlidePlan(True, [Move("start", s)])
    reg = sg.edges.region
    if sg.spare_finger:
        rl = sg.region_lifts(int(reg[g]))
        if rl[reg[s]] < 0 and not sg.two_finger:
            return SlidePlan(False, reason=f"different components (start in "
                             f"{int(sg.graph.component[s])}, goal in "
                             f"{int(sg.graph.component[g])})")
        rl = np.maximum(rl, 0)
        if sg.graph.component[s] != sg.graph.component[g]:
            max_expansions = min(max_expansions, CROSS_EXPANSIONS)
    else:
        rl = np.zeros(int(reg.max()) + 1, np.int64)
    cost = sg.cost
    dist = _finger_distances(sp, cost, G[g])

    def bounds(rows):
        hl = rl[reg[rows]]
        return hl, _len_bounds(dist, G[rows], hl)

    tie = itertools.count()
    # best cost pushed with a checked move, and the grasps done, valid where stamped with
    # this search's number (arrays reused by every search on the graph)
    q = sg.new_search()
    best_l, best_d, seen, done = sg.best_l, sg.best_d, sg.seen, sg.done
    parent = {}
    hl, hd = bounds(np.array([s]))
    heap = [(int(hl[0]), float(hd[0]), next(tie), 0, 0.0, s, None, Move("start", s), True)]
    expansions = 0

    def push(u, gl, gd, rows, dl, dd, kind, aux, m2):
        if level is not None and len(rows):
            ok = np.flatnonzero(w[rows] <= level)
            rows, dl, dd, kind, aux = rows[ok], dl[ok], dd[ok], kind[ok], aux[ok]
        if sg.allowed is not None and len(rows):
            ok = sg.allowed[rows]
            if sg.far is not None and len(rows) and (kind == 1).any():
                sw = np.flatnonzero(kind == 1)
                ok[sw] &= _lands(sg.graph, u, rows[sw], sg.far)
            ok = np.flatnonzero(ok)
            rows, dl, dd, kind, aux = rows[ok], dl[ok], dd[ok], kind[ok], aux[ok]
        if not len(rows):
            return
        dl, dd = gl + dl, gd + dd
        fresh = seen[rows] != q
        bl = np.where(fresh, 1 << 60, best_l[rows])
        bd = np.where(fresh, np.inf, best_d[rows])
        better = (done[rows] != q) & ((dl < bl) | ((dl == bl) & (dd < bd)))
        idx = np.flatnonzero(better)
        if not len(idx):
            return
        rows, dl, dd, kind, aux = rows[idx], dl[idx], dd[idx], kind[idx], aux[idx]
        hl, hd = bounds(rows)
        fl, fd = dl + hl, dd + hd
        chk = kind != 2
        r = rows[chk]
        seen[r], best_l[r], best_d[r] = q, dl[chk], dd[chk]
        for i in range(len(rows)):
            k = int(kind[i])
            mv = m2[aux[i]] if k == 2 else int(aux[i])
            heapq.heappush(heap, (int(fl[i]), float(fd[i]), next(tie), int(dl[i]),
                                  float(dd[i]), int(rows[i]), u, (k, mv), k != 2))

    while heap:
        _, _, _, gl, gd, u, par, move, checked = heapq.heappop(heap)
        if move == _SWITCHES:  # u's switches, generated only when lifts are this cheap
            nb, rel = sg.graph.groups.neighbours(u)
            push(u, gl - 1, gd, nb.astype(np.int64), np.ones(len(nb), np.int64),
                 np.zeros(len(nb)), np.ones(len(nb), np.int8), rel.astype(np.int64), None)
            continue
        if done[u] == q:
            continue
        if par is not None:
            move = _move(sg, par, u, *move)
            if not checked and not (sg.two_finger_valid(par, move.moves) and (
                    level is None or sg.two_finger_level(par, move.moves) <= level)):
                continue  # a lazy two-finger slide, checked when first taken off the queue
        parent[u] = (par, move)
        done[u] = q
        if u == g:
            return SlidePlan(True, _unwind(parent, g), expansions=expansions,
                             checks=sg.two_checked)
        expansions += 1
        if expansions > max_expansions:
            return SlidePlan(False, reason=f"no plan within {max_expansions} expanded grasps "
                             "(search budget)", expansions=expansions)
        o, pid, eid = sg.edges.of(u, ids=True)
        if sg.hand is not None:  # the slides whose samples keep the constraints
            ok = sg.slides_allowed(eid)
            o, pid, eid = o[ok], pid[ok], eid[ok]
        if level is not None:  # the slides to grasps within the level, at most the level
            ok = np.flatnonzero(w[o] <= level)
            ok = ok[sg.slide_levels(eid[ok]) <= level]
            o, pid = o[ok], pid[ok]
        push(u, gl, gd, o.astype(np.int64), np.zeros(len(o), np.int64), cost[pid],
             np.zeros(len(o), np.int8), pid, None)
        if sg.two_finger:
            t2, m2 = sg.two_finger_moves(u)
            push(u, gl, gd, t2, np.zeros(len(t2), np.int64),
                 cost[m2[:, 0, 2]] + cost[m2[:, 1, 2]], np.full(len(t2), 2, np.int8),
                 np.arange(len(t2)), m2)
        if sg.spare_finger:
            # a switch costs a lift: its moves wait until the queue reaches that cost
            # (a switch lowers the region bound by at most one)
            hl = int(rl[reg[u]])
            heapq.heappush(heap, (gl + 1 + max(hl - 1, 0), gd, next(tie), gl + 1, gd, u, None,
                                  _SWITCHES, True))
    cs, cg = int(sg.graph.component[s]), int(sg.graph.component[g])
    if not sg.spare_finger:
        why = "needs a finger lift: a hand with no spare finger cannot regrasp this way"
    elif cs != cg:
        return SlidePlan(False, reason=f"different components (start in {cs}, goal in {cg}; "
                         f"no two-finger slide joins them: searched {expansions} grasps)",
                         expansions=expansions)
    else:
        why = "no plan in the graph"
    return SlidePlan(False, reason=f"not found: {why} (searched {expansions} grasps)",
                     expansions=expansions)


def _move(sg, u, v, kind, data):
    """The :class:`Move` from grasp row ``u`` to ``v`` of a queue entry."""
    G, sp = sg.graph.grasps, sg.sp
    gu = G[u].tolist()
    if kind == 0:
        a, b = int(sp.pairs[data, 0]), int(sp.pairs[data, 1])
        frm, to = (a, b) if a in gu else (b, a)
        return Move("slide", v, [(frm, to, int(data))])
    if kind == 1:
        placed = set(G[v].tolist()).difference(gu).pop()
        return Move("switch", v, release=gu[data], place=placed)
    return Move("slide", v, [tuple(int(x) for x in m) for m in data])


def _unwind(parent, g):
    steps = []
    u = g
    while u is not None:
        par, mv = parent[u]
        steps.append(mv)
        u = par
    return steps[::-1]
