"""Declared job resources (regrasp.pipeline.jobs): what the rules ask a scheduler for."""

import math

import pytest

from regrasp.pipeline import jobs as resources


def test_every_stage_has_memory_and_time():
    assert set(resources.MEMORY) == set(resources.RUNTIME)
    for stage in resources.MEMORY:
        assert resources.mem_mb(stage) >= 300 and resources.runtime(stage) >= 5


@pytest.mark.parametrize("stage,unit,time_unit", [
    ("graph", "grasps", "subsets"), ("graph_shard", "grasps", "subsets"),
    ("graph_gather", "shard_mb", "shard_mb"), ("slides", "grasps", "grasps"),
    ("plan", "grasps", "grasps"), ("load", "file_mb", "file_mb"),
    ("continuous", "facets", "facets")])
def test_needs_grow_with_the_input_and_the_attempt(stage, unit, time_unit):
    small, large = resources.mem_mb(stage, **{unit: 10}), resources.mem_mb(stage, **{unit: 1e7})
    assert large > small
    assert resources.mem_mb(stage, attempt=2, **{unit: 10}) == pytest.approx(2 * small, abs=1)
    assert (resources.runtime(stage, **{time_unit: 1e7})
            > resources.runtime(stage, **{time_unit: 10}))
    # at the rate resources.MEMORY documents, never below it, in whole megabytes (what
    # Snakemake's resources take), and never shrinking as the input grows
    base, per, _ = resources.MEMORY[stage]
    sizes = [0, 10, 1e3, 1e5, 1e7, 1e9]
    mems = [resources.mem_mb(stage, **{unit: x}) for x in sizes]
    assert mems == sorted(mems) and mems[0] < mems[-1]
    for m, x in zip(mems, sizes):
        assert m == int(m) and 0 <= m - (base + per * x) < 1, (stage, x, m)


def test_grasps_bound_covers_the_share_and_never_exceeds_the_subsets():
    assert resources.grasps_bound(1000) == 1000  # nothing measured: every subset
    assert resources.grasps_bound(1000, 0.2, 0) == 1000
    b = resources.grasps_bound(10**6, 0.2, 400)
    assert 0.2 * 10**6 < b < 0.3 * 10**6
    assert resources.grasps_bound(10**6, 0.99, 400) == 10**6
    assert resources.grasps_bound(10**6, 0.0, 400) == pytest.approx(10**6 * 3 / 400)


def test_gather_holds_12_of_32_bytes_of_all_shards_and_the_largest_twice():
    assert resources.gather_mb([32, 32, 64]) == pytest.approx(48 + 128)
    assert resources.gather_mb([]) == 0


def test_graph_memory_covers_the_measured_300_contacts():
    """The peaks benchmarks/bench_scale.py measured on the banana (docs/scale.md), against
    the declarations from its sampled share of FC subsets (0.2275 of 400)."""
    assert resources.subsets(300) == math.comb(300, 4)
    bound = resources.grasps_bound(resources.subsets(300), 0.2275, 400)
    assert bound >= 72_145_719  # the graph's FC grasps
    assert resources.mem_mb("graph", grasps=bound) >= 2261 / 0.9
    assert resources.mem_mb("graph_shard", grasps=bound / 8) >= 583 / 0.9
    # 8 shard files of 24 bytes a grasp (32 with mu_min); the gather peaked at 1127
    shard_mb = [72_145_719 * 32 / 8 / 2**20] * 8
    assert resources.mem_mb("graph_gather", shard_mb=resources.gather_mb(shard_mb)) >= (
        1127 / 0.9)
    # the 150-contact banana's slides at 2,701 MB for 4.65 M grasps
    assert resources.mem_mb("slides", grasps=4_645_979) >= 2701 / 0.9


def test_kernels_take_two_threads_only_for_large_inputs():
    # the defaults (60 contacts) take one; 150 contacts take two
    assert resources.threads("graph", subsets=resources.subsets(60)) == 1
    assert resources.threads("graph", subsets=resources.subsets(150)) == 2
    assert resources.threads("slides", grasps=150_000) == 1
    assert resources.threads("slides", grasps=4_645_979) == 2
    assert resources.threads("plan", grasps=10**9) == 1


def test_graph_budget_passes_the_defaults_and_the_measured_scales():
    for count in (12, 60, 300, 400):  # 400 contacts: one job, 8 GB, as measured (2.2 GB peak)
        assert resources.graph_budget(count, 1, 0.22, 400) is None
    assert resources.graph_budget(400, 8, 0.22, 400) is None


def test_graph_budget_names_the_estimate_and_whether_shards_help():
    over = resources.graph_budget(1000, 1, 0.22, 400)
    assert over.startswith("contacts.count: 1000 means 41.4 G 4-subsets and up to 12 G FC grasps")
    assert "h on one core" in over and "GB for its graph job" in over
    assert "(graph.max_gb: 16, graph.max_hours: 24)" in over
    # the gather holds 8 bytes per grasp whatever the shards: no count brings it under
    assert over.endswith("sharding cannot bring it under: fewer contacts can")
    assert "146 GB for their gather" in resources.graph_budget(1000, 64, 0.22, 400)
    # where shards do help, the fewest that fit are named, and that many pass
    over = resources.graph_budget(300, 1, 0.22, 400, max_gb=2.5)
    need = int(over.rsplit("graph.shards: ", 1)[1].split()[0])
    assert need > 1 and resources.graph_budget(300, need, 0.22, 400, max_gb=2.5) is None
    assert resources.graph_budget(300, need // 2, 0.22, 400, max_gb=2.5) is not None
    # the time budget alone
    assert "h on one core" in resources.graph_budget(400, 1, 0.22, 400, max_hours=0.1)
    # with the critical friction: 0.38 h of subsets and 3.4 h of mu_min (304 M grasps at most)
    assert resources.graph_budget(400, 8, 0.22, 400, max_hours=0.5) is None
    assert "h on one core" in resources.graph_budget(400, 8, 0.22, 400, max_hours=0.45)


def test_graph_budget_estimates_what_the_jobs_declare():
    grasps = resources.grasps_bound(resources.subsets(300), 0.22, 400)
    gb = resources.mem_mb("graph", grasps=grasps) / 1024
    over = resources.graph_budget(300, 1, 0.22, 400, max_gb=gb * 0.999)
    assert f"{gb:.3g} GB for its graph job" in over
    assert resources.graph_budget(300, 1, 0.22, 400, max_gb=gb * 1.001) is None
