"""The object file formats regrasp reads: one list for discovery and the loaders.

Extensions are compared in lower case, without the dot. A ``ply`` file is a
mesh when it has faces and a point cloud otherwise, so it is in both lists.
"""

import os

#: Read as triangle meshes (trimesh; a glb/gltf scene is flattened).
MESH = ("obj", "stl", "ply", "off", "glb", "gltf")
#: Read as point clouds (open3d for ply and pcd; text for xyz and xyzn).
CLOUD = ("ply", "pcd", "xyz", "xyzn")
#: Read as 2D simple polygons (WKT text, or the first shape of an SVG).
POLYGON = ("wkt", "svg")
#: Every extension a dataset folder's objects may have, sorted.
OBJECT = tuple(sorted(set(MESH + CLOUD + POLYGON)))


def extension(path):
    """The lower-case extension of ``path``, without the dot (``""`` if none)."""
    return os.path.splitext(os.fspath(path))[1][1:].lower()


def is_object(path):
    """Whether ``path`` has the extension of an object file."""
    return extension(path) in OBJECT


def is_polygon(path):
    """Whether ``path`` is a 2D object (a polygon file)."""
    return extension(path) in POLYGON

