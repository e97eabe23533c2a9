#!/usr/bin/env bash
# A local stand-in for a cluster's submit command (sbatch, qsub): start the job
# script as its own detached process and print a job id. Snakemake then waits
# for the job's marker files, as it does on a real cluster.
set -euo pipefail
jobscript="$1"
nohup bash "$jobscript" > "${jobscript}.out" 2>&1 < /dev/null &
echo "local-$!"
