"""Compile (or load from the cache) the kernels the test suite calls, before it starts.

``python tests/warm.py discrete`` runs the discrete chain's stages in this process on a
box of 12 contacts (graph, critical friction, slides, plans with slides); ``continuous``
runs the continuous graph on the box's facets and on an L-shaped polygon. The two parts
call disjoint kernels, so two processes compile them at once. ``tests/conftest.py`` runs
both before any test process starts; with a warm cache each takes a few seconds.
"""

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _stages  # noqa: E402


def _box(d):
    from regrasp import shapes

    src = d / "box.obj"
    shapes.mesh("box").export(str(src))
    return src


def _ok(path):
    st = _stages.status(path)
    assert st["status"] == "ok", (path, st)


def discrete(d):
    cfg = _stages.config()
    p = _stages.discrete(_stages.surface(d, _box(d), cfg), cfg)
    for name in ("graph.json", "slides.json", "plan.json"):
        _ok(p[name])


def continuous(d):
    cfg = _stages.config()
    _ok(_stages.continuous(_stages.surface(d, _box(d), cfg), cfg)["status"])
    poly = d / "L.wkt"
    poly.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))")
    _ok(_stages.continuous({"src": str(poly)}, cfg, folder=d)["status"])


if __name__ == "__main__":
    part = sys.argv[1] if len(sys.argv) == 2 else ""
    if part not in ("discrete", "continuous"):
        sys.exit("usage: python tests/warm.py discrete|continuous")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="regrasp-warm-") as d:
        globals()[part](Path(d))
    print(f"{part}: {time.perf_counter() - t0:.1f} s")
