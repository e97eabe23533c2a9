import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from regrasp.grasp import closure, contact
from regrasp.discrete import search, switching
from regrasp.geometry import shapes


def explicit_adjacency(graph):
    member = np.zeros((len(graph), graph.n_points), np.int32)
    np.put_along_axis(member, graph.grasps.astype(np.int64), 1, axis=1)
    return (member @ member.T) == graph.d - 1


def bfs(adj, s):
    dist = np.full(len(adj), -1)
    dist[s] = 0
    frontier = [s]
    while frontier:
        nxt = []
        for u in frontier:
            for v in np.flatnonzero(adj[u] & (dist < 0)):
                dist[v] = dist[u] + 1
                nxt.append(v)
        frontier = nxt
    return dist


def best_bottleneck_within(adj, score, s, g, bound):
    """Max over walks s -> g of <= bound steps of the min score (brute DP)."""
    best = np.full(len(adj), -np.inf)
    best[s] = score[s]
    answer = best[g]
    for _ in range(bound):
        cand = np.where(adj, best[:, None], -np.inf).max(axis=0)
        best = np.maximum(best, np.minimum(cand, score))
        answer = max(answer, best[g])
    return answer


@pytest.fixture(scope="module")
def cases():
    """Graphs with the primitive wrenches they were built from."""
    contacts = [shapes.sample_shape(name, n, seed=1) + (mu,)
                for name, n, mu in (("box", 13, 0.5), ("cube", 16, 0.1), ("torus", 13, 0.4))]
    contacts.append(shapes.sample_polygon(shapes.polygon("triangle"), 14, seed=1)[:2] + (0.1,))
    contacts.append(shapes.sample_polygon(shapes.polygon("lshape"), 14, seed=2)[:2] + (0.3,))
    return [(switching.SwitchingGraph.from_contacts(p, nn, mu=mu),
             contact.primitive_wrenches(p, nn, mu=mu)) for p, nn, mu in contacts]


@pytest.fixture(scope="module")
def graphs(cases):
    return [graph for graph, _ in cases]


def check_valid(graph, w, plan, s, g):
    assert plan.found
    rows = plan.nodes
    assert rows[0] == s and rows[-1] == g
    steps = plan.steps(graph)
    assert steps[0]["action"] == "start" and steps[0]["release"] is None
    for a, b, st in zip(rows[:-1], rows[1:], steps[1:]):
        ga, gb = set(graph.grasps[a].tolist()), set(graph.grasps[b].tolist())
        assert len(ga & gb) == graph.d - 1
        assert st["action"] == "switch"
        assert ga - gb == {st["release"]} and gb - ga == {st["place"]}
        assert st["points"] == sorted(gb)
    # every grasp of the plan passes the exact test (HiGHS), its depth the
    # graph's score
    for row in rows:
        fc, depth = closure.fc_reference(contact.grasp_wrenches(w, graph.grasps[row]))
        assert fc, f"plan grasp {graph.grasps[row].tolist()} fails the exact test"
        assert depth == pytest.approx(graph.score[row], abs=1e-8)
    return steps


def test_plans_are_minimal_valid_and_strongest(cases):
    rng = np.random.default_rng(0)
    checked = 0
    for graph, w in cases:
        adj = explicit_adjacency(graph)
        for _ in range(25):
            s, g = rng.integers(0, len(graph), size=2)
            dist = bfs(adj, s)
            plan = search.plan_rows(graph, int(s), int(g))
            if dist[g] < 0:
                assert not plan.found and "different components" in plan.reason
                continue
            check_valid(graph, w, plan, s, g)
            assert plan.switches == dist[g]
            best = best_bottleneck_within(adj, graph.score, s, g, int(dist[g]))
            assert plan.bottleneck(graph) == pytest.approx(best)
            checked += 1
    assert checked > 50


def test_plan_grasps_pass_the_exact_test(graphs):
    graph = graphs[0]
    p, nn = shapes.sample_shape("box", 13, seed=1)
    w = contact.primitive_wrenches(p, nn, mu=0.5)
    q = search.random_queries(graph, 10, seed=3)
    for s, g in q:
        plan = search.plan_rows(graph, int(s), int(g))
        for row in plan.nodes:
            fc, depth = closure.fc_reference(contact.grasp_wrenches(w, graph.grasps[row]))
            assert fc and depth == pytest.approx(graph.score[row], abs=1e-8)


def test_widest_and_extra_switches(cases):
    rng = np.random.default_rng(1)
    for graph, w in cases:
        adj = explicit_adjacency(graph)
        ncomp, labels = connected_components(csr_matrix(adj), directed=False)
        for _ in range(10):
            s = int(rng.integers(0, len(graph)))
            same = np.flatnonzero(labels == labels[s])
            g = int(rng.choice(same))
            dmin = int(bfs(adj, s)[g])
            widest = search.plan_rows(graph, s, g, objective="widest")
            check_valid(graph, w, widest, s, g)
            # widest: the best bottleneck over any length ...
            best_any = best_bottleneck_within(adj, graph.score, s, g, len(graph))
            assert widest.bottleneck(graph) == pytest.approx(best_any)
            # ... reached with the fewest switches at that strength
            keep = graph.score >= best_any
            sub = adj & keep[:, None] & keep[None, :]
            assert widest.switches == bfs(sub, s)[g]
            prev = -np.inf
            for extra in (0, 1, 2):
                p = search.plan_rows(graph, s, g, extra_switches=extra)
                check_valid(graph, w, p, s, g)
                assert p.switches <= dmin + extra
                b = p.bottleneck(graph)
                assert b == pytest.approx(
                    best_bottleneck_within(adj, graph.score, s, g, dmin + extra))
                assert b >= prev
                prev = b
            assert prev <= widest.bottleneck(graph) + 1e-12


def test_same_start_and_goal(graphs):
    graph = graphs[0]
    p = search.plan_rows(graph, 3, 3)
    assert p.found and p.switches == 0 and len(p.steps(graph)) == 1


def test_plan_by_contacts_and_errors(graphs):
    graph = graphs[0]
    a, b = graph.grasps[0], graph.grasps[-1]
    p = search.plan(graph, a[::-1], b)
    assert p.found or "different components" in p.reason
    with pytest.raises(ValueError, match="not force closure"):
        fc = {tuple(x) for x in graph.grasps.tolist()}
        import itertools
        non = next(c for c in itertools.combinations(range(graph.n_points), 4) if c not in fc)
        search.plan(graph, non, b)
    with pytest.raises(ValueError, match="objective"):
        search.plan(graph, a, b, objective="fast")
    with pytest.raises(ValueError, match="extra_switches"):
        search.plan(graph, a, b, extra_switches=-1)


def test_random_queries_are_seeded_and_mixed(graphs):
    graph = graphs[1]  # several components
    assert graph.component.max() > 0
    q1 = search.random_queries(graph, 40, seed=5)
    q2 = search.random_queries(graph, 40, seed=5)
    q3 = search.random_queries(graph, 40, seed=6)
    assert np.array_equal(q1, q2) and not np.array_equal(q1, q3)
    same = graph.component[q1[:, 0]] == graph.component[q1[:, 1]]
    assert same[:20].all()
    assert not same[20:].any()
    assert search.random_queries(graph, 0).shape == (0, 2)
