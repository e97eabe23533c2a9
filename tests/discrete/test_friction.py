"""Critical friction per grasp and friction sweeps, against HiGHS and against rebuilt graphs."""

import numpy as np
import pytest

from regrasp.discrete import friction
from regrasp.grasp import closure, contact
from regrasp.geometry import shapes
from regrasp.discrete import switching

MU, EDGES, MARGIN = 0.5, 8, 0.01


def _contacts(name, count, seed):
    if name in ("lshape", "triangle", "square"):
        p, n, _ = shapes.sample_polygon(shapes.polygon(name), count, seed=seed)
        return p, n
    return shapes.sample_shape(name, count, seed=seed)


def _fc_highs(p, n, grasp, mu, center, radius):
    w = contact.primitive_wrenches(p, n, mu=mu, edges=EDGES, margin=MARGIN, center=center,
                                   radius=radius)
    return closure.fc_reference(contact.grasp_wrenches(w, grasp))


@pytest.mark.parametrize("name,count", [("ellipsoid", 24), ("box", 24), ("torus", 24),
                                        ("lshape", 30)])
def test_mu_min_is_the_critical_friction_by_highs(name, count):
    """At mu_min the grasp holds and at mu_min / (1 + REL) it does not (HiGHS), and an
    independent HiGHS bisection lands within 1e-4 of it."""
    p, n = _contacts(name, count, seed=5)
    g = switching.SwitchingGraph.from_contacts(p, n, mu=MU, cone_edges=EDGES, margin=MARGIN)
    center, radius = contact.frame(contact.check_contacts(p, n)[0])
    m = friction.mu_min(p, n, g.grasps, MU, EDGES, MARGIN, sweep=[0.2, 0.35])
    assert len(m) == len(g.grasps) > 100
    assert (m >= 0).all() and (m <= MU).all()
    rng = np.random.default_rng(1)
    band = 0
    floor = MU * friction.FLOOR
    zero = 0
    for i in rng.choice(len(g.grasps), 60, replace=False):
        if m[i] == 0:  # force closure down to the floor
            assert _fc_highs(p, n, g.grasps[i], floor * 1.001, center, radius)[0]
            zero += 1
            continue
        fc_at, d_at = _fc_highs(p, n, g.grasps[i], m[i], center, radius)
        fc_below, d_below = _fc_highs(p, n, g.grasps[i], m[i] / (1 + friction.REL), center,
                                      radius)
        if not (fc_at and not fc_below):
            # only where HiGHS and the kernel may differ: depth within the agreement band
            assert min(abs(d_at), abs(d_below)) < 1e-7, (i, d_at, d_below)
            band += 1
        lo, hi = MU * friction.FLOOR, MU
        while hi > lo * (1 + 1e-6):
            mid = np.sqrt(lo * hi)
            if _fc_highs(p, n, g.grasps[i], mid, center, radius)[0]:
                hi = mid
            else:
                lo = mid
        assert m[i] == pytest.approx(hi, rel=1e-4)
    assert band <= 3
    # in 2D, pinches between parallel faces hold at any positive friction
    assert (zero > 0) == (name == "lshape"), zero


def test_the_sweep_levels_give_the_graph_rebuilt_at_that_friction():
    """For every level: the grasps with mu_min <= level are exactly those of a graph
    enumerated at that level, and the sweep's counts are that graph's statistics."""
    p, n = _contacts("ellipsoid", 26, seed=8)
    g = switching.SwitchingGraph.from_contacts(p, n, mu=MU, cone_edges=EDGES, margin=MARGIN)
    sweep = [0.1, 0.25, 0.3, 0.45]
    m = friction.mu_min(p, n, g.grasps, MU, EDGES, MARGIN, sweep=sweep)
    levels = friction.levels(sweep, MU)
    assert levels == [0.1, 0.25, 0.3, 0.45, 0.5]
    table = friction.sweep(g.n_points, 4, lambda: iter([(g.grasps, m)]), levels)
    assert table["mu"] == levels
    for row, s in enumerate(levels):
        ref = switching.SwitchingGraph.from_contacts(p, n, mu=s, cone_edges=EDGES,
                                                     margin=MARGIN)
        assert np.array_equal(g.grasps[m <= s], ref.grasps), s
        st = ref.stats()
        for key in ("n_grasps", "n_edges", "n_components", "largest_component"):
            assert table[key][row] == st[key], (s, key)
    assert table["n_grasps"][0] < table["n_grasps"][-1] == len(g.grasps)


