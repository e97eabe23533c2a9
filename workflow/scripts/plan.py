"""Snakemake script: regrasp queries (regrasp.pipeline.stages.plan)."""
import sys

sys.stderr = open(snakemake.log[0], "w", buffering=1)  # noqa: F821
from regrasp.pipeline.stages import plan  # noqa: E402

inp, out, par = snakemake.input, snakemake.output, snakemake.params
plan.run(inp.contacts, inp.grasps, inp.stats, inp.status, dict(par.plans), par.seed,
         inp.user[0] if inp.user else None, out.queries, out.plans, out.status,
         hand_cfg=dict(par.hand), out_paths=out.paths, out_timings=out.timings,
         slides={"npz": inp.slides, "status": inp.slides_status, "cfg": dict(par.slides)},
         in_mesh=inp.mesh, user_hand=inp.hand[0] if inp.hand else None)
