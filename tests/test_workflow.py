"""The Snakemake workflow, run for real on tiny datasets in temporary folders.

Most tests read one of the session's shared runs (``tests/conftest.py``): ``plain``, the
small solids and a polygon at 12 contacts, and ``bundled``, the banana with slides. The
fault, executor and bad-input runs are in ``test_faults.py``, ``test_executors.py`` and
``test_corpus.py``.
"""

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from _workflow import (COUNT, FIRST, MEM_MARGIN, MORE, NAMES, OBJECT_RULES, ONE_TUPLE, POLYGON,
                       POLYGON_TABLES, QUERIES, REPO, SNAKEFILE, STAGES, SUBMIT, SUMMARY, TABLES,
                       TIMING_ITEMS, TIMINGS, TYPES, Workspace, _declared, _files, _job_counts,
                       _parquet_files, _tail, _temp_files, write_box)


# --------------------------------------------------------------------------- config (fast)


@pytest.fixture
def box_dataset(tmp_path):
    folder = tmp_path / "data"
    folder.mkdir()
    write_box(folder / "box.obj")
    return folder


# Every schema leaf's bad values are refused in-process (test_settings.py); these two runs
# prove the wiring: a config file's value and a command line's stop the run before any job.


def _refused_before_any_job(ws, proc, key):
    assert proc.returncode != 0
    assert f"bad value for '{key}'" in proc.stderr, _tail(proc)
    assert not ws.results.exists()
    assert "rule load" not in proc.output and "Job stats" not in proc.output


def test_a_bad_dataset_in_the_config_file_stops_before_any_job(tmp_path, box_dataset):
    ws = Workspace(tmp_path, dataset=box_dataset)
    ws.configfile.write_text(yaml.safe_dump({**ws.config,
                                             "dataset": "/nonexistent/regrasp-objects"}))
    _refused_before_any_job(ws, ws.snakemake("--cores", 2), "dataset")


def test_bad_config_on_the_command_line_names_the_key(tmp_path, box_dataset):
    ws = Workspace(tmp_path, dataset=box_dataset)
    proc = ws.snakemake("--cores", 2, "--config", "plans={'queries': -3}")
    _refused_before_any_job(ws, proc, "plans.queries")


def test_lint_is_clean(tmp_path, box_dataset):
    ws = Workspace(tmp_path, dataset=box_dataset)
    proc = ws.snakemake("--lint")
    assert proc.returncode == 0, _tail(proc)
    assert "good condition" in proc.output, _tail(proc)
    assert not ws.results.exists()


def test_dry_run_plans_every_job_of_every_object(tmp_path, shared_dataset):
    ws = Workspace(tmp_path, dataset=shared_dataset)
    proc = ws.snakemake("--dry-run")
    assert proc.returncode == 0, _tail(proc)
    counts = _job_counts(proc.output)
    assert counts == {**{r: len(NAMES) for r in OBJECT_RULES}, "continuous_polygon": 1,
                      "summarise": 1, "overview": 1, "sweep_plot": 1,
                      "viewer": len(NAMES) + 1, "viewer_library": 1, "all": 1}
    assert not ws.results.exists()


def test_every_rule_declares_a_benchmark_log_and_environment():
    text = SNAKEFILE.read_text() + "".join(
        p.read_text() for p in sorted((REPO / "workflow" / "rules").glob("*.smk")))
    # rules at the top level, and inside the `if` of graph.shards
    blocks = re.split(r"^[ \t]*(?=rule |use rule )", text, flags=re.M)[1:]
    rules = {}
    for block in blocks:
        name = re.match(r"(?:use rule \S+ as |rule )(\w+)", block).group(1)
        rules.setdefault(name, block)
    assert {"load", "decimate", "segment", "sample", "graph", "graph_shard", "slides", "plan",
            "continuous", "continuous_polygon", "summarise", "draw", "overview", "viewer",
            "viewer_library"} <= set(rules)
    for name, block in rules.items():
        if name == "all":
            continue
        assert "benchmark:" in block, name
        assert "log:" in block, name
        if not block.startswith("use rule"):  # the others inherit them
            assert "threads:" in block and "**needs(" in block, name


def test_the_discrete_chain_never_waits_for_the_continuous_graph(tmp_path, shared_dataset):
    ws = Workspace(tmp_path, dataset=shared_dataset)
    proc = ws.snakemake("--rulegraph")
    assert proc.returncode == 0, _tail(proc)
    label = dict(re.findall(r"^\s*(\d+)\[label = \"(\w+)\"", proc.stdout, re.M))
    edges = [(label[a], label[b]) for a, b in re.findall(r"^\s*(\d+) -> (\d+)", proc.stdout,
                                                          re.M)]
    assert {"continuous", "graph", "plan", "summarise"} <= set(label.values()), label
    after = {"continuous"}  # every rule downstream of the continuous graph
    while True:
        more = {b for a, b in edges if a in after} - after
        if not more:
            break
        after |= more
    assert "summarise" in after and not after & {"graph", "plan", "sample", "draw"}, after


def test_local_cluster_profile_names_the_submit_script():
    profile = yaml.safe_load((REPO / "profiles" / "local-cluster" / "config.yaml").read_text())
    assert profile["executor"] == "cluster-generic"
    submit = REPO / profile["cluster-generic-submit-cmd"]
    assert submit == SUBMIT and os.access(submit, os.X_OK)


# --------------------------------------------------------------------------- full run


@pytest.mark.slow
def test_full_run_succeeds_and_names_no_rejection(plain):
    assert "4 object(s) processed, 0 rejected" in plain.proc.stderr, _tail(plain.proc)
    assert _job_counts(plain.proc.output) == {
        **{r: len(NAMES) for r in OBJECT_RULES}, "continuous_polygon": 1, "summarise": 1,
        "overview": 1, "sweep_plot": 1, "viewer": len(NAMES) + 1, "viewer_library": 1,
        "all": 1}
    assert _temp_files(plain.results) == []