def test_the_sweep_reads_a_graph_in_blocks():
    """Blocks (a sharded graph's shards) give the table of one block."""
    p, n = _contacts("box", 22, seed=2)
    g = switching.SwitchingGraph.from_contacts(p, n, mu=MU, cone_edges=EDGES, margin=MARGIN)
    m = friction.mu_min(p, n, g.grasps, MU, EDGES, MARGIN)
    levels = [0.2, 0.3, 0.5]
    one = friction.sweep(g.n_points, 4, lambda: iter([(g.grasps, m)]), levels)
    cuts = [0, 7, len(g.grasps) // 2, len(g.grasps)]
    blocks = lambda: ((g.grasps[a:b], m[a:b]) for a, b in zip(cuts, cuts[1:]))  # noqa: E731
    assert friction.sweep(g.n_points, 4, blocks, levels) == one


def test_per_contact_friction_gives_the_same_wrenches_bit_for_bit():
    p, n = _contacts("torus", 40, seed=3)
    rows = np.array([3, 3, 17, 0, 39, 21])
    for mu in (0.0, 0.137, 0.5, 1.3):
        whole = contact.primitive_wrenches(p, n, mu=mu, edges=EDGES, margin=MARGIN,
                                           center=np.zeros(3), radius=1.7)
        some = contact.primitive_wrenches(p[rows], n[rows], mu=np.full(len(rows), mu),
                                          edges=EDGES, margin=MARGIN, center=np.zeros(3),
                                          radius=1.7)
        assert np.array_equal(whole[rows], some)
    with pytest.raises(ValueError, match="one per normal"):
        contact.cone_edges(n, mu=np.ones(3))
    with pytest.raises(ValueError, match="one per normal"):
        contact.cone_edges(n[:2], mu=np.array([0.1, np.nan]))


def test_the_compiled_search_brackets_what_the_highs_search_brackets():
    """The kernel's brackets (secant predictions and bisection) against
    :func:`friction._exact_search` (HiGHS bisection) from the same start brackets: each is
    at most REL wide, HiGHS finds the grasp force closure at its top and not at its
    bottom, and the two tops agree to 2 REL. The predictions take fewer tests than
    bisection would."""
    p, n = _contacts("ellipsoid", 20, seed=11)
    g = switching.SwitchingGraph.from_contacts(p, n, mu=MU, cone_edges=EDGES, margin=MARGIN)
    P, N = contact.check_contacts(p, n)
    center, radius = contact.frame(P)
    grasps = g.grasps[:: max(1, len(g.grasps) // 150)].astype(np.int64)
    lo, hi = np.full(len(grasps), MU * friction.FLOOR), np.full(len(grasps), MU)
    A, B = friction._affine(P, N, EDGES, center, radius)
    counts = {}
    bottom, got = friction._search(A, B, grasps, lo, hi, MARGIN, counts)
    scale = 1 - MARGIN
    for i, gr in enumerate(grasps):
        assert lo[i] <= bottom[i] < got[i] <= hi[i]
        assert got[i] <= bottom[i] * (1 + friction.REL)
        for mu, want in ((got[i], True), (bottom[i], False)):
            w = (A[gr] + mu * scale * B[gr]).reshape(-1, A.shape[-1])
            assert closure.fc_reference(w)[0] == want, (i, mu)
        _, exact = friction._exact_search(A[gr], B[gr], lo[i], hi[i], scale)
        assert got[i] == pytest.approx(exact, rel=2 * friction.REL)
    bisection = np.ceil(np.log2(np.log(1 / friction.FLOOR) / np.log1p(friction.REL)))
    assert counts["searched"] == len(grasps) and counts["highs"] == 0
    assert counts["kernel_tests"] < 0.9 * bisection * len(grasps), counts


def test_force_closure_is_monotone_in_friction():
    p, n = _contacts("capsule", 18, seed=4)
    graphs = [switching.SwitchingGraph.from_contacts(p, n, mu=mu, cone_edges=EDGES,
                                                     margin=MARGIN) for mu in (0.2, 0.3, 0.5)]
    keys = [set(map(tuple, gr.grasps.tolist())) for gr in graphs]
    assert keys[0] <= keys[1] <= keys[2] and len(keys[0]) < len(keys[2])
