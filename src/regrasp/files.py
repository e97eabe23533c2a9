"""The small files between stages: JSON statuses, meshes (PLY) and face labels (NPZ).

Every writer goes through :func:`regrasp.tables.atomic_write` (a temporary
file beside the target, renamed into place), so a killed job never leaves a
partial file. Parquet tables have their own writer in :mod:`regrasp.tables`.
"""

import json

import numpy as np

from .tables import atomic_write, json_default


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
    """Write a mesh as binary PLY atomically (an empty mesh for rejected objects)."""
    import trimesh

    if mesh is None:
        mesh = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), process=False)

    def write(tmp):
        data = trimesh.exchange.ply.export_ply(mesh, encoding="binary")
        with open(tmp, "wb") as f:
            f.write(data)
    atomic_write(path, write)


def read_mesh(path):
    import trimesh

    return trimesh.load(path, force="mesh", process=False)


def write_labels(path, face_part, face_facet, part_faces):
    """The segment stage's face labels: part and facet of every face, faces per part."""
    def write(tmp):
        with open(tmp, "wb") as f:  # a file object: savez adds no .npz suffix
            np.savez(f, face_part=face_part, face_facet=face_facet, part_faces=part_faces)
    atomic_write(path, write)


def read_labels(path):
    """``face_part``, ``face_facet`` and ``part_faces`` arrays written by :func:`write_labels`."""
    with np.load(path) as data:
        return {k: data[k] for k in ("face_part", "face_facet", "part_faces")}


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
