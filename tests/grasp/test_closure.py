import itertools
from pathlib import Path

import numpy as np
import pytest

from regrasp.grasp import closure, contact
from regrasp import constants
from regrasp.geometry import shapes


def fc_contacts(points, normals, grasps, mu=constants.MU, cone_edges=constants.CONE_EDGES,
                margin=constants.MARGIN, center=None, radius=None, parallel=True):
    """:func:`fc_batch` from contact points and normals.

    Parameters
    ----------
    points : (n, dim) float
    normals : (n, dim) float
        Inward normals.
    grasps : (k, d) int

    Returns
    -------
    fc : (k,) bool
    depth : (k,) float64
    """
    w = contact.primitive_wrenches(points, normals, mu=mu, edges=cone_edges, margin=margin,
                                   center=center, radius=radius)
    return closure.fc_batch(w, grasps, parallel=parallel)


def _agree(fast_fc, fast_depth, ref_fc, ref_depth):
    """Fast verdicts match the reference outside the tolerance band."""
    ref_depth = np.asarray(ref_depth)
    clear = np.abs(np.nan_to_num(ref_depth, neginf=-1.0)) > constants.AGREEMENT_BAND
    assert np.array_equal(fast_fc[clear], ref_fc[clear]), \
        np.flatnonzero(clear & (fast_fc != ref_fc))[:10]
    # never claim force closure where the exact test says no
    assert not (fast_fc & ~ref_fc & clear).any()
    both = fast_fc & ref_fc
    assert np.allclose(fast_depth[both], ref_depth[both], atol=1e-8, rtol=1e-7)
    assert (fast_depth[~fast_fc] == 0).all()


def tetrahedron_face_centres(mu=0.5):
    m = shapes.regular_tetrahedron()
    centres = m.triangles_center
    normals = -m.face_normals
    return centres, normals


def test_tetrahedron_face_centres_is_force_closure_with_closed_form_depth():
    p, n = tetrahedron_face_centres()
    w = contact.primitive_wrenches(p, n, mu=0.5, margin=0.0, center=np.zeros(3))
    fc, depth = closure.fc_reference(contact.grasp_wrenches(w, [0, 1, 2, 3]))
    assert fc
    # the 32 wrenches are centred at the origin, so t* = 1 / N
    assert depth == pytest.approx(1 / 32, abs=1e-9)
    ffc, fdepth = closure.fc_batch(w, np.array([[0, 1, 2, 3]]))
    assert ffc[0] and fdepth[0] == pytest.approx(1 / 32, abs=1e-12)


def test_disc_three_contacts_closed_form_depth_and_epsilon():
    a = 2 * np.pi * np.arange(3) / 3
    p = np.column_stack([np.cos(a), np.sin(a)])
    w = contact.primitive_wrenches(p, -p, mu=0.2, margin=0.0, center=np.zeros(2), radius=1.0)
    ws = contact.grasp_wrenches(w, [0, 1, 2])
    fc, depth = closure.fc_reference(ws)
    assert fc and depth == pytest.approx(1 / 6, abs=1e-9)
    # the hull is a twisted prism of half-height mu: epsilon = mu (side facets are farther)
    assert closure.ferrari_canny(ws) == pytest.approx(0.2, abs=1e-9)
    ffc, fdepth = closure.fc_batch(w, np.array([[0, 1, 2]]))
    assert ffc[0] and fdepth[0] == pytest.approx(1 / 6, abs=1e-12)


@pytest.mark.parametrize("dim", [2, 3, 6])
def test_ferrari_canny_closed_forms(dim):
    eye = np.eye(dim)
    cross = np.vstack([eye, -eye])  # cross-polytope: inradius 1 / sqrt(dim)
    assert closure.ferrari_canny(cross) == pytest.approx(1 / np.sqrt(dim), abs=1e-9)
    cube = np.array(list(itertools.product([-1.0, 1.0], repeat=dim)))
    assert closure.ferrari_canny(cube) == pytest.approx(1.0, abs=1e-9)
    assert closure.ferrari_canny(cube + 5.0) == 0.0  # origin outside


