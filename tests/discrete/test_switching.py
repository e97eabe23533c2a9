import itertools

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from regrasp.grasp import closure, contact
from regrasp.discrete import hinges, switching
from regrasp.geometry import shapes
from regrasp.kernels import enumerate as _enumerate


def brute_graph(points, normals, mu=0.5, **kw):
    """FC subsets by the reference LP, and the explicit adjacency matrix."""
    dim = points.shape[1]
    d = contact.fingers(dim)
    w = contact.primitive_wrenches(points, normals, mu=mu, **kw)
    subsets = np.array(list(itertools.combinations(range(len(points)), d)))
    fc, depth = closure.fc_reference_batch(w, subsets)
    grasps = subsets[fc]
    member = np.zeros((len(grasps), len(points)), np.int32)
    np.put_along_axis(member, grasps, 1, axis=1)
    adjacency = (member @ member.T) == d - 1
    return grasps, depth[fc], adjacency


CASES = [
    ("box", 3, 14, 0.5), ("box", 3, 16, 0.2), ("torus", 3, 14, 0.4),
    ("tetrahedron", 3, 13, 0.6), ("lshape", 2, 16, 0.3), ("square", 2, 14, 0.15),
    # cases with several components
    ("cube", 3, 16, 0.1), ("tetrahedron", 3, 16, 0.3), ("triangle", 2, 14, 0.1),
    ("hexagon", 2, 14, 0.1),
]


def sample(name, dim, n, seed=0):
    if dim == 3:
        return shapes.sample_shape(name, n, seed=seed)
    p, nn, _ = shapes.sample_polygon(shapes.polygon(name), n, seed=seed)
    return p, nn


@pytest.mark.parametrize("name,dim,n,mu", CASES)
def test_graph_matches_brute_force(name, dim, n, mu):
    p, nn = sample(name, dim, n, seed=1)
    graph = switching.SwitchingGraph.from_contacts(p, nn, mu=mu)
    grasps, depth, adj = brute_graph(p, nn, mu=mu)
    assert np.array_equal(graph.grasps, grasps)
    assert np.allclose(graph.score, depth, atol=1e-8)
    st = graph.stats()
    assert st["n_grasps"] == len(grasps)
    assert st["n_edges"] == adj.sum() // 2
    ncomp, labels = connected_components(csr_matrix(adj), directed=False)
    assert st["n_components"] == ncomp
    assert st["largest_component"] == np.bincount(labels).max()
    # same partition, component 0 the largest
    for c in range(ncomp):
        assert len(np.unique(graph.component[labels == c])) == 1
    sizes = np.bincount(graph.component)
    assert (np.diff(sizes) <= 0).all()
    deg = adj.sum(1)
    assert np.array_equal(graph.groups.degrees(), deg)
    assert st["degree_max"] == deg.max() and st["degree_min"] == deg.min()
    subsets = len(list(itertools.combinations(range(n), len(grasps[0]))))
    # exact tests plus subsets pruned by the force condition cover every subset
    assert st["fc_tests"] + st["pruned"] == subsets
    assert st["fc_tests"] >= st["n_grasps"]


def test_some_cases_have_several_components():
    for name, dim, n, mu in CASES[-4:]:
        p, nn = sample(name, dim, n, seed=1)
        graph = switching.SwitchingGraph.from_contacts(p, nn, mu=mu)
        assert graph.stats()["n_components"] > 1


