"""The objective ``robust``: plans that need the least friction (docs/design.md §9).

A plan's *level* is the highest critical friction (:mod:`regrasp.discrete.friction`) of
what it holds strictly between its start and goal grasps: every grasp after a step but
the last, and every slide sample strictly inside a slide. The most robust plan has the
least level, then the fewest lifts, then the shortest slides. A grasp's critical friction
is the graph's ``mu_min``; a slide's level is computed when a search first needs it, a
batch at a time, and kept (:meth:`~regrasp.discrete.slides.plans.SlideGraph.slide_levels`).
"""

import numpy as np

from ..search import FREE_EXTRA, Queue, level_order, node_levels, resume, unwind_route
from .plans import Move, SlidePlan, plan


def states_level(sp, states, inner=True):
    """The highest critical friction of a slide's states (each force closure at the
    graph's ``mu``), strictly between its ends with ``inner``; 0 when there are none."""
    from ..friction import states_mu

    sl = slice(1, len(states) - 1) if inner else slice(None)
    pos, nrm = states.pos[sl], states.normal[sl]
    if not len(pos):
        return 0.0
    f = sp.friction
    return float(states_mu(pos, nrm, f["mu"], f["cone_edges"], f["margin"], sp.center,
                           sp.scale).max())


#: Rounds (a search or its resumption after a repair, each then testing its route's slides)
#: the fewest-lifts search at the level may run before it gives a route at that level
#: that may lift more: the capped level search's route, or the fewest switches there.
MAX_ROUNDS = 64
#: Batches of slide levels the capped level search (``extra_lifts`` set) may compute
#: before the least level within the cap is bisected for instead (:func:`_within_cap`).
CAPPED_BATCHES = 8


def robust(sg, s, g, extra_lifts=None):
    """The most robust plan from grasp row ``s`` to ``g`` (the objective ``robust``).

    Its *level* is the highest critical friction of what it holds strictly between the two
    ends: every grasp after a step but the last, and every slide sample. Over the plans of
    switches and one-finger slides with at most ``D + extra_lifts`` lifts (``D`` the
    fewest): first the least level, then the fewest lifts, then the shortest slides, each
    exact. The least level: with lifts free, the switch graph's least bottleneck (a
    compiled union-find sweep: a one-finger slide joins two grasps a switch joins too, and
    holds no less); with a budget of lifts, a compiled Dijkstra search over (grasp, lifts) by
    level (:func:`regrasp.kernels.search.robust_resume`) that computes a slide's level when
    it takes the slide off its queue (:data:`regrasp.discrete.search.LEVEL_BATCH` at a
    time). At that level, an A* search by (lifts, length) (:func:`~regrasp.kernels.search.lifts_resume`) that counts a
    slide not yet tested at the level as within it; its route's slides are then tested (one
    exact test a sample), and where one fails the search is repaired
    (:func:`~regrasp.kernels.search.lifts_repair`: what was settled through it is settled
    again) and resumes, until its route has none left to test (then no route does better).
    Past :data:`MAX_ROUNDS`, ``budget`` is set on the result and the plan is one at the
    same level that may lift more; past :data:`CAPPED_BATCHES`, the least level within the
    cap is found by bisection instead (:func:`_within_cap`, exact to the critical
    friction's tolerance). ``level`` and ``rounds`` are set too.

    Returns
    -------
    SlidePlan
    """
    from ...kernels import search as _search

    graph = sg.graph
    if s == g:
        r = SlidePlan(True, [Move("start", s)])
        r.level, r.rounds, r.budget = 0.0, 0, False
        return r
    w = node_levels(graph, s, g)
    if sg.allowed is not None:
        w[~sg.allowed] = np.inf  # grasps the hand may not hold
    far = _far(sg)
    hinge = sg.hinge_arrays()
    lifts, hl = _lift_bounds(sg, s, g)
    if lifts < 0:  # only a two-finger slide can join the ends: the lifts objective's plan
        r = plan(sg, s, g)
        r.level, r.rounds, r.budget = None, 0, False
        return r
    start, other, eid, ecost = sg.route_arrays()
    k, H = len(w), len(hinge[1]) - 1
    r1, route = 0, None
    if extra_lifts is None and sg.spare_finger and sg.hand is None:
        # lifts are free: a slide joins two grasps that a switch joins too (they share a
        # hinge), and the switch holds nothing but the two grasps, so slides cannot lower
        # the level: the switch graph's least bottleneck (a compiled union-find sweep)
        u = _search.widest_bottleneck(*hinge, level_order(graph, s, g), int(s), int(g))
        level = float(w[u])
    else:
        # with constraints, "any number" is FREE_EXTRA beyond the regions' fewest
        extra = FREE_EXTRA if extra_lifts is None else int(extra_lifts)
        cap = lifts + extra if sg.spare_finger else 0
        C1 = cap + 1
        parent = np.full(k * C1, -1, np.int64)
        pedge = np.full(k * C1, -1, np.int64)
        args = (*hinge, start, other, eid, sg.edge_level, w, hl, int(g), cap, graph.grasps,
                far, np.full(k * C1, np.inf), parent, pedge, np.full(k, C1, np.int64),
                np.full(H, C1, np.int64))
        queue = Queue(0.0, 0.0, s * C1)
        status, found, r1 = resume(_search.robust_resume, args, queue, sg.edge_level,
                                    sg.slide_levels, budget=CAPPED_BATCHES)
        if status == _search.NEED:  # the budget: the least level within the cap, by bisection
            # above the queue's least level (no route lies below what the search settled)
            got = _within_cap(sg, w, hl, s, g, far, cap,
                              float(queue.hk[:int(queue.n[0]), 0].min()))
            if got is not None:
                level, nodes, edges, r2 = got
                r = SlidePlan(True, _route_moves(sg, nodes, edges))
                r.level, r.rounds, r.budget = level, r1 + r2, False
                return r
        if status != _search.FOUND:  # the budget, or no route within the cap keeps the
            r = plan(sg, s, g)       # hand's constraints: the fewest lifts (and its reason)
            r.level, r.rounds, r.budget = None, r1, status == _search.NEED
            return r
        route = unwind_route(parent, pedge, found, C1)
        level = _route_level(sg, w, *route)
    status, nodes, edges, r2 = _fewest_at(sg, w, level, hl, s, g, far)
    if status == _search.FOUND:
        r = SlidePlan(True, _route_moves(sg, nodes, edges))
    elif route is not None:  # the budget: the level's route found above (within the cap)
        r = SlidePlan(True, _route_moves(sg, *route))
    else:  # the budget: the fewest switches at the level (the same level, more lifts)
        from ..search import _astar

        path = _astar(graph, s, g, allowed=w <= level, far=sg.far)
        r = SlidePlan(True, _route_moves(sg, np.asarray(path), np.full(len(path) - 1, -1)))
    r.budget = status != _search.FOUND
    r.level, r.rounds = level, r1 + r2
    return r


