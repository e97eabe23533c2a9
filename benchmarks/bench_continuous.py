"""Continuous switching graph: build time on a 40-facet polyhedron, and the
compiled LP against HiGHS in the same run.

    .venv/bin/python benchmarks/bench_continuous.py [--facets 40]
"""

import argparse
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--facets", type=int, default=40, help="side facets + 2 caps of a prism")
    ap.add_argument("--mu", type=float, default=0.5)
    ap.add_argument("--lps", type=int, default=2000, help="LPs timed against HiGHS")
    args = ap.parse_args()
    import trimesh

    from regrasp import continuous as C
    from regrasp import lp, mesh

    m = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=args.facets - 2)
    f = mesh.planar_facets(m)
    el = C.facet_elements(f.normals, f.polygons)
    print(f"prism with {len(el)} facets, mu={args.mu}")
    C.build_graph(C.facet_elements(f.normals[:6], f.polygons[:6]), mu=args.mu)  # compile
    t = time.perf_counter()
    g = C.build_graph(el, mu=args.mu)
    wall = time.perf_counter() - t
    s = g.stats
    print(f"tuples {s['tuples']:,}  with pieces {s['tuples_with_pieces']:,}  pieces {s['pieces']:,}"
          f"  nodes {s['nodes']:,}  edges {s['edges']:,}  components {s['components']}")
    print(f"LPs {s['lps']:,} (HiGHS fallback {s['lp_fallback']})  wall {wall:.1f} s: pieces "
          f"{s['seconds_pieces']:.1f} s, nodes {s['seconds_nodes']:.1f} s, "
          f"edges {s['seconds_edges']:.1f} s")
    # the compiled LP against HiGHS on the object's own piece LPs
    cand = C._candidate_pieces(el, g.cones, g.tuples.astype(np.int64), 4)
    idx = np.random.default_rng(0).choice(len(cand), size=min(args.lps, len(cand)), replace=False)
    A, b = C.piece_rows(el, g.cones, g.tuples, cand.take(idx))
    C._solve(A[:10], b[:10])
    t = time.perf_counter()
    r1, _, _ = C._solve(A, b)
    tk = time.perf_counter() - t
    t = time.perf_counter()
    r2, _, _ = C._solve(A, b, reference=True)
    th = time.perf_counter() - t
    print(f"piece LPs: kernel {len(idx) / tk:,.0f}/s, HiGHS {len(idx) / th:,.0f}/s "
          f"({th / tk:.0f}x); max |radius difference| {np.abs(r1 - r2).max():.1e}")


if __name__ == "__main__":
    main()
