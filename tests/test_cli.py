"""Command line (docs/design.md §8): ``regrasp graph`` and ``regrasp plan``.

Most cases drive :func:`regrasp.cli.main` in-process; a few run the real
console script in a subprocess.
"""

import itertools
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, shortest_path

from regrasp import cli, constants
from regrasp.grasp import closure, contact
from regrasp.geometry import shapes
from regrasp.pipeline.io import tables

GRASPS_TYPES = {"grasp": pa.int64(), "points": pa.list_(pa.int32()),
                "component": pa.int32(), "score": pa.float64(), "mu_min": pa.float64()}
STATS_FIRST = ["n_points", "n_grasps", "n_edges", "n_components", "largest_component",
               "fc_tests"]
QUERIES_TYPES = {"query": pa.int32(), "start": pa.list_(pa.int32()),
                 "goal": pa.list_(pa.int32()), "found": pa.bool_(), "switches": pa.int32(),
                 "reason": pa.string()}
PLANS_TYPES = {"query": pa.int32(), "step": pa.int32(), "action": pa.string(),
               "release": pa.int32(), "place": pa.int32(), "points": pa.list_(pa.int32()),
               "score": pa.float64(), "slide_from": pa.list_(pa.int32()),
               "slide_to": pa.list_(pa.int32()), "path": pa.int32()}

# the box of shapes.mesh("box") is centred at the origin; the frame goes in the
# table's metadata (the LP depth is frame-invariant, so it must not matter)
BOX_CENTER, BOX_RADIUS = np.zeros(3), 1.3


# ---------------------------------------------------------------------------
# helpers


def run(argv, capsys):
    """``regrasp ARGV`` in-process: (exit code, stdout, stderr)."""
    capsys.readouterr()
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as exc:  # argparse errors
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def console_script():
    exe = Path(sys.executable).parent / "regrasp"
    if not exe.exists():  # pragma: no cover - not an installed environment
        pytest.skip("console script 'regrasp' not installed next to the interpreter")
    return str(exe)


def contacts(kind):
    """(points, normals, center, radius) of the test contact sets."""
    if kind == "box":
        p, n = shapes.sample_shape("box", 14, seed=0)
        return p, n, BOX_CENTER, BOX_RADIUS
    if kind == "lshape":
        p, n, _ = shapes.sample_polygon(shapes.polygon("lshape"), 12, seed=0)
        return p, n, None, None
    raise KeyError(kind)


def write_contacts(path, kind):
    p, n, c, r = contacts(kind)
    tables.write_table(tables.contacts_table(p, n, center=c, radius=r), path)
    return path


_REFERENCE = {}


def reference(kind, mu, cone_edges):
    """Brute force: every d-subset through the reference LP. (grasps, depth)."""
    key = (kind, mu, cone_edges)
    if key not in _REFERENCE:
        p, n, c, r = contacts(kind)
        d = 4 if p.shape[1] == 3 else 3
        w = contact.primitive_wrenches(p, n, mu=mu, edges=cone_edges, margin=constants.MARGIN,
                                       center=c, radius=r)
        combos = np.array(list(itertools.combinations(range(len(p)), d)), dtype=np.int64)
        fc, depth = closure.fc_reference_batch(w, combos)
        _REFERENCE[key] = combos[fc], depth[fc]
    return _REFERENCE[key]


def types(schema):
    return {f.name: f.type for f in schema}


def read_graph(folder):
    gt = pq.read_table(os.path.join(folder, "grasps.parquet"))
    st = pq.read_table(os.path.join(folder, "stats.parquet")).to_pylist()
    return gt, st


def grasp_rows(gt):
    d = len(gt["points"][0].as_py()) if gt.num_rows else 4
    return tables.list_column_to_array(gt["points"], d)


def brute_graph(grasps, n):
    """Adjacency (sharing d - 1 contacts), components and switch distances."""
    k, d = grasps.shape
    member = np.zeros((k, n), np.int64)
    member[np.repeat(np.arange(k), d), grasps.ravel()] = 1
    adj = (member @ member.T) == d - 1
    np.fill_diagonal(adj, False)
    m = csr_matrix(adj)
    _, labels = connected_components(m, directed=False)
    dist = shortest_path(m, directed=False, unweighted=True)
    return adj, labels, dist


def same_partition(a, b):
    a, b = np.asarray(a), np.asarray(b)
    pairs = set(zip(a.tolist(), b.tolist()))
    return len(pairs) == len(set(a.tolist())) == len(set(b.tolist()))


# ---------------------------------------------------------------------------
# fixtures


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    write_contacts(root / "box.parquet", "box")
    write_contacts(root / "lshape.parquet", "lshape")
    return root


@pytest.fixture(scope="module")
def graph_dir(workdir):
    """graph_dir(kind, mu, cone_edges): a folder written by 'regrasp graph' (cached)."""
    made = {}

    def make(kind, mu=constants.MU, cone_edges=constants.CONE_EDGES):
        key = (kind, mu, cone_edges)
        if key not in made:
            out = workdir / f"graph-{kind}-{mu}-{cone_edges}"
            rc = cli.main(["graph", str(workdir / f"{kind}.parquet"), "--out", str(out),
                           "--mu", str(mu), "--cone-edges", str(cone_edges)])
            assert rc == 0
            made[key] = out
        return made[key]
    return make


