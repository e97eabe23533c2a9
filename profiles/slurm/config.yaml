# SLURM cluster profile:  snakemake --profile profiles/slurm
# needs the executor plugin in the project's env:
#   .venv/bin/pip install snakemake-executor-plugin-slurm
# Every rule declares its own threads, mem_mb and runtime (minutes), from the sizes of its
# inputs (src/regrasp/pipeline/jobs.py): a job asks for what it will use, no flat default.
executor: slurm
jobs: 100
rerun-incomplete: true
keep-going: true
latency-wait: 60
# a job killed for exceeding its request is retried once with twice the memory and time
retries: 1
default-resources:
  slurm_partition: "normal"
# more threads where the compiled kernels use them (memory does not grow with threads)
set-threads:
  graph: 8
  slides: 8
  continuous: 4