def test_regular_simplex_inradius():
    # regular simplex centred at the origin with circumradius R: inradius R / dim
    dim = 6
    v = np.eye(dim + 1) - 1.0 / (dim + 1)
    basis = np.linalg.svd(v)[2][:dim]
    pts = v @ basis.T
    R = np.linalg.norm(pts, axis=1)[0]
    assert closure.ferrari_canny(pts) == pytest.approx(R / dim, rel=1e-9)


def test_frictionless_four_contacts_are_never_fc():
    for name in ("box", "sphere", "torus"):
        p, n = shapes.sample_shape(name, 30, seed=3)
        w = contact.primitive_wrenches(p, n, mu=0.0)
        g = shapes.random_grasps(30, 4, 300, seed=4)
        fc, _ = closure.fc_batch(w, g)
        rfc, _ = closure.fc_reference_batch(w, g[:60])
        assert not fc.any() and not rfc.any()


def test_contacts_on_one_face_are_never_fc():
    rng = np.random.default_rng(5)
    p = np.column_stack([rng.random((20, 2)), np.zeros(20)])
    n = np.tile([0.0, 0.0, 1.0], (20, 1))
    w = contact.primitive_wrenches(p, n, mu=0.8, center=np.array([0.5, 0.5, -0.5]))
    g = shapes.random_grasps(20, 4, 500, seed=6)
    fc, _ = closure.fc_batch(w, g)
    assert not fc.any()
    assert not closure.fc_reference(contact.grasp_wrenches(w, g[0]))[0]


