"""The per-object stages of the workflow (regrasp.pipeline), in-process and fast.

Discovery of a dataset folder, user query files, the summary table, the
facets table, and the rejection machinery (``_guard``): a failure inside a
stage rejects that object with a one-line reason and valid empty outputs.
The real Snakemake runs are in test_workflow.py.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from regrasp import mesh as meshmod
from regrasp import pipeline, shapes, tables

SEGMENT = dict(threshold=0.1, max_parts=8, resolution=100, preprocess_resolution=10,
               facet_angle_deg=1.0, facet_min_area=0.0, seed=0)
FRICTION = dict(mu=0.5, cone_edges=8, margin=0.01)
PLANS = dict(queries=4, objective="switches", extra_switches=0)
BOX_EXTENTS = (2.0, 1.2, 0.8)


def _touch(folder, *names, data=b"x"):
    for name in names:
        with open(os.path.join(folder, name), "wb") as f:
            f.write(data)


def _status(path):
    with open(path) as f:
        return json.load(f)


def _types(path):
    return {f.name: f.type for f in pq.read_schema(path)}


def _no_temp_files(folder):
    left = [os.path.join(r, f) for r, _, fs in os.walk(folder) for f in fs if f.startswith(".tmp-")]
    assert not left, f"temporary files left: {left}"


# --------------------------------------------------------------------------- discover


def test_discover_finds_every_supported_extension(tmp_path):
    names = ["a.obj", "b.stl", "c.ply", "d.off", "e.glb", "f.pcd", "g.xyz"]
    _touch(tmp_path, *names)
    objects, problems = pipeline.discover(str(tmp_path))
    assert problems == {}
    assert objects == {n.split(".")[0]: str(tmp_path / n) for n in names}
    assert list(objects) == sorted(objects)


def test_discover_extensions_are_case_insensitive(tmp_path):
    _touch(tmp_path, "Box.OBJ", "mug.Stl", "scan.XYZ", "part.PLY")
    objects, problems = pipeline.discover(str(tmp_path))
    assert problems == {}
    assert objects == {"Box": str(tmp_path / "Box.OBJ"), "mug": str(tmp_path / "mug.Stl"),
                       "part": str(tmp_path / "part.PLY"), "scan": str(tmp_path / "scan.XYZ")}


def test_discover_ignores_other_files_hidden_files_and_folders(tmp_path):
    _touch(tmp_path, "keep.obj", "notes.txt", "README.md", "keep.queries.csv", "photo.png",
           ".hidden.obj", "noext", "archive.obj.zip")
    (tmp_path / "folder.obj").mkdir()  # a folder named like an object is not one
    (tmp_path / "sub").mkdir()
    _touch(tmp_path / "sub", "nested.obj")  # not recursive
    objects, problems = pipeline.discover(str(tmp_path))
    assert objects == {"keep": str(tmp_path / "keep.obj")}
    assert problems == {}


def test_discover_duplicate_stems_are_a_problem_naming_both_files(tmp_path):
    _touch(tmp_path, "dup.obj", "dup.stl", "solo.off")
    objects, problems = pipeline.discover(str(tmp_path))
    assert objects == {"solo": str(tmp_path / "solo.off")}
    assert set(problems) == {"dup"}
    assert "dup.obj" in problems["dup"] and "dup.stl" in problems["dup"]
    assert "2 files" in problems["dup"]


def test_discover_duplicate_stems_differing_only_in_extension_case(tmp_path):
    _touch(tmp_path, "cup.obj", "cup.OBJ", "cup.xyz")
    objects, problems = pipeline.discover(str(tmp_path))
    assert objects == {}
    assert set(problems) == {"cup"}
    for name in ("cup.obj", "cup.OBJ", "cup.xyz"):
        assert name in problems["cup"]
    assert "3 files" in problems["cup"]


@pytest.mark.parametrize("name", ["bad name.obj", "_under.obj", "-dash.stl", "a=b.obj",
                                  "x%y.off", "café.obj", "semi;colon.ply"])
def test_discover_names_that_cannot_be_partition_values(tmp_path, name):
    _touch(tmp_path, name, "ok-1.2_x+y.obj")
    objects, problems = pipeline.discover(str(tmp_path))
    assert objects == {"ok-1.2_x+y": str(tmp_path / "ok-1.2_x+y.obj")}
    stem = os.path.splitext(name)[0]
    assert set(problems) == {stem}
    assert name in problems[stem] and "rename" in problems[stem]


def test_discover_missing_or_not_a_folder(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        pipeline.discover(str(tmp_path / "nowhere"))
    _touch(tmp_path, "file.obj")
    with pytest.raises(ValueError):
        pipeline.discover(str(tmp_path / "file.obj"))


def test_discover_empty_folder(tmp_path):
    assert pipeline.discover(str(tmp_path)) == ({}, {})


# --------------------------------------------------------------------------- user queries


CORNERS = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])


def _write_queries(path, rows, header="query,role,x,y,z"):
    with open(path, "w") as f:
        f.write(header + "\n")
        for row in rows:
            f.write(",".join(str(v) for v in row) + "\n")
    return str(path)


def _query_rows(q, start, goal, offset=0.0):
    rows = []
    for role, ids in (("start", start), ("goal", goal)):
        for i in ids:
            p = CORNERS[i] * (1.0 + offset)
            rows.append((q, role, *p))
    return rows


def test_user_queries_snap_to_the_nearest_contacts(tmp_path):
    rows = _query_rows(7, [6, 0, 3, 5], [1, 2, 4, 7], offset=0.01)
    rows += _query_rows(2, [0, 1, 2, 3], [4, 5, 6, 7], offset=0.0)
    path = _write_queries(tmp_path / "q.csv", rows)
    out = pipeline.read_user_queries(path, CORNERS, 4)
    assert [q for q, *_ in out] == [2, 7]  # sorted by query id
    q, start, goal, ssnap, gsnap = out[0]
    assert (start, goal) == ([0, 1, 2, 3], [4, 5, 6, 7])
    assert ssnap == gsnap == 0.0
    q, start, goal, ssnap, gsnap = out[1]
    assert start == [0, 3, 5, 6] and goal == [1, 2, 4, 7]  # ascending ids
    assert all(isinstance(i, int) for i in start + goal)
    assert ssnap == pytest.approx(0.01 * np.sqrt(3)) and gsnap == pytest.approx(0.01 * np.sqrt(3))


def test_user_queries_snap_distance_is_the_largest_of_the_grasp(tmp_path):
    rows = _query_rows(0, [0, 1, 2, 3], [4, 5, 6, 7])
    rows[1] = (0, "start", -1.0, -1.0, 1.3)  # corner 1 moved 0.3 along z
    path = _write_queries(tmp_path / "q.csv", rows)
    (_, start, _, ssnap, gsnap), = pipeline.read_user_queries(path, CORNERS, 4)
    assert start == [0, 1, 2, 3]
    assert ssnap == pytest.approx(0.3) and gsnap == 0.0


def test_user_queries_other_grasp_size(tmp_path):
    rows = _query_rows(0, [0, 1, 2], [5, 6, 7])
    path = _write_queries(tmp_path / "q.csv", rows)
    assert pipeline.read_user_queries(path, CORNERS, 3) == [(0, [0, 1, 2], [5, 6, 7], 0.0, 0.0)]


def test_user_queries_header_only_is_no_query(tmp_path):
    path = _write_queries(tmp_path / "q.csv", [])
    assert pipeline.read_user_queries(path, CORNERS, 4) == []


def _bad_files(tmp_path):
    good = _query_rows(0, [0, 1, 2, 3], [4, 5, 6, 7])
    cases = {
        "missing column": (_write_queries(tmp_path / "a.csv", [r[:4] for r in good],
                                          header="query,role,x,y"), "needs columns"),
        "three start points": (_write_queries(tmp_path / "b.csv", good[1:]),
                               "query 0 needs 4 start points, got 3"),
        "five goal points": (_write_queries(tmp_path / "c.csv", good + [good[-1]]),
                             "query 0 needs 4 goal points, got 5"),
        "unknown role": (_write_queries(tmp_path / "d.csv",
                                        [(0, "Start", *r[2:]) if r[1] == "start" else r
                                         for r in good]),
                         "needs 4 start points, got 0"),
        "two points, one contact": (_write_queries(tmp_path / "e.csv",
                                                   _query_rows(0, [0, 0, 2, 3], [4, 5, 6, 7])),
                                    "two start points snap to one contact"),
        "NaN coordinate": (_write_queries(tmp_path / "f.csv",
                                          [(0, "start", "nan", 0, 0)] + good[1:]),
                           "non-finite coordinates"),
        "inf coordinate": (_write_queries(tmp_path / "g.csv",
                                          good[:-1] + [(0, "goal", 1, "inf", 1)]),
                           "non-finite coordinates"),
        "text coordinate": (_write_queries(tmp_path / "h.csv",
                                           [(0, "start", "abc", 0, 0)] + good[1:]),
                            "coordinates must be numbers"),
        "text query id": (_write_queries(tmp_path / "i.csv",
                                         [("a",) + tuple(r[1:]) for r in good]),
                          "query ids must be integers"),
        "missing query id": (_write_queries(tmp_path / "j.csv",
                                            [("",) + tuple(r[1:]) for r in good]),
                             "query ids must be integers"),
        "empty file": (str(tmp_path / "k.csv"), "unreadable query file"),
        "no such file": (str(tmp_path / "nowhere.csv"), "unreadable query file"),
    }
    open(tmp_path / "k.csv", "w").close()
    return cases


CASES = ["missing column", "three start points", "five goal points", "unknown role",
         "two points, one contact", "NaN coordinate", "inf coordinate", "text coordinate",
         "text query id", "missing query id", "empty file", "no such file"]


@pytest.mark.parametrize("case", CASES)
def test_user_queries_errors_name_the_file_and_the_problem(tmp_path, case):
    path, message = _bad_files(tmp_path)[case]
    with pytest.raises(ValueError) as info:
        pipeline.read_user_queries(path, CORNERS, 4)
    text = str(info.value)
    assert text.startswith(f"{path}: "), text
    assert message in text
    assert "\n" not in text


# --------------------------------------------------------------------------- summary


SUMMARY_DOCUMENTED = ["object", "status", "reason", "extent_x", "extent_y", "extent_z",
                      "diagonal", "volume", "faces", "parts", "facets", "contacts", "n_grasps",
                      "n_edges", "n_components", "queries", "found", "switches_median"]


def _ok_status():
    return {"status": "ok", "reason": "", "source": "data/box.obj", "kind": "mesh",
            "surface": "input", "faces_in": 12, "faces": 12, "extents": [2.0, 1.2, 0.8],
            "diagonal": 2.4657, "volume": 1.92, "parts": 1, "facets": 6, "contacts": 12,
            "n_grasps": 198, "n_edges": 1815, "n_components": 1, "queries": 4, "found": 3,
            "switches_median": 2.5, "seconds": 0.1, "notes": []}


def test_summarise_rows_for_ok_rejected_and_problem_objects(tmp_path):
    pipeline.write_json(tmp_path / "box.json", _ok_status())
    # rejected at load: later stages pass on the load status
    pipeline.write_json(tmp_path / "empty.json", pipeline.rejected(
        "data/empty.obj: empty file", source="data/empty.obj"))
    # rejected at graph: the geometry columns are known, the graph ones are not
    late = {k: v for k, v in _ok_status().items()
            if k not in ("n_grasps", "n_edges", "n_components", "queries", "found",
                         "switches_median")}
    late.update(status="rejected", reason="graph failed: MemoryError: too big")
    pipeline.write_json(tmp_path / "late.json", late)
    problems = {"dup": "2 files share the name 'dup': dup.obj, dup.stl"}
    out = tmp_path / "out" / "summary.parquet"
    statuses = {name: str(tmp_path / f"{name}.json") for name in ("box", "empty", "late")}
    bad = pipeline.summarise(statuses, problems, str(out), config={"seed": 0})
    assert bad == [("dup", problems["dup"]), ("empty", "data/empty.obj: empty file"),
                   ("late", "graph failed: MemoryError: too big")]
    table = pq.read_table(out)
    assert table.schema.names == [n for n, _ in pipeline.SUMMARY_COLUMNS]
    assert set(SUMMARY_DOCUMENTED) <= set(table.schema.names)
    for name, typ in pipeline.SUMMARY_COLUMNS:
        assert table.schema.field(name).type == getattr(pa, typ)(), name
    rows = {r["object"]: r for r in table.to_pylist()}
    assert list(rows) == ["box", "dup", "empty", "late"]  # one row per object, sorted
    box = rows["box"]
    assert box["status"] == "ok" and box["reason"] == ""
    assert (box["extent_x"], box["extent_y"], box["extent_z"]) == BOX_EXTENTS
    assert (box["n_grasps"], box["n_edges"], box["found"], box["switches_median"]) == \
        (198, 1815, 3, 2.5)
    for name in ("dup", "empty"):
        r = rows[name]
        assert r["status"] == "rejected" and r["reason"]
        for col in ("extent_x", "volume", "faces", "contacts", "n_grasps", "found"):
            assert r[col] is None, (name, col)
    assert rows["empty"]["source"] == "data/empty.obj"
    assert rows["late"]["volume"] == 1.92 and rows["late"]["n_grasps"] is None
    meta = pq.read_schema(out).metadata
    assert json.loads(meta[b"regrasp.params"]) == {"seed": 0}
    assert b"regrasp.versions" in meta
    _no_temp_files(tmp_path)


def test_summarise_of_nothing_is_an_empty_valid_table(tmp_path):
    out = tmp_path / "summary.parquet"
    assert pipeline.summarise({}, {}, str(out)) == []
    table = pq.read_table(out)
    assert table.num_rows == 0
    assert table.schema.names == [n for n, _ in pipeline.SUMMARY_COLUMNS]


# --------------------------------------------------------------------------- facets


FACETS_TYPES = {"facet": pa.int32(), "nx": pa.float64(), "ny": pa.float64(), "nz": pa.float64(),
                "area": pa.float64(), "vertices": pa.list_(pa.float64())}


def test_facets_table_empty():
    for empty in (None, meshmod.planar_facets(shapes.mesh("sphere"), min_area_frac=0.5)):
        table = pipeline.facets_table(empty)
        assert table.num_rows == 0
        assert {f.name: f.type for f in table.schema} == FACETS_TYPES


def test_facets_table_of_a_box():
    box = shapes.mesh("box")
    facets = meshmod.planar_facets(box)
    table = pipeline.facets_table(facets)
    assert {f.name: f.type for f in table.schema} == FACETS_TYPES
    assert table.schema.names == list(FACETS_TYPES)
    assert table.num_rows == 6
    rows = table.to_pylist()
    assert [r["facet"] for r in rows] == list(range(6))
    normals = np.array([[r["nx"], r["ny"], r["nz"]] for r in rows])
    # inward axis normals, one per side
    assert np.allclose(np.abs(normals).sum(axis=1), 1.0)
    assert sorted(map(tuple, np.round(normals).astype(int))) == sorted(
        [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)])
    assert sum(r["area"] for r in rows) == pytest.approx(box.area)
    for r, n in zip(rows, normals):
        corners = np.array(r["vertices"]).reshape(-1, 3)
        assert len(r["vertices"]) % 3 == 0 and len(corners) == 4
        # a box side: its corners are on the face the (inward) normal points away from
        axis = int(np.argmax(np.abs(n)))
        assert np.allclose(corners[:, axis], -np.sign(n[axis]) * BOX_EXTENTS[axis] / 2)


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

    pipeline._guard("stage", status, counted_work, write_empty, str(out))
    return calls, (_status(out) if out.exists() else None)


def test_guard_ok_writes_the_work_status(tmp_path):
    calls, st = _guard(tmp_path, {"status": "ok", "source": "s"},
                       lambda: {"status": "ok", "reason": "", "n": np.int64(3)})
    assert (calls.work, calls.empty) == (1, 0)
    assert st == {"status": "ok", "reason": "", "n": 3}
    _no_temp_files(tmp_path)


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
        raise pipeline.Rejected("too few distinct contacts (2) for a 4-finger grasp")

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
    assert pipeline.rejected("a\nb\nc", source="s") == {"status": "rejected", "reason": "a",
                                                        "source": "s"}
    assert pipeline.rejected("")["reason"] == ""


# --------------------------------------------------------------------------- stages


@pytest.fixture(scope="module")
def box_stages(tmp_path_factory):
    """Every stage, in-process, on a box: the paths of their outputs."""
    d = tmp_path_factory.mktemp("stages")
    src = str(d / "box.obj")
    shapes.mesh("box").export(src)
    p = {name: str(d / name) for name in (
        "loaded.ply", "load.json", "decimated.ply", "decimate.json", "parts.ply", "labels.npz",
        "facets.parquet", "segment.json", "contacts.parquet", "sample.json", "grasps.parquet",
        "stats.parquet", "graph.json", "queries.parquet", "plans.parquet", "plan.json")}
    pipeline.stage_load(src, p["loaded.ply"], p["load.json"])
    pipeline.stage_decimate(p["loaded.ply"], p["load.json"], 200, p["decimated.ply"],
                            p["decimate.json"])
    pipeline.stage_segment(p["decimated.ply"], p["decimate.json"], SEGMENT, p["parts.ply"],
                           p["labels.npz"], p["facets.parquet"], p["segment.json"])
    pipeline.stage_sample(p["decimated.ply"], p["labels.npz"], p["segment.json"], 10, 0,
                          p["contacts.parquet"], p["sample.json"])
    pipeline.stage_graph(p["contacts.parquet"], p["sample.json"], FRICTION, p["grasps.parquet"],
                         p["stats.parquet"], p["graph.json"])
    pipeline.stage_plan(p["contacts.parquet"], p["grasps.parquet"], p["stats.parquet"],
                        p["graph.json"], PLANS, 0, None, p["queries.parquet"],
                        p["plans.parquet"], p["plan.json"])
    p["dir"] = str(d)
    return p


def test_stages_on_a_box(box_stages):
    p = box_stages
    for stage in ("load", "decimate", "segment", "sample", "graph", "plan"):
        st = _status(p[f"{stage}.json"])
        assert st["status"] == "ok", (stage, st)
    st = _status(p["plan.json"])
    assert st["contacts"] == 10 and st["facets"] == 6 and st["queries"] == 4
    assert st["n_grasps"] == pq.read_table(p["grasps.parquet"]).num_rows > 0
    assert st["user_query_error"] == ""
    assert pq.read_table(p["contacts.parquet"]).num_rows == 10
    _no_temp_files(p["dir"])


def _copy_upstream(box_stages, tmp_path, status_name):
    """A stage's inputs in tmp_path (statuses may then be changed)."""
    import shutil

    for name in ("decimated.ply", "labels.npz", "contacts.parquet", "grasps.parquet",
                 "stats.parquet", status_name):
        shutil.copy(box_stages[name], tmp_path / name)
    return {name: str(tmp_path / name) for name in os.listdir(tmp_path)}


