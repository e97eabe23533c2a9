"""One object's discrete graph at many contacts, whole and sharded, as a user runs it.

Every case is the user's command, ``snakemake`` with ``contacts.count`` and
``graph.shards`` given by ``--config``, asked for the graph's two tables of one object
(the banana of the bundled dataset, alone in its own dataset folder, results in their own
folder). Sharded cases go through ``profiles/local-cluster``: every shard is its own
process, as on a cluster. Reported per case, from the run's own files:

- the command's wall time;
- every job's seconds and ``max_rss`` (Snakemake's benchmark files): the graph job, or
  each shard and the gather;
- the graph's figures (grasps, LP tests, subsets rejected without an LP);
- for a sharded case with a whole-graph case of the same contacts: whether the ``grasps``
  tables are identical row for row and the ``stats`` equal but for ``shards``.

The reference, measured in the same run: the kernel that runs an LP on every subset the
force condition leaves (``cache=0``) against the default, on one equal share of the
subsets (``--span-share``) of the largest case, in one process.

``--quick``: cases 40x1 and 40x2 with the workflow tests' small mesh and coarse CoACD
(:data:`QUICK`), the shards on the local executor (each job of ``local-cluster`` starts a
Snakemake of its own, 3 s apiece: most of a quick run; ``tests/test_executors.py`` runs
that profile), and a tenth of the subsets for the reference.

Usage::

    .venv/bin/python benchmarks/bench_scale.py [--cases 300x1,300x8,400x8]
        [--root /tmp/regrasp-scale] [--span-share 0.01] [--quick]

A case ``NxS`` is N contacts in S shards (S > 1 runs through ``local-cluster``, each
shard on one thread so that two run side by side on a 2-core machine: its seconds are
what one cluster core takes).
"""

import glob
import json
import math
import os
import shutil
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import Parser  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OBJECT = "011_banana"
#: ``--config`` entries of ``--quick`` besides the cases' own
QUICK = ["mesh={target_faces: 200}",
         "segment={resolution: 100, preprocess_resolution: 10, facet_faces: 16}"]


def run_case(root, n, shards, extra=(), cluster=True):
    """The user's command for one case; its figures."""
    data = os.path.join(root, "data")
    os.makedirs(data, exist_ok=True)
    src = os.path.join(REPO, "data", "objects", OBJECT + ".stl")
    shutil.copy(src, os.path.join(data, OBJECT + ".stl"))
    results = os.path.join(root, f"results-{n}x{shards}")
    shutil.rmtree(results, ignore_errors=True)
    targets = [f"{results}/grasps/object={OBJECT}/part-0.parquet",
               f"{results}/objects/{OBJECT}/graph_stats.parquet"]
    snakemake = os.path.join(os.path.dirname(sys.executable), "snakemake")
    cmd = [snakemake, *targets, "--cores", "2", "--config", f"dataset={data}",
           f"results={results}", f"contacts={{count: {n}}}", f"graph={{shards: {shards}}}",
           *extra]
    if shards > 1 and cluster:
        cmd += ["--profile", "profiles/local-cluster", "--set-threads", "graph_shard=1"]
    elif shards > 1:
        cmd += ["--set-threads", "graph_shard=1"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True)
    wall = time.perf_counter() - t0
    if proc.returncode:
        print(proc.stderr[-3000:], file=sys.stderr)
        raise SystemExit(f"case {n}x{shards} failed (exit {proc.returncode})")
    out = {"case": f"{n}x{shards}", "contacts": n, "subsets": math.comb(n, 4),
           "shards": shards, "wall_s": round(wall, 1), "results": results}
    out.update(job_figures(results))
    import pandas as pd

    st = pd.read_parquet(targets[1]).iloc[0]
    out.update({k: int(st[k]) for k in ("n_grasps", "n_edges", "n_components", "fc_tests",
                                        "pruned")})
    return out


