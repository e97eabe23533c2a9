# Config validation, object discovery and small helpers shared by the rules.
import os
import sys

from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

from regrasp.geometry import formats
from regrasp.pipeline import config as settings, discovery, jobs as resources, queries
from regrasp.report import viewer as viewers


def _typed(value, spec):
    """A ``--config`` value as the schema's type: Snakemake reads nested values
    (``--config contacts='{count: 100}'``) as strings."""
    if isinstance(value, dict) and spec.get("type") == "object":
        props = spec.get("properties", {})
        return {k: _typed(v, props.get(k, {})) for k, v in value.items()}
    if not isinstance(value, str):
        return value
    kind = spec.get("type")
    try:
        if kind == "integer":
            return int(value)
        if kind == "number":
            return float(value)
    except ValueError:
        return value
    if kind == "boolean" and value.lower() in ("true", "false"):
        return value.lower() == "true"
    return value


def _validate_config():
    schema = settings.SCHEMA  # beside regrasp.pipeline.config: the CLI reads its defaults
    import yaml

    with open(schema) as f:
        props = yaml.safe_load(f)["properties"]
    # only what the command line gave: a config file's wrong types stay wrong
    for key in dict(workflow.config_settings.config):
        if key in config and key in props:
            config[key] = _typed(config[key], props[key])
    try:
        validate(config, schema, set_default=True)
    except WorkflowError:
        # name the key: the deepest, most relevant error
        with open(schema) as f:
            message = settings.bad_value(config, yaml.safe_load(f))
        if message is None:
            raise
        raise WorkflowError(message) from None


_validate_config()

RESULTS = config["results"].rstrip("/")
DATASET = config["dataset"]
try:
    OBJECTS, PROBLEMS = discovery.discover(DATASET)
except ValueError as exc:
    raise WorkflowError(f"config.yaml: bad value for 'dataset': {exc}") from None


wildcard_constraints:
    name=r"[A-Za-z0-9][A-Za-z0-9._+-]*",


# 3D objects (meshes and clouds) go through every stage; 2D objects (polygons)
# only through the continuous graph.
MESHES = {n: p for n, p in OBJECTS.items() if not formats.is_polygon(p)}
POLYGONS = {n: p for n, p in OBJECTS.items() if formats.is_polygon(p)}


def _names_regex(names):
    import re

    return "|".join(re.escape(n) for n in sorted(names)) or "(?!x)x"


POLYGON_NAMES = _names_regex(POLYGONS)


def object_file(wildcards):
    return OBJECTS[wildcards.name]


def user_queries(wildcards):
    """The user's query file beside the object, when there is one."""
    path = os.path.join(DATASET, wildcards.name + queries.QUERY_SUFFIX)
    return [path] if os.path.exists(path) else []


def user_hand(wildcards):
    """The object's hand constraints beside it (<name>.hand.yaml), when there is one."""
    path = os.path.join(DATASET, f"{wildcards.name}.hand.yaml")
    return [path] if os.path.exists(path) else []


def user_facet_queries(wildcards):
    """The user's switch-and-slide query file beside the object, when there is one."""
    path = os.path.join(DATASET, wildcards.name + queries.FACET_QUERY_SUFFIX)
    return [path] if os.path.exists(path) else []


def stop_timers():
    """Cancel the timers Snakemake's scheduler left behind (``threading.Timer``, one per
    pass of its loop, each a wake-up ``max-jobs-per-timespan`` later): they are not daemon
    threads, so the finished run would wait for the last one (up to 5 s) before exiting."""
    import threading

    for thread in threading.enumerate():
        if isinstance(thread, threading.Timer):
            thread.cancel()


