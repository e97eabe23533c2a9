# A stand-in cluster on this machine: every job is its own process started by a
# submit command, sharing nothing but files (what the tests use).
#   snakemake --profile profiles/local-cluster      (from the project root)
executor: cluster-generic
cluster-generic-submit-cmd: "workflow/scripts/local_submit.sh"
jobs: 2
rerun-incomplete: true
keep-going: true
latency-wait: 5
# a local 'cluster' answers at once: poll often
seconds-between-status-checks: 1
