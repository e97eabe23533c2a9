"""Real Snakemake runs in temporary folders: the workspace, the small datasets, the
documented table schemas and the helpers the workflow tests share.

Every run uses the repository's Snakefile with ``-d <tmp>`` and a config whose ``dataset``
and ``results`` are absolute paths inside the temporary folder, so nothing of the
repository's ``data/`` or ``results/`` is touched. The parameters keep each job small
(12 contacts, 200 faces, coarse CoACD, 4 queries). The runs that many tests read are made
once per test session (``tests/conftest.py``).
"""
import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from regrasp.geometry import shapes

REPO = Path(__file__).resolve().parents[1]
SNAKEFILE = REPO / "Snakefile"
SUBMIT = REPO / "workflow" / "scripts" / "local_submit.sh"
SNAKEMAKE = Path(sys.executable).with_name("snakemake")
if not SNAKEMAKE.exists():  # pragma: no cover - a venv always has it beside python
    SNAKEMAKE = Path(shutil.which("snakemake") or "snakemake")
TIMEOUT = 900

COUNT, FACES, QUERIES = 12, 200, 4
FAST = {
    "seed": 0,
    "mesh": {"target_faces": FACES},
    "segment": {"resolution": 100, "preprocess_resolution": 10, "facet_faces": 16},
    # at most 12 facets: the ball's 32 would make 35,960 tuples (30 s a run)
    "continuous": {"coverage_samples": 300, "queries": 3, "max_facets": 12},
    "contacts": {"count": COUNT},
    "plans": {"queries": QUERIES},
    # 12 contacts are far apart: let them slide to their neighbours all the same
    "slides": {"radius": 2.0},
}
STAGES = ("load", "decimate", "segment", "sample", "continuous", "graph", "slides", "plan")
OBJECT_RULES = STAGES + ("draw",)
TABLES = ("contacts", "grasps", "sweep", "stats", "queries", "plans", "plan_paths", "facets",
          "facet_nodes",
          "facet_edges", "facet_queries", "facet_plans", "facet_stats")
# the tables of a 2D object (no discrete chain)
POLYGON_TABLES = ("facets", "facet_nodes", "facet_edges", "facet_queries", "facet_plans",
                  "facet_stats")

