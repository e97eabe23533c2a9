"""The per-object stages of the workflow (regrasp.pipeline.stages), in-process and fast.

Every stage on a box, failures inside a stage (a rejection with a one-line
reason and valid empty outputs), the summary, the facets table and the
continuous stage. The real Snakemake runs are in test_workflow.py.
"""

import json
import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from _helpers import column_types, no_temp_files, read_status, write_queries
from regrasp.pipeline.io import artifacts as files, tables
from regrasp.geometry import shapes
from regrasp.geometry import mesh as meshmod
from regrasp.pipeline import status as statusmod
from regrasp.pipeline.stages import continuous as s_continuous
from regrasp.pipeline.stages import decimate as s_decimate
from regrasp.pipeline.stages import graph as s_graph
from regrasp.pipeline.stages import load as s_load
from regrasp.pipeline.stages import plan as s_plan
from regrasp.pipeline.stages import sample as s_sample
from regrasp.pipeline.stages import segment as s_segment
from regrasp.pipeline.stages import summarise as s_summarise

SEGMENT = dict(threshold=0.1, max_parts=8, resolution=100, preprocess_resolution=10,
               mcts_iterations=60,
               facet_angle_deg=1.0, facet_min_area=0.0, facet_faces=24, coarse_error=0.05,
               max_facets=40, seed=0)
FRICTION = dict(mu=0.5, cone_edges=8, margin=0.01, sweep=[0.1, 0.2, 0.3, 0.4])
PLANS = dict(queries=4, objective="switches", extra_switches=0)
HAND = dict(spare_finger=True)


def run_plan(*args, **kw):
    """The plan stage without slides (its plan_paths beside its status)."""
    kw.setdefault("hand_cfg", HAND)
    kw.setdefault("out_paths", str(args[9]) + ".paths.parquet")
    s_plan.run(*args, **kw)
BOX_EXTENTS = (2.0, 1.2, 0.8)


# --------------------------------------------------------------------------- summary


SUMMARY_DOCUMENTED = ["object", "status", "reason", "extent_x", "extent_y", "extent_z",
                      "diagonal", "volume", "faces", "parts", "facets", "contacts", "n_grasps",
                      "n_edges", "n_components", "queries", "found", "switches_median"]


def _ok_status():
    return {"status": "ok", "reason": "", "source": "data/box.obj", "kind": "mesh",
            "surface": "input", "faces_in": 12, "faces": 12, "extents": [2.0, 1.2, 0.8],
            "diagonal": 2.4657, "volume": 1.92, "parts": 1, "facets": 6, "contacts": 12,
            "n_grasps": 198, "n_edges": 1815, "n_components": 1, "queries": 4, "found": 3,
            "switches_median": 2.5, "seconds": 0.1, "notes": []}


def test_summarise_rows_for_ok_rejected_and_problem_objects(tmp_path):
    files.write_json(tmp_path / "box.json", _ok_status())
    # rejected at load: later stages pass on the load status
    files.write_json(tmp_path / "empty.json", statusmod.rejected(
        "data/empty.obj: empty file", source="data/empty.obj"))
    # rejected at graph: the geometry columns are known, the graph ones are not
    late = {k: v for k, v in _ok_status().items()
            if k not in ("n_grasps", "n_edges", "n_components", "queries", "found",
                         "switches_median")}
    late.update(status="rejected", reason="graph failed: MemoryError: too big")
    files.write_json(tmp_path / "late.json", late)
    problems = {"dup": "2 files share the name 'dup': dup.obj, dup.stl"}
    # the continuous graphs: the box's built, the others rejected
    files.write_json(tmp_path / "box.c.json", dict(_ok_status(), facet_nodes=40,
                                                    facet_coverage=0.25, facet_found=9,
                                                    facet_unverified=1, facet_note=""))
    files.write_json(tmp_path / "empty.c.json", statusmod.rejected(
        "data/empty.obj: empty file", source="data/empty.obj"))
    files.write_json(tmp_path / "late.c.json", statusmod.rejected("continuous failed: boom"))
    out = tmp_path / "out" / "summary.parquet"
    names = ("box", "empty", "late")
    discrete = {name: str(tmp_path / f"{name}.json") for name in names}
    cont = {name: str(tmp_path / f"{name}.c.json") for name in names}
    bad = s_summarise.run(discrete, cont, problems, str(out), config={"seed": 0})
    assert bad == [("dup", problems["dup"]), ("empty", "data/empty.obj: empty file"),
                   ("late", "graph failed: MemoryError: too big")]
    table = pq.read_table(out)
    assert table.schema.remove_metadata() == tables.schema("summary")
    assert set(SUMMARY_DOCUMENTED) <= set(table.schema.names)
    rows = {r["object"]: r for r in table.to_pylist()}
    assert list(rows) == ["box", "dup", "empty", "late"]  # one row per object, sorted
    box = rows["box"]
    assert box["status"] == "ok" and box["reason"] == ""
    assert (box["extent_x"], box["extent_y"], box["extent_z"]) == BOX_EXTENTS
    assert (box["n_grasps"], box["n_edges"], box["found"], box["switches_median"]) == \
        (198, 1815, 3, 2.5)
    for name in ("dup", "empty"):
        r = rows[name]
        assert r["status"] == "rejected" and r["reason"]
        for col in ("extent_x", "volume", "faces", "contacts", "n_grasps", "found"):
            assert r[col] is None, (name, col)
    assert rows["empty"]["source"] == "data/empty.obj"
    assert rows["late"]["volume"] == 1.92 and rows["late"]["n_grasps"] is None
    # the continuous graph's columns come from its own status
    assert (box["facet_status"], box["facet_nodes"], box["facet_coverage"]) == ("ok", 40, 0.25)
    assert (box["facet_found"], box["facet_unverified"]) == (9, 1)
    assert rows["late"]["facet_status"] == "rejected"
    assert rows["late"]["facet_reason"] == "continuous failed: boom"
    assert rows["late"]["facet_nodes"] is None and rows["dup"]["facet_status"] is None
    meta = pq.read_schema(out).metadata
    assert json.loads(meta[b"regrasp.params"]) == {"seed": 0}
    assert b"regrasp.versions" in meta
    no_temp_files(tmp_path)


def test_summarise_of_nothing_is_an_empty_valid_table(tmp_path):
    out = tmp_path / "summary.parquet"
    assert s_summarise.run({}, {}, {}, str(out)) == []
    table = pq.read_table(out)
    assert table.num_rows == 0
    assert table.schema.remove_metadata() == tables.schema("summary")


def test_summarise_a_polygon_row_is_its_continuous_status(tmp_path):
    files.write_json(tmp_path / "L.json", {"status": "ok", "reason": "", "kind": "polygon",
                                           "extents": [2.0, 2.0, 0.0], "facet_nodes": 14})
    out = tmp_path / "summary.parquet"
    assert s_summarise.run({}, {"L": str(tmp_path / "L.json")}, {}, str(out)) == []
    (row,) = pq.read_table(out).to_pylist()
    assert (row["object"], row["status"], row["kind"], row["facet_status"]) == \
        ("L", "ok", "polygon", "ok")
    assert row["facet_nodes"] == 14 and row["n_grasps"] is None



# --------------------------------------------------------------------------- facets


FACETS_TYPES = {"facet": pa.int32(), "nx": pa.float64(), "ny": pa.float64(), "nz": pa.float64(),
                "area": pa.float64(), "vertices": pa.list_(pa.float64()),
                "max_angle_deg": pa.float64(), "max_distance": pa.float64(),
                "faces": pa.list_(pa.int32())}


def _facets_table(facets, mesh=None):
    bounds = None if mesh is None else meshmod.facet_bounds(mesh, facets)
    return tables.facets_table(facets.normals, facets.areas, facets.polygons, bounds)


def test_facets_table_empty():
    for empty in (tables.facets_table(np.zeros((0, 3)), [], []),
                  _facets_table(meshmod.planar_facets(shapes.mesh("sphere"), min_area_frac=0.5))):
        table = empty
        assert table.num_rows == 0
        assert {f.name: f.type for f in table.schema} == FACETS_TYPES


