"""Loading an object file: the readers and :class:`LoadedObject`.

:func:`load_object` reads a mesh (:data:`regrasp.geometry.formats.MESH`: obj, stl,
ply, off, glb/gltf) or a point cloud (:data:`regrasp.geometry.formats.CLOUD`: ply
without faces, pcd, xyz/xyzn) as stored, then hands it to
:mod:`regrasp.geometry.mesh.repair` (meshes) or :mod:`regrasp.geometry.mesh.cloud` (clouds)
and describes the closed surface that comes out. This is the boundary where
an internal :class:`regrasp.errors.Rejected` becomes an
:class:`regrasp.errors.ObjectError` naming the file.
"""

import os
from dataclasses import dataclass, field

import numpy as np

from .. import formats
from ...errors import ObjectError, Rejected
from .cloud import POISSON_DEPTH, _from_cloud
from .repair import _repair


@dataclass(frozen=True, eq=False)
class LoadedObject:
    """A loaded and repaired object.

    Attributes
    ----------
    path : str
        The file read.
    kind : str
        ``"mesh"`` or ``"cloud"``.
    mesh : trimesh.Trimesh
        One closed, winding-consistent body with outward face normals.
    surface : str
        Where ``mesh`` comes from: ``"input"`` (a mesh file), ``"poisson"`` or
        ``"convex_hull"`` (reconstructed from a cloud).
    extents : (3,) float64
        Axis-aligned bounding-box extents of ``mesh``.
    diagonal : float
        Length of the bounding-box diagonal.
    centroid : (3,) float64
        Volume centroid of ``mesh`` (uniform density).
    radius : float
        Largest distance from ``centroid`` to a vertex of ``mesh``.
    bodies_dropped : int
        Connected bodies of the input dropped (open, flat, or not the largest).
    points : (n, 3) float64 or None
        The cloud's distinct points (clouds only).
    normals : (n, 3) float64 or None
        The cloud's outward unit normals, read or estimated (clouds only).
    notes : tuple of str
        What the repair did, one line each.
    """

    path: str
    kind: str
    mesh: object
    surface: str
    extents: np.ndarray
    diagonal: float
    centroid: np.ndarray
    radius: float
    bodies_dropped: int = 0
    points: np.ndarray = None
    normals: np.ndarray = None
    notes: tuple = field(default_factory=tuple)


def load_object(path, poisson_depth=POISSON_DEPTH):
    """Read, check and repair a mesh or point cloud file.

    Meshes are read with trimesh (a glb/gltf scene is concatenated with its
    node transforms applied), then repaired (:mod:`regrasp.geometry.mesh.repair`):
    duplicate vertices merged, degenerate and duplicate faces dropped,
    winding made consistent, holes of 3 or 4 edges filled, normals turned
    outward per connected body. Of the bodies, those that are closed
    (watertight, winding-consistent) and enclose a volume are candidates and
    the **largest by volume is kept**; the others are dropped and counted in
    ``bodies_dropped`` (overlapping bodies are not merged: the union of
    overlapping shells is not computed).

    Point clouds (ply without faces, pcd with open3d; xyz/xyzn as text with 3
    columns, or 6 where columns 4-6 are taken as normals when they all have
    unit length, always for xyzn) get normals estimated where missing (open3d
    hybrid KNN/radius search, radius ``NORMAL_RADIUS_FRAC`` of the
    bounding-box diagonal), oriented consistently
    (``orient_normals_consistent_tangent_plane``), then flipped as a whole to
    point away from the centroid on average. The surface is a screened
    Poisson reconstruction (open3d, ``poisson_depth``), repaired as a mesh;
    when it is not closed or does not fit the points (see
    ``SURFACE_FIT_FRAC``), the convex hull of the points is used instead, and
    ``surface`` says which (:mod:`regrasp.geometry.mesh.cloud`). Size, centroid and
    radius are those of the surface.

    Parameters
    ----------
    path : str or os.PathLike
    poisson_depth : int
        Octree depth of the Poisson reconstruction (clouds only).

    Returns
    -------
    LoadedObject

    Raises
    ------
    ObjectError
        One line, ``"<path>: <reason>"``: missing, empty, unreadable or
        unsupported file; non-finite coordinates; a mesh that encloses no
        volume (open after repair, or volume ~0); too few points; a cloud too
        sparse to estimate normals.
    """
    path = os.fspath(path)
    try:
        return _load(path, int(poisson_depth))
    except Rejected as exc:
        raise ObjectError(exc.reason, path) from None


def _load(path, poisson_depth):
    if not os.path.isfile(path):
        raise Rejected("no such file")
    ext = formats.extension(path)
    if ext not in formats.MESH + formats.CLOUD:
        known = ", ".join(sorted(set(formats.MESH + formats.CLOUD)))
        raise Rejected(f"unsupported format '.{ext}' (supported: {known})")
    if os.path.getsize(path) == 0:
        raise Rejected("empty file")
    if ext not in formats.MESH:  # a cloud format only (ply may be either)
        return _cloud(path, ext, poisson_depth)
    vertices, faces = _read_mesh(path, ext)
    if len(faces) == 0:
        if ext not in formats.CLOUD:
            raise Rejected("no faces: not a mesh")
        return _cloud(path, ext, poisson_depth)
    mesh, dropped, notes = _repair(vertices, faces)
    return _describe(path, "mesh", mesh, "input", dropped, notes)


