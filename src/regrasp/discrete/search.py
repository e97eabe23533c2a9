"""Regrasp plans on a discrete switching graph.

A plan is a sequence of FC grasps, consecutive ones sharing ``d - 1``
contacts: each step places the spare finger on a new contact, then lifts an
old one. Objectives:

- ``"switches"`` (default): the fewest finger switches (A* with the
  admissible, consistent bound "contacts of the goal not yet held"); among
  those plans, the one whose weakest grasp has the largest score. With
  ``extra_switches = K > 0``, the plan with the strongest weakest grasp among
  all plans of at most ``D + K`` switches (``D`` the minimum), ties going to
  fewer switches: a bounded trade of switches for robustness.
- ``"widest"``: the strongest weakest grasp over plans of any length
  (a widest-path search), then the fewest switches at that strength.
- ``"robust"``: the least *level* (the highest critical friction ``mu_min`` of
  the grasps strictly between start and goal), over plans of at most ``D + K``
  switches (``extra_switches = K``; None: any number), then the fewest
  switches at that level (:func:`robust_level`).

Unreachable queries (start and goal in different components) say why.
"""

import heapq

import numpy as np


class Plan:
    """The answer to one query.

    Attributes
    ----------
    found : bool
    reason : str
        Empty when found; why not otherwise.
    nodes : (L + 1,) int64
        Grasp rows, start first (empty when not found).
    """

    def __init__(self, found, nodes=(), reason=""):
        self.found = bool(found)
        self.nodes = np.asarray(nodes, dtype=np.int64)
        self.reason = reason

    @property
    def switches(self):
        """Finger switches in the plan (-1 when not found)."""
        return len(self.nodes) - 1 if self.found else -1

    def steps(self, graph):
        """Steps of the plan as a list of dicts (the ``plans`` table's columns).

        Parameters
        ----------
        graph : SwitchingGraph

        Returns
        -------
        list of dict
            ``step``, ``action`` (``start`` or ``switch``), ``release`` and
            ``place`` (None for the start), ``points`` (the grasp after the
            step), ``score``.
        """
        rows = []
        prev = None
        for s, i in enumerate(self.nodes):
            g = graph.grasps[i]
            if prev is None:
                rows.append({"step": 0, "action": "start", "release": None, "place": None,
                             "points": g.tolist(), "score": float(graph.score[i])})
            else:
                released = np.setdiff1d(prev, g)
                placed = np.setdiff1d(g, prev)
                if len(released) != 1 or len(placed) != 1:
                    raise AssertionError("consecutive plan grasps must differ by one contact")
                rows.append({"step": s, "action": "switch", "release": int(released[0]),
                             "place": int(placed[0]), "points": g.tolist(),
                             "score": float(graph.score[i])})
            prev = g
        return rows

    def bottleneck(self, graph):
        """Score of the weakest grasp of the plan (nan when not found)."""
        if not self.found:
            return float("nan")
        return float(graph.score[self.nodes].min())


def _neighbours(graph, i, allowed=None, far=None):
    """Neighbour rows of grasp row ``i``: with ``allowed`` only those where it is True, with
    ``far`` only those a switch may land on (:func:`_lands`)."""
    nbrs, _ = graph.groups.neighbours(i)
    nb = nbrs.astype(np.int64)
    if allowed is not None:
        nb = nb[allowed[nb]]
    if far is not None and len(nb):
        nb = nb[_lands(graph, i, nb, far)]
    return nb


def _missing(graph, rows, goal_set_mask):
    """Heuristic for each row: contacts of the goal not yet held."""
    held = goal_set_mask[graph.grasps[rows]].sum(axis=1)
    return graph.d - held


def _check_query(graph, start, goal):
    s = graph.index(start)
    g = graph.index(goal)
    if s < 0:
        raise ValueError(f"start grasp {sorted(int(v) for v in start)} is not force closure")
    if g < 0:
        raise ValueError(f"goal grasp {sorted(int(v) for v in goal)} is not force closure")
    return s, g


def _lands(graph, u, nb, far):
    """Whether each switch from row ``u`` to its neighbour rows ``nb`` may land the new
    finger while the old one holds (``far[old, new]``, :meth:`regrasp.grasp.hand.Hand.far`)."""
    gu = graph.grasps[u].astype(np.int64)
    gv = graph.grasps[nb].astype(np.int64)
    kept = (gv * np.isin(gv, gu)).sum(axis=1)  # the d - 1 contacts the switch keeps
    return far[gu.sum() - kept, gv.sum(axis=1) - kept]


