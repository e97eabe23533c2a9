"""Continuous switching graph of polyhedra: coverage, build time and peak memory,
the way a user meets them, against the previous representation in the same run.

    .venv/bin/python benchmarks/bench_continuous.py [--facets 40] [--grasps 30]
        [--shapes hull0,hull1,house,wedge,icosahedron] [--samples 2000] [--lps 2000]
        [--highs-facets 12] [--quick] [--frontier]

1. **User queries** on polyhedra generated here (no test uses them): convex
   hulls of random points, a house, a wedge and an icosahedron, 5 to 20
   facets. Grasps are sampled on random facet tuples and kept when they are
   force closure with a clear margin (FC even with a friction cone 10 %
   narrower than the configured one), then asked as switch-and-slide queries:
   *located* (start = goal) and *answered* (start and goal two such grasps).
   A wrong answer (a plan whose exact re-check fails, or a claim on a grasp
   that is not FC) is counted; there must be none.
2. **Coverage** (today's definition: the share of exactly-FC uniform random
   grasps the graph holds, with its 95 % interval), build time and peak
   memory on the same shapes and on a prism with ``--facets`` facets.
3. **Frontier** (``--frontier``): coverage against build time and memory of
   the 40-facet prism for a few settings (``max_pieces``, ``fit_samples``,
   ``max_choices``).
4. **Compiled against HiGHS**: piece LPs on the 40-facet prism's candidates,
   and a whole 12-facet build (``--highs-facets``) with HiGHS for every LP
   (nodes and edges must agree).

Each figure is measured for the current representation (balance pyramid,
fitted stresses, effort by tuple count, grasps held through their own
pieces) and for the previous pieces (:data:`PREVIOUS`), in the same run. Every build runs in its own process so
its peak RSS is its own.

``--quick``: small sizes (the house and the wedge, 6 margin grasps each, a 12-facet
prism, 300 coverage samples, 300 piece LPs and an 8-facet HiGHS build) and the current
representation only, the previous one skipped; the HiGHS reference of part 4 is still
measured.
"""

import itertools
import multiprocessing as mp
import os
import resource
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import Parser  # noqa: E402

MU = 0.5
CURRENT = {"build": {}, "reach": True}
#: The pieces before: balanced pieces in the hexagon inside the circle inside
#: the exact pyramid, concurrent and fixed-pattern pieces in 3D too, 4 pieces
#: per tuple whatever the object, and a grasp held only when a stored piece
#: contains it. (Its edges are spanning forests too: the old search of every
#: edge is gone; it cost 28 s and 0.5 GB of witnesses on the 40-facet prism.)
PREVIOUS = {"build": {"balance": "circle", "sides": 6, "fixed": True, "adapt": False,
                      "max_pieces": 4}, "reach": False}


def shapes():
    """The user's polyhedra: (name, trimesh) with 5 to 20 facets."""
    import trimesh

    rng = np.random.default_rng(20261216)
    out = []
    for i in range(2):
        out.append((f"hull{i}", trimesh.convex.convex_hull(rng.normal(size=(10 + 2 * i, 3))
                                                          * [1.0, 0.7, 0.5])))
    # a house: a box with a ridge roof (concave nowhere; 7 facets)
    v = np.array([[0, 0, 0], [2, 0, 0], [2, 1.2, 0], [0, 1.2, 0], [0, 0, 1], [2, 0, 1],
                  [2, 1.2, 1], [0, 1.2, 1], [0, 0.6, 1.6], [2, 0.6, 1.6]], float)
    out.append(("house", trimesh.convex.convex_hull(v)))
    # a wedge: a doorstop (5 facets)
    v = np.array([[0, 0, 0], [3, 0, 0], [3, 1, 0], [0, 1, 0], [0, 0, 0.8], [0, 1, 0.8]], float)
    out.append(("wedge", trimesh.convex.convex_hull(v)))
    out.append(("icosahedron", trimesh.creation.icosahedron()))
    return out


def prism(facets):
    import trimesh

    return trimesh.creation.cylinder(radius=1.0, height=2.0, sections=facets - 2)


def elements(m):
    from regrasp import continuous as C
    from regrasp.geometry import mesh

    f = mesh.planar_facets(m)
    return C.facet_elements(f.normals, f.polygons)


