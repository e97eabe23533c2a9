"""Parquet tables of the project and their schemas (docs/design.md §8).

Every writer goes through :func:`write_table`, which writes to a temporary file beside the
target and renames it into place, so a killed job never leaves a partial Parquet file.
Schema metadata records the parameters and the versions of the packages that made the table.
"""

import json
import os

import numpy as np

from ... import __version__
from .arrow import arrow_array, arrow_table, numpy_column, read_parquet
from .artifacts import atomic_write, json_default


def _pa():
    import pyarrow as pa

    return pa


def schema(name):
    """Arrow schema of a table (docs/design.md §8). Every Parquet schema lives here.

    Parameters
    ----------
    name : str
        - ``contacts``, ``grasps``, ``stats``, ``queries``, ``plans``: the
          discrete graph's tables (``stats`` is open: the listed columns
          come first; ``queries`` is the core that ``regrasp plan`` writes);
        - ``object_queries``: the pipeline's ``queries`` table (the core
          plus source, snaps, bottleneck, epsilon, verified, and the
          slide columns slides, lifts, slide_length, certified, switch_only);
        - ``plan_paths``: every sample of every slide of a plan;
        - ``facets``, ``facet_nodes``, ``facet_edges``, ``facet_queries``,
          ``facet_plans``, ``facet_stats``: the continuous graph's tables;
        - ``sweep``: the graph at each ``friction.sweep`` level;
        - ``timings``: one stage's times (:func:`write_timings`), the only
          table whose contents change from run to run;
        - ``summary``: ``summary.parquet``.

    Returns
    -------
    pyarrow.Schema
    """
    if name not in _SCHEMAS:
        raise ValueError(f"unknown table {name!r}")
    pa = _pa()
    return pa.schema([(n, _type(pa, t)) for n, t in _SCHEMAS[name]])


def _type(pa, name):
    if name.startswith("list<"):
        return pa.list_(_type(pa, name[5:-1]))
    return {"bool": pa.bool_(), "string": pa.string()}.get(name) or getattr(pa, name)()


_QUERIES = [("query", "int32"), ("start", "list<int32>"), ("goal", "list<int32>"),
            ("found", "bool"), ("switches", "int32"), ("reason", "string")]

#: The continuous graph's statistics (``facet_stats`` table, ``facet_*`` status keys).
FACET_STATS = [
    ("facet_elements", "int64"), ("facet_elements_total", "int64"),
    ("facet_size_share", "float64"), ("facet_note", "string"), ("facet_tuples", "int64"),
    ("facet_pieces", "int64"), ("facet_nodes", "int64"), ("facet_edges", "int64"),
    ("facet_components", "int64"), ("facet_largest_component", "int64"), ("facet_lps", "int64"),
    ("facet_lp_unsolved", "int64"), ("facet_coverage", "float64"),
    ("facet_coverage_low", "float64"), ("facet_coverage_high", "float64"),
    ("facet_coverage_samples", "int64"), ("facet_fc_samples", "int64"),
    ("facet_contained", "float64"), ("facet_false_claims", "int64"), ("facet_queries", "int64"),
    ("facet_found", "int64"), ("facet_verified", "int64"), ("facet_unverified", "int64"),
    ("facet_missed", "int64"), ("facet_missed_share", "float64"), ("facet_transfers", "int64"),
    ("facet_transfer_share", "float64"), ("facet_method", "string"),
    ("facet_narrowing_deg", "float64"), ("facet_surface_share", "float64"),
    ("facet_depth_margin", "float64"), ("facet_landing_share", "float64"),
    ("coarse_method", "string"), ("coarse_error", "float64"), ("facet_user_query_error", "string"),
]