def job_figures(results):
    """Seconds and max_rss (MB) of the graph job, and of every shard when sharded."""
    def read(path):
        with open(path) as f:
            row = f.read().splitlines()[1].split("\t")
        return round(float(row[0]), 1), round(float(row[2]), 0)

    out = {}
    s, rss = read(glob.glob(f"{results}/benchmarks/graph/{OBJECT}.tsv")[0])
    out["graph_job_s"], out["graph_job_max_rss_mb"] = s, rss
    shards = sorted(glob.glob(f"{results}/benchmarks/graph_shard/{OBJECT}/*.tsv"),
                    key=lambda p: int(os.path.basename(p).split("-")[0]))
    if shards:
        figs = [read(p) for p in shards]
        out["shard_s"] = [f[0] for f in figs]
        out["shard_max_rss_mb"] = [f[1] for f in figs]
    return out


def same_tables(a, b):
    """Whether two runs' ``grasps`` are identical row for row (read in batches) and their
    ``stats`` equal but for ``shards``."""
    import pandas as pd
    import pyarrow.parquet as pq

    fa = pq.ParquetFile(f"{a}/grasps/object={OBJECT}/part-0.parquet")
    fb = pq.ParquetFile(f"{b}/grasps/object={OBJECT}/part-0.parquet")
    if fa.metadata.num_rows != fb.metadata.num_rows:
        return False
    for x, y in zip(fa.iter_batches(1 << 20), fb.iter_batches(1 << 20)):
        if not x.equals(y):
            return False
    timing = ["shards"]  # the job count; times are in timings/
    sa = pd.read_parquet(f"{a}/objects/{OBJECT}/graph_stats.parquet").drop(columns=timing)
    sb = pd.read_parquet(f"{b}/objects/{OBJECT}/graph_stats.parquet").drop(columns=timing)
    return sa.equals(sb)


def reference(results, share):
    """LP on every subset the force condition leaves (cache=0) against the default, on
    one share of the subsets of a case's contacts, in this process."""
    from regrasp.discrete import switching
    from regrasp.pipeline.io import tables

    points, normals, center, radius = tables.read_contacts(
        f"{results}/contacts/object={OBJECT}/part-0.parquet")
    w, d, _ = switching.graph_wrenches(points, normals, center=center, radius=radius)
    parts = max(1, round(1 / share))
    span = switching.shard_spans(len(w), d, parts)[parts // 2]
    switching.enumerate_grasps(w[:8], d)  # load the kernels
    switching.enumerate_grasps(w[:8], d, cache=0)
    out = {"share": round(1 / parts, 4), "subsets": span[1] - span[0]}
    for name, cache in (("lp_every_subset", 0), ("default", 8)):
        t0 = time.perf_counter()
        g, depth, tests = switching.enumerate_grasps(w, d, span=span, cache=cache)
        out[name] = {"s": round(time.perf_counter() - t0, 2), "lp_tests": int(tests),
                     "grasps": int(len(g))}
        out[name + "_arrays"] = (g, depth)
    same = all(np.array_equal(a, b) for a, b in zip(out.pop("lp_every_subset_arrays"),
                                                      out.pop("default_arrays")))
    out["same_grasps_and_depths"] = same
    out["speedup"] = round(out["lp_every_subset"]["s"] / out["default"]["s"], 2)
    return out


def main():
    ap = Parser(description=__doc__.split("\n")[0])
    ap.sized("--cases", full="300x1,300x8,400x8", quick="40x1,40x2")
    ap.add_argument("--root", default="/tmp/regrasp-scale")
    ap.sized("--span-share", type=float, full=0.01, quick=0.1)
    a = ap.parse_args()
    cases = [tuple(int(x) for x in c.split("x")) for c in a.cases.split(",")]
    out = []
    for n, shards in cases:
        fig = run_case(a.root, n, shards, QUICK if a.quick else (), cluster=not a.quick)
        whole = [c for c in out if c["contacts"] == n and c["shards"] == 1]
        if shards > 1 and whole:
            fig["same_tables_as_" + whole[0]["case"]] = same_tables(whole[0]["results"],
                                                                    fig["results"])
        out.append(fig)
        print(json.dumps(fig), flush=True)
    largest = max(out, key=lambda c: c["contacts"])
    print(json.dumps({"reference": reference(largest["results"], a.span_share)}), flush=True)


if __name__ == "__main__":
    main()
