"""Facet plans on the real surface: does a plan made on the coarse model still hold when
each finger touches the object's (decimated) mesh instead? (docs/design.md §7)

A robot touches the real surface, not the coarse model. For every grasp a facet plan
holds (its start, the grasp after every switch and slide, and the samples along every
slide), each finger moves to the closest point of the mesh, takes the inward normal of
the face there, and the grasp is tested again by the exact test (HiGHS). The plan
*transfers* when every one of them is force closure.

A switch's five-finger moment needs no test of its own: it holds the grasps before and
after, and a superset of a force-closure grasp is force closure.
"""

import numpy as np

from . import closure, contact
from .slide import SLIDE_SAMPLES


def plan_grasps(steps):
    """Every grasp a plan holds, in order: each step's grasp, and before a slide's end
    ``SLIDE_SAMPLES`` samples along it (straight within the facets, as the plan's own
    check samples it).

    Parameters
    ----------
    steps : list of (action, (k, dim) positions)

    Returns
    -------
    list of (k, dim) float64
    """
    out, before = [], None
    ts = np.linspace(0.0, 1.0, SLIDE_SAMPLES + 2)[1:-1]
    for action, pos in steps:
        pos = np.asarray(pos, dtype=np.float64)
        if action == "slide" and before is not None and before.shape == pos.shape:
            out += [(1 - t) * before + t * pos for t in ts]
        out.append(pos)
        before = pos
    return out


def to_surface(vertices, faces, points):
    """The closest point of a triangle mesh to each point, and the inward unit normal of
    its face there.

    The mesh is moved to a frame of unit size first (trimesh's closest points have
    absolute tolerances). Normals come from the triangle's corners (outward winding, so
    inward is ``-(b - a) x (c - a)``), as the sampled contacts' do.

    Returns
    -------
    closest (m, 3), normals (m, 3), distance (m,) float64, face (m,) int64
    """
    import trimesh

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    lo = v.min(axis=0)
    size = float((v.max(axis=0) - lo).max()) or 1.0
    mesh = trimesh.Trimesh((v - lo) / size, f, process=False)
    y = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - lo) / size
    closest, distance, face = trimesh.proximity.closest_point(mesh, y)
    tri = v[f[face]]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = -cross / np.linalg.norm(cross, axis=1)[:, None]
    return closest * size + lo, normals, np.asarray(distance) * size, np.asarray(face)


def transfer(vertices, faces, plans, mu, cone_edges, margin, center, radius):
    """Check facet plans on the real surface.

    Parameters
    ----------
    vertices, faces
        The decimated mesh (outward winding).
    plans : list of list of (action, (k, 3) positions)
        Each plan's steps (``facet_plans`` rows in step order).
    mu, cone_edges, margin, center, radius
        The friction pyramid and the wrench frame of the plans' own checks.

    Returns
    -------
    transfers : (p,) bool
        Every grasp of the plan is force closure on the mesh (HiGHS).
    depth : (p,) float64
        The weakest LP depth over those grasps (negative: not force closure there).
    moved : (p,) float64
        The farthest any finger of the plan moved to reach the mesh.
    """
    grasps = [plan_grasps(steps) for steps in plans]
    flat = [g for gs in grasps for g in gs]
    transfers = np.ones(len(plans), dtype=bool)
    depth = np.full(len(plans), np.inf)
    moved = np.zeros(len(plans))
    if not flat:
        return transfers, depth, moved
    k = flat[0].shape[0]
    points, normals, dist, _ = to_surface(vertices, faces, np.concatenate(flat))
    w = contact.primitive_wrenches(points, normals, mu=mu, edges=cone_edges, margin=margin,
                                   center=center, radius=radius)
    start = closure.WarmStart()  # a plan's grasps differ little from one to the next
    row = 0
    for p, gs in enumerate(grasps):
        for _ in gs:
            ids = np.arange(row, row + k)
            fc, d = closure.fc_reference(contact.grasp_wrenches(w, ids), start=start)
            transfers[p] &= bool(fc)
            depth[p] = min(depth[p], float(d))
            moved[p] = max(moved[p], float(dist[ids].max()))
            row += k
    return transfers, depth, moved