@pytest.mark.slow
@pytest.mark.parametrize("table", TABLES)
def test_tables_have_the_documented_columns_and_types(plain, table):
    names = NAMES + ((POLYGON,) if table in POLYGON_TABLES else ())
    for name in names:
        path = plain.table(table, name)
        assert path.exists(), path
        schema = pq.read_schema(path)
        assert schema.names[: len(FIRST[table])] == FIRST[table], (name, schema.names)
        for col, typ in TYPES[table].items():
            assert schema.field(col).type == typ, (table, name, col)
        for col in MORE.get(table, ()):
            assert col in schema.names, (table, name, col)
        meta = schema.metadata
        assert b"regrasp.params" in meta and b"regrasp.versions" in meta
        assert json.loads(meta[b"regrasp.versions"])["regrasp"]
        assert len(os.listdir(path.parent)) == 1  # one file per partition
        if (table, name) not in ONE_TUPLE:
            assert pq.read_table(path).num_rows > 0, (table, name)
    # the hive layout reads as one dataset with the object as a column
    import pandas as pd

    df = pd.read_parquet(plain.results / table)
    assert sorted(df["object"].astype(str).unique()) == sorted(
        n for n in names if (table, n) not in ONE_TUPLE)
    if table not in POLYGON_TABLES:  # a 2D object has no discrete chain
        assert not plain.table(table, POLYGON).exists()


@pytest.mark.slow
def test_timings_hold_every_stage_s_items(plain):
    """Each object's graph, slides, plan and continuous jobs record their times, and no
    other table has a time in it."""
    for name in NAMES + (POLYGON,):
        stages = ("continuous",) if name == POLYGON else tuple(TIMING_ITEMS)
        folder = plain.results / "timings" / f"object={name}"
        assert sorted(p.stem for p in folder.glob("*.parquet")) == sorted(stages), name
        for stage in stages:
            t = pq.read_table(folder / f"{stage}.parquet")
            assert {f.name: f.type for f in t.schema} == TIMINGS
            d = t.to_pandas()
            assert (d["stage"] == stage).all() and (d["seconds"] >= 0).all()
            # every item (a query item only when there are queries)
            assert set(d["item"]) | {"query"} == TIMING_ITEMS[stage] | {"query"}, (name, stage)
            assert d["item"].iloc[-1] == "total"
            assert d["seconds"].iloc[-1] >= d["seconds"].iloc[:-1].sum() * 0.999
            # one row per query, by its id
            q = d[d["item"] == "query"]
            table = "facet_queries" if stage == "continuous" else "queries"
            if stage in ("plan", "continuous"):
                ids = pq.read_table(plain.table(table, name)).column("query").to_pylist()
                assert q["id"].tolist() == ids, (name, stage)
    for rel in _parquet_files(plain.results):
        if not rel.startswith("timings" + os.sep):
            names = pq.read_schema(plain.results / rel).names
            assert not [c for c in names if "seconds" in c], rel


@pytest.mark.slow
def test_summary_has_one_row_per_object_matching_the_tables(plain):
    table = pq.read_table(plain.results / "summary.parquet")
    assert set(SUMMARY) <= set(table.schema.names)
    rows = plain.summary()
    assert sorted(rows) == sorted(NAMES + (POLYGON,)) and table.num_rows == len(NAMES) + 1
    for name, r in rows.items():
        # the continuous graph's columns are its facet_stats row
        (fs,) = pq.read_table(plain.table("facet_stats", name)).to_pylist()
        assert r["facet_status"] == "ok" and r["facet_reason"] == ""
        assert fs["facet_coverage_low"] <= fs["facet_coverage"] <= fs["facet_coverage_high"]
        assert fs["facet_missed"] == sum("the sufficient conditions miss it" in q["reason"]
                                         for q in pq.read_table(plain.table("facet_queries",
                                                                            name)).to_pylist())
        for col in ("facet_nodes", "facet_edges", "facet_components", "facet_coverage",
                    "facet_coverage_low", "facet_coverage_high", "facet_missed_share",
                    "facet_false_claims", "facet_found", "facet_unverified", "facet_note",
                    "facet_transfer_share", "coarse_method", "coarse_error"):
            assert r[col] == fs[col], (name, col)
        # the coarse model: within the bound or the nearest candidate; the box is its own
        if name == POLYGON:
            assert fs["coarse_method"] == "polygon" and fs["coarse_error"] == 0.0
        else:
            seg = plain.status(name, "segment")
            tried = [e for _, k, e in seg["coarse_tried"]]
            assert fs["coarse_error"] == seg["coarse_error"]
            assert (fs["coarse_error"] <= 0.05 or not tried
                    or fs["coarse_error"] == min(tried)), name
        if name == "box":
            assert (fs["coarse_method"], fs["coarse_error"]) == ("surface", 0.0)
        fq = pq.read_table(plain.table("facet_queries", name)).to_pylist()
        assert fs["facet_found"] == sum(q["found"] for q in fq)
        # every found plan is checked on the real surface; the box's model is the box
        assert [q["transfers"] is None for q in fq] == [not q["found"] for q in fq]
        assert fs["facet_transfers"] == sum(q["transfers"] is True for q in fq)
        if name in ("box", POLYGON):
            assert all(q["transfers"] for q in fq if q["found"]), name
        if name != POLYGON:  # elements of the surface, cones narrowed by their deviation
            assert fs["facet_method"] == "surface" and 0 <= fs["facet_narrowing_deg"] <= 20
            assert 0 < fs["facet_surface_share"] <= 1
            assert fs["facet_transfers"] >= 0.9 * fs["facet_found"], name
        assert fs["facet_unverified"] == sum(q["verified"] is False for q in fq) == 0
        if name == POLYGON:
            assert r["status"] == "ok" and r["kind"] == "polygon" and r["n_grasps"] is None
            assert r["facets"] == pq.read_table(plain.table("facets", name)).num_rows == 6
            continue
        assert r["status"] == "ok" and r["reason"] == "", r
        stats = pq.read_table(plain.table("stats", name)).to_pylist()
        assert len(stats) == 1
        st = stats[0]
        grasps = pq.read_table(plain.table("grasps", name)).to_pylist()
        queries = pq.read_table(plain.table("queries", name)).to_pylist()
        facets = pq.read_table(plain.table("facets", name))
        contacts = pq.read_table(plain.table("contacts", name))
        assert r["contacts"] == contacts.num_rows == st["n_points"] == COUNT
        assert r["n_grasps"] == st["n_grasps"] == len(grasps)
        assert r["n_edges"] == st["n_edges"]
        assert r["n_components"] == st["n_components"] == len({g["component"] for g in grasps})
        assert st["largest_component"] == max(np.bincount([g["component"] for g in grasps]))
        assert st["n_grasps"] <= st["fc_tests"] <= math.comb(COUNT, 4)
        assert (st["mu"], st["cone_edges"], st["margin"], st["dim"]) == (0.5, 8, 0.01, 3)
        assert st["object_diagonal"] == pytest.approx(r["diagonal"])
        assert r["queries"] == len(queries) >= QUERIES
        assert r["found"] == sum(q["found"] for q in queries)
        assert r["unverified"] == sum(q["verified"] is False for q in queries) == 0
        found = [q["switches"] for q in queries if q["found"]]
        if found:
            assert r["switches_median"] == pytest.approx(float(np.median(found)))
        assert r["facets"] == facets.num_rows
        assert r["diagonal"] == pytest.approx(
            math.hypot(r["extent_x"], r["extent_y"], r["extent_z"]))
        assert r["volume"] > 0 and 4 <= r["faces"] <= r["faces_in"]
        assert r["source"] == str(plain.dataset / {"box": "box.obj", "tet": "tet.off",
                                                   "ball": "ball.xyz"}[name])
    box = rows["box"]
    assert (box["extent_x"], box["extent_y"], box["extent_z"]) == pytest.approx((2.0, 1.2, 0.8))
    assert box["volume"] == pytest.approx(1.92) and box["kind"] == "mesh"
    assert rows["ball"]["kind"] == "cloud"