def _astar(graph, s, g, threshold=-np.inf, allowed=None, far=None):
    """A*: a plan with the fewest switches from row ``s`` to row ``g``.

    Only grasps scoring at least ``threshold`` (and, with ``allowed``, where it is
    True) are used, and, with ``far``, switches whose new and old fingers may be held at
    once. The bound "contacts
    of the goal not yet held" is admissible and consistent (a switch places
    one contact), so the first time ``g`` leaves the queue its path is
    shortest. Among equal ``f``, deeper rows go first.

    Returns
    -------
    list of int or None
    """
    if s == g:
        return [s]
    score = graph.score
    mask = np.zeros(graph.n_points, bool)
    mask[graph.grasps[g]] = True
    h0 = int(graph.d - mask[graph.grasps[s]].sum())
    best = {s: 0}
    parent = {s: -1}
    heap = [(h0, 0, s)]  # (f, -depth, row)
    closed = set()
    while heap:
        f, neg_depth, u = heapq.heappop(heap)
        if u in closed:
            continue
        if u == g:
            path = [g]
            while parent[path[-1]] >= 0:
                path.append(parent[path[-1]])
            return path[::-1]
        closed.add(u)
        du = best[u]
        nb = _neighbours(graph, u, allowed, far)
        if threshold > -np.inf:
            nb = nb[score[nb] >= threshold]
        if len(nb) == 0:
            continue
        hv = _missing(graph, nb, mask)
        dv = du + 1
        for v, h in zip(nb.tolist(), hv.tolist()):
            if v not in closed and dv < best.get(v, 1 << 60):
                best[v] = dv
                parent[v] = u
                heapq.heappush(heap, (dv + h, -dv, v))
    return None


def min_switches(graph, s, g, allowed=None, far=None):
    """The minimum number of switches from row ``s`` to row ``g`` (-1: unreachable)."""
    path = _astar(graph, s, g, allowed=allowed, far=far)
    return -1 if path is None else len(path) - 1


def _layered_bottleneck(graph, s, g, bound, dedup=True, allowed=None, far=None):
    """Max-bottleneck walk of at most ``bound`` switches, ties to fewer switches.

    Dynamic programming over layers ``(steps, node)``, pruned by
    ``steps + h(node) <= bound``. With ``dedup`` a node lives only in the
    first layer that reaches it (breadth-first layers): exact when ``bound``
    is the minimum number of switches, since every node of a shortest plan
    sits at its own distance from the start. Without it, walks revisit
    nodes, as plans longer than the minimum need. Returns the rows or None.
    """
    mask = np.zeros(graph.n_points, bool)
    mask[graph.grasps[g]] = True
    score = graph.score
    layer = {s: (float(score[s]), None)}  # node -> (bottleneck, parent in previous layer)
    history = [layer]
    seen = {s}
    best = None  # (bottleneck, steps)
    if s == g:
        best = (float(score[s]), 0)
    for step in range(1, bound + 1):
        nxt = {}
        for u, (bu, _) in layer.items():
            nb = _neighbours(graph, u, allowed, far)
            if len(nb) == 0:
                continue
            hv = _missing(graph, nb, mask)
            ok = step + hv <= bound
            nb = nb[ok]
            bv = np.minimum(bu, score[nb])
            for v, b in zip(nb.tolist(), bv.tolist()):
                if dedup and v in seen:
                    continue
                cur = nxt.get(v)
                if cur is None or b > cur[0]:
                    nxt[v] = (b, u)
        if dedup:
            seen.update(nxt)
        history.append(nxt)
        layer = nxt
        if g in nxt and (best is None or nxt[g][0] > best[0]):
            best = (nxt[g][0], step)
        if not layer:
            break
    if best is None:
        return None
    steps = best[1]
    path = [g]
    for layer_i in range(steps, 0, -1):
        path.append(history[layer_i][path[-1]][1])
    return path[::-1]


def _widest(graph, s, g, allowed=None):
    """Strongest weakest grasp over all plans (compiled union-find sweep), through the
    ``allowed`` grasps."""
    from ..kernels import search as _search

    gr = graph.groups
    order = graph.score_order()
    if allowed is not None:
        order = order[allowed[order]]
    u = _search.widest_bottleneck(gr.hinge_of, gr.starts, gr.members, order, s, g)
    return None if u < 0 else float(graph.score[u])


def plan(graph, start, goal, objective="switches", extra_switches=0):
    """Plan a regrasp from ``start`` to ``goal``.

    Parameters
    ----------
    graph : SwitchingGraph
    start, goal : (d,) int
        Contact ids of FC grasps (any order).
    objective : {"switches", "widest", "robust"}
    extra_switches : int or None
        With ``"switches"``: switches beyond the minimum that may be spent
        for a stronger weakest grasp (None: 0). With ``"robust"``: for a
        lower level (None: any number).

    Returns
    -------
    Plan

    Raises
    ------
    ValueError
        When start or goal is not an FC grasp of the graph, or an argument
        is out of range.
    """
    if objective not in ("switches", "widest", "robust"):
        raise ValueError(f"objective must be 'switches', 'widest' or 'robust', got "
                         f"{objective!r}")
    if extra_switches is not None:
        extra_switches = int(extra_switches)
        if extra_switches < 0:
            raise ValueError(f"extra_switches must be >= 0, got {extra_switches}")
    s, g = _check_query(graph, start, goal)
    return plan_rows(graph, s, g, objective=objective, extra_switches=extra_switches)


