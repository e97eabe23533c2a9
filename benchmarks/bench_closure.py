"""Force-closure decisions per second: compiled kernel vs HiGHS vs qhull.

Contacts: 150 points sampled on a YCB object; grasps: random 4-subsets.
All three are measured in the same run, on the same grasps, so the ratios
are meaningful on a shared machine. With ``--against REV`` the FC kernel of
git revision REV (``src/regrasp/kernels`` layout) is timed too, alternating
with this tree's in rounds (the median of the per-round speed ratios is
robust to a load that drifts), and every decision of the two must agree:
identical status and bit-identical depth. Mind that one copy of a kernel
against another is no finer than code placement: the same source compiled
under two module names measured up to 4% apart on this machine. ``--quick``: 200,000
grasps, 300 of them given to HiGHS and qhull (3 rounds of 50,000 with ``--against``).
Usage:

    .venv/bin/python benchmarks/bench_closure.py [--grasps 1000000] [--object 011_banana]
    .venv/bin/python benchmarks/bench_closure.py --against HEAD~3 [--rounds 20]
    .venv/bin/python benchmarks/bench_closure.py --quick
"""

import importlib
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import Parser, best_of, real_contacts  # noqa: E402


def kernel_at(rev):
    """The FC kernel module of git revision ``rev``, importable beside this tree's
    (its files, with the constants they import, in a package of their own)."""
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    sha = subprocess.run(["git", "rev-parse", "--short", rev], cwd=repo, check=True,
                         capture_output=True, text=True).stdout.strip()
    root = os.path.join(tempfile.gettempdir(), f"bench_closure_{sha}")
    name = f"regrasp_{sha}"
    for rel in ("constants.py", "kernels/simplex.py", "kernels/closure.py"):
        dest = os.path.join(root, name, rel)
        if not os.path.exists(dest):  # kept: numba's cache lives beside the files
            os.makedirs(os.path.dirname(dest), exist_ok=True)
            text = subprocess.run(["git", "show", f"{sha}:src/regrasp/{rel}"], cwd=repo,
                                  check=True, capture_output=True, text=True).stdout
            with open(dest, "w") as f:
                f.write(text)
    for pkg in (name, f"{name}/kernels"):
        open(os.path.join(root, pkg, "__init__.py"), "a").close()
    sys.path.insert(0, root)
    return importlib.import_module(f"{name}.kernels.closure"), sha


def same_decisions(new, old, w, grasps, tol):
    """Do the two kernels decide every grasp alike: status, and depth to the bit?"""
    res = []
    for mod in (new, old):
        st = np.empty(len(grasps), np.int8)
        dp = np.empty(len(grasps))
        mod.fc_batch_kernel(w, grasps, st, dp, tol, True)
        res.append((st, dp.view(np.int64)))
    return np.array_equal(res[0][0], res[1][0]), np.array_equal(res[0][1], res[1][1])


def time_against(new, old, label, w, grasps, rounds, tol):
    """Both kernels timed in alternating rounds, on 1 core and on all."""
    st = np.empty(len(grasps), np.int8)
    dp = np.empty(len(grasps))
    for parallel in (False, True):
        times = ([], [])
        for mod in (new, old):
            mod.fc_batch_kernel(w, grasps[:1000], st, dp, tol, parallel)
        for r in range(rounds):
            for k in ((0, 1) if r % 2 == 0 else (1, 0)):
                t0 = time.perf_counter()
                (new, old)[k].fc_batch_kernel(w, grasps, st, dp, tol, parallel)
                times[k].append(time.perf_counter() - t0)
        t_new, t_old = np.array(times[0]), np.array(times[1])
        q = t_old / t_new
        cores = "all cores" if parallel else "1 core"
        print(f"{cores:9s}: this tree {len(grasps) / np.median(t_new):12,.0f} decisions/s, "
              f"{label} {len(grasps) / np.median(t_old):12,.0f} (medians of {rounds} rounds); "
              f"speed ratio per round: median {np.median(q):.3f}, quartiles "
              f"{np.percentile(q, 25):.3f}-{np.percentile(q, 75):.3f}")


def main():
    ap = Parser(description=__doc__.splitlines()[0])
    ap.sized("--grasps", type=int, full=1_000_000, quick=200_000)
    ap.sized("--reference", type=int, full=2000, quick=300, help="grasps given to HiGHS and qhull")
    ap.add_argument("--object", default="011_banana")
    ap.add_argument("--contacts", type=int, default=150)
    ap.add_argument("--cone-edges", type=int, default=8)
    ap.add_argument("--against", metavar="REV", help="also time the FC kernel of git revision REV")
    ap.sized("--rounds", type=int, full=15, quick=3, help="alternating rounds with --against")
    ap.sized("--timed", type=int, full=200_000, quick=50_000,
             help="grasps per timed call with --against")
    args = ap.parse_args()

    import numba

    from regrasp.grasp import closure, contact
    from regrasp.geometry import shapes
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
    if args.against:
        other, sha = kernel_at(args.against)
        label = f"{args.against} ({sha})"
        same_status, same_depth = same_decisions(_kernel, other, w, grasps, constants.DEPTH_TOL)
        print(f"{len(grasps):,} decisions against {label}: identical status {same_status}, "
              f"bit-identical depth {same_depth}")
        time_against(_kernel, other, label, w, grasps[: args.timed], args.rounds,
                     constants.DEPTH_TOL)
        if not (same_status and same_depth):
            raise SystemExit(f"the kernel decides differently from {label}")


if __name__ == "__main__":
    main()
