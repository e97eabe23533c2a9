"""Continuous switching graphs of polygons (2D) and polyhedra (3D).

docs/design.md §7. A grasp puts ``k = D + 1`` fingers on a tuple of
distinct *elements* (polygon edges in 2D, convex planar facets in 3D); finger
``i`` sits at ``x_i = o_i + B_i u_i`` with local coordinates ``u_i`` inside
the element. The grasping set of a tuple is approximated from inside by a
union of convex *pieces*, each a polytope in a lifted space ``z = (u, q)``,
from linear sufficient conditions (concurrent, balanced and pair pieces).
The pieces' cones are inscribed in the exact test's cones, shrunk by
:data:`SHRINK`, so every grasp of a closed piece is force closure with a
margin. A **node** is a connected part of one tuple's set; an **edge**
joins nodes on tuples that share ``k - 1`` elements, with a witness
switching grasp. A slide inside a piece is a straight segment in the
lifted space, so plans are exact (and still checked by the exact test).
All geometry is normalised by the object's centre and radius.

One module per concept (docs/design.md §4):

- :mod:`.elements`  the elements, their local coordinates and regions
- :mod:`.cones`     sub-cones of the friction cones and the choices that
  positively span (covering radius)
- :mod:`.pieces`    candidate pieces: concurrent, balanced (stresses,
  fitted stresses), pair
- :mod:`.rows`      the pieces' inequalities and the Chebyshev LPs over them
- :mod:`.edges`     the edge search (witness extension, joint LPs, boxes)
- :mod:`.graph`     :class:`ContinuousGraph` and :func:`build_graph` (nodes,
  edges, components)
- :mod:`.exact`     the exact force-closure test and piece membership
- :mod:`.reach`     grasps the pieces miss, held through their own piece
- :mod:`.coverage`  how much of the force-closure grasps the graph holds

The names below are the public interface (``from regrasp import continuous
as C; C.build_graph(...)``); the compiled kernels are in
:mod:`regrasp.kernels.cones`, :mod:`regrasp.kernels.pieces` and
:mod:`regrasp.kernels.edges`.
"""

from .cones import (PYRAMID_SIDES, SHRINK, TILTS_2D, TILTS_3D, Cones, cone_options,
                    covering_radius, tuple_cones, tuple_cones_reference)
from .coverage import coverage
from .edges import EDGE_CHUNK
from .elements import INSET, MAX_SIDES, Elements, facet_elements, polygon_elements
from .exact import EXACT_CHUNK, contains, exact_fc
from .graph import MIN_RADIUS, ContinuousGraph, build_graph
from .pieces import (FIT_MIN_RADIUS, FIT_SAMPLES, KIND_BALANCED, KIND_CONCURRENT, KIND_NAMES,
                     KIND_PAIR, LINE_MARGIN, MIN_PUSH, Pieces, balance_stresses,
                     balance_weights)
from .reach import own_pieces, reach
from .rows import BATCH, TOUCH, lifted_dim, piece_rows

__all__ = [
    "BATCH", "EDGE_CHUNK", "EXACT_CHUNK", "FIT_MIN_RADIUS", "FIT_SAMPLES", "INSET",
    "KIND_BALANCED", "KIND_CONCURRENT", "KIND_NAMES", "KIND_PAIR", "LINE_MARGIN", "MAX_SIDES",
    "MIN_PUSH", "MIN_RADIUS", "PYRAMID_SIDES", "SHRINK", "TILTS_2D", "TILTS_3D", "TOUCH",
    "Cones", "ContinuousGraph", "Elements", "Pieces", "balance_stresses", "balance_weights",
    "build_graph", "cone_options", "contains", "covering_radius", "coverage", "exact_fc",
    "facet_elements", "lifted_dim", "own_pieces", "piece_rows", "polygon_elements", "reach",
    "tuple_cones",
    "tuple_cones_reference",
]
