"""Candidate pieces of every tuple's grasping set: concurrent, balanced and pair pieces.

docs/design.md §7. Every piece is a polytope in a lifted space with ``z =
(u_1 .. u_k, q)`` (:func:`regrasp.continuous.rows.piece_rows` writes its
inequalities); its grasps are force closure by one of three linear
sufficient conditions.

**Concurrent pieces.** Pick for every finger a sub-cone ``K_i`` of its
friction cone (:mod:`regrasp.continuous.cones`) and a side ``s_i = +-1``;
the piece is

    { (u, q) : s_i (q - x_i(u_i)) in K_i  for every finger i }

(``q`` is where the force lines meet). When every choice of one vector from
each ``K_i`` positively spans ``R^D``, the finger forces along the lines
``x_i -> q`` lie in the sub-cones (so, strictly inside the friction cones),
meet at ``q`` and positively span the forces with no torque about ``q``;
tilting them inside the cones gives torque of either sign, so the primitive
wrenches positively span wrench space.

**Balanced pieces.** For a fixed symmetric "stress" ``C`` (a push or pull
along the segment between every two contacts), the forces ``F_i = sum_j
C_ij (x_j - x_i)`` balance in force and torque whatever the contacts; the
piece is ``{ u : s F_i in K_i, n_i . s F_i >= MIN_PUSH }`` (linear in
``u``). Forces strictly inside the cones in equilibrium on contacts that are
not collinear are force closure (tuples whose cones could hold collinear
contacts get none: :func:`_line_prone`). The stresses are fixed patterns
(:func:`balance_stresses`) and, in 3D, stresses fitted to random grasps of
each tuple (:func:`_fitted`): for 4 contacts in general position every
equilibrium is a stress.

**Pair pieces (2D).** Two fingers whose joining segment lies inside both
(shrunk) cones are force closure on their own (Nguyen); the third finger is
free on its edge. These are polytopes in ``u`` alone.
"""

import math
from dataclasses import dataclass

import numpy as np

from . import lp
from ..kernels import cones as _kcones
from ..kernels import pieces as _kpieces
from ..kernels.pieces import KIND_BALANCED, KIND_CONCURRENT, KIND_PAIR
from .cones import _directions, tuple_cones
from .elements import _sample_region

KIND_NAMES = {KIND_CONCURRENT: "concurrent", KIND_PAIR: "pair", KIND_BALANCED: "balanced"}
#: Balanced pieces are not built on tuples whose normals are all within
#: ``2 alpha + LINE_MARGIN`` of one line (where contacts could be collinear).
LINE_MARGIN = 0.05
#: Balanced pieces: a finger's force must have at least this normal part
#: (normalised units), so no finger's force vanishes (a marginal grasp).
MIN_PUSH = 1e-3
#: Grasps sampled per tuple to fit stresses to (:func:`_fitted`), in 3D (in
#: 2D the fixed pieces already hold nearly every grasp, and fitted ones would
#: only crowd them out of the widest few).
FIT_SAMPLES = 8
#: A fitted stress needs a Chebyshev radius above this (in stress space).
FIT_MIN_RADIUS = 1e-3


@dataclass
class Pieces:
    """Convex pieces of the grasping sets.

    Attributes
    ----------
    tuple : (P,) int64
        Tuple index.
    kind : (P,) int8
        ``KIND_CONCURRENT``, ``KIND_PAIR`` or ``KIND_BALANCED``.
    choice : (P, k) int8
        Sub-cone options (concurrent).
    sides : (P, k) int8
        ``+1`` when the lines meet ahead of the finger, ``-1`` behind (concurrent).
    pair : (P, 2) int8
        The two fingers of a pair piece (``-1`` otherwise).
    weight : (P,) int64
        Row of ``stresses`` of a balanced piece (``-1`` otherwise); its
        global sign is ``sides[:, 0]``.
    stresses : (n, k, k) float64
        Stress patterns of the balanced pieces: :func:`balance_stresses`,
        then the stresses fitted to sampled grasps (:func:`_fitted`).
    radius : (P,) float64
        Chebyshev radius.
    centre : (P, V) float64
        Chebyshev centre ``(u, q)``.
    """

    tuple: np.ndarray
    kind: np.ndarray
    choice: np.ndarray
    sides: np.ndarray
    pair: np.ndarray
    weight: np.ndarray
    stresses: np.ndarray = None
    radius: np.ndarray = None
    centre: np.ndarray = None

    def __len__(self):
        return len(self.tuple)

    def take(self, idx):
        f = {name: getattr(self, name) for name in
             ("tuple", "kind", "choice", "sides", "pair", "weight", "radius", "centre")}
        return Pieces(**{k: (None if v is None else v[idx]) for k, v in f.items()},
                      stresses=self.stresses)


