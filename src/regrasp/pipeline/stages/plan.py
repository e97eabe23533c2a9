"""Stage ``plan``: random and user regrasp queries on the object's discrete graph."""

import time

import numpy as np

from ..io import tables
from ..io.arrow import numpy_column, read_parquet
from ..io.artifacts import read_json, read_npz
from ..status import guard


def run(in_contacts, in_grasps, in_stats, in_json, plans_cfg, seed, user_queries, out_queries,
        out_plans, out_json, *, hand_cfg, out_paths, out_timings=None, slides=None,
        in_mesh=None, user_hand=None):
    """Answer ``plans.queries`` random queries and the user's (``<name>.queries.csv``).

    The ``queries`` table has the core columns plus ``source`` (``random`` or
    ``user:<id>``), the snap distances of user queries, the plan's weakest
    score (``bottleneck``), the Ferrari-Canny ``epsilon`` of its weakest
    grasp, ``verified``: every grasp of the plan passed the exact test
    (HiGHS) again (:func:`regrasp.pipeline.answers.answer_discrete`), and the slide
    columns. ``slides`` is the slides stage's output, a dict ``npz``, ``status``
    (its files) and ``cfg`` (the config section), or None when there is none: when
    its status is ok and the objective is ``robust`` or ``lifts``, plans mix switches and slides,
    and every slide sample goes to the ``plan_paths`` table. The ``timings`` hold each
    ``query`` (its plan and the exact re-checks) and the ``total``. The hand's
    constraints (``hand_cfg``'s, or those of ``user_hand``, the object's
    ``<name>.hand.yaml``) hold in every plan; ``in_mesh`` (the decimated surface) gives
    the table's lowest point.
    """
    from .. import answers
    from ...grasp import contact

    status = read_json(in_json)
    slides_status = read_json(slides["status"]) if slides else {"status": "off"}

    def empty():
        for name, out in (("object_queries", out_queries), ("plans", out_plans),
                          ("plan_paths", out_paths)):
            tables.write_table(tables.empty(name), out, params={"status": "rejected"})
        tables.write_timings(out_timings, "plan", [])

    def work():
        t0 = time.perf_counter()
        graph = tables.read_graph(in_grasps, in_stats)
        points, normals, center, radius = tables.read_contacts(in_contacts)
        hand = answers.hand_of(hand_cfg, user_hand, status.get("diagonal"), in_mesh, points)
        jobs, user_note = answers.discrete_jobs(graph, points, plans_cfg, seed, user_queries,
                                                hand)
        p = graph.params
        w = contact.primitive_wrenches(points, normals, mu=p["mu"], edges=p["cone_edges"],
                                       margin=p["margin"], center=center, radius=radius)
        sg = None
        if slides_status.get("status") == "ok":
            sg = slide_graph(graph, read_npz(slides["npz"]), in_contacts, slides["cfg"],
                             hand_cfg, (points, normals, center, radius), hand)
        qcols, pcols, paths = answers.answer_discrete(graph, w, jobs, plans_cfg, sg, hand_cfg,
                                                      constraints=hand, points=points)
        times = qcols.pop("seconds")
        budget = qcols.pop("budget")
        meta = dict(plans_cfg, seed=seed, spare_finger=hand_cfg["spare_finger"])
        for name, cols, out in (("object_queries", qcols, out_queries),
                                ("plans", pcols, out_plans), ("plan_paths", paths, out_paths)):
            tables.write_table(tables.table(name, cols), out, params=meta)
        found = np.array(qcols["found"], bool)
        switches = [v for v, f in zip(qcols["switches"], found) if f]
        saved = [o - li for o, li, f in zip(qcols["switch_only"], qcols["lifts"], found)
                 if f and o is not None and li is not None]
        done = dict(status, queries=len(qcols["query"]), found=int(found.sum()),
                     unverified=sum(v is False for v in qcols["verified"]),
                     switches_median=float(np.median(switches)) if switches else None,
                     **answers.held_counts(graph, hand, points), hand=_drawn(hand),
                     robust_budget=int(sum(budget)),
                     **_medians(qcols, found),
                     slides_status=slides_status.get("status"),
                     slides_reason=slides_status.get("reason"),
                     slide1_edges=slides_status.get("slide1_edges"),
                     slide_plans=int(sum((v or 0) > 0 for v in qcols["slides"])),
                     uncertified=int(sum(c is False for c, f in zip(qcols["certified"], found)
                                         if f)),
                     lifts_saved=int(sum(saved)), fewer_lifts=int(sum(x > 0 for x in saved)),
                     slide2_checked=sg.two_checked if sg else None,
                     slide2_valid=sg.two_valid if sg else None,
                     user_query_error=user_note)
        tables.write_timings(out_timings, "plan",
                             [*(("query", i, x) for i, x in enumerate(times)),
                              ("total", None, time.perf_counter() - t0)])
        return done

    guard("plan", status, work, empty, out_json)


def _drawn(hand):
    """What the viewer draws of the hand: its keep-out planes and its table (None without)."""
    if hand is None:
        return None
    return {"keep_out": hand.planes.tolist(),
            "table_up": None if hand.up is None else hand.up.tolist(),
            "table_floor": None if hand.up is None else float(hand.floor),
            "min_separation": float(hand.separation)}


def _medians(qcols, found):
    """The median ``safety`` and ``interior_mu`` of the found plans (None without any)."""
    out = {}
    for key in ("safety", "interior_mu"):
        v = [x for x, f in zip(qcols[key], found) if f and x is not None]
        out[f"{key}_median"] = float(np.median(v)) if v else None
    return out


def slide_graph(graph, arrays, in_contacts, slides_cfg, hand_cfg, contacts, hand=None):
    """The :class:`~regrasp.discrete.slides.plans.SlideGraph` of the slides stage's arrays.

    ``contacts`` are the ``contacts`` table's points, normals, centre and radius (read by
    the caller); their faces are read here.
    """
    from ...discrete.slides import edges, paths, plans as plan

    points, normals, center, radius = contacts
    face = np.array(numpy_column(read_parquet(in_contacts, columns=["face"])["face"]))
    sp = paths.SlidePaths.from_arrays(arrays, points, normals, face, arrays["face_normals"],
                                      slides_cfg["step"], graph.params, center, radius)
    e = edges.SlideEdges(arrays["a"], arrays["b"], arrays["path"], 0, len(graph.grasps))
    return plan.SlideGraph(graph, sp, e, spare_finger=hand_cfg["spare_finger"],
                           two_finger=slides_cfg["two_finger"], hand=hand)
