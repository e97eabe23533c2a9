"""Simple polygons (2D objects): reading, checking, edges and boundary contacts.

The 2D half of the continuous switching graph (docs/design.md §7) works on
the edges of a simple polygon; the discrete 3-finger graph works on contacts
sampled on its boundary. Polygons are read from WKT (shapely) or SVG (the
``polygon``, ``polyline`` and ``rect`` elements and ``path`` data made of
straight segments: M, L, H, V, Z, absolute or relative), and always come out
counter-clockwise, so the inward normal of an edge is its direction turned
left.
"""

import os
import re

import numpy as np

from ..errors import PolygonError

#: Vertices closer than this (relative to the bounding-box diagonal) are merged.
MERGE_RTOL = 1e-9
#: Sampled contacts stay this far (relative to the edge length) from corners,
#: where the normal is undefined.
CORNER_GAP = 0.02


def check_polygon(vertices, name="polygon"):
    """Validate a simple polygon and return it counter-clockwise.

    Parameters
    ----------
    vertices : (v, 2) float
        Vertices in order, without repeating the first at the end (a repeated
        closing vertex is dropped).
    name : str
        Used in error messages.

    Returns
    -------
    (v, 2) float64
        Counter-clockwise, duplicate consecutive vertices and collinear
        vertices removed.

    Raises
    ------
    ValueError
        Non-finite coordinates, fewer than 3 vertices, no area, or a
        self-intersecting boundary.
    """
    from shapely.geometry import Polygon

    v = np.asanyarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2:
        raise ValueError(f"{name}: vertices must be (v, 2), got {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"{name}: non-finite coordinates")
    if len(v) and np.allclose(v[0], v[-1]):
        v = v[:-1]
    scale = float(np.ptp(v, axis=0).max()) if len(v) else 0.0
    if len(v) < 3 or scale == 0.0:
        raise ValueError(f"{name}: a polygon needs at least 3 distinct vertices")
    # drop repeated and collinear vertices
    keep = np.linalg.norm(v - np.roll(v, 1, axis=0), axis=1) > MERGE_RTOL * scale
    v = v[keep]
    if len(v) >= 3:
        a, b = np.roll(v, 1, axis=0) - v, np.roll(v, -1, axis=0) - v
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        v = v[np.abs(cross) > MERGE_RTOL * scale * scale]
    if len(v) < 3:
        raise ValueError(f"{name}: a polygon needs at least 3 non-collinear vertices")
    poly = Polygon(v)
    if not poly.is_valid:
        from shapely.validation import explain_validity

        raise ValueError(f"{name}: not a simple polygon ({explain_validity(poly)})")
    if poly.area <= (MERGE_RTOL * scale) ** 2:
        raise ValueError(f"{name}: the polygon encloses no area")
    signed = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    return v if signed > 0 else v[::-1].copy()


def edges(vertices):
    """Edges of a counter-clockwise polygon.

    Parameters
    ----------
    vertices : (v, 2) float

    Returns
    -------
    start : (v, 2) float64
        Edge ``i`` runs from vertex ``i`` to vertex ``i + 1``.
    direction : (v, 2) float64
        Unit direction.
    length : (v,) float64
    normal : (v, 2) float64
        Inward unit normal (the direction turned left).
    """
    v = np.asanyarray(vertices, dtype=np.float64)
    seg = np.roll(v, -1, axis=0) - v
    length = np.linalg.norm(seg, axis=1)
    direction = seg / length[:, None]
    normal = np.column_stack([-direction[:, 1], direction[:, 0]])
    return v.copy(), direction, length, normal


def sample_boundary(vertices, count, seed=0):
    """Contacts spread evenly along a polygon's boundary, clear of the corners.

    The perimeter is cut into ``count`` equal strata and one contact is drawn
    in each (jittered from ``seed``); contacts within ``CORNER_GAP`` of an
    edge's length from a corner are moved inside the edge.

    Parameters
    ----------
    vertices : (v, 2) float
        Counter-clockwise simple polygon.
    count : int
    seed : int

    Returns
    -------
    points : (count, 2) float64
    normals : (count, 2) float64
        Inward unit normals.
    edge : (count,) int64
    """
    count = int(count)
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    start, direction, length, normal = edges(vertices)
    rng = np.random.default_rng(seed)
    cum = np.concatenate([[0.0], np.cumsum(length)])
    s = (np.arange(count) + rng.random(count)) * (cum[-1] / count)
    edge = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(length) - 1)
    u = s - cum[edge]
    gap = CORNER_GAP * length[edge]
    u = np.clip(u, gap, length[edge] - gap)
    points = start[edge] + u[:, None] * direction[edge]
    return points, normal[edge].copy(), edge.astype(np.int64)


# --------------------------------------------------------------------------- files


