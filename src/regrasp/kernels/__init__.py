"""Compiled (numba) kernels, one module per concept they serve.

Private: the public modules call them and keep the exact references (HiGHS)
that the tests compare them with.

- :mod:`.simplex`    simplex steps shared by the two solvers below (inlined)
- :mod:`.closure`    the force-closure decision of one grasp (:mod:`regrasp.closure`)
- :mod:`.enumerate`  FC d-subsets by heads, compaction, union-find (:mod:`regrasp.switching`)
- :mod:`.search`     widest-bottleneck search over hinge groups (:mod:`regrasp.search`)
- :mod:`.lp`         batches of small dense LPs, Chebyshev centres (:mod:`regrasp.lp`)
- :mod:`.cones`      sub-cone choices by covering radius, hopeless tuples
  (:mod:`regrasp.continuous.cones`)
- :mod:`.pieces`     piece rows, their Chebyshev LPs and boxes, fitted stresses
  (:mod:`regrasp.continuous.pieces`, :mod:`regrasp.continuous.rows`)
- :mod:`.edges`      the edge search: witness extension, joint LPs
  (:mod:`regrasp.continuous.edges`)
"""
