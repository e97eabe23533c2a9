# Figures for `snakemake --report report.html`.


rule draw:
    input:
        mesh=rules.decimate.output.mesh,
        contacts=rules.sample.output.contacts,
        plans=rules.plan.output.plans,
        paths=rules.plan.output.paths,
        status=rules.plan.output.status,
    output:
        report(
            f"{RESULTS}/report/objects/{{name}}.png",
            category="Objects",
            subcategory="{name}",
            caption="../report/object.rst",
        ),
    threads: 1
    resources:
        **needs("draw"),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/draw/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/draw/{{name}}.tsv"
    script:
        "../scripts/draw.py"


rule overview:
    input:
        summary=rules.summarise.output[0],
        queries=expand(f"{RESULTS}/queries/object={{name}}/part-0.parquet", name=MESHES),
    output:
        report(
            f"{RESULTS}/report/overview.png",
            category="Dataset",
            caption="../report/overview.rst",
        ),
    threads: 1
    resources:
        **needs("overview", object_count),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/overview.log",
    benchmark:
        f"{RESULTS}/benchmarks/overview.tsv"
    script:
        "../scripts/overview.py"


rule sweep_plot:
    input:
        sweeps=expand(f"{RESULTS}/sweep/object={{name}}/part-0.parquet", name=MESHES),
    output:
        report(
            f"{RESULTS}/report/sweep.png",
            category="Dataset",
            caption="../report/sweep.rst",
        ),
    params:
        names=MESHES,
    threads: 1
    resources:
        **needs("overview", object_count),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/sweep_plot.log",
    benchmark:
        f"{RESULTS}/benchmarks/sweep_plot.tsv"
    script:
        "../scripts/sweep_plot.py"
