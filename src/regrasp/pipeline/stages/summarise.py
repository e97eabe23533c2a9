"""Stage ``summarise``: ``summary.parquet``, one row per object, rejected ones with their reason.

The discrete chain (load ... plan) and the continuous graph of an object are
independent jobs; their statuses are joined here, so an object's discrete
results never wait for its continuous graph.
"""

from ..io import tables
from ..io.artifacts import read_json
from ..status import ok

#: Summary columns read from the continuous graph's status.
FACET_COLUMNS = ("facet_note", "facet_nodes", "facet_edges", "facet_components",
                 "facet_coverage", "facet_coverage_low", "facet_coverage_high",
                 "facet_false_claims", "facet_found", "facet_unverified", "facet_missed_share",
                 "facet_transfer_share", "coarse_method", "coarse_error")


#: Summary columns read from the plan stage's status (the slides and their effect).
SLIDE_COLUMNS = ("slides_status", "slides_reason", "slide1_edges", "slide_plans",
                 "uncertified", "lifts_saved", "fewer_lifts", "slide2_checked", "slide2_valid")


def row(name, discrete, facet):
    """The summary row of one object from its last discrete status and its continuous status.

    ``discrete`` is None for 2D objects (no discrete chain): their status is
    the continuous graph's.
    """
    st = discrete if discrete is not None else facet
    ext = st.get("extents") or [None, None, None]
    out = {"object": name, "status": st.get("status"), "reason": st.get("reason", "")}
    for key in ("source", "kind", "surface", "faces_in", "faces", "diagonal", "volume", "parts",
                "facets", "contacts", "n_grasps", "n_edges", "n_components", "queries",
                "found", "unverified", "switches_median", "safety_median",
                "interior_mu_median", "hand_grasps", "hand_components", *SLIDE_COLUMNS):
        out[key] = st.get(key)
    out.update(extent_x=ext[0], extent_y=ext[1], extent_z=ext[2])
    good = ok(facet)
    out["facet_status"] = facet.get("status", "missing")
    out["facet_reason"] = "" if good else facet.get("reason", "")
    for key in FACET_COLUMNS:
        out[key] = facet.get(key) if good else None
    out["facet_note"] = out["facet_note"] or ""
    return out


def run(discrete, continuous, problems, out_path, config=None):
    """Write ``summary.parquet``.

    Parameters
    ----------
    discrete : dict name -> path of the object's ``plan.json`` (3D objects)
    continuous : dict name -> path of the object's ``continuous.json`` (every object)
    problems : dict name -> reason
        Objects rejected before any stage ran (name clashes, bad names).
    out_path : str
    config : dict, optional
        Recorded in the table's metadata, all but ``results``.

    Returns
    -------
    list of (name, reason)
        The rejected objects.
    """
    rows = []
    for name, path in sorted(continuous.items()):
        d = read_json(discrete[name]) if name in discrete else None
        rows.append(row(name, d, read_json(path)))
    for name, reason in sorted(problems.items()):
        rows.append({"object": name, "status": "rejected", "reason": reason})
    rows.sort(key=lambda r: r["object"])
    schema = tables.schema("summary")
    cols = {f.name: [r.get(f.name) for r in rows] for f in schema}
    # where the results are is not what made them: two results folders of one run's data
    # and config hold the same bytes
    params = None if config is None else {k: v for k, v in config.items() if k != "results"}
    tables.write_table(tables.table("summary", cols), out_path, params=params)
    return [(r["object"], r["reason"]) for r in rows if r["status"] != "ok"]
