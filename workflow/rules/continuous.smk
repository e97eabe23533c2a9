# The continuous switching graph of each object: facets of a coarse model (3D, after the
# segment stage) or the edges of a polygon (2D objects).
rule continuous:
    input:
        facets=rules.segment.output.facets,
        status=rules.segment.output.status,
        # the real surface that facet plans are checked on (transfers)
        mesh=rules.decimate.output.mesh,
        user=user_facet_queries,
        hand=user_hand,
    output:
        nodes=f"{RESULTS}/facet_nodes/object={{name}}/part-0.parquet",
        edges=f"{RESULTS}/facet_edges/object={{name}}/part-0.parquet",
        queries=f"{RESULTS}/facet_queries/object={{name}}/part-0.parquet",
        plans=f"{RESULTS}/facet_plans/object={{name}}/part-0.parquet",
        stats=f"{RESULTS}/facet_stats/object={{name}}/part-0.parquet",
        status=f"{RESULTS}/objects/{{name}}/continuous.json",
        timings=f"{RESULTS}/timings/object={{name}}/continuous.parquet",
    params:
        source=object_file,
        continuous=config["continuous"],
        friction=config["friction"],
        hand=config["hand"],
        seed=config["seed"],
    # right after its segment (see segment)
    priority: 2
    threads: 1
    resources:
        **needs("continuous", facet_budget),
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
        hand=user_hand,
    output:
        nodes=f"{RESULTS}/facet_nodes/object={{name}}/part-0.parquet",
        edges=f"{RESULTS}/facet_edges/object={{name}}/part-0.parquet",
        queries=f"{RESULTS}/facet_queries/object={{name}}/part-0.parquet",
        plans=f"{RESULTS}/facet_plans/object={{name}}/part-0.parquet",
        stats=f"{RESULTS}/facet_stats/object={{name}}/part-0.parquet",
        facets=f"{RESULTS}/facets/object={{name}}/part-0.parquet",
        status=f"{RESULTS}/objects/{{name}}/continuous.json",
        timings=f"{RESULTS}/timings/object={{name}}/continuous.parquet",
    wildcard_constraints:
        name=POLYGON_NAMES,
    log:
        f"{RESULTS}/logs/continuous/{{name}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/continuous/{{name}}.tsv"


ruleorder: continuous_polygon > continuous
ruleorder: continuous_polygon > segment
