"""Convex parts: CoACD's approximate convex decomposition and the part of every face.

:func:`convex_parts` runs CoACD and closes every part it returns with the
convex hull of its vertices; :func:`part_of_faces` gives every face of the
mesh the part that contains it (or that it is least outside of).
"""

import numpy as np

from ...errors import Rejected
from .cloud import _convex_hull
from .repair import unit_frame

#: A face centre within ``PART_CONTAIN_RTOL * diagonal`` outside a part is in it.
PART_CONTAIN_RTOL = 1e-3


def convex_parts(mesh, threshold=0.05, max_convex_hull=-1, preprocess_mode="auto",
                 resolution=2000, preprocess_resolution=50, seed=0, mcts_iterations=150):
    """Approximate convex decomposition with CoACD.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed mesh.
    threshold : float
        CoACD concavity threshold in (0, 1] (smaller: more, tighter parts).
    max_convex_hull : int
        Largest number of parts, or -1 for no limit.
    preprocess_mode : str
        ``"auto"``, ``"on"`` or ``"off"`` (CoACD's manifold pre-processing).
    resolution : int
        CoACD's sampling resolution for the concavity metric.
    preprocess_resolution : int
        Voxel resolution of the pre-processing.
    seed : int
        Random seed of CoACD's search (same seed, same parts).
    mcts_iterations : int
        Iterations of CoACD's tree search for each cut (its own default 150).

    Returns
    -------
    list of trimesh.Trimesh
        Convex, closed parts with outward normals, largest volume first.
    """
    import coacd
    import trimesh

    threshold = float(threshold)
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold must be in (0, 1], got {threshold}")
    max_convex_hull = int(max_convex_hull)
    if max_convex_hull == 0 or max_convex_hull < -1:
        raise ValueError(f"max_convex_hull must be -1 or >= 1, got {max_convex_hull}")
    if preprocess_mode not in ("auto", "on", "off"):
        raise ValueError(f"preprocess_mode must be 'auto', 'on' or 'off', got {preprocess_mode!r}")
    if int(resolution) < 1 or int(preprocess_resolution) < 1 or int(mcts_iterations) < 1:
        raise ValueError("resolution, preprocess_resolution and mcts_iterations must be >= 1")
    if len(mesh.faces) == 0:
        raise ValueError("mesh has no faces")
    coacd.set_log_level("off")
    # in a frame of unit size (see repair.unit_frame), the parts put back after
    center, size = unit_frame(mesh.vertices)
    result = coacd.run_coacd(
        coacd.Mesh((np.asarray(mesh.vertices, dtype=np.float64) - center) / size,
                   np.asarray(mesh.faces, dtype=np.int32)),
        threshold=threshold, max_convex_hull=max_convex_hull,
        preprocess_mode=preprocess_mode, preprocess_resolution=int(preprocess_resolution),
        resolution=int(resolution), seed=int(seed), mcts_iterations=int(mcts_iterations))
    parts = []
    for v, _ in result:
        try:
            vertices, faces = _convex_hull(np.asarray(v, dtype=np.float64))
        except Rejected:  # a flat part
            continue
        part = trimesh.Trimesh(vertices, faces, process=True)  # merges within 1e-8 of 1
        if part.volume > 0:
            part.vertices = part.vertices * size + center
            parts.append(part)
    if not parts:
        raise ValueError("CoACD returned no convex part with a volume")
    order = np.argsort([-p.volume for p in parts], kind="stable")
    return [parts[i] for i in order]


def part_of_faces(mesh, parts):
    """The convex part each face of a mesh belongs to.

    A face belongs to a part that contains its centre (within
    ``PART_CONTAIN_RTOL`` of the diagonal), the one whose boundary is nearest
    the centre when several do (the surface of a piece lies on its hull); a
    centre in no part goes to the part whose supporting planes it is least
    outside of.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        F faces.
    parts : sequence of trimesh.Trimesh
        Convex parts (``convex_parts``), P of them.

    Returns
    -------
    (F,) int64
        Part index in ``[0, P)`` of every face.
    """
    if len(parts) == 0:
        raise ValueError("parts is empty")
    centres = np.asarray(mesh.triangles_center, dtype=np.float64)
    tol = PART_CONTAIN_RTOL * float(np.linalg.norm(mesh.extents))
    score = np.empty((len(centres), len(parts)))
    least = np.full(len(centres), np.inf)
    least_part = np.zeros(len(centres), dtype=np.int64)
    for p, part in enumerate(parts):
        normals = np.asarray(part.face_normals, dtype=np.float64)
        offsets = np.einsum("ij,ij->i", normals, part.triangles[:, 0])
        # signed distance to the boundary inside a convex polytope (a lower bound outside)
        depth = (centres @ normals.T - offsets).max(axis=1)
        score[:, p] = np.where(depth <= tol, np.abs(depth), np.inf)
        better = depth < least
        least = np.where(better, depth, least)
        least_part = np.where(better, p, least_part)
    face_part = np.argmin(score, axis=1).astype(np.int64)
    none = ~np.isfinite(score).any(axis=1)
    face_part[none] = least_part[none]
    return face_part
