"""What the whole test session shares: the compiled kernels, warmed once, and the workflow
runs that many tests read, made once.

``make test`` runs the suite in two processes (pytest-xdist, ``-n 2 --dist loadfile
--no-loadscope-reorder``: a test file stays in one process, so its module fixtures are
made once, and the files go out in :data:`LONGEST_FIRST` order). A run that tests of several files
read (the small solids, the bundled banana) is made by whichever process asks first, in a
folder both processes see; the other waits on the folder's lock and reads the same files.
Tests must treat a shared run as read-only, except the few in ``test_workflow.py`` that
rerun it to show that nothing changes.
"""

import fcntl
import os
import pickle
import shutil
import subprocess
import sys
import time
import traceback
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


# --------------------------------------------------------------------------- kernels


def pytest_configure(config):
    """Compile (or load) every kernel the suite calls before any test process starts, in
    two processes that compile disjoint sets, so that the test processes and the jobs of
    the first workflow runs never compile the same kernel twice at once. Skipped in the
    test processes themselves, for ``--collect-only``, and with ``REGRASP_WARM=0``."""
    config._regrasp_start = time.perf_counter()
    if hasattr(config, "workerinput") or config.option.collectonly:
        return
    if os.environ.get("REGRASP_WARM", "1") == "0":
        return
    t0 = time.perf_counter()
    groups = (("solid",), ("discrete", "polygon"))
    procs = [subprocess.Popen([sys.executable, str(HERE / "warm.py"), *parts],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for parts in groups]
    for parts, proc in zip(groups, procs):
        out, _ = proc.communicate()
        if proc.returncode != 0:
            raise pytest.UsageError(f"tests/warm.py {' '.join(parts)} failed:\n{out[-4000:]}")
    config._regrasp_warm_seconds = time.perf_counter() - t0


def pytest_terminal_summary(terminalreporter, config):
    warm = getattr(config, "_regrasp_warm_seconds", None)
    if warm is not None:
        terminalreporter.write_line(f"kernels warmed in {warm:.1f} s (tests/warm.py)")
    start = getattr(config, "_regrasp_start", None)
    if start is not None:
        terminalreporter.write_line(
            f"suite wall time: {time.perf_counter() - start:.1f} s (warm-up included)")


# --------------------------------------------------------------------------- order

#: Test files, the longest first: with ``--dist loadfile`` a process takes the next file
#: when it is done with one, so a long file must not come last (the others keep their
#: alphabetical order after these).
LONGEST_FIRST = ("test_corpus.py", "test_faults.py", "test_workflow.py", "test_benchmarks.py",
                 "test_continuous.py", "test_executors.py", "test_stages.py", "test_slides.py",
                 "test_cli.py", "test_mesh.py", "test_closure.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: files stay whole


# --------------------------------------------------------------------------- shared runs


def _shared_root(tmp_path_factory):
    """A folder every process of this session sees (the xdist workers' common parent)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def shared(tmp_path_factory, key, build):
    """``build(folder)``'s value, computed once per session across the test processes.

    The first process to take the lock builds into ``shared-<key>`` and pickles the value;
    the others wait for the lock and unpickle it. A build that raised raises again, with
    its traceback, in every process that asks (it is not retried)."""
    root = _shared_root(tmp_path_factory)
    folder = root / f"shared-{key}"
    done = root / f"shared-{key}.pickle"
    with open(root / f"shared-{key}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            if folder.exists():
                shutil.rmtree(folder)
            folder.mkdir()
            try:
                value = ("ok", build(folder))
            except BaseException:  # noqa: BLE001 - handed to every process that asks
                value = ("error", traceback.format_exc())
            tmp = done.with_suffix(".tmp")
            tmp.write_bytes(pickle.dumps(value))
            os.replace(tmp, done)
        kind, value = pickle.loads(done.read_bytes())
    if kind == "error":
        pytest.fail(f"the shared run '{key}' failed:\n{value}", pytrace=False)
    return value


@pytest.fixture(scope="session")
def shared_dataset(tmp_path_factory):
    """box.obj (with a user query file), tet.off, ball.xyz (a point cloud with normals),
    lplate.wkt (a polygon)."""
    from _workflow import SHARED

    def build(folder):
        for name, write in SHARED.items():
            write(folder / name)
        return folder

    return shared(tmp_path_factory, "dataset", build)


@pytest.fixture(scope="session")
def plain(tmp_path_factory, shared_dataset):
    """One ordinary run on the shared dataset (local executor)."""
    from _workflow import Workspace

    def build(folder):
        ws = Workspace(folder, dataset=shared_dataset)
        t0 = time.perf_counter()
        ws.proc = ws.run()
        ws.seconds = time.perf_counter() - t0
        return ws

    return shared(tmp_path_factory, "plain", build)


@pytest.fixture(scope="session")
def bundled(tmp_path_factory):
    """The bundled banana with its user queries, default slides and 30 contacts."""
    from _workflow import REPO, Workspace

    def build(folder):
        data = folder / "data"
        data.mkdir()
        for f in (REPO / "data" / "objects").glob("011_banana.*"):
            shutil.copy(f, data / f.name)
        ws = Workspace(folder / "ws", dataset=data, contacts={"count": 30},
                       mesh={"target_faces": 2000}, plans={"queries": 6})
        ws.proc = ws.run()
        return ws

    return shared(tmp_path_factory, "bundled", build)
