"""The bad-input corpus (tests/corpus.py): every case in this process, and one workflow run.

In this process, every case goes through the stage that reads its file (``load``, or the
continuous graph for a polygon; query files through the plan and continuous stages of the
good box): each ends rejected with its reason naming the file, or processed, as the corpus
says. The workflow run takes the cases of ``corpus.WORKFLOW``, one of each kind of outcome:
each object ends rejected with its reason, or processed; the run finishes; the good box's
tables equal those of its stages run alone; nothing half-written is left; and no job of
the run opens a file outside the dataset folder (every job process carries an audit hook
that logs what it opens).
"""

import os
import re
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh

import _stages
import corpus
from _workflow import (MEM_MARGIN, POLYGON_TABLES, TABLES, TYPES, Workspace, _contents,
                       _declared, _parquet_files, _tail, _temp_files)
from regrasp.pipeline import discovery
from regrasp.geometry import formats, mesh, polygon
from regrasp.errors import ObjectError, PolygonError

CASES = {c["name"]: c for c in corpus.cases()}
RUN = {n: c for n, c in CASES.items() if c["workflow"]}
#: Read only by the workflow run: its load alone takes half a minute.
HEAVY = {"two_million_faces"}
#: Odd files of the box itself -> a case of the workflow run whose file holds the same
#: numbers (an OBJ's full digits; a glTF's float32, an STL's): their loaded surfaces are
#: the same.
SAME_BOX = {"obj_index_negative": "mtllib_outside", "inverted": "mtllib_outside",
            "mtllib_absolute": "mtllib_outside", "gltf_image_outside": "good_box",
            "gltf_buffer_inside": "good_box"}

AUDIT = '''
import os, sys
_log = os.environ["REGRASP_AUDIT_LOG"]
_names = set(os.environ["REGRASP_AUDIT_NAMES"].split(","))
def _hook(event, args):
    if event == "open" and args and isinstance(args[0], (str, bytes, os.PathLike)):
        name = os.path.basename(os.fsdecode(args[0]))
        if name in _names:
            with open(_log, "a") as f:
                f.write(f"{os.getpid()} {os.fsdecode(args[0])}\\n")
sys.addaudithook(_hook)
'''


# --------------------------------------------------------------------------- in process


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """Every case written into one dataset folder (the sentinels two levels up)."""
    folder = tmp_path_factory.mktemp("all") / "a" / "data"
    corpus.write(folder)
    return folder


@pytest.fixture(scope="module")
def good_box(tmp_path_factory, written):
    """The good box's stages in this process (the workflow's parameters)."""
    cfg = _stages.config()
    p = _stages.surface(tmp_path_factory.mktemp("good_box"), written / "good_box.stl", cfg)
    _stages.discrete(p, cfg)
    p["continuous"] = _stages.continuous(p, cfg)
    p["cfg"] = cfg
    return p


def _first_stage(path, out):
    """The status of the stage that reads an object file: load, or for a polygon the
    continuous graph (its only stage)."""
    from regrasp.pipeline.stages import load

    out.mkdir(parents=True, exist_ok=True)
    if formats.is_polygon(path):
        return _stages.status(_stages.continuous({"src": str(path)}, _stages.config(),
                                                 folder=out)["status"])
    load.run(str(path), str(out / "loaded.ply"), str(out / "load.json"))
    return _stages.status(out / "load.json")


