# Workflow profile, used by every `snakemake` run in this folder.
cores: 2
# a run killed midway is resumed: incomplete outputs are rebuilt
rerun-incomplete: true
# an unexpected job failure does not stop the other objects
keep-going: true
printshellcmds: false
# let a shared file system catch up before checking outputs
latency-wait: 5
