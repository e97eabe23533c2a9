"""Snakemake script: the graph against friction across objects (regrasp.report.figures.sweep_figure)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.report import figures  # noqa: E402

figures.sweep_figure(list(snakemake.params.names), list(snakemake.input.sweeps),
                     snakemake.output[0])
