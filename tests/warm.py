"""Compile (or load from the cache) the kernels the test suite calls, before it starts.

``python tests/warm.py PART...`` runs, in this process: ``discrete``, the discrete chain's
stages on a box of 12 contacts (graph, critical friction, slides, plans with slides);
``solid``, the continuous graph on the box's facets; ``polygon``, the continuous graph of
an L-shaped polygon (its 2D kernels). ``tests/conftest.py`` runs ``solid`` in one process
and ``discrete polygon`` in another (about as long on a cold cache: 2 to 2.5 minutes)
before any test process starts; with a warm cache each takes a few seconds.
"""

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _stages  # noqa: E402


def _box(d):
    from regrasp.geometry import shapes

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


def solid(d):
    cfg = _stages.config()
    _ok(_stages.continuous(_stages.surface(d, _box(d), cfg), cfg)["status"])


def polygon(d):
    poly = d / "L.wkt"
    poly.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))")
    _ok(_stages.continuous({"src": str(poly)}, _stages.config(), folder=d)["status"])


PARTS = {"discrete": discrete, "solid": solid, "polygon": polygon}

if __name__ == "__main__":
    parts = sys.argv[1:]
    if not parts or not set(parts) <= set(PARTS):
        sys.exit(f"usage: python tests/warm.py {{{'|'.join(PARTS)}}}...")
    for part in parts:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="regrasp-warm-") as d:
            PARTS[part](Path(d))
        print(f"{part}: {time.perf_counter() - t0:.1f} s", flush=True)