def margin_grasps(g, count, seed):
    """``count`` grasps on random tuples that are FC even with 0.9 mu: (elements, u)."""
    from regrasp.grasp import closure, contact
    from regrasp.continuous.elements import _sample_region

    el = g.elements
    rng = np.random.default_rng(seed)
    got_e, got_u = [], []
    for _ in range(200):
        n = 4000
        ti = rng.integers(0, len(g.tuples), n)
        els = g.tuples[ti].astype(np.int64)
        u = _sample_region(el, els.reshape(-1), rng).reshape(n, el.fingers, el.dim - 1)
        pts = el.world(els, u).reshape(-1, el.dim)
        w = contact.primitive_wrenches(pts, el.normal[els].reshape(-1, el.dim), mu=0.9 * g.mu,
                                       edges=g.cone_edges, margin=g.margin, center=el.center,
                                       radius=el.radius)
        fc, _ = closure.fc_batch(w, np.arange(n * el.fingers).reshape(n, el.fingers))
        got_e.append(els[fc])
        got_u.append(u[fc])
        if sum(len(e) for e in got_e) >= count:
            break
    return np.concatenate(got_e)[:count], np.concatenate(got_u)[:count]


def user_queries(g, reach, count, seed):
    """Located and answered shares of margin grasps, and wrong answers."""
    from regrasp.continuous import plans as slide
    from regrasp import continuous as C

    els, u = margin_grasps(g, count, seed)
    pts = g.positions(els, u)
    fc, _ = C.exact_fc(g, els, u, reference=True)
    wrong = int((~fc).sum())  # a margin grasp the exact test rejects: a bug in the sampler
    located = 0
    for i in range(len(els)):
        p = slide.plan(g, pts[i], pts[i], reach=reach)
        located += p.found
        wrong += (not p.verified) and p.found
    answered = 0
    pairs = len(els) // 2
    for i in range(pairs):
        p = slide.plan(g, pts[2 * i], pts[2 * i + 1], reach=reach)
        answered += p.found
        wrong += p.reason.startswith("step")  # a plan that failed its exact re-check
    return len(els), located, pairs, answered, wrong


def _measure(job, out):
    """In a child process: build, coverage, queries; peak RSS of this process."""
    kind, arg, rep, settings, grasps, samples = job
    from regrasp import continuous as C

    m = prism(arg) if kind == "prism" else dict(shapes())[arg]
    el = elements(m)
    C.build_graph(elements(prism(8)), mu=MU, **rep["build"])
    t = time.perf_counter()
    g = C.build_graph(el, mu=MU, **dict(rep["build"], **settings))
    build = time.perf_counter() - t
    t = time.perf_counter()
    cov = C.coverage(g, samples=samples, seed=1, reach_pieces=rep["reach"])
    tcov = time.perf_counter() - t
    res = {"facets": len(el), "build": build, "stats": g.stats, "cov": cov, "tcov": tcov}
    if grasps:
        res["user"] = user_queries(g, rep["reach"], grasps, seed=7)
    res["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out.put(res)


def measure(kind, arg, rep, settings=None, grasps=0, samples=2000):
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_measure, args=((kind, arg, rep, settings or {}, grasps, samples), q))
    p.start()
    res = q.get()
    p.join()
    return res


def _pct(cov):
    return (f"{100 * cov['coverage']:5.1f} % [{100 * cov['coverage_low']:.1f}, "
            f"{100 * cov['coverage_high']:.1f}]")