def test_unexpected_error_in_sample_rejects_with_empty_valid_contacts(box_stages, tmp_path,
                                                                      monkeypatch):
    p = _copy_upstream(box_stages, tmp_path, "segment.json")

    def broken(*args, **kwargs):
        raise ZeroDivisionError("division by zero in the sampler")

    monkeypatch.setattr(meshmod, "sample_contacts", broken)
    out, st_path = str(tmp_path / "c.parquet"), str(tmp_path / "sample.out.json")
    pipeline.stage_sample(p["decimated.ply"], p["labels.npz"], p["segment.json"], 10, 0, out,
                          st_path)
    st = _status(st_path)
    assert st["status"] == "rejected"
    assert st["reason"] == "sample failed: ZeroDivisionError: division by zero in the sampler"
    assert st["source"] == _status(p["segment.json"])["source"]
    table = pq.read_table(out)
    assert table.num_rows == 0
    types = _types(out)
    assert types["point"] == pa.int32()
    for c in ("x", "y", "z", "nx", "ny", "nz"):
        assert types[c] == pa.float64()
    assert {"face", "part", "facet"} <= set(types)
    assert tables.read_params(out) == {"status": "rejected"}
    _no_temp_files(tmp_path)


def test_unexpected_error_in_graph_rejects_with_empty_valid_tables(box_stages, tmp_path,
                                                                   monkeypatch):
    from regrasp import switching

    p = _copy_upstream(box_stages, tmp_path, "sample.json")
    grasps, stats, st_path = (str(tmp_path / n) for n in ("g.parquet", "s.parquet", "g.json"))

    def broken(*args, **kwargs):
        # fail after a partial output, which write_empty must replace
        pq.write_table(pa.table({"junk": [1]}), grasps)
        raise MemoryError("out of memory")

    monkeypatch.setattr(switching.SwitchingGraph, "from_contacts", broken)
    pipeline.stage_graph(p["contacts.parquet"], p["sample.json"], FRICTION, grasps, stats,
                         st_path)
    st = _status(st_path)
    assert st["status"] == "rejected"
    assert st["reason"] == "graph failed: MemoryError: out of memory"
    for path, name in ((grasps, "grasps"), (stats, "stats")):
        table = pq.read_table(path)
        assert table.num_rows == 0
        assert table.schema.remove_metadata() == tables.schema(name), name
    _no_temp_files(tmp_path)


