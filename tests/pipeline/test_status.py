"""Statuses, the rejection guard and atomic writes (regrasp.pipeline.status, regrasp.pipeline.io.artifacts)."""

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from _helpers import no_temp_files, read_status
from regrasp import errors
from regrasp.pipeline.io import artifacts as files
from regrasp.pipeline import status as statusmod


# --------------------------------------------------------------------------- _guard


class _Calls:
    def __init__(self):
        self.empty = 0
        self.work = 0


def _guard(tmp_path, status, work):
    calls = _Calls()
    out = tmp_path / "stage.json"

    def counted_work():
        calls.work += 1
        return work()

    def write_empty():
        calls.empty += 1

    statusmod.guard("stage", status, counted_work, write_empty, str(out))
    return calls, (read_status(out) if out.exists() else None)


def test_guard_ok_writes_the_workstatus(tmp_path):
    calls, st = _guard(tmp_path, {"status": "ok", "source": "s"},
                       lambda: {"status": "ok", "reason": "", "n": np.int64(3)})
    assert (calls.work, calls.empty) == (1, 0)
    assert st == {"status": "ok", "reason": "", "n": 3}
    no_temp_files(tmp_path)


def test_guard_unexpected_exception_is_a_rejection_with_its_reason(tmp_path, capfd):
    def work():
        raise RuntimeError("the kernel broke\nsecond line of the message")

    calls, st = _guard(tmp_path, {"status": "ok", "source": "data/x.obj"}, work)
    assert (calls.work, calls.empty) == (1, 1)
    assert st == {"status": "rejected", "source": "data/x.obj",
                  "reason": "stage failed: RuntimeError: the kernel broke"}
    err = capfd.readouterr().err
    assert "Traceback" in err and "the kernel broke" in err  # the job's log has the traceback


def test_guard_rejected_keeps_the_message_without_traceback(tmp_path, capfd):
    def work():
        raise errors.Rejected("too few distinct contacts (2) for a 4-finger grasp")

    calls, st = _guard(tmp_path, {"status": "ok", "source": "src"}, work)
    assert (calls.work, calls.empty) == (1, 1)
    assert st == {"status": "rejected", "source": "src",
                  "reason": "too few distinct contacts (2) for a 4-finger grasp"}
    assert "Traceback" not in capfd.readouterr().err


def test_guard_passes_an_upstream_rejection_on(tmp_path):
    upstream = {"status": "rejected", "reason": "x.obj: empty file", "source": "x.obj",
                "faces": None}
    calls, st = _guard(tmp_path, upstream, lambda: pytest.fail("work ran for a rejected object"))
    assert (calls.work, calls.empty) == (0, 1)
    assert st == upstream


@pytest.mark.parametrize("exc", [KeyboardInterrupt, SystemExit])
def test_guard_does_not_turn_an_interrupt_into_a_rejection(tmp_path, exc):
    def work():
        raise exc()

    with pytest.raises(exc):
        _guard(tmp_path, {"status": "ok"}, work)
    assert not (tmp_path / "stage.json").exists()  # the job fails; nothing claims success


def test_rejected_reason_is_one_line():
    assert statusmod.rejected("a\nb\nc", source="s") == {"status": "rejected", "reason": "a",
                                                        "source": "s"}
    assert statusmod.rejected("")["reason"] == ""


# --------------------------------------------------------------------------- atomic writes


def test_a_writer_killed_mid_write_leaves_no_parquet_file(tmp_path):
    """What a killed job leaves behind is not picked up as a table.

    The writer is killed (SIGKILL: no cleanup runs) halfway through writing a
    partition; a glob over the partitions, as in the README's DuckDB query,
    must still read only complete files.
    """
    script = textwrap.dedent("""
        import os, signal, sys
        import pyarrow as pa, pyarrow.parquet as pq
        from regrasp.pipeline.io import tables
        root = sys.argv[1]
        tables.write_table(pa.table({"x": [1, 2]}), f"{root}/t/object=a/part-0.parquet")
        def dying(table, where, **kwargs):
            with open(where, "wb") as f:
                f.write(b"PAR1 and half a file")
            os.kill(os.getpid(), signal.SIGKILL)
        pq.write_table = dying
        tables.write_table(pa.table({"x": [3]}), f"{root}/t/object=b/part-0.parquet")
    """)
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path)], capture_output=True)
    assert proc.returncode == -signal.SIGKILL
    left = os.listdir(tmp_path / "t" / "object=b")
    assert left and all(name.startswith(".tmp-") for name in left)  # the partial file
    assert not [n for n in left if n.endswith(".parquet")]
    duckdb = pytest.importorskip("duckdb")
    rows = duckdb.sql(f"SELECT x, object FROM read_parquet('{tmp_path}/t/*/*.parquet', "
                      "hive_partitioning = true) ORDER BY x").fetchall()
    assert rows == [(1, "a"), (2, "a")]
    import pandas as pd

    assert pd.read_parquet(tmp_path / "t")["x"].tolist() == [1, 2]


def test_write_json_is_atomic_and_sorted(tmp_path):
    path = tmp_path / "sub" / "s.json"
    files.write_json(path, {"b": np.float64(1.5), "a": np.arange(3)})
    assert path.read_text() == '{\n "a": [\n  0,\n  1,\n  2\n ],\n "b": 1.5\n}\n'
    with pytest.raises(TypeError):
        files.write_json(path, {"bad": object()})
    assert os.listdir(tmp_path / "sub") == ["s.json"]  # the old file kept, no temp file
    assert read_status(path) == {"a": [0, 1, 2], "b": 1.5}


@pytest.mark.parametrize("code", ["ENOSPC", "EROFS", "EACCES"])
@pytest.mark.parametrize("where", ["write", "rename"])
def test_a_full_or_read_only_folder_is_a_write_error_and_leaves_the_old_file(tmp_path,
                                                                         monkeypatch, code,
                                                                         where):
    import errno

    import pyarrow as pa

    from regrasp.pipeline.io import tables

    path = tmp_path / "grasps" / "object=a" / "part-0.parquet"
    tables.write_table(pa.table({"x": [1, 2]}), path)
    before = path.read_bytes()
    err = OSError(getattr(errno, code), os.strerror(getattr(errno, code)))
    if where == "write":
        def failing(table, where_, **kwargs):
            with open(where_, "wb") as f:
                f.write(b"PAR1 and half")
            raise err
        monkeypatch.setattr("pyarrow.parquet.write_table", failing)
    else:
        def failing_replace(src, dst):
            raise err
        monkeypatch.setattr(files.os, "replace", failing_replace)
    with pytest.raises(errors.WriteError) as info:
        tables.write_table(pa.table({"x": [3]}), path)
    assert info.value.errno == getattr(errno, code)
    assert str(path) in str(info.value) and os.strerror(getattr(errno, code)) in str(info.value)
    assert "\n" not in str(info.value)
    assert path.read_bytes() == before
    no_temp_files(tmp_path)


def test_the_guard_lets_a_write_error_through_and_rejects_nothing(tmp_path):
    import errno

    out = tmp_path / "stage.json"
    empty = []

    def work():
        raise errors.WriteError(errno.ENOSPC, "cannot write x: No space left on device")

    with pytest.raises(errors.WriteError):
        statusmod.guard("graph", {"status": "ok"}, work, lambda: empty.append(1), out)
    assert not out.exists() and empty == []
    # any other failure still rejects the object only
    statusmod.guard("graph", {"status": "ok"}, lambda: 1 / 0, lambda: empty.append(1), out)
    assert read_status(out)["status"] == "rejected" and empty == [1]
