"""Snakemake script: one summary row per object (regrasp.pipeline.summarise)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp import pipeline  # noqa: E402

statuses = dict(zip(snakemake.params.names, snakemake.input))
bad = pipeline.summarise(statuses, dict(snakemake.params.problems), snakemake.output[0],
                         config=dict(snakemake.params.config))
for name, reason in bad:
    print(f"rejected {name}: {reason}", file=sys.stderr)
