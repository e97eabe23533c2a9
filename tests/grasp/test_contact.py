import numpy as np
import pytest

from regrasp.grasp import contact
from regrasp.geometry import shapes


def test_tangent_basis_is_right_handed_orthonormal():
    rng = np.random.default_rng(0)
    n = rng.normal(size=(500, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    # include the axes, where a naive choice of helper vector breaks
    n = np.vstack([n, np.eye(3), -np.eye(3)])
    u, v = contact.tangent_basis(n)
    for a, b in ((u, v), (u, n), (v, n)):
        assert np.allclose((a * b).sum(1), 0, atol=1e-12)
    for a in (u, v):
        assert np.allclose(np.linalg.norm(a, axis=1), 1)
    assert np.allclose(np.cross(u, v), n, atol=1e-12)


@pytest.mark.parametrize("mu,edges,margin", [(0.5, 8, 0.0), (0.3, 5, 0.1), (1.0, 3, 0.01)])
def test_cone_edges_lie_on_the_inscribed_cone(mu, edges, margin):
    rng = np.random.default_rng(1)
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    f = contact.cone_edges(n, mu=mu, edges=edges, margin=margin)
    assert f.shape == (50, edges, 3)
    mu_eff = mu * (1 - margin)
    normal_part = (f * n[:, None, :]).sum(-1)
    tangent = f - normal_part[..., None] * n[:, None, :]
    assert np.allclose(normal_part, 1)
    assert np.allclose(np.linalg.norm(tangent, axis=-1), mu_eff)
    # edges are evenly spread around the normal: they sum to edges * n
    assert np.allclose(f.sum(1), edges * n)


def test_cone_edges_2d():
    n = np.array([[0.0, 1.0], [1.0, 0.0]])
    f = contact.cone_edges(n, mu=0.5, margin=0.0)
    assert f.shape == (2, 2, 2)
    assert np.allclose(f[0], [[-0.5, 1.0], [0.5, 1.0]])
    assert np.allclose(f[1], [[1.0, 0.5], [1.0, -0.5]])


def test_primitive_wrenches_torque_and_scale():
    points, normals = shapes.sample_shape("box", 20, seed=0)
    w = contact.primitive_wrenches(points, normals, mu=0.4, edges=6, margin=0.0)
    c = points.mean(0)
    rho = np.linalg.norm(points - c, axis=1).max()
    f = contact.cone_edges(normals, mu=0.4, edges=6, margin=0.0)
    assert w.shape == (20, 6, 6)
    assert np.allclose(w[..., :3], f)
    torque = np.cross((points - c)[:, None, :], f) / rho
    assert np.allclose(w[..., 3:], torque)


def test_primitive_wrenches_2d():
    points = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 2.0]])
    normals = -points / np.linalg.norm(points, axis=1)[:, None]
    w = contact.primitive_wrenches(points, normals, mu=0.5, margin=0.0,
                                   center=np.zeros(2), radius=2.0)
    assert w.shape == (3, 2, 3)
    # contact 0 at (1, 0), normal (-1, 0), edge (-1, -0.5): torque = (1*-0.5 - 0*-1) / 2
    assert np.allclose(w[0, 0], [-1.0, -0.5, -0.25])


def test_normals_are_normalised():
    p = np.zeros((2, 3)) + [[0, 0, 0], [1, 0, 0]]
    n = np.array([[3.0, 0, 0], [0, 0, 0.5]])
    _, nn = contact.check_contacts(p, n)
    assert np.allclose(np.linalg.norm(nn, axis=1), 1)


@pytest.mark.parametrize("points,normals,message", [
    (np.array([[0, 0, np.nan], [1, 0, 0]]), np.ones((2, 3)), "non-finite coordinates"),
    (np.zeros((2, 3)), np.array([[1, 0, 0], [0, 0, 0]]), "zero length"),
    (np.zeros((2, 3)), np.array([[1, 0, 0], [np.inf, 0, 0]]), "non-finite components"),
    (np.zeros((2, 4)), np.ones((2, 4)), "must be (n, 2) or (n, 3)"),
    (np.zeros((2, 3)), np.ones((3, 3)), "shape of points"),
])
def test_check_contacts_rejects_bad_input(points, normals, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        contact.check_contacts(points, normals)


@pytest.mark.parametrize("kwargs,message", [
    ({"mu": -0.1}, "mu must be"), ({"mu": np.nan}, "mu must be"),
    ({"edges": 2}, "cone_edges"), ({"margin": 1.0}, "margin"),
])
def test_cone_parameters_are_checked(kwargs, message):
    n = np.array([[0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match=message):
        contact.cone_edges(n, **kwargs)


def test_frame_rejects_a_single_point():
    with pytest.raises(ValueError, match="radius"):
        contact.frame(np.zeros((3, 3)))
