"""Snakemake script: one summary row per object (regrasp.pipeline.stages.summarise)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.pipeline.stages import summarise  # noqa: E402

inp, params = snakemake.input, snakemake.params
bad = summarise.run(dict(zip(params.meshes, inp.discrete)), dict(zip(params.names, inp.continuous)),
                    dict(params.problems), snakemake.output[0], config=dict(params.config))
for name, reason in bad:
    print(f"rejected {name}: {reason}", file=sys.stderr)
