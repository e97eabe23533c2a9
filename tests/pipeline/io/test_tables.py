"""Parquet tables: schemas of docs/design.md §8, round trips, atomic writes, errors."""

import json
import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import regrasp
from regrasp.geometry import shapes
from regrasp.discrete import switching
from regrasp.pipeline.io import tables

# docs/design.md §8, written out here so a change to tables.schema() is caught.
GRASPS_TYPES = {"grasp": pa.int64(), "points": pa.list_(pa.int32()),
                "component": pa.int32(), "score": pa.float64(), "mu_min": pa.float64()}
STATS_FIRST = ["n_points", "n_grasps", "n_edges", "n_components", "largest_component",
               "fc_tests"]


def _types(schema):
    return {f.name: f.type for f in schema}


def _listing(folder):
    return sorted(os.listdir(folder))


@pytest.fixture(scope="module")
def box_graph():
    points, normals = shapes.sample_shape("box", 14)
    return switching.SwitchingGraph.from_contacts(points, normals)


# ---------------------------------------------------------------------------
# contacts


def test_contacts_round_trip_3d(tmp_path):
    points, normals, faces = shapes.sample_mesh(shapes.mesh("box"), 20, seed=3)
    part = np.array([f"part{i % 3}" for i in range(20)])
    center, radius = np.array([0.1, -0.2, 0.3]), 1.75
    table = tables.contacts_table(points, normals, extra={"face": faces, "part": part},
                                  center=center, radius=radius)
    path = tmp_path / "contacts.parquet"
    tables.write_table(table, path, params={"seed": 3})

    got = pq.read_table(path)
    assert got.column_names == ["point", "x", "y", "z", "nx", "ny", "nz", "face", "part"]
    types = _types(got.schema)
    assert types["point"] == pa.int32()
    for c in ("x", "y", "z", "nx", "ny", "nz"):
        assert types[c] == pa.float64()
    assert types["face"] == pa.int64()
    assert pa.types.is_string(types["part"]) or pa.types.is_large_string(types["part"])
    assert got["point"].to_pylist() == list(range(20))
    assert got["face"].to_pylist() == faces.tolist()
    assert got["part"].to_pylist() == part.tolist()

    p, n, c, r = tables.read_contacts(path)
    assert p.dtype == np.float64 and n.dtype == np.float64
    np.testing.assert_array_equal(p, points)
    np.testing.assert_array_equal(n, normals)
    np.testing.assert_array_equal(c, center)
    assert r == radius
    # the table's own metadata survives write_table's additions
    assert tables.read_params(path) == {"seed": 3}


def test_contacts_round_trip_2d(tmp_path):
    points, normals, edges = shapes.sample_polygon(shapes.polygon("lshape"), 12, seed=1)
    table = tables.contacts_table(points, normals, extra={"edge": edges},
                                  center=[0.5, 0.5], radius=2.0)
    path = tmp_path / "c2.parquet"
    tables.write_table(table, path)
    got = pq.read_table(path)
    assert got.column_names == ["point", "x", "y", "nx", "ny", "edge"]
    assert "z" not in got.column_names and "nz" not in got.column_names
    p, n, c, r = tables.read_contacts(path)
    assert p.shape == (12, 2) and n.shape == (12, 2)
    np.testing.assert_array_equal(p, points)
    np.testing.assert_array_equal(n, normals)
    np.testing.assert_array_equal(c, [0.5, 0.5])
    assert r == 2.0


def test_contacts_without_frame_metadata(tmp_path):
    points, normals = shapes.sample_shape("cube", 6)
    path = tmp_path / "c.parquet"
    tables.write_table(tables.contacts_table(points, normals), path)
    p, n, c, r = tables.read_contacts(path)
    np.testing.assert_array_equal(p, points)
    assert c is None and r is None
    assert tables.read_params(path) == {}


