"""The bad-input corpus: dataset files a run meets when nobody curated the folder.

``python tests/corpus.py FOLDER`` writes every case into ``FOLDER`` (a dataset folder);
``tests/test_corpus.py`` runs the workflow on it. Each case is one object (or, for the
name cases, the files that make one name) and what must come of it:

- ``rejected``: the object is rejected with a one-line reason naming its file and the
  words given;
- ``ok``: odd but valid, processed (``words``, if any, must be in a note of its load
  stage or, for query files, in its ``user_query_error``);
- ``problem``: no job runs for the name, and the summary names the files;
- ``skipped``: not an object at all (a dot-file).

Every case is checked in the test process, through the stage that reads its file
(``tests/test_corpus.py``); the cases in :data:`WORKFLOW` also go through one whole
workflow run, which shows that each kind of outcome reaches the summary and the run's end
and that one bad object costs the others nothing.

The table of outcomes in docs/corpus.md is ``python tests/corpus.py --table RESULTS`` of a
run on the corpus.
"""

import json
import struct
import sys
from pathlib import Path

import numpy as np

#: Files outside the dataset folder that the corpus's references point at; a test
#: checks that no loader ever opens them.
SENTINELS = ("secret.mtl", "secret.bin", "secret.png")

# ---------------------------------------------------------------------- geometry


def _box(ext=(1.0, 0.6, 0.4), center=(0.0, 0.0, 0.0)):
    """Vertices and outward triangles of a box."""
    e = np.asarray(ext, float) / 2
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    v = v * e + np.asarray(center, float)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def _obj(v, f, head=""):
    lines = [head] if head else []
    lines += [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in np.asarray(v, float)]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in f]
    return ("\n".join(lines) + "\n").encode()


def _stl_binary(v, f):
    tri = np.asarray(v, float)[np.asarray(f)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    rec = np.zeros(len(tri), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"], rec["v"] = n, tri
    return b"\0" * 80 + struct.pack("<I", len(tri)) + rec.tobytes()


def _stl_ascii(v, f):
    out = ["solid s"]
    for face in np.asarray(f):
        out += ["facet normal 0 0 0", "outer loop"]
        out += ["vertex " + " ".join(repr(float(c)) for c in v[i]) for i in face]
        out += ["endloop", "endfacet"]
    return ("\n".join(out + ["endsolid s"]) + "\n").encode()


def _sphere(n_faces):
    """A closed UV sphere with about ``n_faces`` triangles (vertices, faces)."""
    rings = max(3, int(round((n_faces / 2) ** 0.5)))
    segs = max(3, int(round(n_faces / (2 * rings))))
    th = np.linspace(0, np.pi, rings + 1)[1:-1]
    ph = np.linspace(0, 2 * np.pi, segs, endpoint=False)
    ring = np.stack([np.outer(np.sin(th), np.cos(ph)), np.outer(np.sin(th), np.sin(ph)),
                     np.repeat(np.cos(th)[:, None], segs, 1)], -1).reshape(-1, 3)
    v = np.vstack([[0, 0, 1], ring, [0, 0, -1]])
    k = np.arange(segs)
    faces = [np.column_stack([np.zeros(segs, int), 1 + k, 1 + (k + 1) % segs])]
    for r in range(rings - 2):
        a, b = 1 + r * segs + k, 1 + r * segs + (k + 1) % segs
        faces += [np.column_stack([a, a + segs, b]), np.column_stack([b, a + segs, b + segs])]
    last = len(v) - 1
    a, b = 1 + (rings - 2) * segs + k, 1 + (rings - 2) * segs + (k + 1) % segs
    faces.append(np.column_stack([a, np.full(segs, last), b]))
    return v, np.vstack(faces)


def _gltf(uri_buffer=None, uri_image=None):
    """A glTF of the box; its buffer embedded (data URI) unless ``uri_buffer`` is given."""
    import base64

    v, f = _box()
    blob = v.astype("<f4").tobytes() + f.astype("<u4").tobytes()
    uri = uri_buffer or "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"uri": uri, "byteLength": len(blob)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 96},
                        {"buffer": 0, "byteOffset": 96, "byteLength": 144}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3",
                       "min": v.min(0).tolist(), "max": v.max(0).tolist()},
                      {"bufferView": 1, "componentType": 5125, "count": 36, "type": "SCALAR"}],
    }
    if uri_image:
        doc["images"] = [{"uri": uri_image}]
        doc["textures"] = [{"source": 0}]
        doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
        doc["meshes"][0]["primitives"][0]["material"] = 0
    return json.dumps(doc).encode(), blob