def test_the_docs_table_lists_every_case_with_its_outcome():
    """docs/corpus.md (``python tests/corpus.py --table`` of a run on the whole corpus)
    has one row per case, in order, with the outcome the case expects."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "corpus.md").read_text()
    rows = re.findall(r"^\| `([^`]+)` \| .*? \| (ok|rejected|not an object) \| (.*) \|$", text,
                      re.M)
    assert [r[0] for r in rows] == list(CASES)
    want = {"ok": "ok", "rejected": "rejected", "problem": "rejected", "skipped": "not an object"}
    for name, outcome, said in rows:
        case = CASES[name]
        assert outcome == want[case["expect"]], name
        if case["expect"] in ("rejected", "problem"):
            assert case["words"] in said, (name, said)


@pytest.mark.parametrize("name", [n for n, c in CASES.items()
                                  if c["expect"] in ("ok", "rejected") and n not in HEAVY])
def test_every_case_ends_as_the_corpus_says_in_the_stage_that_reads_it(written, tmp_path,
                                                                       name):
    case = CASES[name]
    objects, problems = discovery.discover(str(written))
    assert name in objects and name not in problems
    st = _first_stage(Path(objects[name]), tmp_path / "stage")
    if case["expect"] == "rejected":
        assert st["status"] == "rejected", st
        assert "\n" not in st["reason"]
        assert case["words"] in st["reason"], st["reason"]
        assert any(f in st["reason"] for f in case["files"]), st["reason"]
    else:
        assert st["status"] == "ok", st
        if case["words"] and not name.startswith(("q_", "fq_", "queries_")):
            assert case["words"] in " ".join(st.get("notes", [])), st


def test_name_problems_and_dot_files_are_found_before_any_stage(written):
    objects, problems = discovery.discover(str(written))
    for name, case in CASES.items():
        if case["expect"] == "problem":
            assert name not in objects
            assert case["words"] in problems[name], problems[name]
            assert all(f in problems[name] for f in case["files"]), problems[name]
        elif case["expect"] == "skipped":
            assert name not in objects and name.lstrip(".") not in objects
            assert name not in problems and name.lstrip(".") not in problems
        else:
            assert name in objects, name


def _triangles(path):
    """A surface as its sorted triangles, each as its sorted corners (any vertex order and
    any rotation of a face's corners give the same; the winding is the normal's)."""
    m = trimesh.load(path, process=False)
    tri = np.round(m.triangles, 9).tolist()
    normals = np.round(m.face_normals, 9).tolist()
    return sorted((tuple(sorted(map(tuple, t))), tuple(n)) for t, n in zip(tri, normals))


@pytest.mark.parametrize("name", SAME_BOX)
def test_odd_files_of_the_box_load_as_a_box_of_the_run(written, tmp_path, name):
    """What these files differ in (index style, winding, references to other files) is
    gone once loaded: the surface of a box the workflow run processes, so every later
    stage gives what it gives."""
    ref = SAME_BOX[name]
    assert RUN[ref]["expect"] == "ok" and not CASES[name]["workflow"]
    objects, _ = discovery.discover(str(written))
    st = _first_stage(Path(objects[name]), tmp_path / "odd")
    want = _first_stage(Path(objects[ref]), tmp_path / "ref")
    assert st["status"] == want["status"] == "ok"
    assert st["volume"] == want["volume"] > 0
    assert _triangles(tmp_path / "odd" / "loaded.ply") == \
        _triangles(tmp_path / "ref" / "loaded.ply")


def _user(table):
    return [q for q in pq.read_table(table).to_pylist() if q["source"].startswith("user")]


@pytest.mark.parametrize("name", [n for n in CASES if n.startswith("q_")])
def test_a_bad_discrete_query_file_is_noted_and_the_graph_is_kept(written, good_box, name):
    case = CASES[name]
    user = written / f"{name}.queries.csv"
    out = _stages.discrete(good_box, good_box["cfg"], user_queries=str(user), tag=f"-{name}")
    st = _stages.status(out["plan.json"])
    assert st["status"] == "ok"
    said = [st.get("user_query_error") or ""] + [
        q["reason"] or "" for q in _user(out["queries.parquet"])]
    assert any(case["words"] in s for s in said), said
    assert all(not q["found"] for q in _user(out["queries.parquet"]))
    if st["user_query_error"]:
        assert st["user_query_error"].startswith(str(user)), st["user_query_error"]
    # the random queries are answered all the same
    rows = pq.read_table(out["queries.parquet"]).to_pylist()
    assert [q["source"] for q in rows if not q["source"].startswith("user")] == \
        ["random"] * good_box["cfg"]["plans"]["queries"]


@pytest.mark.parametrize("name", [n for n in CASES if n.startswith("fq_")])
def test_a_bad_facet_query_file_is_noted_and_the_graph_is_kept(written, good_box, name):
    case = CASES[name]
    outs = _stages.continuous(good_box, good_box["cfg"],
                              user_queries=str(written / f"{name}.facet_queries.csv"),
                              tag=f"-{name}")
    stats = pq.read_table(outs["facet_stats"]).to_pylist()[0]
    said = [stats["facet_user_query_error"] or ""] + [
        q["reason"] or "" for q in _user(outs["facet_queries"])]
    assert any(case["words"] in s for s in said), said
    assert all(not q["found"] for q in _user(outs["facet_queries"]))
    for table in ("facet_nodes", "facet_edges"):
        assert _contents(outs[table]) == _contents(good_box["continuous"][table]), table


def test_loaders_never_open_the_sentinels(tmp_path):
    """Every corpus file through its loader, in this process, under an audit hook."""
    folder = tmp_path / "a" / "data"
    cases = corpus.write(folder)
    opened = []

    def hook(event, args):
        if event == "open" and args and isinstance(args[0], (str, bytes, os.PathLike)):
            opened.append(os.fsdecode(args[0]))

    sys.addaudithook(hook)  # stays for the session; it only records
    outcome = {}
    for case in cases:
        if case["expect"] != "rejected" and not case["name"].startswith(("mtllib", "gltf")):
            continue
        for file in case["files"]:
            if not formats.is_object(file) or file == "two_million_faces.stl":
                continue
            try:
                if formats.is_polygon(file):
                    polygon.read_polygon(folder / file)
                else:
                    mesh.load_object(folder / file)
                outcome[file] = "ok"
            except (ObjectError, PolygonError) as exc:
                outcome[file] = str(exc)
    leaked = [p for p in opened if os.path.basename(p) in corpus.SENTINELS]
    assert leaked == []
    assert any("secret" in p for p in [c for c in outcome.values()]), outcome
    for file in ("gltf_buffer_outside.gltf", "glb_buffer_outside.glb",
                 "gltf_buffer_absolute.gltf"):
        assert "outside its folder" in outcome[file], outcome[file]
    for file in ("mtllib_outside.obj", "mtllib_absolute.obj", "gltf_image_outside.gltf"):
        assert outcome[file] == "ok", outcome[file]
    assert np.all([os.path.exists(tmp_path / s) for s in corpus.SENTINELS])


# --------------------------------------------------------------------------- the run


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus")
    ws = Workspace(root / "work")
    corpus.write(ws.dataset, workflow_only=True)
    hook = root / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(AUDIT)
    log = root / "opened.log"
    env = {"PYTHONPATH": os.pathsep.join([str(hook), os.environ.get("PYTHONPATH", "")]),
           "REGRASP_AUDIT_LOG": str(log), "REGRASP_AUDIT_NAMES": ",".join(corpus.SENTINELS)}
    with pytest.MonkeyPatch.context() as mp:
        for k, v in env.items():
            mp.setenv(k, v)
        ws.proc = ws.snakemake("--cores", 2)
    ws.opened = log.read_text().splitlines() if log.exists() else []
    return ws


@pytest.mark.slow
def test_the_run_finishes_and_names_every_rejection(run):
    assert run.proc.returncode == 0, _tail(run.proc)
    rejected = [n for n, c in RUN.items() if c["expect"] in ("rejected", "problem")]
    processed = [n for n, c in RUN.items() if c["expect"] == "ok"]
    assert f"{len(processed)} object(s) processed, {len(rejected)} rejected" in run.proc.stderr
    for name in rejected:
        assert f"rejected {name}: " in run.proc.stderr, name


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n, c in RUN.items() if c["expect"] == "rejected"])
def test_rejected_with_a_one_line_reason_naming_the_file_and_empty_valid_tables(run, name):
    case = CASES[name]
    row = run.summary()[name]
    assert row["status"] == "rejected", row
    assert "\n" not in row["reason"]
    assert case["words"] in row["reason"], row["reason"]
    assert any(f in row["reason"] for f in case["files"]), row["reason"]
    assert row["n_grasps"] is None and row["contacts"] is None
    tables = POLYGON_TABLES if formats.is_polygon(next(iter(case["files"]))) else TABLES
    for table in tables:
        t = pq.read_table(run.table(table, name))
        assert t.num_rows == 0, table
        for col, typ in TYPES[table].items():
            if table == "stats" and col not in t.schema.names:
                continue
            assert t.schema.field(col).type == typ, (name, table, col)
    if tables is TABLES:  # a polygon has no discrete chain, so no picture
        assert (run.results / "report" / "objects" / f"{name}.png").exists()


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n, c in RUN.items() if c["expect"] == "ok"])
def test_odd_but_valid_inputs_are_processed(run, name):
    case = CASES[name]
    row = run.summary()[name]
    assert row["status"] == "ok", row
    assert row["n_grasps"] > 0 and row["facet_status"] == "ok", row
    if name == "queries_both":
        status = run.status(name)
        user = _user(run.table("queries", name))
        said = [status.get("user_query_error") or ""] + [q["reason"] or "" for q in user]
        assert any(case["words"] in s for s in said), said
        stats = pq.read_table(run.table("facet_stats", name)).to_pylist()[0]
        fuser = _user(run.table("facet_queries", name))
        said = [stats["facet_user_query_error"] or ""] + [q["reason"] or "" for q in fuser]
        assert any("from the object's boundary" in s for s in said), said
        assert not any(q["found"] for q in user + fuser)
    elif case["words"]:
        notes = " ".join(run.status(name, "load").get("notes", []))
        assert case["words"] in notes, notes


@pytest.mark.slow
def test_name_problems_run_no_job_and_dot_files_are_not_objects(run):
    rows = run.summary()
    for name, case in RUN.items():
        if case["expect"] == "problem":
            assert rows[name]["status"] == "rejected" and case["words"] in rows[name]["reason"]
            assert all(f in rows[name]["reason"] for f in case["files"]), rows[name]["reason"]
            assert not (run.results / "objects" / name).exists()
        if case["expect"] == "skipped":
            assert name not in rows and name.lstrip(".") not in rows


@pytest.mark.slow
def test_query_files_leave_the_graph_as_it_is(run):
    """The box with query files beside it has the good box's contacts, grasps and facets."""
    for table in ("contacts", "grasps", "facets", "facet_nodes", "facet_edges"):
        assert _contents(run.table(table, "queries_both")) == _contents(
            run.table(table, "good_box")), table


