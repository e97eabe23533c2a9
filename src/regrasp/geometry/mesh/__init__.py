"""Per-object geometry: load and repair, decimate, segment, sample contacts.

The geometry of the first stages of the pipeline (docs/design.md §2 and §3)
as pure functions, one module a concept:

- :mod:`~regrasp.geometry.mesh.load`        :func:`load_object` reads a mesh or point cloud file
  (:mod:`regrasp.geometry.formats`) into a :class:`LoadedObject`, or raises :class:`ObjectError`;
- :mod:`~regrasp.geometry.mesh.repair`      a triangle soup made into its largest closed body
  with outward normals (merge, winding, small holes, body selection);
- :mod:`~regrasp.geometry.mesh.cloud`       a point cloud made into a closed surface: normals,
  orientation, screened Poisson, convex hull fallback, fit error;
- :mod:`~regrasp.geometry.mesh.decimation`  :func:`decimate` to a face count, keeping it closed;
- :mod:`~regrasp.geometry.mesh.parts`       :func:`convex_parts` (CoACD) and :func:`part_of_faces`;
- :mod:`~regrasp.geometry.mesh.facets`      :func:`planar_facets` (convex planar facets,
  :class:`PlanarFacets`) and :func:`surface_facets` (elements over patches of the surface);
- :mod:`~regrasp.geometry.mesh.coarse`      :func:`coarse_model` (a closed polyhedron of few facets
  within an error bound, its facets labelling the faces of the surface) and
  :func:`coarse_error` (two-sided Hausdorff distance, a fraction of the diagonal);
- :mod:`~regrasp.geometry.mesh.sample`      :func:`sample_contacts`, contacts with **inward**
  unit normals spread over the surface and its parts, reproducibly from a seed.

Choices that shape the results (each function's docstring has the details):

- **Multi-body meshes**: the largest closed body by volume is kept and the
  others are dropped and counted (a grasp holds one rigid body; a second
  shell is either junk, a loose part, or an inner wall of a hollow object,
  whose contacts would be unreachable or inside the kept body).
- **Point clouds**: normals are estimated where missing and oriented outward;
  the surface is a screened Poisson reconstruction (open3d), kept when it is
  closed and fits the points, else the convex hull of the points.

Tolerances stay in the module that uses them, each with a ``#:`` comment.
Inside the package a rejection is a :class:`regrasp.errors.Rejected` with
the reason only; :func:`load_object` turns it into an :class:`ObjectError`
naming the file (``"<path>: <reason>"``).
"""

from ...errors import ObjectError
from .coarse import (COARSE_ERROR, COARSE_MAX_FACETS, FACET_FACES, CoarseNote, coarse_error,
                     coarse_model, face_deviation, facet_bounds)
from .decimation import decimate
from .facets import PlanarFacets, planar_facets, surface_facets
from .load import LoadedObject, load_object
from .parts import convex_parts, part_of_faces
from .sample import sample_contacts

__all__ = [
    "COARSE_ERROR", "COARSE_MAX_FACETS", "CoarseNote", "FACET_FACES", "LoadedObject",
    "ObjectError", "PlanarFacets", "coarse_error", "coarse_model", "convex_parts", "decimate",
    "face_deviation", "facet_bounds", "load_object", "part_of_faces", "planar_facets",
    "sample_contacts", "surface_facets",
]
