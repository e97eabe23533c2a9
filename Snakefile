# regrasp: switching graphs and regrasp plans over a folder of objects.
# Run:  snakemake --cores 2        Report:  snakemake --report report.html
from snakemake.utils import min_version

min_version("9.0")


configfile: "config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/objects.smk"
include: "workflow/rules/graph.smk"
include: "workflow/rules/continuous.smk"
include: "workflow/rules/summary.smk"
include: "workflow/rules/report.smk"


report: "workflow/report/workflow.rst"


rule all:
    input:
        summary=f"{RESULTS}/summary.parquet",
        overview=f"{RESULTS}/report/overview.png",
        sweep=f"{RESULTS}/report/sweep.png",
        pictures=expand(f"{RESULTS}/report/objects/{{name}}.png", name=MESHES),
        viewers=expand(f"{RESULTS}/report/objects/{{name}}.html", name=OBJECTS),
        stats=expand(f"{RESULTS}/stats/object={{name}}/part-0.parquet", name=MESHES),
        facet_stats=expand(f"{RESULTS}/facet_stats/object={{name}}/part-0.parquet",
                           name=OBJECTS),


onsuccess:
    report_rejected()
    stop_timers()


onerror:
    stop_timers()
