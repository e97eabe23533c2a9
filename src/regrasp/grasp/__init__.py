"""A grasp of point fingers with friction: cones and wrenches (:mod:`.contact`) and force
closure (:mod:`.closure`: the exact LP in HiGHS, the compiled batch, qhull, Ferrari-Canny);
docs/design.md §5."""
