"""Compiled (numba) kernels, one module per concept they serve.

Private: the public modules call them and keep the exact references (HiGHS)
that the tests compare them with.

- :mod:`.simplex`    simplex steps shared by the two solvers below (inlined)
- :mod:`.closure`    the force-closure decision of one grasp (:mod:`regrasp.closure`)
- :mod:`.enumerate`  FC d-subsets by heads, compaction, union-find (:mod:`regrasp.switching`)
- :mod:`.search`     widest-bottleneck search over hinge groups (:mod:`regrasp.search`)
- :mod:`.lp`         batches of small dense LPs, Chebyshev centres (:mod:`regrasp.lp`)
- :mod:`.continuous` sub-cone choices, piece rows and LPs, edge search
  (:mod:`regrasp.continuous`)
"""
