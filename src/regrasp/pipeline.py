"""The per-object stages of the Snakemake workflow (DESIGN.md section 5).

Each stage is one function from input files to output files; the workflow's
scripts only call them. Every stage writes a small JSON status next to its
outputs. An object that cannot be processed is *rejected*: its stage writes
``{"status": "rejected", "reason": ...}``, empty (but valid) outputs, and the
later stages pass the rejection on, so the run finishes, the summary lists
the object with its one-line reason, and the other objects are untouched.
Every file is written to a temporary name and renamed into place.
"""

import json
import os
import re
import time

import numpy as np

from .tables import atomic_write

#: File extensions of objects in a dataset folder.
MESH_EXTENSIONS = ("obj", "stl", "ply", "off", "glb")
CLOUD_EXTENSIONS = ("pcd", "xyz")
EXTENSIONS = MESH_EXTENSIONS + CLOUD_EXTENSIONS + ("wkt", "svg")
#: Object names become hive partition values: keep them plain.
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")
#: Faces of the coarse model whose planar facets the continuous graph uses.
FACET_FACES = 24
#: Relative volume change the coarse model may have.
COARSE_VOLUME_RTOL = 0.35
#: Suffix of a user's switch-and-slide query file: ``<name>.facet_queries.csv``.
FACET_QUERY_SUFFIX = ".facet_queries.csv"
#: Suffix of a user's query file beside an object: ``<name>.queries.csv``.
QUERY_SUFFIX = ".queries.csv"


class Rejected(Exception):
    """An object that cannot go on through the pipeline (one-line reason)."""


# --------------------------------------------------------------------------- files


def write_json(path, data):
    """Write JSON atomically (sorted keys, so reruns give identical files)."""
    def write(tmp):
        with open(tmp, "w") as f:
            json.dump(data, f, indent=1, sort_keys=True, default=_json_default)
            f.write("\n")
    atomic_write(path, write)


def read_json(path):
    with open(path) as f:
        return json.load(f)


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def write_mesh(path, mesh):
    """Write a mesh as binary PLY atomically (an empty mesh for rejected objects)."""
    import trimesh

    if mesh is None:
        mesh = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), process=False)

    def write(tmp):
        data = trimesh.exchange.ply.export_ply(mesh, encoding="binary")
        with open(tmp, "wb") as f:
            f.write(data)
    atomic_write(path, write)


def read_mesh(path):
    import trimesh

    return trimesh.load(path, force="mesh", process=False)


def ok(status):
    return status.get("status") == "ok"


def rejected(reason, **extra):
    return dict(extra, status="rejected", reason=str(reason).splitlines()[0] if reason else "")


def _known(status):
    """What earlier stages found (size, faces ...), kept when a later one rejects."""
    return {k: v for k, v in status.items() if k not in ("status", "reason")}


def _guard(stage, status, work, write_empty, out_json):
    """Run ``work()`` for an accepted object; reject it on any failure.

    ``work`` writes the stage's outputs and returns the new status. When the
    object was rejected upstream, or ``work`` raises, ``write_empty()``
    writes valid empty outputs and the rejection goes on downstream. An
    unexpected error is logged with its traceback (the job's log) and
    becomes the object's reason, so one bad object never stops the run.
    """
    import sys
    import traceback

    if ok(status):
        try:
            write_json(out_json, work())
            return
        except Rejected as exc:
            status = rejected(str(exc), **_known(status))
        except Exception as exc:  # noqa: BLE001 - any failure rejects this object only
            traceback.print_exc(file=sys.stderr)
            status = rejected(f"{stage} failed: {type(exc).__name__}: {exc}", **_known(status))
    write_empty()
    write_json(out_json, status)


# --------------------------------------------------------------------------- discovery


def discover(dataset):
    """Objects of a dataset folder.

    Every file with a supported extension (case-insensitive) is an object
    named by its stem. Two files with one stem, and names that cannot be a
    partition value, are problems, reported with both files named.

    Parameters
    ----------
    dataset : str
        Folder to scan (not recursive).

    Returns
    -------
    objects : dict name -> path
        Sorted by name.
    problems : dict name -> reason
    """
    if not os.path.isdir(dataset):
        raise ValueError(f"dataset folder {dataset!r} does not exist")
    by_stem = {}
    for entry in sorted(os.listdir(dataset)):
        path = os.path.join(dataset, entry)
        if entry.startswith(".") or not os.path.isfile(path):
            continue
        stem, ext = os.path.splitext(entry)
        if ext[1:].lower() not in EXTENSIONS:
            continue
        by_stem.setdefault(stem, []).append(path)
    objects, problems = {}, {}
    for stem, paths in sorted(by_stem.items()):
        if len(paths) > 1:
            names = ", ".join(os.path.basename(p) for p in paths)
            problems[stem] = f"{len(paths)} files share the name {stem!r}: {names}"
        elif not NAME_PATTERN.match(stem):
            problems[stem] = (f"{os.path.basename(paths[0])}: object names may only use "
                              "letters, digits and . _ + - (rename the file)")
        else:
            objects[stem] = paths[0]
    return objects, problems


