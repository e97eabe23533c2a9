"""The objective ``robust``: the least level, exactly, then the fewest lifts (docs/design.md §9).

Brute force on small sphere graphs: every slide's level computed, then for every
candidate level a breadth-first search over (grasp, lifts); the plans' grasps and slide
samples checked by HiGHS at their ``plan_mu``.
"""

from collections import deque

import numpy as np
import pytest
import trimesh

from regrasp.grasp import closure
from regrasp.discrete import friction, search, switching
from regrasp.discrete.slides import edges, geodesics, plans as splan, robust
from regrasp.geometry.mesh import sample_contacts
from regrasp.pipeline import answers

FRICTION = {"mu": 0.5, "cone_edges": 8, "margin": 0.01}
#: HiGHS is asked at this share above a plan's plan_mu (the bisection's bracket is 2^-14)
ABOVE = 1.0 + 2.0 ** -13


@pytest.fixture(scope="module", params=[0, 1])
def sphere(request):
    m = trimesh.creation.icosphere(subdivisions=3)
    m.apply_scale([1.0, 0.8, 0.6])
    p, n, face, _, _ = sample_contacts(m, 16, seed=request.param)
    center = np.zeros(3)
    radius = float(np.linalg.norm(p, axis=1).max())
    g = switching.SwitchingGraph.from_contacts(p, n, center=center, radius=radius, **FRICTION)
    g.mu_min = friction.mu_min(p, n, g.grasps, center=center, radius=radius, **FRICTION)
    surf = geodesics.Surface(m.vertices, m.faces, p, face)
    sp, e, _ = edges.build(g, surf, n, {"neighbours": 4, "radius": 1.0, "step": 0.1}, FRICTION,
                           center, radius)
    return g, sp, e


def _moves(g, sg):
    """Every move of the graph: (u, v, lifts, slide edge or -1)."""
    out = {u: [] for u in range(len(g.grasps))}
    gr = g.groups
    for u in range(len(g.grasps)):
        nb, _ = gr.neighbours(u)
        out[u] += [(int(v), 1, -1) for v in nb]
        o, _, eid = sg.edges.of(u, ids=True)
        out[u] += [(int(v), 0, int(x)) for v, x in zip(o, eid)]
    return out


def _fewest_lifts(mv, w, ew, s, g, level):
    """Fewest lifts from s to g through grasps and slides within ``level`` (0-1 BFS)."""
    dist = {s: 0}
    dq = deque([s])
    while dq:
        u = dq.popleft()
        for v, c, x in mv[u]:
            if w[v] > level or (x >= 0 and ew[x] > level):
                continue
            if dist[u] + c < dist.get(v, 1 << 30):
                dist[v] = dist[u] + c
                (dq.appendleft if c == 0 else dq.append)(v)
    return dist.get(g)


def _least_route(mv, w, ew, cost, s, g, level):
    """(fewest lifts, then the least slide cost) from s to g within ``level`` (Dijkstra)."""
    import heapq

    best = {s: (0, 0.0)}
    heap = [(0, 0.0, s)]
    while heap:
        l, c, u = heapq.heappop(heap)
        if (l, c) > best[u]:
            continue
        if u == g:
            return l, c
        for v, dl, x in mv[u]:
            if w[v] > level or (x >= 0 and ew[x] > level):
                continue
            key = (l + dl, c + (cost[x] if x >= 0 else 0.0))
            if key < best.get(v, (1 << 30, 0.0)):
                best[v] = key
                heapq.heappush(heap, (*key, v))
    return None


def _cost(sg, r):
    return float(sum(sg.cost[p] for st in r.steps for _, _, p in st.moves))


