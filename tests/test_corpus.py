"""The bad-input corpus (tests/corpus.py) through the whole workflow.

One run over every case: each object ends rejected with its reason, or processed; the run
finishes; the good objects' tables equal those of a run without the corpus; nothing
half-written is left; and no job of the run opens a file outside the dataset folder (every
job process carries an audit hook that logs what it opens).
"""

import os
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import corpus
from regrasp import formats, mesh, polygon
from regrasp.errors import ObjectError, PolygonError
from test_workflow import (MEM_MARGIN, POLYGON_TABLES, TABLES, Workspace, _contents, _declared,
                           _parquet_files, _tail, _temp_files)

CASES = {c["name"]: c for c in corpus.cases()}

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


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus")
    ws = Workspace(root / "work")
    corpus.write(ws.dataset)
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
    ref = Workspace(root / "reference")
    (ref.dataset / "good_box.stl").write_bytes(CASES["good_box"]["files"]["good_box.stl"])
    ref.run()
    ws.reference = ref
    return ws


@pytest.mark.slow
def test_the_corpus_has_forty_cases_and_every_kind():
    assert len(CASES) >= 40
    kinds = {c["expect"] for c in CASES.values()}
    assert kinds == {"ok", "rejected", "problem", "skipped"}


@pytest.mark.slow
def test_the_run_finishes_and_names_every_rejection(run):
    assert run.proc.returncode == 0, _tail(run.proc)
    rejected = [n for n, c in CASES.items() if c["expect"] in ("rejected", "problem")]
    processed = [n for n, c in CASES.items() if c["expect"] == "ok"]
    assert f"{len(processed)} object(s) processed, {len(rejected)} rejected" in run.proc.stderr
    for name in rejected:
        assert f"rejected {name}: " in run.proc.stderr, name


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n, c in CASES.items() if c["expect"] == "rejected"])
def test_rejected_with_a_one_line_reason_naming_the_file(run, name):
    case = CASES[name]
    row = run.summary()[name]
    assert row["status"] == "rejected", row
    assert "\n" not in row["reason"]
    assert case["words"] in row["reason"], row["reason"]
    assert any(f in row["reason"] for f in case["files"]), row["reason"]
    tables = POLYGON_TABLES if formats.is_polygon(next(iter(case["files"]))) else TABLES
    for table in tables:
        assert pq.read_table(run.table(table, name)).num_rows == 0, table


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n, c in CASES.items() if c["expect"] == "ok"])
def test_odd_but_valid_inputs_are_processed(run, name):
    case = CASES[name]
    row = run.summary()[name]
    assert row["status"] == "ok", row
    assert row["n_grasps"] > 0 and row["facet_status"] == "ok", row
    words = case["words"]
    if words and name.startswith("q_"):
        status = run.status(name)
        user = [q for q in pq.read_table(run.table("queries", name)).to_pylist()
                if q["source"].startswith("user")]
        said = [status.get("user_query_error") or ""] + [q["reason"] or "" for q in user]
        assert any(words in s for s in said), said
        assert all(not q["found"] for q in user)
    elif words and name.startswith("fq_"):
        stats = pq.read_table(run.table("facet_stats", name)).to_pylist()[0]
        user = [q for q in pq.read_table(run.table("facet_queries", name)).to_pylist()
                if q["source"].startswith("user")]
        said = [stats["facet_user_query_error"] or ""] + [q["reason"] or "" for q in user]
        assert any(words in s for s in said), said
        assert all(not q["found"] for q in user)
    elif words:
        notes = " ".join(run.status(name, "load").get("notes", []))
        assert words in notes, notes


@pytest.mark.slow
def test_name_problems_run_no_job_and_dot_files_are_not_objects(run):
    rows = run.summary()
    for name, case in CASES.items():
        if case["expect"] == "problem":
            assert rows[name]["status"] == "rejected" and case["words"] in rows[name]["reason"]
            assert all(f in rows[name]["reason"] for f in case["files"]), rows[name]["reason"]
            assert not (run.results / "objects" / name).exists()
        if case["expect"] == "skipped":
            assert name not in rows and name.lstrip(".") not in rows


@pytest.mark.slow
def test_query_files_leave_the_graph_as_it_is(run):
    """A box with any query file beside it has the good box's contacts, grasps and facets."""
    same = ("contacts", "grasps", "facets", "facet_nodes", "facet_edges")
    for name in CASES:
        if name.startswith(("q_", "fq_")):
            for table in same:
                assert _contents(run.table(table, name)) == _contents(
                    run.table(table, "good_box")), (name, table)


@pytest.mark.slow
def test_the_good_object_has_the_tables_of_a_run_without_the_corpus(run):
    for table in TABLES:
        assert _contents(run.table(table, "good_box")) == _contents(
            run.reference.table(table, "good_box")), table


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
    assert len(jobs) >= 300
    over = []
    for bench, (rule, _, mem, _) in jobs.items():
        rss = float((run.root / bench).read_text().splitlines()[1].split("\t")[2])
        if rss > MEM_MARGIN * mem:
            over.append((bench, rss, mem))
    assert not over, over
