# SLURM cluster profile:  snakemake --profile profiles/slurm
# needs the executor plugin in the project's env:
#   .venv/bin/pip install snakemake-executor-plugin-slurm
executor: slurm
jobs: 100
rerun-incomplete: true
keep-going: true
latency-wait: 60
default-resources:
  slurm_partition: "normal"
  runtime: 30
  mem_mb: 2000
set-resources:
  graph:
    # C(count, 4) exact tests; 2 GB covers count = 150
    mem_mb: 4000
    runtime: 60
  segment:
    runtime: 30
set-threads:
  graph: 8