_SCHEMAS = {
    "contacts": [("point", "int32"), ("x", "float64"), ("y", "float64"), ("z", "float64"),
                 ("nx", "float64"), ("ny", "float64"), ("nz", "float64")],
    "grasps": [("grasp", "int64"), ("points", "list<int32>"), ("component", "int32"),
               ("score", "float64"), ("mu_min", "float64")],
    "queries": _QUERIES,
    "object_queries": _QUERIES + [
        ("source", "string"), ("start_snap", "float64"), ("goal_snap", "float64"),
        ("bottleneck", "float64"), ("epsilon", "float64"), ("verified", "bool"),
        ("slides", "int32"), ("lifts", "int32"), ("slide_length", "float64"),
        ("certified", "bool"), ("switch_only", "int32"), ("plan_mu", "float64"),
        ("interior_mu", "float64"), ("bound_mu", "float64"), ("safety", "float64")],
    "plans": [("query", "int32"), ("step", "int32"), ("action", "string"),
              ("release", "int32"), ("place", "int32"), ("points", "list<int32>"),
              ("score", "float64"), ("slide_from", "list<int32>"), ("slide_to", "list<int32>"),
              ("path", "int32")],
    "plan_paths": [("query", "int32"), ("path", "int32"), ("step", "int32"),
                   ("positions", "list<float64>"), ("normals", "list<float64>"),
                   ("faces", "list<int32>"), ("depth", "float64")],
    "stats": [("n_points", "int64"), ("n_grasps", "int64"), ("n_edges", "int64"),
              ("n_components", "int64"), ("largest_component", "int64"),
              ("fc_tests", "int64")],
    "facets": [("facet", "int32"), ("nx", "float64"), ("ny", "float64"), ("nz", "float64"),
               ("area", "float64"), ("vertices", "list<float64>"),
               ("max_angle_deg", "float64"), ("max_distance", "float64"),
               ("faces", "list<int32>")],
    "facet_nodes": [("node", "int32"), ("facets", "list<int32>"), ("component", "int32"),
                    ("positions", "list<float64>"), ("radius", "float64"),
                    ("pieces", "int32")],
    "facet_edges": [("node_a", "int32"), ("node_b", "int32"), ("facets", "list<int32>"),
                    ("positions", "list<float64>")],
    "facet_queries": [("query", "int32"), ("source", "string"),
                      ("start_facets", "list<int32>"), ("goal_facets", "list<int32>"),
                      ("found", "bool"), ("switches", "int32"), ("slides", "int32"),
                      ("verified", "bool"), ("reason", "string"), ("transfers", "bool"),
                      ("transfer_depth", "float64"), ("plan_mu", "float64"),
                      ("interior_mu", "float64"), ("bound_mu", "float64"),
                      ("safety", "float64")],
    "facet_plans": [("query", "int32"), ("step", "int32"), ("action", "string"),
                    ("facets", "list<int32>"), ("positions", "list<float64>"),
                    ("release", "int32"), ("place", "int32"), ("depth", "float64")],
    "facet_stats": FACET_STATS,
    "timings": [("stage", "string"), ("item", "string"), ("id", "int32"),
                ("seconds", "float64")],
    "sweep": [("mu", "float64"), ("n_grasps", "int64"), ("n_edges", "int64"),
              ("n_components", "int64"), ("largest_component", "int64")],
    "summary": [
        ("object", "string"), ("status", "string"), ("reason", "string"),
        ("source", "string"), ("kind", "string"), ("surface", "string"),
        ("faces_in", "int64"), ("faces", "int64"), ("extent_x", "float64"),
        ("extent_y", "float64"), ("extent_z", "float64"), ("diagonal", "float64"),
        ("volume", "float64"), ("parts", "int64"), ("facets", "int64"),
        ("contacts", "int64"), ("n_grasps", "int64"), ("n_edges", "int64"),
        ("n_components", "int64"), ("queries", "int64"), ("found", "int64"),
        ("unverified", "int64"), ("switches_median", "float64"),
        ("slides_status", "string"), ("slides_reason", "string"), ("slide1_edges", "int64"),
        ("slide_plans", "int64"), ("uncertified", "int64"), ("lifts_saved", "int64"),
        ("fewer_lifts", "int64"), ("slide2_checked", "int64"), ("slide2_valid", "int64"),
        ("safety_median", "float64"), ("interior_mu_median", "float64"),
        ("hand_grasps", "int64"), ("hand_components", "int64"),
        ("facet_status", "string"), ("facet_reason", "string"), ("facet_note", "string"),
        ("facet_nodes", "int64"), ("facet_edges", "int64"), ("facet_components", "int64"),
        ("facet_coverage", "float64"), ("facet_coverage_low", "float64"),
        ("facet_coverage_high", "float64"), ("facet_false_claims", "int64"),
        ("facet_found", "int64"), ("facet_unverified", "int64"),
        ("facet_missed_share", "float64"), ("facet_transfer_share", "float64"),
        ("coarse_method", "string"), ("coarse_error", "float64")],
}


def column(values, type_name):
    """An Arrow array of one of the schemas' type names (``int64``, ``list<int32>`` ...)."""
    pa = _pa()
    return arrow_array(values, type=_type(pa, type_name))


def table(name, columns):
    """A table of schema ``name`` from a dict of column -> values (lists or arrays)."""
    return arrow_table(columns, schema=schema(name))


