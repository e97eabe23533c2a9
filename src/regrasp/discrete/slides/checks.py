"""Whether a slide holds: every grasp along it force closure (docs/design.md §9).

**Sampled validity** (what the graph's slide edges mean). A slide is valid when the
grasp is force closure (the compiled kernel, which never calls FC a grasp HiGHS
rejects; HiGHS for a grasp it leaves undecided) at every state of the moving
fingers: at spacing at most ``slides.step``
inside every face, and on both sides of every edge crossing. The two sides of a
crossing share a position and differ in the normal; they are decided by one test
when the pyramid of half-angle ``alpha - theta / 2`` around the normals' bisector
(``alpha`` the half-angle of the circle inscribed in the exact test's pyramid,
``theta`` the angle between the normals) is FC: it lies inside both sides' pyramids,
so both grasps hold a fortiori. When that test fails, both sides are tested.

**Fixed fingers that hold alone.** When the three fingers a slide keeps are force
closure by themselves (the kernel's verdict on the three-finger grasp), the slide
holds at every point of its path, sampled or not: the moving finger only adds
wrenches, and the hull of a superset of wrenches that surrounds the origin still
does. Such a candidate is valid without testing its states (``held``); on the
bundled objects this is a third to three fifths of the candidates. In the same way a
state of another candidate holds when two of its fixed fingers and the moving one are
FC alone (``states_held``): those three-finger grasps are shared by every candidate
with that pair on that path, so they are tested once each.

The certificate a plan's slides get (FC at every point, not only at the samples) is
:func:`regrasp.discrete.slides.moves.certify`; the states of one candidate are decided in order,
each warm-started from the optimal basis of the one before (``closure.fc_status(runs=True)``).
"""

import numpy as np

from ...grasp import closure, contact

#: Tests per batch of the compiled kernel (bounds the memory of the rows).
BATCH = 1 << 21
#: A three-finger grasp of two fixed fingers and a path (:meth:`Checker._pairs_hold`) is
#: tested when at least this many candidates of a batch share it.
PAIR_USES = 10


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
    """Sampled slide checks for one :class:`~regrasp.discrete.slides.paths.SlidePaths`.

    The wrench table is the contacts', then every state's, then every merged
    crossing's; a tested grasp is a row of ids into it.
    """

    def __init__(self, sp, shortcuts=True):
        self.sp = sp
        #: the fixed fingers' certificates (False: every state tested; the reference)
        self.shortcuts = bool(shortcuts)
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
        self.counts = np.array([len(x) for x in self.items], np.int64)
        self.offset = np.concatenate([[0], np.cumsum(self.counts)[:-1]]).astype(np.int64)
        self.flat = (np.concatenate(self.items) if self.items else np.zeros(0)).astype(np.int64)
        self.tests = 0
        self.undecided = 0
        self.held = 0
        self.states_held = 0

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
        # the fixed fingers force closure alone: valid at every point (module docstring)
        held = self._hinges_hold(hinges) if self.shortcuts else np.zeros(len(paths), bool)
        self.held += int(held.sum())
        rest = np.flatnonzero(~held)
        if len(rest):
            valid[rest] = self._states_hold(hinges[rest], paths[rest])
        return valid

    def _hinges_hold(self, hinges):
        """Whether each three-finger grasp is force closure by the kernel (undecided: no)."""
        n = self.n
        key = (hinges[:, 0] * n + hinges[:, 1]) * n + hinges[:, 2]
        uniq, inv = np.unique(key, return_inverse=True)
        rows = np.column_stack([uniq // (n * n), (uniq // n) % n, uniq % n])
        self.tests += len(rows)
        return (closure.fc_status(self.wrenches, rows) == 1)[inv.ravel()]

    def _states_hold(self, hinges, paths):
        """Validity from the states: every sampled state FC (the merged crossings' rule).

        A state is FC without its four-finger test when two of the fixed fingers and the
        moving one are FC alone (:meth:`_pairs_hold`, module docstring)."""
        valid = np.ones(len(paths), bool)
        per = self.counts[paths]
        lo = 0
        cum = np.cumsum(per)
        while lo < len(paths):
            hi = int(np.searchsorted(cum, (cum[lo - 1] if lo else 0) + BATCH, side="right"))
            hi = max(hi, lo + 1)
            h, p, pr = hinges[lo:hi], paths[lo:hi], per[lo:hi]
            cand = np.repeat(np.arange(hi - lo), pr)
            k = np.arange(len(cand)) - (np.cumsum(pr) - pr)[cand]
            item = self.flat[self.offset[p[cand]] + k]
            ok = (self._pairs_hold(h, p, cand, k) if self.shortcuts
                  else np.zeros(len(cand), bool))
            self.states_held += int(ok.sum())
            test = np.flatnonzero(~ok)
            rows = np.column_stack([h[cand[test]], item[test]])
            fc = self._fc(rows)
            bad = ~fc
            if bad.any():
                fc[bad] = self._sides_hold(rows[bad])
            ok[test] = fc
            np.logical_and.at(valid, lo + cand, ok)
            lo = hi
        return valid

    def _pairs_hold(self, hinges, paths, cand, k):
        """Whether state ``k`` of candidate ``cand`` holds with two of its fixed fingers alone.

        The three-finger grasps (two fixed fingers, the moving one at each state) are
        shared by every candidate with that pair on that path: each is tested once per
        call, warm-started along the path (the kernel's verdict; undecided: no).
        """
        n, P = self.n, len(self.sp)
        keys = np.column_stack([(hinges[:, a] * n + hinges[:, b]) * P + paths
                                for a, b in ((0, 1), (0, 2), (1, 2))])
        uniq, inv, uses = np.unique(keys, return_inverse=True, return_counts=True)
        inv = inv.reshape(keys.shape)
        # a grasp used by fewer candidates than PAIR_USES costs more tests than it saves
        keep = uses >= PAIR_USES
        idx = np.full(len(uniq), -1, np.int64)
        idx[keep] = np.arange(int(keep.sum()))
        inv, uniq = idx[inv], uniq[keep]
        path, pair = uniq % P, uniq // P
        size = self.counts[path]
        start = np.concatenate([[0], np.cumsum(size)])
        entry = np.repeat(np.arange(len(uniq)), size)
        state = self.flat[self.offset[path[entry]] + np.arange(start[-1]) - start[entry]]
        rows = np.column_stack([pair[entry] // n, pair[entry] % n, state])
        self.tests += len(rows)
        held = closure.fc_status(self.wrenches, rows, runs=True) == 1
        out = np.zeros(len(cand), bool)
        for j in range(3):
            e = inv[cand, j]
            use = e >= 0
            out[use] |= held[start[e[use]] + k[use]]
        return out

    def _fc(self, rows):
        """Compiled verdicts; HiGHS for a grasp the kernel leaves undecided (about 1 in 10^4,
        so the verdicts do not depend on where a warm-started run was cut)."""
        self.tests += len(rows)
        status = closure.fc_status(self.wrenches, rows, runs=True)
        fc = status == 1
        undecided = np.flatnonzero(status < 0)
        self.undecided += len(undecided)
        for i in undecided:
            fc[i] = closure.fc_reference(contact.grasp_wrenches(self.wrenches, rows[i]))[0]
        return fc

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