def test_collinear_contacts_are_never_fc():
    # four contacts on the axis line of an object: torque about the line is unresisted
    p = np.column_stack([np.linspace(-1, 1, 4), np.zeros(4), np.zeros(4)])
    n = np.array([[0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    w = contact.primitive_wrenches(p, n, mu=1.0, center=np.zeros(3), radius=1.0)
    assert not closure.fc_batch(w, np.array([[0, 1, 2, 3]]))[0][0]
    assert not closure.fc_reference(contact.grasp_wrenches(w, [0, 1, 2, 3]))[0]


def test_coplanar_contacts_can_be_fc():
    # Four contacts on the equator of a sphere are coplanar yet force closure
    # with friction: friction resists out-of-plane forces and torques.
    a = np.pi / 2 * np.arange(4) + 0.1
    p = np.column_stack([np.cos(a), np.sin(a), np.zeros(4)])
    w = contact.primitive_wrenches(p, -p, mu=0.5, center=np.zeros(3))
    assert closure.fc_reference(contact.grasp_wrenches(w, [0, 1, 2, 3]))[0]
    assert closure.fc_batch(w, np.array([[0, 1, 2, 3]]))[0][0]


def test_rank_deficient_grasp_is_rejected():
    # 2D wrenches embedded in 3D: the LP alone can be positive, the rank check refuses
    w2 = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])
    depth = closure.lp_depth(w2)
    assert depth > 0
    assert closure.wrench_rank(w2) == 2
    assert not closure.fc_reference(w2)[0]
    fc, _ = closure.fc_batch(w2.reshape(4, 1, 3), np.array([[0, 1, 2, 3]]))
    assert not fc[0]


def _random_rigid(rng, dim):
    q, _ = np.linalg.qr(rng.normal(size=(dim, dim)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q, rng.normal(size=dim) * 3, float(rng.uniform(0.1, 10))


def _cube_rotation(rng):
    """A random rotation of the cube group (signed axis permutation, det +1)."""
    while True:
        q = np.eye(3)[rng.permutation(3)] * rng.choice([-1.0, 1.0], size=3)[:, None]
        if np.linalg.det(q) > 0:
            return q


@pytest.mark.parametrize("name", ["box", "cylinder", "ellipsoid"])
def test_invariance_under_rigid_motion_and_scale(name):
    # The inscribed pyramid is oriented by a tangent basis built from the
    # coordinate axes, so verdicts are exactly invariant under translations,
    # scaling and the rotations that map axes to axes (with an even number of
    # edges); a general rotation turns every pyramid about its normal.
    rng = np.random.default_rng(7)
    p, n = shapes.sample_shape(name, 25, seed=8)
    R0 = _random_rigid(rng, 3)[0]  # a generic pose to start from
    p, n = p @ R0.T, n @ R0.T
    g = shapes.random_grasps(25, 4, 2000, seed=9)
    fc0, d0 = fc_contacts(p, n, g)
    assert fc0.any() and not fc0.all()
    for _ in range(3):
        R = _cube_rotation(rng)
        t = rng.normal(size=3) * 3
        s = float(rng.uniform(0.1, 10))
        fc1, d1 = fc_contacts(s * p @ R.T + t, n @ R.T, g)
        assert np.array_equal(fc0, fc1)
        assert np.allclose(d0, d1, atol=1e-9)


# slow: over 10 s (fast suite under 3 minutes); CI runs it
@pytest.mark.slow
def test_general_rotation_changes_only_the_pyramid_orientation():
    # with many cone edges the pyramid's orientation hardly matters: verdicts
    # of grasps clear of the boundary survive any rotation
    rng = np.random.default_rng(21)
    p, n = shapes.sample_shape("box", 25, seed=22)
    g = shapes.random_grasps(25, 4, 1000, seed=23)
    fc0, d0 = fc_contacts(p, n, g, cone_edges=64)
    R, t, s = _random_rigid(rng, 3)
    fc1, d1 = fc_contacts(s * p @ R.T + t, n @ R.T, g, cone_edges=64)
    clear = np.maximum(d0, d1) > 1e-3
    assert clear.sum() > 100
    assert np.array_equal(fc0[clear], fc1[clear])


def test_invariance_2d():
    rng = np.random.default_rng(10)
    p, n, _ = shapes.sample_polygon(shapes.polygon("lshape"), 20, seed=11)
    g = shapes.random_grasps(20, 3, 1000, seed=12)
    fc0, d0 = fc_contacts(p, n, g)
    R, t, s = _random_rigid(rng, 2)
    fc1, d1 = fc_contacts(s * p @ R.T + t, n @ R.T, g)
    assert fc0.any() and not fc0.all()
    assert np.array_equal(fc0, fc1)
    assert np.allclose(d0, d1, atol=1e-9)


@pytest.mark.parametrize("name", ["box", "sphere", "torus", "tetrahedron", "capsule"])
def test_kernel_agrees_with_reference(name):
    p, n = shapes.sample_shape(name, 40, seed=13)
    w = contact.primitive_wrenches(p, n)
    g = shapes.random_grasps(40, 4, 600, seed=14)
    fc, depth = closure.fc_batch(w, g)
    rfc, rdepth = closure.fc_reference_batch(w, g)
    _agree(fc, depth, rfc, rdepth)


def test_kernel_agrees_with_reference_2d():
    for name in shapes.POLYGONS:
        p, n, _ = shapes.sample_polygon(shapes.polygon(name), 30, seed=15)
        w = contact.primitive_wrenches(p, n, mu=0.3)
        g = shapes.random_grasps(30, 3, 300, seed=16)
        fc, depth = closure.fc_batch(w, g)
        rfc, rdepth = closure.fc_reference_batch(w, g)
        _agree(fc, depth, rfc, rdepth)


def test_kernel_serial_equals_parallel():
    p, n = shapes.sample_shape("capsule", 40, seed=17)
    w = contact.primitive_wrenches(p, n)
    g = shapes.random_grasps(40, 4, 5000, seed=18)
    a = closure.fc_batch(w, g, parallel=True)
    b = closure.fc_batch(w, g, parallel=False)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_qhull_agrees_on_clear_cases():
    p, n = shapes.sample_shape("box", 30, seed=19)
    w = contact.primitive_wrenches(p, n)
    g = shapes.random_grasps(30, 4, 100, seed=20)
    fc, depth = closure.fc_batch(w, g)
    q = np.array([closure.fc_qhull(contact.grasp_wrenches(w, x)) for x in g])
    assert np.array_equal(fc, q)


def test_fc_batch_rejects_bad_grasps():
    w = np.zeros((5, 8, 6))
    with pytest.raises(ValueError, match="in \\[0, 5\\)"):
        closure.fc_batch(w, np.array([[0, 1, 2, 5]]))
    with pytest.raises(ValueError, match="integer"):
        closure.fc_batch(w, np.array([[0.0, 1, 2, 3]]))


#: Random grasps screened per shape, and how many of them go to HiGHS: those nearest the
#: decision boundary, and a share of all the others.
SCREENED, NEAR, OTHERS = 30_000, 1_500, 300


@pytest.mark.slow
def test_kernel_agrees_with_reference_near_the_decision_boundary():
    """The acceptance check (docs/design.md §5): kernel and HiGHS agree outside the
    tolerance band, on the grasps where disagreements live. Of 30,000 seeded random grasps
    of each of 7 shapes, the kernel picks those whose verdict flips between 0.8 and 1.25
    times the friction (force closure at 1.25 mu, not at 0.8 mu: the boundary passes
    within 25 % of their friction), 1,500 of them, and 300 of the rest; HiGHS decides
    those 12,600. Both verdicts are well represented, and they are the kernel's own (the
    LP ran, not only the pruning, and HiGHS settled at most one grasp in a thousand)."""
    from regrasp.kernels import closure as kernel

    selected = compared = fc_clear = not_fc_clear = pruned = undecided = near_total = 0
    cases = [("box", 0.5, 8), ("sphere", 0.5, 8), ("torus", 0.4, 8), ("cylinder", 0.7, 6),
             ("ellipsoid", 0.3, 8), ("tetrahedron", 0.5, 8), ("capsule", 0.5, 4)]
    rng = np.random.default_rng(0)
    for i, (name, mu, edges) in enumerate(cases):
        p, n = shapes.sample_shape(name, 60, seed=100 + i)
        g = shapes.random_grasps(60, 4, SCREENED, seed=200 + i)
        low, high = (closure.fc_batch(contact.primitive_wrenches(p, n, mu=f * mu, edges=edges),
                                      g)[0] for f in (0.8, 1.25))
        assert not (low & ~high).any()  # more friction never loses force closure
        near = np.flatnonzero(high & ~low)
        near_total += len(near)
        rest = np.flatnonzero(~(high & ~low))
        pick = np.r_[rng.choice(near, min(NEAR, len(near)), replace=False),
                     rng.choice(rest, OTHERS, replace=False)]
        g = g[np.sort(pick)]
        selected += len(g)
        w = contact.primitive_wrenches(p, n, mu=mu, edges=edges)
        fc, depth = closure.fc_batch(w, g)
        rfc, rdepth = closure.fc_reference_batch(w, g)
        _agree(fc, depth, rfc, rdepth)
        clear = np.abs(np.nan_to_num(rdepth, neginf=-1.0)) > constants.AGREEMENT_BAND
        compared += int(clear.sum())
        fc_clear += int((clear & rfc).sum())
        not_fc_clear += int((clear & ~rfc).sum())
        # the kernel's own statuses: what fc_batch did not hand to HiGHS
        status = np.empty(len(g), dtype=np.int8)
        kernel.fc_batch_kernel(w, g, status, np.empty(len(g)), constants.DEPTH_TOL)
        pruned += int((status == 2).sum())
        undecided += int((status < 0).sum())
    # the screen found the boundary on every shape
    assert near_total >= len(cases) * NEAR
    assert compared >= 0.95 * selected
    assert fc_clear >= 0.2 * compared and not_fc_clear >= 0.2 * compared
    assert pruned < 0.5 * not_fc_clear
    assert undecided <= 0.001 * selected


def test_depth_lp_solved_when_highs_without_presolve_gives_up():
    """A slide sample of the YCB bowl whose depth LP HiGHS 1.16 left "Unknown" without
    presolve (it stopped bench_slides.py): lp_depth solves it again with presolve, restores
    the option, and agrees with the compiled kernel."""
    import highspy

    w = np.load(Path(__file__).resolve().parents[1] / "data" / "highs_unknown_without_presolve.npy")
    h = closure._LP.highs()
    assert h.getOptionValue("presolve")[1] == "off"
    fc, depth = closure.fc_reference(w)
    assert h.getOptionValue("presolve")[1] == "off"  # restored
    assert fc and depth > 0.01
    lp_fc, lp_depth = closure.fc_few(w.reshape(4, 8, 6), np.arange(4)[None])
    assert lp_fc[0] and lp_depth[0] == pytest.approx(depth, rel=1e-7)
    assert highspy.HighsModelStatus.kOptimal == h.getModelStatus()


def test_warm_started_runs_agree_with_the_reference():
    """``fc_status(runs=True)`` (each grasp from the basis of the one before with the same
    first three contacts: a slide's states) against HiGHS on runs of random grasps whose
    fourth contact walks along a random polyline on the shape."""
    cases = [("sphere", 0.5, 8), ("box", 0.5, 8), ("torus", 0.4, 8), ("ellipsoid", 0.3, 8)]
    rng = np.random.default_rng(7)
    compared = fc_seen = warm_only = 0
    for i, (name, mu, edges) in enumerate(cases):
        p, n = shapes.sample_shape(name, 400, seed=300 + i)
        w = contact.primitive_wrenches(p, n, mu=mu, edges=edges)
        rows = []
        for _ in range(60):
            hinge = rng.choice(400, 3, replace=False)
            start = int(rng.integers(400))
            # a walk: each next contact among the 8 nearest of the last one
            walk = [start]
            for _ in range(24):
                d = np.linalg.norm(p - p[walk[-1]], axis=1)
                walk.append(int(rng.choice(np.argsort(d)[1:9])))
            walk = [c for c in walk if c not in hinge]
            rows += [[*hinge, c] for c in walk]
        rows = np.array(rows)
        warm = closure.fc_status(w, rows, runs=True)
        cold = closure.fc_status(w, rows)
        ref, depth = closure.fc_reference_batch(w, rows)
        clear = np.abs(np.nan_to_num(depth, neginf=-1.0)) > constants.AGREEMENT_BAND
        assert not ((warm == 1) & ~ref).any()  # never FC where HiGHS says not
        decided = clear & (warm >= 0)
        assert ((warm[decided] == 1) == ref[decided]).all()
        # where both kernels decide, they agree
        both = (warm >= 0) & (cold >= 0)
        assert ((warm[both] == 1) == (cold[both] == 1)).all()
        compared += int(decided.sum())
        fc_seen += int((decided & ref).sum())
        warm_only += int(((warm >= 0) & (cold < 0)).sum())
    assert compared > 4000 and 0.1 * compared < fc_seen < 0.9 * compared


def test_warm_started_highs_gives_the_cold_optimum():
    """lp_depth(start=WarmStart()) on walks of random grasps (a slide's samples), with
    infeasible LPs, 2D grasps and a size change mid-sequence: the same depth and verdict
    as a cold solve at every LP, and the same coefficients' guarantees."""
    rng = np.random.default_rng(5)
    n_lp = fc_seen = infeasible = warm = 0
    for i, (name, dim, mu) in enumerate([("sphere", 3, 0.5), ("box", 3, 0.3),
                                         ("torus", 3, 0.2), ("lshape", 2, 0.4)]):
        if dim == 3:
            p, n = shapes.sample_shape(name, 300, seed=40 + i)
        else:
            p, n, _ = shapes.sample_polygon(shapes.polygon(name), 300, seed=40 + i)
        w = contact.primitive_wrenches(p, n, mu=mu, edges=8 if dim == 3 else 2)
        d = 4 if dim == 3 else 3
        start = closure.WarmStart()
        for _ in range(40):
            hinge = list(rng.choice(300, d - 1, replace=False))
            walk = [int(rng.integers(300))]
            for _ in range(12):
                dist = np.linalg.norm(p - p[walk[-1]], axis=1)
                walk.append(int(rng.choice(np.argsort(dist)[1:7])))
            for c in walk:
                if c in hinge:
                    continue
                W = contact.grasp_wrenches(w, hinge + [c])
                if rng.random() < 0.05:  # now and then another size: the start is not used
                    W = W[:-1]
                warm += start.shape == W.shape
                t_warm, a_warm = closure.lp_depth(W, solution=True, start=start)
                t_cold = closure.lp_depth(W)
                n_lp += 1
                if np.isinf(t_cold):
                    infeasible += 1
                    assert t_warm == t_cold and a_warm is None
                    continue
                assert t_warm == pytest.approx(t_cold, abs=1e-9)
                assert (t_warm > constants.DEPTH_TOL) == (t_cold > constants.DEPTH_TOL)
                assert np.abs(W.T @ a_warm).max() < 1e-8 and a_warm.sum() == pytest.approx(1)
                assert a_warm.min() >= t_warm - 1e-9
                fc_seen += t_cold > constants.DEPTH_TOL
    assert n_lp > 1500 and 0.1 * n_lp < fc_seen < 0.9 * n_lp and infeasible > 0
    assert warm > 0.5 * n_lp  # most LPs started from the last one's basis


def test_kernel_coefficients_are_an_equilibrium_at_the_highs_depth():
    """closure.depth_coefficients: the kernel's dual solution turned into coefficients,
    sum a_j w_j = 0, sum a = 1, every a_j >= t*, with t* HiGHS's; None where not FC."""
    rng = np.random.default_rng(11)
    checked = rejected = 0
    for name, mu in (("sphere", 0.5), ("box", 0.4), ("ellipsoid", 0.3)):
        p, n = shapes.sample_shape(name, 60, seed=5)
        w = contact.primitive_wrenches(p, n, mu=mu, edges=8)
        for _ in range(150):
            g = rng.choice(60, 4, replace=False)
            t, a = closure.depth_coefficients(w[g])
            W = contact.grasp_wrenches(w, g)
            fc, depth = closure.fc_reference(W)
            if t is None:
                rejected += 1
                # never None where HiGHS finds the grasp clearly FC
                assert not (fc and depth > constants.AGREEMENT_BAND)
                continue
            checked += 1
            assert fc and abs(t - depth) <= 1e-9
            assert np.abs(W.T @ a).max() <= 1e-9 and abs(a.sum() - 1.0) <= 1e-9
            assert a.min() >= t - 1e-12
    assert checked > 100 and rejected > 50


def test_the_exact_test_prints_no_solver_banner():
    """HiGHS's constructor prints a banner to the C standard output whatever its options;
    a process that runs the exact test writes only its own lines."""
    import subprocess
    import sys

    code = ("from regrasp.grasp import closure, contact; from regrasp.geometry import shapes\n"
            "p, n = shapes.sample_shape('box', 12, seed=1)\n"
            "w = contact.primitive_wrenches(p, n)\n"
            "print('fc', closure.fc_reference(contact.grasp_wrenches(w, [0, 3, 6, 9]))[0])\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert res.stdout == "fc True\n", res.stdout
    assert "HiGHS" not in res.stderr, res.stderr
