"""Sub-cones of the friction cones, and the choices of them that hold any grasp.

docs/design.md §7. A concurrent piece picks for every finger a sub-cone
``K_i`` of its friction cone; its grasps are force closure when *every*
choice of one vector from each ``K_i`` positively spans ``R^D``. That
condition depends only on the sub-cones, not on the finger positions, so it
is checked once per tuple and choice of sub-cones with circular cones: all
choices positively span iff the spherical caps of radius ``pi/2 - theta``
around the cone axes cover the sphere (``theta`` the widest half-angle),
i.e. the covering radius of the axes (:func:`covering_radius`) is below
``pi/2 - theta``. The sub-cones (:func:`cone_options`) are the whole
(shrunk) cone and, where that fails, narrower cones tilted to each side; a
choice is kept only when no choice with more whole cones passes (it would
contain it; :func:`tuple_cones`).

The sub-cones are inscribed in the exact test's cones, shrunk by
:data:`SHRINK` on ``mu``, so every grasp of a closed piece is force closure
with a margin.
"""

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .. import constants
from ..grasp import contact
from ..kernels import cones as _kcones

#: Sub-cones use ``mu * (1 - margin) * SHRINK``: strictly inside the exact cone.
SHRINK = 0.97
#: Facets of the sub-cone pyramids in 3D (and of the balance pyramid).
PYRAMID_SIDES = 8


@dataclass
class Cones:
    """Sub-cones of every element's friction cone.

    Attributes
    ----------
    axis : (E, O, D) float64
        Unit axis of option ``o`` (0: the whole shrunk cone; then tilted
        ones).
    theta : (O,) float64
        Half-angles.
    rows : (E, O, h, D) float64
        ``f`` is in the sub-cone iff ``rows @ f >= 0``.
    contains : (O, O) bool
        ``contains[a, b]``: option a's cone contains option b's.
    alpha : float
        Half-angle of the whole (circular) sub-cone.
    balance : (E, h, D) float64
        The cone of balanced and pair pieces and of fitted stresses: the
        exact test's pyramid with ``shrink`` times its friction (same
        orientation, so it is inside it without the circle's loss);
        ``f`` is in it iff ``balance @ f >= 0``.
    balance_alpha : float
        Half-angle of the circular cone around the balance pyramid
        (``atan(shrink * mu_eff)``: the pyramid's edges lie on it).
    """

    axis: np.ndarray
    theta: np.ndarray
    rows: np.ndarray
    contains: np.ndarray
    alpha: float
    balance: np.ndarray = None
    balance_alpha: float = None

    @property
    def kernel_rows(self):
        """The rows the compiled kernels take (E, O + 1, h, D): every option,
        then the balance pyramid as the last."""
        return np.ascontiguousarray(np.concatenate([self.rows, self.balance[:, None]], axis=1),
                                    dtype=np.float64)

    @cached_property
    def balance_rays(self):
        """Rays (E, R, D) of every balance pyramid, its extreme rays among them
        (:func:`pyramid_rays`; none in 2D): what
        :func:`regrasp.kernels.pieces.rotation_frees` tests duals with."""
        E, h, D = self.balance.shape
        if D != 3:
            return np.zeros((E, 0, D))
        return pyramid_rays(self.balance, self.axis[:, 0])


def pyramid_rays(rows, axis, tol=1e-9):
    """Rays (E, R, 3) of the pointed cones ``{f : rows[e] @ f >= 0}`` (rows (E, h, 3)).

    Every extreme ray of a pointed cone in 3D is where two of its facets' planes
    meet, so the unit cross products of two facet rows that are in the cone (to
    ``tol``; oriented along ``axis (E, 3)``, a direction inside) hold them all.
    A ray slightly outside only makes a test of the dual cone stricter, one left
    out would make it loose: hence the tolerance on the outside. Elements with
    fewer rays repeat their first.
    """
    E, h, _ = rows.shape
    a, b = np.triu_indices(h, 1)
    g = np.cross(rows[:, a], rows[:, b])
    norm = np.linalg.norm(g, axis=2)
    g = g / np.maximum(norm, 1e-300)[..., None]
    g = g * np.where(np.einsum("epd,ed->ep", g, axis) < 0, -1.0, 1.0)[..., None]
    ok = (norm > 1e-9) & (np.einsum("ehd,epd->ehp", rows, g).min(axis=1) >= -tol)
    # the same unit ray from several facet pairs (repeated rows): once
    R = max(int(ok.sum(axis=1).max(initial=0)), 1)
    out = np.zeros((E, R, 3))
    for e in range(E):
        keep = g[e, ok[e]]
        if not len(keep):
            raise ValueError(f"element {e}: its cone has no ray (not a pointed 3D cone)")
        out[e] = keep[np.arange(R) % len(keep)]
    return out


