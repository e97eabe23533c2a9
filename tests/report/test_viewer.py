"""regrasp.report.viewer: the 3D viewer page of an object (scene, payload, library).

The workflow's pages of real runs, the report's links and the headless-browser test of a
real run's page are in tests/test_workflow.py (they share its runs); the browser test of
the hand's planes, on a page made here, is below."""

import json
import re

import numpy as np
import pyarrow as pa
import pytest

from regrasp.pipeline.io import tables
from regrasp.report import viewer
from regrasp.report.viewer import render
from regrasp.report.viewer import scene as scene_module


def payload(text):
    """The JSON the page's script reads."""
    m = re.search(r'<script type="application/json" id="regrasp-data">(.*?)</script>', text,
                  re.S)
    assert m, "no data block"
    return json.loads(m.group(1))


def cube_scene(name="cube"):
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 0.05
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    pts = v[:6] + 0.001
    start = {"fingers": pts[:4], "land": None, "lift": None, "paths": [], "text": "start",
             "depth": 0.1}
    switch = {"fingers": pts[[0, 1, 2, 4]], "land": pts[4], "lift": pts[3], "paths": [],
              "text": "switch", "depth": 0.2}
    slide = {"fingers": pts[[0, 1, 2, 5]], "land": None, "lift": None,
             "paths": [np.stack([pts[4], (pts[4] + pts[5]) / 2, pts[5]])], "text": "slide",
             "depth": 0.3}
    return {"name": name, "notes": [], "contacts": {
        "points": pts, "component": np.array([0, 0, 1, 0, 1, -1]), "sizes": {0: 5, 1: 2}},
        "surfaces": [{"name": "decimated mesh", "kind": "mesh", "vertices": v, "faces": f}],
        "plans": [{"label": "plan 0", "model": "mesh", "steps": [start, switch, slide]}]}


def test_the_payload_holds_every_step_s_finger_positions():
    scene = cube_scene()
    data = payload(viewer.page(scene, library="beside"))
    steps = data["plans"][0]["steps"]
    assert len(steps) == 3
    for got, want in zip(steps, scene["plans"][0]["steps"]):
        assert np.allclose(np.array(got["fingers"]).T, want["fingers"], atol=1e-8)
        for key in ("land", "lift"):
            if want[key] is None:
                assert got[key] == [[], [], []]
            else:
                assert np.allclose(np.array(got[key]).T, [want[key]], atol=1e-8)
    # a slide's path: its samples, then a gap (plotly's None) before the next path
    xs = steps[2]["paths"][0]
    assert len(xs) == 4 and xs[-1] is None
    assert np.allclose(np.array([c[:3] for c in steps[2]["paths"]]).T,
                       scene["plans"][0]["steps"][2]["paths"][0], atol=1e-8)
    # the finger traces the script restyles are the figure's last four
    ix = data["index"]
    assert sorted([ix["paths"], ix["fingers"], ix["land"], ix["lift"]]) == \
        list(range(ix["paths"], ix["paths"] + 4))


def test_a_page_loads_plotly_from_beside_it_or_embeds_it():
    from plotly.offline import get_plotlyjs

    beside = viewer.page(cube_scene(), library="beside")
    srcs = re.findall(r'<script[^>]*src="([^"]*)"', beside)
    assert srcs == [viewer.LIBRARY]
    assert len(beside) < 200_000
    embedded = viewer.page(cube_scene(), library="embed")
    assert re.findall(r'<script[^>]*src="([^"]*)"', embedded) == []
    assert get_plotlyjs()[:2000] in embedded
    with pytest.raises(ValueError, match="library"):
        viewer.page(cube_scene(), library="cdn")


def test_a_hostile_name_cannot_break_out_of_the_page():
    name = "x</script><script>alert(1)</script>&"
    text = viewer.page(cube_scene(name), library="beside")
    assert "<script>alert(1)" not in text
    assert "&lt;/script&gt;" in text
    payload(text)  # the data block still parses


def test_library_is_plotly_s_own(tmp_path):
    from plotly.offline import get_plotlyjs

    path = viewer.write_library(tmp_path)
    assert open(path, encoding="utf-8").read() == get_plotlyjs()
    assert [p.name for p in tmp_path.iterdir()] == [viewer.LIBRARY]  # no temporary left


def test_contacts_take_the_component_with_most_grasps_through_them(tmp_path):
    pts = np.random.default_rng(0).normal(size=(7, 3))
    tables.write_table(tables.contacts_table(pts, pts / np.linalg.norm(pts, axis=1)[:, None]),
                       tmp_path / "contacts.parquet")
    grasps = np.array([[0, 1, 2, 3], [0, 1, 2, 4], [0, 2, 3, 4], [1, 2, 3, 5], [1, 3, 4, 5]])
    comp = np.array([0, 0, 0, 1, 1])
    tables.write_table(pa.table({
        "grasp": pa.array(np.arange(5), pa.int64()),
        "points": tables.list_array(grasps),
        "component": pa.array(comp, pa.int32()), "score": pa.array(np.ones(5)),
        "mu_min": pa.array(np.zeros(5))}, schema=tables.schema("grasps")),
        tmp_path / "grasps.parquet")
    got = scene_module._contacts({"contacts": tmp_path / "contacts.parquet",
                                  "grasps": tmp_path / "grasps.parquet"})
    assert np.allclose(got["points"], pts)
    # contact 1: two grasps of each; the tie goes to the larger component (0, 3 grasps)
    # contact 3: 2 of component 0, 2 of 1 -> 0; contact 5: only component 1; 6: none
    assert got["component"].tolist() == [0, 0, 0, 0, 0, 1, -1]
    assert got["sizes"] == {0: 3, 1: 2}


