"""The scene of a viewer page: an object's surfaces, contacts and plans, read from its
files in a results folder."""

import os

import numpy as np

#: the parts of :func:`scene_files` a polygon has (no discrete chain)
POLYGON_PARTS = ("facets", "facet_queries", "facet_plans", "facet_status")


def scene_files(results, name):
    """The files of one object in a results folder that :func:`load` reads."""
    def table(t):
        return os.path.join(results, t, f"object={name}", "part-0.parquet")

    obj = os.path.join(results, "objects", name)
    return {
        "mesh": os.path.join(obj, "decimated.ply"), "coarse": os.path.join(obj, "coarse.ply"),
        "contacts": table("contacts"), "grasps": table("grasps"), "queries": table("queries"),
        "plans": table("plans"), "paths": table("plan_paths"), "facets": table("facets"),
        "facet_queries": table("facet_queries"), "facet_plans": table("facet_plans"),
        "status": os.path.join(obj, "plan.json"),
        "facet_status": os.path.join(obj, "continuous.json")}


def _present(path):
    return path is not None and os.path.exists(path)


def _rows(path):
    """A table's rows as dicts (pyarrow; pandas would cost a job half a second to import)."""
    from ...pipeline.io.arrow import read_parquet

    return read_parquet(path).to_pylist() if _present(path) else []


def _by_query(rows):
    """Rows grouped by ``query`` (ascending), each group in ``step`` order."""
    out = {}
    for r in rows:
        out.setdefault(int(r["query"]), []).append(r)
    return {q: sorted(out[q], key=lambda r: r["step"]) for q in sorted(out)}


def _label(kind, q, info):
    label = f"{kind} {q}"
    if info:
        label += (f" ({info.get('source') or 'query'}): {int(info.get('switches') or 0)} "
                  f"switches, {int(info.get('slides') or 0)} slides")
        if info.get("plan_mu") is not None:
            label += (f"; needs friction {info['plan_mu']:.3g} (safety "
                      f"{info['safety']:.2f})")
    return label


def _hand_planes(hand, vertices):
    """Translucent squares of the hand's keep-out planes and its table, over the object."""
    out = []
    if not hand or vertices is None or not len(vertices):
        return out
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.6 * float(np.linalg.norm(hi - lo))
    planes = [(f"keep-out {i + 1}", np.asarray(p[:3], float), float(p[3]))
              for i, p in enumerate(hand.get("keep_out") or [])]
    if hand.get("table_up") is not None:
        planes.append(("table", np.asarray(hand["table_up"], float), float(hand["table_floor"])))
    for name, n, d in planes:
        nn = float(np.linalg.norm(n))
        n, d = n / nn, d / nn
        c = centre + (d - centre @ n) * n  # the centre's projection on the plane
        u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        quad = np.array([c + half * (a * u + b * v) for a, b in ((-1, -1), (1, -1), (1, 1),
                                                               (-1, 1))])
        out.append({"name": name, "kind": "mesh", "vertices": quad, "hand": True,
                    "faces": np.array([[0, 1, 2], [0, 2, 3]])})
    return out


def load(name, files):
    """The scene of one object: what :func:`page` draws, from the object's files.

    Parameters
    ----------
    name : str
    files : dict
        Paths as :func:`scene_files` names them. Missing or absent entries are parts
        the object does not have (a polygon has no mesh or discrete plans; a rejected
        stage wrote empty tables).

    Returns
    -------
    dict
        ``name``, ``notes`` (why a part is missing), ``surfaces`` (named triangle
        meshes and polylines), ``contacts`` (positions and components), ``plans``
        (each a list of steps with the fingers' positions).
    """
    from ...pipeline.io.artifacts import read_json, read_mesh_arrays

    notes = []
    hand = method = None
    for key, what in (("status", "discrete plans"), ("facet_status", "facet plans")):
        if _present(files.get(key)):
            st = read_json(files[key])
            if key == "status":
                hand = st.get("hand")
            else:
                method = st.get("facet_method")
            if st.get("status") != "ok":
                notes.append(f"{what}: {st.get('status', 'rejected')} ({st.get('reason', '')})")
    surfaces = []
    if _present(files.get("mesh")):
        v, f = read_mesh_arrays(files["mesh"])
        if len(f):  # a rejected object's mesh is empty
            surfaces.append({"name": "decimated mesh", "kind": "mesh", "vertices": v,
                             "faces": f})
    if _present(files.get("coarse")):
        v, f = read_mesh_arrays(files["coarse"])
        if len(f):
            surfaces.append({"name": "coarse model", "kind": "mesh", "vertices": v, "faces": f,
                             "coarse": True})
    facets = _rows(files.get("facets"))
    if not any(s.get("coarse") for s in surfaces) and facets:
        rings = [np.asarray(r["vertices"], dtype=np.float64).reshape(-1, 3) for r in facets]
        if all(len(r) == 2 for r in rings):  # a polygon: its edges
            surfaces.append({"name": "polygon", "kind": "lines", "lines": rings,
                             "coarse": True})
    meshes = [x["vertices"] for x in surfaces if x["kind"] == "mesh"]
    surfaces += _hand_planes(hand, meshes[0] if meshes else None)
    contacts = _contacts(files)
    landing = None
    real = [x for x in surfaces if x["name"] == "decimated mesh"]
    if method == "surface" and real and facets and "faces" in facets[0]:
        # facets of the surface: the plans on the mesh, each finger where it lands
        landing = (real[0]["vertices"], real[0]["faces"],
                   [np.asarray(r["faces"], dtype=np.int64) for r in facets])
    plans = _discrete_plans(files, contacts) + _coarse_plans(files, landing)
    return {"name": name, "notes": notes, "surfaces": surfaces, "contacts": contacts,
            "plans": plans}


