"""The viewer page: a plotly figure of a scene, its plans' steps as JSON, and the controls
(``page.html``, ``viewer.js`` beside this file)."""

import html
import json
import os

import numpy as np

#: the file name of the shared plotly library beside the pages
LIBRARY = "plotly.min.js"
#: components with a colour (and a legend entry) of their own; the rest share one
COLOURED = 8
PALETTE = ["#1f77b4", "#9467bd", "#17becf", "#8c564b", "#e377c2", "#bcbd22", "#7f7f7f",
           "#aec7e8"]
NO_GRASP = "#d0d0d0"
HELD, LAND, LIFT, PATH = "#111111", "#2ca02c", "#d62728", "#ff7f0e"
#: coordinates are written to this many significant digits of the object's size
DIGITS = 7
_HERE = os.path.dirname(__file__)


def _resource(name):
    with open(os.path.join(_HERE, name), encoding="utf-8") as f:
        return f.read()


def _points(scene):
    pts = [s["vertices"] for s in scene["surfaces"] if s["kind"] == "mesh" and not s.get("hand")]
    pts += [np.concatenate(s["lines"]) for s in scene["surfaces"] if s["kind"] == "lines"]
    if scene["contacts"] is not None:
        pts.append(scene["contacts"]["points"])
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def _extent(scene):
    """The scene's extent along x, y, z (None when it has no points)."""
    p = _points(scene)
    return p.max(axis=0) - p.min(axis=0) if len(p) else None


def _size(scene):
    p = _points(scene)
    size = float(np.abs(p).max()) if len(p) else 1.0
    return size if np.isfinite(size) and size > 0 else 1.0


def _xyz(points, decimals):
    """Three coordinate lists; ``None`` rows split polylines (plotly's gaps)."""
    cols = ([], [], [])
    for p in points:
        for k in range(3):
            cols[k].append(None if p is None else round(float(p[k]), decimals))
    return [list(c) for c in cols]


def _figure(scene, decimals):
    """The plotly figure as a plain dict (surfaces, contacts, empty finger traces), and the
    indices of its traces. (plotly.graph_objects would validate every value: a third of a
    second per page for nothing.)"""
    data = []
    index = {"mesh": [], "coarse": [], "contacts": []}
    for s in scene["surfaces"]:
        group = "coarse" if s.get("coarse") else "mesh"
        if s["kind"] == "mesh":
            x, y, z = _xyz(s["vertices"], decimals)
            i, j, k = (s["faces"][:, c].tolist() for c in range(3))
            data.append({"type": "mesh3d", "x": x, "y": y, "z": z, "i": i, "j": j, "k": k,
                         "name": s["name"], "flatshading": True, "showlegend": True,
                         "color": "#d9534f" if s.get("hand") else (
                             "#c9a57a" if group == "coarse" else "#9aa7c0"),
                         "opacity": 0.2 if s.get("hand") else (
                             0.45 if group == "mesh" else 0.6), "hoverinfo": "skip"})
        else:
            line = []
            for seg in s["lines"]:
                line += [seg[0], seg[1], None]
            x, y, z = _xyz(line, decimals)
            data.append({"type": "scatter3d", "x": x, "y": y, "z": z, "mode": "lines",
                         "name": s["name"], "line": {"color": "#7a5c3a", "width": 5},
                         "hoverinfo": "skip"})
        index[group].append(len(data) - 1)
    ct = scene["contacts"]
    if ct is not None:
        comp, sizes = ct["component"], ct["sizes"]
        ranked = sorted(sizes, key=lambda c: (-sizes[c], c))
        groups = [(f"component {c} ({sizes[c]} grasps)", comp == c, PALETTE[n])
                  for n, c in enumerate(ranked[:COLOURED])]
        rest = np.isin(comp, ranked[COLOURED:])
        if rest.any():
            groups.append((f"{len(ranked) - COLOURED} smaller components", rest, "#555555"))
        groups.append(("in no FC grasp", comp < 0, NO_GRASP))
        for label, sel, colour in groups:
            if not sel.any():
                continue
            ids = np.nonzero(sel)[0]
            x, y, z = _xyz(ct["points"][ids], decimals)
            data.append({"type": "scatter3d", "x": x, "y": y, "z": z, "mode": "markers",
                         "name": label, "marker": {"size": 3, "color": colour},
                         "text": [f"contact {i}" for i in ids], "hoverinfo": "text"})
            index["contacts"].append(len(data) - 1)
    for key, label, style in (
            ("paths", "slide path", {"mode": "lines", "line": {"color": PATH, "width": 7}}),
            ("fingers", "fingers", {"mode": "markers", "marker": {
                "size": 9, "color": HELD, "line": {"color": "#ffffff", "width": 1}}}),
            ("land", "finger landing", {"mode": "markers", "marker": {
                "size": 11, "color": LAND, "symbol": "circle-open", "line": {"width": 4}}}),
            ("lift", "finger lifting", {"mode": "markers", "marker": {
                "size": 9, "color": LIFT, "symbol": "diamond"}})):
        data.append({"type": "scatter3d", "x": [], "y": [], "z": [], "name": label,
                     "hoverinfo": "skip", **style})
        index[key] = len(data) - 1
    axis = {"showbackground": True, "backgroundcolor": "#e5ecf6", "gridcolor": "#ffffff",
            "zerolinecolor": "#ffffff"}
    layout_scene = {"aspectmode": "data", **{f"{c}axis": {**axis, "title": {"text": c}}
                                             for c in "xyz"},
                    "camera": {"eye": {"x": 1.6, "y": 1.6, "z": 1.1}}}  # the whole object
    extent = _extent(scene)
    if extent is not None and extent[2] == 0:  # a planar object (a polygon): seen from above
        big = max(extent[0], extent[1]) or 1.0
        layout_scene.update(
            aspectmode="manual", zaxis={"visible": False},
            aspectratio={"x": extent[0] / big, "y": extent[1] / big, "z": 0.05},
            camera={"eye": {"x": 0, "y": 0, "z": 1.6}, "up": {"x": 0, "y": 1, "z": 0}})
    layout = {"scene": layout_scene, "margin": {"l": 0, "r": 0, "t": 0, "b": 0},
              "height": 640, "legend": {"itemsizing": "constant", "x": 0, "y": 1},
              "uirevision": "keep", "font": {"color": "#2a3f5f"}}
    return {"data": data, "layout": layout}, index


