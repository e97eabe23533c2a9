"""Snakemake script: finger slides on the mesh (regrasp.pipeline.stages.slides)."""
import os
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
os.environ["NUMBA_NUM_THREADS"] = str(snakemake.threads)  # before numba is imported
from regrasp.pipeline.stages import slides  # noqa: E402

inp, out = snakemake.input, snakemake.output
slides.run(inp.mesh, inp.contacts, inp.grasps, inp.stats, inp.status, dict(snakemake.params.slides),
           dict(snakemake.params.hand), out.slides, out.stats, out.status, out.timings,
           user_hand=inp.hand[0] if inp.hand else None)