@pytest.mark.slow
def test_the_good_object_has_the_tables_of_its_stages_run_alone(run, good_box):
    """The corpus costs the good box nothing: its tables are those of its stages run in
    this process on its file alone (which also shows that tests/_stages.py runs the stages
    as the workflow does)."""
    alone = {"contacts": good_box["contacts.parquet"], "grasps": good_box["grasps.parquet"],
             "sweep": good_box["sweep.parquet"], "stats": good_box["stats.parquet"],
             "queries": good_box["queries.parquet"], "plans": good_box["plans.parquet"],
             "plan_paths": good_box["plan_paths.parquet"],
             "facets": good_box["facets.parquet"]}
    alone.update({t: good_box["continuous"][t] for t in TABLES if t.startswith("facet_")})
    assert set(alone) == set(TABLES)
    for table in TABLES:
        assert _contents(run.table(table, "good_box")) == _contents(alone[table]), table
    assert pq.read_table(run.table("contacts", "good_box")).num_rows == \
        good_box["cfg"]["contacts"]["count"]


@pytest.mark.slow
def test_nothing_half_written_and_every_table_readable(run):
    assert _temp_files(run.results) == []
    for rel in _parquet_files(run.results):
        pq.read_table(run.results / rel)


@pytest.mark.slow
def test_no_job_opens_a_file_outside_the_dataset_folder(run):
    assert run.opened == []
    outside = Path(run.dataset).resolve().parents[1]
    assert all((outside / s).exists() for s in corpus.SENTINELS)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["tiny", "huge_coordinates"])
def test_a_box_in_odd_units_finds_what_the_box_finds(run, name):
    """A box 1e-9 or 1e30 across (every stage works in a frame of unit size where a library
    has absolute tolerances) finds the reference box's grasps, slides and facet graph."""
    rows = run.summary()
    keys = ("n_grasps", "n_edges", "n_components", "facets", "slide1_edges", "slide_plans",
            "found", "facet_nodes", "facet_edges", "facet_found")
    assert {k: rows[name][k] for k in keys} == {k: rows["good_box"][k] for k in keys}


@pytest.mark.slow
def test_every_job_of_the_corpus_peaks_under_its_declared_memory(run):
    """The 2 M-face sphere and the odd files too: each job's measured max_rss is at most
    90 % of the mem_mb it declared."""
    jobs = _declared(run.proc.output)
    assert len(jobs) >= 9 * len([c for c in RUN.values() if c["expect"] in ("ok", "rejected")])
    over = []
    for bench, (rule, _, mem, _) in jobs.items():
        rss = float((run.root / bench).read_text().splitlines()[1].split("\t")[2])
        if rss > MEM_MARGIN * mem:
            over.append((bench, rss, mem))
    assert not over, over