def node_levels(graph, s, g):
    """Every grasp's level in a route from row ``s`` to ``g``: its critical friction, 0 for
    ``s`` and ``g`` (they are the route's ends, not inside it)."""
    if graph.mu_min is None:
        raise ValueError("the graph has no mu_min (a grasps table from before it, or "
                         "written without it): build it again")
    w = np.array(graph.mu_min, dtype=np.float64)
    w[[s, g]] = 0.0
    return w


def level_order(graph, s, g, allowed=None):
    """The rows by ascending :func:`node_levels` (``s`` and ``g`` first), those ``allowed``
    only: the sweep order of the least-level union-find, from one sort of ``mu_min`` per
    graph (kept)."""
    base = graph.mu_order()
    keep = (base != s) & (base != g)
    if allowed is not None:
        keep &= allowed[base]
    ends = [s] if s == g else sorted((int(s), int(g)))
    return np.concatenate([np.asarray(ends, np.int64), base[keep]])


#: Switches beyond the fewest that "any number" (``extra_switches`` None) allows where the
#: union-find sweep cannot give the level (the hand's ``min_separation`` refuses landings).
FREE_EXTRA = 8


def constraints(graph, hand, points):
    """The ``allowed`` grasps (rows whose fingers keep every constraint of ``hand``, a
    :class:`regrasp.grasp.hand.Hand`) and the ``far`` contact pairs (two fingers may be on
    them at once); None, None without constraints."""
    if hand is None or not hand.active:
        return None, None
    return hand.grasps_ok(np.asarray(points)[graph.grasps]), hand.far(points)


#: Slides whose levels a robust search computes at once: the one it needs and those
#: nearest the top of its queue whose levels are not known yet.
LEVEL_BATCH = 32


class Queue:
    """The queue of a resumable compiled search (:mod:`regrasp.kernels.search`)."""

    def __init__(self, k1, k2, state, size=1 << 12):
        self.hk = np.empty((size, 2))
        self.hi = np.empty((size, 3), np.int64)
        self.n = np.ones(1, np.int64)
        self.hk[0] = k1, k2
        self.hi[0] = state, -1, -1

    def grow(self):
        self.hk = np.concatenate([self.hk, np.empty_like(self.hk)])
        self.hi = np.concatenate([self.hi, np.empty_like(self.hi)])


def resume(kernel, args, queue, known, evaluate, budget=None):
    """Run a resumable search to its end; ``evaluate(ids)`` fills ``known`` (the levels
    the search reads, nan where not known) for the slides it asks for, at most ``budget``
    times (then the status is ``NEED``). Returns ``(status, value, rounds)``."""
    from ..kernels import search as _search

    rounds = 0
    while True:
        status, value = kernel(*args, queue.hk, queue.hi, queue.n)
        if status == _search.NEED:
            if budget is not None and rounds >= budget:
                return status, value, rounds
            rounds += 1
            n = int(queue.n[0])
            e = queue.hi[:n, 1]
            cand = np.flatnonzero(e >= 0)
            cand = cand[np.isnan(known[e[cand]])]
            if len(cand) > LEVEL_BATCH:
                key = queue.hk[cand]
                cand = cand[np.lexsort((key[:, 1], key[:, 0]))[:LEVEL_BATCH]]
            evaluate(np.unique(np.append(e[cand], value)))
        elif status == _search.FULL:
            queue.grow()
        else:
            return status, value, rounds


def unwind_route(parent, pedge, found, div):
    """Grasps and slide edges of a found route (states ``grasp * div + lifts``)."""
    states = [found]
    while parent[states[-1]] >= 0:
        states.append(int(parent[states[-1]]))
    states = np.array(states[::-1], np.int64)
    return states // div, pedge[states[1:]]


