"""Stage ``load``: read and repair one object file (:func:`regrasp.geometry.mesh.load_object`)."""

import time

from ..io.artifacts import write_mesh
from ..status import guard


def run(src, out_mesh, out_json):
    """Load and repair ``src``; write its surface (PLY) and a status."""
    from ...geometry import mesh

    def work():
        t0 = time.perf_counter()
        obj = mesh.load_object(src)
        write_mesh(out_mesh, obj.mesh)
        return {
            "status": "ok", "reason": "", "source": src, "kind": obj.kind,
            "surface": obj.surface, "faces": int(len(obj.mesh.faces)),
            "vertices": int(len(obj.mesh.vertices)), "extents": obj.extents,
            "diagonal": obj.diagonal, "centroid": obj.centroid, "radius": obj.radius,
            "volume": float(obj.mesh.volume), "bodies_dropped": obj.bodies_dropped,
            "notes": list(obj.notes), "seconds": time.perf_counter() - t0,
        }

    guard("load", {"status": "ok", "source": src}, work, lambda: write_mesh(out_mesh, None),
          out_json)
