# Per-object geometry: load and repair, decimate, segment, sample contacts.


rule load:
    input:
        object_file,
    output:
        mesh=f"{RESULTS}/objects/{{name}}/loaded.ply",
        status=f"{RESULTS}/objects/{{name}}/load.json",
    # load and decimate unlock every other job of an object (docs/design.md, job order)
    priority: 3
    threads: 1
    resources:
        **needs("load", file_size(0)),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/load/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/load/{{name}}.tsv"
    script:
        "../scripts/load.py"


rule decimate:
    input:
        mesh=rules.load.output.mesh,
        status=rules.load.output.status,
    output:
        mesh=f"{RESULTS}/objects/{{name}}/decimated.ply",
        status=f"{RESULTS}/objects/{{name}}/decimate.json",
    params:
        target_faces=config["mesh"]["target_faces"],
    priority: 3
    threads: 1
    resources:
        **needs("decimate", file_size("mesh")),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/decimate/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/decimate/{{name}}.tsv"
    script:
        "../scripts/decimate.py"


rule segment:
    input:
        mesh=rules.decimate.output.mesh,
        status=rules.decimate.output.status,
    output:
        parts=f"{RESULTS}/objects/{{name}}/parts.ply",
        labels=f"{RESULTS}/objects/{{name}}/labels.npz",
        facets=f"{RESULTS}/facets/object={{name}}/part-0.parquet",
        coarse=f"{RESULTS}/objects/{{name}}/coarse.ply",
        status=f"{RESULTS}/objects/{{name}}/segment.json",
    params:
        segment={**config["segment"], "seed": config["seed"],
                 "max_facets": config["continuous"]["max_facets"],
                 "elements": config["continuous"]["elements"],
                 "max_deviation_deg": config["continuous"]["max_deviation_deg"]},
    # CoACD and the continuous graph are an object's longest single-thread chain: started
    # first, the discrete chains fill the cores around them
    priority: 2
    threads: 1
    resources:
        **needs("segment"),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/segment/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/segment/{{name}}.tsv"
    script:
        "../scripts/segment.py"


rule sample:
    input:
        mesh=rules.decimate.output.mesh,
        labels=rules.segment.output.labels,
        status=rules.segment.output.status,
    output:
        contacts=f"{RESULTS}/contacts/object={{name}}/part-0.parquet",
        status=f"{RESULTS}/objects/{{name}}/sample.json",
    params:
        n_contacts=config["contacts"]["count"],
        seed=config["seed"],
        # the share of FC subsets (sampled) that the graph job's memory comes from, and
        # the budget an object over it is rejected by before its graph starts
        friction=config["friction"],
        graph=config["graph"],
    # an object's discrete chain goes before the continuous graphs (only the summary
    # waits for those): the last jobs of a run are not one object's chain alone
    priority: 1
    threads: 1
    resources:
        **needs("sample"),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/sample/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/sample/{{name}}.tsv"
    script:
        "../scripts/sample.py"
