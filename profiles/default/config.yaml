# Workflow profile, used by every `snakemake` run in this folder.
cores: 2
# a run killed midway is resumed: incomplete outputs are rebuilt
rerun-incomplete: true
# an unexpected job failure does not stop the other objects
keep-going: true
printshellcmds: false
# let a shared file system catch up before checking outputs
latency-wait: 5
# Snakemake re-runs its job selection once per rate-limit timespan besides every job's end
# (the default 100/1s: every second, over every waiting job's inputs and resources); on
# the YCB set that loop kept 38 % of a core busy. Jobs still start as soon as others end;
# the Snakefile cancels the last pending wake-up when the run ends (else it would wait for it).
max-jobs-per-timespan: 500/5s
