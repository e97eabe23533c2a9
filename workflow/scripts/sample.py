"""Snakemake script: sample contacts (regrasp.pipeline.stages.sample)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.pipeline.stages import sample  # noqa: E402

sample.run(snakemake.input.mesh, snakemake.input.labels, snakemake.input.status,
           snakemake.params.n_contacts, snakemake.params.seed, snakemake.output.contacts,
           snakemake.output.status, friction=snakemake.params.friction,
           graph=dict(snakemake.params.graph))
