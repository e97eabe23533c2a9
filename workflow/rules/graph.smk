# The discrete switching graph of each object and its regrasp plans.

# graph.shards > 1 splits each object's enumeration into that many jobs (equal rank
# ranges of the C(n, 4) subsets); a gather job joins them into the same tables.
scattergather:
    graph=config["graph"]["shards"],


if config["graph"]["shards"] == 1:

    rule graph:
        input:
            contacts=rules.sample.output.contacts,
            status=rules.sample.output.status,
        output:
            grasps=f"{RESULTS}/grasps/object={{name}}/part-0.parquet",
            # the graph's own statistics; the slides rule adds its columns to make `stats`
            stats=f"{RESULTS}/objects/{{name}}/graph_stats.parquet",
            status=f"{RESULTS}/objects/{{name}}/graph.json",
            timings=f"{RESULTS}/timings/object={{name}}/graph.parquet",
            sweep=f"{RESULTS}/sweep/object={{name}}/part-0.parquet",
        params:
            friction=config["friction"],
        priority: 1
        # the compiled FC kernel uses every thread it is given
        threads: kernel_threads("graph", graph_subsets)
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

else:

    rule graph_shard:
        input:
            contacts=rules.sample.output.contacts,
            status=rules.sample.output.status,
        output:
            shard=temp(f"{RESULTS}/objects/{{name}}/shards/{{scatteritem}}.npz"),
        params:
            friction=config["friction"],
        priority: 1
        threads: kernel_threads("graph_shard", shard_subsets)
        resources:
            **needs("graph_shard", shard_subsets),
        conda:
            "../envs/regrasp.yaml"
        log:
            f"{RESULTS}/logs/graph_shard/{{name}}/{{scatteritem}}.log",
        benchmark:
            f"{RESULTS}/benchmarks/graph_shard/{{name}}/{{scatteritem}}.tsv"
        script:
            "../scripts/graph_shard.py"

    rule graph:
        input:
            shards=gather.graph(f"{RESULTS}/objects/{{{{name}}}}/shards/{{scatteritem}}.npz"),
            contacts=rules.sample.output.contacts,
            status=rules.sample.output.status,
        output:
            grasps=f"{RESULTS}/grasps/object={{name}}/part-0.parquet",
            stats=f"{RESULTS}/objects/{{name}}/graph_stats.parquet",
            status=f"{RESULTS}/objects/{{name}}/graph.json",
            timings=f"{RESULTS}/timings/object={{name}}/graph.parquet",
            sweep=f"{RESULTS}/sweep/object={{name}}/part-0.parquet",
        params:
            friction=config["friction"],
        priority: 1
        threads: 1
        resources:
            **needs("graph_gather", shard_files),
        conda:
            "../envs/regrasp.yaml"
        log:
            f"{RESULTS}/logs/graph/{{name}}.log",
        benchmark:
            f"{RESULTS}/benchmarks/graph/{{name}}.tsv"
        script:
            "../scripts/graph_gather.py"


rule slides:
    input:
        mesh=rules.decimate.output.mesh,
        contacts=rules.sample.output.contacts,
        grasps=rules.graph.output.grasps,
        stats=rules.graph.output.stats,
        status=rules.graph.output.status,
        # the stats table's hand_grasps and hand_components
        hand=user_hand,
    output:
        slides=f"{RESULTS}/objects/{{name}}/slides.npz",
        stats=f"{RESULTS}/stats/object={{name}}/part-0.parquet",
        status=f"{RESULTS}/objects/{{name}}/slides.json",
        timings=f"{RESULTS}/timings/object={{name}}/slides.parquet",
    params:
        slides=config["slides"],
        hand=config["hand"],
    # the discrete chain first (see sample)
    priority: 1
    # the compiled FC kernel uses every thread it is given
    threads: kernel_threads("slides", grasp_rows)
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
        mesh=rules.decimate.output.mesh,
        hand=user_hand,
    output:
        queries=f"{RESULTS}/queries/object={{name}}/part-0.parquet",
        plans=f"{RESULTS}/plans/object={{name}}/part-0.parquet",
        paths=f"{RESULTS}/plan_paths/object={{name}}/part-0.parquet",
        status=f"{RESULTS}/objects/{{name}}/plan.json",
        timings=f"{RESULTS}/timings/object={{name}}/plan.parquet",
    params:
        plans=config["plans"],
        hand=config["hand"],
        slides=config["slides"],
        seed=config["seed"],
    # the discrete chain first (see sample)
    priority: 1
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
