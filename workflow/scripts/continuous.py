"""Snakemake script: the continuous switching graph (regrasp.pipeline.stages.continuous)."""
import os
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
os.environ["NUMBA_NUM_THREADS"] = str(snakemake.threads)  # before numba is imported
from regrasp.pipeline.stages import continuous  # noqa: E402

inp, out = snakemake.input, snakemake.output
outs = {"facet_nodes": out.nodes, "facet_edges": out.edges, "facet_queries": out.queries,
        "facet_plans": out.plans, "facet_stats": out.stats, "timings": out.timings}
if "facets" in out.keys():
    outs["facets"] = out.facets
continuous.run(snakemake.params.source, inp.get("facets"), inp.get("status"),
               dict(snakemake.params.continuous), dict(snakemake.params.friction),
               snakemake.params.seed, outs, out.status,
               user_queries=inp.user[0] if inp.get("user") else None, in_mesh=inp.get("mesh"),
               hand_cfg=dict(snakemake.params.hand),
               user_hand=inp.hand[0] if inp.get("hand") else None)