#: Tilted sub-cones as (tilt, half-angle) in units of the whole cone's
#: half-angle: a half cone touching the normal, and a narrower one clear of
#: it (needed where the forces must all lean, like four fingers on a cube's
#: sides).
TILTS_2D = ((0.5, 0.5), (0.6, 0.4))
TILTS_3D = ((0.6, 0.4),)


def cone_options(el, mu, cone_edges=constants.CONE_EDGES, margin=constants.MARGIN,
                 shrink=SHRINK, sides=PYRAMID_SIDES, balance="pyramid", narrow=0.0):
    """The sub-cones of :func:`tuple_cones` for every element.

    The whole cone has half-angle ``alpha = atan(shrink * mu_eff * cos(pi /
    m))``: inside the circle inscribed in the exact test's ``m``-sided
    pyramid (2D: ``atan(shrink * mu_eff)``). The other options are tilted
    by ``beta`` towards either side (2D) or the four tangent directions (3D)
    with half-angle ``theta``, ``beta + theta = alpha`` (:data:`TILTS_2D`,
    :data:`TILTS_3D`). In 3D each circular sub-cone is replaced by an
    inscribed ``sides``-sided pyramid, so it lies inside the circle.

    ``balance`` is the cone of balanced pieces: ``"pyramid"``, the exact
    test's pyramid shrunk (:func:`_balance_pyramid`), or ``"circle"``, the
    whole sub-cone's inscribed pyramid (the representation before; for
    benchmarks).

    ``narrow`` (radians, one for all elements or one each; 3D) narrows the cones: the
    balance cone of element ``e`` is the inscribed pyramid of the circle of half-angle
    ``alpha - narrow[e]`` (a circle: the exact pyramid's orientation depends on the normal),
    and the options are those of ``alpha - max(narrow)``. A force in a cone so narrowed
    about the element's normal lies in the exact test's pyramid about any normal within
    ``narrow[e]`` of it (the circle of half-angle ``alpha`` about that normal is inside its
    pyramid): elements of a real surface whose normals deviate up to ``narrow[e]``
    (docs/design.md §7). ``balance_alpha`` is then the widest balance cone's half-angle
    (what the tuple screens need: a wider cone rejects fewer tuples).
    """
    if balance not in ("pyramid", "circle"):
        raise ValueError(f"balance must be 'pyramid' or 'circle', got {balance!r}")
    mu_eff = float(mu) * (1.0 - float(margin))
    n = el.normal
    E, D = n.shape
    if D == 2:
        alpha = math.atan(shrink * mu_eff)
        tangents = [np.column_stack([-n[:, 1], n[:, 0]])]
        tangents.append(-tangents[0])
        tilts = TILTS_2D
    else:
        whole = math.atan(shrink * mu_eff * math.cos(math.pi / int(cone_edges)))
        narrow = np.broadcast_to(np.asarray(narrow, dtype=np.float64), (E,))
        alpha = wide = whole
        if E and narrow.max() > 0:
            balance = "circle"
            if whole - narrow.max() <= 0.0:
                raise ValueError(f"cones narrowed by {math.degrees(narrow.max()):.1f} "
                                 f"degrees leave none at friction {mu}")
            alpha, wide = whole - float(narrow.max()), whole - float(narrow.min())
        u, v = el.basis[:, :, 0], el.basis[:, :, 1]
        tangents = [u, v, -u, -v]
        tilts = TILTS_3D
    opts = [(-1, 0.0, alpha)]
    for bt, th in tilts:
        for d in range(len(tangents)):
            opts.append((d, bt * alpha, th * alpha))
    O = len(opts)
    theta = np.array([o[2] for o in opts])
    axis = np.empty((E, O, D))
    for o, (d, beta, _) in enumerate(opts):
        axis[:, o] = n if d < 0 else math.cos(beta) * n + math.sin(beta) * tangents[d]
    # containment, from the angles between axes (the same for every element)
    contains = np.zeros((O, O), dtype=bool)
    a0 = axis[0] if E else np.zeros((O, D))
    for i in range(O):
        for j in range(O):
            ang = float(np.arccos(np.clip(a0[i] @ a0[j], -1.0, 1.0)))
            contains[i, j] = ang + theta[j] <= theta[i] + 1e-9
    if D == 2:
        rows = np.zeros((E, O, 2, 2))
        for o in range(O):
            a = axis[:, o]
            at = np.column_stack([-a[:, 1], a[:, 0]])
            g1 = math.cos(theta[o]) * a - math.sin(theta[o]) * at
            g2 = math.cos(theta[o]) * a + math.sin(theta[o]) * at
            rows[:, o, 0] = np.column_stack([-g1[:, 1], g1[:, 0]])   # cross(g1, f) >= 0
            rows[:, o, 1] = np.column_stack([g2[:, 1], -g2[:, 0]])   # cross(f, g2) >= 0
        # the exact 2D cone shrunk is option 0 already
        return Cones(axis, theta, rows, contains, alpha, rows[:, 0].copy(), alpha)
    rows = np.zeros((E, O, sides, 3))
    for o in range(O):
        rows[:, o] = _circle_pyramid(axis[:, o], np.full(E, theta[o]), sides)
    if balance == "circle":
        if wide == alpha:
            return Cones(axis, theta, rows, contains, alpha, rows[:, 0].copy(), alpha)
        # each element's own narrowed cone
        own = _circle_pyramid(n, whole - narrow, sides)
        return Cones(axis, theta, rows, contains, alpha, own, wide)
    mu_b = shrink * mu_eff
    return Cones(axis, theta, rows, contains, alpha,
                 _balance_pyramid(n, mu_b, int(cone_edges), sides), math.atan(mu_b))