@pytest.mark.parametrize("extra", [None, 0, 1])
def test_the_robust_level_is_the_least_that_joins_start_and_goal(sphere, extra):
    g, sp, e = sphere
    sg = splan.SlideGraph(g, sp, e, two_finger=False)
    ew = sg.slide_levels(np.arange(len(e)))  # every slide's level, for the brute force
    mv = _moves(g, sg)
    checked = 0
    for s, t in search.random_queries(g, 12, seed=3)[:6]:
        s, t = int(s), int(t)
        if s == t:
            continue
        w = search.node_levels(g, s, t)
        fewest = _fewest_lifts(mv, w, ew, s, t, np.inf)
        if fewest is None:
            continue
        cap = np.inf if extra is None else fewest + extra
        levels = np.unique(np.concatenate([[0.0], w, ew]))

        def feasible(i):
            lifts = _fewest_lifts(mv, w, ew, s, t, levels[i])
            return lifts is not None and lifts <= cap

        lo, hi = -1, len(levels) - 1  # the least feasible level, by bisection (monotone)
        assert feasible(hi)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
        best = levels[hi]
        r = robust.robust(sg, s, t, extra)
        assert r.found and not r.budget  # within the search's budget: exact
        assert r.level == pytest.approx(best, rel=1e-12), (s, t)
        # at that level, the fewest lifts, then the least slide cost
        assert r.lifts() == _fewest_lifts(mv, w, ew, s, t, best)
        least = _least_route(mv, w, ew, sg.cost[e.path], s, t, best)
        assert (r.lifts(), _cost(sg, r)) == least
        if extra is None:
            # with no slide's level known, the search at the level tests only the slides
            # it needs (one exact test a sample at the level, which may pass a slide whose
            # level the bisection puts a bracket above): the least route over every slide
            # tested so
            fresh = splan.SlideGraph(g, sp, e, two_finger=False)
            rf = robust.robust(fresh, s, t, extra)
            assert rf.found and not rf.budget and rf.level == r.level
            view = np.full(len(e), np.nan)
            splan.SlideGraph(g, sp, e, two_finger=False).slides_within(np.arange(len(e)),
                                                                        best, view)
            assert (rf.lifts(), _cost(fresh, rf)) == _least_route(mv, w, view, sg.cost[e.path],
                                                                  s, t, best)
        # the route holds nothing above its level
        rows = [st.row for st in r.steps]
        assert rows[0] == s and rows[-1] == t
        assert w[rows].max() <= best
        checked += 1
    assert checked >= 3


def test_the_search_at_the_level_repaired_after_failed_slides_gives_the_least_route(sphere):
    # no slide's level known: the search at the level tests its route's slides, and where
    # one fails it is repaired (kernels.search.lifts_repair) and resumes; its plan's lifts
    # and slide cost equal a Dijkstra search's over every slide tested at the level
    g, sp, e = sphere
    mv = _moves(g, splan.SlideGraph(g, sp, e, two_finger=False))
    repaired = 0
    for s, t in search.random_queries(g, 16, seed=11):
        s, t = int(s), int(t)
        if s == t:
            continue
        fresh = splan.SlideGraph(g, sp, e, two_finger=False)
        r = robust.robust(fresh, s, t)
        assert r.found and not r.budget
        w = search.node_levels(g, s, t)
        view = np.full(len(e), np.inf)  # a slide from a grasp above the level: not held
        at = np.flatnonzero((w[e.a] <= r.level) & (w[e.b] <= r.level))
        splan.SlideGraph(g, sp, e, two_finger=False).slides_within(at, r.level, view)
        assert (r.lifts(), _cost(fresh, r)) == _least_route(mv, w, view, fresh.cost[e.path], s,
                                                            t, r.level), (s, t)
        repaired += r.rounds > 1
    assert repaired >= 5  # searches that met a failed slide and were repaired


