"""Stage ``decimate``: quadric decimation to ``mesh.target_faces`` (open3d)."""

import time

from ..io.artifacts import read_json, read_mesh, write_mesh
from ..status import guard


def run(in_mesh, in_json, target_faces, out_mesh, out_json):
    """Decimate the loaded surface to ``target_faces`` (kept as is when it has fewer)."""
    from ...geometry import mesh

    status = read_json(in_json)

    def work():
        t0 = time.perf_counter()
        surface = read_mesh(in_mesh)
        faces_in = len(surface.faces)
        if faces_in > target_faces:
            out, note = mesh.decimate(surface, int(target_faces))
        else:
            out, note = surface, f"kept all {faces_in} faces (at most the target {target_faces})"
        write_mesh(out_mesh, out)
        return dict(status, faces_in=faces_in, faces=int(len(out.faces)),
                    vertices=int(len(out.vertices)), decimate_note=note,
                    seconds=time.perf_counter() - t0)

    guard("decimate", status, work, lambda: write_mesh(out_mesh, None), out_json)