def empty(name):
    """The empty table of schema ``name`` (the outputs of a rejected object)."""
    return schema(name).empty_table()


def versions():
    """Versions of the packages behind the numbers."""
    import importlib.metadata as md

    out = {"regrasp": __version__}
    for pkg in ("numpy", "scipy", "highspy", "numba", "pyarrow", "pandas", "trimesh"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


def write_table(table, path, params=None):
    """Write an Arrow table atomically, with parameters and versions in its metadata.

    Parameters
    ----------
    table : pyarrow.Table
    path : str or os.PathLike
    params : dict or None
        Recorded as JSON under the ``regrasp.params`` metadata key.
    """
    import pyarrow.parquet as pq

    table = table.replace_schema_metadata(_metadata(table.schema, params))
    atomic_write(os.fspath(path), lambda tmp: pq.write_table(table, tmp))


def write_blocks(blocks, table_schema, path, params=None):
    """Write the tables of an iterable as one Parquet file, atomically, one block in memory
    at a time (each block a row group or more): the same file as :func:`write_table` of
    their concatenation. Metadata as :func:`write_table`'s."""
    import pyarrow.parquet as pq

    table_schema = table_schema.with_metadata(_metadata(table_schema, params))

    def write(tmp):
        with pq.ParquetWriter(tmp, table_schema) as writer:
            for block in blocks:
                writer.write_table(block.cast(table_schema))
    atomic_write(os.fspath(path), write)


def _metadata(table_schema, params):
    meta = dict(table_schema.metadata or {})
    meta[b"regrasp.versions"] = json.dumps(versions()).encode()
    if params is not None:
        meta[b"regrasp.params"] = json.dumps(params, sort_keys=True, default=json_default).encode()
    return meta


def read_params(path):
    """The ``regrasp.params`` metadata of a Parquet file (empty dict if none)."""
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    raw = meta.get(b"regrasp.params")
    return json.loads(raw) if raw else {}


def list_array(rows, dtype=np.int32):
    """A list<int32> Arrow array (``pyarrow.ListArray``) from a (k, d) integer array,
    without Python loops."""
    pa = _pa()
    rows = np.ascontiguousarray(rows, dtype=dtype)
    k, d = rows.shape
    offsets = np.arange(0, (k + 1) * d, d, dtype=np.int32)
    return pa.ListArray.from_arrays(arrow_array(offsets), arrow_array(rows.ravel()))


def list_column_to_array(column, d):
    """A (k, d) int32 array from a list<int32> column with ``d`` items per row.

    Raises
    ------
    ValueError
        When a row has another length.
    """
    pa = _pa()
    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks()
    lengths = numpy_column(column.value_lengths())
    if len(lengths) and not (lengths == d).all():
        raise ValueError(f"every row must list {d} contacts")
    values = numpy_column(column.flatten())
    return values.astype(np.int32).reshape(-1, d)


def contacts_table(points, normals, extra=None, center=None, radius=None):
    """The ``contacts`` table of a contact set.

    Parameters
    ----------
    points : (n, dim) float
    normals : (n, dim) float
    extra : dict of str -> (n,) array, optional
        More columns (face, part, facet ...).
    center, radius : optional
        Recorded in the metadata (``regrasp.center``, ``regrasp.radius``)
        for the wrench frame.

    Returns
    -------
    pyarrow.Table
        2D contact sets have no ``z``/``nz`` columns.
    """
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    cols = {"point": arrow_array(np.arange(len(points), dtype=np.int32))}
    names = ("x", "y", "z")[: points.shape[1]]
    for i, nme in enumerate(names):
        cols[nme] = arrow_array(points[:, i])
    for i, nme in enumerate(names):
        cols["n" + nme] = arrow_array(normals[:, i])
    for nme, val in (extra or {}).items():
        cols[nme] = arrow_array(np.asarray(val))
    table = arrow_table(cols)
    meta = {}
    if center is not None:
        meta[b"regrasp.center"] = json.dumps([float(v) for v in center]).encode()
    if radius is not None:
        meta[b"regrasp.radius"] = json.dumps(float(radius)).encode()
    return table.replace_schema_metadata(meta) if meta else table


def read_contacts(path):
    """Read a ``contacts`` table.

    Returns
    -------
    points : (n, dim) float64
    normals : (n, dim) float64
    center : (dim,) float64 or None
    radius : float or None

    Raises
    ------
    ValueError
        With the file's name and the reason: unreadable file, missing
        columns, point ids that are not 0..n-1.
    """
    path = os.fspath(path)
    try:
        table = read_parquet(path)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except Exception as exc:  # pyarrow raises several types for bad files
        raise ValueError(f"{path}: not a readable Parquet file ({exc})") from None
    names = set(table.column_names)
    if "z" in names or "nz" in names:
        cols = ("x", "y", "z")  # a 3D table: both z and nz are required
    else:
        cols = ("x", "y")
    need = set(cols) | {"n" + c for c in cols}
    missing = sorted(need - names)
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)}")
    try:
        points = np.column_stack([numpy_column(table[c]) for c in cols])
        normals = np.column_stack([numpy_column(table["n" + c]) for c in cols])
        points = points.astype(np.float64)
        normals = normals.astype(np.float64)
    except (TypeError, ValueError, _pa().ArrowInvalid) as exc:
        raise ValueError(f"{path}: coordinates must be numbers ({exc})") from None
    if "point" in names:
        ids = numpy_column(table["point"])
        if not np.array_equal(ids, np.arange(len(ids))):
            raise ValueError(f"{path}: column 'point' must number the rows 0..n-1")
    meta = table.schema.metadata or {}
    center = radius = None
    if b"regrasp.center" in meta:
        center = np.asarray(json.loads(meta[b"regrasp.center"]), dtype=np.float64)
    if b"regrasp.radius" in meta:
        radius = float(json.loads(meta[b"regrasp.radius"]))
    return points, normals, center, radius


