"""Snakemake script: load and repair one object (regrasp.pipeline.stage_load)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821 (snakemake is injected)
from regrasp import pipeline  # noqa: E402

pipeline.stage_load(snakemake.input[0], snakemake.output.mesh, snakemake.output.status)