@pytest.mark.slow
def test_contacts_lie_on_the_surface_with_inward_unit_normals(plain):
    import trimesh

    for name in NAMES:
        c = pq.read_table(plain.table("contacts", name)).to_pandas()
        surface = trimesh.load(plain.results / "objects" / name / "decimated.ply", process=False)
        assert c["point"].tolist() == list(range(COUNT))
        p = c[["x", "y", "z"]].to_numpy()
        n = c[["nx", "ny", "nz"]].to_numpy()
        assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
        assert len(np.unique(p, axis=0)) == COUNT
        face = c["face"].to_numpy()
        assert ((face >= 0) & (face < len(surface.faces))).all()
        # the inward normal of the contact's face, and the contact is on the surface
        assert np.allclose(n, -surface.face_normals[face], atol=1e-9)
        _, dist, _ = trimesh.proximity.closest_point(surface, p)
        assert dist.max() < 1e-6 * surface.scale
        # the objects are convex: inward normals point to the centroid
        centroid = np.asarray(plain.status(name, "load")["centroid"])
        assert (np.einsum("ij,ij->i", n, centroid - p) > 0).all(), name
        parts = plain.status(name, "segment")["parts"]
        assert c["part"].between(0, parts - 1).all()
        n_facets = pq.read_table(plain.table("facets", name)).num_rows
        assert c["facet"].between(-1, n_facets - 1).all()
    box = pq.read_table(plain.table("contacts", "box")).to_pandas()
    p = box[["x", "y", "z"]].to_numpy() / np.array([1.0, 0.6, 0.4])
    assert np.allclose(np.abs(p).max(axis=1), 1.0)  # on the box's sides


def _check_plan_paths(results, name):
    """Every slide sample of an object's plans: FC by HiGHS with its depth, on the mesh,
    each finger on the face it names with that face's inward normal. Returns the count."""
    import trimesh

    from regrasp.grasp import closure, contact
    from regrasp.pipeline.io import tables

    pts = pq.read_table(results / "plan_paths" / f"object={name}" / "part-0.parquet").to_pandas()
    plans = pq.read_table(results / "plans" / f"object={name}" / "part-0.parquet").to_pandas()
    mesh = trimesh.load(results / "objects" / name / "decimated.ply", process=False)
    _, _, center, radius = tables.read_contacts(results / "contacts" / f"object={name}" /
                                                "part-0.parquet")
    used = {(int(q), int(p)) for q, p in plans[plans.action == "slide"][["query", "path"]]
            .to_numpy()}
    assert {(int(q), int(p)) for q, p in pts[["query", "path"]].to_numpy()} == used
    for row in pts.itertuples():
        pos = np.asarray(row.positions).reshape(4, 3)
        nor = np.asarray(row.normals).reshape(4, 3)
        faces = np.asarray(row.faces)
        assert np.allclose(nor, -mesh.face_normals[faces], atol=1e-9)
        tri = mesh.triangles[faces]
        # on the plane of its face, inside it (barycentric)
        off = np.einsum("ij,ij->i", pos - tri[:, 0], mesh.face_normals[faces])
        assert np.abs(off).max() < 1e-9 * mesh.scale
        bary = trimesh.triangles.points_to_barycentric(tri, pos)
        assert bary.min() > -1e-6
        w = contact.primitive_wrenches(pos, nor, mu=0.5, edges=8, margin=0.01, center=center,
                                       radius=radius)
        fc, depth = closure.fc_reference(w.reshape(-1, w.shape[-1]))
        assert fc and depth == pytest.approx(row.depth, rel=1e-6, abs=1e-12), (name, row)
    return len(pts)