def _cloud(path, ext, poisson_depth):
    points, normals = _read_cloud(path, ext)
    mesh, surface, dropped, notes, points, normals = _from_cloud(points, normals, poisson_depth)
    return _describe(path, "cloud", mesh, surface, dropped, notes, points, normals)


def _describe(path, kind, mesh, surface, dropped, notes, points=None, normals=None):
    extents = np.asarray(mesh.extents, dtype=np.float64)
    centroid = np.asarray(mesh.center_mass, dtype=np.float64)
    radius = float(np.linalg.norm(mesh.vertices - centroid, axis=1).max())
    return LoadedObject(
        path=path, kind=kind, mesh=mesh, surface=surface, extents=extents,
        diagonal=float(np.linalg.norm(extents)), centroid=centroid, radius=radius,
        bodies_dropped=int(dropped), points=points, normals=normals, notes=tuple(notes),
    )


def _one_line(exc):
    text = " ".join(str(exc).split()) or "no message"
    return f"{type(exc).__name__}: {text[:160]}"


def _read_mesh(path, ext):
    """Vertices and faces of a mesh file, as stored (no processing).

    Files the mesh refers to (an OBJ's materials, a glTF's buffers and images) are read
    only from the mesh's own folder (:func:`_folder_resolver`); an OBJ's face indices are
    checked first (trimesh would take an index 0 for the last vertex).
    """
    import trimesh

    if ext == "obj":
        _check_obj_indices(path)
    try:
        geom = trimesh.load(path, file_type=ext, process=False, resolver=_folder_resolver(path))
    except Rejected:
        raise
    except Exception as exc:  # readers raise anything on a bad file
        raise Rejected(f"unreadable ({_one_line(exc)})") from None
    if isinstance(geom, trimesh.Scene):
        if not geom.geometry:
            raise Rejected("unreadable: no geometry found")
        if not any(isinstance(g, trimesh.Trimesh) for g in geom.geometry.values()):
            raise Rejected("no faces: the scene holds no triangle mesh")
        geom = geom.to_mesh()
    vertices = np.asanyarray(getattr(geom, "vertices", np.zeros((0, 3))), dtype=np.float64)
    faces = np.asanyarray(getattr(geom, "faces", np.zeros((0, 3))), dtype=np.int64)
    if vertices.ndim != 2 or len(vertices) == 0:
        raise Rejected("unreadable: no vertices found")
    faces = faces.reshape(-1, 3)
    return vertices, faces


def _folder_resolver(path):
    """A trimesh resolver that reads only files inside ``path``'s folder.

    A reference that leads out of it (``../``, an absolute path, a symbolic link) raises
    :class:`Rejected`; trimesh skips optional files it cannot get (materials, textures),
    and a glTF buffer outside rejects the object.
    """
    import pathlib

    import trimesh

    folder = pathlib.Path(path).resolve().parent

    class FolderResolver(trimesh.resolvers.FilePathResolver):
        def get(self, name):
            target = (folder / str(name).strip()).resolve()
            if not target.is_relative_to(folder):
                raise Rejected(f"refers to a file outside its folder ({str(name)!r})")
            return super().get(name)

    return FolderResolver(str(path))


def _check_obj_indices(path):
    """Reject an OBJ whose face indices are 0 or beyond its vertices (either sign)."""
    vertices, worst = 0, None
    with open(path, "rb") as f:
        for line in f:
            head = line[:2]
            if head == b"v " or head == b"v\t":
                vertices += 1
            elif head == b"f " or head == b"f\t":
                for token in line.split()[1:]:
                    try:
                        i = int(token.split(b"/")[0])
                    except ValueError:
                        raise Rejected(f"unreadable: face index {token.decode(errors='replace')!r} "
                                       "is not an integer") from None
                    if i == 0 or abs(i) > vertices:
                        worst = i
                        break
            if worst is not None:
                break
    if worst is not None:
        raise Rejected(f"unreadable: face index {worst} is out of range (OBJ indices count "
                       f"from 1, or back from -1, over the {vertices} vertices before it)")


def _read_cloud(path, ext):
    """Points ``(n, 3)`` and normals ``(n, 3)`` or None of a point cloud file."""
    if ext in ("xyz", "xyzn"):
        return _read_text_cloud(path, ext)
    import open3d as o3d

    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        cloud = o3d.io.read_point_cloud(path, format=ext)
    points = np.asarray(cloud.points, dtype=np.float64)
    if len(points) == 0:
        raise Rejected("unreadable: no points found")
    normals = np.asarray(cloud.normals, dtype=np.float64) if cloud.has_normals() else None
    return points, normals


def _read_text_cloud(path, ext):
    """Points and normals (columns 4-6 when unit or ``xyzn``) of an xyz/xyzn text file."""
    try:
        data = np.loadtxt(path, dtype=np.float64, ndmin=2, comments="#")
    except Exception as exc:
        raise Rejected(f"unreadable ({_one_line(exc)})") from None
    if data.size == 0:
        raise Rejected("unreadable: no points found")
    if data.shape[1] < 3:
        raise Rejected(f"unreadable: {data.shape[1]} column(s), need x y z")
    points, normals = data[:, :3], None
    if data.shape[1] >= 6:
        cand = data[:, 3:6]
        with np.errstate(invalid="ignore"):
            unit = np.abs(np.linalg.norm(cand, axis=1) - 1.0) < 1e-3
        if ext == "xyzn" or unit.all():
            normals = cand
    return np.ascontiguousarray(points), normals
