"""Whether a slide holds: every grasp along it force closure (docs/design.md §9).

**Sampled validity** (what the graph's slide edges mean). A slide is valid when the
grasp is force closure (the compiled kernel, which never calls FC a grasp HiGHS
rejects; a grasp it leaves undecided counts as not FC) at every state of the moving
fingers: at spacing at most ``slides.step``
inside every face, and on both sides of every edge crossing. The two sides of a
crossing share a position and differ in the normal; they are decided by one test
when the pyramid of half-angle ``alpha - theta / 2`` around the normals' bisector
(``alpha`` the half-angle of the circle inscribed in the exact test's pyramid,
``theta`` the angle between the normals) is FC: it lies inside both sides' pyramids,
so both grasps hold a fortiori. When that test fails, both sides are tested.

The certificate a plan's slides get (FC at every point, not only at the samples) is
:func:`regrasp.sliding.moves.certify`; the states of one candidate are decided in order,
each warm-started from the optimal basis of the one before (``closure.fc_status(runs=True)``).
"""

import numpy as np

from .. import closure, contact

#: Tests per batch of the compiled kernel (bounds the memory of the rows).
BATCH = 1 << 21


def crossing_cones(sp):
    """One merged state per edge crossing: wrenches, the two sides, per path.

    Returns
    -------
    wrenches : (C, m, 6)
        Wrenches of the merged pyramid at every mergeable crossing.
    sides : (C, 2) int64
        The two state ids each merged state stands for.
    """
    f = sp.friction
    mu_eff = f["mu"] * (1.0 - f["margin"])
    alpha = np.arctan(mu_eff * np.cos(np.pi / f["cone_edges"]))
    s = np.arange(len(sp.pos) - 1)
    # a crossing: consecutive states of one path, same position, different runs
    same_path = np.searchsorted(sp.start, s, side="right") == np.searchsorted(
        sp.start, s + 1, side="right")
    cross = s[same_path & (sp.run[s] != sp.run[s + 1])]
    n1, n2 = sp.normal[cross], sp.normal[cross + 1]
    theta = np.arccos(np.clip((n1 * n2).sum(axis=1), -1.0, 1.0))
    half = alpha - 0.5 * theta
    ok = half > 1e-3 * alpha
    cross, n1, n2, half = cross[ok], n1[ok], n2[ok], half[ok]
    bis = n1 + n2
    bis /= np.linalg.norm(bis, axis=1)[:, None]
    u, v = contact.tangent_basis(bis)
    t = 2.0 * np.pi * np.arange(f["cone_edges"]) / f["cone_edges"]
    forces = bis[:, None, :] + np.tan(half)[:, None, None] * (
        np.cos(t)[None, :, None] * u[:, None, :] + np.sin(t)[None, :, None] * v[:, None, :])
    arm = (sp.pos[cross] - sp.center)[:, None, :]
    torque = np.cross(np.broadcast_to(arm, forces.shape), forces) / sp.scale
    w = np.ascontiguousarray(np.concatenate([forces, torque], axis=-1))
    return w, np.column_stack([cross, cross + 1]).astype(np.int64)


class Checker:
    """Sampled slide checks for one :class:`~regrasp.sliding.paths.SlidePaths`.

    The wrench table is the contacts', then every state's, then every merged
    crossing's; a tested grasp is a row of ids into it.
    """

    def __init__(self, sp):
        self.sp = sp
        mw, self.sides = crossing_cones(sp)
        self.n = sp.n
        self.base = sp.n + len(sp.pos)  # first merged id
        self.wrenches = np.ascontiguousarray(np.concatenate([sp.wrenches, mw]))
        # per path: the ids to test between its ends (merged crossings stand for both sides)
        merged_of = np.full(len(sp.pos), -1, np.int64)
        merged_of[self.sides[:, 0]] = np.arange(len(self.sides))
        self.items = []
        for p in range(len(sp)):
            s = np.arange(sp.start[p] + 1, sp.start[p + 1] - 1)
            out, skip = [], False
            for st in s:
                if skip:
                    skip = False
                    continue
                m = merged_of[st]
                if m >= 0 and st + 1 < sp.start[p + 1] - 1:
                    out.append(self.base + m)
                    skip = True  # its other side
                else:
                    out.append(sp.n + st)
            self.items.append(np.asarray(out, np.int64))
        self.tests = 0
        self.undecided = 0

    def one_finger(self, hinges, paths):
        """Validity of one-finger slides: hinge ``(a, b, c)`` held, the fourth along a path.

        Parameters
        ----------
        hinges : (c, 3) int
            Fixed contacts of every candidate.
        paths : (c,) int
            Path of the moving finger (either direction: the check is the same).

        Returns
        -------
        (c,) bool
        """
        hinges = np.asarray(hinges, np.int64).reshape(-1, 3)
        paths = np.asarray(paths, np.int64)
        valid = np.ones(len(paths), bool)
        if not len(paths):
            return valid
        counts = np.array([len(self.items[p]) for p in range(len(self.sp))], np.int64)
        per = counts[paths]
        lo = 0
        cum = np.cumsum(per)
        while lo < len(paths):
            hi = int(np.searchsorted(cum, (cum[lo - 1] if lo else 0) + BATCH, side="right"))
            hi = max(hi, lo + 1)
            cand = np.repeat(np.arange(lo, hi), per[lo:hi])
            item = np.concatenate([self.items[p] for p in paths[lo:hi]])
            rows = np.column_stack([hinges[cand], item])
            fc = self._fc(rows)
            bad = ~fc
            if bad.any():
                fc[bad] = self._sides_hold(rows[bad])
            np.logical_and.at(valid, cand, fc)
            lo = hi
        return valid

    def _fc(self, rows):
        """Compiled verdicts; a grasp the kernel leaves undecided counts as not FC."""
        self.tests += len(rows)
        status = closure.fc_status(self.wrenches, rows, runs=True)
        self.undecided += int((status < 0).sum())
        return status == 1

    def _sides_hold(self, rows):
        """For failed rows: a merged crossing holds when both its sides do (else False)."""
        last = rows[:, -1]
        merged = last >= self.base
        out = np.zeros(len(rows), bool)
        if merged.any():
            r = rows[merged]
            sd = self.sides[r[:, -1] - self.base] + self.n
            a = r.copy()
            a[:, -1] = sd[:, 0]
            b = r.copy()
            b[:, -1] = sd[:, 1]
            out[merged] = self._fc(a) & self._fc(b)
        return out
