"""Compiled graph searches over hinge groups (private; see :mod:`regrasp.discrete.search`).

The switching graph is given by its hinge CSR arrays: grasp ``i`` has
``hinge_of[i, r]`` for each finger ``r``; group ``h`` holds
``members[starts[h]:starts[h + 1]]``. Its neighbours are the other members
of its ``d`` groups. Nothing here allocates per edge.
"""

import numpy as np

from .enumerate import find
from . import njit


@njit()
def widest_bottleneck(hinge_of, starts, members, order, s, g):
    """Max over plans s -> g of the weakest grasp's score.

    Grasps are switched on from the strongest down (``order``: rows by
    descending score) and joined to the switched-on grasps of their hinges
    in a union-find; the weakest grasp of the best plan is the one whose
    arrival first joins ``s`` and ``g``. O(k d) for the whole sweep.

    Returns the row of that grasp, or -1 when ``g`` is unreachable.
    """
    k, d = hinge_of.shape
    parent = np.arange(k)
    rep = np.full(starts.shape[0] - 1, -1, np.int64)
    on = np.zeros(k, np.bool_)
    for idx in range(k):
        u = order[idx]
        on[u] = True
        for r in range(d):
            h = hinge_of[u, r]
            v = rep[h]
            if v < 0:
                rep[h] = u
                continue
            a = find(parent, u)
            b = find(parent, v)
            if a != b:
                parent[a] = b
        if on[s] and on[g] and find(parent, s) == find(parent, g):
            return u
    return -1


# ---------------------------------------------------------------- resumable searches
#
# The robust searches are Dijkstra searches in which a slide's level is computed (by the
# caller, in Python: a batch of compiled friction searches) only when the search takes that
# slide off its queue. Their state lives in arrays the caller keeps: ``S`` the per-state
# arrays, ``H`` the queue (a binary heap of entries ``key1 key2 | state edge parent``), so
# a search returns for the levels it needs and resumes where it stopped.

NEED, FOUND, EMPTY, FULL = 0, 1, 2, 3


@njit()
def _less(hk, a, b):
    return hk[a, 0] < hk[b, 0] or (hk[a, 0] == hk[b, 0] and hk[a, 1] < hk[b, 1])


@njit()
def _swap(hk, hi, a, b):
    for j in range(2):
        t = hk[a, j]
        hk[a, j] = hk[b, j]
        hk[b, j] = t
    for j in range(3):
        t = hi[a, j]
        hi[a, j] = hi[b, j]
        hi[b, j] = t


@njit()
def _push(hk, hi, n, k1, k2, state, edge, parent):
    i = n[0]
    n[0] += 1
    hk[i, 0], hk[i, 1] = k1, k2
    hi[i, 0], hi[i, 1], hi[i, 2] = state, edge, parent
    while i > 0:
        up = (i - 1) // 2
        if not _less(hk, i, up):
            break
        _swap(hk, hi, i, up)
        i = up


@njit()
def _down(hk, hi, i, last):
    """Sifts entry ``i`` down a heap of ``last`` entries."""
    while True:
        a, b = 2 * i + 1, 2 * i + 2
        m = i
        if a < last and _less(hk, a, m):
            m = a
        if b < last and _less(hk, b, m):
            m = b
        if m == i:
            break
        _swap(hk, hi, i, m)
        i = m


@njit()
def _pop(hk, hi, n):
    """Moves the least entry to position ``n - 1`` (the new end) and returns it."""
    last = n[0] - 1
    _swap(hk, hi, 0, last)
    n[0] = last
    _down(hk, hi, 0, last)
    return last


@njit()
def _sum(grasps, v):
    """The sum of grasp ``v``'s contact ids (the new contact of a switch is the sum of the
    new grasp's ids less the ones it keeps)."""
    t = 0
    for j in range(grasps.shape[1]):
        t += grasps[v, j]
    return t


