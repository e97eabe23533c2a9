"""Snakemake script: sample contacts (regrasp.pipeline.stage_sample)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp import pipeline  # noqa: E402

pipeline.stage_sample(snakemake.input.mesh, snakemake.input.labels, snakemake.input.status,
                      snakemake.params.n_contacts, snakemake.params.seed, snakemake.output.contacts,
                      snakemake.output.status)
