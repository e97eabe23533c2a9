# One summary row per object: the discrete chain and the continuous graph joined.


rule summarise:
    input:
        discrete=[f"{RESULTS}/objects/{n}/plan.json" for n in MESHES],
        continuous=[f"{RESULTS}/objects/{n}/continuous.json" for n in OBJECTS],
    output:
        f"{RESULTS}/summary.parquet",
    params:
        meshes=list(MESHES),
        names=list(OBJECTS),
        problems=PROBLEMS,
        config=config,
    threads: 1
    resources:
        **needs("summarise", object_count),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/summarise.log",
    benchmark:
        f"{RESULTS}/benchmarks/summarise.tsv"
    script:
        "../scripts/summarise.py"
