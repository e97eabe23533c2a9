"""Stage ``continuous``: the continuous switching graph of an object's facets or polygon edges."""

import time

import numpy as np

from ...geometry import formats
from ..io import tables
from ...errors import Rejected
from ..io.artifacts import read_json, read_mesh_arrays
from ..status import guard

#: The tables this stage writes (``facets`` too for polygons).
OUTPUTS = ("facet_nodes", "facet_edges", "facet_queries", "facet_plans", "facet_stats")


def _elements(in_facets, status, vertices=None):
    """The graph's elements: a polygon's edges (2D, its ``vertices``) or the coarse
    model's facets (3D)."""
    from ... import continuous

    if vertices is not None:
        return continuous.polygon_elements(vertices)
    normals, polys = tables.read_facets(in_facets)
    centre = status.get("centroid")
    return continuous.facet_elements(normals, polys, center=None if centre is None
                                     else np.asarray(centre, dtype=np.float64))


def _bounds(in_facets):
    """Each facet's bounds and faces of the ``facets`` table: ``(max_angle_deg, faces)``,
    None for a table without them (a polygon's)."""
    if in_facets is None:
        return None
    t = tables.read_parquet(in_facets).to_pydict()
    if "max_angle_deg" not in t:
        return None
    return (np.asarray(t["max_angle_deg"], dtype=np.float64),
            [np.asarray(f, dtype=np.int64) for f in t["faces"]])


def _largest(el, max_facets):
    """At most ``max_facets`` elements, the largest: (elements, ids, share, note)."""
    total = len(el)
    el, ids, share = el.largest(max_facets)
    if len(el) == total:
        return el, ids, share, ""
    what = ("edges", "length") if el.dim == 2 else ("facets", "area")
    note = (f"the {len(ids)} largest of {total} {what[0]} ({share:.0%} of the "
            f"{what[1]}; continuous.max_facets={max_facets})")
    return el, ids, share, note


def _build(el, params, friction, seed, narrow=0.0):
    """The graph and its coverage; a false claim or a failing witness is a bug (RuntimeError).
    ``narrow``: degrees each element's cone is narrowed by (its deviation)."""
    from ... import continuous

    try:
        g = continuous.build_graph(el, mu=friction["mu"], cone_edges=friction["cone_edges"],
                                   margin=friction["margin"],
                                   max_choices=params["max_choices"],
                                   max_pieces=params["max_pieces"],
                                   fit_samples=params["fit_samples"], seed=seed,
                                   narrow=np.radians(narrow))
    except ValueError as e:
        if not np.any(np.asarray(narrow) > 0):
            raise
        raise Rejected(f"{e} (continuous.max_deviation_deg="
                       f"{params.get('max_deviation_deg')})") from None
    cov = continuous.coverage(g, samples=params["coverage_samples"], seed=seed)
    if cov["false_claims"]:
        raise RuntimeError(f"{cov['false_claims']} grasps claimed by the sets fail the "
                           "exact test")
    # every node and edge witness written must pass the exact test
    fc_n, _ = continuous.exact_fc(g, *g.node_witnesses())
    fc_e, _ = continuous.exact_fc(g, g.edge_elements, g.edge_witness)
    if not (fc_n.all() and fc_e.all()):
        raise RuntimeError(f"{int((~fc_n).sum())} node and {int((~fc_e).sum())} edge "
                           "witnesses fail the exact test")
    return g, cov


def _stats(g, cov, used, queries):
    """The ``facet_stats`` row. ``used``: (elements, total, share, note); ``queries``: the
    ``facet_queries`` columns."""
    from ...continuous import plans as facet_plans

    used_n, total, share, note = used
    s = g.stats
    # queries whose start or goal is force closure but outside the pieces
    missed = sum(facet_plans.MISSED in r for r in queries["reason"])
    # found plans checked on the real surface, and those that hold there
    tried = sum(t is not None for t in queries["transfers"])
    held = sum(t is True for t in queries["transfers"])
    n = len(queries["query"])
    return dict(facet_elements=used_n, facet_elements_total=total, facet_size_share=share,
                facet_note=note, facet_tuples=s["tuples"], facet_pieces=s["pieces"],
                facet_nodes=s["nodes"], facet_edges=s["edges"], facet_components=s["components"],
                facet_largest_component=s["largest_component"], facet_lps=s["lps"],
                facet_lp_unsolved=s.get("lp_unsolved", 0),
                facet_coverage=cov["coverage"], facet_coverage_low=cov["coverage_low"],
                facet_coverage_high=cov["coverage_high"], facet_coverage_samples=cov["samples"],
                facet_fc_samples=cov["fc"],
                facet_contained=cov["contained"] / cov["fc"] if cov["fc"] else None,
                facet_false_claims=cov["false_claims"],
                facet_queries=len(queries["query"]), facet_found=int(sum(queries["found"])),
                facet_verified=sum(v is True for v in queries["verified"]),
                facet_unverified=sum(v is False for v in queries["verified"]),
                facet_missed=missed, facet_missed_share=missed / n if n else None,
                facet_transfers=held, facet_transfer_share=held / tried if tried else None)