def balance_weights(k):
    """Affine weights ``w`` (rows sum to 1) of balanced pieces: ``q = sum w_i x_i``.

    The barycentre, each finger heavier, and each finger on the far side
    (one negative weight: ``q`` outside the contacts' simplex).
    """
    rows = [np.full(k, 1.0 / k)]
    for i in range(k):
        w = np.full(k, 0.5 / (k - 1) if k == 3 else 0.2)
        w[i] = 1.0 - w.sum() + w[i]
        rows.append(w)
    for i in range(k):
        w = np.full(k, 1.25 / (k - 1))
        w[i] = 1.0 - 1.25
        rows.append(w)
    return np.array(rows)


def balance_stresses(k):
    """Stress patterns ``S (n, k, k)`` of balanced pieces.

    Finger ``i`` pushes along ``g_i = s sum_j S[i, j] (x_j - x_i)``. Each
    pattern is a symmetric "stress" ``C`` (``C[i, j]`` the push or pull along
    the segment between contacts i and j) with its rows scaled by positive
    factors (``S = diag(d) C``, which changes no direction): then the forces
    ``sum_j C[i, j] (x_j - x_i)`` balance in force and, by symmetry, in
    torque, whatever the contacts.

    * The rank-one stresses ``C = w w^T`` of :func:`balance_weights`
      (forces through the common point ``q = sum w_i x_i``).
    * For 4 fingers, two pairs squeezing (each pairing of the fingers: 3
      patterns; they hold a box between opposite faces).
    """
    out = []
    for w in balance_weights(k):
        S = np.sign(w)[:, None] * w[None, :]
        np.fill_diagonal(S, 0.0)
        out.append(S)
    if k == 4:
        for a, b, c, d in ((0, 1, 2, 3), (0, 2, 1, 3), (0, 3, 1, 2)):
            C = np.zeros((k, k))
            C[a, b] = C[b, a] = C[c, d] = C[d, c] = 1.0
            out.append(C)
    return np.array(out)


def _hopeless(normals, tuples, lean):
    """Tuples (T, k) of elements with ``normals (E, D)`` whose cones, leaning
    at most ``lean`` past their normals, cannot balance: some direction is
    at least ``pi/2 + lean`` from every normal (a sound test: it only rejects
    with a witness direction)."""
    tuples = np.ascontiguousarray(tuples, dtype=np.int64)
    out = np.zeros(len(tuples), dtype=bool)
    if len(tuples):
        _kcones.hopeless(np.ascontiguousarray(normals, dtype=np.float64), tuples,
                         _directions(normals.shape[1]), -math.sin(lean), out)
    return out


def _line_prone(normals, alpha, margin=LINE_MARGIN):
    """Tuples (T, k, D) where balanced forces could all lie on one line.

    Balanced forces in equilibrium inside the cones are force closure unless
    the contacts are collinear (3D), and then every force is along that line,
    so every cone contains the line's direction or its opposite: every pair
    of normals is within ``2 alpha`` of parallel or antiparallel. Tuples where
    that holds (with ``margin`` to spare) get no balanced pieces. In 2D the
    only degenerate case (coincident contacts) cannot happen on distinct edges.
    """
    T, k, D = normals.shape
    if D == 2 or T == 0:
        return np.zeros(T, dtype=bool)
    dots = np.abs(np.einsum("tid,tjd->tij", normals, normals))
    return (dots >= math.cos(min(2 * alpha + margin, np.pi / 2))).all(axis=(1, 2))


#: Grasps drawn for fitting handled at once (bounds memory).
FIT_CHUNK = 65536


