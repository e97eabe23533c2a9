"""Snakemake script: the stats row of a 2D object (regrasp.pipeline.stage_polygon_stats)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp import pipeline  # noqa: E402

pipeline.stage_polygon_stats(snakemake.input.status, snakemake.output.stats)