def fewest_lifts(sg, s, g):
    """The fewest-lifts route, then the least slide cost, from grasp row ``s`` to ``g`` over
    switches and one-finger slides at the graph's friction, by the compiled at-level search
    (:func:`_fewest_at`): the ``lifts`` objective where its search runs out of its budget
    (where the hand's constraints block slides and many grasps are searched). A SlidePlan
    with ``budget`` set (two-finger slides are not its moves), None when there is none."""
    from ...kernels import search as _search

    graph = sg.graph
    w = np.zeros(len(graph.grasps))
    if sg.allowed is not None:
        w[~sg.allowed] = np.inf
    lifts, hl = _lift_bounds(sg, s, g)
    if lifts < 0:
        return None
    status, nodes, edges, rounds = _fewest_at(sg, w, float(sg.sp.friction["mu"]), hl, s, g,
                                              _far(sg))
    if status != _search.FOUND:
        return None
    r = SlidePlan(True, _route_moves(sg, nodes, edges))
    r.level, r.rounds, r.budget = None, rounds, True
    return r


def _far(sg):
    """The contact pairs two fingers may hold at once (all without ``min_separation``)."""
    n = sg.graph.n_points
    return sg.far if sg.far is not None else np.ones((n, n), bool)


def _lift_bounds(sg, s, g):
    """The fewest lifts from grasp row ``s`` to ``g`` over the slide regions (-1: only a
    two-finger slide joins them) and every grasp's lower bound on the lifts left to ``g``
    (the searches' heuristic)."""
    reg = sg.edges.region.astype(np.int64)
    if sg.spare_finger:
        rl = sg.region_lifts(int(reg[g]))
        return int(rl[reg[s]]), np.maximum(rl, 0)[reg]
    return (0 if reg[s] == reg[g] else -1), np.zeros(len(sg.graph.grasps), np.int64)