def test_a_capped_search_out_of_budget_bisects_to_the_least_level_within_the_cap(
        sphere, monkeypatch):
    # with a cap of lifts and no slide level known, the exact level search may run out of
    # its budget (forced here); the least level within the cap is then bisected for (grasp
    # levels, then the slides' levels between two of them): within the cap, every grasp and
    # slide within that level, and that level the exact one to the critical friction's
    # tolerance (the exact search with every slide level known). The grasps' levels are
    # coarsened to steps of 0.05 (as if the grasps needed more), so that the least level
    # often lies strictly between two grasp levels, at a slide's own level
    g, sp, e = sphere
    levels_of = search.node_levels
    monkeypatch.setattr(robust, "node_levels",
                        lambda *a: np.ceil(levels_of(*a) / 0.05 - 1e-9) * 0.05)
    known = splan.SlideGraph(g, sp, e, two_finger=False)
    known.slide_levels(np.arange(len(e)))
    mv = _moves(g, known)
    calls = []
    within = robust._within_cap

    def counted(*a, **k):
        calls.append(1)
        return within(*a, **k)

    checked = between = 0
    batches = robust.CAPPED_BATCHES
    for s, t in search.random_queries(g, 12, seed=5)[:8]:
        s, t = int(s), int(t)
        if s == t:
            continue
        exact = robust.robust(known, s, t, 0)  # every level known: exact, no budget
        w = robust.node_levels(g, s, t)
        fewest = _fewest_lifts(mv, w, known.edge_level, s, t, np.inf)
        monkeypatch.setattr(robust, "CAPPED_BATCHES", 1)
        monkeypatch.setattr(robust, "_within_cap", counted)
        fresh = splan.SlideGraph(g, sp, e, two_finger=False)
        n = len(calls)
        r = robust.robust(fresh, s, t, 0)
        monkeypatch.setattr(robust, "CAPPED_BATCHES", batches)
        if len(calls) == n:
            continue
        between += not np.isclose(exact.level, w).any()
        assert r.found and not r.budget and r.lifts() <= fewest
        rows = [st.row for st in r.steps]
        assert rows[0] == s and rows[-1] == t and w[rows].max() <= r.level
        ids = [p for st in r.steps for _, _, p in st.moves]
        edges_of = {(int(a), int(b)): x for x, (a, b) in enumerate(zip(e.a, e.b))}
        slides = [edges_of.get((u, v), edges_of.get((v, u))) for u, v, st in
                  zip(rows[:-1], rows[1:], r.steps[1:]) if st.kind == "slide"]
        assert len(slides) == len(ids) and all(x is not None for x in slides)
        if slides:
            assert fresh.slides_within(np.array(slides), r.level).all()
            assert known.edge_level[slides].max() <= r.level
        assert exact.level <= r.level <= exact.level * (1 + 2.0 ** -13)
        checked += 1
    assert checked >= 3 and between >= 2


def test_robust_switch_plans_agree_with_a_union_find_over_levels(sphere):
    g, _, _ = sphere
    for s, t in search.random_queries(g, 10, seed=4)[:5]:
        s, t = int(s), int(t)
        p = search.plan_rows(g, s, t, objective="robust", extra_switches=None)
        w = search.node_levels(g, s, t)
        # brute force: grasps switched on by level, the first level that joins the two
        order = np.argsort(w, kind="stable")
        best = None
        for L in np.unique(w[order]):
            sub = np.flatnonzero(w <= L)
            comp = switching.SwitchingGraph(g.n_points, g.grasps[sub], g.score[sub]).component
            pos = {int(r): i for i, r in enumerate(sub)}
            if s in pos and t in pos and comp[pos[s]] == comp[pos[t]]:
                best = L
                break
        assert p.found == (best is not None)
        if p.found:
            assert w[p.nodes].max() == pytest.approx(best, rel=1e-12)
            # the fewest switches among plans at that level (A* on the grasps within it)
            assert p.switches == len(search._astar(g, s, t, allowed=w <= best)) - 1