def test_unreadable_contacts_reject_the_graph_stage(box_stages, tmp_path):
    p = _copy_upstream(box_stages, tmp_path, "sample.json")
    with open(p["contacts.parquet"], "wb") as f:
        f.write(b"not parquet at all")
    grasps, stats, st_path = (str(tmp_path / n) for n in ("g.parquet", "s.parquet", "g.json"))
    pipeline.stage_graph(p["contacts.parquet"], p["sample.json"], FRICTION, grasps, stats,
                         st_path)
    st = _status(st_path)
    assert st["status"] == "rejected"
    assert st["reason"].startswith("graph failed: ValueError: ")
    assert "not a readable Parquet file" in st["reason"] and "\n" not in st["reason"]
    assert pq.read_table(grasps).num_rows == 0 and pq.read_table(stats).num_rows == 0


def test_unexpected_error_in_plan_rejects_with_empty_valid_tables(box_stages, tmp_path,
                                                                  monkeypatch):
    from regrasp import search

    p = _copy_upstream(box_stages, tmp_path, "graph.json")

    def broken(*args, **kwargs):
        raise IndexError("index 99 is out of bounds")

    monkeypatch.setattr(search, "plan_rows", broken)
    queries, plans, st_path = (str(tmp_path / n) for n in ("q.parquet", "p.parquet", "p.json"))
    pipeline.stage_plan(p["contacts.parquet"], p["grasps.parquet"], p["stats.parquet"],
                        p["graph.json"], PLANS, 0, None, queries, plans, st_path)
    st = _status(st_path)
    assert st["status"] == "rejected"
    assert st["reason"] == "plan failed: IndexError: index 99 is out of bounds"
    assert st["source"] == _status(p["graph.json"])["source"]
    assert pq.read_table(queries).num_rows == 0 and pq.read_table(plans).num_rows == 0
    assert pq.read_schema(queries).remove_metadata() == pipeline._queries_schema()
    assert pq.read_schema(plans).remove_metadata() == tables.schema("plans")


