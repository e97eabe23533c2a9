"""Snakemake script: quadric decimation (regrasp.pipeline.stages.decimate)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.pipeline.stages import decimate  # noqa: E402

decimate.run(snakemake.input.mesh, snakemake.input.status, snakemake.params.target_faces,
             snakemake.output.mesh, snakemake.output.status)
