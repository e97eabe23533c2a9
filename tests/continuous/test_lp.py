"""The compiled batch LP (Chebyshev centres) against HiGHS."""

import os

import numpy as np
import pytest

from regrasp.continuous import lp


def _random_problems(P, M, N, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(P, M, N))
    b = rng.normal(size=(P, M)) + 0.4
    A[:, M - 4:, :] = 0.0  # padding rows
    b[:, M - 4:] = 1.0
    n = rng.integers(2, N + 1, size=P)
    for p in range(P):
        A[p, :, n[p]:] = 0.0
    return A, b, n


def test_chebyshev_matches_highs_on_random_polytopes():
    A, b, n = _random_problems(1500, 24, 7, seed=1)
    r, z, fallback = lp.chebyshev_batch(A, b, n, cap=3.0)
    r_ref, z_ref, _ = lp.chebyshev_batch(A, b, n, cap=3.0, reference=True)
    assert np.abs(r - r_ref).max() < 1e-8
    # some are empty, some are full-dimensional, some hit the cap
    assert (r < 0).any() and (r > 0).any()
    # every centre satisfies its rows with the radius's margin
    norm = np.linalg.norm(A, axis=2)
    viol = np.einsum("pmn,pn->pm", A, z) + norm * r[:, None] - b
    assert viol.max() < 1e-8
    assert fallback < 15


def test_chebyshev_of_a_box_is_its_centre():
    # 0 <= x <= 2, 0 <= y <= 1: radius 0.5 at (1, 0.5)
    A = np.array([[[1.0, 0], [-1, 0], [0, 1], [0, -1]]])
    b = np.array([[2.0, 0, 1, 0]])
    r, z, _ = lp.chebyshev_batch(A, b, cap=10.0)
    assert r[0] == pytest.approx(0.5)
    assert z[0, 1] == pytest.approx(0.5)
    assert 0.5 - 1e-9 <= z[0, 0] <= 1.5 + 1e-9


def test_failing_constant_row_makes_the_problem_empty():
    A = np.array([[[1.0, 0], [-1, 0], [0, 1], [0, -1], [0, 0]]])
    b = np.array([[1.0, 1, 1, 1, -1e-3]])
    r, _, _ = lp.chebyshev_batch(A, b)
    assert r[0] == -np.inf


def test_maximize_matches_highs():
    rng = np.random.default_rng(3)
    P, M, N = 400, 20, 6
    A = rng.normal(size=(P, M, N))
    b = rng.random((P, M)) + 0.1  # the origin is strictly feasible
    c = rng.normal(size=(P, N))
    # bounded: a box around the origin
    box = np.concatenate([np.eye(N), -np.eye(N)])
    A = np.concatenate([A, np.repeat(box[None], P, axis=0)], axis=1)
    b = np.concatenate([b, np.full((P, 2 * N), 5.0)], axis=1)
    val, x = lp.maximize_batch(A, b, c)
    for p in range(0, P, 7):
        ref, _ = lp._maximize_reference(A[p], b[p], c[p], N)
        assert val[p] == pytest.approx(ref, abs=1e-8)
    assert (np.einsum("pmn,pn->pm", A, x) - b).max() < 1e-8


DATA = os.path.join(os.path.dirname(__file__), os.pardir, "data")


def test_chebyshev_lp_highs_leaves_unknown_as_posed_is_solved():
    # a piece's Chebyshev LP of the flattened capsule (capsule(height=2, radius=0.25,
    # count=[24, 24]) scaled (1, 0.6, 0.08), the continuous graph's defaults), which HiGHS
    # left "Unknown" as posed (coefficients from 8e-18 to 1.3): it cost the object its graph
    import highspy

    d = np.load(os.path.join(DATA, "flatcap_chebyshev.npz"))
    A, b = d["A"], d["b"]
    M, N = A.shape
    full = np.zeros((M + 1, N + 1))
    full[:M, :N], full[:M, N], full[M, N] = A, np.linalg.norm(A, axis=1), 1.0
    status, _, _ = lp._highs_max(full, np.r_[b, 1.0], np.r_[np.zeros(N), 1.0])
    as_posed = status not in (highspy.HighsModelStatus.kOptimal,
                              highspy.HighsModelStatus.kInfeasible)
    r, z = lp.chebyshev_reference(A, b)
    # the compiled simplex, an independent solver, on the same polytope (its rows divided
    # by their norms: as posed it hands the problem to HiGHS) gives the same radius
    s = np.linalg.norm(A, axis=1)
    r_k, _, fallback = lp.chebyshev_batch((A / s[:, None])[None], (b / s)[None])
    assert fallback == 0 and r > 0 and r == pytest.approx(r_k[0], abs=1e-9)
    assert (A @ z + s * r - b).max() < 1e-9
    # this HiGHS still needs the retry (else the test shows nothing about it)
    assert as_posed


def test_an_lp_no_attempt_solves_is_counted_and_taken_as_empty(monkeypatch):
    import highspy

    real = lp._highs_max
    tried = []

    def unknown(A, b, c, options=None):
        tried.append(options)
        status, h, x = real(A, b, c, options)
        return highspy.HighsModelStatus.kUnknown, h, x

    A = np.array([[[1.0, 0], [-1, 0], [0, 1], [0, -1]]] * 3)
    b = np.array([[2.0, 0, 1, 0]] * 3)
    monkeypatch.setattr(lp, "_highs_max", unknown)
    with pytest.raises(lp.Unsolved, match="ipm: Unknown"):
        lp.chebyshev_reference(A[0], b[0])
    assert tried == [None, None, {"presolve": "on"}, {"solver": "ipm"}]
    before = lp.unsolved
    r, z, _ = lp.chebyshev_batch(A, b, reference=True)
    assert lp.unsolved - before == 3 and (r == -np.inf).all() and not z.any()
    # the options hold for one solve: the shared HiGHS keeps its own after
    from regrasp.grasp.closure import _LP

    assert _LP.highs().getOptionValue("presolve")[1] == "off"
    assert _LP.highs().getOptionValue("solver")[1] == "choose"