@pytest.fixture
def box_dir(graph_dir, tmp_path):
    """A private copy of the box graph (plan writes into the folder)."""
    return Path(shutil.copytree(graph_dir("box"), tmp_path / "box"))


@pytest.fixture
def lshape_split_dir(graph_dir, tmp_path):
    """The L-shape graph at mu = 0.1: two components (12 + 4 grasps)."""
    return Path(shutil.copytree(graph_dir("lshape", 0.1), tmp_path / "lshape"))


# ---------------------------------------------------------------------------
# graph


# slow: over 10 s (fast suite under 3 minutes); CI runs it
@pytest.mark.slow
@pytest.mark.parametrize("kind, mu, cone_edges", [
    ("box", 0.5, 8),
    ("box", 0.5, 3),
    ("box", 0.3, 8),
    ("lshape", 0.5, 8),
    ("lshape", 0.1, 8),
])
def test_graph_matches_brute_force(graph_dir, kind, mu, cone_edges):
    folder = graph_dir(kind, mu, cone_edges)
    assert sorted(os.listdir(folder)) == ["grasps.parquet", "stats.parquet"]
    gt, st = read_graph(folder)
    p, _, _, _ = contacts(kind)
    n, dim = p.shape
    d = 4 if dim == 3 else 3

    # documented columns and types
    assert gt.column_names == list(GRASPS_TYPES)
    assert types(gt.schema) == GRASPS_TYPES
    assert len(st) == 1
    stats = st[0]
    assert list(stats)[:len(STATS_FIRST)] == STATS_FIRST
    assert stats["seconds"] >= 0  # the command line's tables keep their time

    # the grasps are exactly the brute-force FC subsets, in lexicographic order
    ref, depth = reference(kind, mu, cone_edges)
    assert len(ref) > 0
    rows = grasp_rows(gt)
    assert rows.shape == (len(ref), d)
    np.testing.assert_array_equal(rows, ref)
    assert gt["grasp"].to_pylist() == list(range(len(ref)))
    np.testing.assert_allclose(gt["score"].to_numpy(), depth, rtol=0, atol=1e-7)

    # components and counts agree with the brute-force switching graph
    adj, labels, _ = brute_graph(rows, n)
    comp = gt["component"].to_numpy()
    assert same_partition(comp, labels)
    sizes = np.bincount(comp)
    assert (np.diff(sizes) <= 0).all()  # 0 is the largest
    assert stats["n_points"] == n
    assert stats["n_grasps"] == len(ref)
    assert stats["n_edges"] == int(adj.sum()) // 2
    assert stats["n_components"] == len(sizes)
    assert stats["largest_component"] == sizes.max()
    # LP tests plus subsets pruned by the force condition cover every subset
    assert stats["fc_tests"] + stats["pruned"] == len(list(itertools.combinations(range(n), d)))

    # the parameters used are recorded
    assert stats["mu"] == mu and stats["dim"] == dim
    assert stats["cone_edges"] == (cone_edges if dim == 3 else 2)
    assert stats["margin"] == constants.MARGIN
    params = tables.read_params(folder / "grasps.parquet")
    assert params["mu"] == mu and params["n_points"] == n
    assert params["source"] == os.path.abspath(folder.parent / f"{kind}.parquet")


def test_graph_parameters_change_the_result(graph_dir):
    def grasp_set(*key):
        return {tuple(r) for r in grasp_rows(read_graph(graph_dir(*key))[0]).tolist()}

    base = grasp_set("box", 0.5, 8)
    assert grasp_set("box", 0.5, 3) < base  # an inscribed 3-pyramid is smaller
    assert grasp_set("box", 0.3, 8) < base  # so is a narrower cone
    assert grasp_set("lshape", 0.1, 8) < grasp_set("lshape", 0.5, 8)


def test_graph_frictionless_3d_has_no_grasps(graph_dir):
    # four frictionless contacts give four wrenches: too few to span R^6
    gt, st = read_graph(graph_dir("box", 0.0, 8))
    assert gt.num_rows == 0 and types(gt.schema) == GRASPS_TYPES
    assert st[0]["n_grasps"] == 0 and st[0]["n_edges"] == 0 and st[0]["mu"] == 0.0


def test_graph_prints_a_summary(workdir, tmp_path, capsys):
    rc, out, err = run(["graph", workdir / "lshape.parquet", "--out", tmp_path / "g"], capsys)
    assert rc == 0 and err == ""
    ref, _ = reference("lshape", constants.MU, constants.CONE_EDGES)
    assert out.startswith(f"{len(ref)} FC grasps of 12 contacts")


