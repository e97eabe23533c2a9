"""Coverage: how much of the force-closure grasps the graph holds.

docs/design.md §7. Uniform random grasps are given to the exact test and to
the graph; a grasp the graph claims must be force closure (a false claim is
a bug), and the share of the force-closure grasps it holds measures how much
the sufficient conditions miss. A grasp is held when a stored piece contains
it, or when its own piece reaches one (:func:`.reach.reach`): exactly the
grasps a query can start or end at.
"""

import numpy as np

from .elements import _sample_region
from .exact import contains, exact_fc
from .reach import reach


def coverage(graph, samples=2000, seed=0, reach_pieces=True):
    """How much of the force-closure grasps the graph holds.

    Samples uniform random tuples and uniform positions on their elements
    (inside the inset regions), runs the exact test, and asks which sampled
    grasps some piece of the graph contains, and which of the others reach
    a piece through their own piece (:func:`.reach.reach`).

    Returns
    -------
    dict
        ``samples``, ``fc`` (exact test says force closure), ``claimed`` (in
        some piece or reaching one), ``covered`` (claimed and FC),
        ``contained`` (FC and in a stored piece), ``false_claims`` (claimed,
        exact test says no: must be 0), ``coverage`` = covered / fc (NaN
        without FC samples), and its 95 % Wilson interval ``coverage_low``,
        ``coverage_high``. With ``reach_pieces`` False only the stored
        pieces are asked (as before; for benchmarks).
    """
    el = graph.elements
    rng = np.random.default_rng(seed)
    T = len(graph.tuples)
    ti = rng.integers(0, T, size=samples)
    elements = graph.tuples[ti].astype(np.int64)
    u = _sample_region(el, elements.reshape(-1), rng).reshape(samples, el.fingers, el.dim - 1)
    fc, _ = exact_fc(graph, elements, u)
    claimed = np.zeros(samples, dtype=bool)
    # pieces of each sampled tuple
    pt = graph.pieces.tuple
    starts = np.searchsorted(pt, ti)
    ends = np.searchsorted(pt, ti, side="right")
    owner = np.repeat(np.arange(samples), ends - starts)
    pidx = np.concatenate([np.arange(s, e) for s, e in zip(starts, ends)]) if len(owner) else \
        np.zeros(0, np.int64)
    if len(owner):
        inside, _ = contains(graph, pidx, u[owner])
        np.logical_or.at(claimed, owner, inside)
    contained = int((claimed & fc).sum())
    rest = np.flatnonzero(~claimed) if reach_pieces else np.zeros(0, np.int64)
    piece, _, _ = reach(graph, ti[rest], u[rest])
    claimed[rest] = piece >= 0
    n_fc = int(fc.sum())
    covered = int((claimed & fc).sum())
    low, high = wilson_interval(covered, n_fc)
    return {"samples": int(samples), "fc": n_fc, "claimed": int(claimed.sum()),
            "covered": covered, "contained": contained, "false_claims": int((claimed & ~fc).sum()),
            "coverage": covered / n_fc if n_fc else float("nan"),
            "coverage_low": low, "coverage_high": high}


#: Normal quantile of the two-sided 95 % interval.
Z95 = 1.959963984540054


def wilson_interval(k, n, z=Z95):
    """The Wilson score interval of a binomial share ``k / n`` (95 % by default).

    Returns (low, high); (nan, nan) when ``n`` is 0. Unlike the normal
    approximation it stays inside [0, 1] and is sound for shares near 0 or 1.
    """
    if n <= 0:
        return float("nan"), float("nan")
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))