def test_every_grasp_and_sample_of_a_robust_plan_holds_at_its_plan_mu(sphere):
    """HiGHS at plan_mu * (1 + 2^-13), the margins as the tables record them, and never more
    friction than the lifts objective's plan needs."""
    g, sp, e = sphere
    sg = splan.SlideGraph(g, sp, e)
    jobs, _ = answers.discrete_jobs(g, sp.points, {"queries": 8}, seed=5)
    w = sp.state_wrenches(sp.points, sp.normals)
    q = {}
    for objective in ("robust", "lifts"):
        cfg = {"objective": objective, "extra_switches": None}
        q[objective], plans, paths = answers.answer_discrete(g, w, jobs, cfg, sg)
    qr = q["robust"]
    assert all(qr["found"])
    for i, pm in enumerate(qr["plan_mu"]):
        assert pm <= q["lifts"]["plan_mu"][i] * (1 + 1e-9)
        assert qr["interior_mu"][i] <= pm and qr["bound_mu"][i] <= pm
        assert qr["safety"][i] == pytest.approx(FRICTION["mu"] / pm)
    # the robust plans, grasp by grasp and slide sample by sample, by HiGHS
    _, plans, paths = answers.answer_discrete(g, w, jobs, {"objective": "robust",
                                                           "extra_switches": None}, sg)
    held = 0
    for qi, pts in zip(plans["query"], plans["points"]):
        wq = _wrenches(sp, sp.points[pts], sp.normals[pts], qr["plan_mu"][qi] * ABOVE)
        assert closure.fc_reference(wq.reshape(-1, wq.shape[-1]))[0]
    for qi, pos, nrm in zip(paths["query"], paths["positions"], paths["normals"]):
        wq = _wrenches(sp, np.reshape(pos, (-1, 3)), np.reshape(nrm, (-1, 3)),
                       qr["plan_mu"][qi] * ABOVE)
        assert closure.fc_reference(wq.reshape(-1, wq.shape[-1]))[0]
        held += 1
    assert held >= 20


def _wrenches(sp, pos, nrm, mu):
    from regrasp.grasp import contact

    return contact.primitive_wrenches(pos, nrm, mu=mu, edges=FRICTION["cone_edges"],
                                      margin=FRICTION["margin"], center=sp.center,
                                      radius=sp.scale)


# --------------------------------------------------------------------------- the hand


HAND = {"min_separation": 0.25, "keep_out": [[1.0, 0.0, 0.0, 0.7]],
        "table": {"up": [0.0, 0.0, 1.0], "clearance": 0.1}}


@pytest.mark.parametrize("objective", ["robust", "lifts", "switches"])
def test_no_grasp_or_sample_of_a_plan_breaks_the_hand_constraints(sphere, objective):
    """Checked from the tables' own columns: every plan grasp, every landing (old and new
    fingers at once) and every slide sample."""
    from regrasp.grasp.hand import Hand

    g, sp, e = sphere
    m = trimesh.creation.icosphere(subdivisions=3)
    m.apply_scale([1.0, 0.8, 0.6])
    diag = float(np.linalg.norm(m.extents))
    hand = Hand(HAND, diag, m.vertices)
    sg = splan.SlideGraph(g, sp, e, hand=hand)
    ok = hand.grasps_ok(sp.points[g.grasps])
    assert 0 < ok.sum() < len(ok)  # the constraints bite
    jobs, _ = answers.discrete_jobs(g, sp.points, {"queries": 10}, seed=6, constraints=hand)
    # and a query whose start breaks a constraint (the table)
    low = np.flatnonzero(~ok)[0]
    jobs.append(("user:0", int(low), jobs[0][2], g.grasps[low].tolist(), jobs[0][4],
                 (0.0, 0.0), ""))
    w = sp.state_wrenches(sp.points, sp.normals)
    q, plans, paths = answers.answer_discrete(
        g, w, jobs, {"objective": objective, "extra_switches": None},
        sg if objective != "switches" else None, constraints=hand, points=sp.points)
    floor = (m.vertices @ [0, 0, 1]).min() + 0.1 * diag

    def keeps(pos):
        pos = np.reshape(pos, (-1, 3))
        gaps = [np.linalg.norm(a - b) for i, a in enumerate(pos) for b in pos[i + 1:]]
        return ((pos[:, 0] <= 0.7).all() and (pos[:, 2] >= floor).all()
                and min(gaps) >= 0.25 * diag)

    found = [i for i, f in enumerate(q["found"]) if f]
    for i, (s_ids, reason) in enumerate(zip(q["start"], q["reason"])):
        if not keeps(sp.points[s_ids]) or not keeps(sp.points[q["goal"][i]]):
            assert not q["found"][i] and "breaks a hand constraint" in reason
            assert "finger" in reason and "hand." in reason
    assert found  # some queries keep the constraints at both ends, and are answered
    prev = {}
    for qi, action, pts, rel, place in zip(plans["query"], plans["action"], plans["points"],
                                            plans["release"], plans["place"]):
        assert keeps(sp.points[pts]), (qi, pts)
        if action == "switch":  # the landing: the new finger beside the old one
            assert keeps(sp.points[sorted(set(prev[qi]) | {place})])
        prev[qi] = pts
    for pos in paths["positions"]:
        assert keeps(pos)