# README "Outputs" and docs/design.md §8, written out here
F64, I32, I64 = pa.float64(), pa.int32(), pa.int64()
LIST_I32 = pa.list_(pa.int32())
TYPES = {
    "contacts": {"point": I32, "x": F64, "y": F64, "z": F64, "nx": F64, "ny": F64, "nz": F64},
    "grasps": {"grasp": I64, "points": LIST_I32, "component": I32, "score": F64,
               "mu_min": F64},
    "sweep": {"mu": F64, "n_grasps": I64, "n_edges": I64, "n_components": I64,
              "largest_component": I64},
    "stats": {"n_points": I64, "n_grasps": I64, "n_edges": I64, "n_components": I64,
              "largest_component": I64, "fc_tests": I64},
    "queries": {"query": I32, "start": LIST_I32, "goal": LIST_I32, "found": pa.bool_(),
                "switches": I32, "reason": pa.string(), "source": pa.string(),
                "start_snap": F64, "goal_snap": F64, "bottleneck": F64, "epsilon": F64,
                "verified": pa.bool_(), "slides": I32, "lifts": I32,
                "slide_length": F64, "certified": pa.bool_(), "switch_only": I32,
                "plan_mu": F64, "interior_mu": F64, "bound_mu": F64, "safety": F64},
    "plans": {"query": I32, "step": I32, "action": pa.string(), "release": I32, "place": I32,
              "points": LIST_I32, "score": F64, "slide_from": LIST_I32, "slide_to": LIST_I32,
              "path": I32},
    "plan_paths": {"query": I32, "path": I32, "step": I32, "positions": pa.list_(F64),
                   "normals": pa.list_(F64), "faces": LIST_I32, "depth": F64},
    "facets": {"facet": I32, "nx": F64, "ny": F64, "nz": F64, "area": F64,
               "vertices": pa.list_(F64), "max_angle_deg": F64, "max_distance": F64,
               "faces": LIST_I32},
    "facet_nodes": {"node": I32, "facets": LIST_I32, "component": I32,
                    "positions": pa.list_(F64), "radius": F64, "pieces": I32},
    "facet_edges": {"node_a": I32, "node_b": I32, "facets": LIST_I32,
                    "positions": pa.list_(F64)},
    "facet_queries": {"query": I32, "source": pa.string(), "start_facets": LIST_I32,
                      "goal_facets": LIST_I32,
                      "found": pa.bool_(), "switches": I32, "slides": I32,
                      "verified": pa.bool_(), "reason": pa.string(), "transfers": pa.bool_(),
                      "transfer_depth": F64, "plan_mu": F64, "interior_mu": F64,
                      "bound_mu": F64, "safety": F64},
    "facet_plans": {"query": I32, "step": I32, "action": pa.string(), "facets": LIST_I32,
                    "positions": pa.list_(F64), "release": I32, "place": I32, "depth": F64},
    "facet_stats": {"facet_elements": I64, "facet_elements_total": I64,
                    "facet_size_share": F64, "facet_note": pa.string(), "facet_tuples": I64,
                    "facet_pieces": I64, "facet_nodes": I64, "facet_edges": I64,
                    "facet_components": I64, "facet_largest_component": I64,
                    "facet_lps": I64, "facet_lp_unsolved": I64, "facet_coverage": F64,
                    "facet_coverage_low": F64,
                    "facet_coverage_high": F64, "facet_coverage_samples": I64,
                    "facet_fc_samples": I64, "facet_contained": F64,
                    "facet_false_claims": I64, "facet_queries": I64,
                    "facet_found": I64, "facet_verified": I64, "facet_unverified": I64,
                    "facet_missed": I64, "facet_missed_share": F64,
                    "facet_transfers": I64, "facet_transfer_share": F64,
                    "facet_method": pa.string(), "facet_narrowing_deg": F64,
                    "facet_surface_share": F64, "facet_depth_margin": F64,
                    "facet_landing_share": F64,
                    "coarse_method": pa.string(), "coarse_error": F64,
                    "facet_user_query_error": pa.string()},
}
# results/timings/object=<name>/<stage>.parquet: the only place times are kept
TIMINGS = {"stage": pa.string(), "item": pa.string(), "id": I32, "seconds": F64}
# each stage's items (``total`` is every stage's whole work)
TIMING_ITEMS = {"graph": {"graph", "mu_min", "sweep", "total"}, "slides": {"paths", "edges", "total"},
                "plan": {"query", "total"},
                "continuous": {"pieces", "nodes", "edges", "coverage", "query", "transfer",
                               "total"}}
# columns documented without a type
MORE = {
    "contacts": ("face", "part", "facet"),
    "stats": ("n_hinges", "degree_min", "degree_median", "degree_mean", "degree_max", "mu",
              "cone_edges", "margin", "dim", "object_diagonal", "shards",
              "slides_status", "slides_reason", "slide_neighbours", "slide_radius", "slide_step", "slide_paths",
              "slide_paths_along_edge", "slide_states", "slide1_candidates", "slide1_edges",
              "slide1_tests", "slide1_undecided", "slide1_held", "slide1_states_held", "slide_regions", "slide_largest_region",
              "slide_components", "slide_merged_components", "hand_grasps", "hand_components"),
}
# the documented order where docs/design.md §8 gives one
FIRST = {t: list(TYPES[t]) for t in ("contacts", "grasps", "sweep", "plans", "plan_paths",
                                     "facets",
                                     "facet_nodes",
                                     "facet_edges", "facet_queries", "facet_plans",
                                     "facet_stats")}
FIRST["stats"] = list(TYPES["stats"])
FIRST["queries"] = list(TYPES["queries"])[:6]
SUMMARY = ("object", "status", "reason", "extent_x", "extent_y", "extent_z", "diagonal",
           "volume", "faces", "parts", "facets", "contacts", "n_grasps", "n_edges",
           "n_components", "queries", "found", "unverified", "switches_median",
           "safety_median", "interior_mu_median", "slides_status", "slides_reason", "slide1_edges", "slide_plans", "uncertified",
           "lifts_saved", "fewer_lifts", "slide2_checked", "slide2_valid", "facet_status",
           "facet_reason", "facet_note", "facet_nodes", "facet_edges", "facet_components",
           "facet_coverage", "facet_coverage_low", "facet_coverage_high", "facet_false_claims",
           "facet_found", "facet_unverified", "facet_missed_share", "facet_transfer_share",
           "coarse_method", "coarse_error")


