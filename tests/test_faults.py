"""Faults during a run: a read-only or full results folder, two runs at once, killed runs
and jobs, and an object added to the finished run.

One workspace (the shared dataset's objects but the tetrahedron) goes through every fault
in turn, each run resuming what the one before left, and the tetrahedron is then added, so
that the whole costs about one full run:

1. a read-only results folder: nothing is written;
2. a second run started while a first holds the folder is refused; the first is then
   stopped by SIGTERM as its second job starts;
3. a full disk as the box's grasps are written: that job fails, nothing of it stands,
   and the other objects go on to the end (the workflow profile's ``keep-going``);
4. the box's chain, what is left, killed at its job boundaries: the whole run SIGKILLed
   (then ``--unlock``, Snakemake's documented recovery), then single jobs SIGKILLed,
   twice;
5. a last run, which leaves nothing half-written on the way;
6. the tetrahedron dropped into the dataset: only its jobs run, and every table of the
   four objects is then the shared uninterrupted run's (``plain``), byte for byte.

The kill moments are job boundaries read from the run's log (the n-th job to start), not
clock times, so the number of kills does not depend on the machine's speed. The disk
faults are injected into every process of the run by a ``sitecustomize`` module on
``PYTHONPATH`` that makes ``os.replace`` (the last step of every atomic write) fail for
chosen targets.
"""

import os
import re
import signal
import subprocess
import time

import psutil
import pyarrow.parquet as pq
import pytest

from _workflow import (NAMES, OBJECT_RULES, POLYGON, POLYGON_TABLES, TABLES, TIMING_ITEMS,
                       Workspace, _assert_same_tables, _env, _files, _job_counts,
                       _parquet_files, _subset_dataset, _summary_without_source, _tail,
                       _temp_files)

FAIL_REPLACE = '''
import errno, os
_match, _code = os.environ["REGRASP_FAIL_MATCH"], getattr(errno, os.environ["REGRASP_FAIL_ERRNO"])
_replace = os.replace
def _failing(src, dst, *a, **k):
    if _match in os.fspath(dst):
        raise OSError(_code, os.strerror(_code), os.fspath(dst))
    return _replace(src, dst, *a, **k)
os.replace = _failing
'''


def _failing_env(folder, match, code):
    hook = folder / "hook"
    hook.mkdir(exist_ok=True)
    (hook / "sitecustomize.py").write_text(FAIL_REPLACE)
    return {"PYTHONPATH": os.pathsep.join([str(hook), os.environ.get("PYTHONPATH", "")]),
            "REGRASP_FAIL_MATCH": match, "REGRASP_FAIL_ERRNO": code}


def _run_with_env(ws, extra):
    with pytest.MonkeyPatch.context() as mp:
        for k, v in extra.items():
            mp.setenv(k, v)
        return ws.snakemake("--cores", 2)


def _logs(ws):
    return "\n".join(p.read_text(errors="replace") for p in (ws.results / "logs").rglob("*.log"))


def _readable(ws):
    for rel in _parquet_files(ws.results):
        pq.read_table(ws.results / rel)
    return True


# --------------------------------------------------------------------------- the workspace

_START = re.compile(r"^(?:local)?rule (\w+):$", re.M)


def _job_processes(pid):
    """The job processes (Snakemake's scripts) under a run's process."""
    try:
        children = psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    out = []
    for child in children:
        try:
            if any(".snakemake/scripts/" in part for part in child.cmdline()):
                out.append(child)
        except psutil.Error:
            pass
    return out


def _kill_at(ws, log, how, at, while_locked=None):
    """Run ``ws`` and kill it at a job boundary its log shows: the ``at``-th job start (an
    int) or the start of a job of the rule ``at``. ``how`` is a signal for the whole run,
    or ``"job"``: SIGKILL the job process then running (of rule ``at``, if named).
    ``while_locked()`` is called once the run holds the folder's lock, with the run
    paused (SIGSTOP) until it returns. Returns (what was killed or None when the run
    ended first, the return code, the rules started before the kill)."""
    with open(log, "w") as out:
        run = subprocess.Popen(ws.command("--cores", 2), cwd=ws.root, env=_env(), stdout=out,
                               stderr=subprocess.STDOUT, text=True, start_new_session=True)
    killed, started = None, []
    locks = ws.root / ".snakemake" / "locks"
    try:
        deadline = time.monotonic() + 600
        while killed is None and run.poll() is None:
            assert time.monotonic() < deadline, log.read_text()[-3000:]
            if while_locked is not None and locks.exists() and any(locks.iterdir()):
                os.killpg(run.pid, signal.SIGSTOP)
                try:
                    while_locked()
                finally:
                    os.killpg(run.pid, signal.SIGCONT)
                while_locked = None
            started = _START.findall(log.read_text(errors="replace"))
            if len(started) >= at if isinstance(at, int) else at in started:
                if how != "job":
                    os.killpg(run.pid, how)
                    killed = f"the run ({signal.Signals(how).name})"
                else:
                    for victim in sorted(_job_processes(run.pid), key=lambda p: p.pid):
                        try:
                            name = victim.cmdline()[-1]
                            if isinstance(at, str) and not name.endswith(f".{at}.py"):
                                continue
                            victim.kill()
                            killed = f"job {os.path.basename(name)}"
                            break
                        except psutil.Error:
                            continue
            time.sleep(0.02)
        run.wait(timeout=900)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait()
    return killed, run.returncode, started


