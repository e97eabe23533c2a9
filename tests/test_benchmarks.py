"""Every benchmark runs at its quick size (``--quick``, what ``make bench-quick`` runs).

One test per ``benchmarks/bench_*.py``, found by glob, so a new benchmark is covered without
a change here. Each runs in its own process from the repository's root and must exit 0 and
print figures; for the benchmarks known here, the line that states what its reference
(measured in the same run) found must say it agrees: no kernel disagreement with HiGHS
(closure), no wrong answer and the same nodes and edges as the HiGHS build (continuous), the
same stresses with the screen as without (fits), every checked ``mu_min`` critical by HiGHS
(friction), the same verdicts as the states-only check (slides), the sharded graph's tables
identical to the whole graph's and the same grasps without the cache (scale), the one object
of the dataset accepted and every plan found verified (dataset); the coarse and graph
benchmarks must print their summary lines. What a benchmark writes (results, roots, the
dataset) goes to the test's temporary folder; only the Snakemake runs of bench_dataset and
bench_scale keep their bookkeeping in the repository's git-ignored ``.snakemake/``, as any
run from there does. Nothing here is timed: a benchmark's timings vary with the load.
"""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from regrasp.geometry import shapes

REPO = Path(__file__).resolve().parents[1]
BENCHMARKS = sorted((REPO / "benchmarks").glob("bench_*.py"))
TIMEOUT = 300


def json_lines(out):
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def dataset_args(tmp):
    data = tmp / "data"
    data.mkdir()
    shapes.mesh("tetrahedron").export(data / "tet.off")
    return [str(data), "--results", str(tmp / "results")]


def check_closure(out):
    m = re.search(r"agreement on the (\d+) reference grasps: kernel (\d+) and qhull (\d+) "
                  r"disagreements outside the band", out)
    assert m and int(m[1]) > 0 and m[2] == "0", out
    assert re.search(r"HiGHS reference: +[\d,]+ decisions/s", out), out
    assert re.search(r"kernel, 1 core : +[\d,]+ decisions/s", out), out


def check_coarse(out):
    for label in ("coarse_model", "reference"):
        assert re.search(rf"^ *{label}: within 5% with at most 40 facets \d+ of 2 ", out,
                         re.M), out


def check_continuous(out):
    assert re.search(r"^all +current .* 0$", out, re.M), out  # no wrong answer
    assert re.search(r"piece LPs: kernel [\d,]+/s, HiGHS [\d,]+/s", out), out
    assert "same nodes and edges: True" in out, out
    assert not re.search(r"^\S+ +previous ", out, re.M)  # --quick skips the previous pieces


def check_dataset(out):
    report = json.loads(out)
    assert (report["objects"], report["ok"], report["rejected"]) == (1, 1, []), report
    assert report["wall_s"] > 0 and {"graph", "plan"} <= set(report["stages"]), report
    q = report["queries"]
    assert q["asked"] > 0 and q["verified"] == q["found"], report  # every plan re-checked


def check_fits(out):
    rows = [line for line in out.splitlines() if line.startswith("| 024_bowl")]
    assert len(rows) == 1 and rows[0].endswith("| no |"), out  # the same stresses


def check_friction(out):
    rows = json_lines(out)
    assert [r["n"] for r in rows] == [40, 60], out
    assert all(r["checked"] > 0 and r["not_critical_by_highs"] == 0 for r in rows), out


def check_graph(out):
    assert re.search(r"^ +50 +230,300 ", out, re.M) and re.search(r"^ +100 +3,921,225 ", out,
                                                                   re.M), out
    assert re.search(r"plans on the n = 100 graph \(20 random queries\): median [\d.]+ ms",
                     out), out


def check_plans(out):
    rows = json_lines(out)
    assert len(rows) == 1 and rows[0]["object"] == "024_bowl", out
    robust, lifts = rows[0]["robust"], rows[0]["lifts"]
    for r in (robust, lifts):
        assert r["found"] == r["verified"] == rows[0]["queries"] > 0, out
    # the robust plans never need more friction inside than the lifts objective's
    assert robust["interior_mu_median"] <= lifts["interior_mu_median"], out
    assert robust["plan_mu_is_bound_share"] >= lifts["plan_mu_is_bound_share"], out


def check_scale(out):
    rows = json_lines(out)
    cases = {r["case"]: r for r in rows if "case" in r}
    assert set(cases) == {"40x1", "40x2"}, out
    assert cases["40x2"]["same_tables_as_40x1"] is True, out
    assert cases["40x2"]["n_grasps"] == cases["40x1"]["n_grasps"] > 0, out
    ref = rows[-1]["reference"]
    assert ref["same_grasps_and_depths"] is True and ref["default"]["grasps"] > 0, out


def check_slides(out):
    rows = json_lines(out)
    assert len(rows) == 1 and rows[0]["object"] == "024_bowl.stl", out
    r = rows[0]
    assert r["edges"] > 0 and r["verdicts_differ"] == 0, out
    assert r["certified"] <= r["found"] <= 6, out


def check_facets(out):
    rows = {line.split()[1]: line.split() for line in out.splitlines()
            if line.startswith("011_banana ")}
    assert set(rows) == {"coarse", "surface@10"}, out
    found, queries = map(int, rows["surface@10"][4].split("/"))
    assert 0 < found <= queries and int(rows["surface@10"][5]) == found, out  # all transfer
    assert float(rows["surface@10"][3]) > 0 == float(rows["coarse"][3]), out  # the narrowing


#: extra arguments (given the test's temporary folder) and the check of the output
KNOWN = {
    "bench_closure": (None, check_closure),
    "bench_coarse": (None, check_coarse),
    "bench_continuous": (None, check_continuous),
    "bench_dataset": (dataset_args, check_dataset),
    "bench_facets": (None, check_facets),
    "bench_fits": (None, check_fits),
    "bench_friction": (None, check_friction),
    "bench_graph": (None, check_graph),
    "bench_plans": (None, check_plans),
    "bench_scale": (lambda tmp: ["--root", str(tmp / "root")], check_scale),
    "bench_slides": (None, check_slides),
}


def test_every_known_benchmark_is_in_benchmarks():
    assert set(KNOWN) <= {p.stem for p in BENCHMARKS}


@pytest.mark.slow
@pytest.mark.parametrize("script", BENCHMARKS, ids=lambda p: p.stem)
def test_the_benchmark_runs_at_its_quick_size(script, tmp_path):
    args, check = KNOWN.get(script.stem, (None, None))
    env = dict(os.environ)
    env.pop("SNAKEMAKE_PROFILE", None)  # a user's global profile must not change the runs
    cmd = [sys.executable, str(script), "--quick", *(args(tmp_path) if args else [])]
    res = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True,
                         timeout=TIMEOUT)
    assert res.returncode == 0, res.stderr[-4000:]
    assert re.search(r"\d", res.stdout), res.stderr[-4000:]
    if check:
        check(res.stdout)
