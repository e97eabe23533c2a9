"""Snakemake script: one shard of the discrete graph's enumeration (regrasp.pipeline.stages.graph)."""
import os
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
os.environ["NUMBA_NUM_THREADS"] = str(snakemake.threads)  # before numba is imported
from regrasp.pipeline.stages import graph  # noqa: E402

graph.run_shard(snakemake.input.contacts, snakemake.input.status,
                dict(snakemake.params.friction), snakemake.wildcards.scatteritem,
                snakemake.output.shard)