def test_facets_table_of_a_box():
    box = shapes.mesh("box")
    facets = meshmod.planar_facets(box)
    table = _facets_table(facets, box)
    # the box is its own coarse model: every face under its own side, no departure
    assert sorted(f for r in table.to_pylist() for f in r["faces"]) == list(range(12))
    assert max(r["max_angle_deg"] + r["max_distance"] for r in table.to_pylist()) < 1e-9
    assert {f.name: f.type for f in table.schema} == FACETS_TYPES
    assert table.schema.names == list(FACETS_TYPES)
    assert table.num_rows == 6
    rows = table.to_pylist()
    assert [r["facet"] for r in rows] == list(range(6))
    normals = np.array([[r["nx"], r["ny"], r["nz"]] for r in rows])
    # inward axis normals, one per side
    assert np.allclose(np.abs(normals).sum(axis=1), 1.0)
    assert sorted(map(tuple, np.round(normals).astype(int))) == sorted(
        [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)])
    assert sum(r["area"] for r in rows) == pytest.approx(box.area)
    for r, n in zip(rows, normals):
        corners = np.array(r["vertices"]).reshape(-1, 3)
        assert len(r["vertices"]) % 3 == 0 and len(corners) == 4
        # a box side: its corners are on the face the (inward) normal points away from
        axis = int(np.argmax(np.abs(n)))
        assert np.allclose(corners[:, axis], -np.sign(n[axis]) * BOX_EXTENTS[axis] / 2)



# --------------------------------------------------------------------------- stages


@pytest.fixture(scope="module")
def box_stages(tmp_path_factory):
    """Every stage, in-process, on a box: the paths of their outputs."""
    d = tmp_path_factory.mktemp("stages")
    src = str(d / "box.obj")
    shapes.mesh("box").export(src)
    p = {name: str(d / name) for name in (
        "loaded.ply", "load.json", "decimated.ply", "decimate.json", "parts.ply", "labels.npz",
        "facets.parquet", "coarse.ply", "segment.json", "contacts.parquet", "sample.json",
        "grasps.parquet",
        "stats.parquet", "graph.json", "queries.parquet", "plans.parquet", "plan.json")}
    s_load.run(src, p["loaded.ply"], p["load.json"])
    s_decimate.run(p["loaded.ply"], p["load.json"], 200, p["decimated.ply"],
                   p["decimate.json"])
    s_segment.run(p["decimated.ply"], p["decimate.json"], SEGMENT, p["parts.ply"],
                  p["labels.npz"], p["facets.parquet"], p["coarse.ply"], p["segment.json"])
    s_sample.run(p["decimated.ply"], p["labels.npz"], p["segment.json"], 10, 0,
                 p["contacts.parquet"], p["sample.json"], friction=FRICTION)
    s_graph.run(p["contacts.parquet"], p["sample.json"], FRICTION, p["grasps.parquet"],
                p["stats.parquet"], p["graph.json"])
    run_plan(p["contacts.parquet"], p["grasps.parquet"], p["stats.parquet"],
               p["graph.json"], PLANS, 0, None, p["queries.parquet"],
               p["plans.parquet"], p["plan.json"])
    p["dir"] = str(d)
    return p


def test_stages_on_a_box(box_stages):
    p = box_stages
    for stage in ("load", "decimate", "segment", "sample", "graph", "plan"):
        st = read_status(p[f"{stage}.json"])
        assert st["status"] == "ok", (stage, st)
    st = read_status(p["plan.json"])
    assert st["contacts"] == 10 and st["facets"] == 6 and st["queries"] == 4
    # the sampled share of FC subsets, from which the graph job declares its memory
    share, samples = st["fc_share"], st["fc_share_samples"]
    assert samples == 400 and 0 < share < 1
    exact = st["n_grasps"] / 210  # C(10, 4)
    assert abs(share - exact) <= 4 * (exact * (1 - exact) / samples) ** 0.5
    assert st["n_grasps"] == pq.read_table(p["grasps.parquet"]).num_rows > 0
    assert st["user_query_error"] == ""
    assert pq.read_table(p["contacts.parquet"]).num_rows == 10
    no_temp_files(p["dir"])


def _copy_upstream(box_stages, tmp_path, status_name):
    """A stage's inputs in tmp_path (statuses may then be changed)."""
    import shutil

    for name in ("decimated.ply", "labels.npz", "contacts.parquet", "grasps.parquet",
                 "stats.parquet", status_name):
        shutil.copy(box_stages[name], tmp_path / name)
    return {name: str(tmp_path / name) for name in os.listdir(tmp_path)}


def test_unexpected_error_in_sample_rejects_with_empty_valid_contacts(box_stages, tmp_path,
                                                                      monkeypatch):
    p = _copy_upstream(box_stages, tmp_path, "segment.json")

    def broken(*args, **kwargs):
        raise ZeroDivisionError("division by zero in the sampler")

    monkeypatch.setattr(meshmod, "sample_contacts", broken)
    out, st_path = str(tmp_path / "c.parquet"), str(tmp_path / "sample.out.json")
    s_sample.run(p["decimated.ply"], p["labels.npz"], p["segment.json"], 10, 0, out,
                 st_path)
    st = read_status(st_path)
    assert st["status"] == "rejected"
    assert st["reason"] == "sample failed: ZeroDivisionError: division by zero in the sampler"
    assert st["source"] == read_status(p["segment.json"])["source"]
    table = pq.read_table(out)
    assert table.num_rows == 0
    types = column_types(out)
    assert types["point"] == pa.int32()
    for c in ("x", "y", "z", "nx", "ny", "nz"):
        assert types[c] == pa.float64()
    assert {"face", "part", "facet"} <= set(types)
    assert tables.read_params(out) == {"status": "rejected"}
    no_temp_files(tmp_path)


def test_unexpected_error_in_graph_rejects_with_empty_valid_tables(box_stages, tmp_path,
                                                                   monkeypatch):
    from regrasp.discrete import switching

    p = _copy_upstream(box_stages, tmp_path, "sample.json")
    grasps, stats, st_path = (str(tmp_path / n) for n in ("g.parquet", "s.parquet", "g.json"))

    def broken(*args, **kwargs):
        # fail after a partial output, which write_empty must replace
        pq.write_table(pa.table({"junk": [1]}), grasps)
        raise MemoryError("out of memory")

    monkeypatch.setattr(switching.SwitchingGraph, "from_contacts", broken)
    s_graph.run(p["contacts.parquet"], p["sample.json"], FRICTION, grasps, stats,
                st_path)
    st = read_status(st_path)
    assert st["status"] == "rejected"
    assert st["reason"] == "graph failed: MemoryError: out of memory"
    for path, name in ((grasps, "grasps"), (stats, "stats")):
        table = pq.read_table(path)
        assert table.num_rows == 0
        assert table.schema.remove_metadata() == tables.schema(name), name
    no_temp_files(tmp_path)


def test_unreadable_contacts_reject_the_graph_stage(box_stages, tmp_path):
    p = _copy_upstream(box_stages, tmp_path, "sample.json")
    with open(p["contacts.parquet"], "wb") as f:
        f.write(b"not parquet at all")
    grasps, stats, st_path = (str(tmp_path / n) for n in ("g.parquet", "s.parquet", "g.json"))
    s_graph.run(p["contacts.parquet"], p["sample.json"], FRICTION, grasps, stats,
                st_path)
    st = read_status(st_path)
    assert st["status"] == "rejected"
    assert st["reason"].startswith("graph failed: ValueError: ")
    assert "not a readable Parquet file" in st["reason"] and "\n" not in st["reason"]
    assert pq.read_table(grasps).num_rows == 0 and pq.read_table(stats).num_rows == 0


