"""The small files between stages (regrasp.pipeline.io.artifacts): the fast mesh and Parquet readers.

Both readers must give exactly what the general ones give (trimesh, ``pq.read_table``)
and spare the import those need; atomic writes are tested in test_status.py.
"""

import subprocess
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import trimesh

from regrasp.pipeline.io import arrow, artifacts, tables


def _meshes():
    rng = np.random.default_rng(3)
    sphere = trimesh.creation.icosphere(subdivisions=2)
    box = trimesh.creation.box((1.0, 2.0, 3.0))
    _ = box.vertex_normals  # cached: the PLY gets nx, ny, nz vertex properties
    loose = trimesh.Trimesh(rng.normal(size=(9, 3)), [[0, 1, 2], [2, 3, 4]], process=False)
    big = trimesh.Trimesh(rng.normal(size=(40_000, 3)) * 1e3,
                          rng.integers(0, 40_000, size=(70_000, 3)), process=False)
    return {"sphere": sphere, "box_with_normals": box, "unreferenced": loose, "big": big,
            "empty": None}


@pytest.mark.parametrize("name", list(_meshes()))
def test_read_mesh_arrays_equals_trimesh_on_written_meshes(tmp_path, name):
    path = tmp_path / f"{name}.ply"
    artifacts.write_mesh(path, _meshes()[name])
    v, f = artifacts.read_mesh_arrays(path)
    ref = trimesh.load(path, force="mesh", process=False)
    assert v.dtype == np.float64 and f.dtype == np.int64
    assert v.shape == (len(ref.vertices), 3) and f.shape == (len(ref.faces), 3)
    np.testing.assert_array_equal(v, np.asarray(ref.vertices, dtype=np.float64))
    np.testing.assert_array_equal(f, np.asarray(ref.faces, dtype=np.int64))


def _other_files(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=1)
    out = {}
    out["ascii.ply"] = trimesh.exchange.ply.export_ply(sphere, encoding="ascii")
    out["mesh.stl"] = trimesh.exchange.stl.export_stl(sphere)
    quads = (b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n"
             b"property float y\nproperty float z\nelement face 1\n"
             b"property list uchar int vertex_indices\nend_header\n"
             + np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], "<f4").tobytes()
             + np.array([4], "u1").tobytes() + np.array([0, 1, 2, 3], "<i4").tobytes())
    out["quad.ply"] = quads
    paths = {}
    for name, data in out.items():
        paths[name] = tmp_path / name
        paths[name].write_bytes(data)
    return paths


def test_read_mesh_arrays_falls_back_to_trimesh_for_other_files(tmp_path):
    for name, path in _other_files(tmp_path).items():
        v, f = artifacts.read_mesh_arrays(path)
        ref = trimesh.load(path, force="mesh", process=False)
        np.testing.assert_array_equal(v, np.asarray(ref.vertices, dtype=np.float64), err_msg=name)
        np.testing.assert_array_equal(f, np.asarray(ref.faces, dtype=np.int64), err_msg=name)


def test_read_mesh_arrays_does_not_trust_a_truncated_ply(tmp_path):
    path = tmp_path / "sphere.ply"
    artifacts.write_mesh(path, trimesh.creation.icosphere(subdivisions=2))
    data = path.read_bytes()
    cut = tmp_path / "cut.ply"
    cut.write_bytes(data[:-7])
    # the fast path needs the exact size; the fallback reads (or rejects) it as trimesh does
    try:
        ref = trimesh.load(cut, force="mesh", process=False)
    except Exception as exc:
        with pytest.raises(type(exc)):
            artifacts.read_mesh_arrays(cut)
    else:
        v, f = artifacts.read_mesh_arrays(cut)
        np.testing.assert_array_equal(f, np.asarray(ref.faces, dtype=np.int64))


def test_read_parquet_equals_read_table(tmp_path):
    folder = tmp_path / "contacts" / "object=thing"  # a hive-style folder, as in results/
    path = folder / "part-0.parquet"
    rng = np.random.default_rng(0)
    pts, nrm = rng.normal(size=(12, 3)), rng.normal(size=(12, 3))
    t = tables.contacts_table(pts, nrm, extra={"face": np.arange(12, dtype=np.int64)},
                              center=np.zeros(3), radius=2.0)
    tables.write_table(t, path, params={"count": 12})
    got = arrow.read_parquet(path)
    ref = pq.read_table(path)
    assert got.equals(ref) and got.schema.equals(ref.schema, check_metadata=True)
    assert "object" not in got.column_names
    assert arrow.read_parquet(path, columns=["face"]).equals(pq.read_table(path, columns=["face"]))
    assert tables.read_params(path) == {"count": 12}


