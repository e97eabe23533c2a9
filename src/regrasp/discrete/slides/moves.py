"""The finger states of a slide, two-finger slide checks and the exact re-check (docs/design.md §9).

A slide moves one or two fingers along their paths at the same arc-length
fraction while the others stay. :func:`slide_states` lists every grasp along it:
each moving finger's own states (spacing at most ``step``, both sides of every
crossing), and at each of them the other finger where it is at that fraction.
"""

import numpy as np

from ...grasp import closure, contact
from ... import constants


class SlideStates:
    """The grasps along one slide, fingers in the order of the start grasp's ascending ids.

    Attributes
    ----------
    pos, normal : (T, 4, 3) float64
    face : (T, 4) int64
    run : (T, 4) int64
        Segment of each finger's path (-1 for a finger that stays): consecutive states
        whose runs are all equal move every finger on a straight line in one face.
    """

    def __init__(self, pos, normal, face, run):
        self.pos, self.normal, self.face, self.run = pos, normal, face, run

    def __len__(self):
        return len(self.pos)


def _finger_track(sp, p, forward):
    """(frac, pos, normal, face, run) of a finger moving along path ``p``."""
    s = sp.states(p, forward)
    frac = sp.frac[s] if forward else 1.0 - sp.frac[s]
    return frac, sp.pos[s], sp.normal[s], sp.face[s], sp.run[s]


def _options(track, events):
    """A finger's states at every event fraction: its own (one or two: a crossing), or
    one interpolated inside the run that holds the fraction.

    Returns the count per event and, for every option in event order, the position,
    normal, face and run.
    """
    frac, pos, normal, face, run = track
    lo = np.searchsorted(frac, events, side="left")
    hi = np.searchsorted(frac, events, side="right")
    own = hi - lo
    count = np.maximum(own, 1)
    ev = np.repeat(np.arange(len(events)), count)
    first = np.repeat(np.cumsum(count) - count, count)
    k = np.repeat(lo, count) + (np.arange(len(ev)) - first)  # own states
    interp = np.repeat(own == 0, count)
    k0 = np.clip(np.repeat(lo, count) - 1, 0, len(frac) - 2)
    t = events[ev]
    den = frac[k0 + 1] - frac[k0]
    lam = np.clip(np.where(interp, (t - frac[k0]) / np.where(den > 0, den, 1.0), 0.0), 0, 1)
    idx = np.where(interp, k0, np.minimum(k, len(frac) - 1))
    p = np.where(interp[:, None], pos[k0] + lam[:, None] * (pos[k0 + 1] - pos[k0]), pos[idx])
    return count, p, normal[idx], face[idx], run[idx]


def slide_states(sp, grasp, moves):
    """Every grasp along a slide.

    Parameters
    ----------
    sp : SlidePaths
    grasp : (4,) int
        The grasp at the start (ascending contact ids).
    moves : list of (from contact, to contact, path)
        One or two moving fingers.

    Returns
    -------
    SlideStates
    """
    grasp = np.asarray(grasp, np.int64)
    d = len(grasp)
    slot = [int(np.flatnonzero(grasp == a)[0]) for a, _, _ in moves]
    tracks = [_finger_track(sp, p, sp.forward(p, a)) for a, _, p in moves]
    events = np.unique(np.concatenate([tr[0] for tr in tracks]))
    opts = [_options(tr, events) for tr in tracks]
    # every combination of the moving fingers' options at each event, in event order
    if len(opts) == 1:
        sel = [np.arange(len(opts[0][1]))]
    else:
        (c1, *_), (c2, *_) = opts
        n = c1 * c2
        ev = np.repeat(np.arange(len(events)), n)
        r = np.arange(len(ev)) - np.repeat(np.cumsum(n) - n, n)
        sel = [np.repeat(np.cumsum(c1) - c1, n) + r // np.repeat(c2, n),
               np.repeat(np.cumsum(c2) - c2, n) + r % np.repeat(c2, n)]
    T = len(sel[0])
    pos = np.repeat(sp.points[grasp][None], T, axis=0)
    normal = np.repeat(sp.normals[grasp][None], T, axis=0)
    face = np.repeat(sp.contact_faces[grasp][None], T, axis=0)
    run = np.full((T, d), -1, np.int64)
    for sl, o, ix in zip(slot, opts, sel):
        pos[:, sl], normal[:, sl], face[:, sl], run[:, sl] = o[1][ix], o[2][ix], o[3][ix], \
            o[4][ix]
    return SlideStates(pos, normal, face, run)


def sampled_fc(sp, states, exact=False):
    """FC and LP depth of every grasp of a slide: compiled, or HiGHS with ``exact``.

    Returns
    -------
    fc : (T,) bool
    depth : (T,) float64
    """
    T, d = states.face.shape
    w = sp.state_wrenches(states.pos.reshape(-1, 3), states.normal.reshape(-1, 3))
    rows = np.arange(T * d, dtype=np.int64).reshape(T, d)
    if not exact:
        return closure.fc_few(w, rows)
    fc = np.zeros(T, bool)
    depth = np.zeros(T)
    for i in range(T):
        fc[i], depth[i] = closure.fc_reference(contact.grasp_wrenches(w, rows[i]))
    return fc, depth


#: Bisections of an interval that its certificate may take.
CERTIFY_DEPTH = 8