# --------------------------------------------------------------------------- stages


def stage_load(src, out_mesh, out_json):
    """Load and repair one object file; write its surface and a status."""
    from . import mesh as meshmod

    def work():
        t0 = time.perf_counter()
        try:
            obj = meshmod.load_object(src)
        except meshmod.ObjectError as exc:
            raise Rejected(str(exc)) from None
        write_mesh(out_mesh, obj.mesh)
        return {
            "status": "ok", "reason": "", "source": src, "kind": obj.kind,
            "surface": obj.surface, "faces": int(len(obj.mesh.faces)),
            "vertices": int(len(obj.mesh.vertices)), "extents": obj.extents,
            "diagonal": obj.diagonal, "centroid": obj.centroid, "radius": obj.radius,
            "volume": float(obj.mesh.volume), "bodies_dropped": obj.bodies_dropped,
            "notes": list(obj.notes), "seconds": time.perf_counter() - t0,
        }

    _guard("load", {"status": "ok", "source": src}, work, lambda: write_mesh(out_mesh, None),
           out_json)


def stage_decimate(in_mesh, in_json, target_faces, out_mesh, out_json):
    """Quadric decimation (open3d) to ``target_faces``."""
    from . import mesh as meshmod

    status = read_json(in_json)

    def work():
        t0 = time.perf_counter()
        surface = read_mesh(in_mesh)
        faces_in = len(surface.faces)
        if faces_in > target_faces:
            out, note = meshmod.decimate(surface, int(target_faces))
        else:
            out, note = surface, f"kept all {faces_in} faces (at most the target {target_faces})"
        write_mesh(out_mesh, out)
        return dict(status, faces_in=faces_in, faces=int(len(out.faces)),
                    vertices=int(len(out.vertices)), decimate_note=note,
                    seconds=time.perf_counter() - t0)

    _guard("decimate", status, work, lambda: write_mesh(out_mesh, None), out_json)


