"""The hand's constraints (regrasp.grasp.hand): a straight move checked exactly."""

import numpy as np

from regrasp.grasp.hand import Hand


def _dense(hand, a, b, n=8001):
    """Over a dense sampling of the move: whether it keeps every constraint, and its least
    margin to a constraint's boundary (two fingers' distance less the separation, a finger's
    distance to the keep-out plane and to the table's clearance)."""
    t = np.linspace(0.0, 1.0, n)[:, None, None]
    p = (1 - t) * a[None] + t * b[None]
    sep = min(np.linalg.norm(p[:, i] - p[:, j], axis=1).min() - hand.separation
              for i in range(len(a)) for j in range(i + 1, len(a)))
    n_, d = hand.planes[0, :3], hand.planes[0, 3]
    margin = min(abs(sep), float(np.abs(d - p @ n_).min()),
                 float(np.abs(p @ hand.up - hand.floor).min()))
    return bool(hand.grasps_ok(p).all()), margin


def test_a_straight_move_is_checked_exactly_all_the_way():
    # fingers that cross each other between two grasps that keep every constraint are
    # caught, some of which sampling the move at 16 points misses; the verdict agrees with
    # an 8,001-point sampling except within 1e-6 of a constraint's boundary
    rng = np.random.default_rng(5)
    box = rng.uniform(-1, 1, (50, 3))
    hand = Hand({"min_separation": 0.05, "keep_out": [[1.0, 0.0, 0.0, 0.9]],
                 "table": {"up": [0, 0, 1], "clearance": 0.02}}, 2.0, box)
    crossing, agreed, missed = 0, 0, 0
    for _ in range(150):
        a = rng.uniform(-1, 1, (4, 3))
        b = a + rng.normal(scale=0.5, size=(4, 3))
        if rng.random() < 0.5:  # two fingers swapping places nearly head on
            b[1] = a[0] + rng.normal(scale=0.02, size=3)
            b[0] = a[1] + rng.normal(scale=0.02, size=3)
        ok = hand.line_ok(a, b)
        assert ok == (hand.line_why(a, b) == "")
        dense_ok, margin = _dense(hand, a, b)
        if margin < 1e-6:
            continue
        assert ok == dense_ok
        agreed += 1
        ends = hand.grasps_ok(np.stack([a, b])).all()
        if ends and not ok:
            crossing += 1
            assert "of the move" in hand.line_why(a, b, ids=[7, 8, 9, 10], what="facet")
            t16 = np.linspace(0.0, 1.0, 16)[:, None, None]
            missed += bool(hand.grasps_ok((1 - t16) * a[None] + t16 * b[None]).all())
    assert agreed > 130 and crossing > 5 and missed > 0, (agreed, crossing, missed)
