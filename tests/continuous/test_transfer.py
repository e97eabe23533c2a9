"""regrasp.continuous.transfer: facet plans checked on the real surface."""

import numpy as np
import trimesh

from regrasp.grasp import closure, contact
from regrasp.continuous import transfer
from regrasp.continuous.plans import SLIDE_SAMPLES


def test_a_plan_holds_its_steps_and_the_samples_of_its_slides():
    a, b, c = np.zeros((4, 3)), np.ones((4, 3)), np.full((4, 3), 2.0)
    got = transfer.plan_grasps([("start", a), ("slide", b), ("switch", c)])
    assert len(got) == 1 + SLIDE_SAMPLES + 1 + 1
    assert np.array_equal(got[0], a) and np.array_equal(got[-2], b)
    ts = [g[0, 0] for g in got[1:1 + SLIDE_SAMPLES]]
    assert np.all(np.diff(ts) > 0) and 0 < ts[0] and ts[-1] < 1  # strictly inside


def test_the_landing_is_the_closest_point_over_every_face():
    """to_surface against a brute-force closest point over every face, on points near a
    dome's flat base and its rim (where trimesh's own closest_point took a farther face)."""
    s = trimesh.creation.icosphere(subdivisions=3)
    v = s.vertices * [1.0, 0.8, 0.7]
    v[:, 2] = np.maximum(v[:, 2], -0.3)
    dome = trimesh.Trimesh(v, s.faces, process=True)
    rng = np.random.default_rng(0)
    pts = dome.sample(400, seed=1) + rng.normal(scale=3e-4, size=(400, 3))
    _, _, dist, _ = transfer.to_surface(dome.vertices, dome.faces, pts)
    T = dome.triangles
    best = np.array([np.linalg.norm(trimesh.triangles.closest_point(
        T, np.repeat(p[None], len(T), 0)) - p, axis=1).min() for p in pts])
    assert np.allclose(dist, best, rtol=0, atol=1e-12)


def test_points_move_to_the_closest_face_with_its_inward_normal():
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    pts = np.array([[1.3, 0.2, -0.1], [0.1, -0.4, 0.9], [-2.0, 0.0, 0.0]])
    closest, normals, dist, _ = transfer.to_surface(box.vertices, box.faces, pts)
    assert np.allclose(closest, [[1, 0.2, -0.1], [0.1, -0.4, 1], [-1, 0, 0]])
    assert np.allclose(normals, [[-1, 0, 0], [0, 0, -1], [1, 0, 0]])
    assert np.allclose(dist, [0.3, 0.1, 1.0])


def test_transfer_agrees_with_highs_on_the_moved_grasps():
    """Random 4-finger grasps near a sphere's surface: transfer's verdict and depth are
    those of HiGHS on the grasps moved by hand."""
    sphere = trimesh.creation.icosphere(subdivisions=3)
    rng = np.random.default_rng(3)
    plans = []
    for i in range(12):
        x = rng.normal(size=(4, 3))
        if i % 2:  # four fingers on one cap: not force closure
            x = x * 0.2 + [0, 0, 1]
        x *= (1 + 0.05 * rng.normal(size=(4, 1))) / np.linalg.norm(x, axis=1, keepdims=True)
        plans.append([("start", x)])
    ok, depth, moved = transfer.transfer(sphere.vertices, sphere.faces, plans, 0.5, 8, 0.01,
                                         np.zeros(3), 1.0)
    for (_, x), o, d in zip((p[0] for p in plans), ok, depth):
        # the closest point over every face (not trimesh.proximity.closest_point, whose
        # absolute tie rule can keep a farther face)
        T = sphere.triangles
        close = np.array([trimesh.triangles.closest_point(T, np.repeat(q[None], len(T), 0))
                          for q in x])
        dist = np.linalg.norm(close - x[:, None], axis=2)
        # a tie (an edge or a corner): the face facing the point most
        facing = np.einsum("fd,pfd->pf", sphere.face_normals, x[:, None] - close)
        tie = dist <= dist.min(axis=1, keepdims=True) * (1 + 1e-9) + 1e-15
        tri = np.argmax(np.where(tie, facing, -np.inf), axis=1)
        c = close[np.arange(4), tri]
        tri_v = sphere.vertices[sphere.faces[tri]]
        n = -np.cross(tri_v[:, 1] - tri_v[:, 0], tri_v[:, 2] - tri_v[:, 0])
        w = contact.primitive_wrenches(c, n, mu=0.5, edges=8, margin=0.01,
                                       center=np.zeros(3), radius=1.0)
        fc, ref = closure.fc_reference(contact.grasp_wrenches(w, np.arange(4)))
        assert o == fc and np.isclose(d, ref, atol=1e-9)
    assert ok.any() and (~ok).any()  # both verdicts occur
    assert np.all(moved < 0.2)


def test_a_finger_stays_on_its_side_of_a_thin_plate():
    """On a plate 1 % thick, a finger of the top facet that sits nearer the bottom face
    (as on a coarse model a little off) lands on the top face, where it touches from;
    without its facet's normal it would land on the bottom face, as near."""
    plate = trimesh.creation.box(extents=(1.0, 1.0, 0.01))  # z in [-0.005, 0.005]
    pts = np.array([[0.1, 0.2, -0.002], [0.3, -0.1, 0.003]])
    facing = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])  # top facet, bottom facet
    closest, normals, dist, _ = transfer.to_surface(plate.vertices, plate.faces, pts, facing)
    assert np.allclose(closest, [[0.1, 0.2, 0.005], [0.3, -0.1, -0.005]])
    assert np.allclose(normals, facing)
    assert np.allclose(dist, [0.007, 0.008])
    plain, plain_n, _, _ = transfer.to_surface(plate.vertices, plate.faces, pts)
    assert np.allclose(plain[:, 2], [-0.005, 0.005]) and np.allclose(plain_n, -facing)


def test_plan_normals_go_with_every_grasp_a_plan_holds():
    a, b = np.zeros((4, 3)), np.ones((4, 3))
    na, nb = np.full((4, 3), 0.5), np.full((4, 3), -0.5)
    got = transfer.plan_grasps([("start", a, na), ("slide", b, nb)])
    assert len(got) == SLIDE_SAMPLES + 2
    assert all(isinstance(g, tuple) and len(g) == 2 for g in got)
    assert got[0][1] is not None and np.array_equal(got[0][1], na)
    assert all(np.array_equal(n, nb) for _, n in got[1:])
