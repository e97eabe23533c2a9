"""Robust plans: the friction a plan needs, what robustness costs, and the query time.

For every object of a finished run (``make run``'s ``results/``: its contacts, grasps
with ``mu_min``, and slide paths and edges), the script answers the same queries as the
plan stage (``plans.queries`` random ones, the stage's seed) twice in the same run, with
the pipeline's own code (:func:`regrasp.pipeline.answers.answer_discrete`, the exact
HiGHS re-check of every plan included):

- ``robust`` (the default objective): the least friction inside the plan, then fewest
  lifts, then shortest slides;
- ``lifts`` (the default before it, the reference): fewest lifts, then shortest slides.

Per object and objective: the median and 90th percentile of ``interior_mu``, the share
of plans whose ``plan_mu`` is ``bound_mu`` (within the ``mu_min`` bracket, ``2^-14``)
among the queries whose ends the graph at ``bound_mu`` joins (all of them when lifts are
free), the median ``safety``, the median lifts and slide length, and the query time
(median, 90th percentile: each query's plan, margins and HiGHS re-check), and the search's
own time (the same queries, the search alone, on a slide graph with no slide level known).

``--quick``: one YCB object (the bowl, 40 contacts, 6 queries), prepared in process as
``bench_slides.py`` does (no run needed).

Usage::

    .venv/bin/python benchmarks/bench_plans.py [--results results] [--queries 20]
        [--quick]
"""

import glob
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import Parser  # noqa: E402

REL = 2.0 ** -14


def from_results(results, name, slides_cfg, hand_cfg):
    """The plan stage's graph and slide graph of one object of a finished run."""
    from regrasp.pipeline.io import tables
    from regrasp.pipeline.io.artifacts import read_npz
    from regrasp.pipeline.stages.plan import slide_graph

    obj = os.path.join(results, "objects", name)
    contacts = glob.glob(os.path.join(results, "contacts", f"object={name}", "*.parquet"))[0]
    grasps = glob.glob(os.path.join(results, "grasps", f"object={name}", "*.parquet"))[0]
    graph = tables.read_graph(grasps, os.path.join(obj, "graph_stats.parquet"))
    pts, nrm, center, radius = tables.read_contacts(contacts)
    sg = slide_graph(graph, read_npz(os.path.join(obj, "slides.npz")), contacts, slides_cfg,
                     hand_cfg, (pts, nrm, center, radius))
    return graph, sg


def quick_object():
    """The bowl at 40 contacts, as bench_slides.py prepares it, with its slide graph."""
    from bench_slides import FRICTION, SLIDES, prepare
    from regrasp.discrete import friction, switching
    from regrasp.discrete.slides import edges, geodesics, plans as splan

    _, mesh, p, n, face, center, radius = prepare("024_bowl", 40)
    graph = switching.SwitchingGraph.from_contacts(p, n, center=center, radius=radius,
                                                   **FRICTION)
    graph.mu_min = friction.mu_min(p, n, graph.grasps, center=center, radius=radius,
                                   **FRICTION)
    surf = geodesics.Surface(mesh.vertices, mesh.faces, p, face)
    sp, e, _ = edges.build(graph, surf, n, SLIDES, FRICTION, center, radius)
    return graph, splan.SlideGraph(graph, sp, e)


def search_ms(sg, jobs, objective):
    """Each query's search alone (no re-check, no margins), in ms, levels computed by an
    earlier search of the same object kept (as in the plan stage)."""
    import time

    from regrasp.discrete.slides import plans as splan, robust

    out = []
    for _, s, g, *_ in jobs:
        t0 = time.perf_counter()
        if objective == "robust":
            robust.robust(sg, s, g)
        else:
            splan.plan(sg, s, g)
        out.append(1e3 * (time.perf_counter() - t0))
    return np.array(out)


def measure(name, graph, sg, queries, seed):
    from regrasp.discrete.slides import plans as splan
    from regrasp.pipeline import answers

    jobs, _ = answers.discrete_jobs(graph, sg.sp.points, {"queries": queries}, seed)
    w = sg.sp.state_wrenches(sg.sp.points, sg.sp.normals)
    row = {"object": name, "grasps": len(graph.grasps), "queries": len(jobs)}
    # the searches alone first, on a fresh slide graph (no slide level known yet)
    fresh = splan.SlideGraph(graph, sg.sp, sg.edges)
    alone = {o: search_ms(fresh, jobs, o) for o in ("robust", "lifts")}
    for objective in ("robust", "lifts"):
        q, _, _ = answers.answer_discrete(graph, w, jobs, {"objective": objective,
                                                           "extra_switches": None}, sg)
        found = np.array(q["found"], bool)
        pick = (lambda key: np.array([v for v, f in zip(q[key], found) if f], float))
        interior, plan_mu, bound = pick("interior_mu"), pick("plan_mu"), pick("bound_mu")
        secs = np.array(q["seconds"]) * 1e3
        row[objective] = {
            "found": int(found.sum()), "verified": int(sum(v is True for v in q["verified"])),
            "interior_mu_median": round(float(np.median(interior)), 4),
            "interior_mu_p90": round(float(np.percentile(interior, 90)), 4),
            "plan_mu_is_bound_share": round(float(np.mean(plan_mu <= bound * (1 + REL))), 3),
            "safety_median": round(float(np.median(pick("safety"))), 2),
            "lifts_median": float(np.median(pick("lifts"))),
            "slide_length_median": round(float(np.median(pick("slide_length"))), 4),
            "query_ms_median": round(float(np.median(secs)), 1),
            "query_ms_p90": round(float(np.percentile(secs, 90)), 1),
            "search_ms_median": round(float(np.median(alone[objective])), 1),
            "search_ms_p90": round(float(np.percentile(alone[objective], 90)), 1),
        }
    return row


def main():
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="results")
    ap.add_argument("--queries", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rows = []
    if args.quick:
        graph, sg = quick_object()
        rows.append(measure("024_bowl", graph, sg, 6, args.seed))
    else:
        import yaml

        cfg = yaml.safe_load(open(os.path.join(os.path.dirname(__file__), "..",
                                               "config.yaml")))
        names = sorted(os.path.basename(p)[len("object="):] for p in
                       glob.glob(os.path.join(args.results, "grasps", "object=*")))
        if not names:
            sys.exit(f"{args.results}: no finished run here (make run first)")
        for name in names:
            if not os.path.exists(os.path.join(args.results, "objects", name, "slides.npz")):
                continue
            graph, sg = from_results(args.results, name, cfg["slides"], cfg["hand"])
            rows.append(measure(name, graph, sg, args.queries, args.seed))
    for r in rows:
        print(json.dumps(r), flush=True)
    for objective in ("robust", "lifts"):
        med = [r[objective]["interior_mu_median"] for r in rows]
        ms = [r[objective]["query_ms_median"] for r in rows]
        print(f"{objective:7s} interior_mu median over objects {np.median(med):.3f}; "
              f"query median of medians {np.median(ms):.0f} ms")


if __name__ == "__main__":
    main()