def _glb_with_uri(uri):
    """A GLB whose buffer is not in the file but at ``uri``."""
    doc, _ = _gltf(uri_buffer=uri)
    doc += b" " * (-len(doc) % 4)
    return b"glTF" + struct.pack("<II", 2, 12 + 8 + len(doc)) + struct.pack(
        "<I4s", len(doc), b"JSON") + doc


def _queries(rows):
    return ("query,role,x,y,z\n" + "".join(",".join(map(str, r)) + "\n" for r in rows)).encode()


def _box_corners(scale=0.98):
    ext = np.array([1.0, 0.6, 0.4]) / 2 * scale
    start = np.array([(1, 1, 1), (-1, -1, 1), (1, -1, -1), (-1, 1, -1)]) * ext
    goal = np.array([(-1, -1, -1), (1, 1, -1), (1, -1, 1), (-1, 1, 1)]) * ext
    return start, goal


def _query_rows(qid=0, start=None, goal=None, k=4):
    s, g = _box_corners()
    s = s[:k] if start is None else start
    g = g[:k] if goal is None else goal
    return [(qid, "start", *p) for p in s] + [(qid, "goal", *p) for p in g]


def _facet_rows(qid=0):
    """A facet query of the box: its 4 fingers on 4 faces, twice."""
    s = [(0.5, 0.0, 0.0), (-0.5, 0.0, 0.0), (0.0, 0.3, 0.05), (0.0, -0.3, -0.05)]
    g = [(0.0, 0.0, 0.2), (0.0, 0.0, -0.2), (0.2, 0.3, 0.0), (-0.2, -0.3, 0.0)]
    return [(qid, "start", *p) for p in s] + [(qid, "goal", *p) for p in g]


# ---------------------------------------------------------------------- the cases


#: The cases of the workflow run: one of each kind of rejection (a mesh's bytes, its
#: numbers, its shape, a cloud, a polygon, a reference out of the folder); of the odd but
#: valid ones, a file of two bodies, the boxes in odd units, the 2 M-face sphere and an
#: OBJ that references a file out of the folder; every name problem; a box with bad query
#: files of both kinds. The others differ from these only in what their first stage reads, which the
#: in-process checks cover.
WORKFLOW = {"good_box", "random_stl", "nan_stl", "one_triangle", "three_points", "bowtie",
            "gltf_buffer_outside", "svg_entity", "two_bodies", "huge_coordinates", "tiny",
            "two_million_faces", "mtllib_outside", "queries_both",
            "twin", "with space", "tasse_café", ".hidden"}


def _case(name, files, expect, words="", what=""):
    return {"name": name, "files": files, "expect": expect, "words": words, "what": what,
            "workflow": name in WORKFLOW}