@njit()
def _room(hinge_of, starts, e_start, v):
    """Entries that expanding grasp ``v`` may push."""
    r = e_start[v + 1] - e_start[v]
    for j in range(hinge_of.shape[1]):
        h = hinge_of[v, j]
        r += starts[h + 1] - starts[h]
    return r


@njit()
def robust_resume(hinge_of, starts, members, e_start, e_other, e_id, ew, w, hl, g, cap,
                  grasps, far, best, parent, pedge, settled, opened, hk, hi, n):
    """The route ``s -> g`` whose level is least, with at most ``cap`` lifts (resumable).

    Moves: a switch to another member of one of the grasp's hinge groups (one lift), and a
    one-finger slide (no lift): the slides of grasp ``v`` are ``e_other[e_start[v]:
    e_start[v + 1]]``, edge ids ``e_id[...]``, whose levels are ``ew`` (nan: not computed
    yet). A route's level is the largest ``w`` of the grasps it reaches (the caller sets
    ``w`` of ``s`` and ``g`` to 0: they are not inside it, and ``inf`` where a grasp may
    not be held) and the largest level of its slides. A switch from ``v`` to ``u`` lands
    the new finger while the old one still holds: only where ``far[old, new]`` (contacts of
    ``grasps``). ``hl[v]`` is a lower bound on the lifts from ``v`` to ``g``. A Dijkstra search
    over the states ``(grasp, lifts) = grasp * (cap + 1) + lifts`` by level, then lifts.
    A queue entry's key is a lower bound of its route's level while its slide's level is
    not known; a state is settled only off the queue with its exact key, and
    ``best`` holds the least exact key pushed for each state. A state is dominated by one
    of its grasp settled before with no more lifts (``settled``: the fewest), and a hinge
    group opened once (``opened``: at the fewest lifts) is not opened again at as many.

    The caller starts with the entry of ``(s, 0)`` in the queue. Returns ``(status,
    value)``: ``NEED, edge`` (the entry taken off is back on the queue; compute the level of
    ``edge``, and of any others, then call again), ``FOUND, state``, ``EMPTY, -1`` (no
    route), ``FULL, -1`` (grow ``hk`` and ``hi``, then call again).
    """
    C1 = cap + 1
    while n[0] > 0:
        i = _pop(hk, hi, n)
        b, l = hk[i, 0], np.int64(hk[i, 1])
        st, e, par = hi[i, 0], hi[i, 1], hi[i, 2]
        v = st // C1
        if l >= settled[v]:
            continue
        if e >= 0:
            x = ew[e]
            if x != x:  # not computed yet: back on the queue, for the caller
                _push(hk, hi, n, b, l, st, e, par)
                return NEED, e
            if x > b:  # the exact key, if it can still improve the state
                if x < best[st]:
                    best[st] = x
                    _push(hk, hi, n, x, l, st, -2 - e, par)
                continue
        if n[0] + _room(hinge_of, starts, e_start, v) > hk.shape[0]:
            _push(hk, hi, n, b, l, st, e, par)
            return FULL, -1
        settled[v] = l
        parent[st] = par
        pedge[st] = e if e >= 0 else (-2 - e if e < -1 else -1)
        if v == g:
            return FOUND, st
        for j in range(e_start[v], e_start[v + 1]):
            u = np.int64(e_other[j])
            if l >= settled[u] or l + hl[u] > cap:
                continue
            nb = b
            if w[u] > nb:
                nb = w[u]
            ns = u * C1 + l
            x = ew[e_id[j]]
            if x == x:  # known: the exact key
                if x > nb:
                    nb = x
                if nb < best[ns]:
                    best[ns] = nb
                    _push(hk, hi, n, nb, l, ns, -2 - e_id[j], st)
            elif nb < best[ns]:
                _push(hk, hi, n, nb, l, ns, e_id[j], st)
        if l + 1 > cap:
            continue
        for r in range(hinge_of.shape[1]):
            h = hinge_of[v, r]
            if l >= opened[h]:
                continue
            opened[h] = l
            old = grasps[v, r]
            rest = _sum(grasps, v) - old
            for m in range(starts[h], starts[h + 1]):
                u = np.int64(members[m])
                if u == v or l + 1 >= settled[u] or l + 1 + hl[u] > cap:
                    continue
                if not far[old, _sum(grasps, u) - rest]:
                    continue
                nb = b
                if w[u] > nb:
                    nb = w[u]
                ns = u * C1 + l + 1
                if nb < best[ns]:
                    best[ns] = nb
                    _push(hk, hi, n, nb, l + 1, ns, -1, st)
    return EMPTY, -1


