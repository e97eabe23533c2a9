"""What a slide of a :class:`~regrasp.discrete.slides.plans.SlideGraph` needs (docs/design.md §9).

- its *level*: the highest critical friction of its samples strictly between its two grasps
  (the objective ``robust``), computed once per slide;
- whether it holds at one friction, one exact test a sample (the bounds it gives the level
  are kept);
- whether its samples keep the hand's constraints (a geometric check, once per slide).

The samples of a one-finger slide are grasps of the three fingers it keeps and the moving
finger at each state of its path: rows of ids into the contacts, then the path states.
"""

import numpy as np

from .moves import slide_states


#: Samples from which one test of slides at a level runs on every core.
PARALLEL_ROWS = 4096


class SlideLevels:
    """The slide levels, bounds and hand checks of a slide graph (its base class: the
    attributes are made by :class:`~regrasp.discrete.slides.plans.SlideGraph`)."""

    def levels(self):
        """The critical friction of grasps of contacts and path states
        (:class:`~regrasp.discrete.friction.Levels` over the contacts, then every state)."""
        if self._levels is None:
            from ..friction import Levels

            sp, f = self.sp, self.sp.friction
            self._levels = Levels(np.vstack([sp.points, sp.pos]),
                                  np.vstack([sp.normals, sp.normal]), f["mu"], f["cone_edges"],
                                  f["margin"], sp.center, sp.scale)
        return self._levels

    def slide_levels(self, ids):
        """The level of one-finger slide edges ``ids``: the highest critical friction of the
        slide's samples strictly between its two grasps (0 when it has none), computed once
        per edge, all of ``ids`` in one call of the compiled search."""
        ids = np.asarray(ids, np.int64)
        todo = np.unique(ids[np.isnan(self.edge_level[ids])])
        if len(todo):
            rows, rep = self._sample_rows(todo)
            mu = self.levels()(rows)
            if self.hand is not None:  # a sample that breaks a constraint: never held
                mu[~self._rows_ok(rows)] = np.inf
            self.samples_levelled += len(mu)
            lev = np.zeros(len(todo))
            np.maximum.at(lev, rep, mu)
            self.edge_level[todo] = lev
            self.edge_lo[todo] = np.nextafter(lev, -np.inf)
            self.edge_hi[todo] = lev
        return self.edge_level[ids]

    def within_view(self, level, ids=None):
        """One-finger slide edges ``ids`` (None: all) as the fewest-lifts search at
        ``level`` reads them: 0 where the level is known to be at most ``level``, inf where
        above, nan where not known (then :meth:`slides_within` decides it)."""
        hi, lo = (self.edge_hi, self.edge_lo) if ids is None else \
            (self.edge_hi[ids], self.edge_lo[ids])
        return np.where(hi <= level, 0.0, np.where(lo >= level, np.inf, np.nan))

    def slides_within(self, ids, level, view=None):
        """Whether one-finger slide edges ``ids`` hold at friction ``level`` at every sample
        strictly inside (one exact test a sample: the compiled kernel, HiGHS where it cannot
        decide) and keep the hand's constraints: a bool per edge. The bounds it gives each
        edge's level are kept (``edge_lo < level <= edge_hi``), and ``view`` (of every
        edge, as :meth:`within_view`) is updated when given."""
        from ...grasp import closure, contact

        ids = np.asarray(ids, np.int64)
        rows, rep = self._sample_rows(ids)
        ok = np.zeros(0, bool)
        if len(rows):  # the wrenches of the contacts and states these samples hold only
            sp, f = self.sp, self.sp.friction
            used, local = np.unique(rows, return_inverse=True)
            pos, nrm = self._states(used)
            w = contact.primitive_wrenches(pos, nrm, mu=level, edges=f["cone_edges"],
                                           margin=f["margin"], center=sp.center,
                                           radius=sp.scale)
            # a route's samples are a few hundred: threads would cost more than they save
            ok = closure.fc_batch(w, local.reshape(rows.shape),
                                  parallel=len(rows) > PARALLEL_ROWS)[0]
        if self.hand is not None and len(rows):
            ok &= self._rows_ok(rows)
        self.samples_tested += len(rows)
        bad = np.zeros(len(ids), bool)
        bad[rep[~ok]] = True
        self.edge_hi[ids[~bad]] = np.minimum(self.edge_hi[ids[~bad]], level)
        self.edge_lo[ids[bad]] = np.maximum(self.edge_lo[ids[bad]], level)
        if view is not None:
            view[ids] = np.where(bad, np.inf, 0.0)
        return ~bad

    def _states(self, ids):
        """Positions and normals of ``ids`` into the contacts, then the path states."""
        sp = self.sp
        ids = np.asarray(ids, np.int64)
        pos, nrm = np.empty(ids.shape + (3,)), np.empty(ids.shape + (3,))
        c = ids < sp.n
        pos[c], nrm[c] = sp.points[ids[c]], sp.normals[ids[c]]
        pos[~c], nrm[~c] = sp.pos[ids[~c] - sp.n], sp.normal[ids[~c] - sp.n]
        return pos, nrm

    def _rows_ok(self, rows):
        """Whether the grasps ``rows`` (ids into the contacts, then the path states) keep
        the hand's constraints."""
        return self.hand.grasps_ok(self._states(rows)[0])

    def slides_allowed(self, ids):
        """Whether one-finger slide edges ``ids`` keep the hand's constraints at every
        sample (a geometric check, computed once per edge)."""
        ids = np.asarray(ids, np.int64)
        todo = np.unique(ids[self.edge_ok[ids] < 0])
        if len(todo):
            rows, rep = self._sample_rows(todo)
            bad = np.zeros(len(todo), bool)
            bad[rep[~self._rows_ok(rows)]] = True
            self.edge_ok[todo] = ~bad
        return self.edge_ok[ids] == 1

    def _sample_rows(self, ids):
        """The samples strictly inside slide edges ``ids``: grasps as rows of ids into the
        contacts then the path states, and the edge (position in ``ids``) of each."""
        sp = self.sp
        if not len(ids):
            return np.zeros((0, self.graph.grasps.shape[1]), np.int64), np.zeros(0, np.int64)
        p = self.edges.path[ids].astype(np.int64)
        G = self.graph.grasps[self.edges.a[ids]].astype(np.int64)
        hinge = G[G != sp.pairs[p, 0].astype(np.int64)[:, None]].reshape(len(ids), -1)
        lo, hi = sp.start[p] + 1, sp.start[p + 1] - 1
        cnt = np.maximum(hi - lo, 0)
        rep = np.repeat(np.arange(len(ids)), cnt)
        state = np.repeat(lo, cnt) + (np.arange(int(cnt.sum())) -
                                      np.repeat(np.cumsum(cnt) - cnt, cnt))
        return np.column_stack([hinge[rep], sp.n + state]), rep

    def two_finger_level(self, row, moves):
        """The level of a two-finger slide from grasp ``row`` (as :meth:`slide_levels`)."""
        moves = [tuple(int(x) for x in m) for m in moves]
        key = (row, tuple(sorted((a, b) for a, b, _ in moves)))
        if key not in self._two_level:
            st = slide_states(self.sp, self.graph.grasps[row], moves)
            from .robust import states_level

            self._two_level[key] = states_level(self.sp, st)
            self.samples_levelled += max(len(st) - 2, 0)
        return self._two_level[key]
