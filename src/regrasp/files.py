"""The small files between stages: JSON statuses, meshes (PLY) and face labels (NPZ).

Every writer goes through :func:`atomic_write` (a temporary
file beside the target, renamed into place), so a killed job never leaves a
partial file. Parquet tables have their own writer in :mod:`regrasp.tables`.

Two readers spare a job an import it does not need (each job is a new process):
:func:`read_parquet` (``pyarrow.parquet.read_table`` imports ``pyarrow.dataset``,
about 0.4 s) and :func:`read_mesh_arrays` (trimesh takes 0.7 s to import).
"""

import errno
import json
import os
import tempfile

import numpy as np

from .errors import WriteError


def atomic_write(path, write):
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary name starts with ``.tmp-`` and ends with ``.tmp`` (never
    ``.parquet``: a job killed mid-write leaves it behind, and a glob such as
    ``results/<table>/*/*.parquet`` must not pick it up). On any failure it is
    removed and an existing ``path`` is left untouched. The result gets the
    usual mode for the umask (mkstemp makes 0600).

    Raises
    ------
    regrasp.errors.WriteError
        When the folder cannot be written (``"cannot write <path>: <reason>"``, the
        errno kept): a full disk, a read-only or foreign folder.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    tmp = None
    try:
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".tmp-{os.path.basename(path)}-", suffix=".tmp",
                                   dir=folder)
        os.close(fd)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        write(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, WriteError) and exc.errno in (
                errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EPERM, errno.EDQUOT, errno.EIO):
            raise WriteError(exc.errno, f"cannot write {path}: {exc.strerror}") from exc
        raise


def json_default(value):
    """numpy scalars and arrays as JSON values (``json.dump(..., default=json_default)``)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def write_json(path, data):
    """Write JSON atomically (sorted keys, so reruns give identical files)."""
    def write(tmp):
        with open(tmp, "w") as f:
            json.dump(data, f, indent=1, sort_keys=True, default=json_default)
            f.write("\n")
    atomic_write(path, write)


def read_json(path):
    with open(path) as f:
        return json.load(f)


def write_mesh(path, mesh):
    """Write a mesh as binary PLY atomically (an empty mesh for rejected objects).

    Vertices are stored as doubles (trimesh's own PLY export rounds them to float32,
    which moves a vertex 5 m from the origin by up to 0.2 µm and would make the stages
    after the first depend on where the object is).
    """
    if mesh is None:
        vertices, faces = np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    else:
        vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    v = np.ascontiguousarray(vertices, dtype="<f8").reshape(-1, 3)
    f = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    f["n"], f["i"] = 3, np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    head = ("ply\nformat binary_little_endian 1.0\ncomment regrasp\n"
            f"element vertex {len(v)}\nproperty double x\nproperty double y\n"
            f"property double z\nelement face {len(f)}\n"
            "property list uchar int vertex_indices\nend_header\n").encode("ascii")

    def write(tmp):
        with open(tmp, "wb") as out:
            out.write(head)
            out.write(v.tobytes())
            out.write(f.tobytes())
    atomic_write(path, write)


def read_mesh(path):
    import trimesh

    return trimesh.load(path, force="mesh", process=False)


#: PLY scalar types (the names of the PLY 1.0 specification and their aliases)
_PLY_TYPES = {"char": "i1", "uchar": "u1", "short": "i2", "ushort": "u2", "int": "i4",
              "uint": "u4", "float": "f4", "double": "f8", "int8": "i1", "uint8": "u1",
              "int16": "i2", "uint16": "u2", "int32": "i4", "uint32": "u4",
              "float32": "f4", "float64": "f8"}


def read_mesh_arrays(path):
    """Vertices ``(v, 3)`` float64 and triangles ``(f, 3)`` int64 of a mesh file.

    The binary little-endian PLY that :func:`write_mesh` writes (scalar vertex
    properties, one list of 3 indices per face) is read with numpy; any other file
    goes through :func:`read_mesh`. Both give the same arrays.
    """
    with open(path, "rb") as f:
        head = f.read(4096)
        end = head.find(b"end_header\n")
        parsed = _ply_layout(head[:end].decode("ascii", "replace").splitlines()) \
            if head.startswith(b"ply\n") and end > 0 else None
        if parsed is not None:
            vdtype, nv, fdtype, nf = parsed
            f.seek(end + len(b"end_header\n"))
            data = f.read()
            vbytes = vdtype.itemsize * nv
            if len(data) == vbytes + fdtype.itemsize * nf:
                v = np.frombuffer(data, vdtype, nv)
                fc = np.frombuffer(data, fdtype, nf, offset=vbytes)
                if (fc["n"] == 3).all():
                    vertices = np.column_stack([v["x"], v["y"], v["z"]]).astype(np.float64)
                    return vertices, fc["i"].astype(np.int64).reshape(-1, 3)
    mesh = read_mesh(path)
    return (np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3),
            np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3))


def _ply_layout(lines):
    """(vertex dtype, vertices, face dtype, faces) of a binary little-endian PLY header
    with a vertex element of scalars and a face element of one index list; else None."""
    if len(lines) < 2 or lines[1].split() != ["format", "binary_little_endian", "1.0"]:
        return None
    elements = []  # [name, count, [(field, type) ...]]
    for line in lines[2:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append([words[1], int(words[2]), []])
        elif words[0] == "property" and elements:
            elements[-1][2].append(words[1:])
        else:
            return None
    if [e[0] for e in elements] != ["vertex", "face"]:
        return None
    (_, nv, vprops), (_, nf, fprops) = elements
    vfields = []
    for prop in vprops:
        if len(prop) != 2 or prop[0] not in _PLY_TYPES:
            return None
        vfields.append((prop[1], "<" + _PLY_TYPES[prop[0]]))
    names = [name for name, _ in vfields]
    if not {"x", "y", "z"} <= set(names) or len(set(names)) != len(names):
        return None
    if len(fprops) != 1 or len(fprops[0]) != 4 or fprops[0][0] != "list" \
            or fprops[0][1] not in _PLY_TYPES or fprops[0][2] not in _PLY_TYPES:
        return None
    fdtype = np.dtype([("n", "<" + _PLY_TYPES[fprops[0][1]]),
                       ("i", "<" + _PLY_TYPES[fprops[0][2]], (3,))])
    return np.dtype(vfields), nv, fdtype, nf


def read_parquet(path, columns=None):
    """One Parquet file as an Arrow table, with its schema's metadata."""
    import pyarrow.parquet as pq

    f = pq.ParquetFile(path)
    try:
        return f.read(columns=columns)
    finally:
        f.close()


def numpy_column(column):
    """A numpy array of a numeric Arrow column (read-only when it is a view).

    Without nulls it is a view of the column's buffer: ``to_numpy`` would import pandas
    (Arrow's converter does, 0.45 s for a job that has no other use for it).
    """
    import pyarrow as pa

    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks()
    t = column.type
    if column.null_count == 0 and (pa.types.is_integer(t) or pa.types.is_floating(t)):
        dtype = np.dtype(t.to_pandas_dtype())
        return np.frombuffer(column.buffers()[1], dtype=dtype, count=len(column),
                             offset=column.offset * dtype.itemsize)
    return column.to_numpy(zero_copy_only=False)


def arrow_array(values, type=None):
    """An Arrow array of ``values`` (a numpy array or a list; ``type`` an Arrow type, or
    None for a numpy array's own), the same as ``pa.array(values, type=type)``.

    ``pa.array`` imports pandas to ask whether the values are pandas objects, even for
    numpy arrays and lists: 0.4 s of every job that writes a table. So the columns the
    tables hold (numbers and booleans, from numpy or lists with None for nulls, strings,
    lists of those) are built from their buffers, and anything else goes to ``pa.array``.
    """
    import pyarrow as pa

    if isinstance(values, (pa.Array, pa.ChunkedArray)):
        return values if type is None or values.type == type else pa.array(values, type=type)
    if type is None:
        type = _inferred(pa, values)
        if type is None:
            return pa.array(values)
    built = _from_buffers(pa, values, type)
    return pa.array(values, type=type) if built is None else built


def _inferred(pa, values):
    """The type ``pa.array`` infers for a 1-D numeric numpy array or a list of Python
    scalars of one kind (None for nulls), else None."""
    if isinstance(values, np.ndarray):
        ok = values.ndim == 1 and values.dtype.kind in "iufb"
        return pa.from_numpy_dtype(values.dtype) if ok else None
    # Python scalars only (numpy scalars keep their own width in pa.array)
    kinds = {bool if isinstance(v, bool) else
             int if isinstance(v, int) and not isinstance(v, np.generic) else
             float if type(v) is float else
             str if isinstance(v, str) else object for v in values if v is not None}
    if kinds == {bool}:
        return pa.bool_()
    if kinds == {int}:
        return pa.int64()
    if kinds and kinds <= {int, float}:
        return pa.float64()
    if kinds == {str}:
        return pa.string()
    return None


def _validity(pa, missing):
    """The validity bitmap of a null mask (None without nulls)."""
    if not missing.any():
        return None
    return pa.py_buffer(np.packbits(~missing, bitorder="little"))


def _from_buffers(pa, values, type):
    """:func:`arrow_array` where it can be built from buffers, else None."""
    n = len(values)
    if pa.types.is_integer(type) or pa.types.is_floating(type) or pa.types.is_boolean(type):
        want = np.dtype(np.bool_) if pa.types.is_boolean(type) else np.dtype(
            type.to_pandas_dtype())
        if isinstance(values, np.ndarray):
            if values.ndim != 1 or values.dtype.kind not in "iufb":
                return None
            missing = np.zeros(n, dtype=bool)
            arr = values
        else:
            missing = np.fromiter((v is None for v in values), dtype=bool, count=n)
            if any(isinstance(v, (str, bytes)) for v in values):
                return None
            fill = False if want == np.bool_ else 0
            arr = np.asarray([fill if m else v for v, m in zip(values, missing)])
            if n and (arr.dtype.kind not in "iufb" or arr.ndim != 1):
                return None
            if not n:
                arr = np.zeros(0, dtype=want)
        if arr.dtype != want:
            # the casts that cannot lose a value (pa.array checks the others): safe
            # ones, and integers within the narrower type's range
            fits = arr.dtype.kind in "iu" and want.kind in "iu" and (
                not len(arr) or (arr.min() >= np.iinfo(want).min
                                 and arr.max() <= np.iinfo(want).max))
            if (arr.dtype.kind == "b") != (want.kind == "b") or not (
                    fits or np.can_cast(arr.dtype, want, casting="safe")):
                return None
            arr = arr.astype(want)
        if want == np.bool_:
            data = pa.py_buffer(np.packbits(arr, bitorder="little"))
        else:
            data = pa.py_buffer(np.ascontiguousarray(arr))
        return pa.Array.from_buffers(type, n, [_validity(pa, missing), data])
    if isinstance(values, np.ndarray):
        return None
    if pa.types.is_string(type):
        if not all(v is None or isinstance(v, str) for v in values):
            return None
        missing = np.fromiter((v is None for v in values), dtype=bool, count=n)
        encoded = [b"" if v is None else v.encode("utf-8") for v in values]
        offsets = np.zeros(n + 1, dtype=np.int64)
        np.cumsum([len(b) for b in encoded], out=offsets[1:])
        if offsets[-1] >= 2 ** 31:
            return None
        return pa.Array.from_buffers(type, n, [_validity(pa, missing),
                                               pa.py_buffer(offsets.astype(np.int32)),
                                               pa.py_buffer(b"".join(encoded))])
    if pa.types.is_list(type):
        missing = np.fromiter((v is None for v in values), dtype=bool, count=n)
        items = [() if v is None else v for v in values]
        if any(isinstance(v, (str, bytes, dict)) or not hasattr(v, "__len__") for v in items):
            return None
        lengths = np.fromiter((len(v) for v in items), dtype=np.int64, count=n)
        offsets = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(lengths, out=offsets[1:])
        if offsets[-1] >= 2 ** 31:
            return None
        arrays = [v for v in items if isinstance(v, np.ndarray)]
        if len(arrays) == n and all(a.ndim == 1 for a in arrays) and n:
            flat = np.concatenate(arrays)
        else:
            flat = [x for v in items for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
        child = _from_buffers(pa, flat, type.value_type)
        if child is None:
            return None
        return pa.Array.from_buffers(type, n, [_validity(pa, missing),
                                               pa.py_buffer(offsets.astype(np.int32))],
                                     children=[child])
    return None


def arrow_table(columns, schema=None):
    """``pa.table(columns, schema=schema)`` for a dict of columns, its arrays made by
    :func:`arrow_array` (no pandas)."""
    import pyarrow as pa

    if schema is None:
        return pa.Table.from_arrays([arrow_array(v) for v in columns.values()],
                                    names=list(columns))
    if list(columns) != schema.names and set(columns) != set(schema.names):
        return pa.table(columns, schema=schema)  # its own error
    return pa.Table.from_arrays([arrow_array(columns[f.name], f.type) for f in schema],
                                schema=schema)


def write_labels(path, face_part, face_facet, part_faces, face_deviation):
    """The segment stage's face labels: part and facet of every face, faces per part, and
    each face's distance to the coarse model (:func:`regrasp.mesh.face_deviation`)."""
    def write(tmp):
        with open(tmp, "wb") as f:  # a file object: savez adds no .npz suffix
            np.savez(f, face_part=face_part, face_facet=face_facet, part_faces=part_faces,
                     face_deviation=face_deviation)
    atomic_write(path, write)


def read_labels(path):
    """The arrays written by :func:`write_labels`: ``face_part``, ``face_facet``,
    ``part_faces``, and ``face_deviation`` when the file has it (labels written before it
    was added do not)."""
    with np.load(path) as data:
        return {k: data[k] for k in ("face_part", "face_facet", "part_faces", "face_deviation")
                if k != "face_deviation" or k in data.files}


def write_npz(path, arrays):
    """Named arrays as an NPZ file, atomically (an empty file holds no arrays)."""
    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
    atomic_write(path, write)


def read_npz(path):
    """The named arrays of :func:`write_npz`, as a dict."""
    with np.load(path) as data:
        return {k: data[k] for k in data.files}