def test_graph_dim_2_of_a_3d_table(workdir, tmp_path, capsys):
    # --dim 2 keeps x, y and nx, ny: the same as a 2D table of those columns
    p, n, _, _ = contacts("box")
    flat = tmp_path / "flat.parquet"
    keep = np.linalg.norm(n[:, :2], axis=1) > 0.5  # side faces only
    tables.write_table(tables.contacts_table(p[keep, :2], n[keep, :2]), flat)
    rc1, _, _ = run(["graph", flat, "--out", tmp_path / "a"], capsys)
    sub = tmp_path / "sub.parquet"
    tables.write_table(tables.contacts_table(p[keep], n[keep]), sub)
    rc2, _, _ = run(["graph", sub, "--out", tmp_path / "b", "--dim", "2"], capsys)
    assert rc1 == rc2 == 0
    a, b = read_graph(tmp_path / "a")[0], read_graph(tmp_path / "b")[0]
    assert a.num_rows > 0
    assert a.equals(b)


# ---------------------------------------------------------------------------
# plan


def check_plans(folder, objective="switches"):
    """Every invariant of queries.parquet and plans.parquet against grasps.parquet."""
    gt, _ = read_graph(folder)
    qt = pq.read_table(folder / "queries.parquet")
    pt = pq.read_table(folder / "plans.parquet")
    assert qt.column_names[:len(QUERIES_TYPES)] == list(QUERIES_TYPES)
    assert {k: v for k, v in types(qt.schema).items() if k in QUERIES_TYPES} == QUERIES_TYPES
    assert pt.column_names == list(PLANS_TYPES)
    assert types(pt.schema) == PLANS_TYPES

    rows = grasp_rows(gt)
    k, d = rows.shape
    n = tables.read_params(folder / "grasps.parquet")["n_points"]
    index = {tuple(r): i for i, r in enumerate(rows.tolist())}
    score = gt["score"].to_numpy()
    comp = gt["component"].to_numpy()
    _, _, dist = brute_graph(rows, n)

    queries = qt.to_pylist()
    steps = pt.to_pylist()
    assert [q["query"] for q in queries] == list(range(len(queries)))
    by_query = {}
    for s in steps:
        by_query.setdefault(s["query"], []).append(s)
    assert set(by_query) <= {q["query"] for q in queries if q["found"]}

    for q in queries:
        s, g = index[tuple(q["start"])], index[tuple(q["goal"])]
        if not q["found"]:
            assert "component" in q["reason"]
            assert comp[s] != comp[g] and np.isinf(dist[s, g])
            assert q["switches"] is None
            assert q["query"] not in by_query
            continue
        assert not q["reason"]
        plan = by_query[q["query"]]
        assert [r["step"] for r in plan] == list(range(len(plan)))
        assert q["switches"] == len(plan) - 1
        first = plan[0]
        assert first["action"] == "start"
        assert first["release"] is None and first["place"] is None
        assert first["points"] == q["start"]
        assert plan[-1]["points"] == q["goal"]
        for prev, row in zip(plan, plan[1:]):
            assert row["action"] == "switch"
            assert row["release"] in prev["points"]
            assert row["place"] not in prev["points"]
            assert row["points"] == sorted(set(prev["points"]) - {row["release"]}
                                           | {row["place"]})
            assert len(set(prev["points"]) & set(row["points"])) == d - 1
        for row in plan:
            assert tuple(row["points"]) in index  # every grasp is FC
            assert row["score"] == score[index[tuple(row["points"])]]
        if objective == "switches":
            assert q["switches"] == dist[s, g]  # the fewest switches
    return qt, pt


def without_timing(table):
    return table.drop_columns([c for c in ("seconds",) if c in table.column_names])


@pytest.mark.parametrize("objective", ["switches", "widest"])
def test_plan_random_queries(box_dir, capsys, objective):
    rc, out, err = run(["plan", box_dir, "--random", 10, "--seed", 4,
                        "--objective", objective], capsys)
    assert rc == 0 and err == ""
    assert out.strip() == "10 queries, 10 found"  # the box graph is connected
    qt, pt = check_plans(box_dir, objective)
    assert qt.num_rows == 10
    assert max(pt["step"].to_pylist()) >= 1  # some plans actually switch
    assert tables.read_params(box_dir / "queries.parquet")["seed"] == 4


