"""Stage ``slides``: finger slides on the decimated mesh for the contact set (docs/design.md §9)."""

import time

import numpy as np

from ..io import tables
from ...errors import Rejected
from ..io.arrow import numpy_column, read_parquet
from ..io.artifacts import read_json, read_mesh_arrays, write_npz
from ..progress import Progress
from ..status import guard


def _hand_counts(in_contacts, in_grasps, in_stats, in_mesh, status, hand_cfg, user_hand):
    """``hand_grasps hand_components`` of the ``stats`` table: the grasps the hand's
    constraints leave and their components (null without constraints, without a graph,
    or with a hand file that cannot be read: the plan stage says why)."""
    from .. import answers

    none = {"hand_grasps": None, "hand_components": None}
    if status.get("status") != "ok":
        return none
    try:
        points = tables.read_contacts(in_contacts)[0]
        hand = answers.hand_of(hand_cfg, user_hand, status.get("diagonal"), in_mesh, points)
    except ValueError:
        return none
    if hand is None:
        return none
    return answers.held_counts(tables.read_graph(in_grasps, in_stats), hand, points)


def run(in_mesh, in_contacts, in_grasps, in_stats, in_json, slides_cfg, hand_cfg,
        out_slides, out_stats, out_json, out_timings=None, user_hand=None):
    """Slide paths and one-finger slide edges; the ``stats`` table with the slide columns.

    The ``timings`` hold the ``paths`` (geodesics and their samples), the ``edges`` (the
    compiled tests of every candidate slide) and the ``total``; none when the slides are
    off or rejected.

    ``in_stats`` is the graph's own statistics; ``out_stats`` repeats them with the
    :data:`~regrasp.discrete.slides.edges.STATS` columns. When the mesh defeats the geodesic
    library (or contacts are off it) the slides are rejected with the reason; the
    graph's results stand, and plans use switches only.
    """
    from ...discrete.slides import geodesics
    from ...discrete.slides import edges as edges_mod

    status = read_json(in_json)
    graph_stats = read_parquet(in_stats)
    held = _hand_counts(in_contacts, in_grasps, in_stats, in_mesh, status, hand_cfg,
                        user_hand) if graph_stats.num_rows else {}

    def write_stats(row):
        t = graph_stats
        row = dict(row, **held)
        for name, typ in edges_mod.STATS + [("hand_grasps", "int64"),
                                            ("hand_components", "int64")]:
            col = tables.column([row.get(name)] * t.num_rows, typ)
            t = t.append_column(name, col)
        tables.write_table(t, out_stats, params=tables.read_params(in_stats))

    if not slides_cfg["enabled"]:
        from ..io.artifacts import write_json

        write_npz(out_slides, {})
        tables.write_timings(out_timings, "slides", [])
        write_stats({"slides_status": "off" if graph_stats.num_rows else None,
                     "slides_reason": "slides.enabled is false"})
        write_json(out_json, dict(status, status="off", reason="slides.enabled is false"))
        return

    def work():
        t0 = time.perf_counter()
        vertices, faces = read_mesh_arrays(in_mesh)
        ct = read_parquet(in_contacts)
        points, normals, center, radius = tables.read_contacts(in_contacts)
        if "face" not in ct.column_names:
            raise Rejected("no 'face' column: contacts must come from the mesh", in_contacts)
        face = np.array(numpy_column(ct["face"]))
        graph = tables.read_graph(in_grasps, in_stats)
        try:
            surf = geodesics.Surface(vertices, faces, points, face)
            with Progress("slides", 0, "paths") as bar:
                sp, e, row = edges_mod.build(graph, surf, normals, slides_cfg, graph.params,
                                             center, radius, hand_cfg["spare_finger"],
                                             progress=bar.update)
        except ValueError as exc:
            raise Rejected(str(exc), in_mesh) from None
        arrays = dict(sp.arrays(), a=e.a, b=e.b, path=e.path, face_normals=surf.face_normals)
        write_npz(out_slides, arrays)
        write_stats(row)
        tables.write_timings(out_timings, "slides", [
            ("paths", None, row["paths_seconds"]), ("edges", None, row["edges_seconds"]),
            ("total", None, time.perf_counter() - t0)])
        return dict(status, **{k: v for k, v in row.items() if k != "slides_status"})

    def empty():
        write_npz(out_slides, {})
        tables.write_timings(out_timings, "slides", [])

    # rejected here or upstream: no slides, and the graph's statistics with the reason
    guard("slides", status, work, empty, out_json)
    done = read_json(out_json)
    if done.get("status") != "ok":
        upstream = status.get("status") != "ok"
        write_stats({"slides_status": None if upstream else "rejected",
                     "slides_reason": None if upstream else done.get("reason")})