@pytest.mark.slow
def test_plan_paths_hold_and_lie_on_the_mesh(plain):
    assert sum(_check_plan_paths(plain.results, name) for name in NAMES) > 0


@pytest.mark.slow
def test_bundled_plan_paths_hold_and_lie_on_the_mesh(bundled):
    assert _check_plan_paths(bundled.results, "011_banana") > 0
    q = pq.read_table(bundled.table("queries", "011_banana")).to_pandas()
    assert q.found.all() and q.verified.all() and (q.slides > 0).all()
    st = pq.read_table(bundled.table("stats", "011_banana")).to_pylist()[0]
    assert st["slides_status"] == "ok" and st["slide1_edges"] > 0


@pytest.mark.slow
def test_bundled_picture_redrawn_without_heavy_imports(bundled, tmp_path):
    """The draw job's work in a fresh process: the same picture, byte for byte, and none
    of pandas, open3d or trimesh imported (0.4-0.9 s each, per job)."""
    r, o = bundled.results, "011_banana"
    out = tmp_path / "banana.png"
    code = f"""
import json, sys
from regrasp.report import figures
r, o = {str(r)!r}, {o!r}
figures.object_figure(o, f"{{r}}/objects/{{o}}/decimated.ply",
                      f"{{r}}/contacts/object={{o}}/part-0.parquet",
                      f"{{r}}/plans/object={{o}}/part-0.parquet",
                      json.load(open(f"{{r}}/objects/{{o}}/plan.json")), {str(out)!r},
                      paths_path=f"{{r}}/plan_paths/object={{o}}/part-0.parquet",
                      coarse_path=f"{{r}}/objects/{{o}}/coarse.ply",
                      segment=json.load(open(f"{{r}}/objects/{{o}}/segment.json")),
                      labels_path=f"{{r}}/objects/{{o}}/labels.npz")
print(sorted(m for m in ("pandas", "open3d", "trimesh") if m in sys.modules))
"""
    got = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert got.strip() == "[]"
    assert out.read_bytes() == (r / "report" / "objects" / f"{o}.png").read_bytes()


@pytest.mark.slow
def test_grasps_are_ascending_distinct_contact_sets(plain):
    for name in NAMES:
        g = pq.read_table(plain.table("grasps", name)).to_pylist()
        assert [r["grasp"] for r in g] == list(range(len(g)))
        points = [tuple(r["points"]) for r in g]
        assert len(set(points)) == len(points)
        for pts in points:
            assert len(pts) == 4 and list(pts) == sorted(set(pts))
            assert 0 <= pts[0] and pts[-1] < COUNT
        assert all(r["score"] > 0 for r in g)  # LP depth of a force-closure grasp


@pytest.mark.slow
def test_plans_are_valid_switch_sequences_of_listed_grasps(plain):
    checked = 0
    for name in NAMES:
        grasps = pq.read_table(plain.table("grasps", name)).to_pylist()
        grasps = {tuple(r["points"]): r for r in grasps}
        queries = pq.read_table(plain.table("queries", name)).to_pylist()
        plans = pq.read_table(plain.table("plans", name)).to_pylist()
        by_query = {}
        for row in plans:
            by_query.setdefault(row["query"], []).append(row)
        assert set(by_query) <= {q["query"] for q in queries}
        assert [q["query"] for q in queries] == list(range(len(queries)))
        for q in queries:
            steps = sorted(by_query.get(q["query"], []), key=lambda r: r["step"])
            start, goal = tuple(q["start"]), tuple(q["goal"])
            if q["source"] == "random":
                assert start in grasps and goal in grasps
            if not q["found"]:
                assert steps == [] and q["reason"] and q["switches"] is None, q
                if q["source"] == "random":  # a single switch graph: only components part them
                    assert grasps[start]["component"] != grasps[goal]["component"], q
                continue
            assert q["reason"] == "" and steps, q
            assert [s["step"] for s in steps] == list(range(len(steps)))
            first = steps[0]
            assert first["action"] == "start" and first["release"] is None
            assert first["place"] is None and tuple(first["points"]) == start
            for prev, cur in zip(steps, steps[1:]):
                before = set(prev["points"])
                if cur["action"] == "switch":
                    assert cur["release"] in before and cur["place"] not in before, cur
                    assert cur["points"] == sorted(before - {cur["release"]} | {cur["place"]})
                    assert cur["slide_from"] is None and cur["path"] is None
                    continue
                assert cur["action"] == "slide", cur
                moved, to = cur["slide_from"], cur["slide_to"]
                assert 1 <= len(moved) == len(to) <= 2 and cur["path"] is not None, cur
                assert set(moved) <= before and not set(to) & before, cur
                assert (cur["release"], cur["place"]) == (moved[0], to[0])
                assert cur["points"] == sorted(before - set(moved) | set(to)), cur
            assert tuple(steps[-1]["points"]) == goal
            kinds = [s["action"] for s in steps[1:]]
            assert q["switches"] == q["lifts"] == kinds.count("switch")
            assert q["slides"] == kinds.count("slide")
            # the margins: the plan needs at least what its ends need (robust plans may
            # spend lifts beyond switch_only for less friction)
            assert q["bound_mu"] <= q["plan_mu"] and q["interior_mu"] <= q["plan_mu"]
            assert q["safety"] == pytest.approx(0.5 / q["plan_mu"])
            comps = set()
            for s in steps:
                g = grasps.get(tuple(s["points"]))
                assert g is not None, (name, s)  # every grasp on the way is FC
                assert s["score"] == pytest.approx(g["score"], rel=1e-12)
                comps.add(g["component"])
            assert len(comps) == 1
            assert q["bottleneck"] == pytest.approx(min(s["score"] for s in steps), rel=1e-12)
            assert q["epsilon"] > 0
            checked += 1
    assert checked >= 6  # most queries are answered


