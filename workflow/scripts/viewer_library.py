"""Snakemake script: the one copy of plotly that the viewer pages load."""
import os
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.report import viewer  # noqa: E402

viewer.write_library(os.path.dirname(snakemake.output[0]))  # noqa: F821