def test_plan_keeps_the_hand_constraints_and_names_a_broken_one(box_dir, capsys, tmp_path):
    """--hand: random queries among the grasps that keep the constraints, every plan grasp
    and landing keeping them; a given start on the table is not found, with the reason."""
    hand = tmp_path / "box.hand.yaml"
    hand.write_text("table: {up: [0, 0, 1], clearance: 0.05}\nkeep_out: [[0, 1, 0, 0.55]]\n")
    rc, out, err = run(["plan", box_dir, "--random", 6, "--hand", hand], capsys)
    assert rc == 0, err
    q = pq.read_table(box_dir / "queries.parquet").to_pandas()
    p = pq.read_table(box_dir / "plans.parquet").to_pandas()
    source = tables.read_params(box_dir / "grasps.parquet")["source"]
    pts = pq.read_table(source).to_pandas()[["x", "y", "z"]].to_numpy()
    floor = pts[:, 2].min() + 0.05 * np.linalg.norm(np.ptp(pts, axis=0))
    assert q.found.any()
    prev = {}
    for row in p.itertuples():
        for c in list(row.points) + ([int(row.place)] if row.action == "switch" else []):
            assert pts[c, 2] >= floor and pts[c, 1] <= 0.55, row
        prev[row.query] = row.points
    # a start with a finger on the table's side
    low = [g for g in _fc_grasps(box_dir) if (pts[list(g), 2] < floor).any()
           and (pts[list(g), 1] <= 0.55).all()][0]
    goal = q.start[q.found].iloc[0]
    rc, _, err = run(["plan", box_dir, "--start", ",".join(map(str, low)), "--goal",
                      ",".join(map(str, goal)), "--hand", hand], capsys)
    assert rc == 0, err
    q = pq.read_table(box_dir / "queries.parquet").to_pandas()
    assert not q.found[0] and "breaks a hand constraint" in q.reason[0]
    assert "hand.table" in q.reason[0] and "finger" in q.reason[0]
    bad = tmp_path / "bad.hand.yaml"
    bad.write_text("min_separation: 2")
    rc, _, err = run(["plan", box_dir, "--random", 2, "--hand", bad], capsys)
    assert rc == 2 and str(bad) in err and "hand.min_separation" in err, err


def _fc_grasps(folder):
    return [tuple(g) for g in pq.read_table(folder / "grasps.parquet")["points"].to_pylist()]


def test_plan_random_is_seeded(box_dir, capsys):
    def tables_of(seed):
        assert run(["plan", box_dir, "--random", 8, "--seed", seed], capsys)[0] == 0
        return (without_timing(pq.read_table(box_dir / "queries.parquet")),
                pq.read_table(box_dir / "plans.parquet"))

    q1, p1 = tables_of(11)
    q2, p2 = tables_of(11)
    assert q1.equals(q2) and p1.equals(p2)
    q3, _ = tables_of(12)
    assert not q1.equals(q3)


def test_plan_random_across_components(lshape_split_dir, capsys):
    rc, out, _ = run(["plan", lshape_split_dir, "--random", 12, "--seed", 1], capsys)
    assert rc == 0
    qt, _ = check_plans(lshape_split_dir)
    found = qt["found"].to_pylist()
    # the first half stays within a component, the second half crosses
    assert found == [True] * 6 + [False] * 6
    assert out.strip() == "12 queries, 6 found"


def test_plan_random_zero_and_empty_graph(graph_dir, tmp_path, capsys):
    folder = Path(shutil.copytree(graph_dir("box", 0.0, 8), tmp_path / "empty"))
    rc, out, _ = run(["plan", folder, "--random", 5], capsys)
    assert rc == 0 and out.strip() == "0 queries, 0 found"
    qt = pq.read_table(folder / "queries.parquet")
    pt = pq.read_table(folder / "plans.parquet")
    assert qt.num_rows == pt.num_rows == 0
    assert types(pt.schema) == PLANS_TYPES


def _far_pair(kind, mu=constants.MU, cone_edges=constants.CONE_EDGES):
    """Two reference FC grasps in one component, as far apart as possible."""
    ref, _ = reference(kind, mu, cone_edges)
    n = len(contacts(kind)[0])
    _, _, dist = brute_graph(ref, n)
    dist = np.where(np.isinf(dist), -1, dist)
    s, g = np.unravel_index(np.argmax(dist), dist.shape)
    return ref[s].tolist(), ref[g].tolist(), int(dist[s, g])


def test_plan_start_goal(box_dir, capsys):
    start, goal, switches = _far_pair("box")
    assert switches >= 2
    rc, out, err = run(["plan", box_dir, "--start", ",".join(map(str, start[::-1])),
                        "--goal", ",".join(map(str, goal)), "--objective", "switches"], capsys)
    assert rc == 0 and err == "" and out.strip() == "1 queries, 1 found"
    qt, pt = check_plans(box_dir)
    q = qt.to_pylist()
    assert len(q) == 1
    assert q[0]["start"] == start and q[0]["goal"] == goal  # ids in any order
    assert q[0]["found"] and q[0]["switches"] == switches
    assert pt.num_rows == switches + 1
    assert tables.read_params(box_dir / "plans.parquet")["seed"] is None


def test_plan_start_equals_goal(box_dir, capsys):
    ref, _ = reference("box", constants.MU, constants.CONE_EDGES)
    ids = ",".join(map(str, ref[7]))
    assert run(["plan", box_dir, "--start", ids, "--goal", ids], capsys)[0] == 0
    qt, pt = check_plans(box_dir)
    assert qt["switches"].to_pylist() == [0]
    assert pt["action"].to_pylist() == ["start"]


def test_plan_start_goal_2d_across_components(lshape_split_dir, capsys):
    gt, _ = read_graph(lshape_split_dir)
    rows, comp = grasp_rows(gt), gt["component"].to_numpy()
    a, b = rows[comp == 0][0], rows[comp == 1][0]
    rc, out, _ = run(["plan", lshape_split_dir, "--start", ",".join(map(str, a)),
                      "--goal", ",".join(map(str, b))], capsys)
    assert rc == 0 and out.strip() == "1 queries, 0 found"
    qt, pt = check_plans(lshape_split_dir)
    assert qt["found"].to_pylist() == [False]
    assert pt.num_rows == 0