#: The kills, in turn: (how, at which job start of that run). The first comes before the
#: full disk, at the second job start (among the first loads); the others after it, when
#: what is left is the box's chain from its graph on, one job after another: the whole run
#: SIGKILLed as the graph starts, then the slides job and the plan job SIGKILLed as each
#: starts (the workflow profile's keep-going lets the rest run). Each has its moment
#: whatever the machine's speed.
KILLS = [(signal.SIGTERM, 2), (signal.SIGKILL, "graph"), ("job", "slides"), ("job", "plan")]


#: The object added to the dataset once the faults are over (step 6).
ADDED = "tet"


@pytest.fixture(scope="module")
def faults(tmp_path_factory, shared_dataset):
    """The shared dataset through every fault in turn; ``ws.seen`` holds what each step
    left, read at its moment."""
    root = tmp_path_factory.mktemp("faults")
    data = _subset_dataset(root, shared_dataset, sorted(
        p.name for p in shared_dataset.iterdir() if not p.name.startswith(f"{ADDED}.")))
    ws = Workspace(root / "ws", dataset=data)
    seen = ws.seen = {}

    # 1. a read-only results folder: every write fails, nothing is left
    proc = _run_with_env(ws, _failing_env(root, str(ws.results), "EROFS"))
    seen["read_only"] = dict(code=proc.returncode, logs=_logs(ws), tail=_tail(proc),
                             parquet=_parquet_files(ws.results), temp=_temp_files(ws.results))

    def second():
        seen["lock"] = ws.snakemake("--cores", 2)

    def kill(i):
        how, n = KILLS[i]
        log = root / f"run-{i}.log"
        killed, code, started = _kill_at(ws, log, how, n,
                                         while_locked=second if i == 0 else None)
        summary = (ws.results / "summary.parquet").exists()
        unlock = ws.snakemake("--unlock").returncode  # needed after a SIGKILL of the run
        ws.kills.append(dict(how=how, n=n, killed=killed, code=code, started=started,
                             summary=summary, unlock=unlock, readable=_readable(ws),
                             log=log.read_text(errors="replace")[-3000:]))

    # 2. a second run while the first holds the folder (the first paused, so the second
    # surely meets it); the first then killed
    ws.kills = []
    kill(0)

    # 3. the disk fills up as the box's grasps are written
    proc = _run_with_env(ws, _failing_env(root, "grasps/object=box/", "ENOSPC"))
    seen["full_disk"] = dict(
        code=proc.returncode, logs=_logs(ws), tail=_tail(proc),
        box_grasps=ws.table("grasps", "box").exists(),
        box_graph_status=(ws.results / "objects" / "box" / "graph.json").exists(),
        other_grasps={n: pq.read_table(ws.table("grasps", n)).num_rows
                      for n in NAMES if n != "box" and ws.table("grasps", n).exists()},
        polygon_nodes=(pq.read_table(ws.table("facet_nodes", POLYGON)).num_rows
                       if ws.table("facet_nodes", POLYGON).exists() else 0),
        temp=_temp_files(ws.results), readable=_readable(ws))

    # 4. the box's chain killed
    for i in range(1, len(KILLS)):
        kill(i)

    # 5. the last run
    ws.proc = ws.run()
    before = _files(ws.results)
    seen["finished"] = dict(rows=ws.summary(), readable=_readable(ws),
                            temp=_temp_files(ws.results))

    # 6. an object added
    for src in shared_dataset.glob(f"{ADDED}.*"):
        (ws.dataset / src.name).write_bytes(src.read_bytes())
    dry = ws.snakemake("--dry-run")
    ws.proc = ws.run()
    seen["added"] = dict(before=before, dry=dry, after=_files(ws.results))
    return ws


# --------------------------------------------------------------------------- the faults


@pytest.mark.slow
def test_a_read_only_results_folder_fails_with_a_clear_error_and_writes_nothing(faults):
    s = faults.seen["read_only"]
    assert s["code"] != 0
    assert "Read-only file system" in s["logs"], s["tail"]
    assert s["parquet"] == [] and s["temp"] == []


