"""Snakemake script: quadric decimation (regrasp.stages.decimate)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.stages import decimate  # noqa: E402

decimate.run(snakemake.input.mesh, snakemake.input.status, snakemake.params.target_faces,
             snakemake.output.mesh, snakemake.output.status)
