"""The small files between stages: JSON statuses, meshes (PLY) and face labels (NPZ).

Every writer goes through :func:`atomic_write` (a temporary
file beside the target, renamed into place), so a killed job never leaves a
partial file. Parquet tables have their own writer in :mod:`regrasp.pipeline.io.tables`,
and their Arrow conversions are in :mod:`regrasp.pipeline.io.arrow`.

:func:`read_mesh_arrays` spares a job an import it does not need (each job is a new
process): trimesh takes 0.7 s to import.
"""

import errno
import json
import os
import tempfile

import numpy as np

from ...errors import WriteError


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


def write_labels(path, face_part, face_facet, part_faces, face_deviation):
    """The segment stage's face labels: part and facet of every face, faces per part, and
    each face's distance to the coarse model (:func:`regrasp.geometry.mesh.face_deviation`)."""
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
