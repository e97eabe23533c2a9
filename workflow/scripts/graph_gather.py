"""Snakemake script: the discrete graph from its shards (regrasp.pipeline.stages.graph)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.pipeline.stages import graph  # noqa: E402

out = snakemake.output
graph.run_gather(list(snakemake.input.shards), snakemake.input.contacts, snakemake.input.status,
                 dict(snakemake.params.friction), out.grasps, out.stats, out.status, out.timings, out.sweep)