def test_a_planar_scene_is_seen_from_above():
    ring = [np.array([[0, 0, 0], [0.08, 0, 0]]), np.array([[0.08, 0, 0], [0.08, 0.03, 0]]),
            np.array([[0.08, 0.03, 0], [0, 0, 0]])]
    scene = {"name": "tri", "notes": [], "contacts": None, "plans": [],
             "surfaces": [{"name": "polygon", "kind": "lines", "lines": ring, "coarse": True}]}
    fig, index = render._figure(scene, 7)
    layout = fig["layout"]["scene"]
    assert layout["aspectmode"] == "manual" and layout["aspectratio"]["z"] < 0.1
    assert layout["camera"]["eye"]["z"] > 1 and layout["camera"]["eye"]["x"] == 0
    assert index["coarse"] == [0] and index["mesh"] == [] and index["contacts"] == []
    text = viewer.page(scene, library="beside")
    assert "no plan to show" in text and 'id="plan" disabled' in text


def test_the_hand_s_planes_lie_on_their_planes_and_the_steps_say_their_friction(tmp_path):
    """The keep-out planes and the table are drawn where the plan status puts them (not
    counted in the scene's extent), plan labels give plan_mu and safety, and a step's line
    its grasp's mu_min."""
    v = np.random.default_rng(1).uniform(-1, 1, (50, 3))
    hand = {"keep_out": [[1.0, 0.0, 0.0, 0.5]], "table_up": [0.0, 0.0, 1.0],
            "table_floor": -0.8, "min_separation": 0.0}
    planes = scene_module._hand_planes(hand, v)
    assert [p["name"] for p in planes] == ["keep-out 1", "table"]
    assert np.allclose(planes[0]["vertices"][:, 0], 0.5)
    assert np.allclose(planes[1]["vertices"][:, 2], -0.8)
    scene = cube_scene()
    extent = render._extent(scene)
    scene["surfaces"] += planes
    assert np.allclose(render._extent(scene), extent)
    label = scene_module._label("plan", 3, {"source": "random", "switches": 2, "slides": 1,
                                            "plan_mu": 0.125, "safety": 4.0})
    assert label.endswith("needs friction 0.125 (safety 4.00)")
    grasps = np.array([[0, 1, 2, 3], [0, 1, 2, 4], [1, 2, 3, 5]])
    tables.write_table(pa.table({
        "grasp": pa.array(np.arange(3), pa.int64()), "points": tables.list_array(grasps),
        "component": pa.array(np.zeros(3), pa.int32()), "score": pa.array(np.ones(3)),
        "mu_min": pa.array([0.25, 0.125, 0.375])}, schema=tables.schema("grasps")),
        tmp_path / "grasps.parquet")
    mu = scene_module._grasp_mu({"grasps": tmp_path / "grasps.parquet"},
                                {0: [{"points": [0, 1, 2, 4]}, {"points": [1, 2, 3, 5]}]}, 7)
    assert mu == {(0, 1, 2, 4): 0.125, (1, 2, 3, 5): 0.375}


@pytest.mark.slow
def test_the_hand_s_planes_are_drawn_in_a_headless_browser(tmp_path):
    """A page with a keep-out plane and a table, in Debian's Chromium with the network off:
    no console errors, both planes are traces of the live figure lying on their planes,
    and hiding them changes the canvas where they are drawn."""
    import os
    from pathlib import Path

    chromium = Path(os.environ.get("REGRASP_CHROMIUM", "/usr/bin/chromium"))
    assert chromium.exists(), f"{chromium} is missing: run 'make browser' (apt chromium)"
    from PIL import Image
    from playwright.sync_api import sync_playwright

    scene = cube_scene()
    v = scene["surfaces"][0]["vertices"]
    hand = {"keep_out": [[1.0, 0.0, 0.0, 0.04]], "table_up": [0.0, 0.0, 1.0],
            "table_floor": 0.01, "min_separation": 0.0}
    scene["surfaces"] += scene_module._hand_planes(hand, v)
    page_path = tmp_path / "cube.html"
    page_path.write_text(viewer.page(scene, library="beside"), encoding="utf-8")
    viewer.write_library(tmp_path)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(chromium), args=[
            "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"])
        try:
            context = browser.new_context(offline=True, viewport={"width": 900, "height": 800})
            page = context.new_page()
            errors = []
            page.on("console", lambda m: m.type == "error" and errors.append(m.text))
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(page_path.resolve().as_uri())
            page.wait_for_selector("#viewer .gl-container canvas", timeout=60_000)
            page.wait_for_timeout(1000)
            traces = page.evaluate("() => document.getElementById('viewer').data.map("
                                   "t => [t.name, t.x, t.z])")
            drawn = {name: (np.array(x, float), np.array(z, float)) for name, x, z in traces}
            assert np.allclose(drawn["keep-out 1"][0], 0.04)
            assert np.allclose(drawn["table"][1], 0.01)
            planes = [i for i, t in enumerate(traces) if t[0] in ("keep-out 1", "table")]

            def shot(name):
                path = tmp_path / f"{name}.png"
                page.locator("#viewer").screenshot(path=str(path))
                return np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)

            with_planes = shot("planes")
            page.evaluate(f"() => Plotly.restyle('viewer', {{visible: false}}, {planes})")
            page.wait_for_timeout(1000)
            without = shot("bare")
            assert (np.abs(with_planes - without).sum(axis=2) > 30).mean() > 0.01
            assert errors == [], errors
        finally:
            browser.close()