# --------------------------------------------------------------------------- helpers


def _env():
    env = dict(os.environ)
    env.pop("SNAKEMAKE_PROFILE", None)  # a user's global profile must not change the runs
    return env


class Workspace:
    """A working directory with its config; ``dataset`` and ``results`` inside it."""

    def __init__(self, root, dataset=None, **config):
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.dataset = Path(dataset) if dataset else self.root / "data"
        self.dataset.mkdir(parents=True, exist_ok=True)
        self.results = self.root / "results"
        self.config = dict(FAST, dataset=str(self.dataset), results=str(self.results))
        self.config.update(config)
        self.configfile = self.root / "config.yaml"
        self.configfile.write_text(yaml.safe_dump(self.config, sort_keys=False))

    def command(self, *args):
        return [str(SNAKEMAKE), "-s", str(SNAKEFILE), "-d", str(self.root), "--configfile",
                str(self.configfile), "--nocolor", *map(str, args)]

    def snakemake(self, *args, timeout=TIMEOUT):
        proc = subprocess.run(self.command(*args), cwd=self.root, capture_output=True,
                              text=True, timeout=timeout, env=_env())
        proc.output = proc.stdout + proc.stderr
        return proc

    def run(self, *args):
        """A real run that must succeed."""
        proc = self.snakemake("--cores", 2, *args)
        assert proc.returncode == 0, _tail(proc)
        return proc

    def table(self, table, name):
        return self.results / table / f"object={name}" / "part-0.parquet"

    def status(self, name, stage="plan"):
        with open(self.results / "objects" / name / f"{stage}.json") as f:
            return json.load(f)

    def summary(self):
        return {r["object"]: r for r in pq.read_table(self.results / "summary.parquet").to_pylist()}


def _tail(proc, n=60):
    lines = (proc.stdout + "\n" + proc.stderr).splitlines()
    return f"exit {proc.returncode}:\n" + "\n".join(lines[-n:])


def _job_counts(text):
    """Jobs per rule from the ``Job stats`` table Snakemake prints ({} if none)."""
    m = re.search(r"Job stats:\s*\njob\s+count\s*\n-+\s+-+\s*\n(.*?)\ntotal\s+(\d+)", text, re.S)
    if not m:
        return {}
    counts = {}
    for line in m.group(1).splitlines():
        rule, n = line.split()
        counts[rule] = int(n)
    assert sum(counts.values()) == int(m.group(2))
    return counts


def _files(folder):
    """Every file under a folder (hidden ones too) -> (inode, mtime_ns, size)."""
    out = {}
    for root, _, names in os.walk(folder):
        for name in names:
            path = os.path.join(root, name)
            st = os.stat(path)
            out[os.path.relpath(path, folder)] = (st.st_ino, st.st_mtime_ns, st.st_size)
    return out


def _temp_files(folder):
    return sorted(p for p in _files(folder) if os.path.basename(p).startswith(".tmp-"))


def _parquet_files(folder):
    return sorted(p for p in _files(folder) if p.endswith(".parquet"))


def _nan_safe(value):
    if isinstance(value, float) and math.isnan(value):
        return "NaN"
    if isinstance(value, list):
        return [_nan_safe(v) for v in value]
    if isinstance(value, dict):
        return {k: _nan_safe(v) for k, v in value.items()}
    return value


def _contents(path):
    """A table's schema (no metadata) and rows."""
    t = pq.read_table(path)
    return t.schema.remove_metadata(), _nan_safe(t.to_pylist())


def _params(path):
    meta = pq.read_schema(path).metadata or {}
    params = json.loads(meta.get(b"regrasp.params", b"{}"))
    if isinstance(params, dict):
        for key in ("dataset", "results"):  # where the run was, not what it computed
            params.pop(key, None)
    return params


