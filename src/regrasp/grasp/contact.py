"""Contact model: inscribed friction pyramids and primitive wrenches.

A contact is a point ``p`` with an **inward** unit normal ``n`` and a Coulomb
friction coefficient ``mu``. The friction cone is replaced by an inscribed
``m``-sided pyramid (3D) or its two edges (2D):

- 3D: ``f_j = n + mu (cos t_j u + sin t_j v)``, ``t_j = 2 pi j / m``,
  with ``(u, v)`` a tangent basis of ``n``;
- 2D: ``f_+- = n +- mu t`` with ``t`` the normal turned a quarter counter-clockwise.

Each edge gives a primitive wrench ``w = (f, (p - c) x f / rho)`` where ``c``
is the object's centre and ``rho`` its largest radius from ``c``, so forces
and torques have comparable scale. Wrench space has dimension 6 (3D) or 3 (2D).

``mu`` used for the cone is ``mu * (1 - margin)``: a relative friction
margin, so that grasps which hold only on the very rim of the cone are
rejected (non-marginal grasps).
"""

import numpy as np

from .. import constants



def fingers(dim):
    """Fingers of a grasp: 3 in 2D, 4 in 3D (one spare is used to switch)."""
    if dim == 2:
        return 3
    if dim == 3:
        return 4
    raise ValueError(f"dimension must be 2 or 3, got {dim}")


def check_contacts(points, normals):
    """Validate a contact set and return it as float arrays with unit normals.

    Parameters
    ----------
    points : (n, dim) float
    normals : (n, dim) float
        Inward normals, any positive length.

    Returns
    -------
    points : (n, dim) float64
    normals : (n, dim) float64, unit length

    Raises
    ------
    ValueError
        On a shape mismatch, non-finite values or a zero-length normal.
    """
    points = np.asanyarray(points, dtype=np.float64)
    normals = np.asanyarray(normals, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"points must be (n, 2) or (n, 3), got {points.shape}")
    if normals.shape != points.shape:
        raise ValueError(
            f"normals must have the shape of points {points.shape}, got {normals.shape}"
        )
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise ValueError(
            f"{int(bad.sum())} contact point(s) have non-finite coordinates "
            f"(first: contact {int(np.flatnonzero(bad)[0])})"
        )
    bad = ~np.isfinite(normals).all(axis=1)
    if bad.any():
        raise ValueError(
            f"{int(bad.sum())} normal(s) have non-finite components "
            f"(first: contact {int(np.flatnonzero(bad)[0])})"
        )
    norm = np.linalg.norm(normals, axis=1)
    bad = norm < constants.NORMAL_MIN_NORM
    if bad.any():
        raise ValueError(
            f"{int(bad.sum())} normal(s) have zero length "
            f"(first: contact {int(np.flatnonzero(bad)[0])})"
        )
    return points, normals / norm[:, None]


def tangent_basis(normals):
    """Deterministic orthonormal tangent basis of unit normals.

    Parameters
    ----------
    normals : (n, 3) float, unit length

    Returns
    -------
    u, v : (n, 3) float64
        ``(u, v, n)`` is a right-handed orthonormal frame for every row.
    """
    normals = np.asanyarray(normals, dtype=np.float64)
    if normals.ndim != 2 or normals.shape[1] != 3:
        raise ValueError(f"normals must be (n, 3), got {normals.shape}")
    # cross with the coordinate axis least aligned with the normal
    axis = np.zeros_like(normals)
    axis[np.arange(len(normals)), np.argmin(np.abs(normals), axis=1)] = 1.0
    u = _cross(normals, axis)
    u /= np.linalg.norm(u, axis=1)[:, None]
    v = _cross(normals, u)
    return u, v