def test_rejection_upstream_flows_through_every_later_stage(box_stages, tmp_path):
    reason = "data/box.obj: encloses no volume: not watertight after repair (3 open edges)"
    load = str(tmp_path / "load.json")
    pipeline.write_json(load, pipeline.rejected(reason, source="data/box.obj"))
    pipeline.write_mesh(str(tmp_path / "loaded.ply"), None)
    t = {n: str(tmp_path / n) for n in ("loaded.ply", "dec.ply", "dec.json", "parts.ply",
                                         "labels.npz", "facets.parquet", "seg.json",
                                         "contacts.parquet", "sample.json", "grasps.parquet",
                                         "stats.parquet", "graph.json", "queries.parquet",
                                         "plans.parquet", "plan.json")}
    pipeline.stage_decimate(t["loaded.ply"], load, 200, t["dec.ply"], t["dec.json"])
    pipeline.stage_segment(t["dec.ply"], t["dec.json"], SEGMENT, t["parts.ply"], t["labels.npz"],
                           t["facets.parquet"], t["seg.json"])
    pipeline.stage_sample(t["dec.ply"], t["labels.npz"], t["seg.json"], 10, 0,
                          t["contacts.parquet"], t["sample.json"])
    pipeline.stage_graph(t["contacts.parquet"], t["sample.json"], FRICTION, t["grasps.parquet"],
                         t["stats.parquet"], t["graph.json"])
    pipeline.stage_plan(t["contacts.parquet"], t["grasps.parquet"], t["stats.parquet"],
                        t["graph.json"], PLANS, 0, None, t["queries.parquet"],
                        t["plans.parquet"], t["plan.json"])
    for st in ("dec.json", "seg.json", "sample.json", "graph.json", "plan.json"):
        assert _status(t[st]) == {"status": "rejected", "reason": reason,
                                  "source": "data/box.obj"}, st
    for name in ("facets.parquet", "contacts.parquet", "grasps.parquet", "stats.parquet",
                 "queries.parquet", "plans.parquet"):
        assert pq.read_table(t[name]).num_rows == 0, name
    assert len(pipeline.read_mesh(t["dec.ply"]).faces) == 0
    assert len(np.load(t["labels.npz"])["face_part"]) == 0
    _no_temp_files(tmp_path)