def _transfer(q, pl, el, ids, friction, mesh, planar, faces=None):
    """Each found plan on the real surface (``transfers``, ``transfer_depth`` columns of
    ``q``, in place): its grasps with every finger moved to the closest point of the mesh
    ``mesh`` (vertices, faces) on its facet's side (:mod:`regrasp.continuous.transfer`; the normals of the elements
    ``el``, facets ``ids``), or with ``faces`` (each facet's mesh faces: elements of the
    surface) to the closest point of its facet's own faces. A polygon's edges are the
    object itself: its plans transfer as they are."""
    from ...continuous import transfer

    normals = None
    if not planar:  # by facet id
        normals = np.zeros((int(np.max(ids, initial=-1)) + 1, 3))
        normals[ids] = el.normal
    steps = {}
    for row in range(len(pl["query"])):
        ids = np.asarray(pl["facets"][row], dtype=np.int64)
        pos = np.asarray(pl["positions"][row], dtype=np.float64).reshape(len(ids), -1)
        steps.setdefault(pl["query"][row], []).append(
            (pl["step"][row], pl["action"][row], pos,
             None if normals is None else normals[ids], pl["depth"][row], ids))
    found = [i for i, f in enumerate(q["found"]) if f and q["query"][i] in steps]
    plans = [[(a, x) if n is None else (a, x, n) if faces is None else (a, x, n, e)
              for _, a, x, n, _, e in sorted(steps[q["query"][i]], key=lambda t: t[0])]
             for i in found]
    q["transfers"] = [None] * len(q["query"])
    q["transfer_depth"] = [None] * len(q["query"])
    if not planar and mesh is None:
        return
    if planar:
        ok = [True] * len(found)
        depth = [min(t[4] for t in steps[q["query"][i]]) for i in found]
    else:
        ok, depth, _ = transfer.transfer(*mesh, plans, friction["mu"], friction["cone_edges"],
                                         friction["margin"], el.center, el.radius, faces)
    for j, i in enumerate(found):
        q["transfers"][i] = bool(ok[j])
        q["transfer_depth"][i] = float(depth[j])


def _surface_share(mesh, bounds, ids):
    """The share of the mesh's (vertices, faces) area under the graph's elements (None: not
    elements of the surface)."""
    if bounds is None or mesh is None:
        return None
    v, f = mesh
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]),
                                axis=1)
    under = np.unique(np.concatenate([bounds[1][i] for i in ids] or [np.zeros(0, np.int64)]))
    return float(area[under].sum() / area.sum()) if area.sum() > 0 else None


def _landing_share(el, kept):
    """The share of the elements' area left to fingers once each region is cut to where its
    own faces lie under it (``kept``: the share of each one's area; None: not of the surface)."""
    if kept is None:
        return None
    size = el.sizes()
    return float((size * kept).sum() / size.sum()) if size.sum() > 0 else None


