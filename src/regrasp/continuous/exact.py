"""Exact checks: the wrench-space force-closure test of grasps, and piece membership.

docs/design.md §7 (and §5 for the test). The pieces are sufficient
conditions; :func:`exact_fc` is the test they are checked against (the
exact friction pyramids of :mod:`regrasp.grasp.contact`, decided by
:mod:`regrasp.grasp.closure`), and :func:`contains` asks whether given grasps
lie in given pieces.
"""

import numpy as np

from ..grasp import closure, contact
from .rows import BATCH, TOUCH, _solve, piece_rows

#: Grasps given to the exact test at once (bounds memory).
EXACT_CHUNK = 100000


def exact_fc(graph, elements, u, reference=False):
    """The exact wrench-space test of grasps given by elements and local positions.

    Parameters
    ----------
    elements : (G, f) int
    u : (G, f, D - 1) float
    reference : bool
        HiGHS for every grasp (else the compiled kernel, HiGHS where it is
        undecided).

    Returns
    -------
    fc : (G,) bool
    depth : (G,) float64
    """
    el = graph.elements
    elements = np.asarray(elements, dtype=np.int64)
    G, f = elements.shape
    if G == 0:
        return np.zeros(0, bool), np.zeros(0)
    if G > EXACT_CHUNK:
        # in chunks: the primitive wrenches of millions of grasps would not fit
        parts = [exact_fc(graph, elements[lo:lo + EXACT_CHUNK], u[lo:lo + EXACT_CHUNK], reference)
                 for lo in range(0, G, EXACT_CHUNK)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    pts = el.world(elements, u).reshape(G * f, el.dim)
    nrm = el.normal[elements].reshape(G * f, el.dim)
    w = contact.primitive_wrenches(pts, nrm, mu=graph.mu, edges=graph.cone_edges,
                                   margin=graph.margin, center=el.center, radius=el.radius)
    grasps = np.arange(G * f, dtype=np.int64).reshape(G, f)
    if reference:
        out = [closure.fc_reference(contact.grasp_wrenches(w, g)) for g in grasps]
        return np.array([o[0] for o in out]), np.array([o[1] for o in out])
    return closure.fc_batch(w, grasps)


def contains(graph, pieces_idx, u):
    """Whether grasps lie in pieces: ``u (G, k, D - 1)`` on the pieces' tuples.

    Returns
    -------
    inside : (G,) bool
    q : (G, D) float64
        A concurrency point that proves it (Chebyshev centre over ``q``).
    """
    el = graph.elements
    k, d1 = el.fingers, el.dim - 1
    U = k * d1
    pieces_idx = np.asarray(pieces_idx, dtype=np.int64)
    G = len(pieces_idx)
    inside = np.zeros(G, dtype=bool)
    q = np.zeros((G, el.dim))
    for lo in range(0, G, BATCH):
        sl = slice(lo, lo + BATCH)
        A, b = piece_rows(el, graph.cones, graph.tuples, graph.pieces.take(pieces_idx[sl]))
        b = b - np.einsum("pmu,pu->pm", A[:, :, :U], np.asarray(u[sl]).reshape(-1, U))
        A[:, :, :U] = 0.0
        r, c, _ = _solve(A, b)
        inside[sl] = r > -TOUCH
        q[sl] = c[:, U:]
    return inside, q
