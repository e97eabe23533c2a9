"""An object's stages run in this process, with the parameters the workflow gives them.

:func:`config` is ``config.yaml`` with the workflow tests' small settings
(``_workflow.FAST``) laid over it; :func:`surface`, :func:`discrete` and
:func:`continuous` call the stage functions as the rules in ``workflow/rules`` do (the
scripts in ``workflow/scripts`` are a line each). A test that is about what a stage
computes uses these instead of a Snakemake run: the same work without a process, an
interpreter start and the imports per job.
"""

import copy
import json
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]


def _merge(base, over):
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def config(**over):
    """The workflow's config for the tests: config.yaml, then FAST, then ``over``."""
    from _workflow import FAST

    base = yaml.safe_load((REPO / "config.yaml").read_text())
    return _merge(_merge(base, FAST), over)


def status(path):
    return json.loads(Path(path).read_text())


def surface(folder, src, cfg):
    """load, decimate and segment ``src`` into ``folder``: the paths of their outputs."""
    from regrasp.pipeline.stages import decimate, load, segment

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    p = {n: str(folder / n) for n in ("loaded.ply", "load.json", "decimated.ply",
                                      "decimate.json", "parts.ply", "labels.npz",
                                      "facets.parquet", "coarse.ply", "segment.json")}
    p["src"] = str(src)
    load.run(p["src"], p["loaded.ply"], p["load.json"])
    decimate.run(p["loaded.ply"], p["load.json"], cfg["mesh"]["target_faces"],
                 p["decimated.ply"], p["decimate.json"])
    segment.run(p["decimated.ply"], p["decimate.json"],
                {**cfg["segment"], "seed": cfg["seed"],
                 "max_facets": cfg["continuous"]["max_facets"],
                 "elements": cfg["continuous"]["elements"],
                 "max_deviation_deg": cfg["continuous"]["max_deviation_deg"]},
                p["parts.ply"], p["labels.npz"], p["facets.parquet"], p["coarse.ply"],
                p["segment.json"])
    return p


def discrete(p, cfg, user_queries=None, tag=""):
    """sample, graph, slides and plan after :func:`surface`'s ``p`` (updated and returned).
    With a ``tag``, only the plan again, on the earlier stages' outputs, into files named
    with the tag: the plan's output paths."""
    from regrasp.pipeline.stages import graph, plan, sample, slides

    folder = Path(p["loaded.ply"]).parent
    if not tag:
        p.update({n: str(folder / n) for n in (
            "contacts.parquet", "sample.json", "grasps.parquet", "graph_stats.parquet",
            "graph.json", "sweep.parquet", "graph_timings.parquet", "slides.npz",
            "stats.parquet", "slides.json", "slides_timings.parquet")})
        sample.run(p["decimated.ply"], p["labels.npz"], p["segment.json"],
                   cfg["contacts"]["count"], cfg["seed"], p["contacts.parquet"],
                   p["sample.json"], friction=cfg["friction"], graph=cfg["graph"])
        graph.run(p["contacts.parquet"], p["sample.json"], cfg["friction"],
                  p["grasps.parquet"], p["graph_stats.parquet"], p["graph.json"],
                  p["graph_timings.parquet"], p["sweep.parquet"])
        slides.run(p["decimated.ply"], p["contacts.parquet"], p["grasps.parquet"],
                   p["graph_stats.parquet"], p["graph.json"], cfg["slides"], cfg["hand"],
                   p["slides.npz"], p["stats.parquet"], p["slides.json"],
                   p["slides_timings.parquet"])
    out = {n: str(folder / f"plan{tag}-{n}") for n in (
        "queries.parquet", "plans.parquet", "plan_paths.parquet", "plan.json",
        "plan_timings.parquet")}
    plan.run(p["contacts.parquet"], p["grasps.parquet"], p["stats.parquet"], p["graph.json"],
             cfg["plans"], cfg["seed"], user_queries, out["queries.parquet"],
             out["plans.parquet"], out["plan.json"], hand_cfg=cfg["hand"],
             out_paths=out["plan_paths.parquet"], out_timings=out["plan_timings.parquet"],
             slides={"npz": p["slides.npz"], "status": p["slides.json"], "cfg": cfg["slides"]})
    if tag:
        return out
    p.update(out)
    return p


def continuous(p, cfg, user_queries=None, tag="", folder=None):
    """The continuous graph after :func:`surface`'s ``p`` (a 3D object), or of a polygon
    file when ``p`` is just ``{"src": path}`` (then ``folder`` is where its outputs go);
    their paths, ``tag`` in their names."""
    from regrasp.pipeline.stages import continuous as stage

    folder = Path(folder) if folder is not None else Path(p["loaded.ply"]).parent
    polygon = "segment.json" not in p
    names = stage.OUTPUTS + (("facets",) if polygon else ()) + ("timings",)
    outs = {n: str(folder / f"continuous{tag}-{n}.parquet") for n in names}
    outs["status"] = str(folder / f"continuous{tag}.json")
    stage.run(p["src"], None if polygon else p["facets.parquet"],
              None if polygon else p["segment.json"], cfg["continuous"], cfg["friction"],
              cfg["seed"], {n: outs[n] for n in names}, outs["status"],
              user_queries=user_queries, in_mesh=None if polygon else p["decimated.ply"])
    return outs