def _assert_same_tables(a, b, names=None):
    """The per-object tables of two results folders are the same bytes (times aside: the
    ``timings`` tables). No table records where its data or results were."""
    rel_a, rel_b = ([p for p in _parquet_files(x) if not p.startswith("timings" + os.sep)]
                    for x in (a, b))
    if names is not None:
        keep = {f"object={n}" for n in names}
        rel_a = [p for p in rel_a if Path(p).parent.name in keep]
        rel_b = [p for p in rel_b if Path(p).parent.name in keep]
    assert rel_a == rel_b
    assert rel_a
    for rel in rel_a:
        if rel == "summary.parquet":
            continue
        if (Path(a) / rel).read_bytes() != (Path(b) / rel).read_bytes():
            # say what differs
            assert _contents(Path(a) / rel) == _contents(Path(b) / rel), rel
            assert _params(Path(a) / rel) == _params(Path(b) / rel), rel
            assert pq.read_schema(Path(a) / rel).metadata == \
                pq.read_schema(Path(b) / rel).metadata, rel
            raise AssertionError(f"{rel}: the same table in different bytes")


def _summary_without_source(results, names):
    rows = {r["object"]: r for r in pq.read_table(Path(results) / "summary.parquet").to_pylist()}
    return {n: _nan_safe({k: v for k, v in rows[n].items() if k != "source"}) for n in names}


# --------------------------------------------------------------------------- datasets


def write_box(path):
    shapes.mesh("box").export(str(path))


def write_tetrahedron(path):
    shapes.mesh("tetrahedron").export(str(path))


def write_ball(path, n=400, radius=0.5):
    """A Fibonacci sphere cloud with outward normals, as ``x y z nx ny nz`` text."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * i / n)
    theta = np.pi * (1.0 + 5.0**0.5) * i
    normals = np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi),
                               np.cos(phi)])
    np.savetxt(path, np.hstack([radius * normals, normals]))


def write_box_queries(path):
    """One user query on the box: tetrahedral corners to the other four corners."""
    ext = np.array([1.0, 0.6, 0.4])
    start = [(1, 1, 1), (-1, -1, 1), (1, -1, -1), (-1, 1, -1)]
    goal = [(-1, -1, -1), (1, 1, -1), (1, -1, 1), (-1, 1, 1)]
    with open(path, "w") as f:
        f.write("query,role,x,y,z\n")
        for role, corners in (("start", start), ("goal", goal)):
            for c in corners:
                x, y, z = np.array(c) * ext * 0.98
                f.write(f"0,{role},{x},{y},{z}\n")


def write_lplate(path):
    path.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))\n")


SHARED = {"box.obj": write_box, "tet.off": write_tetrahedron, "ball.xyz": write_ball,
          "box.queries.csv": write_box_queries, "lplate.wkt": write_lplate}
NAMES = ("ball", "box", "tet")  # the solids; lplate is a 2D object
POLYGON = "lplate"
# a tetrahedron's four faces make one tuple: one node, so no edges and no switches
ONE_TUPLE = {("facet_edges", "tet")}




def _subset_dataset(root, shared_dataset, names):
    folder = Path(root) / "data"
    folder.mkdir(parents=True)
    for name in names:
        shutil.copy(shared_dataset / name, folder / name)
    return folder



def _declared(output):
    """Every job of a run's log: benchmark file -> (rule, threads, mem_mb, runtime)."""
    jobs = {}
    for block in re.split(r"\n(?=(?:local)?rule \w+:\n)", output):
        rule = re.match(r"(?:local)?rule (\w+):", block)
        bench = re.search(r"^\s+benchmark: (\S+)$", block, flags=re.M)
        res = re.search(r"^\s+resources: (.*)$", block, flags=re.M)
        if not (rule and bench and res):
            continue
        kv = dict(x.strip().split("=", 1) for x in res.group(1).split(",") if "=" in x)
        threads = re.search(r"^\s+threads: (\d+)$", block, flags=re.M)
        jobs[bench.group(1)] = (rule.group(1), int(threads.group(1)) if threads else 1,
                                int(kv["mem_mb"]), int(kv["runtime"]))
    return jobs


#: Measured peaks must stay this far under the declared memory.
MEM_MARGIN = 0.9