class _AtLevel:
    """The switches and slides among the grasps whose ``w`` is at most ``level`` (all a
    search at the level may hold), renumbered: the search then reads arrays of the grasps
    at the level only, not of the whole graph.

    ``at`` the grasp rows (``new`` maps rows to them, -1 elsewhere); ``hinge`` their hinge
    CSR ``(hinge_of, starts, members)`` over their own groups (``H`` of them), each group
    holding the grasps at the level; ``slides`` the slide CSR ``(start, other, edge id,
    cost)`` of the slides between two of them not known to fail at the level, by local edge
    id; ``edge`` the slide graph's edge of each local one, ``view`` its
    :meth:`~regrasp.discrete.slides.levels.SlideLevels.within_view` and ``hopeful`` the
    same with a slide not tested yet counted as within.
    """

    def __init__(self, sg, w, level):
        at = np.flatnonzero(w <= level)
        self.at = at
        self.new = np.full(len(w), -1, np.int64)
        self.new[at] = np.arange(len(at))
        # the graph's hinge groups, each cut to its members at the level (no sort: the
        # members keep their order), the groups left with none dropped
        hinge_of, gstarts, gmembers = sg.hinge_arrays()
        keep = self.new[gmembers] >= 0
        cs = np.r_[0, np.cumsum(keep)]
        cnt = cs[gstarts[1:]] - cs[gstarts[:-1]]
        local = np.cumsum(cnt > 0) - 1
        self.H = int(local[-1]) + 1 if len(local) else 0
        starts = np.r_[0, np.cumsum(cnt[cnt > 0])].astype(np.int64)
        self.hinge = (local[hinge_of[at]].astype(np.int64), starts,
                      self.new[gmembers[keep]].astype(np.int64))
        start, other, eid, ecost = sg.route_arrays()
        cnt = start[at + 1] - start[at]
        idx = np.repeat(start[at] - np.cumsum(cnt) + cnt, cnt) + np.arange(int(cnt.sum()))
        src = np.repeat(np.arange(len(at)), cnt)
        both = self.new[other[idx]] >= 0
        idx, src = idx[both], src[both]
        keep = sg.within_view(level, eid[idx]) != np.inf  # not known to fail
        idx, src = idx[keep], src[keep]
        mark = np.zeros(len(sg.edge_level), bool)  # the local ids, by a mask: no sort
        mark[eid[idx]] = True
        self.edge = np.flatnonzero(mark)
        eloc = (np.cumsum(mark) - 1)[eid[idx]]
        e_start = np.searchsorted(src, np.arange(len(at) + 1)).astype(np.int64)
        self.slides = (e_start, self.new[other[idx]], eloc.astype(np.int64), ecost[self.edge])
        self.view = sg.within_view(level, self.edge)
        self.hopeful = np.nan_to_num(self.view, nan=0.0)
        self.spare_finger = sg.spare_finger


def _fewest_at(sg, w, level, hl, s, g, far):
    """The route from ``s`` to ``g`` with the fewest lifts, then the least slide cost,
    through grasps and slides within ``level``: ``(status, grasp rows, slide edges (-1 a
    switch), rounds)``, the rows and edges None unless ``status`` is ``FOUND``."""
    from ...kernels import search as _search

    graph = sg.graph
    # at the level, a slide needs only to hold there: one test a sample, not its level. The
    # search counts a slide not tested yet as within the level (a lower bound on the lifts);
    # the slides of its route are then tested; where one fails, the search is repaired (the
    # grasps settled through it settled again) and resumes, until its route holds none
    # untested (then no route does better)
    sub = _AtLevel(sg, w, level)
    kl = len(sub.at)
    parent, pedge = np.full(kl, -1, np.int64), np.full(kl, -1, np.int64)
    args = (*sub.hinge, *sub.slides, sub.hopeful, w[sub.at], level, hl[sub.at])
    state = (sub.spare_finger, graph.grasps[sub.at], far, np.full(kl, 1 << 60, np.int64),
             np.full(kl, np.inf), parent, pedge, np.zeros(kl, bool),
             np.full(sub.H, 1 << 60, np.int64), np.full(sub.H, np.inf),
             np.full(sub.H, -1, np.int64), np.empty(kl, np.int64), np.zeros(1, np.int64),
             np.zeros(kl, np.int64), np.zeros(kl))
    queue = Queue(float(hl[s]), 0.0, int(sub.new[s]))
    r2 = 0
    while True:
        status, found, _ = resume(_search.lifts_resume, (*args, int(sub.new[g]), *state),
                                  queue, sub.hopeful, None)
        r2 += 1
        if status != _search.FOUND:
            break
        nodes, edges = unwind_route(parent, pedge, found, 1)
        local = edges[edges >= 0]
        local = local[np.isnan(sub.view[local])]
        if not len(local):
            break
        if r2 >= MAX_ROUNDS:
            status = _search.NEED
            break
        sub.view[local] = np.where(sg.slides_within(sub.edge[local], level), 0.0, np.inf)
        sub.hopeful[local] = sub.view[local]
        if not (sub.hopeful[local] > level).any():
            break  # every slide of the route holds: no route does better
        while len(queue.hk) < int(queue.n[0]) + kl:
            queue.grow()
        _search.lifts_repair(*args, *state, queue.hk, queue.hi, queue.n)
    if status != _search.FOUND:
        return status, None, None, r2
    nodes, edges = unwind_route(parent, pedge, found, 1)
    glob = np.full(len(edges), -1, np.int64)
    glob[edges >= 0] = sub.edge[edges[edges >= 0]]
    return status, sub.at[nodes], glob, r2


