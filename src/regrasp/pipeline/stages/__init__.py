"""The per-object stages of the Snakemake workflow (docs/design.md §3).

One module per stage, each with a ``run`` function from input files to
output files; the workflow's scripts only call them. A stage reads its
inputs, calls the core and writes its outputs: it holds no geometry and no
math. Every stage writes a JSON status beside its outputs and runs its work
under :func:`regrasp.pipeline.status.guard`, so an object that cannot be processed is
*rejected* (a one-line reason, valid empty outputs) while the run and the
other objects go on.

- :mod:`.load`        read and repair the object file
- :mod:`.decimate`    quadric decimation
- :mod:`.segment`     CoACD convex parts and the coarse model's planar facets
- :mod:`.sample`      contacts with inward normals
- :mod:`.graph`       the discrete switching graph
- :mod:`.plan`        random and user regrasp queries on it
- :mod:`.continuous`  the continuous switching graph and its switch-and-slide queries
- :mod:`.summarise`   one summary row per object
"""
