"""Force-closure decisions per second: compiled kernel vs HiGHS vs qhull.

Contacts: 150 points sampled on a YCB object; grasps: random 4-subsets.
All three are measured in the same run, on the same grasps, so the ratios
are meaningful on a shared machine. Usage:

    .venv/bin/python benchmarks/bench_closure.py [--grasps 1000000] [--object 011_banana]
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import best_of, real_contacts  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=1_000_000)
    ap.add_argument("--reference", type=int, default=2000, help="grasps given to HiGHS and qhull")
    ap.add_argument("--object", default="011_banana")
    ap.add_argument("--contacts", type=int, default=150)
    ap.add_argument("--cone-edges", type=int, default=8)
    args = ap.parse_args()

    import numba

    from regrasp import closure, contact, shapes
    from regrasp.kernels import closure as _kernel

    points, normals, fname = real_contacts(args.contacts, args.object)
    w = contact.primitive_wrenches(points, normals, edges=args.cone_edges)
    grasps = shapes.random_grasps(len(points), 4, args.grasps, seed=2)
    print(f"object {fname}: {len(points)} contacts, {args.cone_edges} cone edges, "
          f"{len(grasps):,} random grasps")

    closure.fc_batch(w, grasps[:16], parallel=False)  # compile / load the cache
    closure.fc_batch(w, grasps[:16], parallel=True)
    t1 = best_of(lambda: closure.fc_batch(w, grasps, parallel=False))
    fc, depth = closure.fc_batch(w, grasps, parallel=True)
    t2 = best_of(lambda: closure.fc_batch(w, grasps, parallel=True))
    rate1 = len(grasps) / t1
    rate2 = len(grasps) / t2
    print(f"FC share: {fc.mean():.3f}")
    print(f"kernel, 1 core : {rate1:12,.0f} decisions/s  ({1e9 / rate1:6.0f} ns each)")
    print(f"kernel, {numba.get_num_threads()} cores: {rate2:12,.0f} decisions/s")

    sub = grasps[: args.reference]
    t0 = time.perf_counter()
    rfc, rdepth = closure.fc_reference_batch(w, sub)
    t_ref = (time.perf_counter() - t0) / len(sub)
    t0 = time.perf_counter()
    qfc = np.array([closure.fc_qhull(contact.grasp_wrenches(w, g)) for g in sub])
    t_qh = (time.perf_counter() - t0) / len(sub)
    print(f"HiGHS reference: {1 / t_ref:12,.0f} decisions/s  -> kernel (1 core) is "
          f"{rate1 * t_ref:,.0f}x faster")
    print(f"qhull          : {1 / t_qh:12,.0f} decisions/s  -> kernel (1 core) is "
          f"{rate1 * t_qh:,.0f}x faster")
    from regrasp import constants

    clear = np.abs(np.nan_to_num(rdepth, neginf=-1)) > constants.AGREEMENT_BAND
    bad = int((fc[: len(sub)] != rfc)[clear].sum())
    qbad = int((qfc != rfc)[clear].sum())
    both = fc[: len(sub)] & rfc
    err = float(np.abs(depth[: len(sub)][both] - rdepth[both]).max()) if both.any() else 0.0
    print(f"agreement on the {len(sub)} reference grasps: kernel {bad} and qhull {qbad} "
          f"disagreements outside the band; max depth error {err:.1e}")
    _ = _kernel  # the kernel module is what is measured


if __name__ == "__main__":
    main()