@njit()
def lifts_resume(hinge_of, starts, members, e_start, e_other, e_id, e_cost, ew, w, level, hl,
                 g, switches, grasps, far, best_l, best_c, parent, pedge, done, open_l, open_c,
                 open_by, seq, nseq, sl, sc, hk, hi, n):
    """The route ``s -> g`` with the fewest lifts, then the least slide cost, through grasps
    with ``w <= level`` and slides with ``ew <= level`` (resumable, as
    :func:`robust_resume`): moves as there (switches only with ``switches``), a slide
    costing ``e_cost``. An A* search by ``(lifts + hl, cost)``: ``hl`` a consistent lower
    bound on the lifts to ``g`` (it falls by at most 1 a switch, and not along a slide). An
    entry whose slide's level is not known is taken off the queue only once it is
    (``NEED``), and dropped when it is above ``level``. A hinge group is opened again only
    by a grasp reached with fewer lifts, or as many and a lower cost, than before
    (``open_l``, ``open_c``; ``open_by`` the grasp that did). A switch lands only where
    ``far`` (as there). The grasps settled, in order, are ``seq[:nseq[0]]``, each with its
    key ``sl``, ``sc`` (for :func:`lifts_repair`). Returns as :func:`robust_resume` (a state
    is a grasp)."""
    while n[0] > 0:
        i = _pop(hk, hi, n)
        f, c = hk[i, 0], hk[i, 1]
        v, e, par = hi[i, 0], hi[i, 1], hi[i, 2]
        if done[v]:
            continue
        l = np.int64(f) - hl[v]
        if e >= 0:
            x = ew[e]
            if x != x:
                _push(hk, hi, n, f, c, v, e, par)
                return NEED, e
            if x > level:
                continue
        if n[0] + _room(hinge_of, starts, e_start, v) > hk.shape[0]:
            _push(hk, hi, n, f, c, v, e, par)
            return FULL, -1
        done[v] = True
        parent[v] = par
        pedge[v] = e
        sl[v] = l
        sc[v] = c
        seq[nseq[0]] = v
        nseq[0] += 1
        if v == g:
            return FOUND, v
        for j in range(e_start[v], e_start[v + 1]):
            u = np.int64(e_other[j])
            if done[u] or w[u] > level or ew[e_id[j]] > level:
                continue
            nc = c + e_cost[e_id[j]]
            if l < best_l[u] or (l == best_l[u] and nc < best_c[u]):
                if ew[e_id[j]] == ew[e_id[j]]:  # known (an unknown one may yet be dropped)
                    best_l[u] = l
                    best_c[u] = nc
                _push(hk, hi, n, l + hl[u], nc, u, e_id[j], v)
        if not switches:
            continue
        for r in range(hinge_of.shape[1]):
            h = hinge_of[v, r]
            if l > open_l[h] or (l == open_l[h] and c >= open_c[h]):
                continue
            open_l[h] = l
            open_c[h] = c
            open_by[h] = v
            old = grasps[v, r]
            rest = _sum(grasps, v) - old
            for m in range(starts[h], starts[h + 1]):
                u = np.int64(members[m])
                if done[u] or w[u] > level or not far[old, _sum(grasps, u) - rest]:
                    continue
                if l + 1 < best_l[u] or (l + 1 == best_l[u] and c < best_c[u]):
                    best_l[u] = l + 1
                    best_c[u] = c
                    _push(hk, hi, n, l + 1 + hl[u], c, u, -1, v)
    return EMPTY, -1


