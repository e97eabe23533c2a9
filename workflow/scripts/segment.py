"""Snakemake script: convex parts and planar facets (regrasp.pipeline.stages.segment)."""
import os
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
# CoACD's OpenMP loops take every core unless told; the job has `threads` of them (the
# parts do not depend on the number)
os.environ["OMP_NUM_THREADS"] = str(snakemake.threads)  # noqa: F821
from regrasp.pipeline.stages import segment  # noqa: E402

out = snakemake.output
segment.run(snakemake.input.mesh, snakemake.input.status, dict(snakemake.params.segment),
            out.parts, out.labels, out.facets, out.coarse, out.status)
