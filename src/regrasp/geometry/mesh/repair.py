"""Repair: a triangle soup made into one closed body with outward normals.

Duplicate vertices merged, degenerate and duplicate faces dropped, winding
made consistent, holes of 3 or 4 edges filled, normals turned outward per
connected body, then the **largest closed body by volume is kept** (the
others are dropped and counted). The equivalents in ``trimesh.repair`` need
networkx, which is not a dependency, so small versions are used here.

Rejections are raised as :class:`regrasp.errors.Rejected` with the reason
only; :func:`regrasp.geometry.mesh.load.load_object` names the file.
"""

import numpy as np

from ...errors import Rejected

#: A closed body whose volume is below ``VOLUME_RTOL * diagonal**3`` encloses no volume.
VOLUME_RTOL = 1e-6
#: Faces lower than ``DEGENERATE_RTOL * diagonal`` are dropped as degenerate.
DEGENERATE_RTOL = 1e-9
#: A mesh may span at most this much (its volume, the cube of it, must stay finite).
MAX_SIZE = 1e100


def unit_frame(vertices):
    """``(center, size)`` of the bounding box (its centre, its largest side): the repair
    and the decimation work on ``(vertices - center) / size``, so that their decisions
    (trimesh's absolute merge tolerance, open3d's quadric costs) do not depend on the
    units.

    Raises
    ------
    Rejected
        Coordinates spanning more than ``MAX_SIZE`` (the volume would overflow), or all
        at one point.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    with np.errstate(over="ignore", invalid="ignore"):
        center, size = (lo + hi) / 2, float(np.max(hi - lo))
    if not (np.isfinite(size) and np.isfinite(center).all() and size < MAX_SIZE):
        raise Rejected(f"coordinates out of range: the mesh spans {float(np.max(hi - lo)):.3g} "
                       f"(at most {MAX_SIZE:.0e})")
    if size <= 0.0:
        raise Rejected("encloses no volume: every vertex is at one point")
    return center, size


def _check_finite(values, what):
    """Reject rows of ``values`` (called ``what``, plural) with NaN or inf."""
    bad = ~np.isfinite(values).all(axis=1)
    if bad.any():
        raise Rejected(
            f"{int(bad.sum())} of {len(values)} {what} have non-finite (NaN/inf) "
            f"coordinates (first: row {int(np.flatnonzero(bad)[0])})"
        )


def _is_closed(mesh):
    return bool(mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0)


def _open_edges(mesh):
    """Face edges of a mesh whose edge is not shared by exactly two faces."""
    import trimesh

    groups = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=2)
    return len(mesh.edges_sorted) - 2 * len(groups)


def _clean(mesh):
    """Merge vertices, drop degenerate/duplicate faces, in place; return the mesh."""
    diag = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0))) if len(mesh.vertices) else 0.0
    mesh.merge_vertices()
    if len(mesh.faces):
        mesh.update_faces(mesh.nondegenerate_faces(height=DEGENERATE_RTOL * max(diag, 1e-300)))
    if len(mesh.faces):
        mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    return mesh


def _fix_winding(mesh):
    """Make the winding of every connected body consistent, in place.

    A breadth-first traversal of the face adjacency flips every face whose
    shared edge runs the same way as in its already-visited neighbour (what
    ``trimesh.repair.fix_winding`` does, without networkx).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    if len(mesh.faces) == 0 or mesh.is_winding_consistent:
        return mesh
    faces = np.asarray(mesh.faces, dtype=np.int64).copy()
    adj = np.asarray(mesh.face_adjacency, dtype=np.int64)
    edge = np.asarray(mesh.face_adjacency_edges, dtype=np.int64)
    if len(adj) == 0:
        return mesh

    def forward(f):
        # does face f run along the shared edge from edge[:, 0] to edge[:, 1]?
        tri = faces[f]
        nxt = np.roll(tri, -1, axis=1)
        return ((tri == edge[:, :1]) & (nxt == edge[:, 1:])).any(axis=1)

    same = forward(adj[:, 0]) == forward(adj[:, 1])  # inconsistent pair
    n = len(faces)
    rows = np.concatenate([adj[:, 0], adj[:, 1]])
    cols = np.concatenate([adj[:, 1], adj[:, 0]])
    vals = np.concatenate([same, same]).astype(np.int8) + 1
    graph = coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
    _, labels = connected_components(graph, directed=False)
    flip = np.zeros(n, dtype=bool)
    for root in np.unique(labels, return_index=True)[1]:
        order, pred = breadth_first_order(graph, root, directed=False)
        if len(order) < 2:
            continue
        child = order[1:]
        parent = pred[child]
        swap = (np.asarray(graph[parent, child]).ravel() == 2).tolist()
        # parents come before their children in breadth-first order
        for f, p, s in zip(child.tolist(), parent.tolist(), swap):
            flip[f] = flip[p] ^ s
    if flip.any():
        faces[flip] = faces[flip][:, ::-1]
        mesh.faces = faces
    return mesh


