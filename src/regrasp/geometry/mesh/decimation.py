"""Decimation: quadric simplification to a face count, keeping the mesh closed.

open3d's ``simplify_quadric_decimation``; a result that is not closed, has
another number of bodies or has lost too much volume is retried with a
larger target, and the input is kept when no attempt is accepted. A mesh of
more than :data:`PREPASS_FACES` faces (a dense scan) is first collapsed to
that many by fast-simplification, about ten times faster than open3d there,
when that keeps it closed, its bodies and its volume.
"""

import numpy as np

from .repair import _clean, _fix_winding, _is_closed, unit_frame

#: Decimation: attempts (the target grows by ``DECIMATE_GROWTH`` each time) and
#: the largest relative change of volume accepted.
DECIMATE_TRIES = 4
DECIMATE_GROWTH = 1.5
DECIMATE_VOLUME_RTOL = 0.1
#: Meshes of more faces than this are first collapsed to this many by fast-simplification
#: (2 s for 2 million faces, where open3d takes 26 s); open3d decimates from there.
PREPASS_FACES = 200_000
#: The largest relative change of volume the pre-pass may make.
PREPASS_VOLUME_RTOL = 0.01


def decimate(mesh, target_faces, volume_rtol=None):
    """Quadric decimation to about ``target_faces`` faces, keeping the mesh closed.

    open3d's ``simplify_quadric_decimation`` is run on ``target_faces``; its
    result is cleaned (merged vertices, degenerate faces dropped, normals
    fixed) and accepted when it is closed, has as many bodies as the input and
    its volume is within ``DECIMATE_VOLUME_RTOL`` of the input's. Otherwise the
    target grows by ``DECIMATE_GROWTH`` (``DECIMATE_TRIES`` attempts) and, if
    no attempt is accepted, the input is returned unchanged. Above
    :data:`PREPASS_FACES` faces, open3d starts from :func:`_prepass`.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed mesh.
    target_faces : int
        Wanted face count (>= 4).
    volume_rtol : float or None
        Accepted relative volume change (``DECIMATE_VOLUME_RTOL`` when None);
        coarse polyhedral models need a looser one.

    Returns
    -------
    decimated : trimesh.Trimesh
        A new mesh (a copy of the input when it is returned unchanged).
    note : str
        One line saying what was done, e.g. ``"decimated 16384 -> 2000 faces"``.
    """
    import open3d as o3d
    import trimesh

    target = int(target_faces)
    if target < 4:
        raise ValueError(f"target_faces must be >= 4, got {target_faces}")
    if len(mesh.faces) == 0 or not _is_closed(mesh):
        raise ValueError("mesh must be closed (watertight) with outward normals")
    n = len(mesh.faces)
    if n <= target:
        return mesh.copy(), f"kept {n} faces (at or below the target {target})"
    # in a frame of unit size, like the repair: the result does not depend on the units
    center, size = unit_frame(mesh.vertices)
    volume = float(mesh.volume) / size**3
    bodies = int(mesh.body_count)
    rtol = DECIMATE_VOLUME_RTOL if volume_rtol is None else float(volume_rtol)
    vertices = (np.asarray(mesh.vertices, dtype=np.float64) - center) / size
    faces = np.asarray(mesh.faces)
    pre = _prepass(vertices, faces, target, volume, bodies)
    if pre is not None:
        vertices, faces = pre
    source = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices),
                                       o3d.utility.Vector3iVector(faces.astype(np.int32)))
    attempt, why = target, ""
    for _ in range(DECIMATE_TRIES):
        out = source.simplify_quadric_decimation(target_number_of_triangles=attempt)
        result = _clean(trimesh.Trimesh(np.asarray(out.vertices), np.asarray(out.triangles),
                                        process=False))
        if len(result.faces):
            _fix_winding(result)
            if result.is_watertight and result.volume < 0:
                result.invert()
        if not (len(result.faces) and _is_closed(result)):
            why = "not closed"
        elif result.body_count != bodies:
            why = f"{result.body_count} bodies instead of {bodies}"
        elif abs(result.volume - volume) > rtol * abs(volume):
            why = f"volume changed by {abs(result.volume / volume - 1):.0%}"
        else:
            note = f"decimated {n} -> {len(result.faces)} faces"
            if attempt != target:
                note += f" (target {target} failed, used {attempt})"
            if pre is not None:
                note += f" (from {len(faces)} faces of fast-simplification)"
            result.vertices = result.vertices * size + center
            return result, note
        attempt = int(np.ceil(attempt * DECIMATE_GROWTH))
        if attempt >= n:
            break
    return mesh.copy(), (f"decimation to {target} faces failed ({why} at {len(result.faces)} "
                         f"faces); kept the input ({n} faces)")


def _prepass(vertices, faces, target, volume, bodies):
    """``(vertices, faces)`` of a mesh of more than :data:`PREPASS_FACES` faces (in the
    unit frame) collapsed to that many by fast-simplification, or None: when the mesh is
    not that large, the target is not below that, or the result is not closed, has another
    number of bodies or changed the volume by more than :data:`PREPASS_VOLUME_RTOL`."""
    import fast_simplification
    import trimesh

    if len(faces) <= PREPASS_FACES or target >= PREPASS_FACES:
        return None
    v, f = fast_simplification.simplify(vertices, faces.astype(np.int64),
                                        target_count=PREPASS_FACES)
    out = _clean(trimesh.Trimesh(v, f, process=False))
    if not (len(out.faces) and _is_closed(out)) or out.body_count != bodies:
        return None
    if abs(abs(out.volume) - volume) > PREPASS_VOLUME_RTOL * abs(volume):
        return None
    return np.asarray(out.vertices, dtype=np.float64), np.asarray(out.faces)