def test_contacts_without_point_column_are_accepted(tmp_path):
    points, normals = shapes.sample_shape("cube", 5)
    path = tmp_path / "c.parquet"
    pq.write_table(tables.contacts_table(points, normals).drop_columns(["point"]), path)
    p, _, _, _ = tables.read_contacts(path)
    np.testing.assert_array_equal(p, points)


# ---------------------------------------------------------------------------
# read_contacts errors name the file and the reason


def _write_contacts(path, table):
    pq.write_table(table, path)
    return path


def test_read_contacts_missing_file(tmp_path):
    path = tmp_path / "nowhere.parquet"
    with pytest.raises(ValueError, match="no such file") as err:
        tables.read_contacts(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("content", [b"", b"not parquet at all", b"PAR1" + b"\0" * 64])
def test_read_contacts_garbage_file(tmp_path, content):
    path = tmp_path / "garbage.parquet"
    path.write_bytes(content)
    with pytest.raises(ValueError, match="not a readable Parquet file") as err:
        tables.read_contacts(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("drop, missing", [
    (["ny"], "ny"),
    (["x", "nx"], "nx, x"),
    (["x", "y", "z", "nx", "ny", "nz"], "nx, ny, x, y"),
])
def test_read_contacts_missing_columns(tmp_path, drop, missing):
    points, normals = shapes.sample_shape("cube", 6)
    path = _write_contacts(tmp_path / "c.parquet",
                           tables.contacts_table(points, normals).drop_columns(drop))
    with pytest.raises(ValueError, match="missing column") as err:
        tables.read_contacts(path)
    assert str(path) in str(err.value)
    assert missing in str(err.value)


@pytest.mark.parametrize("drop", ["nz", "z"])
def test_read_contacts_half_3d_table_reports_missing_column(tmp_path, drop):
    points, normals = shapes.sample_shape("cube", 6)
    path = _write_contacts(tmp_path / "c.parquet",
                           tables.contacts_table(points, normals).drop_columns([drop]))
    with pytest.raises(ValueError, match=f"missing column.*{drop}"):
        tables.read_contacts(path)


@pytest.mark.parametrize("ids", [
    np.arange(1, 7),             # 1..n
    np.array([0, 1, 2, 3, 5, 4]),  # a permutation
    np.array([0, 1, 2, 2, 3, 4]),  # a duplicate
])
def test_read_contacts_point_ids_must_be_row_numbers(tmp_path, ids):
    points, normals = shapes.sample_shape("cube", 6)
    t = tables.contacts_table(points, normals)
    t = t.set_column(0, "point", pa.array(ids.astype(np.int32)))
    path = _write_contacts(tmp_path / "c.parquet", t)
    with pytest.raises(ValueError, match="point") as err:
        tables.read_contacts(path)
    assert str(path) in str(err.value)
    assert "0..n-1" in str(err.value)


def test_read_contacts_non_numeric_coordinates(tmp_path):
    points, normals = shapes.sample_shape("cube", 3)
    t = tables.contacts_table(points, normals)
    t = t.set_column(1, "x", pa.array(["a", "b", "c"]))
    path = _write_contacts(tmp_path / "c.parquet", t)
    with pytest.raises(ValueError, match="numbers") as err:
        tables.read_contacts(path)
    assert str(path) in str(err.value)


# ---------------------------------------------------------------------------
# grasps and stats


def test_grasps_table_schema_and_round_trip(tmp_path, box_graph):
    g = box_graph
    assert len(g.grasps) > 10
    t = tables.grasps_table(g)
    assert t.column_names == list(GRASPS_TYPES)
    assert _types(t.schema) == GRASPS_TYPES
    assert t.schema.equals(tables.schema("grasps"))

    path = tmp_path / "grasps.parquet"
    tables.write_table(t, path, params=dict(g.params, n_points=g.n_points))
    back = pq.read_table(path)
    assert back.column_names == list(GRASPS_TYPES)
    assert _types(back.schema) == GRASPS_TYPES
    assert pa.types.is_list(back.schema.field("points").type)
    assert back.schema.field("points").type.value_type == pa.int32()

    assert back["grasp"].to_pylist() == list(range(len(g.grasps)))
    rows = tables.list_column_to_array(back["points"], g.d)
    np.testing.assert_array_equal(rows, g.grasps)
    assert (np.diff(rows, axis=1) > 0).all()  # ascending contact ids
    np.testing.assert_array_equal(back["component"].to_numpy(), g.component)
    np.testing.assert_array_equal(back["score"].to_numpy(), g.score)

    params = tables.read_params(path)
    assert params["dim"] == 3 and params["mu"] == g.params["mu"]
    assert params["n_points"] == 14
    rebuilt = switching.SwitchingGraph(params["n_points"], rows, back["score"].to_numpy(),
                                       params=params, component=back["component"].to_numpy())
    np.testing.assert_array_equal(rebuilt.grasps, g.grasps)
    assert rebuilt.stats()["n_edges"] == g.stats()["n_edges"]


def test_grasps_table_empty_graph(tmp_path):
    g = switching.SwitchingGraph(5, np.zeros((0, 4), np.int32), np.zeros(0))
    t = tables.grasps_table(g)
    assert t.num_rows == 0 and _types(t.schema) == GRASPS_TYPES
    path = tmp_path / "g.parquet"
    tables.write_table(t, path)
    back = pq.read_table(path)
    assert _types(back.schema) == GRASPS_TYPES
    assert tables.list_column_to_array(back["points"], 4).shape == (0, 4)


@pytest.mark.parametrize("rows", [1, 7, 10 ** 6])
def test_grasps_written_in_blocks_equal_one_table(tmp_path, box_graph, rows):
    """write_blocks of grasps blocks of ``rows`` rows gives the rows, types and metadata of
    write_table."""
    g = box_graph
    params = dict(g.params, n_points=g.n_points)
    tables.write_table(tables.grasps_table(g), tmp_path / "one.parquet", params=params)
    blocks = (tables.grasps_block(g.grasps[a:a + rows], g.component[a:a + rows],
                                  g.score[a:a + rows], a) for a in range(0, len(g), rows))
    tables.write_blocks(blocks, tables.schema("grasps"), tmp_path / "blocks.parquet", params)
    one, blocks = pq.read_table(tmp_path / "one.parquet"), pq.read_table(tmp_path / "blocks.parquet")
    assert blocks.equals(one)
    assert tables.read_params(tmp_path / "blocks.parquet") == params
    assert b"regrasp.versions" in blocks.schema.metadata


def test_write_blocks_failure_leaves_nothing(tmp_path, box_graph):
    def blocks():
        yield tables.grasps_block(box_graph.grasps[:3], box_graph.component[:3],
                                  box_graph.score[:3])
        raise RuntimeError("disk on fire")
    target = tmp_path / "out.parquet"
    with pytest.raises(RuntimeError, match="disk on fire"):
        tables.write_blocks(blocks(), tables.schema("grasps"), target)
    assert not target.exists() and _listing(tmp_path) == []


def test_stats_table_round_trip(tmp_path, box_graph):
    row = box_graph.stats()
    t = tables.stats_table(row)
    assert t.num_rows == 1
    assert t.column_names[:len(STATS_FIRST)] == STATS_FIRST
    types = _types(t.schema)
    for c in STATS_FIRST:
        assert types[c] == pa.int64(), c
    # times are the timings table's, never a column of stats
    assert not [c for c in t.column_names if "seconds" in c]
    # the parameters used are columns too
    for c in ("mu", "cone_edges", "margin", "dim"):
        assert c in t.column_names

    path = tmp_path / "stats.parquet"
    tables.write_table(t, path)
    back = pq.read_table(path).to_pylist()
    assert back == [row]
    assert back[0]["n_grasps"] == len(box_graph.grasps)
    assert back[0]["n_points"] == 14


def test_schemas_of_design_section_6():
    assert _types(tables.schema("queries")) == {
        "query": pa.int32(), "start": pa.list_(pa.int32()), "goal": pa.list_(pa.int32()),
        "found": pa.bool_(), "switches": pa.int32(), "reason": pa.string()}
    assert _types(tables.schema("plans")) == {
        "query": pa.int32(), "step": pa.int32(), "action": pa.string(),
        "release": pa.int32(), "place": pa.int32(), "points": pa.list_(pa.int32()),
        "score": pa.float64(), "slide_from": pa.list_(pa.int32()),
        "slide_to": pa.list_(pa.int32()), "path": pa.int32()}
    assert _types(tables.schema("plan_paths")) == {
        "query": pa.int32(), "path": pa.int32(), "step": pa.int32(),
        "positions": pa.list_(pa.float64()), "normals": pa.list_(pa.float64()),
        "faces": pa.list_(pa.int32()), "depth": pa.float64()}
    assert _types(tables.schema("contacts")) == {
        "point": pa.int32(), **{c: pa.float64() for c in ("x", "y", "z", "nx", "ny", "nz")}}
    with pytest.raises(ValueError, match="unknown table"):
        tables.schema("nonsense")


# ---------------------------------------------------------------------------
# list columns


@pytest.mark.parametrize("k, d", [(0, 4), (1, 3), (57, 4), (200, 3)])
def test_list_array_round_trip(k, d):
    rng = np.random.default_rng(k + d)
    rows = rng.integers(0, 1000, size=(k, d))  # int64 in, int32 out
    arr = tables.list_array(rows)
    assert arr.type == pa.list_(pa.int32())
    assert len(arr) == k
    assert arr.to_pylist() == rows.tolist()
    back = tables.list_column_to_array(arr, d)
    assert back.dtype == np.int32 and back.shape == (k, d)
    np.testing.assert_array_equal(back, rows)


def test_list_array_of_non_contiguous_input():
    rows = np.arange(40, dtype=np.int64).reshape(4, 10)[:, ::3]  # (4, 4) strided view
    np.testing.assert_array_equal(tables.list_column_to_array(tables.list_array(rows), 4),
                                  rows)


def test_list_column_to_array_chunked_and_sliced():
    a = np.arange(24).reshape(6, 4)
    b = np.arange(100, 112).reshape(3, 4)
    chunked = pa.chunked_array([tables.list_array(a), tables.list_array(b)])
    np.testing.assert_array_equal(tables.list_column_to_array(chunked, 4), np.vstack([a, b]))
    sliced = tables.list_array(a).slice(2, 3)  # offsets no longer start at 0
    np.testing.assert_array_equal(tables.list_column_to_array(sliced, 4), a[2:5])


@pytest.mark.parametrize("values", [
    [[0, 1, 2, 3], [0, 1, 2]],
    [[0, 1, 2, 3], [0, 1, 2, 3, 4]],
    [[0, 1, 2, 3], None],
])
def test_list_column_to_array_rejects_ragged_rows(values):
    col = pa.array(values, type=pa.list_(pa.int32()))
    with pytest.raises(ValueError, match="4 contacts"):
        tables.list_column_to_array(col, 4)


# ---------------------------------------------------------------------------
# write_table: atomic, with metadata


def _small_table(value=1.0):
    return pa.table({"a": pa.array([value, 2.0, 3.0])})


def _failing_writer(real):
    def write(table, where, *args, **kwargs):
        real(table, where, *args, **kwargs)  # the file exists, complete or not...
        with open(where, "r+b") as fh:
            fh.truncate(10)  # ...then the job dies midway
        raise RuntimeError("disk on fire")
    return write


def test_write_table_failure_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(pq, "write_table", _failing_writer(pq.write_table))
    target = tmp_path / "out.parquet"
    with pytest.raises(RuntimeError, match="disk on fire"):
        tables.write_table(_small_table(), target)
    assert not target.exists()
    assert _listing(tmp_path) == []


def test_write_table_failure_keeps_existing_target(tmp_path, monkeypatch):
    target = tmp_path / "out.parquet"
    tables.write_table(_small_table(7.0), target, params={"v": 1})
    before = target.read_bytes()
    monkeypatch.setattr(pq, "write_table", _failing_writer(pq.write_table))
    with pytest.raises(RuntimeError):
        tables.write_table(_small_table(8.0), target, params={"v": 2})
    assert target.read_bytes() == before
    assert _listing(tmp_path) == ["out.parquet"]
    monkeypatch.undo()
    assert pq.read_table(target)["a"].to_pylist() == [7.0, 2.0, 3.0]
    assert tables.read_params(target) == {"v": 1}


def test_write_table_interrupt_leaves_nothing(tmp_path, monkeypatch):
    def interrupted(table, where, *args, **kwargs):
        with open(where, "wb") as fh:
            fh.write(b"PAR1 half")
        raise KeyboardInterrupt
    monkeypatch.setattr(pq, "write_table", interrupted)
    with pytest.raises(KeyboardInterrupt):
        tables.write_table(_small_table(), tmp_path / "out.parquet")
    assert _listing(tmp_path) == []


def test_write_table_failed_rename_leaves_no_temp_file(tmp_path, monkeypatch):
    target = tmp_path / "out.parquet"
    tables.write_table(_small_table(7.0), target)
    before = target.read_bytes()

    def no_replace(src, dst):
        raise PermissionError(f"cannot replace {dst}")
    monkeypatch.setattr(os, "replace", no_replace)
    with pytest.raises(PermissionError):
        tables.write_table(_small_table(8.0), target)
    assert _listing(tmp_path) == ["out.parquet"]
    assert target.read_bytes() == before


def test_write_table_unrecordable_params_leave_nothing(tmp_path):
    with pytest.raises(TypeError, match="cannot write"):
        tables.write_table(_small_table(), tmp_path / "out.parquet", params={"x": object()})
    assert _listing(tmp_path) == []


def test_write_table_creates_folders_and_replaces(tmp_path):
    target = tmp_path / "a" / "b" / "out.parquet"
    tables.write_table(_small_table(1.0), target)
    tables.write_table(_small_table(5.0), str(target))
    assert pq.read_table(target)["a"].to_pylist() == [5.0, 2.0, 3.0]
    assert _listing(target.parent) == ["out.parquet"]


def test_write_table_respects_umask(tmp_path):
    old = os.umask(0o022)
    try:
        tables.write_table(_small_table(), tmp_path / "out.parquet")
        pq.write_table(_small_table(), tmp_path / "plain.parquet")
    finally:
        os.umask(old)
    mode = (tmp_path / "out.parquet").stat().st_mode & 0o777
    assert mode == (tmp_path / "plain.parquet").stat().st_mode & 0o777 == 0o644


def test_write_table_metadata_records_params_and_versions(tmp_path):
    import importlib.metadata as md

    params = {"mu": np.float64(0.25), "cone_edges": np.int64(6), "center": np.array([1.0, 2.0]),
              "name": "box", "none": None}
    path = tmp_path / "t.parquet"
    tables.write_table(_small_table(), path, params=params)
    assert tables.read_params(path) == {"mu": 0.25, "cone_edges": 6, "center": [1.0, 2.0],
                                        "name": "box", "none": None}
    meta = pq.read_schema(path).metadata
    versions = json.loads(meta[b"regrasp.versions"])
    assert versions["regrasp"] == regrasp.__version__
    assert versions["pyarrow"] == pa.__version__
    assert versions["numpy"] == np.__version__
    for pkg in ("scipy", "highspy", "numba"):
        assert versions[pkg] == md.version(pkg)
    # the data are untouched
    assert pq.read_table(path)["a"].to_pylist() == [1.0, 2.0, 3.0]