def robust_level(graph, s, g, extra_switches=None, allowed=None, far=None):
    """The least level of a switch plan from row ``s`` to ``g``: the highest critical
    friction of its grasps strictly between the two (0 with none), over the plans of at
    most ``D + extra_switches`` switches (``D`` the fewest; None: any number). Any number:
    the switch graph's least bottleneck by a compiled union-find sweep; else a compiled
    Dijkstra search over (grasp, switches) (:func:`regrasp.kernels.search.robust_resume`
    with no slides). Returns ``(level, w)``, ``w`` every grasp's level in such a plan."""
    from ..kernels import search as _search

    w = node_levels(graph, s, g)
    if allowed is not None:
        w[~allowed] = np.inf
    gr = graph.groups
    if extra_switches is None and far is None:
        u = _search.widest_bottleneck(gr.hinge_of, gr.starts, gr.members,
                                      level_order(graph, s, g, allowed), s, g)
        return (np.inf if u < 0 else float(w[u])), w
    if extra_switches is None:  # a landing may be refused: the union-find cannot say
        extra_switches = FREE_EXTRA
    fewest = min_switches(graph, s, g, allowed, far)
    if fewest < 0:
        return np.inf, w
    k, cap = len(w), fewest + int(extra_switches)
    C1 = cap + 1
    parent, pedge = np.full(k * C1, -1, np.int64), np.full(k * C1, -1, np.int64)
    none = np.zeros(0, np.int64)
    args = (gr.hinge_of, gr.starts, gr.members, np.zeros(k + 1, np.int64), none, none,
            np.zeros(0), w, np.zeros(k, np.int64), int(g), cap, graph.grasps,
            np.ones((graph.n_points, graph.n_points), bool) if far is None else far,
            np.full(k * C1, np.inf), parent, pedge, np.full(k, C1, np.int64),
            np.full(len(gr.starts) - 1, C1, np.int64))
    # no slides: the search never asks for a level
    status, found, _ = resume(_search.robust_resume, args, Queue(0.0, 0.0, s * C1), None, None)
    if status != _search.FOUND:
        return np.inf, w
    return float(w[unwind_route(parent, pedge, found, C1)[0]].max()), w


def plan_rows(graph, s, g, objective="switches", extra_switches=0, allowed=None, far=None):
    """:func:`plan` between grasp rows ``s`` and ``g`` (already validated); ``allowed`` and
    ``far`` are the hand's :func:`constraints` (None: none)."""
    cs, cg = int(graph.component[s]), int(graph.component[g])
    if cs != cg:
        return Plan(False, reason=f"different components (start in {cs}, goal in {cg})")
    held = "" if allowed is None else " that keeps the hand constraints"
    if objective == "robust":
        level, w = robust_level(graph, s, g, extra_switches, allowed, far)
        path = _astar(graph, s, g, allowed=w <= level, far=far) if np.isfinite(level) else None
        return Plan(True, path) if path else Plan(False, reason=f"no plan{held}")
    extra_switches = int(extra_switches or 0)
    if objective == "widest":
        b = _widest(graph, s, g, allowed)
        path = None if b is None else _astar(graph, s, g, threshold=b, allowed=allowed,
                                             far=far)
        return Plan(True, path) if path else Plan(False, reason=f"no plan{held}")
    dmin = min_switches(graph, s, g, allowed, far)
    if dmin < 0:  # within a component: only where the hand constraints cut it
        return Plan(False, reason=f"no plan{held}")
    path = _layered_bottleneck(graph, s, g, dmin + extra_switches, dedup=extra_switches == 0,
                               allowed=allowed, far=far)
    return Plan(True, path)


def random_queries(graph, count, seed=0):
    """Seeded random queries: half within one component, half across.

    The first half draws a start uniformly and a goal uniformly within the
    start's component; the second half draws both uniformly over all grasps
    (across components whenever the graph has more than one).

    Returns
    -------
    (count, 2) int64
        Start and goal grasp rows.
    """
    count = int(count)
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    k = len(graph.grasps)
    if k == 0 or count == 0:
        return np.zeros((0, 2), np.int64)
    rng = np.random.default_rng(seed)
    out = np.empty((count, 2), np.int64)
    same = (count + 1) // 2
    order = np.argsort(graph.component, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(np.bincount(graph.component))])
    starts = rng.integers(0, k, size=count)
    out[:, 0] = starts
    for q in range(same):
        c = graph.component[starts[q]]
        lo, hi = bounds[c], bounds[c + 1]
        out[q, 1] = order[rng.integers(lo, hi)]
    if count > same:
        if graph.component.max() > 0:
            # cross-component pairs: draw goals outside the start's component
            for q in range(same, count):
                c = graph.component[starts[q]]
                outside = k - (bounds[c + 1] - bounds[c])
                if outside == 0:
                    out[q, 1] = rng.integers(0, k)
                    continue
                r = rng.integers(0, outside)
                # the r-th grasp, in component order, skipping component c
                r = r if r < bounds[c] else r + (bounds[c + 1] - bounds[c])
                out[q, 1] = order[r]
        else:
            out[same:, 1] = rng.integers(0, k, size=count - same)
    return out