def cases():
    """Every case: dicts with ``name``, ``files`` ({file name: bytes}), ``expect``,
    ``words`` and ``what``."""
    rng = np.random.default_rng(13)
    bv, bf = _box()
    box_stl = _stl_binary(bv, bf)
    out = [_case("good_box", {"good_box.stl": box_stl}, "ok", what="a box (the reference)")]

    # -- meshes
    for ext in ("obj", "stl", "ply", "off", "glb", "gltf"):
        out.append(_case(f"random_{ext}", {f"random_{ext}.{ext}": rng.bytes(4096)}, "rejected",
                         "unreadable", f"4 KB of random bytes as .{ext}"))
    out.append(_case("truncated_stl", {"truncated_stl.stl": box_stl[:-150]}, "rejected",
                     "unreadable", "a binary STL cut short of its last 3 triangles"))
    nan_v = bv.copy()
    nan_v[3, 1] = np.nan
    out.append(_case("nan_stl", {"nan_stl.stl": _stl_ascii(nan_v, bf)}, "rejected",
                     "non-finite", "an ASCII STL with a nan coordinate"))
    inf_v = bv.copy()
    inf_v[5, 2] = np.inf
    out.append(_case("inf_stl", {"inf_stl.stl": _stl_ascii(inf_v, bf)}, "rejected",
                     "non-finite", "an ASCII STL with an inf coordinate"))
    out.append(_case("obj_index_high", {"obj_index_high.obj": _obj(bv, np.r_[bf, [[0, 1, 40]]])},
                     "rejected", "face index 41 is out of range", "an OBJ face indexing vertex 41 of 8"))
    neg = _obj(bv, bf).decode().replace("f 1 2 4", "f -1 -2 -4").encode()
    out.append(_case("obj_index_negative", {"obj_index_negative.obj": neg}, "ok",
                     what="an OBJ with negative (relative) face indices, valid OBJ"))
    zero = _obj(bv, bf).decode().replace("f 1 2 4", "f 0 2 4").encode()
    out.append(_case("obj_index_zero", {"obj_index_zero.obj": zero}, "rejected",
                     "face index", "an OBJ face with index 0 (OBJ counts from 1)"))
    out.append(_case("empty_stl", {"empty_stl.stl": b""}, "rejected", "empty file",
                     "an empty file"))
    out.append(_case("blank_obj", {"blank_obj.obj": b"  \n\t\n   \n"}, "rejected",
                     "no geometry", "a file of whitespace"))
    out.append(_case("one_triangle", {"one_triangle.obj": _obj(bv[:3], [[0, 1, 2]])},
                     "rejected", "encloses no volume", "a single triangle"))
    v2, f2 = _box(center=(3, 0, 0))
    twin = _obj(np.r_[bv, v2], np.r_[bf, f2 + 8])
    out.append(_case("two_bodies", {"two_bodies.obj": twin}, "ok", "bodies",
                     "two disjoint boxes of equal size: one is kept, the note says so"))
    c1, cf = _box((1, 1, 1), (0, 0, 0))
    c2, _ = _box((1, 1, 1), (1, 1, 0))  # shares the edge x = y = 0.5
    out.append(_case("cubes_share_edge", {"cubes_share_edge.obj": _obj(np.r_[c1, c2],
                                                                         np.r_[cf, cf + 8])},
                     "ok", "bodies", "two cubes sharing one edge (non-manifold)"))
    out.append(_case("inverted", {"inverted.obj": _obj(bv, bf[:, ::-1])}, "ok",
                     what="a box with every face wound inwards"))
    sv, sf = _box((1, 1, 1))
    cross_v, cross_f = _box((2.0, 0.3, 0.3))
    out.append(_case("self_intersecting", {"self_intersecting.obj":
                                           _obj(np.r_[sv, cross_v], np.r_[sf, cross_f + 8])},
                     "ok", "bodies", "a cube pierced by a bar (one file, two shells crossing)"))
    out.append(_case("huge_coordinates", {"huge_coordinates.stl": _stl_ascii(bv * 1e30, bf)},
                     "ok", what="a box 1e30 across (an odd unit)"))
    out.append(_case("tiny", {"tiny.stl": _stl_ascii(bv * 1e-9, bf)}, "ok",
                     what="a box 1e-9 across"))
    out.append(_case("too_large", {"too_large.stl": _stl_ascii(bv * 1e200, bf)}, "rejected",
                     "coordinates out of range", "a box 1e200 across (its volume overflows)"))
    hv, hf = _sphere(2_000_000)
    out.append(_case("two_million_faces", {"two_million_faces.stl": _stl_binary(hv, hf)}, "ok",
                     what=f"a sphere of {len(hf):,} faces (decimated like any mesh)"))

    # -- point clouds
    out.append(_case("three_points", {"three_points.xyz": _xyz(rng.normal(size=(3, 3)))},
                     "rejected", "too few points", "3 points"))
    out.append(_case("same_point", {"same_point.xyz": _xyz(np.ones((50, 3)))}, "rejected",
                     "distinct", "50 copies of one point"))
    ball, nrm = _ball(400)
    nrm[::7] = np.nan
    out.append(_case("nan_normals", {"nan_normals.xyzn": _xyz(np.hstack([ball, nrm]))},
                     "rejected", "non-finite", "a cloud with NaN normals in every 7th row"))
    pcd = b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nCOUNT 1 1 1\n" \
          b"WIDTH 3\nPOINTS 3\nDATA ascii\n0 0 0\n1 0 0\n0 1 0\n"
    out.append(_case("bad_header", {"bad_header.pcd": pcd}, "rejected", "unreadable",
                     "a PCD whose SIZE line lists 2 sizes for 3 fields"))
    text_rows = _xyz(ball[:40]) + b"hello world again\n" + _xyz(ball[40:80])
    out.append(_case("text_rows", {"text_rows.xyz": text_rows}, "rejected", "unreadable",
                     "an XYZ file with a row of words"))
    out.append(_case("sparse_cloud", {"sparse_cloud.xyz": _xyz(rng.uniform(size=(30, 3)))},
                     "rejected", "too sparse", "30 points far apart, without normals"))
    nan_v = bv.copy()
    nan_v[3, 0] = np.nan
    out.append(_case("nan_obj", {"nan_obj.obj": _obj(nan_v, bf)}, "rejected",
                     "non-finite", "an OBJ with a nan vertex coordinate"))

    # -- polygons
    out.append(_case("bowtie", {"bowtie.wkt": b"POLYGON ((0 0, 1 1, 1 0, 0 1, 0 0))"},
                     "rejected", "not a simple polygon", "a self-intersecting WKT"))
    out.append(_case("empty_polygon", {"empty_polygon.wkt": b"POLYGON EMPTY"}, "rejected",
                     "empty POLYGON", "POLYGON EMPTY"))
    out.append(_case("no_shape", {"no_shape.svg": b'<svg xmlns="http://www.w3.org/2000/svg">'
                                                  b"<text>hi</text></svg>"},
                     "rejected", "no polygon", "an SVG with text only"))
    out.append(_case("curves", {"curves.svg": b'<svg xmlns="http://www.w3.org/2000/svg">'
                                              b'<path d="M 0 0 C 1 1 2 1 3 0 Z"/></svg>'},
                     "rejected", "curves", "an SVG path of Bezier curves"))

    # -- query files beside a good box (its graph must not change)
    qcases = {
        "missing_roles": ([r for r in _query_rows() if r[1] == "start"], "goal points"),
        "wrong_rows": (_query_rows()[:-1], "needs 4 goal points, got 3"),
        "non_numeric": ([(0, "start", "a", 0, 0)] + _query_rows()[1:], "must be numbers"),
        "far_points": (_query_rows(start=_box_corners()[0] + 50.0), "not on the object"),
        "duplicate_ids": (_query_rows() + _query_rows(), "more than one query"),
    }
    out.append(_case("q_missing_columns", {"q_missing_columns.stl": box_stl,
                                           "q_missing_columns.queries.csv":
                                           b"query,role,x\n0,start,1\n"},
                     "ok", "needs columns", "discrete queries: a header without y and z"))
    for key, (rows, words) in qcases.items():
        name = f"q_{key}"
        out.append(_case(name, {f"{name}.stl": box_stl, f"{name}.queries.csv": _queries(rows)},
                         "ok", words, f"discrete queries: {key.replace('_', ' ')}"))
    frows = _facet_rows()
    fcases = {
        "missing_roles": ([r for r in frows if r[1] == "start"], "goal points"),
        "wrong_rows": (frows[:-1], "needs 4 goal points, got 3"),
        "non_numeric": ([(0, "start", 0, "b", 0)] + frows[1:], "must be numbers"),
        "far_points": ([(r[0], r[1], r[2] + 50.0, r[3], r[4]) for r in frows],
                       "from the object's boundary"),
        "duplicate_ids": (frows + frows, "more than one query"),
    }
    for key, (rows, words) in fcases.items():
        name = f"fq_{key}"
        out.append(_case(name, {f"{name}.stl": box_stl,
                                f"{name}.facet_queries.csv": _queries(rows)},
                         "ok", words, f"facet queries: {key.replace('_', ' ')}"))

    far = _queries(_query_rows(start=_box_corners()[0] + 50.0))
    ffar = _queries([(r[0], r[1], r[2] + 50.0, r[3], r[4]) for r in frows])
    out.append(_case("queries_both", {"queries_both.stl": box_stl,
                                      "queries_both.queries.csv": far,
                                      "queries_both.facet_queries.csv": ffar}, "ok",
                     "not on the object", "discrete and facet query files, both far off"))

    # -- names
    out.append(_case("twin", {"twin.stl": box_stl, "twin.obj": _obj(bv, bf)}, "problem",
                     "share the name", "twin.stl and twin.obj: one stem"))
    out.append(_case("with space", {"with space.stl": box_stl}, "problem", "rename",
                     "a space in the file name"))
    out.append(_case("tasse_café", {"tasse_café.stl": box_stl}, "problem", "rename",
                     "a non-ASCII letter in the file name"))
    out.append(_case(".hidden", {".hidden.stl": box_stl}, "skipped",
                     what="a dot-file (an editor's or the Finder's) is not an object"))

    # -- containment: references out of the folder
    mtl = _obj(bv, bf, head="mtllib ../../secret.mtl\nusemtl m")
    out.append(_case("mtllib_outside", {"mtllib_outside.obj": mtl}, "ok",
                     what="an OBJ whose mtllib is ../../secret.mtl: the material is not read"))
    absolute = _obj(bv, bf, head="mtllib /tmp/secret.mtl\nusemtl m")
    out.append(_case("mtllib_absolute", {"mtllib_absolute.obj": absolute}, "ok",
                     what="an OBJ whose mtllib is an absolute path"))
    doc, _ = _gltf(uri_buffer="../../secret.bin")
    out.append(_case("gltf_buffer_outside", {"gltf_buffer_outside.gltf": doc}, "rejected",
                     "outside", "a glTF whose buffer is ../../secret.bin"))
    doc, _ = _gltf(uri_buffer="/tmp/secret.bin")
    out.append(_case("gltf_buffer_absolute", {"gltf_buffer_absolute.gltf": doc}, "rejected",
                     "outside", "a glTF whose buffer is an absolute path"))
    doc, _ = _gltf(uri_image="../../secret.png")
    out.append(_case("gltf_image_outside", {"gltf_image_outside.gltf": doc}, "ok",
                     what="a glTF whose texture image is ../../secret.png: not read"))
    out.append(_case("glb_buffer_outside", {"glb_buffer_outside.glb":
                                            _glb_with_uri("../../secret.bin")},
                     "rejected", "outside", "a GLB whose buffer is ../../secret.bin"))
    doc, blob = _gltf(uri_buffer="gltf_buffer_inside.bin")
    out.append(_case("gltf_buffer_inside", {"gltf_buffer_inside.gltf": doc,
                                            "gltf_buffer_inside.bin": blob}, "ok",
                     what="a glTF with its buffer in a file beside it (valid)"))
    xxe = (b'<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY x SYSTEM "../../secret.bin">]>'
           b'<svg xmlns="http://www.w3.org/2000/svg"><text>&x;</text>'
           b'<polygon points="0,0 2,0 2,1 0,1"/></svg>')
    out.append(_case("svg_entity", {"svg_entity.svg": xxe}, "rejected", "not SVG",
                     "an SVG with an external entity (../../secret.bin)"))
    return out