def read_polygon(path):
    """Read the polygon of a WKT or SVG file.

    WKT: a POLYGON (its exterior; holes are ignored) or a MULTIPOLYGON (its
    largest polygon). SVG: the first ``polygon``, ``polyline``, ``rect`` or
    straight-segment ``path`` element; SVG's y axis points down, so y is
    negated to keep the shape's handedness.

    Returns
    -------
    (v, 2) float64
        Counter-clockwise vertices (see :func:`check_polygon`).

    Raises
    ------
    PolygonError
        Naming the file and the reason.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise PolygonError(f"cannot read ({exc.strerror})", path) from None
    if not data.strip():
        raise PolygonError("empty file", path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise PolygonError("not a text file", path) from None
    try:
        if ext == ".wkt":
            v = _from_wkt(text)
        elif ext == ".svg":
            v = _from_svg(text)
        else:
            raise ValueError(f"unsupported polygon format {ext!r} (wkt, svg)")
        return check_polygon(v, name="polygon")
    except ValueError as exc:
        raise PolygonError(str(exc), path) from None


def _from_wkt(text):
    import shapely.wkt
    from shapely.errors import ShapelyError

    try:
        geom = shapely.wkt.loads(text.strip())
    except (ShapelyError, ValueError) as exc:
        raise ValueError(f"not WKT ({str(exc).splitlines()[0]})") from None
    if geom.geom_type == "MultiPolygon":
        geom = max(geom.geoms, key=lambda g: g.area)
    if geom.geom_type != "Polygon":
        raise ValueError(f"expected a POLYGON, got a {geom.geom_type.upper()}")
    if geom.is_empty:
        raise ValueError("empty POLYGON")
    return np.asarray(geom.exterior.coords, dtype=np.float64)


def _numbers(text):
    return [float(t) for t in re.findall(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", text)]


def _from_svg(text):
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"not SVG ({exc})") from None
    for el in root.iter():
        tag = el.tag.rsplit("}", 1)[-1]
        if tag in ("polygon", "polyline"):
            nums = _numbers(el.get("points", ""))
            if len(nums) % 2:
                raise ValueError(f"<{tag}> points must come in x,y pairs")
            v = np.array(nums, dtype=np.float64).reshape(-1, 2)
        elif tag == "rect":
            x, y = float(el.get("x", 0)), float(el.get("y", 0))
            w, h = float(el.get("width", 0)), float(el.get("height", 0))
            v = np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]])
        elif tag == "path":
            v = _svg_path(el.get("d", ""))
        else:
            continue
        v[:, 1] = -v[:, 1]
        return v
    raise ValueError("no polygon, polyline, rect or path element")


def _svg_path(d):
    """Vertices of the first subpath of straight-segment SVG path data."""
    tokens = re.findall(r"[MmLlHhVvZz]|[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", d)
    if re.search(r"[AaCcQqSsTt]", d):
        raise ValueError("path data with curves is not supported (straight segments only)")
    pts, cur, cmd, i = [], np.zeros(2), None, 0
    while i < len(tokens):
        t = tokens[i]
        if t.isalpha():
            cmd = t
            i += 1
            if cmd in "Zz":
                break
            continue
        if cmd is None:
            raise ValueError("path data must start with a command")
        if cmd in "MmLl":
            xy = np.array([float(tokens[i]), float(tokens[i + 1])])
            i += 2
            if cmd in "Mm" and pts:
                break  # a second subpath: keep the first
            cur = xy if cmd.isupper() else cur + xy  # a first "m" is relative to (0, 0)
            pts.append(cur.copy())
            if cmd == "M":
                cmd = "L"
            elif cmd == "m":
                cmd = "l"
        elif cmd in "Hh":
            x = float(tokens[i])
            i += 1
            cur = np.array([cur[0] + x if cmd == "h" else x, cur[1]])
            pts.append(cur.copy())
        elif cmd in "Vv":
            y = float(tokens[i])
            i += 1
            cur = np.array([cur[0], cur[1] + y if cmd == "v" else y])
            pts.append(cur.copy())
    if len(pts) < 3:
        raise ValueError("path has fewer than 3 vertices")
    return np.array(pts, dtype=np.float64)


# --------------------------------------------------------------------------- summaries


def describe(vertices):
    """What the pipeline records of a 2D object: extents, diagonal, area (as ``volume``)."""
    v = np.asarray(vertices, dtype=np.float64)
    ext = np.ptp(v, axis=0)
    area = 0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    return {"kind": "polygon", "surface": "polygon", "faces": int(len(v)),
            "extents": [float(ext[0]), float(ext[1]), 0.0], "diagonal": float(np.linalg.norm(ext)),
            "facets": int(len(v)), "volume": float(abs(area))}


def edge_facets(vertices):
    """The polygon's edges as facets (z = 0).

    Returns inward normals (e, 3), lengths (e,) and ends (e, 2, 3).
    """
    start, direction, length, normal = edges(vertices)
    end = start + direction * length[:, None]
    z = np.zeros(len(start))
    ends = np.stack([np.column_stack([start, z]), np.column_stack([end, z])], axis=1)
    return np.column_stack([normal, z]), length, ends