def _fitted(el, cones, tuples, live, samples, rng, screen=True):
    """Stresses fitted to sampled grasps of the ``live`` tuples.

    For ``samples`` uniform random grasps of every live tuple, the most
    robust stress that balances forces strictly inside the balance
    pyramids (:func:`regrasp.kernels.pieces.fit_stresses`; grasps that have
    none fail fast, so the pieces go where a tuple's force-closure mass
    is: filtering them first with the compiled FC test cost more than it
    saved, 2.1 s of wrenches against 0.9 s of fits on the banana). Every 4
    contacts in general position have their equilibria exactly the
    stresses (6 of each), so a grasp with equilibrium forces inside the
    cones always has one, and the piece of that stress holds the grasp and
    the grasps around it.

    Three in four sampled grasps have none, and ``screen`` proves it for
    most of those without their LP: a rotation about the line through two
    contacts that moves the others out of their cones
    (:func:`regrasp.kernels.pieces.rotation_frees`). The same stresses come
    out; ``screen=False`` is the reference.

    Returns
    -------
    which : (F,) int64
        Tuple of each fitted stress.
    stresses : (F, k, k) float64
        Symmetric stresses (zero diagonal).
    """
    k, D = el.fingers, el.dim
    npairs = k * (k - 1) // 2
    iu, ju = np.triu_indices(k, 1)
    out_w, out_s = [], []
    per = max(1, FIT_CHUNK // max(int(samples), 1))
    rays = cones.balance_rays if screen else np.zeros((len(el), 0, D))
    for lo in range(0, len(live) * (samples > 0), per):
        which = np.repeat(live[lo:lo + per], samples)
        L = len(which)
        elements = tuples[which]
        u = _sample_region(el, elements.reshape(-1), rng).reshape(L, k, D - 1)
        x = el.origin[elements] + np.einsum("lkij,lkj->lki", el.basis[elements], u)
        status = np.zeros(L, dtype=np.int8)
        radius = np.zeros(L)
        cvec = np.zeros((L, npairs))
        if L:
            _kpieces.fit_stresses(_geometry(el, cones), rays, np.ascontiguousarray(elements),
                                  np.ascontiguousarray(x), lp.CAP, status, radius, cvec)
        ok = np.flatnonzero((status == 1) & (radius > FIT_MIN_RADIUS))
        S = np.zeros((len(ok), k, k))
        S[:, iu, ju] = cvec[ok]
        S[:, ju, iu] = cvec[ok]
        out_w.append(which[ok])
        out_s.append(S)
    if not out_w:
        return np.zeros(0, np.int64), np.zeros((0, k, k))
    return np.concatenate(out_w).astype(np.int64), np.concatenate(out_s)


def _candidate_pieces(el, cones, tuples, max_choices=None, fit_samples=None, seed=0,
                      fixed=None):
    """Every candidate piece (before its LP).

    ``fixed``: build the concurrent pieces and the balanced pieces of fixed
    stress patterns (None: in 2D only; in 3D the fitted stresses hold as
    much without them, at a fifth of the candidates).
    """
    k = el.fingers
    fit_samples = 0 if el.dim == 2 else FIT_SAMPLES if fit_samples is None else int(fit_samples)
    fixed = el.dim == 2 if fixed is None else bool(fixed)
    if fixed:
        which, choice = tuple_cones(cones, tuples, max_choices)
    else:
        which, choice = np.zeros(0, np.int64), np.zeros((0, k), np.int8)
    signs = np.array(np.meshgrid(*[[1, -1]] * k, indexing="ij")).reshape(k, -1).T.astype(np.int8)
    S = len(signs)
    C = len(which)
    parts = [Pieces(np.repeat(which, S), np.full(C * S, KIND_CONCURRENT, np.int8),
                    np.repeat(choice, S, axis=0), np.tile(signs, (C, 1)),
                    np.full((C * S, 2), -1, np.int8), np.full(C * S, -1, np.int64))]
    T = len(tuples)
    live = np.flatnonzero(~_hopeless(cones.axis[:, 0], tuples, cones.balance_alpha)
                          & ~_line_prone(el.normal[tuples], cones.balance_alpha)) if T else \
        np.zeros(0, np.int64)
    table = balance_stresses(k) if fixed else np.zeros((0, k, k))
    nw = len(table)
    # the rank-one patterns with either global sign, the others pushing only
    nr = len(balance_weights(k)) if fixed else 0
    pat = np.r_[np.arange(nw), np.arange(nr)].astype(np.int64)
    psign = np.r_[np.ones(nw, np.int8), -np.ones(nr, np.int8)]
    L = len(live) * len(pat)
    bsides = np.zeros((L, k), np.int8)
    bsides[:, 0] = np.tile(psign, len(live))
    parts.append(Pieces(np.repeat(live, len(pat)), np.full(L, KIND_BALANCED, np.int8),
                        np.zeros((L, k), np.int8), bsides, np.full((L, 2), -1, np.int8),
                        np.tile(pat.astype(np.int64), len(live))))
    fw, fs = _fitted(el, cones, tuples, live, fit_samples, np.random.default_rng(seed))
    F = len(fw)
    fsides = np.zeros((F, k), np.int8)
    fsides[:, 0] = 1
    parts.append(Pieces(fw, np.full(F, KIND_BALANCED, np.int8), np.zeros((F, k), np.int8),
                        fsides, np.full((F, 2), -1, np.int8), nw + np.arange(F, dtype=np.int64)))
    table = np.concatenate([table, fs])
    if el.dim == 2:
        pairs = np.array([(i, j) for i in range(k) for j in range(i + 1, k)], dtype=np.int8)
        n = T * len(pairs)
        parts.append(Pieces(np.repeat(np.arange(T), len(pairs)), np.full(n, KIND_PAIR, np.int8),
                            np.zeros((n, k), np.int8), np.zeros((n, k), np.int8),
                            np.tile(pairs, (T, 1)), np.full(n, -1, np.int64)))
    out = _concat(parts, table)
    # grouped by tuple (stable: the kinds keep their order within a tuple)
    return out.take(np.argsort(out.tuple, kind="stable"))


def _concat(parts, stresses):
    """The pieces of ``parts`` end to end, with the stress table ``stresses``
    (radii and centres too when every part has them)."""
    out = Pieces(*[np.concatenate([getattr(p, f) for p in parts]) for f in
                   ("tuple", "kind", "choice", "sides", "pair", "weight")], stresses=stresses)
    if all(p.radius is not None for p in parts):
        out.radius = np.concatenate([p.radius for p in parts])
        out.centre = np.concatenate([p.centre for p in parts])
    return out


def _balanced(ti, S, table=None):
    """Balanced pieces (global sign +1) of the stresses ``S (n, k, k)`` on
    tuples ``ti``; with ``table``, the stresses go after that stress table
    (and the pieces' weights with them)."""
    n, k = len(ti), S.shape[1]
    base = 0 if table is None else len(table)
    return Pieces(np.asarray(ti, dtype=np.int64), np.full(n, KIND_BALANCED, np.int8),
                  np.zeros((n, k), np.int8), np.eye(1, k, dtype=np.int8).repeat(n, axis=0),
                  np.full((n, 2), -1, np.int8), base + np.arange(n, dtype=np.int64),
                  stresses=S if table is None else np.concatenate([table, S]))


def _geometry(el, cones, stresses=None):
    """The element and cone arrays of the compiled kernels (:mod:`regrasp.kernels.pieces`)."""
    f = np.ascontiguousarray
    if stresses is None:
        stresses = balance_stresses(el.fingers)
    return (f(el.region_A, dtype=np.float64), f(el.region_b, dtype=np.float64),
            f(el.basis, dtype=np.float64), f(el.origin, dtype=np.float64),
            f(el.normal, dtype=np.float64), cones.kernel_rows,
            f(stresses, dtype=np.float64), float(MIN_PUSH), f(el.delta, dtype=np.float64))


def _piece_args(tuples, pieces):
    """A piece batch as the compiled kernels take it."""
    f = np.ascontiguousarray
    return (f(np.asarray(tuples, dtype=np.int64)[pieces.tuple]), f(pieces.kind, dtype=np.int8),
            f(pieces.choice, dtype=np.int8), f(pieces.sides, dtype=np.int8),
            f(pieces.pair, dtype=np.int8), f(pieces.weight, dtype=np.int64))
