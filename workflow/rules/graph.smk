# The discrete switching graph of each object and its regrasp plans.


rule graph:
    input:
        contacts=rules.sample.output.contacts,
        status=rules.sample.output.status,
    output:
        grasps=f"{RESULTS}/grasps/object={{name}}/part-0.parquet",
        # the graph's own statistics; the slides rule adds its columns to make `stats`
        stats=f"{RESULTS}/objects/{{name}}/graph_stats.parquet",
        status=f"{RESULTS}/objects/{{name}}/graph.json",
    params:
        friction=config["friction"],
    # the compiled FC kernel uses every thread it is given
    threads: 2
    resources:
        **needs("graph", graph_subsets),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/graph/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/graph/{{name}}.tsv"
    script:
        "../scripts/graph.py"


rule slides:
    input:
        mesh=rules.decimate.output.mesh,
        contacts=rules.sample.output.contacts,
        grasps=rules.graph.output.grasps,
        stats=rules.graph.output.stats,
        status=rules.graph.output.status,
    output:
        slides=f"{RESULTS}/objects/{{name}}/slides.npz",
        stats=f"{RESULTS}/stats/object={{name}}/part-0.parquet",
        status=f"{RESULTS}/objects/{{name}}/slides.json",
    params:
        slides=config["slides"],
        hand=config["hand"],
    # the compiled FC kernel uses every thread it is given
    threads: 2
    resources:
        **needs("slides", grasp_rows),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/slides/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/slides/{{name}}.tsv"
    script:
        "../scripts/slides.py"


rule plan:
    input:
        contacts=rules.sample.output.contacts,
        grasps=rules.graph.output.grasps,
        stats=rules.slides.output.stats,
        status=rules.graph.output.status,
        slides=rules.slides.output.slides,
        slides_status=rules.slides.output.status,
        user=user_queries,
    output:
        queries=f"{RESULTS}/queries/object={{name}}/part-0.parquet",
        plans=f"{RESULTS}/plans/object={{name}}/part-0.parquet",
        paths=f"{RESULTS}/plan_paths/object={{name}}/part-0.parquet",
        status=f"{RESULTS}/objects/{{name}}/plan.json",
    params:
        plans=config["plans"],
        hand=config["hand"],
        slides=config["slides"],
        seed=config["seed"],
    threads: 1
    resources:
        **needs("plan", grasp_rows),
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/plan/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/plan/{{name}}.tsv"
    script:
        "../scripts/plan.py"
