"""Snakemake script: picture of one object and one plan (regrasp.figures.object_figure)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp import figures, pipeline  # noqa: E402

inp = snakemake.input
figures.object_figure(snakemake.wildcards.name, inp.mesh, inp.contacts, inp.plans,
                      pipeline.read_json(inp.status), snakemake.output[0])