def test_neighbours_are_the_adjacency():
    p, nn = sample("box", 3, 14, seed=2)
    graph = switching.SwitchingGraph.from_contacts(p, nn)
    _, _, adj = brute_graph(p, nn)
    for i in range(0, len(graph), max(1, len(graph) // 50)):
        nb, released = graph.groups.neighbours(i)
        assert sorted(nb.tolist()) == np.flatnonzero(adj[i]).tolist()
        for v, r in zip(nb, released):
            # the released finger is the one not in the neighbour
            assert graph.grasps[i][r] not in graph.grasps[v]


def test_serial_equals_parallel_and_small_blocks():
    p, nn = shapes.sample_shape("capsule", 22, seed=3)
    w = contact.primitive_wrenches(p, nn)
    a = switching.enumerate_grasps(w, 4, parallel=True)
    b = switching.enumerate_grasps(w, 4, parallel=False, block=37)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]


@pytest.mark.parametrize("seed", range(12))
def test_kept_separating_directions_reject_only_what_highs_rejects(seed):
    """The per-head cache of separating directions rejects subsets without an LP: on
    random contact sets every verdict is still the reference LP's."""
    rng = np.random.default_rng(seed)
    name, dim = [("box", 3), ("torus", 3), ("capsule", 3), ("lshape", 2)][seed % 4]
    n = 13 if dim == 3 else 16
    p, nn = sample(name, dim, n, seed=seed)
    p = p + rng.normal(scale=0.05, size=p.shape)  # off the closed forms
    mu = float(rng.uniform(0.2, 0.8))
    w = contact.primitive_wrenches(p, nn, mu=mu)
    d = contact.fingers(dim)
    grasps, depth, tests = switching.enumerate_grasps(w, d)
    ref, ref_depth, _ = brute_graph(p, nn, mu=mu)
    assert np.array_equal(grasps, ref)
    assert np.allclose(depth, ref_depth, atol=1e-8)
    g0, t0, tests0 = switching.enumerate_grasps(w, d, cache=0)
    assert np.array_equal(grasps, g0) and np.array_equal(depth, t0)
    assert len(grasps) <= tests <= tests0


@pytest.mark.parametrize("name,dim,n", [("box", 3, 40), ("capsule", 3, 36), ("lshape", 2, 90)])
def test_kept_directions_change_no_grasp_and_save_lps(name, dim, n):
    """Same grasps and bitwise the same depths with the cache as without (every LP the
    force condition leaves), and far fewer LPs."""
    p, nn = sample(name, dim, n, seed=4)
    w = contact.primitive_wrenches(p, nn, mu=0.5)
    d = contact.fingers(dim)
    a = switching.enumerate_grasps(w, d)
    b = switching.enumerate_grasps(w, d, cache=0)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert a[2] < 0.8 * b[2]


@pytest.mark.parametrize("name,dim,n,blocks", [("capsule", 3, 30, 1), ("capsule", 3, 30, 7),
                                               ("cube", 3, 28, 3), ("hexagon", 2, 60, 5)])
def test_streamed_hinge_counts_equal_the_hinge_groups(name, dim, n, blocks):
    """Components, edges, hinges and every degree statistic of the dense-hinge union-find,
    fed in blocks, equal those of the sorted hinge groups."""
    p, nn = sample(name, dim, n, seed=5)
    mu = 0.5 if name != "cube" else 0.1
    graph = switching.SwitchingGraph.from_contacts(p, nn, mu=mu)
    k = len(graph)
    hc = hinges.HingeCounts(n, graph.d, k)
    cuts = np.linspace(0, k, blocks + 1).astype(int)
    for a, b in zip(cuts[:-1], cuts[1:]):
        hc.add(graph.grasps[a:b])
    labels, sizes = hc.components()
    for a, b in zip(cuts[:-1], cuts[1:]):
        hc.degrees(graph.grasps[a:b])
    groups = hinges.HingeGroups(graph.grasps, n)
    ref_labels, ref_sizes = hinges.rank_roots(
        _enumerate.union_find_components(groups.members, groups.starts, k))
    assert np.array_equal(labels, ref_labels) and np.array_equal(sizes, ref_sizes)
    deg = groups.degrees()
    st = hc.stats()
    assert st["n_edges"] == groups.n_edges() and st["n_hinges"] == len(groups.sizes)
    assert st["n_components"] == len(ref_sizes) and st["largest_component"] == ref_sizes[0]
    assert (st["degree_min"], st["degree_max"]) == (deg.min(), deg.max())
    assert st["degree_median"] == float(np.median(deg))
    assert np.isclose(st["degree_mean"], deg.mean(), rtol=1e-12)
    assert graph.stats()["n_edges"] == groups.n_edges()


def test_streamed_hinge_counts_check_their_use():
    hc = hinges.HingeCounts(10, 4, 3)
    hc.add(np.array([[0, 1, 2, 3], [0, 1, 2, 4]]))
    with pytest.raises(ValueError, match="2 of 3 grasps"):
        hc.components()
    with pytest.raises(ValueError, match="more than the 3"):
        hc.add(np.array([[0, 1, 2, 5], [0, 1, 2, 6]]))


@pytest.mark.parametrize("name,mu", [("box", 0.5), ("capsule", 0.8), ("cube", 0.1)])
def test_fc_share_estimate_and_its_bound_cover_the_graph(name, mu):
    """The sampled share of FC subsets is within 4 standard errors of the exact share, and
    the memory bound built from it covers the graph's grasps."""
    from regrasp.pipeline import jobs

    p, nn = sample(name, 3, 24, seed=6)
    w = contact.primitive_wrenches(p, nn, mu=mu)
    share, m = switching.fc_share(w, 4)
    grasps, _, _ = switching.enumerate_grasps(w, 4)
    exact = len(grasps) / jobs.subsets(24)
    assert m == 400
    assert abs(share - exact) <= 4 * np.sqrt(max(exact * (1 - exact), 1e-4) / m)
    assert jobs.grasps_bound(jobs.subsets(24), share, m) >= len(grasps)
    assert switching.fc_share(w[:3], 4) == (0.0, 0)


def test_unrank_follows_enumeration_order():
    n = 9
    for d in (3, 4):
        hd, counts = switching.heads(n, d)
        keep = counts > 0
        hd, counts = hd[keep], counts[keep]
        offsets = np.concatenate([[0], np.cumsum(counts)])
        allsub = list(itertools.combinations(range(n), d))
        assert offsets[-1] == len(allsub)
        for pos in range(len(allsub)):
            assert tuple(switching._unrank(hd, offsets, n, pos)) == allsub[pos]


def test_index_lookup():
    p, nn = shapes.sample_shape("box", 14, seed=4)
    graph = switching.SwitchingGraph.from_contacts(p, nn)
    for i in (0, len(graph) // 2, len(graph) - 1):
        g = graph.grasps[i]
        assert graph.index(g[::-1]) == i
    fc_set = {tuple(g) for g in graph.grasps.tolist()}
    non = next(c for c in itertools.combinations(range(14), 4) if c not in fc_set)
    assert graph.index(non) == -1
    with pytest.raises(ValueError, match="out of|in \\["):
        graph.index([0, 1, 2, 14])
    with pytest.raises(ValueError, match="distinct"):
        graph.index([0, 1, 1, 2])


def test_too_few_contacts():
    p, nn = shapes.sample_shape("box", 3, seed=5)
    with pytest.raises(ValueError, match="needs 4 contacts"):
        switching.SwitchingGraph.from_contacts(p, nn)


def test_empty_graph_statistics():
    p, nn = shapes.sample_shape("box", 8, seed=6)
    graph = switching.SwitchingGraph.from_contacts(p, nn, mu=0.0)
    st = graph.stats()
    assert st["n_grasps"] == 0 and st["n_edges"] == 0 and st["n_components"] == 0
    assert st["largest_component"] == 0 and st["fc_tests"] + st["pruned"] == 70


def test_unsorted_input_is_sorted_with_components():
    p, nn = shapes.sample_shape("box", 14, seed=7)
    graph = switching.SwitchingGraph.from_contacts(p, nn)
    perm = np.random.default_rng(0).permutation(len(graph))
    again = switching.SwitchingGraph(graph.n_points, graph.grasps[perm], graph.score[perm],
                                     component=graph.component[perm])
    assert np.array_equal(again.grasps, graph.grasps)
    assert np.array_equal(again.component, graph.component)
    assert np.array_equal(again.score, graph.score)


def test_rows_gathered_in_small_chunks_join_in_order(monkeypatch):
    """The enumeration's FC rows, gathered in chunks of 7 rows, join to the same arrays."""
    p, nn = shapes.sample_shape("capsule", 22, seed=3)
    w = contact.primitive_wrenches(p, nn)
    ref = switching.enumerate_grasps(w, 4, block=101)
    monkeypatch.setattr(switching._Rows, "CHUNK", 7)
    got = switching.enumerate_grasps(w, 4, block=101)
    assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    assert got[2] == ref[2] and len(ref[0]) > 50