@pytest.fixture(scope="module")
def ellipsoid_contacts(tmp_path_factory):
    """30 contacts on an ellipsoid (27,405 subsets) and an accepted status."""
    d = tmp_path_factory.mktemp("shards")
    pts, nrm = shapes.sample_shape("ellipsoid", 30, seed=3)
    tables.write_table(tables.contacts_table(pts, nrm), str(d / "contacts.parquet"))
    files.write_json(str(d / "sample.json"), {"status": "ok", "diagonal": 2.0})
    return d


def _sharded(d, shards):
    """The graph stage through ``shards`` shard jobs and the gather; the output paths."""
    out = {k: str(d / f"{k}-{shards}.{ext}") for k, ext in (("grasps", "parquet"),
                                                            ("stats", "parquet"),
                                                            ("graph", "json"),
                                                            ("timings", "parquet"),
                                                            ("sweep", "parquet"))}
    parts = []
    for i in range(1, shards + 1):
        parts.append(str(d / f"shard-{i}-of-{shards}.npz"))
        s_graph.run_shard(str(d / "contacts.parquet"), str(d / "sample.json"), FRICTION,
                          f"{i}-of-{shards}", parts[-1])
    s_graph.run_gather(parts, str(d / "contacts.parquet"), str(d / "sample.json"), FRICTION,
                       out["grasps"], out["stats"], out["graph"], out["timings"], out["sweep"])
    return out


def test_sharded_graphs_write_the_same_tables_as_one_job(ellipsoid_contacts):
    d = ellipsoid_contacts
    ref = {k: str(d / f"ref.{k}") for k in ("grasps", "stats", "json", "timings", "sweep")}
    s_graph.run(str(d / "contacts.parquet"), str(d / "sample.json"), FRICTION, ref["grasps"],
                ref["stats"], ref["json"], ref["timings"], ref["sweep"])
    want_g = pq.read_table(ref["grasps"]).to_pandas()
    want_s = pq.read_table(ref["stats"]).to_pylist()[0]
    assert len(want_g) > 1000 and want_s["shards"] == 1
    t = pq.read_table(ref["timings"])
    assert t.schema.remove_metadata() == tables.schema("timings")
    assert t.column("item").to_pylist() == ["graph", "mu_min", "sweep", "total"]
    assert t.column("stage").to_pylist() == ["graph"] * 4
    want_sweep = pq.read_table(ref["sweep"]).to_pylist()
    assert [r["mu"] for r in want_sweep] == [0.1, 0.2, 0.3, 0.4, 0.5]
    assert want_sweep[-1]["n_grasps"] == len(want_g) and (want_g["mu_min"] > 0).all()
    timing = {"shards"}
    for shards in (1, 3, 8):
        out = _sharded(d, shards)
        got_g = pq.read_table(out["grasps"]).to_pandas()
        got_s = pq.read_table(out["stats"]).to_pylist()[0]
        # the same rows in the same order (the enumeration's rank order), so sorted too
        assert got_g.equals(want_g), shards
        assert {k: v for k, v in got_s.items() if k not in timing} == {
            k: v for k, v in want_s.items() if k not in timing}, shards
        assert got_s["shards"] == shards
        assert read_status(out["graph"])["status"] == "ok"
        # each shard's time, the gather's, and their total
        assert pq.read_table(out["sweep"]).to_pylist() == want_sweep, shards
        t = pq.read_table(out["timings"]).to_pandas()
        assert t["item"].tolist() == ["shard"] * shards + ["gather", "total"]
        assert t["id"].tolist()[:shards] == list(range(1, shards + 1))
        assert t["id"].iloc[shards:].isna().all() and (t["seconds"] >= 0).all()
        assert t["seconds"].iloc[-1] == pytest.approx(t["seconds"].iloc[:-1].sum())


def test_shards_cover_every_subset_once_in_rank_order():
    from regrasp.discrete import switching

    for n, shards in ((30, 8), (9, 5), (5, 4)):
        spans = switching.shard_spans(n, 4, shards)
        assert spans[0][0] == 0 and spans[-1][1] == __import__("math").comb(n, 4)
        assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))
        sizes = [hi - lo for lo, hi in spans]
        assert max(sizes) - min(sizes) <= 1


def test_a_shard_of_bad_contacts_rejects_the_object_with_the_reason(ellipsoid_contacts,
                                                                      tmp_path):
    t = pq.read_table(str(ellipsoid_contacts / "contacts.parquet"))
    cols = {n: t[n].to_numpy().copy() for n in t.column_names}
    for c in ("nx", "ny", "nz"):
        cols[c][4] = 0.0  # a zero normal
    bad = tmp_path / "contacts.parquet"
    pq.write_table(pa.table(cols), str(bad))
    files.write_json(str(tmp_path / "sample.json"), {"status": "ok"})
    parts = [str(tmp_path / f"s{i}.npz") for i in (1, 2)]
    for i, part in enumerate(parts, 1):
        s_graph.run_shard(str(bad), str(tmp_path / "sample.json"), FRICTION, f"{i}-of-2", part)
    out = [str(tmp_path / n) for n in ("g.parquet", "s.parquet", "g.json")]
    s_graph.run_gather(parts, str(bad), str(tmp_path / "sample.json"), FRICTION, *out)
    st = read_status(out[2])
    assert st["status"] == "rejected" and "zero length" in st["reason"]
    assert pq.read_table(out[0]).num_rows == 0 and pq.read_table(out[1]).num_rows == 0


# the queries and plans tables of the plan stage, written out (docs/design.md §8)
QUERIES_TYPES = {"query": pa.int32(), "start": pa.list_(pa.int32()),
                 "goal": pa.list_(pa.int32()), "found": pa.bool_(), "switches": pa.int32(),
                 "reason": pa.string(), "source": pa.string(), "start_snap": pa.float64(),
                 "goal_snap": pa.float64(), "bottleneck": pa.float64(),
                 "epsilon": pa.float64(), "verified": pa.bool_(),
                 "slides": pa.int32(), "lifts": pa.int32(), "slide_length": pa.float64(),
                 "certified": pa.bool_(), "switch_only": pa.int32(),
                 "plan_mu": pa.float64(), "interior_mu": pa.float64(),
                 "bound_mu": pa.float64(), "safety": pa.float64()}
PLANS_TYPES = {"query": pa.int32(), "step": pa.int32(), "action": pa.string(),
               "release": pa.int32(), "place": pa.int32(), "points": pa.list_(pa.int32()),
               "score": pa.float64(), "slide_from": pa.list_(pa.int32()),
               "slide_to": pa.list_(pa.int32()), "path": pa.int32()}


def test_unexpected_error_in_plan_rejects_with_empty_valid_tables(box_stages, tmp_path,
                                                                  monkeypatch):
    from regrasp.discrete import search

    p = _copy_upstream(box_stages, tmp_path, "graph.json")

    def broken(*args, **kwargs):
        raise IndexError("index 99 is out of bounds")

    monkeypatch.setattr(search, "plan_rows", broken)
    queries, plans, st_path = (str(tmp_path / n) for n in ("q.parquet", "p.parquet", "p.json"))
    run_plan(p["contacts.parquet"], p["grasps.parquet"], p["stats.parquet"],
               p["graph.json"], PLANS, 0, None, queries, plans, st_path)
    st = read_status(st_path)
    assert st["status"] == "rejected"
    assert st["reason"] == "plan failed: IndexError: index 99 is out of bounds"
    assert st["source"] == read_status(p["graph.json"])["source"]
    assert pq.read_table(queries).num_rows == 0 and pq.read_table(plans).num_rows == 0
    assert column_types(queries) == QUERIES_TYPES
    assert column_types(plans) == PLANS_TYPES