@njit()
def lifts_repair(hinge_of, starts, members, e_start, e_other, e_id, e_cost, ew, w, level, hl,
                 switches, grasps, far, best_l, best_c, parent, pedge, done, open_l, open_c,
                 open_by, seq, nseq, sl, sc, hk, hi, n):
    """Repairs a :func:`lifts_resume` search after slides it holds fail (``ew`` above
    ``level`` now), so that it resumes as if it had never held them.

    The grasps whose route holds a failed slide are settled no more (found in settling
    order: a grasp after its parent), nor are the hinge groups they opened; the entries they
    pushed, and those along a failed slide, are dropped. Every grasp that lost an entry so (or its settling) gets one entry,
    its best from the grasps still settled (whose keys are exact: their routes hold no
    failed slide, and a failed slide only lengthens routes), and the queue is made a heap
    again. The queue must have room for one more entry a grasp. Returns the grasps
    un-settled."""
    k = done.shape[0]
    bad = np.zeros(k, np.bool_)
    m = 0
    for t in range(nseq[0]):
        v = seq[t]
        e = pedge[v]
        p = parent[v]
        if (e >= 0 and ew[e] > level) or (p >= 0 and bad[p]):
            bad[v] = True
        else:
            seq[m] = v
            m += 1
    unsettled = nseq[0] - m
    nseq[0] = m
    if unsettled == 0:
        return 0
    cand = bad.copy()
    for v in range(k):
        if bad[v]:
            done[v] = False
            parent[v] = -1
            pedge[v] = -1
    for h in range(open_by.shape[0]):
        if open_by[h] >= 0 and bad[open_by[h]]:
            open_l[h] = 1 << 60
            open_c[h] = np.inf
            open_by[h] = -1
    j = 0
    for i in range(n[0]):
        u, e, p = hi[i, 0], hi[i, 1], hi[i, 2]
        if (p >= 0 and bad[p]) or (e >= 0 and ew[e] > level):  # its best may be this one
            cand[u] = True
            continue
        hk[j, 0], hk[j, 1] = hk[i, 0], hk[i, 1]
        hi[j, 0], hi[j, 1], hi[j, 2] = hi[i, 0], hi[i, 1], hi[i, 2]
        j += 1
    n[0] = j
    for u in range(k):
        if not cand[u] or done[u] or w[u] > level:
            continue
        bl, bc, be, bp = np.int64(1 << 60), np.inf, np.int64(-1), np.int64(-1)
        for jj in range(e_start[u], e_start[u + 1]):
            x = np.int64(e_other[jj])
            if not done[x] or ew[e_id[jj]] > level:
                continue
            c = sc[x] + e_cost[e_id[jj]]
            if sl[x] < bl or (sl[x] == bl and c < bc):
                bl, bc, be, bp = sl[x], c, np.int64(e_id[jj]), x
        if switches:
            su = _sum(grasps, u)
            for r in range(hinge_of.shape[1]):
                h = hinge_of[u, r]
                new = grasps[u, r]
                rest = su - new
                for mm in range(starts[h], starts[h + 1]):
                    x = np.int64(members[mm])
                    if x == u or not done[x] or not far[_sum(grasps, x) - rest, new]:
                        continue
                    if sl[x] + 1 < bl or (sl[x] + 1 == bl and sc[x] < bc):
                        bl, bc, be, bp = sl[x] + 1, sc[x], np.int64(-1), x
        best_l[u] = bl
        best_c[u] = bc
        if bp >= 0:
            i = n[0]
            n[0] += 1
            hk[i, 0], hk[i, 1] = bl + hl[u], bc
            hi[i, 0], hi[i, 1], hi[i, 2] = u, be, bp
    for i in range(n[0] // 2 - 1, -1, -1):
        _down(hk, hi, i, n[0])
    return unsettled
