"""The whole pipeline on a dataset folder, as a user runs it, and what it found.

Runs ``snakemake --cores N`` with the default config on FOLDER (results in their own
folder), timed by the wall clock of the command, then reports from the run's own files:

- per stage: jobs, median and max seconds, max ``max_rss`` (Snakemake's benchmark files);
- the total wall time, and the core-seconds of all jobs (what a cluster bills);
- the rejected objects and their reasons (``summary.parquet``);
- the distribution of components per object and of switches (switch-only) and lifts per
  plan (``summary``, ``queries``);
- the slowest objects, with the stage that took most of their time.

Usage::

    .venv/bin/regrasp add-ycb --all --to /tmp/ycb
    .venv/bin/python benchmarks/bench_dataset.py /tmp/ycb [--cores 2] [--results DIR]
        [--report-only] [--config KEY=VALUE ...] [--quick]

The reference it measures against is the bundled dataset: run it on ``data/objects`` in
the same session to compare per-object figures.

``--quick`` runs the workflow with the small config of the workflow tests (:data:`QUICK`:
12 contacts, 200 faces, coarse CoACD, few coverage samples and queries) before any
``--config`` entry, which wins key by key; a folder of one small object then takes
seconds.
"""

import glob
import json
import os
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import Parser  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: ``--config`` entries of ``--quick`` (those of tests/_workflow.py's FAST)
QUICK = ["contacts={count: 12}", "mesh={target_faces: 200}",
         "segment={resolution: 100, preprocess_resolution: 10, facet_faces: 16}",
         "continuous={coverage_samples: 300, queries: 3}", "plans={queries: 4}",
         "slides={radius: 2.0}"]


def run(folder, results, cores, extra):
    """The user's command; its wall time in seconds and its exit code."""
    snakemake = os.path.join(os.path.dirname(sys.executable), "snakemake")
    cmd = [snakemake, "--cores", str(cores), "--config", f"dataset={folder}",
           f"results={results}", *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True)
    wall = time.perf_counter() - t0
    if proc.returncode:
        print(proc.stderr[-3000:], file=sys.stderr)
    return wall, proc.returncode


def jobs(results):
    """Every job's (stage, object, seconds, max_rss MB) from the benchmark files."""
    out = []
    for path in glob.glob(os.path.join(results, "benchmarks", "**", "*.tsv"), recursive=True):
        rel = os.path.relpath(path, os.path.join(results, "benchmarks"))
        parts = rel[:-4].split(os.sep)
        stage, name = (parts[0], parts[1]) if len(parts) > 1 else (parts[0], "")
        with open(path) as f:
            row = f.read().splitlines()[1].split("\t")
        out.append((stage, name, float(row[0]), float(row[2]) if row[2] != "-" else np.nan))
    return out


def report(results, wall=None):
    import pandas as pd

    js = pd.DataFrame(jobs(results), columns=["stage", "object", "s", "max_rss"])
    stages = {st: {"jobs": int(len(g)), "total_s": round(float(g.s.sum()), 1),
                   "median_s": round(float(g.s.median()), 2),
                   "max_s": round(float(g.s.max()), 2),
                   "slowest": g.sort_values("s").object.iloc[-1],
                   "max_rss_mb": round(float(g.max_rss.max()), 0)}
              for st, g in js.groupby("stage")}
    per = js[js.object != ""].groupby("object")
    slow = per.s.sum().sort_values(ascending=False).head(8)
    slowest = [{"object": o, "seconds": round(float(t), 1),
                "largest_stage": js[js.object == o].sort_values("s").stage.iloc[-1],
                "its_seconds": round(float(js[js.object == o].s.max()), 1)}
               for o, t in slow.items()]
    s = pd.read_parquet(os.path.join(results, "summary.parquet"))
    rejected = s[s.status != "ok"][["object", "reason"]].to_dict("records")
    why = s.set_index("object")
    for row in slowest:  # what the slow stage grew with
        if row["object"] in why.index:
            r = why.loc[row["object"]]
            row.update({k: (int(r[k]) if pd.notna(r[k]) else None)
                        for k in ("faces_in", "parts", "facets", "n_grasps", "slide1_edges")
                        if k in r})
    out = {"wall_s": None if wall is None else round(wall, 1), "objects": int(len(s)),
           "ok": int((s.status == "ok").sum()), "rejected": rejected,
           "job_seconds": round(float(js.s.sum()), 1), "stages": stages,
           "slowest_objects": slowest}
    comp = s.n_components.dropna()
    if len(comp):
        out["components"] = {"median": float(comp.median()), "max": int(comp.max()),
                             "one": int((comp == 1).sum()), "objects": int(len(comp))}
    qpath = os.path.join(results, "queries")
    if os.path.isdir(qpath):
        q = pd.read_parquet(qpath)
        found = q[q.found]
        out["queries"] = {"asked": int(len(q)), "found": int(len(found)),
                          "verified": int(found.verified.fillna(False).sum())}
        for col in ("switch_only", "lifts", "switches"):
            if col in found and len(found):
                counts = found[col].dropna().astype(int).value_counts().sort_index()
                out["queries"][col] = {int(k): int(v) for k, v in counts.items()}
    return out


def main():
    ap = Parser(description=__doc__.split("\n")[0],
                quick="the workflow tests' small config (contacts.count=12, "
                      "mesh.target_faces=200, ...), before any --config entry")
    ap.add_argument("folder")
    ap.add_argument("--results", help="results folder (default: /tmp/regrasp-<folder name>)")
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--report-only", action="store_true", help="report on an earlier run")
    ap.add_argument("--config", nargs="*", default=[], help="extra --config entries")
    a = ap.parse_args()
    folder = os.path.abspath(a.folder)
    results = os.path.abspath(a.results or os.path.join(
        "/tmp", "regrasp-" + os.path.basename(folder.rstrip("/"))))
    wall = None
    if not a.report_only:
        wall, rc = run(folder, results, a.cores, (QUICK if a.quick else []) + a.config)
        if rc and not os.path.exists(os.path.join(results, "summary.parquet")):
            raise SystemExit(f"the run failed (exit {rc}) and wrote no summary")
    print(json.dumps(report(results, wall), indent=1, default=str))


if __name__ == "__main__":
    main()