def _circle_pyramid(a, theta, sides):
    """Facet rows (E, sides, 3) of the ``sides``-sided pyramid inscribed in the circular
    cone of half-angle ``theta (E,)`` about each unit axis ``a (E, 3)``."""
    phi = 2 * np.pi * np.arange(sides) / sides
    e1, e2 = contact.tangent_basis(a)
    tan = np.tan(np.asarray(theta, dtype=np.float64))[:, None, None]
    g = a[:, None, :] + tan * (np.cos(phi)[None, :, None] * e1[:, None, :]
                               + np.sin(phi)[None, :, None] * e2[:, None, :])
    h = np.cross(g, np.roll(g, -1, axis=1))
    h *= np.sign(np.einsum("ekd,ed->ek", h, a))[:, :, None]
    return h / np.linalg.norm(h, axis=2, keepdims=True)


def _balance_pyramid(n, mu_b, edges, sides):
    """Facet rows (E, sides, 3) of the exact test's ``edges``-sided pyramid
    (:func:`regrasp.grasp.contact.cone_edges`, same tangent basis and angles) with
    friction ``mu_b``. With more than ``sides`` edges, the pyramid of
    ``sides`` of them, evenly spread (its edges are edges of the exact
    one, so it lies inside); with fewer, its rows repeat (a repeated row
    changes no set)."""
    e1, e2 = contact.tangent_basis(n)
    m = int(edges)
    pick = np.unique((np.arange(sides) * m) // sides) if m > sides else np.arange(m)
    t = 2.0 * np.pi * pick / m
    g = n[:, None, :] + mu_b * (np.cos(t)[None, :, None] * e1[:, None, :]
                                + np.sin(t)[None, :, None] * e2[:, None, :])
    h = np.cross(g, np.roll(g, -1, axis=1))
    h *= np.sign(np.einsum("ekd,ed->ek", h, n))[:, :, None]
    h /= np.linalg.norm(h, axis=2, keepdims=True)
    return np.ascontiguousarray(h[:, np.arange(sides) % h.shape[1]])


def covering_radius(axes):
    """Covering radius of ``k = D + 1`` unit vectors on the sphere ``S^(D-1)``.

    Parameters
    ----------
    axes : (..., k, D) float, unit rows

    Returns
    -------
    (...,) float64
        The largest angle from any direction to its nearest axis; ``pi`` (or
        more than ``pi / 2``) when the axes do not positively span.
    """
    axes = np.asarray(axes, dtype=np.float64)
    D = axes.shape[-1]
    if D == 2:
        ang = np.sort(np.arctan2(axes[..., 1], axes[..., 0]), axis=-1)
        gaps = np.diff(np.concatenate([ang, ang[..., :1] + 2 * np.pi], axis=-1), axis=-1)
        return gaps.max(axis=-1) / 2
    k = axes.shape[-2]
    # positive span first: the null vector of the 3 x 4 matrix of axes
    # (signed 3 x 3 minors) must have entries of one strict sign; a flat or
    # one-sided set of axes makes the face orientations below meaningless
    minors = np.stack([(-1) ** j * np.linalg.det(np.delete(axes, j, axis=-2))
                       for j in range(k)], axis=-1)
    big = np.abs(minors).max(axis=-1)
    spans = (((minors > 0).all(axis=-1) | (minors < 0).all(axis=-1))
             & (np.abs(minors).min(axis=-1) > 1e-9 * np.maximum(big, 1e-300)))
    worst = np.where(spans, 0.0, np.pi)
    for j in range(k):
        others = [i for i in range(k) if i != j]
        p, q, r = (axes[..., i, :] for i in others)
        w = np.cross(q - p, r - p)
        # outward: away from the omitted axis
        side = np.einsum("...d,...d->...", w, axes[..., j, :] - p)
        w = np.where((side > 0)[..., None], -w, w)
        nw = np.linalg.norm(w, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cosang = np.einsum("...d,...d->...", w, p) / nw
        ang = np.where((nw > 1e-12) & (cosang > 1e-12), np.arccos(np.clip(cosang, -1, 1)), np.pi)
        worst = np.maximum(worst, ang)
    return worst


def tuple_cones(cones, tuples, limit=None, slack=1e-9):
    """Sub-cone choices of every tuple whose every selection positively spans.

    Parameters
    ----------
    cones : Cones
    tuples : (T, k) int
    limit : int or None
        At most this many choices per tuple (the widest first); all when None.
    slack : float
        Angle kept in hand on the covering condition.

    Returns
    -------
    which : (C,) int64
        Tuple of each kept choice.
    choice : (C, k) int8
        Option of each finger. Choices are tried widest first, and one is
        dropped when a kept choice contains it (each of its cones contains
        the other's).
    """
    tuples = np.asarray(tuples, dtype=np.int64)
    T, k = tuples.shape
    combos = np.ascontiguousarray(_combos(cones, k), dtype=np.int64)
    Cn = len(combos)
    contains = np.ones((Cn, Cn), dtype=bool)
    for i in range(k):
        contains &= cones.contains[combos[:, None, i], combos[None, :, i]]
    np.fill_diagonal(contains, False)
    limit = Cn if limit is None else max(1, min(int(limit), Cn))
    out = np.empty((T, limit), dtype=np.int64)
    if T:
        # how far past pi/2 from its normal a passing choice can reach
        beta = np.arccos(np.clip(cones.axis[0] @ cones.axis[0, 0], -1.0, 1.0))
        lean = float((beta - cones.theta).max())
        _kcones.tuple_choices(np.ascontiguousarray(cones.axis), np.ascontiguousarray(cones.theta),
                              tuples, combos, contains, limit, float(slack),
                              _directions(cones.axis.shape[2]), lean, out)
    ti, j = np.nonzero(out >= 0)
    return ti.astype(np.int64), combos[out[ti, j]].astype(np.int8)


def _combos(cones, k):
    """Every choice of one option per finger (C, k), widest first (by the sum
    of half-angles, stable), so that a choice is met after every choice
    containing it."""
    O = cones.axis.shape[1]
    combos = np.array(np.meshgrid(*[np.arange(O)] * k, indexing="ij")).reshape(k, -1).T
    order = np.argsort(-cones.theta[combos].sum(axis=1), kind="stable")
    return combos[order]


def _directions(D, count=400):
    """Well-spread unit directions (a Fibonacci sphere in 3D, a circle in 2D)."""
    i = np.arange(count) + 0.5
    if D == 2:
        a = 2 * np.pi * i / count
        return np.column_stack([np.cos(a), np.sin(a)])
    z = 1 - 2 * i / count
    phi = np.pi * (1 + 5 ** 0.5) * i
    rr = np.sqrt(1 - z * z)
    return np.column_stack([rr * np.cos(phi), rr * np.sin(phi), z])


def tuple_cones_reference(cones, tuples, slack=1e-9):
    """Every passing choice of every tuple, by numpy (for tests): a (T, C) bool
    over the combos of :func:`tuple_cones`' order, and those combos."""
    tuples = np.asarray(tuples, dtype=np.int64)
    T, k = tuples.shape
    combos = _combos(cones, k)
    theta_max = cones.theta[combos].max(axis=1)
    ax = cones.axis[tuples[:, None, :], combos[None, :, :]]
    return covering_radius(ax) < (np.pi / 2 - theta_max - slack)[None, :], combos