def _within_cap(sg, w, hl, s, g, far, cap, below=0.0):
    """Where the capped level search runs out of its budget: the least level at which the
    fewest-lifts route (:func:`_fewest_at`) lifts at most ``cap`` times, and that route:
    ``(level, rows, edges, rounds)``, None when not even the graph's friction has one.
    ``below``: a level no such route lies under (the capped level search's queue).

    First a bisection over the grasps' levels (the graph's friction last) gives the two
    neighbouring grasp levels ``a < b`` where the route fails and holds. Between them the
    grasps are those of ``a``; only slides join in, each at its own level. So a bisection on
    ``log level`` follows, each level that holds lowering the top to its route's own level
    (the levels of its slides, computed), until the top is within
    :data:`~regrasp.discrete.friction.REL` of a level that fails: the least level to the
    critical friction's own tolerance, with the levels of the routes' slides computed only.
    """
    from ...kernels import search as _search
    from ..friction import REL

    # the graph's friction last: every grasp and slide holds there
    levels = np.unique(np.r_[w[np.isfinite(w)], sg.sp.friction["mu"]])
    rounds = 0

    def fewest(level):
        nonlocal rounds
        st, nodes, edges, r = _fewest_at(sg, w, float(level), hl, s, g, far)
        rounds += r
        return (nodes, edges) if st == _search.FOUND and int((edges < 0).sum()) <= cap \
            else None

    lo, hi = int(np.searchsorted(levels, below)) - 1, len(levels) - 1
    best = fewest(levels[hi])
    if best is None:
        return None
    while hi - lo > 1:
        mid = (lo + hi) // 2
        got = fewest(levels[mid])
        lo, hi, best = (lo, mid, got) if got is not None else (mid, hi, best)
    a = float(levels[lo]) if lo >= 0 else 0.0
    b = _route_level(sg, w, *best)
    while b > a * (1 + REL) and b > 0:
        mid = float(np.sqrt(a * b)) if a > 0 else b / 2
        if not a < mid < b:
            break
        got = fewest(mid)
        if got is None:
            a = mid
        else:
            best, b = got, _route_level(sg, w, *got)
        if a == 0 and b <= sg.sp.friction["mu"] * 2.0 ** -20:
            break  # the critical friction's floor
    return b, best[0], best[1], rounds


def _route_level(sg, w, nodes, edges):
    """The level of a route: the largest ``w`` of its grasps and level of its slides (the
    levels of those not known computed)."""
    lev = float(w[nodes].max())
    sl = edges[edges >= 0]
    return max(lev, float(sg.slide_levels(sl).max())) if len(sl) else lev


def _route_moves(sg, nodes, edges):
    """The :class:`Move` list of a route of grasp rows and slide edges (-1 for a switch)."""
    G = sg.graph.grasps
    out = [Move("start", nodes[0])]
    for u, v, e in zip(nodes[:-1].tolist(), nodes[1:].tolist(), edges.tolist()):
        gu, gv = G[u].tolist(), G[v].tolist()
        if e >= 0:
            p = int(sg.edges.path[e])
            a, b = int(sg.sp.pairs[p, 0]), int(sg.sp.pairs[p, 1])
            frm, to = (a, b) if a in gu else (b, a)
            out.append(Move("slide", v, [(frm, to, p)]))
        else:
            rel = set(gu).difference(gv).pop()
            out.append(Move("switch", v, release=rel, place=set(gv).difference(gu).pop()))
    return out
