"""User query files beside an object (docs/design.md §8).

Two kinds, both CSV with the header ``query,role,x,y,z`` and, for each query
id, ``k`` rows of role ``start`` and ``k`` of role ``goal`` (finger
positions in object coordinates; ``z`` is 0 for 2D objects):

- ``<name>.queries.csv``: grasps of the discrete graph, ``k = 4``; each
  point snaps to its nearest sampled contact (:func:`read_contact_queries`);
- ``<name>.facet_queries.csv``: grasps of the continuous graph, ``k``
  fingers of the object's elements (:func:`read_facet_queries`).

A bad file raises ``ValueError`` naming the file and what is wrong; the
stages record it (``user_query_error``) and the object's other results stand.
"""

import numpy as np

#: Suffix of a user's query file beside an object: ``<name>.queries.csv``.
QUERY_SUFFIX = ".queries.csv"
#: Suffix of a user's switch-and-slide query file: ``<name>.facet_queries.csv``.
FACET_QUERY_SUFFIX = ".facet_queries.csv"


def read_points(path, k):
    """The grasps of a query CSV: a list of (query id, start (k, 3), goal (k, 3)).

    Raises
    ------
    ValueError
        Naming the file and what is wrong: unreadable, missing columns,
        non-numeric or non-finite coordinates, rows without an integer id,
        or a query without exactly ``k`` start and ``k`` goal rows.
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
            if len(sel) > k and len(sel) % k == 0:
                raise ValueError(f"{path}: query id {q} is used by more than one query "
                                 f"({len(sel)} {role} points)")
            if len(sel) != k:
                raise ValueError(f"{path}: query {q} needs {k} {role} points, got {len(sel)}")
            ends.append(sel[["x", "y", "z"]].to_numpy(dtype=np.float64))
        out.append((int(q), ends[0], ends[1]))
    return out


def read_facet_queries(path, k):
    """A user's switch-and-slide queries: a list of (query id, start (k, 3), goal (k, 3))."""
    return read_points(path, k)


def read_contact_queries(path, points, k):
    """A user's discrete queries: grasps given as points, snapped to contacts.

    Returns
    -------
    list of (query, start ids, goal ids, start snap, goal snap)
        Ids ascending; snap: the largest distance from a given point to its contact.

    Raises
    ------
    ValueError
        Naming the file and what is wrong (also: two points of one grasp
        snapping to one contact).
    """
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=np.float64)
    tree = cKDTree(points)
    # a point farther than this from every contact is not on the object
    far = float(np.linalg.norm(points - points.mean(axis=0), axis=1).max())
    out = []
    for q, *ends in read_points(path, k):
        ids = {}
        for role, xyz in zip(("start", "goal"), ends):
            dist, idx = tree.query(xyz)
            if dist.max() > far:
                i = int(np.argmax(dist))
                raise ValueError(f"{path}: query {q}: {role} point {i} is {dist[i]:.3g} from "
                                 f"the nearest contact, more than the contacts' radius "
                                 f"({far:.3g}): not on the object")
            if len(set(idx.tolist())) != k:
                raise ValueError(f"{path}: query {q}: two {role} points snap to one contact")
            ids[role] = (sorted(int(i) for i in idx), float(dist.max()))
        out.append((q, ids["start"][0], ids["goal"][0], ids["start"][1], ids["goal"][1]))
    return out
