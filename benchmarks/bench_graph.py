"""Whole discrete switching graphs of a real object, and plan query times.

For n = 50, 100, 150, 200 contacts sampled on a YCB object, each graph is
built in a fresh process (so its peak memory is its own) on all cores; for
n = 150 (``--plans-at``) the script also times regrasp plan queries. ``--quick``:
n = 50 and 100, 20 plan queries at n = 100. Usage:

    .venv/bin/python benchmarks/bench_graph.py [--sizes 50,100,150,200] [--queries 200]
        [--plans-at 150] [--quick]
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import Parser, real_contacts  # noqa: E402


def one(n, queries, obj):
    import resource

    from regrasp.discrete import search, switching

    points, normals, fname = real_contacts(n, obj)
    # warm the compiled kernels (loads the on-disk cache; compiles on a first run)
    switching.SwitchingGraph.from_contacts(points[:8], normals[:8])
    t0 = time.perf_counter()
    graph = switching.SwitchingGraph.from_contacts(points, normals)
    wall = time.perf_counter() - t0
    st = graph.stats()
    out = {"n": n, "object": fname, "wall": wall, "n_grasps": st["n_grasps"],
           "n_edges": st["n_edges"], "n_components": st["n_components"],
           "fc_tests": st["fc_tests"],
           "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    if queries:
        q = search.random_queries(graph, queries, seed=0)
        times, switches = [], []
        for s, g in q:
            t0 = time.perf_counter()
            p = search.plan_rows(graph, int(s), int(g))
            times.append(time.perf_counter() - t0)
            switches.append(p.switches)
        times = np.array(times) * 1e3
        out.update(plan_ms_median=float(np.median(times)), plan_ms_p90=float(np.percentile(times, 90)),
                   plan_ms_max=float(times.max()), plan_switches_mean=float(np.mean(switches)))
        times = []
        for s, g in q[:20]:
            t0 = time.perf_counter()
            search.plan_rows(graph, int(s), int(g), objective="widest")
            times.append(time.perf_counter() - t0)
        out["widest_ms_median"] = float(np.median(times) * 1e3)
    print(json.dumps(out))


def main():
    ap = Parser(description=__doc__.splitlines()[0])
    ap.sized("--sizes", full="50,100,150,200", quick="50,100")
    ap.sized("--queries", type=int, full=200, quick=20, help="plan queries timed")
    ap.sized("--plans-at", type=int, full=150, quick=100, help="the n whose plans are timed")
    ap.add_argument("--object", default="011_banana")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--q", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        return one(args.one, args.q, args.object)
    import math

    print(f"{'n':>5} {'C(n,4)':>12} {'FC grasps':>11} {'edges':>14} {'comp':>5} "
          f"{'wall s':>8} {'peak MB':>8} {'us/quad':>8}")
    rows = []
    for n in (int(v) for v in args.sizes.split(",")):
        cmd = [sys.executable, __file__, "--one", str(n), "--object", args.object,
               "--q", str(args.queries if n == args.plans_at else 0)]
        res = subprocess.run(cmd, capture_output=True, text=True, check=True)
        r = json.loads(res.stdout.strip().splitlines()[-1])
        rows.append(r)
        print(f"{n:5d} {math.comb(n, 4):12,d} {r['n_grasps']:11,d} {r['n_edges']:14,d} "
              f"{r['n_components']:5d} {r['wall']:8.2f} {r['peak_mb']:8.0f} "
              f"{r['wall'] / math.comb(n, 4) * 1e6:8.3f}", flush=True)
    for r in rows:
        if "plan_ms_median" in r:
            print(f"plans on the n = {r['n']} graph ({args.queries} random queries): median "
                  f"{r['plan_ms_median']:.2f} ms, p90 {r['plan_ms_p90']:.2f} ms, max "
                  f"{r['plan_ms_max']:.2f} ms, mean switches {r['plan_switches_mean']:.2f}; "
                  f"widest-path median {r['widest_ms_median']:.1f} ms")


if __name__ == "__main__":
    main()