def test_stage_load_rejects_a_bad_file_with_empty_outputs(tmp_path):
    src = tmp_path / "open.obj"
    src.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    pipeline.stage_load(str(src), str(tmp_path / "m.ply"), str(tmp_path / "load.json"))
    st = _status(tmp_path / "load.json")
    assert st["status"] == "rejected" and st["source"] == str(src)
    assert st["reason"].startswith(f"{src}: encloses no volume")
    assert len(pipeline.read_mesh(str(tmp_path / "m.ply")).faces) == 0


def test_user_queries_in_the_plan_stage(box_stages, tmp_path):
    p = _copy_upstream(box_stages, tmp_path, "graph.json")
    points = pq.read_table(p["contacts.parquet"]).select(["x", "y", "z"]).to_pandas().to_numpy()
    grasps = pq.read_table(p["grasps.parquet"]).to_pylist()
    # an FC grasp to an FC grasp, given as points a little off the contacts
    start, goal = grasps[0]["points"], grasps[-1]["points"]
    rows = [(5, "start", *(points[i] + 1e-3)) for i in start]
    rows += [(5, "goal", *(points[i] - 1e-3)) for i in goal]
    user = _write_queries(tmp_path / "box.queries.csv", rows)
    queries, plans, st_path = (str(tmp_path / n) for n in ("q.parquet", "p.parquet", "p.json"))
    pipeline.stage_plan(p["contacts.parquet"], p["grasps.parquet"], p["stats.parquet"],
                        p["graph.json"], PLANS, 0, user, queries, plans, st_path)
    st = _status(st_path)
    assert st["status"] == "ok" and st["user_query_error"] == ""
    q = pq.read_table(queries).to_pylist()
    assert [r["source"] for r in q] == ["random"] * PLANS["queries"] + ["user:5"]
    mine = q[-1]
    assert mine["start"] == start and mine["goal"] == goal
    assert mine["start_snap"] == pytest.approx(np.sqrt(3) * 1e-3)
    assert mine["goal_snap"] == pytest.approx(np.sqrt(3) * 1e-3)
    assert mine["found"] == (mine["reason"] == "")