def test_the_lifts_objective_past_its_search_budget_gets_the_compiled_fewest_lifts(
        sphere, monkeypatch):
    """Where the Python search of ``lifts`` runs out of its budget (forced: 2 expanded
    grasps), the compiled search at the graph's friction answers: the same lifts as the
    search with its budget, within the hand's constraints, counted as stopped at a budget."""
    from regrasp.grasp.hand import Hand

    g, sp, e = sphere
    m = trimesh.creation.icosphere(subdivisions=3)
    m.apply_scale([1.0, 0.8, 0.6])
    hand = Hand(HAND, float(np.linalg.norm(m.extents)), m.vertices)
    jobs, _ = answers.discrete_jobs(g, sp.points, {"queries": 10}, seed=6, constraints=hand)
    w = sp.state_wrenches(sp.points, sp.normals)
    cfg = {"objective": "lifts", "extra_switches": None}

    def run():
        sg = splan.SlideGraph(g, sp, e, hand=hand, two_finger=False)
        return answers.answer_discrete(g, w, jobs, cfg, sg, constraints=hand,
                                       points=sp.points)

    full, _, _ = run()
    plan = splan.plan
    monkeypatch.setattr(splan, "plan", lambda *a, **k: plan(*a, **dict(k, max_expansions=2)))
    cut, plans, _ = run()
    assert sum(full["found"]) >= 3 and cut["found"] == full["found"]
    assert cut["lifts"] == full["lifts"] and cut["verified"] == full["verified"]
    assert np.allclose(np.array(cut["slide_length"], float), np.array(full["slide_length"], float))
    assert not any(full["budget"]) and sum(cut["budget"]) >= 3  # the compiled search's
    for pts in plans["points"]:
        assert hand.grasps_ok(sp.points[np.array(pts)][None]).all()


def test_bad_hand_values_name_the_key(tmp_path):
    from regrasp.grasp import hand
    from regrasp.pipeline import config

    cases = [({"keep_out": [[0, 0, 0, 1]]}, "hand.keep_out"),
             ({"table": {"up": [0, 0, 0], "clearance": 0.1}}, "hand.table.up")]
    for cfg, key in cases:
        with pytest.raises(ValueError, match=key.replace(".", r"\.")):
            hand.check(cfg)
        assert key in config.bad_value({"hand": cfg}, config.schema())
    schema = config.schema()["properties"]["hand"]
    files = {"neg.hand.yaml": ("table: {up: [0, 0, 1], clearance: -0.1}", "hand.table"),
             "sep.hand.yaml": ("min_separation: 1.0", "hand.min_separation"),
             "bad.hand.yaml": ("keep_out: [[1, 2, 3]]", "hand.keep_out"),
             "yaml.hand.yaml": ("table: [unclosed", "cannot be read as YAML"),
             "list.hand.yaml": ("- 1", "must be a mapping")}
    for name, (text, key) in files.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(ValueError) as err:
            hand.read_file(str(path), schema)
        assert str(path) in str(err.value) and key in str(err.value), err.value