# ---------------------------------------------------------------------------
# bad input: exit code 2, one line on stderr naming the problem, no traceback


def assert_user_error(rc, err, *needles, usage=False):
    assert rc == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    errors = [ln for ln in lines if "error:" in ln]
    assert len(errors) == 1, err
    # argument errors too are one line, ending with a pointer to --help
    assert len(lines) == 1, err
    if usage:
        assert "--help" in lines[0]
    line = errors[0]
    assert line.startswith("regrasp ")
    for needle in needles:
        assert needle in line, (needle, line)


def _bad_contacts(tmp_path, kind="box", **change):
    p, n, _, _ = contacts(kind)
    p, n = p.copy(), n.copy()
    if "point_nan" in change:
        p[change["point_nan"], 1] = np.nan
    if "zero_normal" in change:
        n[change["zero_normal"]] = 0.0
    if "count" in change:
        p, n = p[:change["count"]], n[:change["count"]]
    if "same_point" in change:
        p[:] = change["same_point"]
    path = tmp_path / "bad.parquet"
    tables.write_table(tables.contacts_table(p, n), path)
    return path


def test_graph_missing_contacts_file(tmp_path, capsys):
    path = tmp_path / "nowhere.parquet"
    rc, out, err = run(["graph", path, "--out", tmp_path / "g"], capsys)
    assert_user_error(rc, err, str(path), "no such file")
    assert not (tmp_path / "g").exists()


def test_graph_not_parquet(tmp_path, capsys):
    path = tmp_path / "contacts.parquet"
    path.write_text("point,x,y,z\n0,1,2,3\n")
    rc, _, err = run(["graph", path, "--out", tmp_path / "g"], capsys)
    assert_user_error(rc, err, str(path), "not a readable Parquet file")


def test_graph_missing_columns(tmp_path, capsys):
    p, n, _, _ = contacts("box")
    path = tmp_path / "c.parquet"
    pq.write_table(tables.contacts_table(p, n).drop_columns(["ny"]), path)
    rc, _, err = run(["graph", path, "--out", tmp_path / "g"], capsys)
    assert_user_error(rc, err, str(path), "missing column", "ny")


@pytest.mark.parametrize("change, needles", [
    ({"point_nan": 5}, ("non-finite", "contact 5")),
    ({"zero_normal": 3}, ("zero length", "contact 3")),
    ({"count": 3}, ("at least 4 contacts", "has 3")),
])
def test_graph_bad_contacts_3d(tmp_path, capsys, change, needles):
    path = _bad_contacts(tmp_path, **change)
    rc, _, err = run(["graph", path, "--out", tmp_path / "g"], capsys)
    assert_user_error(rc, err, str(path), *needles)
    assert not (tmp_path / "g" / "grasps.parquet").exists()


def test_graph_too_few_contacts_2d(tmp_path, capsys):
    path = _bad_contacts(tmp_path, kind="lshape", count=2)
    rc, _, err = run(["graph", path, "--out", tmp_path / "g"], capsys)
    assert_user_error(rc, err, str(path), "at least 3 contacts", "has 2")


def test_graph_all_contacts_at_one_point(tmp_path, capsys):
    # a point whose mean is exact: the radius is exactly 0
    path = _bad_contacts(tmp_path, same_point=[0.25, -0.5, 0.125])
    rc, _, err = run(["graph", path, "--out", tmp_path / "g"], capsys)
    assert_user_error(rc, err, "radius", "one point")


def test_graph_all_contacts_at_one_inexact_point(tmp_path, capsys):
    p, _, _, _ = contacts("box")
    path = _bad_contacts(tmp_path, same_point=p[0])
    rc, _, err = run(["graph", path, "--out", tmp_path / "g"], capsys)
    assert_user_error(rc, err, "radius", "one point")


def test_graph_dim_3_of_a_2d_table(workdir, tmp_path, capsys):
    rc, _, err = run(["graph", workdir / "lshape.parquet", "--out", tmp_path / "g",
                      "--dim", "3"], capsys)
    assert_user_error(rc, err, "--dim 3 needs columns z and nz")