def stage_segment(in_mesh, in_json, params, out_parts, out_labels, out_facets, out_json,
                  out_coarse=None):
    """CoACD convex parts and planar convex facets of the decimated mesh.

    Writes the parts (one PLY; ``out_labels`` holds the part and facet of
    every face and the face count of every part), the ``facets`` table and a
    status.
    """
    from . import mesh as meshmod
    from . import tables

    status = read_json(in_json)

    def save_labels(face_part, face_facet, part_faces):
        def write(tmp):
            with open(tmp, "wb") as f:  # a file object: savez adds no .npz suffix
                np.savez(f, face_part=face_part, face_facet=face_facet, part_faces=part_faces)
        atomic_write(out_labels, write)

    def empty():
        write_mesh(out_parts, None)
        if out_coarse:
            write_mesh(out_coarse, None)
        save_labels(np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0, np.int64))
        tables.write_table(facets_table(None), out_facets, params={"status": "rejected"})

    def work():
        import trimesh

        t0 = time.perf_counter()
        surface = read_mesh(in_mesh)
        parts = meshmod.convex_parts(
            surface, threshold=params["threshold"], max_convex_hull=params["max_parts"],
            resolution=params["resolution"],
            preprocess_resolution=params["preprocess_resolution"], seed=params["seed"])
        t1 = time.perf_counter()
        face_part = meshmod.part_of_faces(surface, parts)
        # facets of a coarse polyhedral model (the continuous graph's elements);
        # every face of the surface is labelled with the facet nearest to it
        coarse = surface
        facet_faces = int(params.get("facet_faces", FACET_FACES))
        if len(surface.faces) > facet_faces:
            # a coarse model may lose some volume (a 24-face ball loses ~20 %);
            # decimation stops short of a target it cannot meet, so a few
            # targets are tried and the coarsest result is kept
            for target in sorted({facet_faces, max(4, facet_faces * 3 // 4),
                                  max(4, facet_faces // 2)}, reverse=True):
                cand, _ = meshmod.decimate(surface, target, volume_rtol=COARSE_VOLUME_RTOL)
                if len(cand.faces) < len(coarse.faces):
                    coarse = cand
        facets = meshmod.planar_facets(coarse, angle_tol_deg=params["facet_angle_deg"],
                                       min_area_frac=params["facet_min_area"])
        if coarse is not surface:
            import trimesh.proximity

            _, _, tri = trimesh.proximity.closest_point(coarse, surface.triangles_center)
            import dataclasses

            facets = dataclasses.replace(facets, face_facet=np.asarray(facets.face_facet)[tri])
        t2 = time.perf_counter()
        write_mesh(out_parts, trimesh.util.concatenate(parts) if parts else None)
        if out_coarse:
            write_mesh(out_coarse, coarse)
        save_labels(face_part.astype(np.int32), facets.face_facet.astype(np.int32),
                    np.array([len(p.faces) for p in parts], np.int64))
        tables.write_table(facets_table(facets), out_facets, params=params)
        return dict(status, parts=len(parts), facets=len(facets), coarse_faces=len(coarse.faces),
                    part_volumes=[float(p.volume) for p in parts], coacd_seconds=t1 - t0,
                    facet_seconds=t2 - t1, seconds=time.perf_counter() - t0)

    _guard("segment", status, work, empty, out_json)


def facets_table(facets):
    """The ``facets`` table: facet int32, inward normal, area, vertices (list of xyz)."""
    import pyarrow as pa

    schema = pa.schema([("facet", pa.int32()), ("nx", pa.float64()), ("ny", pa.float64()),
                        ("nz", pa.float64()), ("area", pa.float64()),
                        ("vertices", pa.list_(pa.float64()))])
    if facets is None or len(facets) == 0:
        return schema.empty_table()
    n = np.asarray(facets.normals, dtype=np.float64)
    return pa.table({
        "facet": pa.array(np.arange(len(n), dtype=np.int32)),
        "nx": n[:, 0], "ny": n[:, 1], "nz": n[:, 2],
        "area": np.asarray(facets.areas, dtype=np.float64),
        "vertices": pa.array([np.asarray(p, dtype=np.float64).ravel().tolist()
                              for p in facets.polygons], type=pa.list_(pa.float64())),
    }, schema=schema)


def stage_sample(in_mesh, in_labels, in_json, count, seed, out_contacts, out_json):
    """``count`` contacts with inward normals, spread over the surface and parts."""
    from . import mesh as meshmod
    from . import tables

    status = read_json(in_json)

    def empty():
        table = tables.contacts_table(np.zeros((0, 3)), np.zeros((0, 3)), extra={
            "face": np.zeros(0, np.int64), "part": np.zeros(0, np.int32),
            "facet": np.zeros(0, np.int32)})
        tables.write_table(table, out_contacts, params={"status": "rejected"})

    def work():
        t0 = time.perf_counter()
        surface = read_mesh(in_mesh)
        labels = np.load(in_labels)
        if len(surface.faces) < 4:
            raise Rejected(f"the decimated surface has only {len(surface.faces)} faces")
        points, normals, face, part, facet = meshmod.sample_contacts(
            surface, int(count), seed=int(seed), face_part=labels["face_part"],
            face_facet=labels["face_facet"])
        distinct = len(np.unique(np.round(points, 12), axis=0))
        if distinct < 4:
            raise Rejected(f"too few distinct contacts ({distinct}) for a 4-finger grasp")
        center = np.asarray(status["centroid"], dtype=np.float64)
        radius = float(np.linalg.norm(points - center, axis=1).max())
        table = tables.contacts_table(points, normals, extra={
            "face": face.astype(np.int64), "part": part.astype(np.int32),
            "facet": facet.astype(np.int32)}, center=center, radius=radius)
        tables.write_table(table, out_contacts, params={"count": int(count), "seed": int(seed)})
        return dict(status, contacts=int(len(points)), contact_radius=radius,
                    seconds=time.perf_counter() - t0)

    _guard("sample", status, work, empty, out_json)


def stage_graph(in_contacts, in_json, friction, out_grasps, out_stats, out_json,
                in_continuous=None):
    """The discrete switching graph of the sampled contacts.

    The ``stats`` row also carries the continuous graph's statistics
    (``facet_*`` columns, from ``in_continuous``; null where it was rejected).
    """
    from . import switching, tables

    status = read_json(in_json)

    def empty():
        tables.write_table(tables.schema("grasps").empty_table(), out_grasps,
                           params={"status": "rejected"})
        tables.write_table(tables.schema("stats").empty_table(), out_stats,
                           params={"status": "rejected"})

    def work():
        points, normals, center, radius = tables.read_contacts(in_contacts)
        graph = switching.SwitchingGraph.from_contacts(
            points, normals, mu=friction["mu"], cone_edges=friction["cone_edges"],
            margin=friction["margin"], center=center, radius=radius)
        params = dict(graph.params, n_points=graph.n_points)
        st = graph.stats()
        st["object_diagonal"] = float(status.get("diagonal", np.nan))
        fst = facet_stats(in_continuous)
        st.update(fst)
        tables.write_table(tables.grasps_table(graph), out_grasps, params=params)
        tables.write_table(facet_typed(tables.stats_table(st)), out_stats, params=params)
        return dict(status, n_grasps=st["n_grasps"], n_edges=st["n_edges"],
                    n_components=st["n_components"], seconds=st["seconds"], **fst)

    _guard("graph", status, work, empty, out_json)


def _query_points(path, d):
    """The grasps of a query CSV (``query,role,x,y,z``; ``d`` start and ``d``
    goal rows per query id): a list of (query id, (start (d, 3), goal (d, 3))).

    Raises ValueError naming the file and what is wrong.
    """
    import pandas as pd

    try:
        df = pd.read_csv(path)
    except Exception as exc:
        raise ValueError(f"{path}: unreadable query file ({exc})") from None
    if not {"query", "role", "x", "y", "z"} <= set(df.columns):
        raise ValueError(f"{path}: needs columns query, role, x, y, z")
    try:
        xyz = df[["x", "y", "z"]].to_numpy(dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{path}: coordinates must be numbers") from None
    if not np.isfinite(xyz).all():
        raise ValueError(f"{path}: non-finite coordinates")
    if len(df) and not pd.api.types.is_integer_dtype(df["query"]):
        # groupby would silently drop rows without an id
        raise ValueError(f"{path}: query ids must be integers (every row needs one)")
    out = []
    for q, rows in df.groupby("query", sort=True):
        ends = []
        for role in ("start", "goal"):
            sel = rows[rows["role"] == role]
            if len(sel) != d:
                raise ValueError(f"{path}: query {q} needs {d} {role} points, got {len(sel)}")
            ends.append(sel[["x", "y", "z"]].to_numpy(dtype=np.float64))
        out.append((q, tuple(ends)))
    return out


def read_user_queries(path, points, d):
    """Queries a user gives beside an object: grasps as points, snapped to contacts.

    The file is CSV with a header ``query,role,x,y,z``: for each query id,
    ``d`` rows of role ``start`` and ``d`` of role ``goal``, each a point in
    object coordinates.

    Returns
    -------
    list of (query, start ids, goal ids, start snap, goal snap)
        Snap: the largest distance from a given point to its contact.

    Raises
    ------
    ValueError
        Naming the file and what is wrong.
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    out = []
    for q, ends in _query_points(path, d):
        ids = {}
        for role, xyz in zip(("start", "goal"), ends):
            dist, idx = tree.query(xyz)
            if len(set(idx.tolist())) != d:
                raise ValueError(f"{path}: query {q}: two {role} points snap to one contact")
            ids[role] = (sorted(int(i) for i in idx), float(dist.max()))
        out.append((int(q), ids["start"][0], ids["goal"][0], ids["start"][1], ids["goal"][1]))
    return out


def _queries_schema():
    import pyarrow as pa

    from . import tables

    qschema = tables.schema("queries")
    for name, typ in (("source", pa.string()), ("start_snap", pa.float64()),
                      ("goal_snap", pa.float64()), ("bottleneck", pa.float64()),
                      ("epsilon", pa.float64()), ("verified", pa.bool_()),
                      ("seconds", pa.float64())):
        qschema = qschema.append(pa.field(name, typ))
    return qschema


def stage_plan(in_contacts, in_grasps, in_stats, in_json, plans_cfg, seed, user_queries,
               out_queries, out_plans, out_json):
    """Random and user regrasp queries on the object's graph.

    The ``queries`` table has the core columns plus ``source`` (``random`` or
    ``user:<id>``), the snap distances of user queries, the plan's weakest
    score (``bottleneck``), the Ferrari-Canny ``epsilon`` of its weakest
    grasp, and ``verified``: every grasp of the plan passed the exact LP test
    (HiGHS) again.
    """
    import pyarrow as pa

    from . import tables

    status = read_json(in_json)

    def empty():
        tables.write_table(_queries_schema().empty_table(), out_queries,
                           params={"status": "rejected"})
        tables.write_table(tables.schema("plans").empty_table(), out_plans,
                           params={"status": "rejected"})

    def work():
        t0 = time.perf_counter()
        qcols, pcols, user_note = answer_queries(in_contacts, in_grasps, in_stats, plans_cfg,
                                                 seed, user_queries)
        meta = dict(plans_cfg, seed=seed)
        tables.write_table(pa.table(qcols, schema=_queries_schema()), out_queries, params=meta)
        tables.write_table(pa.table(pcols, schema=tables.schema("plans")), out_plans,
                           params=meta)
        switches = [v for v in qcols["switches"] if v is not None]
        return dict(status, queries=len(qcols["query"]), found=int(sum(qcols["found"])),
                    switches_median=float(np.median(switches)) if switches else None,
                    user_query_error=user_note, seconds=time.perf_counter() - t0)

    _guard("plan", status, work, empty, out_json)


def answer_queries(in_contacts, in_grasps, in_stats, plans_cfg, seed, user_queries):
    """The columns of the ``queries`` and ``plans`` tables of one object."""
    import pyarrow.parquet as pq

    from . import closure, contact, search, switching, tables

    gt = pq.read_table(in_grasps)
    n = int(pq.read_table(in_stats)["n_points"][0].as_py())
    params = tables.read_params(in_grasps)
    graph = switching.SwitchingGraph(n, tables.list_column_to_array(gt["points"], 4),
                                     gt["score"].to_numpy(), params=params,
                                     component=gt["component"].to_numpy())
    points, normals, center, radius = tables.read_contacts(in_contacts)
    jobs = []  # (source, start row, goal row, start ids, goal ids, snaps, reason)
    for s, g in search.random_queries(graph, plans_cfg["queries"], seed=seed):
        jobs.append(("random", int(s), int(g), graph.grasps[s].tolist(),
                     graph.grasps[g].tolist(), (0.0, 0.0), ""))
    user_note = ""
    if user_queries and os.path.exists(user_queries):
        try:
            for q, sids, gids, ssnap, gsnap in read_user_queries(user_queries, points, 4):
                rows, reason = [], ""
                for label, ids in (("start", sids), ("goal", gids)):
                    r = graph.index(ids)
                    if r < 0 and not reason:
                        reason = f"{label} grasp {ids} (snapped) is not force closure"
                    rows.append(r)
                jobs.append((f"user:{q}", rows[0], rows[1], sids, gids, (ssnap, gsnap), reason))
        except ValueError as exc:
            user_note = str(exc)
    w = contact.primitive_wrenches(points, normals, mu=params["mu"],
                                   edges=params["cone_edges"], margin=params["margin"],
                                   center=center, radius=radius)
    qcols = {f.name: [] for f in _queries_schema()}
    pcols = {f.name: [] for f in tables.schema("plans")}
    for qi, (source, s, g, sids, gids, snaps, reason) in enumerate(jobs):
        tq = time.perf_counter()
        found, switches, bottleneck, eps, verified = False, None, None, None, None
        if not reason:
            p = search.plan_rows(graph, s, g, objective=plans_cfg["objective"],
                                 extra_switches=plans_cfg["extra_switches"])
            found, reason = p.found, p.reason
            if p.found:
                switches = p.switches
                bottleneck = p.bottleneck(graph)
                # Ferrari-Canny epsilon of the plan's weakest grasp (qhull, where it pays)
                weakest = p.nodes[np.argmin(graph.score[p.nodes])]
                eps = closure.ferrari_canny(contact.grasp_wrenches(w, graph.grasps[weakest]))
                # every grasp of the plan passes the exact test (HiGHS) too
                verified = all(closure.fc_reference(contact.grasp_wrenches(w, graph.grasps[r]))[0]
                               for r in p.nodes)
                if not verified:
                    raise RuntimeError(f"query {qi}: a plan grasp fails the exact FC test")
                for row in p.steps(graph):
                    pcols["query"].append(qi)
                    for k in ("step", "action", "release", "place", "points", "score"):
                        pcols[k].append(row[k])
        for k, v in (("query", qi), ("start", sids), ("goal", gids), ("found", found),
                     ("switches", switches), ("reason", reason), ("source", source),
                     ("start_snap", snaps[0]), ("goal_snap", snaps[1]),
                     ("bottleneck", bottleneck), ("epsilon", eps), ("verified", verified),
                     ("seconds", time.perf_counter() - tq)):
            qcols[k].append(v)
    return qcols, pcols, user_note


# --------------------------------------------------------------------------- summary


SUMMARY_COLUMNS = [
    ("object", "string"), ("status", "string"), ("reason", "string"), ("source", "string"),
    ("kind", "string"), ("surface", "string"), ("faces_in", "int64"), ("faces", "int64"),
    ("extent_x", "float64"), ("extent_y", "float64"), ("extent_z", "float64"),
    ("diagonal", "float64"), ("volume", "float64"), ("parts", "int64"), ("facets", "int64"),
    ("contacts", "int64"), ("n_grasps", "int64"), ("n_edges", "int64"),
    ("n_components", "int64"), ("queries", "int64"), ("found", "int64"),
    ("switches_median", "float64"), ("facet_status", "string"), ("facet_reason", "string"),
    ("facet_note", "string"), ("facet_nodes", "int64"), ("facet_edges", "int64"), ("facet_components", "int64"),
    ("facet_coverage", "float64"), ("facet_false_claims", "int64"),
]


def summarise(statuses, problems, out_path, config=None):
    """``summary.parquet``: one row per object, rejected ones with their reason.

    Parameters
    ----------
    statuses : dict name -> path of the object's last stage status (JSON)
    problems : dict name -> reason
        Objects rejected before any stage ran (name clashes).
    out_path : str

    Returns
    -------
    list of (name, reason)
        The rejected objects.
    """
    import pyarrow as pa

    from . import tables

    rows = []
    for name, path in sorted(statuses.items()):
        st = read_json(path)
        ext = st.get("extents") or [None, None, None]
        rows.append({
            "object": name, "status": st.get("status"), "reason": st.get("reason", ""),
            "source": st.get("source"), "kind": st.get("kind"), "surface": st.get("surface"),
            "faces_in": st.get("faces_in"), "faces": st.get("faces"),
            "extent_x": ext[0], "extent_y": ext[1], "extent_z": ext[2],
            "diagonal": st.get("diagonal"), "volume": st.get("volume"),
            "parts": st.get("parts"), "facets": st.get("facets"),
            "contacts": st.get("contacts"), "n_grasps": st.get("n_grasps"),
            "n_edges": st.get("n_edges"), "n_components": st.get("n_components"),
            "queries": st.get("queries"), "found": st.get("found"),
            "switches_median": st.get("switches_median"),
            "facet_status": st.get("facet_status", st.get("status") if st.get("kind") == "polygon"
                                   else None),
            "facet_reason": st.get("facet_reason", ""), "facet_note": st.get("facet_note") or "",
            "facet_nodes": st.get("facet_nodes"),
            "facet_edges": st.get("facet_edges"), "facet_components": st.get("facet_components"),
            "facet_coverage": st.get("facet_coverage"),
            "facet_false_claims": st.get("facet_false_claims"),
        })
    for name, reason in sorted(problems.items()):
        rows.append({"object": name, "status": "rejected", "reason": reason})
    rows.sort(key=lambda r: r["object"])
    schema = pa.schema([(n, getattr(pa, t)()) for n, t in SUMMARY_COLUMNS])
    cols = {n: [r.get(n) for r in rows] for n, _ in SUMMARY_COLUMNS}
    tables.write_table(pa.table(cols, schema=schema), out_path, params=config)
    return [(r["object"], r["reason"]) for r in rows if r["status"] != "ok"]


# --------------------------------------------------------------------------- continuous graph

#: Extensions of 2D objects (simple polygons).
POLYGON_EXTENSIONS = ("wkt", "svg")


def is_polygon(path):
    """Whether an object file is a 2D polygon (WKT or SVG)."""
    return os.path.splitext(path)[1][1:].lower() in POLYGON_EXTENSIONS


def _facet_schemas():
    import pyarrow as pa

    ints, floats = pa.list_(pa.int32()), pa.list_(pa.float64())
    return {
        "facet_nodes": pa.schema([("node", pa.int32()), ("facets", ints),
                                  ("component", pa.int32()), ("positions", floats),
                                  ("radius", pa.float64()), ("pieces", pa.int32())]),
        "facet_edges": pa.schema([("node_a", pa.int32()), ("node_b", pa.int32()),
                                  ("facets", ints), ("positions", floats)]),
        "facet_queries": pa.schema([("query", pa.int32()), ("source", pa.string()),
                                    ("start_facets", ints),
                                    ("goal_facets", ints), ("found", pa.bool_()),
                                    ("switches", pa.int32()), ("slides", pa.int32()),
                                    ("verified", pa.bool_()), ("reason", pa.string()),
                                    ("seconds", pa.float64())]),
        "facet_plans": pa.schema([("query", pa.int32()), ("step", pa.int32()),
                                  ("action", pa.string()), ("facets", ints),
                                  ("positions", floats), ("release", pa.int32()),
                                  ("place", pa.int32()), ("depth", pa.float64())]),
    }


def polygon_facets_table(vertices):
    """The ``facets`` table of a polygon: its edges (z = 0), inward normals, ends."""
    import pyarrow as pa

    from . import polygon as polymod

    start, direction, length, normal = polymod.edges(vertices)
    end = start + direction * length[:, None]
    z = np.zeros(len(start))
    verts = np.column_stack([start, z, end, z])
    return pa.table({
        "facet": pa.array(np.arange(len(start), dtype=np.int32)),
        "nx": normal[:, 0], "ny": normal[:, 1], "nz": z, "area": length,
        "vertices": pa.array(verts.tolist(), type=pa.list_(pa.float64())),
    }, schema=facets_table(None).schema)


def continuous_elements(src, in_facets, status):
    """The elements of an object's continuous graph: a polygon's edges, or the facets table."""
    import pyarrow.parquet as pq

    from . import continuous
    from . import polygon as polymod

    if is_polygon(src):
        try:
            return continuous.polygon_elements(polymod.read_polygon(src))
        except polymod.PolygonError as exc:
            raise Rejected(str(exc)) from None
    t = pq.read_table(in_facets).to_pydict()
    normals = np.column_stack([t["nx"], t["ny"], t["nz"]]).astype(np.float64).reshape(-1, 3)
    polys = [np.asarray(v, dtype=np.float64).reshape(-1, 3) for v in t["vertices"]]
    return continuous.facet_elements(normals, polys,
                                     center=np.asarray(status["centroid"], dtype=np.float64)
                                     if status.get("centroid") else None)


def read_facet_queries(path, k):
    """A user's switch-and-slide queries: CSV ``query,role,x,y,z`` with ``k``
    ``start`` rows and ``k`` ``goal`` rows per query id (finger positions in
    object coordinates; ``z`` is 0 for 2D objects).

    Returns
    -------
    list of (query id, start (k, 3), goal (k, 3))

    Raises
    ------
    ValueError
        Naming the file and what is wrong.
    """
    return [(int(q), start, goal) for q, (start, goal) in _query_points(path, k)]


def stage_continuous(src, in_facets, in_json, params, friction, seed, outs, out_json,
                     user_queries=None):
    """The continuous switching graph of an object's facets (3D) or polygon edges (2D).

    ``outs`` maps ``facet_nodes``, ``facet_edges``, ``facet_queries``,
    ``facet_plans`` (and for polygons ``facets``) to paths. Random queries
    go from one node's witness grasp to another's; every plan grasp is
    checked by the exact test (``verified``). The status carries the
    statistics, including the coverage of the sufficient conditions.
    """
    import pyarrow as pa

    from . import continuous, slide, tables

    status = read_json(in_json) if in_json else {"status": "ok", "source": src}
    schemas = _facet_schemas()
    meta = dict(params, friction=friction, seed=seed)

    def empty():
        for name, path in outs.items():
            sch = facets_table(None).schema if name == "facets" else schemas[name]
            tables.write_table(sch.empty_table(), path, params={"status": "rejected"})

    def work():
        t0 = time.perf_counter()
        el = continuous_elements(src, in_facets, status)
        if len(el) < el.fingers:
            raise Rejected(f"{len(el)} facets: a {el.fingers}-finger grasp needs at least "
                           f"{el.fingers}")
        # with more than max_facets, the largest ones are the graph's elements
        # (fingers on the others are not planned: a smaller graph, still exact)
        total = len(el)
        ids = np.arange(total)
        size = el.sizes()
        share = 1.0
        note = ""
        if total > params["max_facets"]:
            ids = np.sort(np.argsort(-size, kind="stable")[:params["max_facets"]])
            share = float(size[ids].sum() / size.sum()) if size.sum() > 0 else 0.0
            what = ("edges", "length") if el.dim == 2 else ("facets", "area")
            note = (f"the {len(ids)} largest of {total} {what[0]} ({share:.0%} of the "
                    f"{what[1]}; continuous.max_facets={params['max_facets']})")
            el = el.take(ids)
        g = continuous.build_graph(el, mu=friction["mu"], cone_edges=friction["cone_edges"],
                                   margin=friction["margin"], max_choices=params["max_choices"],
                                   max_pieces=params["max_pieces"],
                                   fit_samples=params.get("fit_samples"), seed=seed)
        cov = continuous.coverage(g, samples=params["coverage_samples"], seed=seed)
        if cov["false_claims"]:
            raise RuntimeError(f"{cov['false_claims']} grasps claimed by the sets fail the "
                               "exact test")
        k = el.fingers
        N = g.n_nodes
        tup = g.tuples[g.node_tuple] if N else np.zeros((0, k), np.int32)
        wit = np.array([g.node_witness(n) for n in range(N)]).reshape(N, k, el.dim - 1)
        # tables name facets (or polygon edges) by their ids in the object
        fid = ids.astype(np.int32)
        # every witness written is force closure by the exact test
        fc_n, _ = continuous.exact_fc(g, tup, wit)
        fc_e, _ = continuous.exact_fc(g, g.edge_elements, g.edge_witness)
        if not (fc_n.all() and fc_e.all()):
            raise RuntimeError(f"{int((~fc_n).sum())} node and {int((~fc_e).sum())} edge "
                               "witnesses fail the exact test")
        pos = g.positions(tup, wit).reshape(N, 3 * k) if N else np.zeros((0, 3 * k))
        npieces = np.bincount(g.piece_node, minlength=N)
        tables.write_table(pa.table({
            "node": pa.array(np.arange(N, dtype=np.int32)),
            "facets": tables.list_array(fid[tup]),
            "component": pa.array(g.node_component.astype(np.int32)),
            "positions": tables.list_array(pos, np.float64),
            "radius": g.pieces.radius[g.node_piece] if N else np.zeros(0),
            "pieces": pa.array(npieces.astype(np.int32)),
        }, schema=schemas["facet_nodes"]), outs["facet_nodes"], params=meta)
        G = len(g.edges)
        epos = (g.positions(g.edge_elements, g.edge_witness).reshape(G, 3 * (k + 1))
                if G else np.zeros((0, 3 * (k + 1))))
        tables.write_table(pa.table({
            "node_a": pa.array(g.edges[:, 0].astype(np.int32)),
            "node_b": pa.array(g.edges[:, 1].astype(np.int32)),
            "facets": tables.list_array(fid[g.edge_elements.reshape(G, k + 1)]),
            "positions": tables.list_array(epos, np.float64),
        }, schema=schemas["facet_edges"]), outs["facet_edges"], params=meta)
        # random queries between node witnesses
        q = {f.name: [] for f in schemas["facet_queries"]}
        pl = {f.name: [] for f in schemas["facet_plans"]}
        rng = np.random.default_rng(seed)
        # from one node's witness to a grasp deep in a random piece of another
        # node (or of the same node, when there is only one)
        jobs = []  # (source, start positions, goal positions)
        for _ in range(int(params["queries"]) if N else 0):
            a, b = rng.choice(N, size=2, replace=False) if N > 1 else (0, 0)
            pb = int(rng.choice(np.flatnonzero(g.piece_node == b)))
            ub = g.pieces.centre[pb, :k * (el.dim - 1)].reshape(k, el.dim - 1)
            jobs.append(("random", pos[a].reshape(k, 3),
                         g.positions(g.tuples[g.pieces.tuple[pb]], ub)))
        user_note = ""
        if user_queries and os.path.exists(user_queries):
            try:
                for qid, start, goal in read_facet_queries(user_queries, k):
                    jobs.append((f"user:{qid}", start, goal))
            except ValueError as exc:
                user_note = str(exc)
        nq = len(jobs)
        found = verified = 0
        for qi, (source, start, goal) in enumerate(jobs):
            tq = time.perf_counter()
            try:
                r = slide.plan(g, start, goal)
            except ValueError as exc:
                r = slide.SlidePlan(False, str(exc))
            found += r.found
            verified += bool(r.verified)
            if r.found and not r.verified:
                raise RuntimeError(f"query {qi}: a plan grasp fails the exact test")
            se = [] if r.start_elements is None else [int(fid[e]) for e in r.start_elements]
            ge = [] if r.goal_elements is None else [int(fid[e]) for e in r.goal_elements]
            for key, v in (("query", qi), ("source", source), ("start_facets", se),
                           ("goal_facets", ge), ("found", r.found),
                           ("switches", r.switches if r.found else None),
                           ("slides", r.slides if r.found else None),
                           ("verified", r.verified if r.found else None),
                           ("reason", r.reason), ("seconds", time.perf_counter() - tq)):
                q[key].append(v)
            for si, st in enumerate(r.steps):
                for key, v in (("query", qi), ("step", si), ("action", st.action),
                               ("facets", [int(fid[e]) for e in st.elements]),
                               ("positions", st.positions.ravel().tolist()),
                               ("release", st.release if st.release >= 0 else None),
                               ("place", st.place if st.place >= 0 else None),
                               ("depth", st.depth)):
                    pl[key].append(v)
        tables.write_table(pa.table(q, schema=schemas["facet_queries"]), outs["facet_queries"],
                           params=meta)
        tables.write_table(pa.table(pl, schema=schemas["facet_plans"]), outs["facet_plans"],
                           params=meta)
        if "facets" in outs:
            from . import polygon as polymod

            tables.write_table(polygon_facets_table(polymod.read_polygon(src)), outs["facets"],
                               params=meta)
        s = g.stats
        extra = {}
        if is_polygon(src):
            from . import polygon as polymod

            v = polymod.read_polygon(src)
            ext = np.ptp(v, axis=0)
            extra = {"kind": "polygon", "surface": "polygon", "faces": int(len(v)),
                     "extents": [float(ext[0]), float(ext[1]), 0.0],
                     "diagonal": float(np.linalg.norm(ext)), "facets": int(len(v)),
                     "volume": float(abs(0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1)
                                                      - np.roll(v[:, 0], -1) * v[:, 1])))}
        return dict(status, **extra, facet_elements=len(el), facet_elements_total=total,
                    facet_size_share=share, facet_note=note, facet_tuples=s["tuples"],
                    facet_pieces=s["pieces"], facet_nodes=s["nodes"], facet_edges=s["edges"],
                    facet_components=s["components"],
                    facet_largest_component=s["largest_component"], facet_lps=s["lps"],
                    facet_coverage=cov["coverage"], facet_coverage_samples=cov["samples"],
                    facet_fc_samples=cov["fc"], facet_false_claims=cov["false_claims"],
                    facet_queries=nq, facet_found=int(found), facet_verified=int(verified),
                    facet_user_query_error=user_note,
                    facet_seconds=time.perf_counter() - t0, seconds=time.perf_counter() - t0)

    _guard("continuous", status, work, empty, out_json)


FACET_STATS = ("facet_elements", "facet_elements_total", "facet_size_share", "facet_note",
               "facet_tuples", "facet_pieces", "facet_nodes", "facet_edges",
               "facet_components", "facet_largest_component", "facet_coverage",
               "facet_false_claims", "facet_seconds")


def facet_typed(table):
    """Cast the ``facet_*`` columns of a stats table to fixed types (null-safe)."""
    import pyarrow as pa

    types = {"facet_coverage": pa.float64(), "facet_seconds": pa.float64(),
             "facet_size_share": pa.float64(), "facet_note": pa.string(),
             "facet_status": pa.string(), "facet_reason": pa.string()}
    for i, name in enumerate(table.column_names):
        if name.startswith("facet_"):
            typ = types.get(name, pa.int64())
            table = table.set_column(i, pa.field(name, typ), table.column(i).cast(typ))
    return table


def stage_polygon_stats(in_json, out_stats):
    """The ``stats`` row of a 2D object: the continuous graph's statistics only."""
    from . import tables

    row = {f.name: None for f in tables.schema("stats")}
    row.update(facet_stats(in_json))
    tables.write_table(facet_typed(tables.stats_table(row)), out_stats,
                       params={"kind": "polygon"})


def facet_stats(continuous_json):
    """The continuous graph's statistics from its status (None where it was rejected)."""
    st = read_json(continuous_json) if continuous_json else {}
    good = ok(st)
    out = {k: (st.get(k) if good else None) for k in FACET_STATS}
    out["facet_status"] = st.get("status", "missing")
    out["facet_reason"] = st.get("reason", "") if not good else ""
    return out