def main():
    ap = Parser(description=__doc__, quick="small sizes (below) and the current "
                "representation only: the previous one is skipped (make bench-quick, "
                "tests/test_benchmarks.py); a size given explicitly still wins")
    ap.sized("--facets", type=int, full=40, quick=12, help="side facets + 2 caps of the prism")
    ap.sized("--shapes", full=",".join(name for name, _ in shapes()), quick="house,wedge",
             help="the user's polyhedra asked")
    ap.sized("--grasps", type=int, full=30, quick=6, help="margin grasps asked per shape")
    ap.sized("--samples", type=int, full=2000, quick=300, help="coverage samples per build")
    ap.sized("--lps", type=int, full=2000, quick=300, help="piece LPs timed against HiGHS")
    ap.sized("--highs-facets", type=int, full=12, quick=8,
             help="facets of the prism built with HiGHS for every LP")
    ap.add_argument("--frontier", action="store_true", help="settings on the prism")
    args = ap.parse_args()

    reps = [("current", CURRENT)] + ([] if args.quick else [("previous", PREVIOUS)])
    print(f"mu={MU}; every build in its own process (peak RSS of that process)\n")
    print("1. user queries: margin grasps (FC at 0.9 mu) on random facet tuples")
    print(f"{'shape':12s} {'rep':9s} {'facets':>6s} {'located':>12s} {'answered':>12s} "
          f"{'wrong':>5s} {'coverage [95 %]':>24s} {'build':>7s} {'peak':>8s}")
    totals = {name: np.zeros(5, int) for name, _ in reps}
    for shape in args.shapes.split(","):
        for name, rep in reps:
            r = measure("shape", shape, rep, grasps=args.grasps, samples=args.samples)
            n, loc, pairs, ans, wrong = r["user"]
            totals[name] += (n, loc, pairs, ans, wrong)
            print(f"{shape:12s} {name:9s} {r['facets']:6d} {loc:4d}/{n:<3d} ({100 * loc / n:3.0f}%) "
                  f"{ans:4d}/{pairs:<3d} ({100 * ans / max(pairs, 1):3.0f}%) {wrong:5d} "
                  f"{_pct(r['cov']):>24s} {r['build']:6.1f}s {r['rss_mb']:6.0f}MB", flush=True)
    for name, _ in reps:
        n, loc, pairs, ans, wrong = totals[name]
        print(f"{'all':12s} {name:9s} {'':6s} {loc:4d}/{n:<3d} ({100 * loc / n:3.0f}%) "
              f"{ans:4d}/{pairs:<3d} ({100 * ans / max(pairs, 1):3.0f}%) {wrong:5d}")

    print(f"\n2. the {args.facets}-facet prism")
    for name, rep in reps:
        r = measure("prism", args.facets, rep, samples=args.samples)
        s = r["stats"]
        print(f"{name:9s} build {r['build']:5.1f} s (pieces {s['seconds_pieces']:.1f}, nodes "
              f"{s['seconds_nodes']:.1f}, edges {s['seconds_edges']:.1f}), peak "
              f"{r['rss_mb']:,.0f} MB; coverage {_pct(r['cov'])} (contained "
              f"{100 * r['cov']['contained'] / max(r['cov']['fc'], 1):.1f} %, false claims "
              f"{r['cov']['false_claims']}), coverage took {r['tcov']:.1f} s; tuples "
              f"{s['tuples']:,}, pieces {s['pieces']:,}, nodes {s['nodes']:,}, edges "
              f"{s['edges']:,}", flush=True)

    if args.frontier:
        print(f"\n3. frontier on the {args.facets}-facet prism (current representation)")
        print(f"{'max_pieces':>10s} {'fit_samples':>11s} {'max_choices':>11s} "
              f"{'coverage [95 %]':>24s} {'build':>7s} {'peak':>8s}")
        for mp_, fs, mc in ((1, 4, 1), (2, 4, 2), (2, 8, 2), (4, 8, 4), (8, 16, 4)):
            r = measure("prism", args.facets, CURRENT,
                        {"max_pieces": mp_, "fit_samples": fs, "max_choices": mc},
                        samples=args.samples)
            print(f"{mp_:10d} {fs:11d} {mc:11d} {_pct(r['cov']):>24s} {r['build']:6.1f}s "
                  f"{r['rss_mb']:6.0f}MB", flush=True)

    print("\n4. compiled kernels against HiGHS")
    compiled_vs_highs(args.facets, args.lps, args.highs_facets)


def compiled_vs_highs(facets, lps=2000, small=12):
    from regrasp import continuous as C
    from regrasp.continuous.pieces import _candidate_pieces
    from regrasp.continuous.rows import _piece_cheb

    el = elements(prism(facets))
    cones = C.cone_options(el, MU)
    # every 50th tuple: a sample of the candidate pieces (every tuple when that would leave
    # fewer than lps / 4, about lps candidates: a small prism)
    tuples = np.array(list(itertools.combinations(range(len(el)), 4)))
    tuples = tuples[::50] if len(tuples) >= 50 * lps // 4 else tuples
    cand = _candidate_pieces(el, cones, tuples, 4)
    idx = np.random.default_rng(0).choice(len(cand), size=min(lps, len(cand)), replace=False)
    sub = cand.take(idx)
    _piece_cheb(el, cones, tuples, sub.take(np.arange(10)))
    t = time.perf_counter()
    r1, _, _ = _piece_cheb(el, cones, tuples, sub)
    tk = time.perf_counter() - t
    t = time.perf_counter()
    r2, _, _ = _piece_cheb(el, cones, tuples, sub, reference=True)
    th = time.perf_counter() - t
    print(f"piece LPs: kernel {len(idx) / tk:,.0f}/s, HiGHS {len(idx) / th:,.0f}/s "
          f"({th / tk:.0f}x); max |radius difference| {np.abs(r1 - r2).max():.1e}")
    el = elements(prism(small))
    t = time.perf_counter()
    a = C.build_graph(el, mu=MU)
    ta = time.perf_counter() - t
    t = time.perf_counter()
    b = C.build_graph(el, mu=MU, reference=True)
    tb = time.perf_counter() - t
    same = np.array_equal(a.node_tuple, b.node_tuple) and np.array_equal(a.edges, b.edges)
    print(f"{small}-facet prism ({a.stats['nodes']:,} nodes, {a.stats['edges']:,} edges, "
          f"{a.stats['lps']:,} LPs): compiled {ta:.2f} s, HiGHS {tb:.1f} s ({tb / ta:.0f}x); "
          f"same nodes and edges: {same}")


if __name__ == "__main__":
    main()