def _frames(scene, decimals):
    """Every plan's steps as the finger traces' coordinates (JSON for the page)."""
    out = []
    for plan in scene["plans"]:
        steps = []
        for s in plan["steps"]:
            line = []
            for p in s["paths"]:
                line += list(p) + [None]
            steps.append({
                "text": s["text"], "fingers": _xyz(s["fingers"], decimals),
                "land": _xyz([] if s["land"] is None else [s["land"]], decimals),
                "lift": _xyz([] if s["lift"] is None else [s["lift"]], decimals),
                "paths": _xyz(line, decimals)})
        out.append({"label": plan["label"], "model": plan["model"], "steps": steps})
    return out


def page(scene, library="embed"):
    """The viewer page of a scene (from :func:`load`) as HTML text.

    Parameters
    ----------
    scene : dict
    library : {"embed", "beside"}
        ``embed`` puts plotly in the page (one file that opens anywhere, about
        5 MB); ``beside`` loads ``plotly.min.js`` from the page's folder
        (:func:`write_library`).
    """
    import plotly.io as pio

    if library not in ("embed", "beside"):
        raise ValueError(f"library must be 'embed' or 'beside', not {library!r}")
    decimals = int(DIGITS - np.ceil(np.log10(_size(scene))))
    fig, index = _figure(scene, decimals)
    frames = _frames(scene, decimals)
    body = pio.to_html(fig, full_html=False, div_id="viewer", validate=False,
                       include_plotlyjs=True if library == "embed" else LIBRARY,
                       config={"displaylogo": False, "responsive": True})
    data = {"index": index, "plans": frames}
    text = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    name = html.escape(scene["name"])
    ct = scene["contacts"]
    parts = []
    if ct is not None:
        n = len(ct["sizes"])
        parts.append(f"{len(ct['points'])} contacts, {sum(ct['sizes'].values())} FC grasps "
                     f"in {n} component{'' if n == 1 else 's'}")
    kinds = {"mesh": 0, "coarse": 0, "facets": 0}
    for p in scene["plans"]:
        kinds[p["model"]] += 1
    facet = (f"{kinds['facets']} on the facets, landed on the mesh" if kinds["facets"] else
             f"{kinds['coarse']} on the coarse model")
    parts.append(f"{kinds['mesh']} plans on the contacts, {facet}" if ct is not None
                 else f"{kinds['coarse']} plans on the polygon")
    parts.append("drag to turn the object, scroll to zoom, click the legend to hide a part")
    options = "".join(f'<option value="{k}">{html.escape(p["label"])}</option>'
                      for k, p in enumerate(scene["plans"]))
    notes = "".join(f'<p class="note">{html.escape(n)}</p>' for n in scene["notes"])
    if not scene["plans"]:
        notes += '<p class="note">no plan to show</p>'
        options = "<option>none</option>"
    return _resource("page.html").format(title=f"regrasp: {name}", summary=html.escape("; ".join(parts)),
                        notes=notes, options=options, figure=body, data=text,
                        script=_resource("viewer.js"), disabled="" if scene["plans"] else " disabled")


def write_library(folder):
    """Copy plotly's library into ``folder`` (for pages written with ``library="beside"``)."""
    from plotly.offline import get_plotlyjs

    from ...pipeline.io.artifacts import atomic_write

    path = os.path.join(folder, LIBRARY)

    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(get_plotlyjs())
    atomic_write(path, write)
    return path


def write(scene, out, library="embed"):
    """Write a scene's page to ``out`` atomically."""
    from ...pipeline.io.artifacts import atomic_write

    text = page(scene, library)

    def put(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
    atomic_write(out, put)
    return out