def test_bad_user_query_file_is_noted_and_random_queries_still_answered(box_stages, tmp_path):
    p = _copy_upstream(box_stages, tmp_path, "graph.json")
    user = _write_queries(tmp_path / "box.queries.csv", [(0, "start", 0, 0, 0)])
    queries, plans, st_path = (str(tmp_path / n) for n in ("q.parquet", "p.parquet", "p.json"))
    pipeline.stage_plan(p["contacts.parquet"], p["grasps.parquet"], p["stats.parquet"],
                        p["graph.json"], PLANS, 0, user, queries, plans, st_path)
    st = _status(st_path)
    assert st["status"] == "ok"
    assert st["user_query_error"].startswith(f"{user}: query 0 needs 4 start points")
    q = pq.read_table(queries).to_pylist()
    assert [r["source"] for r in q] == ["random"] * PLANS["queries"]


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
        from regrasp import tables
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
    pipeline.write_json(path, {"b": np.float64(1.5), "a": np.arange(3)})
    assert path.read_text() == '{\n "a": [\n  0,\n  1,\n  2\n ],\n "b": 1.5\n}\n'
    with pytest.raises(TypeError):
        pipeline.write_json(path, {"bad": object()})
    assert os.listdir(tmp_path / "sub") == ["s.json"]  # the old file kept, no temp file
    assert _status(path) == {"a": [0, 1, 2], "b": 1.5}


