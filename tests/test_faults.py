"""Faults during a run: killed jobs, a full or read-only results folder, two runs at once.

Every case ends with the tables of an uninterrupted run (after ``--unlock`` where Snakemake
asks for it, and a rerun), and nothing half-written on the way. The disk faults are
injected into every process of the run by a ``sitecustomize`` module on ``PYTHONPATH``
that makes ``os.replace`` (the last step of every atomic write) fail for chosen targets.
"""

import os
import random
import signal
import subprocess
import time

import psutil
import pyarrow.parquet as pq
import pytest

from test_workflow import (TABLES, Workspace, _assert_same_tables, _env, _parquet_files, _tail,
                           _temp_files, write_box, write_box_queries)

NAMES = ["box", "tet"]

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


def _dataset(folder):
    from regrasp import shapes

    folder.mkdir(parents=True, exist_ok=True)
    write_box(folder / "box.obj")
    write_box_queries(folder / "box.queries.csv")
    shapes.mesh("tetrahedron").export(str(folder / "tet.off"))
    return folder


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    root = tmp_path_factory.mktemp("reference")
    ws = Workspace(root, dataset=_dataset(root / "data"))
    ws.run()
    return ws


def _with_env(extra, run):
    """``run()`` with ``extra`` in the environment (the runs' processes inherit it)."""
    with pytest.MonkeyPatch.context() as mp:
        for k, v in extra.items():
            mp.setenv(k, v)
        return run()


def _failing_env(tmp_path, match, code):
    hook = tmp_path / "hook"
    hook.mkdir(exist_ok=True)
    (hook / "sitecustomize.py").write_text(FAIL_REPLACE)
    return {"PYTHONPATH": os.pathsep.join([str(hook), os.environ.get("PYTHONPATH", "")]),
            "REGRASP_FAIL_MATCH": match, "REGRASP_FAIL_ERRNO": code}


def _logs(ws):
    return "\n".join(p.read_text(errors="replace") for p in (ws.results / "logs").rglob("*.log"))


@pytest.mark.slow
def test_a_full_disk_fails_the_job_names_the_file_and_a_rerun_completes(tmp_path, reference):
    ws = Workspace(tmp_path / "work", dataset=reference.dataset)
    env = _failing_env(tmp_path, "grasps/object=box/", "ENOSPC")
    proc = _with_env(env, lambda: ws.snakemake("--cores", 2))
    assert proc.returncode != 0
    logs = _logs(ws)
    assert "cannot write" in logs and "grasps/object=box/part-0.parquet" in logs, _tail(proc)
    assert "No space left on device" in logs
    # the object is not rejected for it: nothing of its graph stands, the other object's does
    assert not ws.table("grasps", "box").exists()
    assert not (ws.results / "objects" / "box" / "graph.json").exists()
    assert pq.read_table(ws.table("grasps", "tet")).num_rows > 0
    assert _temp_files(ws.results) == []
    for rel in _parquet_files(ws.results):
        pq.read_table(ws.results / rel)
    ws.run()
    _assert_same_tables(reference.results, ws.results, names=NAMES)


@pytest.mark.slow
def test_a_read_only_results_folder_fails_with_a_clear_error_and_writes_nothing(tmp_path,
                                                                               reference):
    ws = Workspace(tmp_path / "work", dataset=reference.dataset)
    env = _failing_env(tmp_path, str(ws.results), "EROFS")
    proc = _with_env(env, lambda: ws.snakemake("--cores", 2))
    assert proc.returncode != 0
    assert "Read-only file system" in _logs(ws), _tail(proc)
    assert _parquet_files(ws.results) == [] and _temp_files(ws.results) == []
    ws.run()
    _assert_same_tables(reference.results, ws.results, names=NAMES)


@pytest.mark.slow
def test_a_second_run_on_the_same_folder_is_refused_while_the_first_runs(tmp_path, reference):
    ws = Workspace(tmp_path / "work", dataset=reference.dataset)
    first = subprocess.Popen(ws.command("--cores", 2), cwd=ws.root, env=_env(),
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        locks = ws.root / ".snakemake" / "locks"
        while not (locks.exists() and any(locks.iterdir())):
            assert first.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        second = ws.snakemake("--cores", 2)
        assert second.returncode != 0
        assert "cannot be locked" in second.output or "LockException" in second.output, \
            _tail(second)
    finally:
        first.wait(timeout=600)
    assert first.returncode == 0
    _assert_same_tables(reference.results, ws.results, names=NAMES)


def _job_processes(proc):
    """The job processes (Snakemake's scripts) under a run's process."""
    try:
        children = psutil.Process(proc.pid).children(recursive=True)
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


def _kill_a_job(ws, rng, wait=(0.5, 8.0)):
    """Run ``ws`` and SIGKILL one of its jobs at a random moment: (the job's command or
    None when the run ended before one could be killed, the run's return code)."""
    run = subprocess.Popen(ws.command("--cores", 2), cwd=ws.root, env=_env(),
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    killed = None
    try:
        time.sleep(rng.uniform(*wait))
        deadline = time.monotonic() + 120
        while killed is None and run.poll() is None and time.monotonic() < deadline:
            jobs = _job_processes(run)
            if jobs:
                victim = rng.choice(sorted(jobs, key=lambda p: p.pid))
                try:
                    killed = " ".join(victim.cmdline()[-1:])
                    os.kill(victim.pid, signal.SIGKILL)
                except (psutil.Error, ProcessLookupError):
                    killed = None
            time.sleep(0.02)
        run.wait(timeout=600)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    return killed, run.returncode


#: Kills per workspace: each resumed run is killed again, at a random moment of what is left.
KILLS = 5


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_jobs_killed_at_random_moments_resume_to_the_same_tables(tmp_path, reference, seed):
    """A job killed at a random moment fails the run; after ``--unlock`` the next run
    resumes, and is killed again, up to :data:`KILLS` times in one workspace (so the kills
    reach every stage, not only the first ones, for about the cost of one run); then a
    last run ends with the tables of an uninterrupted run and nothing half-written."""
    rng = random.Random(seed)
    ws = Workspace(tmp_path / "work", dataset=reference.dataset)
    kills = []
    for _ in range(KILLS):
        killed, code = _kill_a_job(ws, rng)
        if killed is None:  # the run finished first: nothing left to kill
            assert code == 0
            break
        kills.append(killed)
        assert code != 0, f"killing {killed} went unnoticed"
        assert ws.snakemake("--unlock").returncode == 0
    assert len(kills) >= 2, kills
    ws.run()
    _assert_same_tables(reference.results, ws.results, names=NAMES)
    assert _temp_files(ws.results) == []
    for table in TABLES:
        assert ws.table(table, "box").exists(), table