def _contacts(files):
    """Contact positions and, per contact, the component with most grasps through it."""
    from ...pipeline.io.arrow import numpy_column, read_parquet

    if not _present(files.get("contacts")):
        return None
    ct = read_parquet(files["contacts"])
    if not ct.num_rows:
        return None
    cols = ["x", "y", "z"] if "z" in ct.column_names else ["x", "y"]
    pts = np.column_stack([numpy_column(ct.column(c)) for c in cols]).astype(np.float64)
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    comp = np.full(len(pts), -1, dtype=np.int64)
    sizes = {}
    if _present(files.get("grasps")):
        from ...pipeline.io.tables import list_column_to_array

        g = read_parquet(files["grasps"], columns=["points", "component"])
        if g.num_rows:
            ids = list_column_to_array(g.column("points"), len(g.column("points")[0]))
            c = numpy_column(g.column("component")).astype(np.int64)
            ncomp = int(c.max()) + 1
            size = np.bincount(c, minlength=ncomp)
            sizes = {int(k): int(size[k]) for k in np.nonzero(size)[0]}
            pair = (ids.astype(np.int64) * ncomp + c[:, None]).ravel()
            keys, counts = np.unique(pair, return_counts=True)
            point, cc = keys // ncomp, keys % ncomp
            # per contact, the component with most grasps through it (ties: the larger)
            order = np.lexsort((-size[cc], -counts, point))
            first = np.ones(len(order), dtype=bool)
            first[1:] = point[order][1:] != point[order][:-1]
            comp[point[order][first]] = cc[order][first]
    return {"points": pts, "component": comp, "sizes": sizes}


def _moved(before, after):
    """Indices of rows of ``after`` not in ``before`` and of ``before`` not in ``after``."""
    def key(p):
        return tuple(np.round(p, 12))

    b = {key(p) for p in before}
    a = {key(p) for p in after}
    return ([i for i, p in enumerate(after) if key(p) not in b],
            [i for i, p in enumerate(before) if key(p) not in a])


def _discrete_plans(files, contacts):
    plans = _by_query(_rows(files.get("plans")))
    if not plans or contacts is None:
        return []
    pts = contacts["points"]
    info = {int(r["query"]): r for r in _rows(files.get("queries"))}
    mu = _grasp_mu(files, plans, len(pts))
    paths = {}  # (query, path) -> its samples in step order
    for r in _rows(files.get("paths")):
        paths.setdefault((int(r["query"]), int(r["path"])), []).append(r)
    out = []
    for q, rows in plans.items():
        steps, before = [], None
        for r in rows:
            held = np.asarray(r["points"], dtype=np.int64)
            step = {"fingers": pts[held], "land": None, "lift": None, "paths": [],
                    "depth": float(r["score"])}
            grasp = " ".join(str(int(i)) for i in held)
            if r["action"] == "switch":
                step["land"], step["lift"] = pts[int(r["place"])], pts[int(r["release"])]
                text = (f"switch: a finger lands on contact {int(r['place'])} (green), then "
                        f"the one on contact {int(r['release'])} lifts (red)")
            elif r["action"] == "slide":
                moves = list(zip(r["slide_from"], r["slide_to"]))
                samples = paths.get((q, r["path"]))
                if samples:
                    pos = np.stack([np.asarray(p["positions"], dtype=np.float64).reshape(-1, 3)
                                    for p in sorted(samples, key=lambda p: p["step"])])
                    order = list(before)  # samples keep the fingers of the grasp slid from
                    step["paths"] = [pos[:, order.index(int(a))] for a, _ in moves]
                else:
                    step["paths"] = [np.stack([pts[int(a)], pts[int(b)]]) for a, b in moves]
                text = "slide: " + ", ".join(f"contact {int(a)} to {int(b)}" for a, b in moves) \
                    + " (orange: the fingertip's path on the surface)"
            else:
                text = "start grasp"
            need = mu.get(tuple(int(i) for i in held))
            need = "" if need is None else f", needs friction {need:.3g}"
            step["text"] = f"{text}; grasp {grasp}, LP depth {r['score']:.4g}{need}"
            steps.append(step)
            before = held
        out.append({"label": _label("plan", q, info.get(q)), "model": "mesh",
                    "steps": steps})
    return out


