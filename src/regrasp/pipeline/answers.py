"""Answering an object's regrasp queries, with the exact re-check of every plan.

The plan and continuous stages call these; they return the columns of the
``queries``/``plans`` and ``facet_queries``/``facet_plans`` tables
(:mod:`regrasp.pipeline.io.tables`). Every plan is checked again by the exact test
(HiGHS). A plan that fails the check stays in the tables with ``found =
False``, ``verified = False`` and a reason naming the step that failed
(docs/design.md §6, §7); ``verified`` is null where no plan was found.
"""

import time

import numpy as np

from .io import tables


def hand_of(hand_cfg, user_hand, diagonal, in_mesh, points):
    """The object's :class:`~regrasp.grasp.hand.Hand` (None when no constraint is set): the
    config's ``hand`` keys, overridden by the object's ``<name>.hand.yaml`` (``user_hand``;
    ValueError naming the file and the key). The table's lowest point is the decimated
    mesh's (``in_mesh``), else that of ``points``."""
    from ..grasp import hand as _hand
    from . import config

    cfg = {k: (hand_cfg or {}).get(k) for k in _hand.KEYS}
    if user_hand:
        cfg.update(_hand.read_file(user_hand, config.schema()["properties"]["hand"]))
    if not (cfg.get("min_separation") or cfg.get("keep_out") or cfg.get("table")):
        return None
    vertices = np.asarray(points, dtype=np.float64)
    if cfg.get("table") is not None and in_mesh:
        import trimesh

        vertices = trimesh.load(in_mesh, force="mesh", process=False).vertices
    if vertices.shape[1] == 2:
        vertices = np.column_stack([vertices, np.zeros(len(vertices))])
    if diagonal is None:
        diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    return _hand.Hand(cfg, float(diagonal), vertices)


def held_counts(graph, hand, points):
    """The grasps the hand's constraints leave, and their components (null without)."""
    if hand is None:
        return {"hand_grasps": None, "hand_components": None}
    from ..discrete.hinges import hinge_counts

    ok = hand.grasps_ok(np.asarray(points)[graph.grasps])
    comps = hinge_counts(graph.grasps[ok], graph.n_points).labels if ok.any() else []
    return {"hand_grasps": int(ok.sum()),
            "hand_components": int(np.max(comps)) + 1 if len(comps) else 0}


def discrete_jobs(graph, points, plans_cfg, seed, user_path=None, constraints=None):
    """The queries to answer on a discrete graph: random ones, then the user's.

    With ``constraints`` (the hand's :class:`~regrasp.grasp.hand.Hand`), the random ones
    are drawn among the grasps that keep them (half within a component of those).

    Returns
    -------
    jobs : list of (source, start row, goal row, start ids, goal ids, snaps, reason)
        ``reason`` is set when a user's grasp is not in the graph (not FC).
    user_note : str
        Why the user's file was not read ("" when it was, or there is none).
    """
    from . import queries
    from ..discrete import search

    jobs = []
    allowed, _ = search.constraints(graph, constraints, points)
    if allowed is None:
        pairs = search.random_queries(graph, plans_cfg["queries"], seed=seed)
    else:
        from ..discrete.switching import SwitchingGraph

        rows = np.flatnonzero(allowed)
        sub = SwitchingGraph(graph.n_points, graph.grasps[rows], graph.score[rows])
        pairs = rows[search.random_queries(sub, plans_cfg["queries"], seed=seed)]
    for s, g in pairs:
        jobs.append(("random", int(s), int(g), graph.grasps[s].tolist(),
                     graph.grasps[g].tolist(), (0.0, 0.0), ""))
    user_note = ""
    if user_path:
        try:
            for q, sids, gids, ssnap, gsnap in queries.read_contact_queries(user_path, points,
                                                                              graph.d):
                rows, reason = [], ""
                for label, ids in (("start", sids), ("goal", gids)):
                    r = graph.index(ids)
                    if r < 0 and not reason:
                        reason = f"{label} grasp {ids} (snapped) is not force closure"
                    rows.append(r)
                jobs.append((f"user:{q}", rows[0], rows[1], sids, gids, (ssnap, gsnap), reason))
        except ValueError as exc:
            user_note = str(exc)
    return jobs, user_note