def run(src, in_facets, in_json, params, friction, seed, outs, out_json, user_queries=None,
        in_mesh=None, hand_cfg=None, user_hand=None):
    """The continuous switching graph, its coverage and switch-and-slide queries.

    ``in_facets``/``in_json`` are the segment stage's ``facets`` table and
    status (None for a polygon, read from ``src``). ``outs`` maps the names
    of :data:`OUTPUTS` (and for polygons ``facets``; ``timings`` if wanted) to paths.
    The ``timings`` hold the graph's ``pieces``, ``nodes`` and ``edges``, the
    ``coverage`` with the checks of the witnesses, each ``query`` and the ``total``.
    Random queries go from one node's witness grasp to another's; every plan is
    checked by the exact test (``verified``), and again on the real surface
    ``in_mesh`` (the decimated mesh; ``transfers``, :func:`_transfer`). The
    ``facet_stats`` row and the status carry the statistics, including the coverage
    of the sufficient conditions. The hand's constraints (``hand_cfg``, the object's
    ``user_hand``) are checked at every plan (:func:`regrasp.pipeline.answers.answer_continuous`).
    """
    from .. import answers
    from ...continuous import transfer
    from ...geometry import polygon

    status = read_json(in_json) if in_json else {"status": "ok", "source": src}
    meta = dict(params, friction=friction, seed=seed)

    def empty():
        for name, path in outs.items():
            if name != "timings":
                tables.write_table(tables.empty(name), path, params={"status": "rejected"})
        tables.write_timings(outs.get("timings"), "continuous", [])

    def work():
        t0 = time.perf_counter()
        v = polygon.read_polygon(src) if formats.is_polygon(src) else None
        el = _elements(in_facets, status, v)
        if len(el) < el.fingers:
            raise Rejected(f"{len(el)} facets: a {el.fingers}-finger grasp needs at least "
                           f"{el.fingers}")
        total = len(el)
        # with more than max_facets, the largest ones are the graph's elements
        # (fingers on the others are not planned: a smaller graph, still exact)
        el, ids, share, note = _largest(el, params["max_facets"])
        bounds = _bounds(in_facets) if status.get("facet_method") == "surface" else None
        # the real surface, read once (landing, the transfer check and the surface share)
        mesh = read_mesh_arrays(in_mesh) if in_mesh and v is None else None
        # elements of the surface: each one's cone narrowed by its deviation, its region
        # cut to where its own faces lie under it and a depth margin for their height,
        # so that each finger lands on its element's own faces within the certificate
        narrow = bounds[0][ids] if bounds is not None else np.zeros(len(el))
        kept = None
        if bounds is not None and mesh is not None:
            el, kept = transfer.landing_regions(el, *mesh, [bounds[1][i] for i in ids])
        t1 = time.perf_counter()
        g, cov = _build(el, params, friction, seed, narrow)
        t2 = time.perf_counter()
        pos = answers.node_positions(g)
        nodes, edges = tables.facet_graph_tables(g, ids, pos)
        tables.write_table(nodes, outs["facet_nodes"], params=meta)
        tables.write_table(edges, outs["facet_edges"], params=meta)
        hand = answers.hand_of(hand_cfg, user_hand, status.get("diagonal"),
                               None if v is not None else in_mesh,
                               v if v is not None else np.vstack(el.vertices))
        jobs, user_note = answers.continuous_jobs(g, pos, params["queries"], seed, user_queries,
                                                  hand)
        q, pl = answers.answer_continuous(g, jobs, ids, hand)
        times = q.pop("seconds")
        t3 = time.perf_counter()
        _transfer(q, pl, el, ids, friction, mesh, v is not None,
                  None if bounds is None else bounds[1])
        t_transfer = time.perf_counter() - t3
        tables.write_table(tables.table("facet_queries", q),
                           outs["facet_queries"], params=meta)
        tables.write_table(tables.table("facet_plans", pl),
                           outs["facet_plans"], params=meta)
        extra = {}
        if v is not None:
            extra = polygon.describe(v)
            if "facets" in outs:
                tables.write_table(tables.facets_table(*polygon.edge_facets(v)), outs["facets"],
                                   params=meta)
        # the coarse model's deviation from the surface (a polygon is its own model)
        coarse = (("polygon", 0.0) if v is not None else
                  (status.get("coarse_method"), status.get("coarse_error")))
        st = dict(_stats(g, cov, (len(el), total, share, note), q), coarse_method=coarse[0],
                  coarse_error=coarse[1], facet_user_query_error=user_note,
                  facet_method="polygon" if v is not None else status.get("facet_method",
                                                                          "coarse"),
                  facet_narrowing_deg=float(np.max(narrow, initial=0.0)),
                  facet_depth_margin=(float(el.delta.max(initial=0.0) * el.radius)
                                      if kept is not None else None),
                  facet_landing_share=_landing_share(el, kept),
                  facet_surface_share=_surface_share(mesh, bounds, ids))
        tables.write_table(tables.one_row("facet_stats", st), outs["facet_stats"], params=meta)
        gs = g.stats
        tables.write_timings(outs.get("timings"), "continuous", [
            ("pieces", None, gs["seconds_pieces"]), ("nodes", None, gs["seconds_nodes"]),
            ("edges", None, gs["seconds_edges"]),
            ("coverage", None, t2 - t1 - gs["seconds"]),
            *(("query", i, x) for i, x in enumerate(times)), ("transfer", None, t_transfer),
            ("total", None, time.perf_counter() - t0)])
        return dict(status, **extra, **st, seconds=time.perf_counter() - t0)

    guard("continuous", status, work, empty, out_json)
