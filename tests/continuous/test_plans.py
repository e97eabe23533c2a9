"""Switch-and-slide plans on continuous graphs (regrasp.continuous.plans)."""

import numpy as np
import pytest
import trimesh

from regrasp import continuous as C
from regrasp.geometry import mesh as meshmod
from regrasp.geometry import polygon as polymod
from regrasp.continuous import plans as slide

LSHAPE = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]


@pytest.fixture(scope="module")
def lgraph():
    return C.build_graph(C.polygon_elements(polymod.check_polygon(np.array(LSHAPE, float))))


def _witness(g, n):
    return g.positions(g.tuples[g.node_tuple[n]], g.node_witness(n))


def _check_plan(g, r, start, goal):
    assert r.found and r.verified, r.reason
    k = g.elements.fingers
    # the plan starts at the start grasp and ends at the goal grasp
    ends = [s.positions for s in r.steps]
    assert np.allclose(np.sort(ends[-1], axis=0), np.sort(goal, axis=0), atol=1e-9)
    assert np.allclose(np.sort(ends[0], axis=0), np.sort(start, axis=0), atol=1e-9)
    # every step's grasp passes the exact test (HiGHS), again, here
    els = np.array([s.elements for s in r.steps])
    u = np.array([g.elements.local(s.elements, s.positions[:, :g.elements.dim])
                  for s in r.steps]).reshape(len(r.steps), k, -1)
    fc, depth = C.exact_fc(g, els, u, reference=True)
    assert fc.all()
    # a switch keeps k - 1 fingers where they were and moves exactly one
    for a, b in zip(r.steps[:-1], r.steps[1:]):
        if b.action == "switch":
            assert b.release in a.elements and b.place in b.elements
            assert b.release not in b.elements and b.place not in a.elements
            kept = [e for e in a.elements if e != b.release]
            pa = {int(e): p for e, p in zip(a.elements, a.positions)}
            pb = {int(e): p for e, p in zip(b.elements, b.positions)}
            for e in kept:
                assert np.allclose(pa[int(e)], pb[int(e)])
        elif b.action == "slide":
            assert list(a.elements) == list(b.elements)


def test_lshape_plan_slides_and_switches(lgraph):
    g = lgraph
    # start and goal on triples with no edge in common: it must switch, and
    # (its witnesses are not where the switches happen) slide
    pairs = [(a, b) for a in range(g.n_nodes) for b in range(g.n_nodes)
             if not set(g.tuples[g.node_tuple[a]]) & set(g.tuples[g.node_tuple[b]])]
    assert pairs
    a, b = pairs[0]
    start, goal = _witness(g, a), _witness(g, b)
    r = slide.plan(g, start, goal)
    _check_plan(g, r, start, goal)
    assert r.switches >= 3  # three fingers must all move to new edges
    assert r.slides >= 1


def test_plans_between_all_node_pairs(lgraph):
    g = lgraph
    for a in range(0, g.n_nodes, 3):
        for b in range(1, g.n_nodes, 4):
            start, goal = _witness(g, a), _witness(g, b)
            _check_plan(g, slide.plan(g, start, goal), start, goal)


def test_slides_are_dense_checked(lgraph, monkeypatch):
    # a plan is verified at its steps (HiGHS); the dense check adds
    # SLIDE_SAMPLES grasps inside every slide (the compiled test)
    calls = []
    real = C.exact_fc

    def spy(graph, elements, u, reference=False):
        calls.append((len(elements), reference))
        return real(graph, elements, u, reference)

    monkeypatch.setattr(C, "exact_fc", spy)
    g = lgraph
    r = slide.plan(g, _witness(g, 0), _witness(g, g.n_nodes - 1))
    assert r.found and r.verified
    assert r.slides >= 1  # the plan slides, so there is something to sample
    assert (slide.SLIDE_SAMPLES * r.slides, False) in calls
    # the steps' own check is another call
    assert (len(r.steps), True) in calls


def _failing(monkeypatch, which, index):
    """Make the exact check fail on grasp ``index`` of one kind of check:
    ``"steps"`` (HiGHS, one grasp a step), ``"wide"`` (HiGHS, k + 1 fingers)
    or ``"dense"`` (the slides' samples)."""
    real = C.exact_fc

    def broken(graph, elements, u, reference=False):
        fc, depth = real(graph, elements, u, reference)
        kind = "dense" if not reference else (
            "wide" if elements.shape[1] == graph.elements.fingers + 1 else "steps")
        if kind == which:
            fc = fc.copy()
            fc[index] = False
        return fc, depth

    monkeypatch.setattr(C, "exact_fc", broken)


@pytest.mark.parametrize("which,index,step", [("steps", 0, 0), ("steps", -1, None),
                                              ("wide", 0, None), ("dense", 3, None)])
def test_a_plan_failing_its_exact_check_is_kept_but_not_found(lgraph, monkeypatch, which,
                                                               index, step):
    g = lgraph
    start, goal = _witness(g, 0), _witness(g, g.n_nodes - 1)
    good = slide.plan(g, start, goal)
    assert good.found and good.verified and good.switches >= 1 and good.slides >= 1
    _failing(monkeypatch, which, index)
    r = slide.plan(g, start, goal)
    assert (r.found, r.verified) == (False, False)
    assert len(r.steps) == len(good.steps)  # the plan is kept for inspection
    actions = [s.action for s in good.steps]
    if step is None:  # the step the failing grasp belongs to
        if which == "steps":
            step = len(actions) - 1
        elif which == "wide":
            step = actions.index("switch")
        else:
            step = actions.index("slide")
    assert r.reason.startswith(f"step {step} ({actions[step]}): "), r.reason
    assert "fails the exact force-closure test" in r.reason


def test_plan_on_a_polyhedron():
    f = meshmod.planar_facets(trimesh.creation.icosphere(0))
    g = C.build_graph(C.facet_elements(f.normals, f.polygons))
    rng = np.random.default_rng(0)
    for _ in range(5):
        a, b = rng.choice(g.n_nodes, size=2, replace=False)
        start, goal = _witness(g, a), _witness(g, b)
        r = slide.plan(g, start, goal)
        _check_plan(g, r, start, goal)


def test_unplannable_queries_say_why(lgraph):
    g = lgraph
    start = _witness(g, 0)
    far = start + np.array([0.0, 0.0, 0.0]) + np.array([[0.3, 0.3, 0]] * 3)
    r = slide.plan(g, far, _witness(g, 1))
    assert not r.found and "from the object's boundary" in r.reason
    # three fingers bunched on one corner's edges are not force closure
    el = g.elements
    bad = np.array([el.vertices[0][0] + [0.1, 0], el.vertices[1][0] + [0, 0.1],
                    el.vertices[0][0] + [0.2, 0]])
    bad = np.c_[bad, np.zeros(3)]
    r = slide.plan(g, bad, _witness(g, 1))
    assert not r.found and "start grasp" in r.reason
    with pytest.raises(ValueError, match="3 points"):
        slide.plan(g, start[:2], start)
