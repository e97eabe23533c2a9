"""Finger slides on a mesh for the discrete contact sets (docs/design.md §9).

- :mod:`.paths`: the neighbour paths between contacts (geodesics on the mesh) and the
  finger states sampled along them;
- :mod:`.check`: whether a slide holds (every sampled grasp force closure), compiled,
  with the exact HiGHS re-check and the whole-path certificate;
- :mod:`.edges`: the one-finger slide edges of a switching graph, and components;
- :mod:`.plan`: plans that mix switches and slides.
"""