def test_rejection_upstream_flows_through_every_later_stage(box_stages, tmp_path):
    reason = "data/box.obj: encloses no volume: not watertight after repair (3 open edges)"
    load = str(tmp_path / "load.json")
    files.write_json(load, statusmod.rejected(reason, source="data/box.obj"))
    files.write_mesh(str(tmp_path / "loaded.ply"), None)
    t = {n: str(tmp_path / n) for n in ("loaded.ply", "dec.ply", "dec.json", "parts.ply",
                                         "labels.npz", "facets.parquet", "coarse.ply", "seg.json",
                                         "contacts.parquet", "sample.json", "grasps.parquet",
                                         "stats.parquet", "graph.json", "queries.parquet",
                                         "plans.parquet", "plan.json")}
    s_decimate.run(t["loaded.ply"], load, 200, t["dec.ply"], t["dec.json"])
    s_segment.run(t["dec.ply"], t["dec.json"], SEGMENT, t["parts.ply"], t["labels.npz"],
                  t["facets.parquet"], t["coarse.ply"], t["seg.json"])
    s_sample.run(t["dec.ply"], t["labels.npz"], t["seg.json"], 10, 0,
                 t["contacts.parquet"], t["sample.json"])
    s_graph.run(t["contacts.parquet"], t["sample.json"], FRICTION, t["grasps.parquet"],
                t["stats.parquet"], t["graph.json"])
    run_plan(t["contacts.parquet"], t["grasps.parquet"], t["stats.parquet"],
               t["graph.json"], PLANS, 0, None, t["queries.parquet"],
               t["plans.parquet"], t["plan.json"])
    for st in ("dec.json", "seg.json", "sample.json", "graph.json", "plan.json"):
        assert read_status(t[st]) == {"status": "rejected", "reason": reason,
                                  "source": "data/box.obj"}, st
    for name in ("facets.parquet", "contacts.parquet", "grasps.parquet", "stats.parquet",
                 "queries.parquet", "plans.parquet"):
        assert pq.read_table(t[name]).num_rows == 0, name
    assert len(files.read_mesh(t["dec.ply"]).faces) == 0
    assert len(np.load(t["labels.npz"])["face_part"]) == 0
    no_temp_files(tmp_path)


def test_stage_load_rejects_a_bad_file_with_empty_outputs(tmp_path):
    src = tmp_path / "open.obj"
    src.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    s_load.run(str(src), str(tmp_path / "m.ply"), str(tmp_path / "load.json"))
    st = read_status(tmp_path / "load.json")
    assert st["status"] == "rejected" and st["source"] == str(src)
    assert st["reason"].startswith(f"{src}: encloses no volume")
    assert len(files.read_mesh(str(tmp_path / "m.ply")).faces) == 0


def test_user_queries_in_the_plan_stage(box_stages, tmp_path):
    p = _copy_upstream(box_stages, tmp_path, "graph.json")
    points = pq.read_table(p["contacts.parquet"]).select(["x", "y", "z"]).to_pandas().to_numpy()
    grasps = pq.read_table(p["grasps.parquet"]).to_pylist()
    # an FC grasp to an FC grasp, given as points a little off the contacts
    # an FC grasp to another of its component (so a plan exists)
    start = grasps[0]["points"]
    goal = next(g["points"] for g in reversed(grasps) if g["component"] == grasps[0]["component"])
    assert goal != start
    rows = [(5, "start", *(points[i] + 1e-3)) for i in start]
    rows += [(5, "goal", *(points[i] - 1e-3)) for i in goal]
    user = write_queries(tmp_path / "box.queries.csv", rows)
    queries, plans, st_path = (str(tmp_path / n) for n in ("q.parquet", "p.parquet", "p.json"))
    run_plan(p["contacts.parquet"], p["grasps.parquet"], p["stats.parquet"],
               p["graph.json"], PLANS, 0, user, queries, plans, st_path)
    st = read_status(st_path)
    assert st["status"] == "ok" and st["user_query_error"] == ""
    q = pq.read_table(queries).to_pylist()
    assert [r["source"] for r in q] == ["random"] * PLANS["queries"] + ["user:5"]
    mine = q[-1]
    assert mine["start"] == start and mine["goal"] == goal
    assert mine["start_snap"] == pytest.approx(np.sqrt(3) * 1e-3)
    assert mine["goal_snap"] == pytest.approx(np.sqrt(3) * 1e-3)
    assert mine["found"] and mine["verified"] and mine["reason"] == ""
    assert mine["switches"] >= 1
    steps = [r for r in pq.read_table(plans).to_pylist() if r["query"] == mine["query"]]
    assert steps[0]["points"] == start and steps[-1]["points"] == goal
    assert len(steps) == mine["switches"] + 1


def test_bad_user_query_file_is_noted_and_random_queries_still_answered(box_stages, tmp_path):
    p = _copy_upstream(box_stages, tmp_path, "graph.json")
    user = write_queries(tmp_path / "box.queries.csv", [(0, "start", 0, 0, 0)])
    queries, plans, st_path = (str(tmp_path / n) for n in ("q.parquet", "p.parquet", "p.json"))
    run_plan(p["contacts.parquet"], p["grasps.parquet"], p["stats.parquet"],
               p["graph.json"], PLANS, 0, user, queries, plans, st_path)
    st = read_status(st_path)
    assert st["status"] == "ok"
    assert st["user_query_error"].startswith(f"{user}: query 0 needs 4 start points")
    q = pq.read_table(queries).to_pylist()
    assert [r["source"] for r in q] == ["random"] * PLANS["queries"]



# --------------------------------------------------------------------------- continuous graph

CONTINUOUS = {"max_facets": 40, "max_choices": 4, "max_pieces": 2, "fit_samples": 8,
              "coverage_samples": 300, "queries": 3}
FACET_TABLES = s_continuous.OUTPUTS


def _continuous_outs(d, polygon=False):
    names = FACET_TABLES + (("facets",) if polygon else ())
    return {n: str(d / f"{n}.parquet") for n in names}


def test_stage_continuous_on_the_box_facets(box_stages, tmp_path):
    p = box_stages
    outs = _continuous_outs(tmp_path)
    js = str(tmp_path / "continuous.json")
    s_continuous.run(p["dir"] + "/box.obj", p["facets.parquet"], p["segment.json"],
                     CONTINUOUS, FRICTION, 0, outs, js)
    st = read_status(js)
    assert st["status"] == "ok", st
    assert st["facet_elements"] == 6 and st["facet_nodes"] > 0
    assert st["facet_false_claims"] == 0
    nodes = pq.read_table(outs["facet_nodes"]).to_pydict()
    assert all(len(f) == 4 and len(x) == 12 for f, x in zip(nodes["facets"], nodes["positions"]))
    q = pq.read_table(outs["facet_queries"]).to_pydict()
    assert len(q["query"]) == 3
    # random queries go between nodes of the graph: on the box all are found and verified
    assert q["found"] == [True] * 3 and q["verified"] == [True] * 3
    assert st["facet_found"] == st["facet_verified"] == 3 and st["facet_unverified"] == 0
    edges = pq.read_table(outs["facet_edges"]).to_pydict()
    assert all(len(f) == 5 and len(x) == 15 for f, x in zip(edges["facets"], edges["positions"]))
    # the facet_stats row repeats the status's figures
    (row,) = pq.read_table(outs["facet_stats"]).to_pylist()
    assert pq.read_schema(outs["facet_stats"]).remove_metadata() == tables.schema("facet_stats")
    for key, value in row.items():
        assert value == pytest.approx(st[key]), key
    no_temp_files(str(tmp_path))