def test_graph_out_is_a_file(workdir, tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("")
    rc, _, err = run(["graph", workdir / "lshape.parquet", "--out", out], capsys)
    assert_user_error(rc, err, str(out))


@pytest.mark.parametrize("option, needles", [
    (["--mu", "-0.5"], ("--mu", ">= 0", "-0.5")),
    (["--mu", "nan"], ("--mu", "finite", "nan")),
    (["--mu", "inf"], ("--mu", "finite")),
    (["--mu", "lots"], ("--mu", "not a number")),
    (["--cone-edges", "2"], ("--cone-edges", ">= 3", "2")),
    (["--cone-edges", "4.5"], ("--cone-edges", "not an integer")),
    (["--margin", "1"], ("--margin", "[0, 1)")),
    (["--threads", "0"], ("--threads", ">= 1")),
])
def test_graph_bad_options(workdir, tmp_path, capsys, option, needles):
    rc, _, err = run(["graph", workdir / "box.parquet", "--out", tmp_path / "g", *option],
                     capsys)
    assert_user_error(rc, err, *needles, usage=True)
    assert not (tmp_path / "g").exists()


def _not_fc(kind):
    ref, _ = reference(kind, constants.MU, constants.CONE_EDGES)
    fc = {tuple(r) for r in ref.tolist()}
    n, d = len(contacts(kind)[0]), ref.shape[1]
    return next(c for c in itertools.combinations(range(n), d) if c not in fc)


def test_plan_start_or_goal_not_fc(box_dir, capsys):
    bad = ",".join(map(str, _not_fc("box")))
    good = ",".join(map(str, reference("box", constants.MU, constants.CONE_EDGES)[0][0]))
    rc, _, err = run(["plan", box_dir, "--start", bad, "--goal", good], capsys)
    assert_user_error(rc, err, "start grasp", "not force closure")
    rc, _, err = run(["plan", box_dir, "--start", good, "--goal", bad], capsys)
    assert_user_error(rc, err, "goal grasp", "not force closure")
    assert not (box_dir / "queries.parquet").exists()
    assert not (box_dir / "plans.parquet").exists()


@pytest.mark.parametrize("start, needles", [
    ("0,1,2,99", ("start grasp", "[99]", "out of range", "[0, 14)")),
    ("0,1,2,14", ("start grasp", "[14]", "out of range")),
    ("=-1,1,2,3", ("start grasp", "[-1]", "out of range")),
    ("0,1,2", ("start grasp needs 4 contact ids", "got 3")),
    ("0,1,2,3,4", ("start grasp needs 4 contact ids", "got 5")),
    ("0,1,1,3", ("start grasp", "distinct")),
])
def test_plan_bad_start_ids(box_dir, capsys, start, needles):
    good = ",".join(map(str, reference("box", constants.MU, constants.CONE_EDGES)[0][0]))
    opt = ["--start" + start] if start.startswith("=") else ["--start", start]
    rc, _, err = run(["plan", box_dir, *opt, "--goal", good], capsys)
    assert_user_error(rc, err, *needles)


def test_plan_bad_goal_ids(box_dir, capsys):
    good = ",".join(map(str, reference("box", constants.MU, constants.CONE_EDGES)[0][0]))
    rc, _, err = run(["plan", box_dir, "--start", good, "--goal", "1,2,3,3"], capsys)
    assert_user_error(rc, err, "goal grasp", "distinct")


def test_plan_wrong_number_of_ids_2d(lshape_split_dir, capsys):
    rc, _, err = run(["plan", lshape_split_dir, "--start", "0,1,2,3", "--goal", "0,1,2"],
                     capsys)
    assert_user_error(rc, err, "start grasp needs 3 contact ids", "got 4")


def test_plan_ids_not_integers(box_dir, capsys):
    rc, _, err = run(["plan", box_dir, "--start", "0,1,two,3", "--goal", "0,1,2,3"], capsys)
    assert_user_error(rc, err, "--start", "comma-separated", "0,1,two,3", usage=True)


def test_plan_start_without_goal(box_dir, capsys):
    good = ",".join(map(str, reference("box", constants.MU, constants.CONE_EDGES)[0][0]))
    rc, _, err = run(["plan", box_dir, "--start", good], capsys)
    assert_user_error(rc, err, "--start needs --goal")
    rc, _, err = run(["plan", box_dir, "--random", "3", "--goal", good], capsys)
    assert_user_error(rc, err, "--goal needs --start")
    rc, _, err = run(["plan", box_dir, "--goal", good], capsys)
    assert_user_error(rc, err, "--random", "--start", usage=True)
    rc, _, err = run(["plan", box_dir, "--random", "3", "--start", good], capsys)
    assert_user_error(rc, err, "not allowed with", usage=True)
    assert not (box_dir / "queries.parquet").exists()


def test_plan_bad_random_count(box_dir, capsys):
    rc, _, err = run(["plan", box_dir, "--random", "-1"], capsys)
    assert_user_error(rc, err, "--random", ">= 0", usage=True)


@pytest.mark.parametrize("setup", ["empty", "missing", "stats_only"])
def test_plan_folder_without_graph(tmp_path, graph_dir, capsys, setup):
    folder = tmp_path / "g"
    if setup != "missing":
        folder.mkdir()
    if setup == "stats_only":
        shutil.copy(graph_dir("box") / "stats.parquet", folder)
    rc, _, err = run(["plan", folder, "--random", "3"], capsys)
    assert_user_error(rc, err, "grasps.parquet", "no such file", "regrasp graph")


def test_plan_folder_with_garbage_graph(box_dir, capsys):
    (box_dir / "grasps.parquet").write_bytes(b"garbage")
    rc, _, err = run(["plan", box_dir, "--random", "3"], capsys)
    assert_user_error(rc, err, str(box_dir), "unreadable graph tables")


@pytest.mark.parametrize("table, column", [("stats", "n_points"), ("grasps", "score"),
                                           ("grasps", "component")])
def test_plan_graph_missing_column(box_dir, capsys, table, column):
    path = box_dir / f"{table}.parquet"
    pq.write_table(pq.read_table(path).drop_columns([column]), path)
    rc, _, err = run(["plan", box_dir, "--random", "3"], capsys)
    assert_user_error(rc, err, column)


# ---------------------------------------------------------------------------
# the real console script


def test_console_script_round_trip(workdir, graph_dir, tmp_path):
    out = tmp_path / "g"
    res = subprocess.run([console_script(), "graph", str(workdir / "lshape.parquet"),
                          "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    # the same tables as in-process (timing aside)
    a, sa = read_graph(out)
    b, sb = read_graph(graph_dir("lshape"))
    assert a.equals(b)
    for row in (sa[0], sb[0]):
        row.pop("seconds")
    assert sa == sb

    res = subprocess.run([console_script(), "plan", str(out), "--random", "6", "--seed", "2",
                          "--objective", "switches"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "6 queries, 6 found"
    check_plans(out)


def test_module_entry_point_bad_input(tmp_path):
    path = tmp_path / "nowhere.parquet"
    res = subprocess.run([sys.executable, "-m", "regrasp.cli", "graph", str(path),
                          "--out", str(tmp_path / "g")],
                         capture_output=True, text=True, timeout=120)
    assert_user_error(res.returncode, res.stderr, str(path), "no such file")
    assert res.stdout == ""


def test_console_script_bad_option(workdir, tmp_path):
    res = subprocess.run([console_script(), "graph", str(workdir / "box.parquet"),
                          "--out", str(tmp_path / "g"), "--mu", "-1"],
                         capture_output=True, text=True, timeout=120)
    assert_user_error(res.returncode, res.stderr, "--mu", usage=True)


def test_polygon_contacts_feed_the_3_finger_graph(tmp_path):
    src = tmp_path / "L.wkt"
    src.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))")
    out = tmp_path / "c.parquet"
    assert cli.main(["polygon", str(src), "--count", "24", "--out", str(out)]) == 0
    t = pq.read_table(out)
    assert t.num_rows == 24 and "z" not in t.schema.names and "edge" in t.schema.names
    assert cli.main(["graph", str(out), "--out", str(tmp_path / "g")]) == 0
    g = pq.read_table(tmp_path / "g" / "grasps.parquet").to_pydict()
    assert g["points"] and all(len(p) == 3 for p in g["points"])


def test_polygon_bad_file_is_one_line(tmp_path, capsys):
    src = tmp_path / "bad.wkt"
    src.write_text("POLYGON ((0 0, 1 1, 1 0, 0 1, 0 0))")
    assert cli.main(["polygon", str(src), "--out", str(tmp_path / "c.parquet")]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.wkt" in err and "\n" not in err


def test_plan_with_slides_on_the_mesh(tmp_path, capsys):
    """``regrasp plan --mesh``: plans that slide on the mesh, with their samples."""
    import trimesh

    from regrasp.pipeline.io import tables
    from regrasp.geometry.mesh import sample_contacts

    m = trimesh.creation.icosphere(subdivisions=3)
    m.apply_scale([1.0, 0.8, 0.6])
    p, n, face, _, _ = sample_contacts(m, 16, seed=4)
    mesh = tmp_path / "mesh.ply"
    m.export(mesh)
    contacts = tmp_path / "contacts.parquet"
    tables.write_table(tables.contacts_table(p, n, extra={"face": face}), contacts)
    out = tmp_path / "g"
    assert run(["graph", contacts, "--out", out], capsys)[0] == 0
    # the lifts objective: fewest lifts (the robust one may spend more, for less friction)
    rc, text, err = run(["plan", out, "--random", 4, "--mesh", mesh, "--radius", 1.5,
                         "--objective", "lifts"], capsys)
    assert rc == 0, err
    assert "one-finger slide edges" in text
    q = pq.read_table(out / "queries.parquet").to_pandas()
    plans = pq.read_table(out / "plans.parquet").to_pandas()
    paths = pq.read_table(out / "plan_paths.parquet").to_pandas()
    assert q.found.all() and q.verified.all() and (q.slides > 0).any()
    assert (q.lifts <= q.switch_only).all()
    assert set(plans.action) >= {"start", "slide"} and len(paths) > 0
    # a 4-finger hand slides only
    rc, _, err = run(["plan", out, "--random", 4, "--mesh", mesh, "--radius", 1.5,
                      "--no-spare-finger"], capsys)
    assert rc == 0, err
    plans = pq.read_table(out / "plans.parquet").to_pandas()
    assert "switch" not in set(plans.action)
    # bad input: one line, exit 2
    rc, _, err = run(["plan", out, "--random", 2, "--mesh", tmp_path / "none.ply"], capsys)
    assert rc == 2 and "no such file" in err
    # options of the slides need --mesh; a step or radius of 0 is refused
    for extra in (["--radius", 1.5], ["--step", 0.2], ["--neighbours", 3],
                  ["--no-spare-finger"]):
        rc, _, err = run(["plan", out, "--random", 2, *extra], capsys)
        assert rc == 2 and f"{extra[0]} needs --mesh" in err, (extra, err)
    for bad, why in ((["--step", 0], "> 0"), (["--radius", 0], "> 0"),
                     (["--step", -1], ">= 0")):
        rc, _, err = run(["plan", out, "--random", 2, "--mesh", mesh, *bad], capsys)
        assert rc == 2 and f"must be a finite number {why}" in err, (bad, err)
    # the pipeline's twin without --mesh too: the same queries schema, every plan re-checked
    # by HiGHS, and no plan_paths left from the run with slides
    with_mesh = pq.read_schema(out / "queries.parquet").names
    rc, _, err = run(["plan", out, "--random", 4], capsys)
    assert rc == 0, err
    q = pq.read_table(out / "queries.parquet").to_pandas()
    assert pq.read_schema(out / "queries.parquet").names == with_mesh
    assert q.found.all() and q.verified.all() and (q.slides == 0).all()
    # the robust plans may spend switches for less friction
    assert (q.lifts == q.switches).all() and (q.switch_only <= q.switches).all()
    assert (q.interior_mu <= q.plan_mu).all() and (q.bound_mu <= q.plan_mu).all()
    assert pq.read_table(out / "plan_paths.parquet").num_rows == 0
    assert tables.read_params(out / "queries.parquet")["objective"] == "robust"  # the schema's
    assert "mesh" not in tables.read_params(out / "plan_paths.parquet")
    # without slides, fewest lifts is fewest switches
    rc, _, err = run(["plan", out, "--random", 4, "--objective", "lifts"], capsys)
    assert rc == 0, err
    q = pq.read_table(out / "queries.parquet").to_pandas()
    rc, _, err = run(["plan", out, "--random", 4, "--objective", "switches"], capsys)
    assert rc == 0, err
    assert pq.read_table(out / "queries.parquet").to_pandas()[["start", "goal", "switches"]] \
        .equals(q[["start", "goal", "switches"]])


def test_graph_shows_a_progress_bar_on_a_terminal(workdir, tmp_path, capsys, monkeypatch):
    class Tty:
        def __init__(self):
            self.text = ""

        def write(self, s):
            self.text += s

        def flush(self):
            pass

        def isatty(self):
            return True

    tty = Tty()
    monkeypatch.setattr(sys, "stderr", tty)


    assert cli.main(["graph", str(workdir / "lshape.parquet"), "--out", str(tmp_path / "g")]) == 0
    assert tty.text.startswith("\r[") and "graph: 100.0 %" in tty.text
    assert tty.text.endswith("\n") and tty.text.count("\n") == 1


def test_add_ycb_all_adds_every_object_and_refuses_names_with_it(tmp_path, capsys, monkeypatch):
    from regrasp import datasets

    added = []
    monkeypatch.setattr(datasets, "add_ycb", lambda name, to, **kw: added.append(name) or
                        os.path.join(to, name + ".stl"))
    assert cli.main(["add-ycb", "--all", "--to", str(tmp_path)]) == 0
    assert added == datasets.ycb_names() and len(added) == 78
    rc, out, err = run(["add-ycb", "mug", "--all", "--to", tmp_path], capsys)
    assert rc == 2 and "not both" in err


@pytest.mark.parametrize("kind", ["box", "lshape"])
def test_plan_at_a_smaller_friction_uses_the_grasps_that_hold_there(graph_dir, tmp_path,
                                                                    capsys, kind):
    """--mu 0.3: the graph at 0.3 from the same tables, equal to one built at 0.3; every
    plan's grasps hold at 0.3 (HiGHS); a friction above the graph's is refused."""
    folder = Path(shutil.copytree(graph_dir(kind), tmp_path / kind))
    gt = pq.read_table(folder / "grasps.parquet").to_pandas()
    assert gt["mu_min"].notna().all() and (gt["mu_min"] <= constants.MU).all()
    rc, out, err = run(["plan", str(folder), "--random", "8", "--seed", "1", "--mu", "0.3"],
                       capsys)
    assert rc == 0, err
    ref = cli.load_graph(graph_dir(kind, mu=0.3))
    keep = gt[gt["mu_min"] <= 0.3]
    assert [tuple(r) for r in keep["points"]] == [tuple(r) for r in ref.grasps.tolist()]
    p, n, center, radius = contacts(kind)
    w = contact.primitive_wrenches(p, n, mu=0.3, edges=constants.CONE_EDGES,
                                   margin=constants.MARGIN, center=center, radius=radius)
    plans = pq.read_table(folder / "plans.parquet").to_pylist()
    assert plans
    allowed = {tuple(r) for r in ref.grasps.tolist()}
    for row in plans:
        assert tuple(row["points"]) in allowed
    for row in plans[:20]:
        assert closure.fc_reference(contact.grasp_wrenches(w, row["points"]))[0]
    rc, out, err = run(["plan", str(folder), "--random", "2", "--mu", "0.7"], capsys)
    assert_user_error(rc, err, "friction 0.7 is not in (0, 0.5]")
