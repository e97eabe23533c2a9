# Figures for `snakemake --report report.html`.


rule draw:
    input:
        mesh=rules.decimate.output.mesh,
        contacts=rules.sample.output.contacts,
        plans=rules.plan.output.plans,
        paths=rules.plan.output.paths,
        status=rules.plan.output.status,
        coarse=rules.segment.output.coarse,
        segment=rules.segment.output.status,
        labels=rules.segment.output.labels,
    output:
        report(
            f"{RESULTS}/report/objects/{{name}}.png",
            category="Objects",
            subcategory="{name}",
            caption="../report/object.rst",
        ),
    params:
        # the caption's link to the object's 3D viewer
        viewer=lambda wildcards: viewer_uri(wildcards.name),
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
    params:
        # the caption's links to every object's 3D viewer
        viewers={name: viewer_uri(name) for name in sorted(OBJECTS)},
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


# The interactive 3D viewer of each object (regrasp.report.viewer): one HTML page, with plotly
# loaded from the one copy beside it, so the pages open from disk with no network.
rule viewer_library:
    output:
        f"{RESULTS}/report/objects/{viewers.LIBRARY}",
    threads: 1
    resources:
        **needs("draw"),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/viewer_library.log",
    benchmark:
        f"{RESULTS}/benchmarks/viewer_library.tsv"
    script:
        "../scripts/viewer_library.py"


rule viewer:
    input:
        unpack(viewer_inputs),
        library=rules.viewer_library.output[0],
    output:
        f"{RESULTS}/report/objects/{{name}}.html",
    threads: 1
    resources:
        **needs("viewer", viewer_rows),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/viewer/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/viewer/{{name}}.tsv"
    script:
        "../scripts/viewer.py"
