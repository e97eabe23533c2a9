"""Facet plans on the real surface: does a plan made on the coarse model still hold when
each finger touches the object's (decimated) mesh instead? (docs/design.md §7)

A robot touches the real surface, not the coarse model. For every grasp a facet plan
holds (its start, the grasp after every switch and slide, and the samples along every
slide), each finger moves to the closest point of the mesh among the faces that face the
way its facet does (normals within 90 degrees: the side of the object the finger is on,
so that on a plate or a blade it does not land on the far face, which is as close), takes
the inward normal of the face there, and the grasp is tested again by the exact test
(HiGHS). The plan *transfers* when every one of them is force closure.

A switch's five-finger moment needs no test of its own: it holds the grasps before and
after, and a superset of a force-closure grasp is force closure.
"""

import numpy as np

from ..grasp import closure, contact
from .plans import SLIDE_SAMPLES


def plan_grasps(steps):
    """Every grasp a plan holds, in order: each step's grasp, and before a slide's end
    ``SLIDE_SAMPLES`` samples along it (straight within the facets, as the plan's own
    check samples it).

    Parameters
    ----------
    steps : list of (action, (k, dim) positions) or (action, positions, (k, dim) normals)
        A step's normals (its fingers' facets' inward normals) go with each grasp it
        yields (a slide's fingers stay on their facets).

    Returns
    -------
    list of (k, dim) float64, or of (positions, normals) when the steps carry normals
    """
    out, before = [], None
    ts = np.linspace(0.0, 1.0, SLIDE_SAMPLES + 2)[1:-1]
    for step in steps:
        action, pos = step[0], np.asarray(step[1], dtype=np.float64)
        wrap = (lambda x: x) if len(step) < 3 else (lambda x, extra=tuple(step[2:]): (x, *extra))
        if action == "slide" and before is not None and before.shape == pos.shape:
            out += [wrap((1 - t) * before + t * pos) for t in ts]
        out.append(wrap(pos))
        before = pos
    return out


def to_surface(vertices, faces, points, facing=None, on=None):
    """The closest point of a triangle mesh to each point, and the inward unit normal of
    its face there.

    With ``facing`` (an inward unit normal for each point, the finger's facet's), only
    faces whose inward normal is within 90 degrees of it count: the closest point on the
    finger's side of the object. With ``on = (element of each point, faces of each
    element)``, only its element's faces count (elements of the surface itself).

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
    y = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - lo) / size
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    inward = -cross / np.linalg.norm(cross, axis=1)[:, None]
    if on is not None:  # each point on its element's own faces
        label = np.asarray(on[0], dtype=np.int64).ravel()
        groups = [(np.asarray(on[1][e], dtype=np.int64), np.flatnonzero(label == e))
                  for e in np.unique(label)]
    elif facing is None:
        groups = [(np.arange(len(f)), np.arange(len(y)))]
    else:  # one sub-mesh per facing direction (a finger's facet)
        facing = np.asarray(facing, dtype=np.float64).reshape(-1, 3)
        dirs, which = np.unique(facing, axis=0, return_inverse=True)
        groups = [(np.flatnonzero(inward @ d > 0), np.flatnonzero(which.ravel() == g))
                  for g, d in enumerate(dirs)]
    closest, distance = np.empty_like(y), np.empty(len(y))
    face = np.empty(len(y), dtype=np.int64)
    for sub, pts in groups:
        mesh = trimesh.Trimesh((v - lo) / size, f[sub], process=False)
        c, d, t = trimesh.proximity.closest_point(mesh, y[pts])
        closest[pts], distance[pts], face[pts] = c, d, sub[np.asarray(t)]
    return closest * size + lo, inward[face], distance * size, face


def transfer(vertices, faces, plans, mu, cone_edges, margin, center, radius, on=None):
    """Check facet plans on the real surface.

    Parameters
    ----------
    vertices, faces
        The decimated mesh (outward winding).
    plans : list of list of (action, (k, 3) positions[, (k, 3) normals])
        Each plan's steps (``facet_plans`` rows in step order), with the inward normals
        of the fingers' facets: each finger then moves to the closest point on its own
        side of the object (:func:`to_surface`).
    mu, cone_edges, margin, center, radius
        The friction pyramid and the wrench frame of the plans' own checks.
    on : list of (f_i,) int or None
        Each facet's mesh faces (elements of the surface): the steps then carry each
        finger's facet id last, and a finger lands on its facet's own faces.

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
    oriented = isinstance(flat[0], tuple)
    k = (flat[0][0] if oriented else flat[0]).shape[0]
    points, normals, dist, _ = to_surface(
        vertices, faces, np.concatenate([g[0] if oriented else g for g in flat]),
        np.concatenate([g[1] for g in flat]) if oriented else None,
        None if on is None else (np.concatenate([g[2] for g in flat]), on))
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