def report_rejected():
    """Name the rejected objects at the end of the run."""
    from regrasp.pipeline.io.arrow import read_parquet

    path = f"{RESULTS}/summary.parquet"
    if not os.path.exists(path):
        return
    t = read_parquet(path, columns=["object", "status", "reason"]).to_pylist()
    bad = [r for r in t if r["status"] != "ok"]
    good = len(t) - len(bad)
    print(f"regrasp: {good} object(s) processed, {len(bad)} rejected", file=sys.stderr)
    for r in bad:
        print(f"  rejected {r['object']}: {r['reason']}", file=sys.stderr)


def _file_mb(path):
    return os.path.getsize(path) / 2**20 if os.path.exists(str(path)) else 0.0


def _rows(path):
    """Rows of a Parquet table, from its footer (0 when it cannot be read)."""
    import pyarrow.parquet as pq

    try:
        return pq.ParquetFile(str(path)).metadata.num_rows
    except Exception:
        return 0


def needs(stage, size=None):
    """``resources:`` of a stage's jobs: ``mem_mb`` and ``runtime`` (minutes), from
    ``size(wildcards, input)`` (the stage's unit, see regrasp.pipeline.jobs), times the
    attempt when a job is retried."""

    def measure(wildcards, input):
        return size(wildcards, input) if size else {}

    def mem_mb(wildcards, input, attempt):
        return resources.mem_mb(stage, attempt, **measure(wildcards, input))

    def runtime(wildcards, input, attempt):
        return resources.runtime(stage, attempt, **measure(wildcards, input))

    return {"mem_mb": mem_mb, "runtime": runtime}


def file_size(key):
    """The size of input ``key`` (an index or a name) in MB."""
    return lambda wildcards, input: {"file_mb": _file_mb(input[key])}


def graph_subsets(wildcards, input, share=1.0):
    """An object's graph (or its share of it): the subsets to decide, and at most how
    many FC grasps they hold, from the sample stage's ``fc_share`` (every subset when
    the status cannot be read yet)."""
    import json

    subsets = resources.subsets(config["contacts"]["count"]) * share
    try:
        with open(input.status) as f:
            st = json.load(f)
    except (OSError, ValueError):
        st = {}
    if st.get("status", "ok") != "ok":  # rejected (over the budget, say): nothing to hold
        return {"subsets": 0, "grasps": 0}
    return {"subsets": subsets,
            "grasps": resources.grasps_bound(subsets, st.get("fc_share"),
                                             st.get("fc_share_samples", 0))}


def shard_subsets(wildcards, input):
    return graph_subsets(wildcards, input, 1.0 / config["graph"]["shards"])


def shard_files(wildcards, input):
    return {"shard_mb": resources.gather_mb([_file_mb(p) for p in input.shards])}


def grasp_rows(wildcards, input):
    return {"grasps": _rows(input.grasps)}




def viewer_inputs(wildcards):
    """The files the viewer of an object reads (regrasp.report.viewer.scene_files): a polygon
    has no discrete chain."""
    files = viewers.scene_files(RESULTS, wildcards.name)
    if wildcards.name in POLYGONS:
        return {k: files[k] for k in viewers.POLYGON_PARTS}
    return files


def viewer_uri(name):
    """The ``file://`` address of an object's viewer page, for the report's links (it
    opens wherever the report is written)."""
    from pathlib import Path

    return (Path(RESULTS).resolve() / "report" / "objects" / f"{name}.html").as_uri()


def viewer_rows(wildcards, input):
    return {"grasps": _rows(input.grasps) if "grasps" in input.keys() else 0}


def facet_budget(wildcards, input):
    return {"facets": config["continuous"]["max_facets"]}


def object_count(wildcards, input):
    return {"objects": len(OBJECTS)}


def kernel_threads(stage, size=None):
    """``threads:`` of a stage whose compiled kernels use every thread they get: 2 when
    its input is large (``resources.parallel``), else 1, so that on a few cores small
    jobs of several objects run side by side instead of one job leaving a core idle
    (the kernels' share of a small job is too short to use it)."""

    def threads(wildcards, input):
        return resources.threads(stage, **(size(wildcards, input) if size else {}))

    return threads