def certify(sp, states):
    """Whether a slide is FC at every point, not only at its samples (HiGHS).

    The states split into stretches in which every moving finger stays in one
    face: there it moves on a straight line with a fixed normal, so the grasp's
    wrench matrix ``W`` is affine along the stretch. For consecutive states ``k``,
    ``k + 1`` of a stretch, ``W(s) = W_k + s dW`` (``s`` in [0, 1]). The exact LP at
    ``k`` gives coefficients ``a >= t > 0`` with ``W_k^T a = 0``; at ``s`` the residual
    ``s dW^T a`` is cancelled by a correction ``c`` of norm at most
    ``s |dW^T a| / sigma(W(s))``, and ``sigma(W(s)) >= sigma_k - s |dW|_F`` (Weyl),
    so ``a + c`` stays a strictly positive equilibrium of full rank (FC) while
    ``s < r_k = t sigma_k / (|dW^T a| + t |dW|_F)``. The interval is certified when the
    radii from both ends cover it, ``r_k + r_{k+1} >= 1``; otherwise it is bisected
    (a new state, whose wrenches are the mean of its ends', as ``W`` is affine; its
    coefficients from the compiled kernel, HiGHS when the kernel does not find it FC), up
    to :data:`CERTIFY_DEPTH` times. At a crossing
    the position does not change, and both sides are states.

    Returns
    -------
    fc : (T,) bool
        HiGHS verdict of every state.
    depth : (T,) float64
        LP depth of every state.
    certified : bool
    extra : int
        States added by bisection (each certified FC by its own radius when
        ``certified``).
    """
    T, d = states.face.shape
    w = sp.state_wrenches(states.pos.reshape(-1, 3), states.normal.reshape(-1, 3))
    start = closure.WarmStart()  # consecutive samples differ little
    sol = [_solve(w[i * d:(i + 1) * d], start=start) for i in range(T)]
    fc = np.array([s[0] for s in sol])
    depth = np.array([s[1] for s in sol])
    if not fc.all():
        return fc, depth, False, 0
    key = [tuple(r) for r in states.run.tolist()]
    added = [0]

    def holds(s0, s1, level):
        w0, w1 = s0[3], s1[3]
        if _radius(w0, w1, s0) + _radius(w1, w0, s1) > 1.0:
            return True
        if level >= CERTIFY_DEPTH:
            return False
        # W is affine along the stretch: the midpoint's wrenches are the ends' mean
        sm = _solve((0.5 * (w0 + w1)).reshape(d, -1, w0.shape[-1]), kernel=True)
        added[0] += 1
        return sm[0] and holds(s0, sm, level + 1) and holds(sm, s1, level + 1)

    for k in range(T - 1):
        if key[k] != key[k + 1] or not np.abs(states.pos[k + 1] - states.pos[k]).max() > 0:
            continue  # a crossing (both sides are states) or no motion
        if not holds(sol[k], sol[k + 1], 0):
            return fc, depth, False, added[0]
    return fc, depth, True, added[0]


def _solve(w, kernel=False, start=None):
    """Verdict, depth, coefficients, wrench matrix and its least singular value, of a
    grasp's primitive wrenches ``(d, m, D)``: by HiGHS, or with ``kernel`` (a bisection
    state, not a sample) from the compiled kernel's solution, whose coefficients the
    certificate checks itself (HiGHS when the kernel does not find the state FC).
    ``start``: :class:`~regrasp.grasp.closure.WarmStart` of the HiGHS solve."""
    W = w.reshape(-1, w.shape[-1])
    t, a = closure.depth_coefficients(w) if kernel else (None, None)
    if t is None:
        t, a = closure.lp_depth(W, solution=True, start=start)
    sv = np.linalg.svd(W, compute_uv=False)
    full = sv[0] > 0 and (sv > constants.RANK_RTOL * sv[0]).all() and len(sv) == W.shape[1]
    fc = bool(full and t > constants.DEPTH_TOL)
    return fc, t, a, W, float(sv[-1])


def _radius(W0, W1, s0):
    """How far (a fraction of the way from W0 to W1) the LP solution at W0 certifies FC.

    With the solution's own least coefficient ``m`` and equilibrium residual ``e`` (both
    as computed, not as the LP's tolerances promise): ``(m sigma - |e|) / (|dW^T a| +
    m |dW|_F)``.
    """
    _, _, a, _, sigma = s0
    m = float(a.min())
    e = float(np.linalg.norm(W0.T @ a))
    dW = W1 - W0
    num = m * sigma - e
    if num <= 0:
        return 0.0
    return num / (np.linalg.norm(dW.T @ a) + m * np.linalg.norm(dW) + 1e-300)


def two_finger_ok(sp, grasp, moves):
    """Sampled validity of a two-finger slide (compiled), with the clearance rules."""
    from .paths import CLEARANCE

    stay = [c for c in grasp if c not in (moves[0][0], moves[1][0])]
    if any(c in sp.near[p] for _, _, p in moves for c in stay):
        return False  # a moving finger would pass over a finger that stays
    st = slide_states(sp, grasp, moves)
    slots = [int(np.flatnonzero(np.asarray(grasp) == a)[0]) for a, _, _ in moves]
    # the two moving fingers never meet (at every state)
    gap = np.linalg.norm(st.pos[:, slots[0]] - st.pos[:, slots[1]], axis=1)
    if (gap < CLEARANCE * sp.scale).any():
        return False
    inner = slice(1, len(st) - 1)
    fc, _ = sampled_fc(sp, SlideStates(st.pos[inner], st.normal[inner], st.face[inner],
                                       st.run[inner]))
    return bool(fc.all())