def test_stage_continuous_plans_on_the_box_transfer_to_its_mesh(box_stages, tmp_path):
    """A box's coarse model is the box: every facet plan still holds with each finger on
    the decimated mesh (HiGHS), and its weakest depth there is at most the plan's own."""
    p = box_stages
    outs = _continuous_outs(tmp_path)
    js = str(tmp_path / "continuous.json")
    s_continuous.run(p["dir"] + "/box.obj", p["facets.parquet"], p["segment.json"],
                     CONTINUOUS, FRICTION, 0, outs, js, in_mesh=p["decimated.ply"])
    st = read_status(js)
    q = pq.read_table(outs["facet_queries"]).to_pydict()
    plans = pq.read_table(outs["facet_plans"]).to_pandas()
    assert q["found"] == [True] * 3 and q["transfers"] == [True] * 3
    for query, depth in zip(q["query"], q["transfer_depth"]):
        assert 0 < depth <= plans[plans["query"] == query]["depth"].min() + 1e-9
    assert st["facet_transfers"] == 3 and st["facet_transfer_share"] == 1.0
    # each plan's margins, and every plan grasp force closure by HiGHS at its plan_mu
    from regrasp.grasp import closure, contact

    facets = pq.read_table(p["facets.parquet"]).to_pandas().set_index("facet")
    for query, pm, bound, inner, safety in zip(q["query"], q["plan_mu"], q["bound_mu"],
                                               q["interior_mu"], q["safety"]):
        assert 0 < bound <= pm and inner <= pm and safety == pytest.approx(0.5 / pm)
        for row in plans[plans["query"] == query].itertuples():
            pos = np.reshape(row.positions, (-1, 3))
            nrm = facets.loc[list(row.facets), ["nx", "ny", "nz"]].to_numpy()
            # force closure does not depend on the frame the torques are taken in
            w = contact.primitive_wrenches(pos, nrm, mu=pm * (1 + 2.0 ** -13), edges=8,
                                           margin=0.01, center=pos.mean(axis=0), radius=1.0)
            assert closure.fc_reference(w.reshape(-1, 6))[0], (query, row.step)
    # the box is its own coarse model, and the tables say so
    (row,) = pq.read_table(outs["facet_stats"]).to_pylist()
    assert row["coarse_method"] == st["coarse_method"] == "surface"
    assert row["coarse_error"] == st["coarse_error"] == 0.0


def test_stage_continuous_facet_plans_keep_the_hand_constraints(box_stages, tmp_path):
    """With a table under the box, no facet plan holds a finger within the clearance, at a
    grasp or along a slide; a query that would is reported not found, with the step."""
    p = box_stages
    outs = _continuous_outs(tmp_path)
    js = str(tmp_path / "continuous.json")
    hand = {"min_separation": 0, "keep_out": [],
            "table": {"up": [0, 0, 1], "clearance": 0.05}}
    s_continuous.run(p["dir"] + "/box.obj", p["facets.parquet"], p["segment.json"],
                     dict(CONTINUOUS, queries=8), FRICTION, 0, outs, js,
                     in_mesh=p["decimated.ply"], hand_cfg=hand)
    assert read_status(js)["status"] == "ok"
    q = pq.read_table(outs["facet_queries"]).to_pandas()
    plans = pq.read_table(outs["facet_plans"]).to_pandas()
    import trimesh

    mesh = trimesh.load(p["decimated.ply"], force="mesh")
    floor = mesh.vertices[:, 2].min() + 0.05 * float(read_status(p["segment.json"])["diagonal"])
    for row in q.itertuples():
        if row.found:
            steps = plans[plans["query"] == row.query].sort_values("step")
            pos = [np.reshape(x, (-1, 3)) for x in steps["positions"]]
            for a, b in zip(pos, pos[1:] + pos[-1:]):
                for t in np.linspace(0, 1, 9):
                    assert ((1 - t) * a + t * b)[:, 2].min() >= floor - 1e-12, row.query
        else:
            assert "breaks a hand constraint" in row.reason, row.reason
            # random queries start from the node witnesses that keep the constraints
            assert not row.reason.startswith(("start grasp", "goal grasp")), row.reason
    assert (~q.found).any() and "hand.table" in " ".join(q.reason)
    # the node search avoids the switches whose grasps break a constraint: without that
    # (the plans only checked after the search) fewer of the same queries are answered
    from regrasp.continuous import plans as facet_plans

    plain = facet_plans.plan
    outs2 = _continuous_outs(tmp_path / "plain")
    try:
        facet_plans.plan = lambda *a, keep=None, **k: plain(*a, **k)
        s_continuous.run(p["dir"] + "/box.obj", p["facets.parquet"], p["segment.json"],
                         dict(CONTINUOUS, queries=8), FRICTION, 0, outs2,
                         str(tmp_path / "plain.json"), in_mesh=p["decimated.ply"],
                         hand_cfg=hand)
    finally:
        facet_plans.plan = plain
    q2 = pq.read_table(outs2["facet_queries"]).to_pandas()
    assert [list(x) for x in q2["start_facets"]] == [list(x) for x in q["start_facets"]]
    assert q.found.sum() > q2.found.sum() and not (q2.found & ~q.found).any(), \
        (q.found.sum(), q2.found.sum())


def test_stage_continuous_reports_plans_that_do_not_transfer(box_stages, tmp_path):
    """A "real surface" far from the coarse model: every finger lands on one small sphere
    far away, no plan holds there, and the plans are reported all the same (found and
    verified on the model, transfers false)."""
    p = box_stages
    import trimesh

    far = trimesh.creation.icosphere(subdivisions=2)
    far.apply_scale(0.01)
    far.apply_translation([10.0, 0, 0])
    mesh = str(tmp_path / "far.ply")
    files.write_mesh(mesh, far)
    outs = _continuous_outs(tmp_path)
    js = str(tmp_path / "continuous.json")
    s_continuous.run(p["dir"] + "/box.obj", p["facets.parquet"], p["segment.json"],
                     CONTINUOUS, FRICTION, 0, outs, js, in_mesh=mesh)
    st = read_status(js)
    q = pq.read_table(outs["facet_queries"]).to_pydict()
    assert q["found"] == [True] * 3 and q["verified"] == [True] * 3
    assert q["transfers"] == [False] * 3
    assert st["facet_transfers"] == 0 and st["facet_transfer_share"] == 0.0


def test_stage_continuous_on_a_polygon(tmp_path):
    src = tmp_path / "L.wkt"
    src.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))")
    outs = _continuous_outs(tmp_path, polygon=True)
    js = str(tmp_path / "continuous.json")
    s_continuous.run(str(src), None, None, CONTINUOUS, FRICTION, 0, outs, js)
    st = read_status(js)
    assert st["status"] == "ok" and st["kind"] == "polygon"
    assert st["facet_coverage"] > 0.8 and st["facet_false_claims"] == 0
    assert pq.read_table(outs["facets"]).num_rows == 6
    (row,) = pq.read_table(outs["facet_stats"]).to_pylist()
    assert row["facet_edges"] == st["facet_edges"] > 0
    # a polygon's edges are the object: its found plans transfer as they are
    q = pq.read_table(outs["facet_queries"]).to_pydict()
    assert q["transfers"] == [True if f else None for f in q["found"]]
    assert row["coarse_method"] == "polygon" and row["coarse_error"] == 0.0


@pytest.mark.parametrize("text,reason", [
    ("POLYGON ((0 0, 1 1, 1 0, 0 1, 0 0))", "not a simple polygon"),
    ("POLYGON ((0 0, nan 0, 1 1, 0 0))", "bad.wkt"),
    ("not wkt at all", "bad.wkt"),
])
def test_stage_continuous_rejects_bad_polygons_naming_the_file(tmp_path, text, reason):
    src = tmp_path / "bad.wkt"
    src.write_text(text)
    outs = _continuous_outs(tmp_path, polygon=True)
    js = str(tmp_path / "continuous.json")
    s_continuous.run(str(src), None, None, CONTINUOUS, FRICTION, 0, outs, js)
    st = read_status(js)
    assert st["status"] == "rejected" and reason in st["reason"]
    for path in outs.values():
        assert pq.read_table(path).num_rows == 0
    no_temp_files(str(tmp_path))


