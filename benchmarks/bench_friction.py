"""The cost of every grasp's critical friction, against the enumeration it follows.

For n contacts on a YCB object (default: the banana, n = 60 and 150), in this process:
the graph's enumeration (the reference: what the graph stage did before ``mu_min``), then
``friction.mu_min`` over all its grasps with the default sweep levels, then the sweep
table. Prints both times, their ratio, the tests per grasp, and the check of a random
sample against HiGHS (force closure at ``mu_min``, not at ``mu_min / (1 + REL)``).
``--quick``: n = 40 and 60, 50 grasps checked.

    .venv/bin/python benchmarks/bench_friction.py [--sizes 60,150] [--check 200] [--quick]
"""

import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import Parser, real_contacts  # noqa: E402

SWEEP = (0.1, 0.2, 0.3, 0.4)


def one(n, check, obj):
    from regrasp.discrete import friction
    from regrasp.grasp import closure, contact
    from regrasp.discrete import switching

    points, normals, fname = real_contacts(n, obj)
    small = switching.SwitchingGraph.from_contacts(points[:12], normals[:12])
    friction.mu_min(points[:12], normals[:12], small.grasps, 0.5, 8, 0.01)  # load kernels
    t0 = time.perf_counter()
    graph = switching.SwitchingGraph.from_contacts(points, normals)
    t1 = time.perf_counter()
    p = graph.params
    counts = {}
    m = friction.mu_min(points, normals, graph.grasps, p["mu"], p["cone_edges"], p["margin"],
                        sweep=SWEEP, counts=counts)
    t2 = time.perf_counter()
    levels = friction.levels(SWEEP, p["mu"])
    rows = friction.sweep(graph.n_points, graph.d, lambda: iter([(graph.grasps, m)]), levels,
                          top=(p["mu"], graph.stats()))
    t3 = time.perf_counter()
    rng = np.random.default_rng(0)
    center, radius = contact.frame(contact.check_contacts(points, normals)[0])
    bad = 0
    for i in rng.choice(len(m), min(check, len(m)), replace=False):
        if m[i] == 0:
            continue
        at, below = (closure.fc_reference(contact.grasp_wrenches(
            contact.primitive_wrenches(points, normals, mu=x, edges=p["cone_edges"],
                                       margin=p["margin"], center=center, radius=radius),
            graph.grasps[i]))[0] for x in (m[i], m[i] / (1 + friction.REL)))
        bad += not (at and not below)
    return {"n": n, "object": fname, "grasps": len(m), "enumeration_s": round(t1 - t0, 2),
            "mu_min_s": round(t2 - t1, 2), "ratio": round((t2 - t1) / (t1 - t0), 2),
            "sweep_s": round(t3 - t2, 2), "searched": counts.get("searched", 0),
            "kernel_tests_per_searched": round(counts.get("kernel_tests", 0)
                                               / max(1, counts.get("searched", 0)), 2),
            "highs": counts.get("highs", 0), "mu_min_median": float(np.median(m)),
            "sweep_grasps": rows["n_grasps"], "sweep_largest": rows["largest_component"],
            "checked": min(check, len(m)), "not_critical_by_highs": bad}


def main():
    ap = Parser(description=__doc__.splitlines()[0])
    ap.sized("--sizes", full="60,150", quick="40,60")
    ap.sized("--check", type=int, full=200, quick=50)
    ap.add_argument("--object", default="011_banana")
    args = ap.parse_args()
    for n in (int(x) for x in args.sizes.split(",")):
        print(json.dumps(one(n, args.check, args.object)), flush=True)


if __name__ == "__main__":
    main()