# --------------------------------------------------------------------------- continuous graph

CONTINUOUS = {"max_facets": 40, "max_choices": 4, "max_pieces": 4, "coverage_samples": 300,
              "queries": 3}
FACET_TABLES = ("facet_nodes", "facet_edges", "facet_queries", "facet_plans")


def _continuous_outs(d, polygon=False):
    names = FACET_TABLES + (("facets",) if polygon else ())
    return {n: str(d / f"{n}.parquet") for n in names}


def test_stage_continuous_on_the_box_facets(box_stages, tmp_path):
    p = box_stages
    outs = _continuous_outs(tmp_path)
    js = str(tmp_path / "continuous.json")
    pipeline.stage_continuous(p["dir"] + "/box.obj", p["facets.parquet"], p["segment.json"],
                              CONTINUOUS, FRICTION, 0, outs, js)
    st = _status(js)
    assert st["status"] == "ok", st
    assert st["facet_elements"] == 6 and st["facet_nodes"] > 0
    assert st["facet_false_claims"] == 0
    nodes = pq.read_table(outs["facet_nodes"]).to_pydict()
    assert all(len(f) == 4 and len(x) == 12 for f, x in zip(nodes["facets"], nodes["positions"]))
    q = pq.read_table(outs["facet_queries"]).to_pydict()
    assert len(q["query"]) == 3
    assert all(v for v, f in zip(q["verified"], q["found"]) if f)
    edges = pq.read_table(outs["facet_edges"]).to_pydict()
    assert all(len(f) == 5 and len(x) == 15 for f, x in zip(edges["facets"], edges["positions"]))
    # the discrete graph's stats carry the continuous graph's figures
    stats = str(tmp_path / "stats.parquet")
    pipeline.stage_graph(p["contacts.parquet"], p["sample.json"], FRICTION,
                         str(tmp_path / "grasps.parquet"), stats, str(tmp_path / "g.json"),
                         in_continuous=js)
    row = pq.read_table(stats).to_pylist()[0]
    assert row["facet_nodes"] == st["facet_nodes"] and row["facet_status"] == "ok"
    _no_temp_files(str(tmp_path))


def test_stage_continuous_on_a_polygon(tmp_path):
    src = tmp_path / "L.wkt"
    src.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))")
    outs = _continuous_outs(tmp_path, polygon=True)
    js = str(tmp_path / "continuous.json")
    pipeline.stage_continuous(str(src), None, None, CONTINUOUS, FRICTION, 0, outs, js)
    st = _status(js)
    assert st["status"] == "ok" and st["kind"] == "polygon"
    assert st["facet_coverage"] > 0.8 and st["facet_false_claims"] == 0
    assert pq.read_table(outs["facets"]).num_rows == 6
    stats = str(tmp_path / "stats.parquet")
    pipeline.stage_polygon_stats(js, stats)
    row = pq.read_table(stats).to_pylist()[0]
    assert row["n_grasps"] is None and row["facet_edges"] == st["facet_edges"]


@pytest.mark.parametrize("text,reason", [
    ("POLYGON ((0 0, 1 1, 1 0, 0 1, 0 0))", "not a simple polygon"),
    ("POLYGON ((0 0, nan 0, 1 1, 0 0))", "bad.wkt"),
    ("not wkt at all", "bad.wkt"),
])
def test_stage_continuous_rejects_bad_polygons_naming_the_file(tmp_path, text, reason):
    src = tmp_path / "bad.wkt"
    src.write_text(text)
    outs = _continuous_outs(tmp_path, polygon=True)
    js = str(tmp_path / "continuous.json")
    pipeline.stage_continuous(str(src), None, None, CONTINUOUS, FRICTION, 0, outs, js)
    st = _status(js)
    assert st["status"] == "rejected" and reason in st["reason"]
    for path in outs.values():
        assert pq.read_table(path).num_rows == 0
    _no_temp_files(str(tmp_path))