def _cross(a, b):
    """``np.cross`` of 3-vectors along the last axis (the same products, without its
    per-call overhead, which dominated the wrenches of a slide's few states)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def cone_edges(normals, mu=constants.MU, edges=constants.CONE_EDGES,
               margin=constants.MARGIN):
    """Edges of the inscribed friction pyramids.

    Parameters
    ----------
    normals : (n, dim) float
        Inward unit normals, dim 2 or 3.
    mu : float or (n,) float
        Friction coefficient (>= 0), or one per contact.
    edges : int
        Pyramid edges in 3D (>= 3); ignored in 2D where the cone has 2 edges.
    margin : float
        Relative friction margin in [0, 1): the cone uses ``mu * (1 - margin)``.

    Returns
    -------
    forces : (n, m, dim) float64
        ``m = edges`` in 3D, 2 in 2D.
    """
    normals = np.asanyarray(normals, dtype=np.float64)
    if np.ndim(mu) == 0:
        mu = float(mu)
        if not np.isfinite(mu) or mu < 0:
            raise ValueError(f"mu must be a finite number >= 0, got {mu}")
    else:
        mu = np.asarray(mu, dtype=np.float64)
        if mu.shape != normals.shape[:1] or not (np.isfinite(mu) & (mu >= 0)).all():
            raise ValueError(f"mu must be finite numbers >= 0, one per normal ({len(normals)})")
    margin = float(margin)
    if not 0.0 <= margin < 1.0:
        raise ValueError(f"margin must be in [0, 1), got {margin}")
    mu_eff = mu * (1.0 - margin)
    if normals.ndim != 2 or normals.shape[1] not in (2, 3):
        raise ValueError(f"normals must be (n, 2) or (n, 3), got {normals.shape}")
    if np.ndim(mu_eff):  # one per contact: the same operations, element by element
        mu_eff = mu_eff[:, None] if normals.shape[1] == 2 else mu_eff[:, None, None]
    if normals.shape[1] == 2:
        tangent = np.column_stack([-normals[:, 1], normals[:, 0]])
        return np.stack([normals + mu_eff * tangent, normals - mu_eff * tangent], axis=1)
    edges = int(edges)
    if edges < 3:
        raise ValueError(f"cone_edges must be >= 3, got {edges}")
    u, v = tangent_basis(normals)
    theta = 2.0 * np.pi * np.arange(edges) / edges
    return (normals[:, None, :]
            + mu_eff * (np.cos(theta)[None, :, None] * u[:, None, :]
                        + np.sin(theta)[None, :, None] * v[:, None, :]))


def frame(points, center=None, radius=None):
    """Centre and torque scale of a contact set.

    Parameters
    ----------
    points : (n, dim) float
    center : (dim,) float or None
        Object centre; the mean of the points when None.
    radius : float or None
        Torque scale ``rho``; the largest distance of a point from the centre
        when None.

    Returns
    -------
    center : (dim,) float64
    radius : float
    """
    points = np.asanyarray(points, dtype=np.float64)
    if center is None:
        center = points.mean(axis=0)
    center = np.asanyarray(center, dtype=np.float64)
    if center.shape != (points.shape[1],) or not np.isfinite(center).all():
        raise ValueError(f"center must be a finite ({points.shape[1]},) vector, got {center}")
    if radius is None:
        radius = float(np.linalg.norm(points - center, axis=1).max()) if len(points) else 0.0
    radius = float(radius)
    scale = float(np.abs(points).max()) if len(points) else 0.0
    if not np.isfinite(radius) or radius <= 1e-12 * max(scale, 1.0):
        raise ValueError(f"radius must be finite and > 0, got {radius} "
                         "(are all contacts at one point?)")
    return center, radius


def primitive_wrenches(points, normals, mu=constants.MU, edges=constants.CONE_EDGES,
                       margin=constants.MARGIN, center=None, radius=None):
    """Primitive wrenches of every contact.

    Parameters
    ----------
    points : (n, dim) float
    normals : (n, dim) float
        Inward normals (normalised here).
    mu, edges, margin
        See :func:`cone_edges`.
    center, radius
        See :func:`frame`.

    Returns
    -------
    wrenches : (n, m, D) float64, C-contiguous
        ``D = 6`` in 3D, 3 in 2D; ``m`` cone edges per contact.
    """
    points, normals = check_contacts(points, normals)
    center, radius = frame(points, center, radius)
    forces = cone_edges(normals, mu=mu, edges=edges, margin=margin)
    arm = (points - center)[:, None, :]
    if points.shape[1] == 2:
        torque = (arm[..., 0] * forces[..., 1] - arm[..., 1] * forces[..., 0])[..., None]
    else:
        torque = _cross(arm, forces)
    return np.ascontiguousarray(np.concatenate([forces, torque / radius], axis=-1))


def grasp_wrenches(wrenches, grasp):
    """Primitive wrenches of one grasp, stacked.

    Parameters
    ----------
    wrenches : (n, m, D) float
        From :func:`primitive_wrenches`.
    grasp : (d,) int
        Contact ids.

    Returns
    -------
    (d * m, D) float64
    """
    wrenches = np.asanyarray(wrenches, dtype=np.float64)
    grasp = np.asanyarray(grasp, dtype=np.int64)
    return wrenches[grasp].reshape(-1, wrenches.shape[-1])
