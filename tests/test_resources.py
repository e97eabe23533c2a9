"""Declared job resources (regrasp.resources): what the rules ask a scheduler for."""

import math

import pytest

from regrasp import resources


def test_every_stage_has_memory_and_time():
    assert set(resources.MEMORY) == set(resources.RUNTIME)
    for stage in resources.MEMORY:
        assert resources.mem_mb(stage) >= 300 and resources.runtime(stage) >= 5


@pytest.mark.parametrize("stage,unit", [("graph", "subsets"), ("slides", "grasps"),
                                        ("plan", "grasps"), ("load", "file_mb"),
                                        ("continuous", "facets")])
def test_needs_grow_with_the_input_and_the_attempt(stage, unit):
    small, large = resources.mem_mb(stage, **{unit: 10}), resources.mem_mb(stage, **{unit: 1e7})
    assert large > small
    assert resources.mem_mb(stage, attempt=2, **{unit: 10}) == pytest.approx(2 * small, abs=1)
    assert resources.runtime(stage, **{unit: 1e7}) > resources.runtime(stage, **{unit: 10})
    assert isinstance(large, int)


def test_graph_memory_covers_the_measured_150_contacts():
    # the 150-contact banana's graph peaked at 1,042 MB (benchmarks/bench_slides.py --scale)
    assert resources.subsets(150) == math.comb(150, 4)
    assert resources.mem_mb("graph", subsets=resources.subsets(150)) >= 1042 / 0.9
    # its slides at 2,701 MB for 4.65 M grasps
    assert resources.mem_mb("slides", grasps=4_645_979) >= 2701 / 0.9


def test_kernels_take_two_threads_only_for_large_inputs():
    # the defaults (60 contacts) take one; 150 contacts take two
    assert resources.threads("graph", subsets=resources.subsets(60)) == 1
    assert resources.threads("graph", subsets=resources.subsets(150)) == 2
    assert resources.threads("slides", grasps=150_000) == 1
    assert resources.threads("slides", grasps=4_645_979) == 2
    assert resources.threads("plan", grasps=10**9) == 1
