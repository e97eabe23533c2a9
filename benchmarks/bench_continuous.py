"""Continuous switching graph: build time on a 40-facet polyhedron (the issue's
target: at most 60 s on this 2-core machine), and the compiled kernels against
HiGHS in the same run.

    .venv/bin/python benchmarks/bench_continuous.py [--facets 40] [--small 12]

Prints the build of a prism with ``--facets`` facets (its phases and counts),
then the compiled piece LPs (rows assembled in place) against HiGHS on a
sample of that object's candidate pieces, then a whole build of a
``--small``-facet prism compiled against one where HiGHS solves every LP
(nodes and edges must agree).
"""

import argparse
import time

import numpy as np


def prism(facets):
    import trimesh

    from regrasp import continuous as C
    from regrasp import mesh

    m = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=facets - 2)
    f = mesh.planar_facets(m)
    return C.facet_elements(f.normals, f.polygons)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--facets", type=int, default=40, help="side facets + 2 caps of a prism")
    ap.add_argument("--small", type=int, default=12, help="facets of the prism built both ways")
    ap.add_argument("--mu", type=float, default=0.5)
    ap.add_argument("--lps", type=int, default=2000, help="piece LPs timed against HiGHS")
    args = ap.parse_args()

    from regrasp import continuous as C
    from regrasp.continuous.pieces import _candidate_pieces
    from regrasp.continuous.rows import _piece_cheb

    el = prism(args.facets)
    print(f"prism with {len(el)} facets, mu={args.mu}")
    C.build_graph(prism(8), mu=args.mu)  # compile
    t = time.perf_counter()
    g = C.build_graph(el, mu=args.mu)
    wall = time.perf_counter() - t
    s = g.stats
    print(f"tuples {s['tuples']:,}  with pieces {s['tuples_with_pieces']:,}  candidate pieces "
          f"{s['candidate_pieces']:,}  pieces {s['pieces']:,}  nodes {s['nodes']:,}  "
          f"edges {s['edges']:,}  components {s['components']}")
    print(f"LPs {s['lps']:,} (edge search {s['pair_lps']:,} for {s['candidate_pairs']:,} "
          f"candidate pairs, boxes {s['box_lps']:,}; HiGHS fallback {s['lp_fallback']})")
    print(f"wall {wall:.1f} s (target 60 s): pieces {s['seconds_pieces']:.1f} s, "
          f"nodes {s['seconds_nodes']:.1f} s, edges {s['seconds_edges']:.1f} s")
    cov = C.coverage(g, samples=2000, seed=0)
    print(f"coverage {100 * cov['coverage']:.1f} % of {cov['fc']} FC samples of 2000 "
          f"(false claims {cov['false_claims']})")

    # the compiled piece LPs against HiGHS on the object's own candidates
    tuples = g.tuples.astype(np.int64)
    cand = _candidate_pieces(el, g.cones, tuples, 4)
    idx = np.random.default_rng(0).choice(len(cand), size=min(args.lps, len(cand)),
                                          replace=False)
    sub = cand.take(idx)
    _piece_cheb(el, g.cones, tuples, sub.take(np.arange(10)))
    t = time.perf_counter()
    r1, _, _ = _piece_cheb(el, g.cones, tuples, sub)
    tk = time.perf_counter() - t
    t = time.perf_counter()
    r2, _, _ = _piece_cheb(el, g.cones, tuples, sub, reference=True)
    th = time.perf_counter() - t
    print(f"piece LPs: kernel {len(idx) / tk:,.0f}/s, HiGHS {len(idx) / th:,.0f}/s "
          f"({th / tk:.0f}x); max |radius difference| {np.abs(r1 - r2).max():.1e}")

    # a whole build, compiled and by HiGHS
    small = prism(args.small)
    t = time.perf_counter()
    a = C.build_graph(small, mu=args.mu)
    ta = time.perf_counter() - t
    t = time.perf_counter()
    b = C.build_graph(small, mu=args.mu, reference=True)
    tb = time.perf_counter() - t
    same = (np.array_equal(a.node_tuple, b.node_tuple) and np.array_equal(a.edges, b.edges))
    print(f"{len(small)}-facet prism ({a.stats['nodes']:,} nodes, {a.stats['edges']:,} edges, "
          f"{a.stats['lps']:,} LPs): compiled {ta:.2f} s, HiGHS {tb:.1f} s ({tb / ta:.0f}x); "
          f"same nodes and edges: {same}")


if __name__ == "__main__":
    main()