def grasps_table(graph):
    """The ``grasps`` table of a :class:`~regrasp.discrete.switching.SwitchingGraph` (``mu_min``
    null unless the graph has it)."""
    return grasps_block(graph.grasps, graph.component, graph.score, mu_min=graph.mu_min)


def grasps_block(grasps, component, score, first=0, mu_min=None):
    """Rows ``first, first + 1, ...`` of a ``grasps`` table; ``mu_min`` null when None."""
    pa = _pa()
    grasps = np.asarray(grasps)
    k = len(grasps)
    return arrow_table({
        "grasp": arrow_array(np.arange(first, first + k, dtype=np.int64)),
        "points": list_array(grasps),
        "component": arrow_array(np.asarray(component, dtype=np.int32)),
        "score": arrow_array(np.asarray(score, dtype=np.float64)),
        "mu_min": (pa.nulls(k, pa.float64()) if mu_min is None
                   else arrow_array(np.asarray(mu_min, dtype=np.float64))),
    }, schema=schema("grasps"))


def write_timings(path, stage, rows):
    """Write a ``timings`` table: one stage's ``(item, id, seconds)`` rows.

    ``id`` is the query id or shard number the item is about, or None. Every stage that
    writes one records its whole work as the item ``total``. A rejected object's file has
    no rows. Times live here, and nowhere else in the tables, so that the same data and
    config give byte-identical files everywhere else. ``path`` None writes nothing (a
    caller that keeps no times).
    """
    if path is None:
        return
    rows = list(rows)
    write_table(table("timings", {
        "stage": [stage] * len(rows), "item": [r[0] for r in rows],
        "id": [None if r[1] is None else int(r[1]) for r in rows],
        "seconds": [float(r[2]) for r in rows]}), path)


def stats_table(row):
    """A one-row ``stats`` table from a dict (listed columns first)."""
    base = schema("stats")
    cols = {}
    for f in base:
        cols[f.name] = arrow_array([row[f.name]], type=f.type)
    for k, v in row.items():
        if k not in cols:
            cols[k] = arrow_array([v])
    return arrow_table(cols)


def read_graph(grasps_path, stats_path):
    """Rebuild a :class:`~regrasp.discrete.switching.SwitchingGraph` from its ``grasps`` and ``stats``.

    Raises
    ------
    ValueError
        Naming the file and what is wrong: unreadable, missing columns, not
        one stats row, rows of the wrong length, contact ids out of range.
    """
    from ...discrete import switching

    try:
        gt = read_parquet(grasps_path)
        st = read_parquet(stats_path)
    except Exception as exc:  # pyarrow raises several types for bad files
        folder = os.path.dirname(os.fspath(grasps_path)) or "."
        raise ValueError(f"{folder}: unreadable graph tables ({exc})") from None
    params = read_params(grasps_path)
    for path, table, cols in ((stats_path, st, ("n_points",)),
                              (grasps_path, gt, ("points", "score", "component"))):
        missing = [c for c in cols if c not in table.column_names]
        if missing:
            raise ValueError(f"{path}: missing column(s) {', '.join(missing)}")
    if st.num_rows != 1:
        raise ValueError(f"{stats_path}: expected one row, got {st.num_rows}")
    n = int(st["n_points"][0].as_py())
    d = 4 if int(params.get("dim", 3)) == 3 else 3
    try:
        grasps = list_column_to_array(gt["points"], d)
    except ValueError as exc:
        raise ValueError(f"{grasps_path}: bad 'points' column ({exc})") from None
    if grasps.size and (grasps.min() < 0 or grasps.max() >= n):
        raise ValueError(f"{grasps_path}: contact ids out of range [0, {n})")
    graph = switching.SwitchingGraph(n, grasps, np.array(numpy_column(gt["score"])),
                                     params=params,
                                     component=np.array(numpy_column(gt["component"])))
    if "mu_min" in gt.column_names and gt["mu_min"].null_count == 0:
        graph.mu_min = np.array(numpy_column(gt["mu_min"]))
    return graph


