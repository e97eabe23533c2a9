"""Units and placement do not change what the pipeline finds (a bundled solid, three ways).

The banana in metres, in millimetres (x 1000) and moved by (5, -3, 2): the contacts are the
same up to that transform, and so are the coarse model's facets; the grasps, components
queries and plans are identical step for step, slides included, with the same slide length
up to the scale (the search counts lengths in whole quanta of the object's radius, so that
equally long plans tie bit for bit in any units). The continuous graph's nodes may differ
at the margins of its LPs: that is not claimed.
The mesh is written as OBJ with every digit (an STL's float32 would round the transformed
coordinates and change the input itself). The stages run in this process with the
workflow's parameters (``tests/_stages.py``): what they compute is the claim, and the
workflow only hands them their files.
"""

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh

import _stages

BANANA = Path(__file__).resolve().parents[1] / "data" / "objects" / "011_banana.stl"
VARIANTS = {"metres": (1.0, (0.0, 0.0, 0.0)), "millimetres": (1000.0, (0.0, 0.0, 0.0)),
            "moved": (1.0, (5.0, -3.0, 2.0))}


def _write_obj(path, vertices, faces):
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    Path(path).write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = trimesh.load(BANANA, process=False)
    cfg = _stages.config(mesh={"target_faces": 300})
    out = {}
    for name, (scale, shift) in VARIANTS.items():
        d = tmp_path_factory.mktemp(name)
        _write_obj(d / "banana.obj", np.asarray(base.vertices) * scale + shift, base.faces)
        p = _stages.discrete(_stages.surface(d / "stages", d / "banana.obj", cfg), cfg)
        for stage in ("load", "decimate", "segment", "sample", "graph", "slides", "plan"):
            assert _stages.status(p[f"{stage}.json"])["status"] == "ok", (name, stage)
        out[name] = p
    return out


def _rows(p, table):
    return pq.read_table(p[f"{table}.parquet"]).to_pylist()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["millimetres", "moved"])
def test_contacts_are_the_same_up_to_the_transform(runs, name):
    scale, shift = VARIANTS[name]
    ref, got = _rows(runs["metres"], "contacts"), _rows(runs[name], "contacts")
    assert len(ref) == len(got) > 0
    p0 = np.array([[r["x"], r["y"], r["z"]] for r in ref])
    p1 = np.array([[r["x"], r["y"], r["z"]] for r in got])
    n0 = np.array([[r["nx"], r["ny"], r["nz"]] for r in ref])
    n1 = np.array([[r["nx"], r["ny"], r["nz"]] for r in got])
    size = np.ptp(p0, axis=0).max()
    assert np.abs((p1 - np.asarray(shift)) / scale - p0).max() < 1e-9 * size
    assert np.abs(n1 - n0).max() < 1e-9
    assert [r["face"] for r in ref] == [r["face"] for r in got]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["millimetres", "moved"])
def test_grasps_components_and_plans_are_identical(runs, name):
    ref, got = runs["metres"], runs[name]
    g0, g1 = _rows(ref, "grasps"), _rows(got, "grasps")
    assert len(g0) > 0
    assert [(r["points"], r["component"]) for r in g0] == [(r["points"], r["component"])
                                                          for r in g1]
    np.testing.assert_allclose([r["score"] for r in g1], [r["score"] for r in g0], rtol=1e-9,
                               atol=1e-12)
    for key in ("n_grasps", "n_edges", "n_components", "largest_component"):
        assert _rows(ref, "stats")[0][key] == _rows(got, "stats")[0][key], key
    q0, q1 = _rows(ref, "queries"), _rows(got, "queries")
    same = ("query", "start", "goal", "found", "source", "switches", "slides", "lifts",
            "switch_only", "verified", "certified")
    assert [{k: r[k] for k in same} for r in q0] == [{k: r[k] for k in same} for r in q1]
    # the objective's second term, the total slide length, in the run's own units
    scale = VARIANTS[name][0]
    np.testing.assert_allclose([r["slide_length"] / scale for r in q1],
                               [r["slide_length"] for r in q0], rtol=1e-12)
    # every plan, step for step, slides too
    steps = ("query", "step", "action", "release", "place", "points", "slide_from",
             "slide_to", "path")
    p0, p1 = _rows(ref, "plans"), _rows(got, "plans")
    assert any(r["action"] == "slide" for r in p0)
    assert [{k: r[k] for k in steps} for r in p0] == [{k: r[k] for k in steps} for r in p1]
    # and every slide sample: the same faces, the fingers where the transform puts them
    scale, shift = VARIANTS[name]
    s0, s1 = _rows(ref, "plan_paths"), _rows(got, "plan_paths")
    assert len(s0) == len(s1) > 0
    assert [(r["query"], r["path"], r["step"], r["faces"]) for r in s0] == \
        [(r["query"], r["path"], r["step"], r["faces"]) for r in s1]
    x0 = np.array([r["positions"] for r in s0]).reshape(-1, 3)
    x1 = (np.array([r["positions"] for r in s1]).reshape(-1, 3) - shift) / scale
    assert np.abs(x1 - x0).max() < 1e-9 * np.ptp(x0, axis=0).max()
    # the coarse model's facets: the same, up to the transform
    c0, c1 = _rows(ref, "facets"), _rows(got, "facets")
    assert len(c0) == len(c1) > 0
    for a, b in zip(c0, c1):
        assert np.allclose([b["nx"], b["ny"], b["nz"]], [a["nx"], a["ny"], a["nz"]], atol=1e-9)
        assert np.isclose(b["area"] / scale**2, a["area"], rtol=1e-9)
        va = np.reshape(a["vertices"], (-1, 3))
        vb = (np.reshape(b["vertices"], (-1, 3)) - shift) / scale
        assert va.shape == vb.shape and np.abs(va - vb).max() < 1e-9 * np.ptp(va, axis=0).max()