def test_stage_continuous_with_too_many_facets_uses_the_largest(tmp_path):
    # a 10-facet prism (8 sides, 2 caps) with max_facets 8: the two caps and
    # two sides go; tables name facets by their ids in the facets table
    import dataclasses

    import trimesh

    m = trimesh.creation.cylinder(radius=1.0, height=6.0, sections=8)
    f = meshmod.planar_facets(m)
    # listed in reverse, so the caps come first and the graph's own element
    # numbers (0..7) differ from the facet ids of the sides (2..9)
    f = dataclasses.replace(f, normals=np.asarray(f.normals)[::-1],
                            areas=np.asarray(f.areas)[::-1], polygons=list(f.polygons)[::-1])
    facets = str(tmp_path / "facets.parquet")
    tables.write_table(_facets_table(f), facets)
    seg = str(tmp_path / "segment.json")
    with open(seg, "w") as fh:
        json.dump({"status": "ok", "centroid": [0.0, 0.0, 0.0]}, fh)
    outs = _continuous_outs(tmp_path)
    js = str(tmp_path / "continuous.json")
    s_continuous.run(str(tmp_path / "prism.obj"), facets, seg,
                     dict(CONTINUOUS, max_facets=8), FRICTION, 0, outs, js)
    st = read_status(js)
    assert st["status"] == "ok", st.get("reason")
    assert st["facet_elements"] == 8 and st["facet_elements_total"] == 10
    area = np.asarray(f.areas)
    used = np.sort(np.argsort(-area, kind="stable")[:8])
    assert st["facet_size_share"] == pytest.approx(area[used].sum() / area.sum())
    assert "the 8 largest of 10 facets" in st["facet_note"]
    seen = set()
    for name in ("facet_nodes", "facet_edges", "facet_plans"):
        for row in pq.read_table(outs[name]).column("facets").to_pylist():
            seen.update(row)
    assert seen and seen <= set(used.tolist())
    assert used.tolist() == list(range(2, 10))
    # a switch names the released and placed facets by their ids too
    plans = pq.read_table(outs["facet_plans"]).to_pylist()
    assert any(r["action"] == "switch" for r in plans)
    for r in plans:
        if r["action"] == "switch":
            assert r["place"] in r["facets"] and r["release"] not in r["facets"], r
            assert {r["release"], r["place"]} <= set(used.tolist()), r
    # the two caps are the smallest facets: no grasp uses them
    caps = np.flatnonzero(np.abs(np.asarray(f.normals)[:, 2]) > 0.9)
    assert not (seen & set(caps.tolist()))


def test_stage_continuous_answers_a_users_facet_queries(tmp_path):
    from regrasp import continuous
    from regrasp.geometry import polygon as polymod

    src = tmp_path / "L.wkt"
    src.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))")
    g = continuous.build_graph(continuous.polygon_elements(polymod.read_polygon(str(src))))
    a, b = 0, g.n_nodes - 1
    pa = g.positions(g.tuples[g.node_tuple[a]], g.node_witness(a))
    pb = g.positions(g.tuples[g.node_tuple[b]], g.node_witness(b))
    rows = ["query,role,x,y,z"]
    for role, pts in (("start", pa), ("goal", pb)):
        rows += [f"7,{role},{x},{y},{z}" for x, y, z in pts]
    rows += [f"8,start,{x},{y},{z}" for x, y, z in pa] + ["8,goal,5,5,0"] * 3
    user = tmp_path / "L.facet_queries.csv"
    user.write_text("\n".join(rows) + "\n")
    outs = _continuous_outs(tmp_path, polygon=True)
    js = str(tmp_path / "continuous.json")
    s_continuous.run(str(src), None, None, dict(CONTINUOUS, queries=1), FRICTION, 0,
                     outs, js, user_queries=str(user))
    st = read_status(js)
    assert st["status"] == "ok" and st["facet_user_query_error"] == ""
    q = {r["source"]: r for r in pq.read_table(outs["facet_queries"]).to_pylist()}
    assert set(q) == {"random", "user:7", "user:8"}
    assert q["user:7"]["found"] and q["user:7"]["verified"]
    assert not q["user:8"]["found"] and "boundary" in q["user:8"]["reason"]


def test_bad_facet_query_file_is_noted_and_random_queries_still_run(tmp_path):
    src = tmp_path / "L.wkt"
    src.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))")
    user = tmp_path / "L.facet_queries.csv"
    user.write_text("query,role,x,y,z\n1,start,0,0,0\n")
    outs = _continuous_outs(tmp_path, polygon=True)
    js = str(tmp_path / "continuous.json")
    s_continuous.run(str(src), None, None, dict(CONTINUOUS, queries=2), FRICTION, 0,
                     outs, js, user_queries=str(user))
    st = read_status(js)
    assert st["status"] == "ok"
    assert str(user) in st["facet_user_query_error"] and "3 start points" in \
        st["facet_user_query_error"]
    assert pq.read_table(outs["facet_queries"]).num_rows == 2


# --------------------------------------------------------------------------- honest verification


def _corrupt_grasps(p, tmp_path):
    """The box's grasps table with one non-FC grasp put in, next to an FC one.

    Returns the path of the corrupted table and the bad grasp's contact ids.
    """

    from regrasp.grasp import closure, contact

    points, normals, center, radius = tables.read_contacts(p["contacts.parquet"])
    w = contact.primitive_wrenches(points, normals, mu=FRICTION["mu"],
                                   edges=FRICTION["cone_edges"], margin=FRICTION["margin"],
                                   center=center, radius=radius)
    t = pq.read_table(p["grasps.parquet"])
    rows = t.to_pylist()
    have = {tuple(r["points"]) for r in rows}
    for r in rows:  # a non-FC grasp one switch away from an FC grasp
        for drop in range(4):
            keep = [c for i, c in enumerate(r["points"]) if i != drop]
            for c in range(len(points)):
                bad = tuple(sorted(keep + [c]))
                if c in r["points"] or bad in have:
                    continue
                assert not closure.fc_reference(contact.grasp_wrenches(w, list(bad)))[0]
                rows.append({"grasp": len(rows), "points": list(bad),
                             "component": r["component"], "score": 1.0})
                out = str(tmp_path / "corrupt.parquet")
                tables.write_table(pa.Table.from_pylist(rows, schema=tables.schema("grasps")), out,
                                   params=tables.read_params(p["grasps.parquet"]))
                return out, list(bad)
    pytest.fail("every grasp's neighbours are FC")


def test_a_plan_failing_the_exact_check_is_reported_not_fatal(box_stages, tmp_path):
    p = _copy_upstream(box_stages, tmp_path, "graph.json")
    corrupt, bad = _corrupt_grasps(p, tmp_path)
    points = pq.read_table(p["contacts.parquet"]).select(["x", "y", "z"]).to_pandas().to_numpy()
    good = pq.read_table(p["grasps.parquet"]).to_pylist()[0]["points"]
    rows = [(1, "start", *points[i]) for i in bad] + [(1, "goal", *points[i]) for i in good]
    user = write_queries(tmp_path / "box.queries.csv", rows)
    queries, plans, st_path = (str(tmp_path / n) for n in ("q.parquet", "p.parquet", "p.json"))
    run_plan(p["contacts.parquet"], corrupt, p["stats.parquet"], p["graph.json"], PLANS, 0,
               user, queries, plans, st_path)
    st = read_status(st_path)
    assert st["status"] == "ok"  # the object keeps its other results
    q = pq.read_table(queries).to_pylist()
    (mine,) = [r for r in q if r["source"] == "user:1"]
    assert (mine["found"], mine["verified"]) == (False, False)
    assert mine["reason"] == (f"step 0: grasp {bad} fails the exact force-closure test "
                              "(HiGHS)")
    # the failed plan stays in the plans table, starting at the bad grasp
    steps = [r for r in pq.read_table(plans).to_pylist() if r["query"] == mine["query"]]
    assert steps and steps[0]["points"] == bad
    # every other plan is either verified or names the step through the bad grasp
    others = [r for r in q if r["source"] != "user:1"]
    assert any(r["found"] and r["verified"] for r in others)
    for r in others:
        assert r["verified"] in (True, None) or r["reason"].startswith("step ")
    assert st["unverified"] == sum(r["verified"] is False for r in q) >= 1
    assert st["found"] == sum(r["found"] for r in q)
    # the summary counts the object's unverified plans
    files.write_json(tmp_path / "c.json", statusmod.rejected("skipped"))
    out = str(tmp_path / "summary.parquet")
    s_summarise.run({"box": st_path}, {"box": str(tmp_path / "c.json")}, {}, out)
    (row,) = pq.read_table(out).to_pylist()
    assert row["status"] == "ok" and row["unverified"] == st["unverified"]


