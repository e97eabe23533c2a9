"""Figures for the workflow report (matplotlib, no screen needed).

- :func:`object_figure`: an object with its contacts, its facets over the mesh
  (surface facets: their borders, each face coloured by its angle to its facet, what
  the facet's cone is narrowed by; coarse facets: the coarse model, coloured by where
  it parts from the mesh), and one regrasp plan drawn step by step (the grasp after
  each step; the placed finger green, the released one red);
- :func:`overview_figure`: graph size, components and plan lengths across
  the objects of a run.
"""

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _surface(ax, mesh, alpha=0.15):
    vertices, faces = mesh
    tri = vertices[faces]
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.add_collection3d(Poly3DCollection(tri, facecolor=(0.6, 0.65, 0.75, alpha),
                                         edgecolor=(0.4, 0.45, 0.55, 0.05), linewidths=0.2))
    used = vertices[np.unique(faces)] if len(faces) else vertices
    lo, hi = used.min(axis=0), used.max(axis=0)
    c = (lo + hi) / 2
    r = (hi - lo).max() / 2
    for set_lim, k in ((ax.set_xlim, 0), (ax.set_ylim, 1), (ax.set_zlim, 2)):
        set_lim(c[k] - r, c[k] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.set_axis_off()


def _shared_edges(faces):
    """Every edge two faces share: ``(edge (S, 2) vertex ids, face_a (S,), face_b (S,))``
    (numpy alone; the draw job loads no trimesh)."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    edge = np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    face = np.repeat(np.arange(len(f)), 3)
    order = np.lexsort((edge[:, 1], edge[:, 0]))
    edge, face = edge[order], face[order]
    pair = np.flatnonzero((edge[1:] == edge[:-1]).all(axis=1))  # an edge's two faces
    return edge[pair], face[pair], face[pair + 1]


def sharp_edges(vertices, faces, angle_deg=1.0):
    """Segments (S, 2, 3) of the edges whose two faces' normals are more than ``angle_deg``
    apart: a polyhedral model's facet borders."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    edge, a, b = _shared_edges(f)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    cos = np.clip((n[a] * n[b]).sum(axis=1), -1.0, 1.0)
    return v[edge[np.arccos(cos) > np.radians(angle_deg)]]


def facet_borders(vertices, faces, label):
    """Segments (S, 2, 3) of the edges between faces of different ``label``: the borders of
    the surface's facets."""
    edge, a, b = _shared_edges(faces)
    lab = np.asarray(label)
    return np.asarray(vertices, dtype=np.float64)[edge[lab[a] != lab[b]]]


def face_angles(vertices, faces, label):
    """Each face's angle (degrees) to its facet's normal, as
    :func:`regrasp.geometry.mesh.surface_facets` makes it (the centre of the least cap of
    its faces' normals, :func:`~regrasp.geometry.mesh.facets.cap_centre`; a lone face's own);
    0 for a face in no facet (label -1). Numpy alone (the draw job loads no trimesh)."""
    from ..geometry.mesh.facets import cap_centre

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    lab = np.asarray(label, dtype=np.int64)
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = cross / np.maximum(np.linalg.norm(cross, axis=1), 1e-300)[:, None]
    out = np.zeros(len(f))
    order = np.argsort(lab, kind="stable")
    cuts = np.searchsorted(lab[order], np.arange(int(lab.max(initial=-1)) + 2))
    for k in range(len(cuts) - 1):
        fid = order[cuts[k]:cuts[k + 1]]
        if len(fid):
            c = cap_centre(n[fid]) if len(fid) > 1 else n[fid[0]]
            out[fid] = np.degrees(np.arccos(np.clip(n[fid] @ c, -1.0, 1.0)))
    return out


def _facets_panel(ax, mesh, face_facet, segment):
    """The surface's facets: their borders (black) over the mesh, each face coloured by its
    angle to its facet's normal (what that facet's cone is narrowed by at most)."""
    from matplotlib import colormaps
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    vertices, faces = mesh
    ang = face_angles(vertices, faces, face_facet)
    top = max(float(ang.max()) if len(ang) else 0.0, 1e-6)
    colours = colormaps["magma_r"](np.clip(ang / top, 0.0, 1.0))
    colours[:, 3] = 0.55
    _surface(ax, mesh, alpha=0.0)
    ax.add_collection3d(Poly3DCollection(vertices[faces], facecolors=colours, linewidths=0,
                                         shade=False))
    ax.add_collection3d(Line3DCollection(facet_borders(vertices, faces, face_facet),
                                         colors="0.2", linewidths=0.25))
    ax.set_title(f"facets of the surface: {segment.get('facets', '?')}\n"
                 f"faces within {top:.1f} deg of their facet (dark)", fontsize=8)


def _coarse_panel(ax, mesh, coarse_path, segment, deviation=None):
    """The coarse model's edges (black) over the mesh, each mesh face coloured by its
    distance to the model (a fraction of the diagonal): where the two part.

    ``deviation``: those distances (the segment stage's labels); computed when None."""
    from matplotlib import colormaps
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    from ..pipeline.io.artifacts import read_mesh_arrays

    vertices, faces = mesh
    cv, cf = read_mesh_arrays(coarse_path)
    if deviation is None:
        import trimesh

        from ..geometry.mesh import face_deviation

        deviation = face_deviation(trimesh.Trimesh(vertices, faces, process=False),
                                   trimesh.Trimesh(cv, cf, process=False))
    dev = np.asarray(deviation, dtype=np.float64)
    top = max(float(dev.max()) if len(dev) else 0.0, 1e-6)
    colours = colormaps["magma_r"](np.clip(dev / top, 0.0, 1.0))
    colours[:, 3] = 0.55
    _surface(ax, mesh, alpha=0.0)
    # unshaded: the colour is the distance alone
    ax.add_collection3d(Poly3DCollection(vertices[faces], facecolors=colours, linewidths=0,
                                         shade=False))
    # the model's edges between faces that are not coplanar: its facets' borders
    ax.add_collection3d(Line3DCollection(sharp_edges(cv, cf), colors="k", linewidths=0.8))
    err = segment.get("coarse_error")
    ax.set_title(f"coarse model: {segment.get('coarse_method', '?')}, "
                 f"{segment.get('facets', '?')} facets\n"
                 f"error {err:.1%} of the diagonal (dark: up to {top:.1%})"
                 if err is not None else "coarse model", fontsize=8)


def object_figure(name, mesh_path, contacts_path, plans_path, status, out_png, max_steps=5,
                  paths_path=None, coarse_path=None, segment=None, labels_path=None):
    """Picture of one object, its contacts, its coarse model and one plan, step by step.

    A switch shows the finger placed (green) and the one released (red cross); a slide
    draws the path of every moving finger on the surface (orange, from ``paths_path``,
    the ``plan_paths`` table) to the contact it reaches (green).

    Parameters
    ----------
    name : str
    mesh_path, contacts_path, plans_path : str
        The decimated mesh, the ``contacts`` and ``plans`` tables.
    status : dict
        The object's last stage status (rejected objects get their reason).
    out_png : str
    max_steps : int
        Steps of the plan drawn (the longest plan found is chosen).
    paths_path : str, optional
        The ``plan_paths`` table (slides).
    coarse_path, segment : str, dict, optional
        The coarse model (``coarse.ply``) and the segment stage's status: a panel draws
        the model over the mesh, the mesh coloured by its distance to the model.
    labels_path : str, optional
        The segment stage's labels, which hold those distances (else computed here).
    """
    from ..pipeline.io.arrow import numpy_column, read_parquet
    from ..pipeline.io.artifacts import read_mesh_arrays

    plt = _plt()
    if status.get("status") != "ok":
        fig = plt.figure(figsize=(6, 2))
        fig.text(0.5, 0.5, f"{name}: rejected\n{status.get('reason', '')}", ha="center",
                 va="center", wrap=True)
        fig.savefig(out_png, dpi=80)
        plt.close(fig)
        return
    mesh = read_mesh_arrays(mesh_path)
    # rows as dicts, not pandas (0.4 s of a job that needs a few columns)
    ct = read_parquet(contacts_path)
    pts = np.column_stack([numpy_column(ct[c]) for c in ("x", "y", "z")])
    plans = read_parquet(plans_path).to_pylist()
    samples = read_parquet(paths_path).to_pylist() if paths_path else None
    steps = []
    if plans:
        # the longest plan (the first such query)
        longest = {}
        for r in plans:
            longest[r["query"]] = max(longest.get(r["query"], r["step"]), r["step"])
        q = min(longest, key=lambda k: (-longest[k], k))
        steps = sorted((r for r in plans if r["query"] == q),
                       key=lambda r: r["step"])[:max_steps + 1]
    extra = 1 if coarse_path else 0
    panels = 1 + extra + len(steps)
    fig = plt.figure(figsize=(3.2 * panels, 3.8))
    ax = fig.add_subplot(1, panels, 1, projection="3d")
    _surface(ax, mesh)
    ax.scatter(*pts.T, s=6, c="k")
    ax.set_title(f"{name}\n{len(pts)} contacts", fontsize=9)
    if coarse_path:
        from ..pipeline.io.artifacts import read_labels

        labels = read_labels(labels_path) if labels_path else {}
        panel = fig.add_subplot(1, panels, 2, projection="3d")
        if (segment or {}).get("facet_method") == "surface" and "face_facet" in labels:
            _facets_panel(panel, mesh, labels["face_facet"], segment)
        else:  # computed here when the labels lack them (written before they were added)
            _coarse_panel(panel, mesh, coarse_path, segment or {},
                          labels.get("face_deviation"))
    for i, st in enumerate(steps):
        ax = fig.add_subplot(1, panels, i + 2 + extra, projection="3d")
        _surface(ax, mesh, alpha=0.08)
        ax.scatter(*pts.T, s=3, c="0.6")
        held = np.asarray(st["points"], dtype=np.int64)
        ax.scatter(*pts[held].T, s=40, c="tab:blue", depthshade=False)
        if st["action"] == "switch":
            ax.scatter(*pts[[int(st["place"])]].T, s=70, c="tab:green", depthshade=False)
            ax.scatter(*pts[[int(st["release"])]].T, s=70, c="tab:red", marker="x",
                       depthshade=False)
            title = f"step {st['step']}: place {int(st['place'])}, release {int(st['release'])}"
        elif st["action"] == "slide":
            before = steps[i - 1]["points"] if i else st["points"]
            if samples is not None:
                rows = sorted((r for r in samples
                               if r["query"] == q and r["path"] == st["path"]),
                              key=lambda r: r["step"])
                pos = np.stack([np.asarray(r["positions"]).reshape(-1, 3) for r in rows])
                for f in st["slide_from"]:
                    k = list(before).index(f)  # fingers in the start grasp's order
                    ax.plot(*pos[:, k].T, c="tab:orange", lw=2)
            ax.scatter(*pts[np.asarray(st["slide_to"], dtype=np.int64)].T, s=70,
                       c="tab:green", depthshade=False)
            moved = ", ".join(f"{a}->{b}" for a, b in zip(st["slide_from"], st["slide_to"]))
            title = f"step {st['step']}: slide {moved}"
        else:
            title = "start"
        score = np.nan if st["score"] is None else st["score"]  # a null as pandas had it
        ax.set_title(f"{title}\nscore {score:.4f}", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(out_png, dpi=80)
    plt.close(fig)


def overview_figure(summary_path, queries_paths, out_png):
    """Graph size, components and plan lengths across the objects of a run.

    Parameters
    ----------
    summary_path : str
    queries_paths : list of str
        The ``queries`` tables of the objects.
    out_png : str
    """
    import pandas as pd

    from ..pipeline.io.arrow import read_parquet

    plt = _plt()
    summary = read_parquet(summary_path).to_pandas()
    okd = summary[summary["status"] == "ok"]
    qs = [read_parquet(p).to_pandas() for p in queries_paths]
    qs = pd.concat(qs) if qs else pd.DataFrame({"found": [], "switches": []})
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    names = okd["object"].tolist()
    axes[0].barh(names, okd["n_grasps"].fillna(0))
    axes[0].set_xlabel("FC grasps (graph nodes)")
    axes[1].barh(names, okd["n_components"].fillna(0))
    axes[1].set_xlabel("connected components")
    found = qs[qs["found"] == True]  # noqa: E712 (pandas column)
    if len(found):
        sw = found["switches"].astype(int)
        axes[2].hist(sw, bins=np.arange(sw.min(), sw.max() + 2) - 0.5)
    axes[2].set_xlabel("finger switches per plan")
    axes[2].set_ylabel("plans")
    rej = summary[summary["status"] != "ok"]
    fig.suptitle(f"{len(okd)} objects processed, {len(rej)} rejected", fontsize=10)
    fig.tight_layout()
    fig.savefig(out_png, dpi=80)
    plt.close(fig)


def sweep_figure(names, sweep_paths, out_png):
    """The graph against friction for every object: its grasps and its largest component
    at each level of its ``sweep`` table.

    Parameters
    ----------
    names : list of str
    sweep_paths : list of str
        The objects' ``sweep`` tables (empty for a rejected object).
    out_png : str
    """
    from ..pipeline.io.arrow import read_parquet

    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    drawn = 0
    for name, path in zip(names, sweep_paths):
        t = read_parquet(path).to_pandas()
        if not len(t):
            continue
        line, = axes[0].plot(t["mu"], t["n_grasps"], marker="o", label=name)
        axes[1].plot(t["mu"], t["largest_component"] / t["n_grasps"].clip(lower=1),
                     marker="o", color=line.get_color())
        drawn += 1
    axes[0].set_yscale("log")
    axes[0].set_xlabel("friction coefficient mu")
    axes[0].set_ylabel("FC grasps")
    axes[1].set_xlabel("friction coefficient mu")
    axes[1].set_ylabel("largest component / grasps")
    axes[1].set_ylim(0, 1.05)
    if drawn:
        axes[0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"the discrete graph at smaller frictions ({drawn} objects, from mu_min)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(out_png, dpi=80)
    plt.close(fig)