def test_readers_spare_their_imports(tmp_path):
    path = tmp_path / "m.ply"
    artifacts.write_mesh(path, trimesh.creation.icosphere(subdivisions=1))
    table = tmp_path / "t.parquet"
    pq.write_table(pa.table({"a": [1, 2]}), table)
    code = ("import sys; from regrasp.pipeline.io import arrow, artifacts; artifacts.read_mesh_arrays(sys.argv[1]); "
            "arrow.numpy_column(arrow.read_parquet(sys.argv[2]).column('a')); "
            "print(sorted(m for m in ('trimesh', 'pyarrow.dataset', 'pandas') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, str(path), str(table)],
                         capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("kind", ["int32", "int64", "float64", "float32", "uint8"])
def test_numpy_column_is_arrow_s_own_numbers(kind):
    rng = np.random.default_rng(1)
    values = (rng.normal(size=50) * 100).astype(kind)
    chunked = pa.chunked_array([pa.array(values[:20]), pa.array(values[20:])])
    for col in (pa.array(values), chunked, pa.array(values).slice(7, 30)):
        got = arrow.numpy_column(col)
        assert got.dtype == col.to_numpy().dtype if not isinstance(col, pa.ChunkedArray) \
            else got.dtype == values.dtype
        assert np.array_equal(got, col.to_numpy() if not isinstance(col, pa.ChunkedArray)
                              else values)
    with_null = pa.array([1.0, None, 3.0])
    assert np.array_equal(arrow.numpy_column(with_null), [1.0, np.nan, 3.0], equal_nan=True)


def test_labels_written_before_the_face_deviation_still_read(tmp_path):
    path = tmp_path / "labels.npz"
    with open(path, "wb") as f:  # the arrays of labels written before face_deviation
        np.savez(f, face_part=np.zeros(3, np.int32), face_facet=np.ones(3, np.int32),
                 part_faces=np.array([3]))
    got = artifacts.read_labels(str(path))
    assert sorted(got) == ["face_facet", "face_part", "part_faces"]
    artifacts.write_labels(str(path), got["face_part"], got["face_facet"], got["part_faces"],
                       np.full(3, 0.25))
    assert np.array_equal(artifacts.read_labels(str(path))["face_deviation"], np.full(3, 0.25))


def _arrow_cases(rng):
    """Columns as the tables hold them, and the edges of each type."""
    cases = []
    for t in (pa.int8(), pa.int32(), pa.int64(), pa.uint8(), pa.float32(), pa.float64(),
              pa.bool_()):
        dtype = np.dtype(bool) if t == pa.bool_() else np.dtype(t.to_pandas_dtype())
        for n in (0, 1, 7, 33):
            a = (rng.random(n) > 0.5) if t == pa.bool_() else (rng.random(n) * 100).astype(dtype)
            cases += [(a, t), (a.tolist(), t), (a[::2], t)]
            if n:
                with_none = a.tolist()
                with_none[rng.integers(n)] = None
                cases.append((with_none, t))
    cases += [
        (np.arange(5), pa.float64()), ([1, 2, 3], pa.float64()), ([1.5, None], pa.float64()),
        (np.arange(5, dtype=np.int64), pa.int32()), ([2 ** 40], pa.int32()), ([300], pa.int8()),
        ([-1], pa.uint8()), (np.array([1.5, 2.0]), pa.int64()), ([True, None], pa.bool_()),
        ([1.0, 2.0], pa.int64()), (np.array([[1, 2]]), pa.int64()), (["1"], pa.int64()),
        (["a", None, "héllo", ""], pa.string()), ([], pa.string()), ([None], pa.string()),
        ([1], pa.string()), ([[1, 2], [3], [], None], pa.list_(pa.int32())),
        ([np.array([1.0, 2.0]), np.array([3.0])], pa.list_(pa.float64())),
        ([np.arange(3, dtype=np.int32)], pa.list_(pa.int32())),
        ([[[1], [2, 3]], []], pa.list_(pa.list_(pa.int64()))),
        ([["a", "b"], None], pa.list_(pa.string())), ([[1.0, None]], pa.list_(pa.float64())),
        ([], pa.list_(pa.int32())), ([np.zeros((2, 2))], pa.list_(pa.float64())),
        ([1, None], None), ([1, 2.5], None), ([True, False], None), (["x", None], None),
        ([np.int32(3)], None), ([np.float64(2.0)], None), ([2 ** 70], None), ([None], None),
        (np.arange(4, dtype=np.uint16), None), ([[1, 2]], None), ([], None)]
    return cases


def test_arrow_array_is_pa_array():
    """Built from buffers or not, every column is the one ``pa.array`` makes (or both
    refuse it)."""
    rng = np.random.default_rng(4)
    for values, t in _arrow_cases(rng):
        try:
            ref = pa.array(values, type=t)
        except (pa.ArrowException, ValueError, TypeError, OverflowError):
            ref = None
        try:
            got = arrow.arrow_array(values, t)
        except (pa.ArrowException, ValueError, TypeError, OverflowError):
            got = None
        assert (ref is None) == (got is None), (values, t)
        if ref is not None:
            assert got.type == ref.type and got.null_count == ref.null_count, (values, t)
            assert str(got.to_pylist()) == str(ref.to_pylist()), (values, t)
            got.validate(full=True)


def test_tables_are_written_without_pandas(tmp_path):
    """pa.array imports pandas (0.4 s a job); the stages' tables do not need it."""
    code = """
import sys
import numpy as np
from regrasp.pipeline.io import tables
out = sys.argv[1]
rng = np.random.default_rng(0)
pts = rng.normal(size=(9, 3))
tables.write_table(tables.contacts_table(pts, pts / np.linalg.norm(pts, axis=1)[:, None],
                                         extra={"face": np.arange(9)}), out + "/c.parquet")
tables.write_table(tables.grasps_block(np.arange(8).reshape(2, 4), [0, 1], [0.5, 0.2],
                                       mu_min=[0.1, 0.2]), out + "/g.parquet")
tables.write_timings(out + "/t.parquet", "graph", [("graph", None, 1.0), ("query", 3, 0.5)])
tables.write_table(tables.facets_table(np.eye(3), [1.0, 2.0, 3.0],
                                       [np.zeros((3, 3))] * 3), out + "/f.parquet")
t = tables.read_parquet(out + "/g.parquet")
t = t.append_column("slides_status", tables.column(["ok"] * t.num_rows, "string"))
tables.write_table(t, out + "/g2.parquet")
print(sorted(m for m in ("pandas",) if m in sys.modules))
"""
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == "[]"
    for name in ("c", "g", "t", "f", "g2"):
        pq.read_table(tmp_path / f"{name}.parquet").validate(full=True)