def test_a_facet_plan_failing_its_exact_check_is_reported_not_fatal(tmp_path, monkeypatch):
    from regrasp.continuous import plans as slide

    real, calls = slide._verify, []

    def second_fails(*args):
        calls.append(1)
        reason = real(*args)
        return "step 1 (slide): broken on purpose" if len(calls) == 2 else reason

    monkeypatch.setattr(slide, "_verify", second_fails)
    src = tmp_path / "L.wkt"
    src.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))")
    outs = _continuous_outs(tmp_path, polygon=True)
    js = str(tmp_path / "continuous.json")
    s_continuous.run(str(src), None, None, dict(CONTINUOUS, queries=3), FRICTION, 0, outs, js)
    st = read_status(js)
    assert st["status"] == "ok" and len(calls) == 3
    q = pq.read_table(outs["facet_queries"]).to_pylist()
    assert [(r["found"], r["verified"]) for r in q] == [(True, True), (False, False),
                                                        (True, True)]
    assert q[1]["reason"] == "step 1 (slide): broken on purpose"
    assert q[1]["switches"] is not None  # the plan stays, with its steps
    assert any(r["query"] == 1 for r in pq.read_table(outs["facet_plans"]).to_pylist())
    assert (st["facet_found"], st["facet_verified"], st["facet_unverified"]) == (2, 2, 1)


def test_facet_queries_missed_by_the_pieces_are_counted(box_stages, tmp_path):
    """A user query from an FC grasp the graph does not hold (no piece contains it,
    no trail of own pieces reaches one): reported as missed, and counted."""
    from regrasp import continuous
    from regrasp.continuous import plans as slide
    from regrasp.continuous.elements import _sample_region

    p = box_stages
    seg = read_status(p["segment.json"])
    el = s_continuous._elements(p["facets.parquet"], seg)
    g, _ = s_continuous._build(el, CONTINUOUS, FRICTION, 0)
    rng = np.random.default_rng(5)
    missed = None
    for _ in range(2000):  # the box's graph holds most of its FC grasps
        tup = g.tuples[rng.integers(len(g.tuples))]
        u = _sample_region(el, tup.astype(np.int64), rng).reshape(len(tup), 2)
        fc, _ = continuous.exact_fc(g, tup[None], u[None], reference=True)
        ti = slide._tuple_index(g, tup)
        if fc[0] and not slide.locate(g, tup, u) and continuous.reach(g, [ti], u[None])[0][0] < 0:
            missed = g.positions(tup, u)
            break
    assert missed is not None
    rows = [f"4,{role},{x},{y},{z}" for role in ("start", "goal") for x, y, z in missed]
    user = tmp_path / "box.facet_queries.csv"
    user.write_text("query,role,x,y,z\n" + "\n".join(rows) + "\n")
    outs = _continuous_outs(tmp_path)
    js = str(tmp_path / "continuous.json")
    s_continuous.run(p["dir"] + "/box.obj", p["facets.parquet"], p["segment.json"],
                     CONTINUOUS, FRICTION, 0, outs, js, user_queries=str(user))
    st = read_status(js)
    q = pq.read_table(outs["facet_queries"]).to_pylist()
    mine = [r for r in q if r["source"] == "user:4"]
    assert len(mine) == 1 and not mine[0]["found"]
    assert mine[0]["reason"] == f"start grasp is {slide.MISSED}"
    assert st["facet_missed"] == 1 and st["facet_missed_share"] == pytest.approx(1 / len(q))
    assert st["facet_coverage_low"] <= st["facet_coverage"] <= st["facet_coverage_high"]


# --------------------------------------------------------------------------- slides

SLIDES = dict(enabled=True, neighbours=4, radius=2.0, step=0.05, two_finger=True)


def _slides(p, tmp_path, mesh=None, contacts=None):
    from regrasp.pipeline.stages import slides as s_slides

    out = {n: str(tmp_path / n) for n in ("slides.npz", "stats.parquet", "slides.json")}
    s_slides.run(mesh or p["decimated.ply"], contacts or p["contacts.parquet"],
                 p["grasps.parquet"], p["stats.parquet"], p["graph.json"], SLIDES, HAND,
                 out["slides.npz"], out["stats.parquet"], out["slides.json"])
    return out


def _plan_with(p, tmp_path, out, objective="lifts"):
    q, pl, st = (str(tmp_path / n) for n in ("q.parquet", "p.parquet", "plan.json"))
    paths = str(tmp_path / "pp.parquet")
    run_plan(p["contacts.parquet"], p["grasps.parquet"], out["stats.parquet"], p["graph.json"],
             dict(PLANS, objective=objective), 0, None, q, pl, st, out_paths=paths,
             slides={"npz": out["slides.npz"], "status": out["slides.json"], "cfg": SLIDES})
    return (pq.read_table(q).to_pandas(), pq.read_table(pl).to_pandas(),
            pq.read_table(paths).to_pandas(), read_status(st))


def test_slides_stage_adds_its_columns_to_the_graphs_stats(box_stages, tmp_path):
    p = box_stages
    out = _slides(p, tmp_path)
    st = read_status(out["slides.json"])
    assert st["status"] == "ok" and st["slide1_edges"] > 0, st
    stats = pq.read_table(out["stats.parquet"]).to_pylist()[0]
    graph = pq.read_table(p["stats.parquet"]).to_pylist()[0]
    assert {k: stats[k] for k in graph} == graph  # the graph's own figures, unchanged
    assert stats["slides_status"] == "ok" and stats["slide1_edges"] == st["slide1_edges"]
    assert stats["slide_components"] == graph["n_components"]
    assert stats["hand_grasps"] is None and stats["hand_components"] is None  # no hand
    queries, plans, paths, status = _plan_with(p, tmp_path, out)
    assert status["status"] == "ok" and status["slides_status"] == "ok"
    assert queries.found.all() and queries.verified.all()
    assert (queries.lifts <= queries.switch_only).all() and status["slide_plans"] > 0
    slides = plans[plans.action == "slide"]
    assert len(slides) and set(paths.path) >= set(slides.path.astype(int))
    no_temp_files(tmp_path)


def test_the_stats_count_the_grasps_the_hand_leaves_as_the_plan_status_does(box_stages,
                                                                            tmp_path):
    """With a hand file beside the object, the slides stage's stats carry hand_grasps and
    hand_components: the grasps whose contacts keep the constraints (checked here
    geometrically) and their components, equal to the plan stage's; a malformed file
    leaves them null and the slides are kept."""
    from regrasp.pipeline.stages import slides as s_slides

    p = box_stages
    hand = tmp_path / "box.hand.yaml"
    hand.write_text("min_separation: 0.3\ntable: {up: [0, 0, 1], clearance: 0.1}\n")
    out = {n: str(tmp_path / n) for n in ("slides.npz", "stats.parquet", "slides.json")}
    s_slides.run(p["decimated.ply"], p["contacts.parquet"], p["grasps.parquet"],
                 p["stats.parquet"], p["graph.json"], SLIDES, HAND, out["slides.npz"],
                 out["stats.parquet"], out["slides.json"], user_hand=str(hand))
    stats = pq.read_table(out["stats.parquet"]).to_pylist()[0]
    pts = pq.read_table(p["contacts.parquet"]).select(["x", "y", "z"]).to_pandas().to_numpy()
    grasps = np.array(pq.read_table(p["grasps.parquet"]).column("points").to_pylist())
    v = meshmod.load_object(p["decimated.ply"]).mesh.vertices
    diag = read_status(p["graph.json"])["diagonal"]
    floor = np.asarray(v)[:, 2].min() + 0.1 * diag
    x = pts[grasps]
    gaps = np.linalg.norm(x[:, :, None] - x[:, None], axis=-1)
    gaps[:, np.arange(4), np.arange(4)] = np.inf
    keep = (x[:, :, 2] >= floor).all(axis=1) & (gaps.min(axis=(1, 2)) >= 0.3 * diag)
    assert 0 < stats["hand_grasps"] == int(keep.sum()) < len(grasps)
    assert stats["hand_components"] >= 1
    q, pl, st = (str(tmp_path / n) for n in ("q.parquet", "p.parquet", "plan.json"))
    run_plan(p["contacts.parquet"], p["grasps.parquet"], out["stats.parquet"], p["graph.json"],
             PLANS, 0, None, q, pl, st, out_paths=str(tmp_path / "pp.parquet"),
             slides={"npz": out["slides.npz"], "status": out["slides.json"], "cfg": SLIDES},
             in_mesh=p["decimated.ply"], user_hand=str(hand))
    plan = read_status(st)
    assert (plan["hand_grasps"], plan["hand_components"]) == (stats["hand_grasps"],
                                                              stats["hand_components"])
    hand.write_text("min_separation: 1.5\n")  # out of range: the plan stage names it
    s_slides.run(p["decimated.ply"], p["contacts.parquet"], p["grasps.parquet"],
                 p["stats.parquet"], p["graph.json"], SLIDES, HAND, out["slides.npz"],
                 out["stats.parquet"], out["slides.json"], user_hand=str(hand))
    stats = pq.read_table(out["stats.parquet"]).to_pylist()[0]
    assert stats["hand_grasps"] is None and stats["slides_status"] == "ok"