def _exact_fc(points, normals):
    """The exact (HiGHS) verdict on a grasp given as world positions and inward normals."""
    from regrasp.grasp import closure, contact

    w = contact.primitive_wrenches(points, normals, mu=0.5, edges=8, margin=0.01,
                                   center=points.mean(axis=0), radius=1.0)
    return closure.fc_reference(w.reshape(-1, w.shape[-1]))[0]


@pytest.mark.slow
def test_facet_plans_hold_under_the_exact_test_at_every_step(plain):
    """Every facet plan step re-checked: positions on their facets, FC by HiGHS, a switch
    keeps all fingers but one, a slide stays FC along its segment (dense samples)."""
    checked = slides = switches = 0
    for name in NAMES + (POLYGON,):
        facets = pq.read_table(plain.table("facets", name)).to_pylist()
        dim = 2 if name == POLYGON else 3
        normal = {f["facet"]: np.array([f["nx"], f["ny"], f["nz"]]) for f in facets}
        corners = {f["facet"]: np.array(f["vertices"]).reshape(-1, 3) for f in facets}
        queries = pq.read_table(plain.table("facet_queries", name)).to_pylist()
        plans = pq.read_table(plain.table("facet_plans", name)).to_pylist()
        by_query = {}
        for row in plans:
            by_query.setdefault(row["query"], []).append(row)

        def grasp(step):
            x = np.array(step["positions"]).reshape(-1, 3)
            n = np.array([normal[f] for f in step["facets"]])
            for p, f in zip(x, step["facets"]):  # on the facet's plane
                assert abs((p - corners[f][0]) @ normal[f]) < 1e-9 * max(1.0, np.abs(p).max())
            return x[:, :dim], n[:, :dim]

        for q in queries:
            steps = sorted(by_query.get(q["query"], []), key=lambda r: r["step"])
            if not q["found"]:
                assert not q["verified"], q
                continue
            assert q["verified"] and steps and steps[0]["action"] == "start", q
            assert q["switches"] == sum(s["action"] == "switch" for s in steps)
            assert q["slides"] == sum(s["action"] == "slide" for s in steps)
            for prev, cur in zip(steps, steps[1:]):
                x0, n0 = grasp(prev)
                x1, n1 = grasp(cur)
                assert _exact_fc(x1, n1), (name, cur)
                if cur["action"] == "switch":
                    switches += 1
                    kept = [i for i, f in enumerate(prev["facets"]) if f != cur["release"]]
                    assert len(kept) == len(prev["facets"]) - 1 and cur["place"] in cur["facets"]
                    for i in kept:  # the other fingers stay where they are
                        j = cur["facets"].index(prev["facets"][i])
                        assert np.allclose(x0[i], x1[j], atol=1e-12), (name, cur)
                    # the k + 1 finger grasp between lifting and placing is FC too
                    placed = cur["facets"].index(cur["place"])
                    assert _exact_fc(np.vstack([x0, x1[placed]]), np.vstack([n0, n1[placed]]))
                else:
                    assert cur["action"] == "slide" and prev["facets"] == cur["facets"], cur
                    slides += 1
                    for t in np.linspace(0.0, 1.0, 21)[1:-1]:  # straight in each facet
                        assert _exact_fc((1 - t) * x0 + t * x1, n0), (name, cur, t)
            checked += 1
    assert checked >= 8 and slides >= 4 and switches >= 2, (checked, slides, switches)


@pytest.mark.slow
def test_user_query_file_beside_an_object_is_answered(plain):
    assert plain.status("box")["user_query_error"] == ""
    queries = pq.read_table(plain.table("queries", "box")).to_pylist()
    assert [q["source"] for q in queries] == ["random"] * QUERIES + ["user:0"]
    mine = queries[-1]
    assert len(set(mine["start"])) == 4 and mine["start"] == sorted(mine["start"])
    assert len(set(mine["goal"])) == 4 and mine["goal"] == sorted(mine["goal"])
    assert 0 <= mine["start_snap"] < 1.2 and 0 <= mine["goal_snap"] < 1.2
    assert mine["found"] or mine["reason"]
    for name in ("ball", "tet"):
        assert {q["source"] for q in pq.read_table(plain.table("queries", name)).to_pylist()} \
            == {"random"}


@pytest.mark.slow
def test_facets_are_planar_convex_pieces_covering_the_surface(plain):
    """The facets (continuous.elements: surface) are planar convex patches of the decimated
    mesh: their faces partition it, every face is within the facet's recorded angle, and
    every corner within the recorded distance of its faces' plane."""
    import trimesh

    for name in NAMES:
        rows = pq.read_table(plain.table("facets", name)).to_pylist()
        assert plain.status(name, "segment")["facet_method"] == "surface"
        surface = trimesh.load(plain.results / "objects" / name / "decimated.ply",
                               process=False)
        assert [r["facet"] for r in rows] == list(range(len(rows)))
        faces = np.concatenate([r["faces"] for r in rows])
        assert np.array_equal(np.sort(faces), np.arange(len(surface.faces)))  # a partition
        assert sum(r["area"] for r in rows) == pytest.approx(surface.area, rel=1e-5)
        fn = np.asarray(surface.face_normals)
        for r in rows:
            n = np.array([r["nx"], r["ny"], r["nz"]])
            assert np.linalg.norm(n) == pytest.approx(1.0) and r["area"] > 0
            corners = np.array(r["vertices"]).reshape(-1, 3)
            assert len(r["vertices"]) % 3 == 0 and len(corners) >= 3
            offsets = (corners - corners[0]) @ n
            assert np.abs(offsets).max() < 1e-6 * surface.scale  # planar
            ang = np.degrees(np.arccos(np.clip(fn[r["faces"]] @ -n, -1, 1)))
            assert ang.max() <= r["max_angle_deg"] + 1e-3  # (the mesh is stored in float32)
            verts = np.asarray(surface.vertices)[np.unique(surface.faces[r["faces"]])]
            height = np.abs((verts - corners[0]) @ n).max()
            assert height <= r["max_distance"] + 1e-6 * surface.scale
    assert len(pq.read_table(plain.table("facets", "box"))) == 6
    assert len(pq.read_table(plain.table("facets", "tet"))) == 4