def first_failure(wrenches, grasps):
    """Index of the first grasp (rows of contact ids) that fails the exact test, or -1."""
    from ..grasp import closure, contact

    for i, g in enumerate(grasps):
        if not closure.fc_reference(contact.grasp_wrenches(wrenches, g))[0]:
            return i
    return -1


def answer_discrete(graph, wrenches, jobs, plans_cfg, sg=None, hand=None, constraints=None,
                    points=None):
    """Plan every job on a discrete graph; the ``queries``, ``plans`` and ``plan_paths`` columns.

    ``wrenches`` are the contacts' primitive wrenches
    (:func:`regrasp.grasp.contact.primitive_wrenches`), for the exact re-check and
    the Ferrari-Canny epsilon of each plan's weakest grasp. ``sg`` is the
    :class:`~regrasp.discrete.slides.plans.SlideGraph` when slides are available: with
    the objective ``lifts`` plans then mix switches and slides (docs/design.md §9),
    and every slide is re-checked by HiGHS at every sample and certified where the
    Ferrari-Canny bound covers it. ``hand`` is the config section (``spare_finger``);
    ``constraints`` the hand's :class:`~regrasp.grasp.hand.Hand` (None: none), on the
    contacts ``points``: a query whose start or goal breaks one is not found, and every
    plan keeps them (the slide graph ``sg`` is made with them).
    The query columns also hold ``seconds``, each query's time, which is not a column of
    the table: the caller moves it to the ``timings`` table.
    """
    from ..grasp import closure, contact
    from ..discrete import search

    spare = True if hand is None else bool(hand["spare_finger"])
    allowed, far = search.constraints(graph, constraints, points)
    mu_min = graph.mu_min
    mu = float(graph.params.get("mu", np.nan))
    qcols = {f.name: [] for f in tables.schema("object_queries")}
    qcols["seconds"] = []  # each query's time, not a column: the timings table's
    qcols["budget"] = []  # whether a search stopped at its budget: the status's
    pcols = {f.name: [] for f in tables.schema("plans")}
    paths = {f.name: [] for f in tables.schema("plan_paths")}
    sliding = sg is not None and plans_cfg["objective"] in ("lifts", "robust")
    for qi, (source, s, g, sids, gids, snaps, reason) in enumerate(jobs):
        tq = time.perf_counter()
        found, switches, bottleneck, eps, verified = False, None, None, None, None
        extra = dict(slides=None, lifts=None, slide_length=None, certified=None,
                     switch_only=None)
        margin = dict(plan_mu=None, interior_mu=None, bound_mu=None, safety=None)
        inner = []  # the critical friction of every slide sample strictly inside the plan
        if not reason and allowed is not None:
            for label, ids in (("start", sids), ("goal", gids)):
                why = constraints.why(np.asarray(points)[ids], ids)
                if why:
                    reason = f"{label} grasp {list(ids)} breaks a hand constraint: {why}"
                    break
        if not reason and not spare and not sliding:
            reason = ("a hand with no spare finger can only slide, and slides are not "
                      "available" + ("" if sg is not None else " for this object"))
        if not reason:
            if sliding:
                rows, found, reason, switches, extra, verified = _answer_slides(
                    sg, wrenches, qi, s, g, spare, pcols, paths, plans_cfg, inner)
            else:
                objective = "switches" if plans_cfg["objective"] == "lifts" else \
                    plans_cfg["objective"]
                if objective == "robust" and mu_min is None:
                    objective = "switches"  # a graph without mu_min (an older grasps table)
                p = search.plan_rows(graph, s, g, objective=objective,
                                     extra_switches=plans_cfg["extra_switches"],
                                     allowed=allowed, far=far)
                found, reason, rows = p.found, p.reason, p.nodes
                if p.found:
                    switches = p.switches
                    extra.update(slides=0, lifts=switches, slide_length=0.0, switch_only=switches)
                    bad = first_failure(wrenches, graph.grasps[p.nodes])
                    verified = bad < 0
                    if not verified:
                        found = False
                        reason = (f"step {bad}: grasp {graph.grasps[p.nodes[bad]].tolist()} "
                                  "fails the exact force-closure test (HiGHS)")
                    for row in p.steps(graph):
                        pcols["query"].append(qi)
                        for k in ("step", "action", "release", "place", "points", "score"):
                            pcols[k].append(row[k])
                        for k in ("slide_from", "slide_to", "path"):
                            pcols[k].append(None)
            if len(rows) and mu_min is not None:
                margin = plan_margin(mu_min[rows], inner, mu)
            if len(rows):
                bottleneck = float(graph.score[rows].min())
                weakest = rows[np.argmin(graph.score[rows])]
                eps = closure.ferrari_canny(contact.grasp_wrenches(wrenches,
                                                                   graph.grasps[weakest]))
        qcols["budget"].append(bool(extra.pop("budget", False)))
        for k, v in (("query", qi), ("start", sids), ("goal", gids), ("found", found),
                     ("switches", switches), ("reason", reason), ("source", source),
                     ("start_snap", snaps[0]), ("goal_snap", snaps[1]),
                     ("bottleneck", bottleneck), ("epsilon", eps), ("verified", verified),
                     *extra.items(), *margin.items()):
            qcols[k].append(v)
        qcols["seconds"].append(time.perf_counter() - tq)
    return qcols, pcols, paths