def facets_table(normals, areas, polygons, bounds=None):
    """The ``facets`` table: facet id, inward normal, area, vertices (flat xyz list), and
    ``bounds = (max_angle_deg, max_distance, faces)`` of the surface under each facet
    (:func:`regrasp.geometry.mesh.facet_bounds`; None: 0 and no faces, a polygon's edges)."""
    pa = _pa()
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    if len(n) == 0:
        return empty("facets")
    angle, dist, faces = bounds or (np.zeros(len(n)), np.zeros(len(n)), [[]] * len(n))
    flat = [np.asarray(p, dtype=np.float64).ravel().tolist() for p in polygons]
    return arrow_table({
        "facet": arrow_array(np.arange(len(n), dtype=np.int32)), "nx": n[:, 0],
        "ny": n[:, 1], "nz": n[:, 2], "area": np.asarray(areas, dtype=np.float64),
        "vertices": arrow_array(flat, type=pa.list_(pa.float64())),
        "max_angle_deg": np.asarray(angle, dtype=np.float64),
        "max_distance": np.asarray(dist, dtype=np.float64),
        "faces": arrow_array([np.asarray(f, np.int32).tolist() for f in faces],
                             type=pa.list_(pa.int32()))}, schema=schema("facets"))


def read_facets(path):
    """The inward normals (f, 3) and vertex rings (list of (v, 3)) of a ``facets`` table."""
    t = read_parquet(path).to_pydict()
    normals = np.column_stack([t["nx"], t["ny"], t["nz"]]).astype(np.float64).reshape(-1, 3)
    return normals, [np.asarray(v, dtype=np.float64).reshape(-1, 3) for v in t["vertices"]]


def facet_graph_tables(graph, ids, node_pos):
    """The ``facet_nodes`` and ``facet_edges`` tables of a continuous graph.

    ``ids`` maps the graph's elements to the object's facet (or edge) ids;
    ``node_pos`` (N, 3 k) are the node witnesses' world finger positions
    (:func:`regrasp.pipeline.answers.node_positions`). Edge positions are the
    ``3 (k + 1)`` world positions of each edge witness.
    """
    g = graph
    k = g.elements.fingers
    fid = np.asarray(ids, dtype=np.int32)
    N, G = g.n_nodes, len(g.edges)
    tup = g.tuples[g.node_tuple] if N else np.zeros((0, k), np.int32)
    pos = node_pos
    nodes = arrow_table({
        "node": arrow_array(np.arange(N, dtype=np.int32)),
        "facets": list_array(fid[tup]),
        "component": arrow_array(g.node_component.astype(np.int32)),
        "positions": list_array(pos, np.float64),
        "radius": g.pieces.radius[g.node_piece] if N else np.zeros(0),
        "pieces": arrow_array(np.bincount(g.piece_node, minlength=N).astype(np.int32)),
    }, schema=schema("facet_nodes"))
    epos = (g.positions(g.edge_elements, g.edge_witness).reshape(G, 3 * (k + 1))
            if G else np.zeros((0, 3 * (k + 1))))
    edges = arrow_table({
        "node_a": arrow_array(g.edges[:, 0].astype(np.int32)),
        "node_b": arrow_array(g.edges[:, 1].astype(np.int32)),
        "facets": list_array(fid[g.edge_elements.reshape(G, k + 1)]),
        "positions": list_array(epos, np.float64),
    }, schema=schema("facet_edges"))
    return nodes, edges


def one_row(name, row):
    """A one-row table of schema ``name`` from a dict (missing columns are null)."""
    sch = schema(name)
    return arrow_table({f.name: [row.get(f.name)] for f in sch}, schema=sch)
