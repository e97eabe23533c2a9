"""Decimation: quadric simplification to a face count, keeping the mesh closed.

open3d's ``simplify_quadric_decimation``; a result that is not closed, has
another number of bodies or has lost too much volume is retried with a
larger target, and the input is kept when no attempt is accepted.
"""

import numpy as np

from .repair import _clean, _fix_winding, _is_closed, unit_frame

#: Decimation: attempts (the target grows by ``DECIMATE_GROWTH`` each time) and
#: the largest relative change of volume accepted.
DECIMATE_TRIES = 4
DECIMATE_GROWTH = 1.5
DECIMATE_VOLUME_RTOL = 0.1


def decimate(mesh, target_faces, volume_rtol=None):
    """Quadric decimation to about ``target_faces`` faces, keeping the mesh closed.

    open3d's ``simplify_quadric_decimation`` is run on ``target_faces``; its
    result is cleaned (merged vertices, degenerate faces dropped, normals
    fixed) and accepted when it is closed, has as many bodies as the input and
    its volume is within ``DECIMATE_VOLUME_RTOL`` of the input's. Otherwise the
    target grows by ``DECIMATE_GROWTH`` (``DECIMATE_TRIES`` attempts) and, if
    no attempt is accepted, the input is returned unchanged.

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
    source = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector((np.asarray(mesh.vertices, dtype=np.float64) - center) / size),
        o3d.utility.Vector3iVector(np.asarray(mesh.faces, dtype=np.int32)))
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
            result.vertices = result.vertices * size + center
            return result, note
        attempt = int(np.ceil(attempt * DECIMATE_GROWTH))
        if attempt >= n:
            break
    return mesh.copy(), (f"decimation to {target} faces failed ({why} at {len(result.faces)} "
                         f"faces); kept the input ({n} faces)")