def plan_margin(step_mu, inner, mu):
    """A plan's friction margins: ``plan_mu`` (the highest critical friction of all it
    holds: every step's grasp, ``step_mu``, and every slide sample strictly inside a slide,
    ``inner``), ``interior_mu`` (the same strictly between its start and goal grasps; 0
    when there is nothing between), ``bound_mu`` (the higher of the start's and the
    goal's: no plan needs less) and ``safety`` (``mu / plan_mu``)."""
    step_mu = np.asarray(step_mu, dtype=np.float64)
    bound = float(max(step_mu[0], step_mu[-1]))
    interior = float(max([0.0, *step_mu[1:-1].tolist(), *inner]))
    plan_mu = max(bound, interior)
    return dict(plan_mu=plan_mu, interior_mu=interior, bound_mu=bound,
                safety=mu / plan_mu if plan_mu > 0 else float("inf"))


def _answer_slides(sg, wrenches, qi, s, g, spare, pcols, paths, plans_cfg=None, inner=None):
    """One query with slides: plan, exact re-check of every step and sample, the rows.
    The critical friction of every sample strictly inside a slide goes to ``inner``."""
    from ..discrete import search
    from ..discrete.slides import moves, plans as splan, robust

    graph, sp = sg.graph, sg.sp
    if plans_cfg is not None and plans_cfg["objective"] == "robust" and \
            graph.mu_min is not None:
        r = robust.robust(sg, s, g, plans_cfg["extra_switches"])
    else:
        r = splan.plan(sg, s, g)
        if not r.found and r.reason.endswith("(search budget)"):
            r = robust.fewest_lifts(sg, s, g) or r  # the compiled search, no two-finger slides
    extra = dict(slides=None, lifts=None, slide_length=None, certified=None, switch_only=None,
                 budget=getattr(r, "budget", False))
    if spare:
        extra["switch_only"] = search.min_switches(graph, s, g)
        if extra["switch_only"] < 0:
            extra["switch_only"] = None
    if not r.found:
        return np.zeros(0, np.int64), False, r.reason, None, extra, None
    rows = np.array([st.row for st in r.steps], np.int64)
    bad, certified, path_id = None, True, 0
    for i, st in enumerate(r.steps):
        grasp = graph.grasps[st.row]
        row = {"query": qi, "step": i, "action": st.kind, "release": None, "place": None,
               "points": grasp.tolist(), "score": float(graph.score[st.row]),
               "slide_from": None, "slide_to": None, "path": None}
        if st.kind == "switch":
            row.update(release=int(st.release), place=int(st.place))
        if st.kind in ("start", "switch") and bad is None and first_failure(
                wrenches, grasp[None]) >= 0:
            bad = f"step {i}: grasp {grasp.tolist()} fails the exact force-closure test (HiGHS)"
        if st.kind == "slide":
            before = graph.grasps[r.steps[i - 1].row]
            states = moves.slide_states(sp, before, st.moves)
            fc, depth, ok, _ = moves.certify(sp, states)
            certified &= ok
            if inner is not None and fc.all() and graph.mu_min is not None:
                inner.append(robust.states_level(sp, states))
            if bad is None and not fc.all():
                j = int(np.flatnonzero(~fc)[0])
                bad = (f"step {i}: slide sample {j} of {len(fc)} fails the exact "
                       "force-closure test (HiGHS)")
            row.update(release=int(st.moves[0][0]), place=int(st.moves[0][1]),
                       slide_from=[int(m[0]) for m in st.moves],
                       slide_to=[int(m[1]) for m in st.moves], path=path_id)
            for j in range(len(states)):
                for k, v in (("query", qi), ("path", path_id), ("step", j),
                             ("positions", states.pos[j].ravel().tolist()),
                             ("normals", states.normal[j].ravel().tolist()),
                             ("faces", states.face[j].tolist()), ("depth", float(depth[j]))):
                    paths[k].append(v)
            path_id += 1
        for k, v in row.items():
            pcols[k].append(v)
    lifts = r.lifts()
    extra.update(slides=r.slides(), lifts=lifts, slide_length=r.length(sp),
                 certified=bool(certified) and bad is None)
    if bad is not None:
        return rows, False, bad, lifts, extra, False
    return rows, True, "", lifts, extra, True