@pytest.mark.slow
def test_side_outputs_logs_benchmarks_and_pictures(plain):
    r = plain.results
    for name in NAMES:
        for stage in STAGES + ("draw",):
            if stage != "draw":
                assert (r / "objects" / name / f"{stage}.json").exists()
            assert (r / "logs" / stage / f"{name}.log").exists()
            bench = r / "benchmarks" / stage / f"{name}.tsv"
            assert bench.read_text().startswith("s\t"), bench
        for art in ("loaded.ply", "decimated.ply", "parts.ply", "labels.npz"):
            assert (r / "objects" / name / art).stat().st_size > 0
        png = r / "report" / "objects" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
    for png in ("overview.png", "sweep.png"):
        assert (r / "report" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # every rule has a benchmark (a 2D object's continuous job too)
    for bench in (r / "benchmarks" / "continuous" / f"{POLYGON}.tsv",
                  r / "benchmarks" / "summarise.tsv", r / "benchmarks" / "overview.tsv",
                  r / "benchmarks" / "sweep_plot.tsv"):
        assert bench.read_text().startswith("s\t"), bench


@pytest.mark.slow
@pytest.mark.parametrize("run", ["plain", "bundled"])
def test_every_job_peaks_under_its_declared_memory(run, request):
    """The scheduler can trust the rules: each job's measured max_rss (its benchmark file)
    is at most 90 % of the mem_mb it declared, on the synthetic solids and polygon and on
    the bundled banana with slides; every rule of the run declares threads, memory and
    time, and the slides' and plans' memory grows with the object's grasps."""
    ws = request.getfixturevalue(run)
    jobs = _declared(ws.proc.output)
    assert len(jobs) >= 8
    seen, over = set(), []
    for bench, (rule, threads, mem, minutes) in jobs.items():
        path = ws.root / bench
        row = path.read_text().splitlines()[1].split("\t")
        rss = float(row[2])
        if rss > MEM_MARGIN * mem:
            over.append((bench, rss, mem))
        assert minutes >= 1 and threads >= 1
        assert float(row[0]) <= 60 * minutes, (bench, row[0], minutes)
        seen.add(rule)
        if rule in ("slides", "plan"):
            from regrasp.pipeline import jobs as resources

            name = Path(bench).stem
            k = pq.ParquetFile(ws.table("grasps", name)).metadata.num_rows
            assert k > 0 and mem == resources.mem_mb(rule, grasps=k), (bench, k, mem)
    assert not over, over  # every job over its declaration at once
    want = {"load", "decimate", "segment", "sample", "graph", "slides", "plan", "draw"}
    if run == "plain":
        want |= {"continuous", "continuous_polygon", "summarise", "overview"}
    assert want <= seen, want - seen


@pytest.mark.slow
def test_report_embeds_every_figure_and_links_every_viewer(plain):
    """``snakemake --report``: every figure the rules mark for the report is in it, as the
    bytes of the file the run wrote, with its caption; the captions link every object's
    3D viewer where the run wrote it."""
    import base64

    report = plain.root / "report.html"
    proc = plain.snakemake("--report", report)
    assert proc.returncode == 0, _tail(proc)
    text = report.read_text(errors="replace")
    m = re.search(r"var results = (\{.*?\});\s*</script>", text, re.S)
    assert m, "no results in the report"
    results = json.loads(m.group(1))
    figures = {Path(p).relative_to(plain.results).as_posix(): r for p, r in results.items()}
    assert sorted(figures) == sorted(["report/overview.png", "report/sweep.png"] +
                                     [f"report/objects/{n}.png" for n in NAMES])
    for rel, r in figures.items():
        head, data = r["data_uri"].split(";base64,", 1)
        assert head.startswith("data:image/png") and r["caption"], rel
        assert base64.b64decode(data) == (plain.results / rel).read_bytes(), rel
    for name in NAMES + (POLYGON,):
        uri = (plain.results / "report" / "objects" / f"{name}.html").resolve().as_uri()
        assert uri in text, name


@pytest.mark.slow
def test_rerun_does_nothing(plain):
    before = _files(plain.results)
    dry = plain.snakemake("--dry-run")
    assert dry.returncode == 0, _tail(dry)
    assert "Nothing to be done" in dry.output, _tail(dry)
    assert _job_counts(dry.output) == {}
    again = plain.run()
    assert "Nothing to be done" in again.output
    assert _files(plain.results) == before  # not a single file rewritten


# --------------------------------------------------------------------------- 3D viewer


def _payload(page):
    m = re.search(r'<script type="application/json" id="regrasp-data">(.*?)</script>',
                  Path(page).read_text(encoding="utf-8"), re.S)
    assert m, page
    return json.loads(m.group(1))


def _xyz(cols):
    """(k, 3) positions from a trace's x, y, z lists."""
    return np.array(cols, dtype=float).T.reshape(-1, 3)


def _page_tolerance(results, name):
    """How far a page's coordinates may be from the tables': it keeps
    ``viewer.render.DIGITS`` significant digits of the scene's largest coordinate (the
    surfaces, contacts and plans), not of each coordinate."""
    import trimesh

    from regrasp.report.viewer import render

    obj = results / "objects" / name
    coords = [np.asarray(trimesh.load(obj / f, process=False).vertices).ravel()
              for f in ("decimated.ply", "coarse.ply") if (obj / f).exists()]
    for table, cols in (("contacts", ("x", "y", "z")), ("facets", ("vertices",)),
                        ("facet_plans", ("positions",))):
        path = results / table / f"object={name}" / "part-0.parquet"
        if path.exists():
            t = pq.read_table(path).to_pydict()
            coords += [np.asarray(np.concatenate([np.ravel(v) for v in t[c]]) if t[c] else [],
                                  dtype=float) for c in cols]
    size = max(float(np.abs(c).max()) for c in coords if len(c))
    return 10.0 ** -(render.DIGITS - math.ceil(math.log10(size)))


def _landed(results, name, facets, pos):
    """Finger positions on facets moved to the closest point of their facets' own faces of
    the decimated mesh (continuous.transfer.to_surface, as the transfer check does)."""
    import trimesh

    from regrasp.continuous import transfer

    m = trimesh.load(results / "objects" / name / "decimated.ply", process=False)
    faces = [np.asarray(f) for f in
             pq.read_table(results / "facets" / f"object={name}" / "part-0.parquet")
             .column("faces").to_pylist()]
    return transfer.to_surface(m.vertices, m.faces, pos, on=(np.asarray(facets), faces))[0]


def _check_viewer(results, name):
    """A viewer page against its object's tables: every discrete plan's fingers at every
    step are the contacts of the plan's grasp, a switch's landing and lifting fingers are
    its placed and released contacts, a slide's paths run from the fingers it moves to the
    contacts they reach; every facet plan's fingers are its witness grasps, on a polygon
    as they are, on a solid where they land on the mesh (its facets of the surface).
    Returns the plans checked."""
    data = _payload(results / "report" / "objects" / f"{name}.html")
    plans = {"mesh": [p for p in data["plans"] if p["model"] == "mesh"],
             "coarse": [p for p in data["plans"] if p["model"] in ("coarse", "facets")]}
    table = results / "plans" / f"object={name}" / "part-0.parquet"
    if table.exists():
        ct = pq.read_table(results / "contacts" / f"object={name}" / "part-0.parquet")
        pts = ct.select(["x", "y", "z"]).to_pandas().to_numpy()
        rows = pq.read_table(table).to_pandas()
        size = np.abs(pts).max()
        assert len(plans["mesh"]) == rows["query"].nunique()
        for plan, (q, steps) in zip(plans["mesh"], rows.groupby("query", sort=True)):
            steps = steps.sort_values("step").to_dict("records")
            assert len(plan["steps"]) == len(steps) and f"plan {q}" in plan["label"]
            for got, want in zip(plan["steps"], steps):
                held = np.asarray(want["points"], dtype=int)
                assert np.allclose(_xyz(got["fingers"]), pts[held], atol=1e-6 * size)
                if want["action"] == "switch":
                    assert np.allclose(_xyz(got["land"]), pts[[int(want["place"])]],
                                       atol=1e-6 * size)
                    assert np.allclose(_xyz(got["lift"]), pts[[int(want["release"])]],
                                       atol=1e-6 * size)
                else:
                    assert got["land"] == got["lift"] == [[], [], []]
                if want["action"] == "slide":
                    x, y, z = got["paths"]
                    cuts = [i for i, v in enumerate(x) if v is None]
                    assert len(cuts) == len(want["slide_from"])
                    start = 0
                    for cut, a, b in zip(cuts, want["slide_from"], want["slide_to"]):
                        path = np.array([x[start:cut], y[start:cut], z[start:cut]]).T
                        assert len(path) >= 2
                        assert np.allclose(path[0], pts[int(a)], atol=1e-6 * size)
                        assert np.allclose(path[-1], pts[int(b)], atol=1e-6 * size)
                        start = cut + 1
                else:
                    assert got["paths"] == [[], [], []]
    table = results / "facet_plans" / f"object={name}" / "part-0.parquet"
    rows = pq.read_table(table).to_pandas()
    assert len(plans["coarse"]) == rows["query"].nunique()
    tol = _page_tolerance(results, name)
    mesh = results / "objects" / name / "decimated.ply"
    for plan, (q, steps) in zip(plans["coarse"], rows.groupby("query", sort=True)):
        steps = steps.sort_values("step").to_dict("records")
        assert len(plan["steps"]) == len(steps)
        assert plan["model"] == ("facets" if mesh.exists() else "coarse"), plan["label"]
        for got, want in zip(plan["steps"], steps):
            pos = np.asarray(want["positions"], dtype=float).reshape(len(want["facets"]), -1)
            pos = np.column_stack([pos, np.zeros((len(pos), 3 - pos.shape[1]))])
            if plan["model"] == "facets":  # landed as the transfer check lands them
                pos = _landed(results, name, want["facets"], pos)
            assert np.allclose(_xyz(got["fingers"]), pos, atol=tol)
            assert (got["land"] != [[], [], []]) == (want["action"] == "switch")
    return len(data["plans"])


@pytest.mark.slow
def test_viewer_pages_show_the_tables_plans(plain):
    r = plain.results / "report" / "objects"
    from plotly.offline import get_plotlyjs

    assert (r / "plotly.min.js").read_text(encoding="utf-8") == get_plotlyjs()
    assert sorted(p.name for p in r.glob("*.js")) == ["plotly.min.js"]  # one copy
    checked = 0
    for name in NAMES + (POLYGON,):
        page = (r / f"{name}.html").read_text(encoding="utf-8")
        # no network: the one script loaded from a file is the copy beside the page
        assert re.findall(r'<script[^>]*src="([^"]*)"', page) == ["plotly.min.js"], name
        assert "http://" not in page.split("<script")[0] and "cdn." not in page
        checked += _check_viewer(plain.results, name)
    assert checked > 0


@pytest.mark.slow
def test_bundled_viewer_shows_slides_and_switches(bundled):
    assert _check_viewer(bundled.results, "011_banana") > 0
    data = _payload(bundled.results / "report" / "objects" / "011_banana.html")
    kinds = {re.split("[:;]", s["text"])[0] for p in data["plans"] for s in p["steps"]}
    assert {"slide", "start grasp"} <= kinds


@pytest.mark.slow
def test_regrasp_show_writes_a_self_contained_viewer(bundled, tmp_path):
    regrasp = Path(sys.executable).with_name("regrasp")
    out = tmp_path / "banana.html"
    proc = subprocess.run([str(regrasp), "show", str(bundled.results), "011_banana", "--out",
                           str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    page = out.read_text(encoding="utf-8")
    assert re.findall(r'<script[^>]*src="([^"]*)"', page) == []  # plotly is embedded
    assert _payload(out) == _payload(bundled.results / "report" / "objects" /
                                     "011_banana.html")
    # without --out it writes a page and hands it to the browser ($BROWSER here)
    env = dict(os.environ, BROWSER=f"{shutil.which('true')} %s")
    proc = subprocess.run([str(regrasp), "show", str(bundled.results), "011_banana"],
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0 and Path(proc.stdout.strip()).exists(), proc.stderr
    bad = subprocess.run([str(regrasp), "show", str(bundled.results), "nosuch"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "no object 'nosuch'" in bad.stderr
    assert "011_banana" in bad.stderr


CHROMIUM = Path(os.environ.get("REGRASP_CHROMIUM", "/usr/bin/chromium"))


@pytest.mark.slow
def test_bundled_viewer_in_a_headless_browser(bundled, tmp_path):
    """The page in a real browser (Debian's Chromium, headless), with the network off:
    no console errors, no request leaves the disk, the scene's canvas draws the object,
    and the step slider moves the fingers to each step's positions."""
    assert CHROMIUM.exists(), f"{CHROMIUM} is missing: run 'make browser' (apt chromium)"
    from PIL import Image
    from playwright.sync_api import sync_playwright

    page_path = bundled.results / "report" / "objects" / "011_banana.html"
    data = _payload(page_path)
    plan = next(k for k, p in enumerate(data["plans"])
                if p["model"] == "mesh" and len(p["steps"]) >= 3)
    ix = data["index"]
    trace = f"document.getElementById('viewer').data[{ix['fingers']}]"
    fingers = f"() => {trace}"
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=[
            "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"])
        try:
            context = browser.new_context(offline=True, viewport={"width": 1100, "height": 900})
            leaving = []

            def route(r):
                if r.request.url.startswith("file://"):
                    r.continue_()
                else:
                    leaving.append(r.request.url)
                    r.abort()
            context.route("**/*", route)
            page = context.new_page()
            errors = []
            page.on("console", lambda m: m.type == "error" and errors.append(m.text))
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("requestfailed", lambda r: errors.append(f"failed: {r.url}"))
            page.goto(page_path.resolve().as_uri())
            page.wait_for_selector("#viewer .gl-container canvas", timeout=60_000)
            page.wait_for_function(f"() => {trace}.x.length > 0", timeout=60_000)
            page.wait_for_timeout(1000)

            def shot(name):
                path = tmp_path / f"{name}.png"
                page.locator("#viewer").screenshot(path=str(path))
                return np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)

            drawn = shot("drawn")
            # the canvas is not blank: hiding the object's surfaces and contacts changes
            # a good part of it
            hide = ix["mesh"] + ix["contacts"]
            page.evaluate(f"() => Plotly.restyle('viewer', {{visible: false}}, {hide})")
            page.wait_for_timeout(1000)
            bare = shot("bare")
            changed = (np.abs(drawn - bare).sum(axis=2) > 30).mean()
            assert changed > 0.02, changed
            assert len(np.unique(drawn.reshape(-1, 3), axis=0)) > 200
            page.evaluate(f"() => Plotly.restyle('viewer', {{visible: true}}, {hide})")
            # the slider moves the fingers through the plan
            page.locator("#plan").select_option(str(plan))
            steps = data["plans"][plan]["steps"]
            seen = []
            for k in range(len(steps)):
                page.locator("#step").fill(str(k))
                got = page.evaluate(fingers)
                assert np.allclose(_xyz([got["x"], got["y"], got["z"]]),
                                   _xyz(steps[k]["fingers"])), k
                assert page.locator("#caption").text_content() == steps[k]["text"]
                seen.append(_xyz([got["x"], got["y"], got["z"]]))
            assert any(not np.allclose(a, b) for a, b in zip(seen, seen[1:]))
            # a facet plan (facets of the surface) shows the mesh, not the coarse model
            facet = next(k for k, p in enumerate(data["plans"]) if p["model"] == "facets")
            page.locator("#plan").select_option(str(facet))
            vis = page.evaluate("() => document.getElementById('viewer').data.map("
                                "t => t.visible === undefined ? true : t.visible)")
            assert all(vis[i] is False for i in ix["coarse"])
            assert all(vis[i] is True for i in ix["mesh"] + ix["contacts"])
            got = page.evaluate(fingers)
            assert np.allclose(_xyz([got["x"], got["y"], got["z"]]),
                               _xyz(data["plans"][facet]["steps"][0]["fingers"]))
            assert errors == [] and leaving == [], (errors, leaving)
        finally:
            browser.close()