def test_stage_continuous_with_too_many_facets_uses_the_largest(tmp_path):
    # a 10-facet prism (8 sides, 2 caps) with max_facets 8: the two caps and
    # two sides go; tables name facets by their ids in the facets table
    import trimesh

    from regrasp import mesh as meshmod

    m = trimesh.creation.cylinder(radius=1.0, height=6.0, sections=8)
    f = meshmod.planar_facets(m)
    facets = str(tmp_path / "facets.parquet")
    tables.write_table(pipeline.facets_table(f), facets)
    seg = str(tmp_path / "segment.json")
    with open(seg, "w") as fh:
        json.dump({"status": "ok", "centroid": [0.0, 0.0, 0.0]}, fh)
    outs = _continuous_outs(tmp_path)
    js = str(tmp_path / "continuous.json")
    pipeline.stage_continuous(str(tmp_path / "prism.obj"), facets, seg,
                              dict(CONTINUOUS, max_facets=8), FRICTION, 0, outs, js)
    st = _status(js)
    assert st["status"] == "ok", st.get("reason")
    assert st["facet_elements"] == 8 and st["facet_elements_total"] == 10
    area = np.asarray(f.areas)
    used = np.sort(np.argsort(-area, kind="stable")[:8])
    assert st["facet_size_share"] == pytest.approx(area[used].sum() / area.sum())
    assert "the 8 largest of 10 facets" in st["facet_note"]
    seen = set()
    for name in ("facet_nodes", "facet_edges", "facet_plans"):
        for row in pq.read_table(outs[name]).column("facets").to_pylist():
            seen.update(row)
    assert seen and seen <= set(used.tolist())
    # the two caps are the smallest facets: no grasp uses them
    caps = np.flatnonzero(np.abs(np.asarray(f.normals)[:, 2]) > 0.9)
    assert not (seen & set(caps.tolist()))


def test_stage_continuous_answers_a_users_facet_queries(tmp_path):
    from regrasp import continuous, polygon as polymod

    src = tmp_path / "L.wkt"
    src.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))")
    g = continuous.build_graph(continuous.polygon_elements(polymod.read_polygon(str(src))))
    a, b = 0, g.n_nodes - 1
    pa = g.positions(g.tuples[g.node_tuple[a]], g.node_witness(a))
    pb = g.positions(g.tuples[g.node_tuple[b]], g.node_witness(b))
    rows = ["query,role,x,y,z"]
    for role, pts in (("start", pa), ("goal", pb)):
        rows += [f"7,{role},{x},{y},{z}" for x, y, z in pts]
    rows += [f"8,start,{x},{y},{z}" for x, y, z in pa] + ["8,goal,5,5,0"] * 3
    user = tmp_path / "L.facet_queries.csv"
    user.write_text("\n".join(rows) + "\n")
    outs = _continuous_outs(tmp_path, polygon=True)
    js = str(tmp_path / "continuous.json")
    pipeline.stage_continuous(str(src), None, None, dict(CONTINUOUS, queries=1), FRICTION, 0,
                              outs, js, user_queries=str(user))
    st = _status(js)
    assert st["status"] == "ok" and st["facet_user_query_error"] == ""
    q = {r["source"]: r for r in pq.read_table(outs["facet_queries"]).to_pylist()}
    assert set(q) == {"random", "user:7", "user:8"}
    assert q["user:7"]["found"] and q["user:7"]["verified"]
    assert not q["user:8"]["found"] and "boundary" in q["user:8"]["reason"]


def test_bad_facet_query_file_is_noted_and_random_queries_still_run(tmp_path):
    src = tmp_path / "L.wkt"
    src.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))")
    user = tmp_path / "L.facet_queries.csv"
    user.write_text("query,role,x,y,z\n1,start,0,0,0\n")
    outs = _continuous_outs(tmp_path, polygon=True)
    js = str(tmp_path / "continuous.json")
    pipeline.stage_continuous(str(src), None, None, dict(CONTINUOUS, queries=2), FRICTION, 0,
                              outs, js, user_queries=str(user))
    st = _status(js)
    assert st["status"] == "ok"
    assert str(user) in st["facet_user_query_error"] and "3 start points" in \
        st["facet_user_query_error"]
    assert pq.read_table(outs["facet_queries"]).num_rows == 2
