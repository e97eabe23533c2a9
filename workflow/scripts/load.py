"""Snakemake script: load and repair one object (regrasp.pipeline.stages.load)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821 (snakemake is injected)
from regrasp.pipeline.stages import load  # noqa: E402

load.run(snakemake.input[0], snakemake.output.mesh, snakemake.output.status)
