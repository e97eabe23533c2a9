"""Snakemake script: the discrete switching graph (regrasp.pipeline.stages.graph)."""
import os
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
os.environ["NUMBA_NUM_THREADS"] = str(snakemake.threads)  # before numba is imported
from regrasp.pipeline.stages import graph  # noqa: E402

out = snakemake.output
graph.run(snakemake.input.contacts, snakemake.input.status, dict(snakemake.params.friction),
          out.grasps, out.stats, out.status, out.timings, out.sweep)
