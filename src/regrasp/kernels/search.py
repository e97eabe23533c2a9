"""Compiled graph searches over hinge groups (private; see :mod:`regrasp.discrete.search`).

The switching graph is given by its hinge CSR arrays: grasp ``i`` has
``hinge_of[i, r]`` for each finger ``r``; group ``h`` holds
``members[starts[h]:starts[h + 1]]``. Its neighbours are the other members
of its ``d`` groups. Nothing here allocates per edge.
"""

import numpy as np

from .enumerate import find
from . import njit


@njit()
def widest_bottleneck(hinge_of, starts, members, order, s, g):
    """Max over plans s -> g of the weakest grasp's score.

    Grasps are switched on from the strongest down (``order``: rows by
    descending score) and joined to the switched-on grasps of their hinges
    in a union-find; the weakest grasp of the best plan is the one whose
    arrival first joins ``s`` and ``g``. O(k d) for the whole sweep.

    Returns the row of that grasp, or -1 when ``g`` is unreachable.
    """
    k, d = hinge_of.shape
    parent = np.arange(k)
    rep = np.full(starts.shape[0] - 1, -1, np.int64)
    on = np.zeros(k, np.bool_)
    for idx in range(k):
        u = order[idx]
        on[u] = True
        for r in range(d):
            h = hinge_of[u, r]
            v = rep[h]
            if v < 0:
                rep[h] = u
                continue
            a = find(parent, u)
            b = find(parent, v)
            if a != b:
                parent[a] = b
        if on[s] and on[g] and find(parent, s) == find(parent, g):
            return u
    return -1