def node_positions(graph):
    """World finger positions of every node's witness grasp, (N, 3 k)."""
    k = graph.elements.fingers
    if not graph.n_nodes:
        return np.zeros((0, 3 * k))
    return graph.positions(*graph.node_witnesses()).reshape(graph.n_nodes, 3 * k)


def continuous_jobs(graph, node_pos, count, seed, user_path=None, constraints=None):
    """The switch-and-slide queries to answer: random ones, then the user's.

    A random query goes from a random node's witness to the centre of a
    random piece of another node of its component (of the same node when
    its component has no other): queries across components would only say
    what ``facet_components`` says. With ``constraints`` (the hand's
    :class:`~regrasp.grasp.hand.Hand`), among the nodes whose witness keeps them, and to
    the other node's witness where the piece's centre does not.

    Returns
    -------
    jobs : list of (source, start (k, 3), goal (k, 3))
    user_note : str
        Why the user's file was not read ("" when it was, or there is none).
    """
    from . import queries

    g = graph
    k, d1 = g.elements.fingers, g.elements.dim - 1
    N = g.n_nodes
    rng = np.random.default_rng(seed)
    ok = np.ones(N, bool)
    if constraints is not None and N:
        ok = constraints.grasps_ok(np.asarray(node_pos, dtype=np.float64).reshape(N, k, 3))
    pool = np.flatnonzero(ok)
    jobs = []
    for _ in range(int(count) if len(pool) else 0):
        a = int(rng.integers(N)) if constraints is None else int(rng.choice(pool))
        mates = np.flatnonzero((g.node_component == g.node_component[a]) & (np.arange(N) != a)
                               & ok)
        b = int(rng.choice(mates)) if len(mates) else a
        pb = int(rng.choice(np.flatnonzero(g.piece_node == b)))
        ub = g.pieces.centre[pb, :k * d1].reshape(k, d1)
        goal = g.positions(g.tuples[g.pieces.tuple[pb]], ub)
        if constraints is not None and not constraints.grasps_ok(_xyz(goal)[None])[0]:
            goal = node_pos[b].reshape(k, 3)
        jobs.append(("random", node_pos[a].reshape(k, 3), goal))
    user_note = ""
    if user_path:
        try:
            for qid, start, goal in queries.read_facet_queries(user_path, k):
                jobs.append((f"user:{qid}", start, goal))
        except ValueError as exc:
            user_note = str(exc)
    return jobs, user_note


def facet_margin(graph, steps):
    """:func:`plan_margin` of a facet plan over its grasps (the grasp after every step, with
    each finger on its facet's normal). A slide inside a piece holds at the graph's ``mu``
    at every point by construction; the friction its inner points need is not computed."""
    from ..discrete.friction import states_mu

    el = graph.elements
    d = el.dim
    pos = np.stack([np.asarray(st.positions, dtype=np.float64)[:, :d] for st in steps])
    nrm = np.stack([el.normal[np.asarray(st.elements)] for st in steps])
    mu = states_mu(pos, nrm, graph.mu, graph.cone_edges, graph.margin, el.center, el.radius)
    return plan_margin(mu, [], graph.mu)


