"""Snakemake script: the 3D viewer page of one object (regrasp.report.viewer)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.report import viewer  # noqa: E402

scene = viewer.load(snakemake.wildcards.name, dict(snakemake.input))  # noqa: F821
viewer.write(scene, snakemake.output[0], library="beside")  # noqa: F821