def _grasp_mu(files, plans, n):
    """The critical friction ``mu_min`` of every grasp the plans hold (by its contacts)."""
    from ...pipeline.io.arrow import numpy_column, read_parquet
    from ...pipeline.io.tables import list_column_to_array

    if not _present(files.get("grasps")):
        return {}
    g = read_parquet(files["grasps"], columns=["points", "mu_min"])
    if not g.num_rows or g.column("mu_min").null_count:
        return {}
    ids = list_column_to_array(g.column("points"), len(g.column("points")[0])).astype(np.int64)
    mu = numpy_column(g.column("mu_min"))
    keys = ids @ (n ** np.arange(ids.shape[1], dtype=np.int64))[::-1]
    order = np.argsort(keys)
    want = {tuple(int(i) for i in r["points"]) for rows in plans.values() for r in rows}
    out = {}
    for w in want:
        k = int(np.array(w, np.int64) @ (n ** np.arange(len(w), dtype=np.int64))[::-1])
        i = np.searchsorted(keys[order], k)
        if i < len(order) and keys[order[i]] == k:
            out[w] = float(mu[order[i]])
    return out


def _landed(landing, facets, pos):
    """Finger positions ``pos (m, 3)`` on ``facets (m,)`` moved where they land on the mesh:
    the closest point of each one's facet's faces (as the transfer check moves them)."""
    from ...continuous.transfer import to_surface

    v, f, faces = landing
    return to_surface(v, f, pos, on=(np.asarray(facets, dtype=np.int64), faces))[0]


def _coarse_plans(files, landing=None):
    """The facet plans: on the coarse model (or the polygon), or with ``landing`` (the
    mesh, its faces and each facet's faces) on the mesh, every finger, slide sample and
    landing where it touches the mesh (model ``facets``)."""
    from ...continuous.plans import SLIDE_SAMPLES

    plans = _by_query(_rows(files.get("facet_plans")))
    info = {int(r["query"]): r for r in _rows(files.get("facet_queries"))}
    out = []
    ts = np.linspace(0.0, 1.0, SLIDE_SAMPLES + 2)
    for q, rows in plans.items():
        steps, before, before_on = [], None, None
        for r in rows:
            pos = np.asarray(r["positions"], dtype=np.float64)
            k = len(r["facets"])
            pos = pos.reshape(k, -1)
            if pos.shape[1] == 2:
                pos = np.column_stack([pos, np.zeros(k)])
            on = pos
            if landing is not None:
                on = _landed(landing, r["facets"], pos)
            facets = " ".join(str(int(f)) for f in r["facets"])
            step = {"fingers": on, "land": None, "lift": None, "paths": [],
                    "depth": float(r["depth"])}
            if r["action"] == "switch" and before is not None:
                land, lift = _moved(before, pos)
                step["land"] = on[land[0]] if land else None
                step["lift"] = before_on[lift[0]] if lift else None
                text = (f"switch: a finger lands on facet {int(r['place'])} (green), then the "
                        f"one on facet {int(r['release'])} lifts (red)")
            elif r["action"] == "slide" and before is not None:
                moving = [i for i in range(k) if np.abs(before[i] - pos[i]).max() > 0]
                for i in moving:
                    line = (1 - ts)[:, None] * before[i] + ts[:, None] * pos[i]
                    step["paths"].append(
                        line if landing is None else
                        _landed(landing, [r["facets"][i]] * len(ts), line))
                text = "slide within the facets (orange)"
            else:
                text = "start grasp (a witness grasp of the plan's first node)"
            where = "; each finger where it lands on the mesh" if landing is not None else ""
            step["text"] = f"{text}; facets {facets}, LP depth {r['depth']:.4g}{where}"
            steps.append(step)
            before, before_on = pos, on
        kind = "facet plan" if landing is not None else "coarse model plan"
        label = _label(kind, q, info.get(q))
        held = (info.get(q) or {}).get("transfers")
        if held is not None:  # regrasp.continuous.transfer: the plan on the real surface
            label += "; holds on the mesh" if held else "; fails on the mesh"
        out.append({"label": label, "model": "coarse" if landing is None else "facets",
                    "steps": steps})
    return out


