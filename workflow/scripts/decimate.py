"""Snakemake script: quadric decimation (regrasp.pipeline.stage_decimate)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp import pipeline  # noqa: E402

pipeline.stage_decimate(snakemake.input.mesh, snakemake.input.status,
                        snakemake.params.target_faces, snakemake.output.mesh,
                        snakemake.output.status)
