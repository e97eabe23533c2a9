"""Stage ``segment``: CoACD convex parts and the planar facets of a coarse model
(:func:`regrasp.geometry.mesh.coarse_model`, within ``segment.coarse_error`` of the surface)."""

import time

import numpy as np

from ..io import tables
from ..io.artifacts import read_json, read_mesh, write_labels, write_mesh
from ...geometry.mesh.repair import unit_frame
from ..status import guard


def run(in_mesh, in_json, params, out_parts, out_labels, out_facets, out_coarse, out_json):
    """Convex parts and coarse-model facets of the decimated surface.

    Writes the parts (one PLY), the face labels (``out_labels``: the part and
    facet of every face, the face count of every part, every face's distance to the
    coarse model as a fraction of the diagonal), the ``facets`` table,
    the coarse model (PLY) and a status. ``params`` is the ``segment``
    config section plus ``seed`` and ``max_facets`` (``continuous.max_facets``).
    """
    from ...geometry import mesh

    status = read_json(in_json)

    def empty():
        write_mesh(out_parts, None)
        write_mesh(out_coarse, None)
        write_labels(out_labels, np.zeros(0, np.int32), np.zeros(0, np.int32),
                     np.zeros(0, np.int64), np.zeros(0))
        tables.write_table(tables.empty("facets"), out_facets, params={"status": "rejected"})

    def work():
        import trimesh

        t0 = time.perf_counter()
        surface = read_mesh(in_mesh)
        # in a frame of unit size (mesh.repair.unit_frame): trimesh's normals, facets and
        # merges use absolute tolerances; every output is put back in the object's frame
        center, size = unit_frame(surface.vertices)
        unit = trimesh.Trimesh((np.asarray(surface.vertices) - center) / size, surface.faces,
                               process=False)
        parts = mesh.convex_parts(
            unit, threshold=params["threshold"], max_convex_hull=params["max_parts"],
            resolution=params["resolution"],
            preprocess_resolution=params["preprocess_resolution"], seed=params["seed"],
            mcts_iterations=params["mcts_iterations"])
        t1 = time.perf_counter()
        face_part = mesh.part_of_faces(unit, parts)
        coarse, facets, chosen = mesh.coarse_model(
            unit, params["facet_faces"], max_facets=max(4, params["max_facets"]),
            max_error=params["coarse_error"], angle_tol_deg=params["facet_angle_deg"],
            min_area_frac=params["facet_min_area"], seed=params["seed"])
        # the report's coarse model panel: where the model parts from the surface
        deviation = mesh.face_deviation(unit, coarse)
        if params.get("elements", "coarse") == "surface":
            # the continuous graph's elements: patches of the surface itself
            facets = mesh.surface_facets(unit, params["max_deviation_deg"])
        # how far the surface under each facet departs from it (normals, distance)
        angle, dist, under = mesh.facet_bounds(unit, facets)
        t2 = time.perf_counter()
        for m in parts + [coarse]:
            m.vertices = np.asarray(m.vertices) * size + center
        write_mesh(out_parts, trimesh.util.concatenate(parts) if parts else None)
        write_mesh(out_coarse, coarse)
        write_labels(out_labels, face_part.astype(np.int32), facets.face_facet.astype(np.int32),
                     np.array([len(p.faces) for p in parts], np.int64), deviation)
        tables.write_table(tables.facets_table(
            facets.normals, np.asarray(facets.areas) * size**2,
            [np.asarray(p) * size + center for p in facets.polygons],
            (angle, dist * size, under)), out_facets, params=params)
        return dict(status, parts=len(parts), facets=len(facets), coarse_faces=len(coarse.faces),
                    coarse_method=chosen.method, coarse_error=chosen.error,
                    facet_method=params.get("elements", "coarse"),
                    coarse_tried=[list(t) for t in chosen.tried],
                    part_volumes=[float(p.volume) for p in parts], coacd_seconds=t1 - t0,
                    facet_seconds=t2 - t1, seconds=time.perf_counter() - t0)

    guard("segment", status, work, empty, out_json)