def _xyz(a):
    return "".join(" ".join(repr(float(x)) for x in row) + "\n" for row in a).encode()


def _ball(n, radius=0.5):
    i = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * i / n)
    theta = np.pi * (1.0 + 5.0**0.5) * i
    nrm = np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi),
                           np.cos(phi)])
    return radius * nrm, nrm.copy()


def write(folder, workflow_only=False):
    """Write every case (or those of :data:`WORKFLOW`) into ``folder`` (a dataset folder)
    and the sentinels two levels up (where the cases' ``../../`` references point).
    Returns the cases written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    all_cases = [c for c in cases() if c["workflow"] or not workflow_only]
    for case in all_cases:
        for name, data in case["files"].items():
            (folder / name).write_bytes(data)
    outside = folder.resolve().parents[1]
    for name in SENTINELS:
        (outside / name).write_bytes(b"sentinel: a loader must never open this file\n")
    return all_cases


def table(results):
    """The corpus table (Markdown) from a run's results folder."""
    import pyarrow.parquet as pq

    results = Path(results)
    rows = {r["object"]: r for r in pq.read_table(results / "summary.parquet").to_pylist()}
    lines = ["| case | input | outcome | reason, or what the run noted |", "|---|---|---|---|"]
    for case in cases():
        r = rows.get(case["name"])
        if r is None:
            outcome, said = "not an object", "skipped by discovery"
        else:
            outcome, said = r["status"], r["reason"] or ""
            folder = results / "objects" / case["name"]
            if outcome == "ok":
                notes = []
                for stage, key in (("load", "notes"), ("plan", "user_query_error")):
                    path = folder / f"{stage}.json"
                    if path.exists():
                        value = json.loads(path.read_text()).get(key) or []
                        notes += value if isinstance(value, list) else [value]
                facet = results / "facet_queries" / f"object={case['name']}" / "part-0.parquet"
                if case["name"].startswith("fq_") and facet.exists():
                    stats = results / "facet_stats" / f"object={case['name']}" / "part-0.parquet"
                    err = pq.read_table(stats).to_pylist()[0]["facet_user_query_error"]
                    user = [q["reason"] for q in pq.read_table(facet).to_pylist()
                            if q["source"].startswith("user")]
                    notes += [err] if err else [f"user query: {u}" for u in user if u]
                said = "; ".join(notes)
        said = said.replace(str(results.parent), "").replace("|", "\\|")
        lines.append(f"| `{case['name']}` | {case['what']} | {outcome} | {said} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--table":
        print(table(sys.argv[2]), end="")
    elif len(sys.argv) == 2:
        written = write(sys.argv[1])
        print(f"{len(written)} cases written to {sys.argv[1]}")
    else:
        sys.exit("usage: python tests/corpus.py FOLDER | --table RESULTS")
