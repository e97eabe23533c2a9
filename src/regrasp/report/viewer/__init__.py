"""An interactive 3D viewer of one object and its plans: a self-contained HTML page.

The page (plotly, offline) shows the decimated mesh and the contacts coloured by
the component of the switching graph they belong to, with a chooser for every
plan and a step slider that moves the fingers through it:

- a **discrete** plan (``plans``, ``plan_paths``) moves fingers between contacts:
  a switch marks the finger that lands (green) and the one that lifts (red), a
  slide draws each moving finger's path on the surface (orange);
- a **coarse model** plan (``facet_plans``, the continuous graph) shows its witness
  grasps on the coarse model (or the polygon), a slide as the straight segment
  each finger moves along its facet.

Data come from a results folder (:func:`scene_files`, :func:`load`) and become the
page in :func:`page`. The plotly library is either embedded in the page or loaded
from ``plotly.min.js`` beside it (:func:`write_library` copies it there once), so
a page opens from disk with no network.
"""

from .render import LIBRARY, page, write, write_library
from .scene import POLYGON_PARTS, load, scene_files

__all__ = ["LIBRARY", "POLYGON_PARTS", "load", "page", "scene_files", "write", "write_library"]