@pytest.mark.parametrize("bad", ["off-surface", "non-manifold"])
def test_bad_mesh_rejects_the_slides_only(box_stages, tmp_path, bad):
    """Slides rejected with the file and the reason; the graph's results and the
    switch-only plans stand."""
    import trimesh

    p = box_stages
    mesh, contacts = p["decimated.ply"], p["contacts.parquet"]
    if bad == "off-surface":
        t = pq.read_table(contacts)
        for c in "xyz":  # contact 0 pulled 5 % of the box's size off its face
            v = t[c].to_numpy().copy()
            v[0] -= 0.05 * t["n" + c][0].as_py()
            t = t.set_column(t.column_names.index(c), c, pa.array(v))
        contacts = str(tmp_path / "moved.parquet")
        pq.write_table(t, contacts)
        why = "contact 0 is off the surface"
    else:
        m = trimesh.load(mesh, process=False)
        extra = m.copy()
        extra.apply_translation(m.extents * [1.0, 1.0, 0.0])  # touching along one edge
        both = trimesh.util.concatenate([m, extra])
        both.merge_vertices()
        mesh = str(tmp_path / "bad.ply")
        both.export(mesh)
        why = "geodesic library cannot use this mesh"
    out = _slides(p, tmp_path, mesh=mesh, contacts=contacts)
    st = read_status(out["slides.json"])
    assert st["status"] == "rejected" and why in st["reason"] and mesh in st["reason"], st
    stats = pq.read_table(out["stats.parquet"]).to_pylist()[0]
    assert stats["slides_status"] == "rejected" and why in stats["slides_reason"]
    assert stats["n_grasps"] == pq.read_table(p["grasps.parquet"]).num_rows
    queries, plans, paths, status = _plan_with(p, tmp_path, out)
    assert status["status"] == "ok" and status["slides_status"] == "rejected"
    assert queries.found.any() and (queries.slides.fillna(0) == 0).all() and len(paths) == 0
    assert set(plans.action) <= {"start", "switch"}
    no_temp_files(tmp_path)


def test_slides_off_keeps_the_graphs_stats_and_plans_switch(box_stages, tmp_path, monkeypatch):
    from regrasp.pipeline.stages import slides as s_slides

    p = box_stages
    off = dict(SLIDES, enabled=False)
    out = {n: str(tmp_path / n) for n in ("slides.npz", "stats.parquet", "slides.json")}
    s_slides.run(p["decimated.ply"], p["contacts.parquet"], p["grasps.parquet"],
                 p["stats.parquet"], p["graph.json"], off, HAND, out["slides.npz"],
                 out["stats.parquet"], out["slides.json"])
    assert read_status(out["slides.json"])["status"] == "off"
    stats = pq.read_table(out["stats.parquet"]).to_pylist()[0]
    assert stats["slides_status"] == "off" and stats["slide1_edges"] is None
    queries, plans, paths, status = _plan_with(p, tmp_path, out)
    assert status["slides_status"] == "off" and queries.found.any() and len(paths) == 0
    assert set(plans.action) <= {"start", "switch"}


def test_an_object_over_the_graph_budget_is_rejected_before_its_graph(box_stages, tmp_path):
    """The sample stage rejects it with the estimate; the graph stage then runs nothing."""
    p = _copy_upstream(box_stages, tmp_path, "segment.json")
    out = {n: str(tmp_path / n) for n in ("c.parquet", "s.json", "g.parquet", "st.parquet",
                                          "g.json")}
    tiny = {"shards": 1, "max_gb": 1e-3, "max_hours": 24}
    s_sample.run(p["decimated.ply"], p["labels.npz"], p["segment.json"], 10, 0, out["c.parquet"],
                 out["s.json"], friction=FRICTION, graph=tiny)
    st = read_status(out["s.json"])
    assert st["status"] == "rejected"
    assert st["reason"].startswith("contacts.count: 10 means 210 4-subsets"), st["reason"]
    assert "graph.max_gb: 0.001" in st["reason"] and "GB for its graph job" in st["reason"]
    assert pq.read_table(out["c.parquet"]).num_rows == 0
    s_graph.run(out["c.parquet"], out["s.json"], FRICTION, out["g.parquet"], out["st.parquet"],
                out["g.json"])
    assert read_status(out["g.json"])["status"] == "rejected"
    assert pq.read_table(out["g.parquet"]).num_rows == 0
    # within the budget (the default one), the same contacts go through
    s_sample.run(p["decimated.ply"], p["labels.npz"], p["segment.json"], 10, 0, out["c.parquet"],
                 out["s.json"], friction=FRICTION, graph={"shards": 1, "max_gb": 16,
                                                          "max_hours": 24})
    assert read_status(out["s.json"])["status"] == "ok"
    assert pq.read_table(out["c.parquet"]).equals(pq.read_table(box_stages["contacts.parquet"]))


def test_stage_segment_records_the_coarse_models_error_in_the_objects_frame(tmp_path):
    """A thin disc in millimetres, far from the origin: the segment stage's coarse model
    (written in the object's frame) is within the bound, as thin as the disc, and its
    recorded error is the one measured between the written files."""
    import trimesh

    disc = trimesh.creation.cylinder(radius=0.5, height=0.02, sections=64)
    disc.apply_scale(1000.0)
    disc.apply_translation((3e4, -1e4, 500.0))
    src = str(tmp_path / "disc.ply")
    files.write_mesh(src, disc)
    outs = {k: str(tmp_path / k) for k in ("parts.ply", "labels.npz", "facets.parquet",
                                             "coarse.ply", "segment.json")}
    files.write_json(str(tmp_path / "in.json"), {"status": "ok", "source": src})
    s_segment.run(src, str(tmp_path / "in.json"), SEGMENT, *outs.values())
    st = read_status(outs["segment.json"])
    assert st["status"] == "ok", st
    coarse = files.read_mesh(outs["coarse.ply"])
    assert st["coarse_error"] <= SEGMENT["coarse_error"]
    assert st["coarse_method"] in ("decimation", "hull") and st["facets"] <= 40
    assert meshmod.coarse_error(disc, coarse) == pytest.approx(st["coarse_error"], abs=1e-4)
    assert np.ptp(coarse.vertices, axis=0).min() <= 20.0 * (1 + 1e-5)
    assert [m for m, _, _ in st["coarse_tried"]]  # every candidate is listed
    # the report's panel colours: every face's distance to the model, as measured between
    # the written files (a fraction of the diagonal, single precision)
    dev = files.read_labels(outs["labels.npz"])["face_deviation"]
    assert len(dev) == len(disc.faces) and dev.max() > 0
    np.testing.assert_allclose(dev, meshmod.face_deviation(disc, coarse), atol=1e-5)
