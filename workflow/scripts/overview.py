"""Snakemake script: plots across objects (regrasp.report.figures.overview_figure)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.report import figures  # noqa: E402

figures.overview_figure(snakemake.input.summary, list(snakemake.input.queries), snakemake.output[0])
