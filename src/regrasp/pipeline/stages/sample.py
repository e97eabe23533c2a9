"""Stage ``sample``: contacts with inward normals (:func:`regrasp.geometry.mesh.sample_contacts`)."""

import time

import numpy as np

from ..io import tables
from ...errors import Rejected
from ..io.artifacts import read_json, read_labels, read_mesh
from ..status import guard


def run(in_mesh, in_labels, in_json, count, seed, out_contacts, out_json, friction=None,
        graph=None):
    """``count`` contacts spread over the surface and its parts; the ``contacts`` table.

    With ``friction`` (the config section), the status also gets ``fc_share``: the share
    of FC 4-subsets of the contacts, from a random sample (``fc_share_samples``), from
    which the graph's job declares its memory. With ``graph`` too (the config section:
    ``shards``, ``max_gb``, ``max_hours``), an object whose graph jobs would be over that
    budget is rejected here, with the estimate (:func:`regrasp.pipeline.jobs.graph_budget`),
    before its graph starts.
    """
    from ...geometry import mesh
    from .. import jobs
    from ...discrete import switching

    status = read_json(in_json)

    def empty():
        table = tables.contacts_table(np.zeros((0, 3)), np.zeros((0, 3)), extra={
            "face": np.zeros(0, np.int64), "part": np.zeros(0, np.int32),
            "facet": np.zeros(0, np.int32)})
        tables.write_table(table, out_contacts, params={"status": "rejected"})

    def work():
        t0 = time.perf_counter()
        surface = read_mesh(in_mesh)
        labels = read_labels(in_labels)
        if len(surface.faces) < 4:
            raise Rejected(f"the decimated surface has only {len(surface.faces)} faces")
        points, normals, face, part, facet = mesh.sample_contacts(
            surface, int(count), seed=int(seed), face_part=labels["face_part"],
            face_facet=labels["face_facet"])
        distinct = len(np.unique(np.round(points, 12), axis=0))
        if distinct < 4:
            raise Rejected(f"too few distinct contacts ({distinct}) for a 4-finger grasp")
        center = np.asarray(status["centroid"], dtype=np.float64)
        radius = float(np.linalg.norm(points - center, axis=1).max())
        table = tables.contacts_table(points, normals, extra={
            "face": face.astype(np.int64), "part": part.astype(np.int32),
            "facet": facet.astype(np.int32)}, center=center, radius=radius)
        tables.write_table(table, out_contacts, params={"count": int(count), "seed": int(seed)})
        out = dict(status, contacts=int(len(points)), contact_radius=radius)
        if friction is not None:
            w, d, _ = switching.graph_wrenches(points, normals, friction["mu"],
                                               friction["cone_edges"], friction["margin"],
                                               center, radius)
            out["fc_share"], out["fc_share_samples"] = switching.fc_share(w, d, seed=int(seed))
            if graph is not None:
                over = jobs.graph_budget(
                    len(points), int(graph.get("shards", 1)), out["fc_share"],
                    out["fc_share_samples"], float(graph.get("max_gb", 16)),
                    float(graph.get("max_hours", 24)))
                if over:
                    raise Rejected(over)
        return dict(out, seconds=time.perf_counter() - t0)

    guard("sample", status, work, empty, out_json)
