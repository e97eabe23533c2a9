"""The discrete switching graph of a contact set (docs/design.md §6, §8, §9).

- :mod:`.switching`: the graph (enumeration, shards, statistics);
- :mod:`.hinges`: what joins its grasps (hinge counts, components, groups for the search);
- :mod:`.friction`: each grasp's critical friction and the graph at smaller frictions;
- :mod:`.search`: regrasp plans by finger switches;
- :mod:`.slides`: finger slides on the mesh, and plans that mix switches and slides.
"""
