"""Snakemake script: regrasp queries (regrasp.stages.plan)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.stages import plan  # noqa: E402

inp, out = snakemake.input, snakemake.output
plan.run(inp.contacts, inp.grasps, inp.stats, inp.status, dict(snakemake.params.plans),
         snakemake.params.seed, inp.user[0] if inp.user else None, out.queries, out.plans,
         out.status)
