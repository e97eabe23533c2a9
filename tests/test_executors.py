"""The same tables through a cluster's executor, and graphs spread over shard jobs.

One run serves most tests here: the box (with its user query) through
``profiles/local-cluster`` (the cluster-generic executor and a submit script, so every job
is its own detached process sharing nothing but files, as on a cluster), its graph in 2
shard jobs and a gather, under a time budget that one graph job would exceed. Its tables
must be those of the shared ``plain`` run, which had one graph job and the local executor.
A second, short run shows the budget rejecting the box when it has one graph job.
"""

import re

import pyarrow.parquet as pq
import pytest

from _workflow import (REPO, SUBMIT, TABLES, Workspace, _contents, _job_counts, _parquet_files,
                       _subset_dataset, _tail, _temp_files)

# 12 contacts: 495 subsets and up to 258 FC grasps, about 3.05e-6 core-hours (mostly their
# critical friction); a budget of 2e-6 h a job
BUDGET = {"max_gb": 16, "max_hours": 2e-6}
SHARDS = 2


@pytest.fixture(scope="module")
def cluster(tmp_path_factory, shared_dataset):
    root = tmp_path_factory.mktemp("cluster")
    data = _subset_dataset(root, shared_dataset, ["box.obj", "box.queries.csv"])
    ws = Workspace(root / "ws", dataset=data, graph={"shards": SHARDS, **BUDGET})
    ws.proc = ws.snakemake("--profile", REPO / "profiles" / "local-cluster",
                           "--cluster-generic-submit-cmd", SUBMIT)
    assert ws.proc.returncode == 0, _tail(ws.proc)
    return ws


@pytest.mark.slow
def test_every_job_went_through_the_submit_script(cluster):
    total = sum(_job_counts(cluster.proc.output).values())
    submitted = re.findall(r"external jobid '(local-\d+)'", cluster.proc.output)
    assert len(set(submitted)) == total - 1  # all but the target rule
    assert cluster.proc.output.count("rule graph_shard:") == SHARDS
    assert _temp_files(cluster.results) == []


@pytest.mark.slow
def test_shards_under_the_budget_give_the_tables_of_one_local_job(cluster, plain):
    """Every table of the box is the plain run's, row for row, but for the ``stats``
    table's ``shards`` column (and the parameters recorded with each table)."""
    assert cluster.summary()["box"]["status"] == "ok"
    for table in TABLES:
        want, got = plain.table(table, "box"), cluster.table(table, "box")
        if table == "stats":
            a, b = pq.read_table(want).to_pylist(), pq.read_table(got).to_pylist()
            assert [r.pop("shards") for r in a] == [1] and [r.pop("shards") for r in b] == [SHARDS]
            assert a == b
        else:
            assert _contents(got) == _contents(want), table
    assert pq.read_table(cluster.table("grasps", "box")).num_rows > 0


@pytest.mark.slow
def test_each_shard_has_its_time_and_benchmark_and_leaves_no_file(cluster):
    t = pq.read_table(cluster.results / "timings" / "object=box" / "graph.parquet").to_pandas()
    assert t["item"].tolist() == ["shard"] * SHARDS + ["gather", "total"]
    assert t["id"].tolist()[:SHARDS] == list(range(1, SHARDS + 1))
    assert not list((cluster.results / "objects" / "box").glob("shards/*.npz"))
    benches = list((cluster.results / "benchmarks" / "graph_shard" / "box").glob("*.tsv"))
    assert len(benches) == SHARDS
    for rel in _parquet_files(cluster.results):
        pq.read_table(cluster.results / rel)


@pytest.mark.slow
def test_a_graph_over_budget_is_rejected_before_it_starts(tmp_path, shared_dataset):
    data = _subset_dataset(tmp_path, shared_dataset, ["box.obj"])
    ws = Workspace(tmp_path / "one", dataset=data, graph={"shards": 1, **BUDGET})
    proc = ws.run()
    row = ws.summary()["box"]
    assert row["status"] == "rejected", row
    assert row["reason"].startswith("contacts.count: 12 means 495 4-subsets"), row["reason"]
    assert "graph.shards: 2 would spread it" in row["reason"], row["reason"]
    assert ws.status("box", "sample")["status"] == "rejected"
    assert pq.read_table(ws.table("grasps", "box")).num_rows == 0
    assert "rejected box: contacts.count: 12" in proc.stderr
    assert "rule graph_shard:" not in proc.output
