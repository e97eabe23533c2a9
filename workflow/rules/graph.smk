# Per-object switching graph and regrasp plans; the summary across objects.


rule graph:
    input:
        contacts=rules.sample.output.contacts,
        status=rules.sample.output.status,
        continuous=f"{RESULTS}/objects/{{name}}/continuous.json",
    output:
        grasps=f"{RESULTS}/grasps/object={{name}}/part-0.parquet",
        stats=f"{RESULTS}/stats/object={{name}}/part-0.parquet",
        status=f"{RESULTS}/objects/{{name}}/graph.json",
    params:
        friction=config["friction"],
    # the compiled FC kernel uses every thread it is given
    threads: 2
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/graph/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/graph/{{name}}.tsv"
    script:
        "../scripts/graph.py"


rule plan:
    input:
        contacts=rules.sample.output.contacts,
        grasps=rules.graph.output.grasps,
        stats=rules.graph.output.stats,
        status=rules.graph.output.status,
        user=user_queries,
    output:
        queries=f"{RESULTS}/queries/object={{name}}/part-0.parquet",
        plans=f"{RESULTS}/plans/object={{name}}/part-0.parquet",
        status=f"{RESULTS}/objects/{{name}}/plan.json",
    params:
        plans=config["plans"],
        seed=config["seed"],
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/plan/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/plan/{{name}}.tsv"
    script:
        "../scripts/plan.py"


rule summarise:
    input:
        [last_status(n) for n in OBJECTS],
    output:
        f"{RESULTS}/summary.parquet",
    params:
        names=list(OBJECTS),
        problems=PROBLEMS,
        config=config,
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/summarise.log",
    script:
        "../scripts/summarise.py"


# The continuous switching graph: facets of a coarse model (3D, after the
# segment stage) or the edges of a polygon (2D objects).
rule continuous:
    input:
        facets=rules.segment.output.facets,
        status=rules.segment.output.status,
        user=user_facet_queries,
    output:
        nodes=f"{RESULTS}/facet_nodes/object={{name}}/part-0.parquet",
        edges=f"{RESULTS}/facet_edges/object={{name}}/part-0.parquet",
        queries=f"{RESULTS}/facet_queries/object={{name}}/part-0.parquet",
        plans=f"{RESULTS}/facet_plans/object={{name}}/part-0.parquet",
        status=f"{RESULTS}/objects/{{name}}/continuous.json",
    params:
        source=object_file,
        continuous=config["continuous"],
        friction=config["friction"],
        seed=config["seed"],
    threads: 2
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/continuous/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/continuous/{{name}}.tsv"
    script:
        "../scripts/continuous.py"


use rule continuous as continuous_polygon with:
    input:
        source=object_file,
        user=user_facet_queries,
    output:
        nodes=f"{RESULTS}/facet_nodes/object={{name}}/part-0.parquet",
        edges=f"{RESULTS}/facet_edges/object={{name}}/part-0.parquet",
        queries=f"{RESULTS}/facet_queries/object={{name}}/part-0.parquet",
        plans=f"{RESULTS}/facet_plans/object={{name}}/part-0.parquet",
        facets=f"{RESULTS}/facets/object={{name}}/part-0.parquet",
        status=f"{RESULTS}/objects/{{name}}/continuous.json",
    wildcard_constraints:
        name=POLYGON_NAMES,
    log:
        f"{RESULTS}/logs/continuous/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/continuous/{{name}}.tsv"


rule polygon_stats:
    input:
        status=f"{RESULTS}/objects/{{name}}/continuous.json",
    output:
        stats=f"{RESULTS}/stats/object={{name}}/part-0.parquet",
    wildcard_constraints:
        name=POLYGON_NAMES,
    conda:
        "../envs/regrasp.yaml"
    log:
        f"{RESULTS}/logs/polygon_stats/{{name}}.log",
    script:
        "../scripts/polygon_stats.py"


ruleorder: continuous_polygon > continuous
ruleorder: continuous_polygon > segment
ruleorder: polygon_stats > graph
