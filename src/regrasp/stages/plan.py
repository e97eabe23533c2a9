"""Stage ``plan``: random and user regrasp queries on the object's discrete graph."""

import time

import numpy as np

from .. import tables
from ..files import read_json
from ..status import guard


def run(in_contacts, in_grasps, in_stats, in_json, plans_cfg, seed, user_queries,
        out_queries, out_plans, out_json):
    """Answer ``plans.queries`` random queries and the user's (``<name>.queries.csv``).

    The ``queries`` table has the core columns plus ``source`` (``random`` or
    ``user:<id>``), the snap distances of user queries, the plan's weakest
    score (``bottleneck``), the Ferrari-Canny ``epsilon`` of its weakest
    grasp, and ``verified``: every grasp of the plan passed the exact test
    (HiGHS) again (:func:`regrasp.answers.answer_discrete`).
    """
    import pyarrow as pa

    from .. import answers, contact

    status = read_json(in_json)

    def empty():
        tables.write_table(tables.empty("object_queries"), out_queries,
                           params={"status": "rejected"})
        tables.write_table(tables.empty("plans"), out_plans, params={"status": "rejected"})

    def work():
        t0 = time.perf_counter()
        graph = tables.read_graph(in_grasps, in_stats)
        points, normals, center, radius = tables.read_contacts(in_contacts)
        jobs, user_note = answers.discrete_jobs(graph, points, plans_cfg, seed, user_queries)
        p = graph.params
        w = contact.primitive_wrenches(points, normals, mu=p["mu"], edges=p["cone_edges"],
                                       margin=p["margin"], center=center, radius=radius)
        qcols, pcols = answers.answer_discrete(graph, w, jobs, plans_cfg)
        meta = dict(plans_cfg, seed=seed)
        tables.write_table(pa.table(qcols, schema=tables.schema("object_queries")), out_queries,
                           params=meta)
        tables.write_table(pa.table(pcols, schema=tables.schema("plans")), out_plans,
                           params=meta)
        switches = [v for v, f in zip(qcols["switches"], qcols["found"]) if f]
        return dict(status, queries=len(qcols["query"]), found=int(sum(qcols["found"])),
                    unverified=sum(v is False for v in qcols["verified"]),
                    switches_median=float(np.median(switches)) if switches else None,
                    user_query_error=user_note, seconds=time.perf_counter() - t0)

    guard("plan", status, work, empty, out_json)