def _xyz(p):
    """Positions as (n, 3) (a polygon's in the plane z = 0)."""
    p = np.asarray(p, dtype=np.float64)
    return np.column_stack([p, np.zeros(len(p))]) if p.shape[1] == 2 else p


def _facet_hand(constraints, steps, fid):
    """Why a facet plan breaks the hand's constraints ("" when it keeps them): at every
    grasp, every landing (the old and the new fingers at once) and all along every slide
    (each finger on a straight line within its facet: exact,
    :meth:`~regrasp.grasp.hand.Hand.line_why`)."""
    before = None
    for i, st in enumerate(steps):
        pos = _xyz(st.positions)
        ids = [int(fid[e]) for e in st.elements]
        why = constraints.why(pos, ids, "facet")
        if not why and before is not None and st.action == "switch":
            moved = [j for j, p in enumerate(pos) if not np.isclose(before, p).all(1).any()]
            held = np.vstack([before, pos[moved]])
            if not constraints.grasps_ok(held[None])[0]:
                why = constraints.why(held) or "the landing"
        if not why and before is not None and st.action == "slide":
            why = constraints.line_why(before, pos, ids, "facet")
        if why:
            return f"step {i} breaks a hand constraint: {why}"
        before = pos
    return ""


def answer_continuous(graph, jobs, ids, constraints=None):
    """Plan every job on a continuous graph; the ``facet_queries`` and ``facet_plans`` columns.

    ``ids`` maps the graph's elements to the object's facet (or edge) ids. The query
    columns also hold ``seconds``, each query's time, which is not a column of the table:
    the caller moves it to the ``timings`` table. With ``constraints`` (the hand's
    :class:`~regrasp.grasp.hand.Hand`), a query whose start or goal breaks one is not
    planned; the node search takes only switches whose grasps keep them, and a plan that
    breaks one (checked after the search: its slides) is reported not found, with the step.
    """
    from ..continuous import plans as facet_plans

    fid = np.asarray(ids)
    q = {f.name: [] for f in tables.schema("facet_queries")}
    q["seconds"] = []
    pl = {f.name: [] for f in tables.schema("facet_plans")}
    for qi, (source, start, goal) in enumerate(jobs):
        tq = time.perf_counter()
        why = ""
        for label, p in (("start", start), ("goal", goal)) if constraints is not None else ():
            broken = constraints.why(_xyz(p))
            if broken:
                why = f"{label} grasp breaks a hand constraint: {broken}"
                break
        try:
            keep = None if constraints is None else \
                (lambda pos: bool(constraints.grasps_ok(_xyz(pos)[None])[0]))
            r = facet_plans.SlidePlan(False, why) if why else facet_plans.plan(
                graph, start, goal, keep=keep)
        except ValueError as exc:
            r = facet_plans.SlidePlan(False, str(exc))
        if constraints is not None and r.found:
            why = _facet_hand(constraints, r.steps, fid)
            if why:
                r.found, r.reason = False, why
        planned = bool(r.steps)
        se = [] if r.start_elements is None else [int(fid[e]) for e in r.start_elements]
        ge = [] if r.goal_elements is None else [int(fid[e]) for e in r.goal_elements]
        margin = facet_margin(graph, r.steps) if r.found and r.verified else {}
        for key, v in (("query", qi), ("source", source), ("start_facets", se),
                       ("goal_facets", ge), ("found", r.found),
                       ("switches", r.switches if planned else None),
                       ("slides", r.slides if planned else None),
                       ("verified", r.verified if planned else None),
                       ("reason", r.reason),
                       *((k, margin.get(k)) for k in ("plan_mu", "interior_mu", "bound_mu",
                                                      "safety"))):
            q[key].append(v)
        q["seconds"].append(time.perf_counter() - tq)
        for si, st in enumerate(r.steps):
            for key, v in (("query", qi), ("step", si), ("action", st.action),
                           ("facets", [int(fid[e]) for e in st.elements]),
                           ("positions", st.positions.ravel().tolist()),
                           ("release", int(fid[st.release]) if st.release >= 0 else None),
                           ("place", int(fid[st.place]) if st.place >= 0 else None),
                           ("depth", st.depth)):
                pl[key].append(v)
    return q, pl