@pytest.mark.slow
def test_a_full_disk_fails_the_job_and_names_the_file(faults):
    s = faults.seen["full_disk"]
    assert s["code"] != 0
    assert "cannot write" in s["logs"] and "grasps/object=box/part-0.parquet" in s["logs"], \
        s["tail"]
    assert "No space left on device" in s["logs"]
    # the object is not rejected for it: nothing of its graph stands; the other objects'
    # graphs do
    assert not s["box_grasps"] and not s["box_graph_status"]
    assert sorted(s["other_grasps"]) == ["ball"], s
    assert all(k > 0 for k in s["other_grasps"].values()), s
    assert s["polygon_nodes"] > 0, s
    assert s["temp"] == [] and s["readable"]


@pytest.mark.slow
def test_a_second_run_on_the_same_folder_is_refused_while_the_first_runs(faults):
    second = faults.seen["lock"]
    assert second.returncode != 0
    assert "cannot be locked" in second.output or "LockException" in second.output, \
        _tail(second)


@pytest.mark.slow
def test_every_kill_fails_the_run_and_leaves_nothing_half_written(faults):
    assert [(k["how"], k["n"]) for k in faults.kills] == KILLS
    for k in faults.kills:
        # each run had more than n jobs left, so each kill happened, whatever the speed
        assert k["killed"] is not None, k
        assert k["code"] != 0, f"killing {k['killed']} went unnoticed:\n{k['log']}"
        assert k["unlock"] == 0
        assert k["readable"]  # every file named *.parquet is a complete table, even now
    # killed before the end: no summary yet (the box's plan is missing until the last run)
    assert not any(k["summary"] for k in faults.kills)
    # the kills reached the first stages and the last ones
    rules = {r for k in faults.kills for r in k["started"]}
    assert "load" in rules and {"graph", "slides", "plan"} <= rules, rules


@pytest.mark.slow
def test_after_every_fault_the_tables_are_the_bytes_of_an_uninterrupted_run(faults, plain):
    """Once the tetrahedron is added, every table (times aside) is the same bytes as the
    plain run's, and the summary the same rows but for the data folder; every file named
    *.parquet is a complete table, at the end of the faults and after the addition; a dry
    run then has nothing to do."""
    done = faults.seen["finished"]
    assert sorted(done["rows"]) == sorted(n for n in list(NAMES) + [POLYGON] if n != ADDED)
    assert all(r["status"] == "ok" for r in done["rows"].values()), done["rows"]
    assert done["readable"] and done["temp"] == []
    names = list(NAMES) + [POLYGON]
    _assert_same_tables(plain.results, faults.results)
    assert _summary_without_source(faults.results, names) == \
        _summary_without_source(plain.results, names)
    parquet = _parquet_files(faults.results)
    timings = [p for p in parquet if p.startswith("timings" + os.sep)]
    assert timings == [p for p in _parquet_files(plain.results)
                       if p.startswith("timings" + os.sep)]
    assert len(timings) == len(TIMING_ITEMS) * len(NAMES) + 1  # a polygon's continuous
    # the tables, the summary, each solid's graph statistics before the slides' columns
    assert len(parquet) == (1 + len(NAMES) * (len(TABLES) + 1) + len(POLYGON_TABLES)
                            + len(timings))
    assert sum(p.endswith("graph_stats.parquet") for p in parquet) == len(NAMES)
    assert _readable(faults)
    assert _temp_files(faults.results) == []
    duckdb = pytest.importorskip("duckdb")
    found = duckdb.sql(
        f"SELECT object, count(*) FROM read_parquet('{faults.results}/queries/*/*.parquet', "
        "hive_partitioning = true) GROUP BY object ORDER BY object").fetchall()
    assert [o for o, _ in found] == sorted(NAMES)
    dry = faults.snakemake("--dry-run")
    assert "Nothing to be done" in dry.output, _tail(dry)


# --------------------------------------------------------------------------- a new object


@pytest.mark.slow
def test_adding_an_object_runs_only_its_jobs(faults):
    """The tetrahedron dropped into the finished run's dataset: the dry run lists only its
    jobs and the shared ones, and the run rewrites nothing of the other objects (that its
    tables are the plain run's is checked above)."""
    added = faults.seen["added"]
    shared = {"summary.parquet", "report/overview.png", "logs/summarise.log", "logs/overview.log",
              "benchmarks/summarise.tsv", "benchmarks/overview.tsv", "report/sweep.png",
              "logs/sweep_plot.log", "benchmarks/sweep_plot.tsv"}
    dry = added["dry"]
    assert dry.returncode == 0, _tail(dry)
    assert _job_counts(dry.output) == {**{r: 1 for r in OBJECT_RULES}, "summarise": 1,
                                       "overview": 1, "sweep_plot": 1, "viewer": 1,
                                       "all": 1}, _tail(dry)
    assert set(re.findall(r"wildcards: name=(\S+)", dry.output)) == {ADDED}
    for rel, stat in added["before"].items():
        if rel not in shared:
            assert added["after"].get(rel) == stat, f"{rel} was rewritten"
    assert any(rel.startswith(f"grasps/object={ADDED}/") for rel in added["after"])
    assert not any(f"={ADDED}/" in rel or f"/{ADDED}/" in rel for rel in added["before"])