def _fill_small_holes(mesh):
    """Close boundary loops of 3 or 4 edges with new faces, in place.

    Returns the number of faces added.
    """
    import trimesh

    edges = np.asarray(mesh.edges, dtype=np.int64)
    single = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    if len(single) == 0:
        return 0
    # a hole face runs along the boundary edges in reverse
    hole = edges[single][:, ::-1]
    starts, counts = np.unique(hole[:, 0], return_counts=True)
    simple = set(starts[counts == 1].tolist())
    succ = {int(a): int(b) for a, b in hole if int(a) in simple}
    new, done = [], set()
    for a in list(succ):
        if a in done:
            continue
        loop = [a]
        while len(loop) <= 5 and succ.get(loop[-1]) is not None and succ[loop[-1]] != a:
            loop.append(succ[loop[-1]])
        if succ.get(loop[-1]) != a or len(loop) not in (3, 4):
            continue
        done.update(loop)
        if len(loop) == 3:
            new.append(loop)
            continue
        a, b, c, d = loop
        v = mesh.vertices
        if np.linalg.norm(v[a] - v[c]) <= np.linalg.norm(v[b] - v[d]):  # shorter diagonal
            new += [[a, b, c], [a, c, d]]
        else:
            new += [[b, c, d], [b, d, a]]
    if new:
        mesh.faces = np.vstack([mesh.faces, np.array(new, dtype=np.int64)])
    return len(new)


def _repair(vertices, faces):
    """Repair a triangle soup into its largest closed body.

    The repair runs in a frame of unit size (the bounding box's largest side), then the
    body is put back: trimesh merges vertices closer than an absolute 1e-8, and in the
    unit frame every decision is relative, so a mesh in nanometres or in light years is
    repaired as the same mesh in metres.

    Returns
    -------
    mesh : trimesh.Trimesh
    dropped : int
        Bodies dropped.
    notes : list of str
    """
    import trimesh

    _check_finite(vertices, "vertices")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise Rejected("unreadable: face indices out of range")
    vertices = np.asarray(vertices, dtype=np.float64)
    center, size = unit_frame(vertices)
    notes = []
    mesh = trimesh.Trimesh((vertices - center) / size, faces, process=False)
    n_v, n_f = len(mesh.vertices), len(mesh.faces)
    _clean(mesh)
    if len(mesh.faces) == 0:
        raise Rejected("encloses no volume: every face is degenerate")
    if len(mesh.vertices) < n_v or len(mesh.faces) < n_f:
        notes.append(
            f"merged {n_v - len(mesh.vertices)} vertices, dropped "
            f"{n_f - len(mesh.faces)} degenerate/duplicate faces"
        )
    if not mesh.is_watertight:
        _fix_winding(mesh)
        before = len(mesh.faces)
        if _fill_small_holes(mesh):
            _clean(mesh)
        if len(mesh.faces) > before:
            notes.append(f"filled small holes with {len(mesh.faces) - before} faces")
    bodies = mesh.split(only_watertight=False, repair=False)
    kept, volumes, flat, open_edges = _closed_bodies(bodies)
    if not kept:
        if flat:
            volume, diag = max(flat, key=lambda vd: vd[1])
            raise Rejected(
                f"encloses no volume: volume {volume * size**3:.3g} is ~0 for a bounding-box "
                f"diagonal of {diag * size:.3g}"
            )
        raise Rejected(
            f"encloses no volume: not watertight after repair ({open_edges} open or "
            f"non-manifold edge(s))"
        )
    best = int(np.argmax(volumes))
    dropped = len(bodies) - 1
    if dropped:
        notes.append(
            f"kept the largest closed body of {len(bodies)} (volume "
            f"{volumes[best] * size**3:.6g}); dropped {len(kept) - 1} smaller closed, "
            f"{len(flat)} flat and {len(bodies) - len(kept) - len(flat)} open bodies"
        )
    body = kept[best]
    body.vertices = body.vertices * size + center
    return body, dropped, notes


def _closed_bodies(bodies):
    """Sort connected bodies into closed ones (turned outward), flat ones and open ones.

    Returns
    -------
    kept : list of trimesh.Trimesh
        Closed bodies enclosing a volume, with outward normals.
    volumes : list of float
        Their volumes.
    flat : list of (volume, diagonal)
        Closed bodies whose volume is ~0 (``VOLUME_RTOL``).
    open_edges : int
        Open or non-manifold edges of the other bodies.
    """
    kept, volumes, flat, open_edges = [], [], [], 0
    # the volume of a flat body comes with a 0/0 centroid: no warning for it
    with np.errstate(invalid="ignore", divide="ignore"):
        for body in bodies:
            _fix_winding(body)
            if not (body.is_watertight and body.is_winding_consistent):
                open_edges += _open_edges(body)
                continue
            volume = float(body.volume)
            if volume < 0:
                body.invert()
                volume = -volume
            diag = float(np.linalg.norm(body.extents))
            if volume <= VOLUME_RTOL * diag**3:
                flat.append((volume, diag))
                continue
            kept.append(body)
            volumes.append(volume)
    return kept, volumes, flat, open_edges
