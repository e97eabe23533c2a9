"""Snakemake script: picture of one object and one plan (regrasp.report.figures.object_figure)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.report import figures  # noqa: E402
from regrasp.pipeline.io.artifacts import read_json  # noqa: E402

inp = snakemake.input
figures.object_figure(snakemake.wildcards.name, inp.mesh, inp.contacts, inp.plans,
                      read_json(inp.status), snakemake.output[0], paths_path=inp.paths,
                      coarse_path=inp.coarse, segment=read_json(inp.segment),
                      labels_path=inp.labels)
