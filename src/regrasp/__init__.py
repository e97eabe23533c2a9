"""regrasp: regrasp planning on switching graphs of force-closure grasps.

The numerical core is a set of flat modules, one per concept:

- :mod:`regrasp.contact`   friction cones and primitive wrenches
- :mod:`regrasp.closure`   force-closure tests (exact LP, compiled batch kernel, quality)
- :mod:`regrasp.switching` the discrete switching graph of a contact set
- :mod:`regrasp.search`    regrasp plans on a switching graph
- :mod:`regrasp.tables`    Parquet tables with their schemas
- :mod:`regrasp.shapes`    generated test shapes with contact samples

Heavy dependencies (numba, highspy, scipy, pyarrow) are imported where they
are used, so ``import regrasp`` stays fast.
"""

__version__ = "0.1.0"
