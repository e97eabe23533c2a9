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
from regrasp.discrete.slides import edges, geodesics, moves, plans as splan, robust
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
        assert r.found
        assert r.level == pytest.approx(best, rel=1e-12), (s, t)
        # at that level, the fewest lifts
        assert r.lifts() == _fewest_lifts(mv, w, ew, s, t, best)
        # the route holds nothing above its level
        rows = [st.row for st in r.steps]
        assert rows[0] == s and rows[-1] == t
        assert w[rows].max() <= best
        checked += 1
    assert checked >= 3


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
