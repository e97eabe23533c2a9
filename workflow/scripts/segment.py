"""Snakemake script: convex parts and planar facets (regrasp.pipeline.stage_segment)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp import pipeline  # noqa: E402

out = snakemake.output
pipeline.stage_segment(snakemake.input.mesh, snakemake.input.status, dict(snakemake.params.segment),
                       out.parts, out.labels, out.facets, out.status, out_coarse=out.coarse)
