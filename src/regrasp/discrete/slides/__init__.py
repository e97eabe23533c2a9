"""Finger slides on a mesh for the discrete contact sets (docs/design.md §9).

- :mod:`.geodesics`: geodesic paths between contacts on a triangle mesh;
- :mod:`.paths`: the neighbour paths between contacts (geodesics on the mesh) and the
  finger states sampled along them;
- :mod:`.moves`: the finger states of a slide, two-finger slide checks and the exact
  re-check;
- :mod:`.checks`: whether a slide holds (every sampled grasp force closure), compiled,
  with the exact HiGHS re-check and the whole-path certificate;
- :mod:`.edges`: the one-finger slide edges of a switching graph, and components;
- :mod:`.plans`: plans that mix switches and slides;
- :mod:`.levels`: each slide's level (the friction its samples need), its bounds at one
  friction, the hand's check of its samples;
- :mod:`.robust`: the objective ``robust``, the plans that need the least friction.
"""
