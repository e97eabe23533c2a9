"""Parquet tables of the project (DESIGN.md section 6) and their schemas.

Every writer goes through :func:`write_table`, which writes to a temporary
file beside the target and renames it into place, so a killed job never
leaves a partial Parquet file. Schema metadata records the parameters and
the versions of the packages that made the table.
"""

import json
import os
import tempfile

import numpy as np

from . import __version__


def _pa():
    import pyarrow as pa

    return pa


def schema(name):
    """Arrow schema of a core table.

    Parameters
    ----------
    name : str
        ``contacts``, ``grasps``, ``stats``, ``queries`` or ``plans``
        (``stats`` is open: the listed columns come first).

    Returns
    -------
    pyarrow.Schema
    """
    pa = _pa()
    schemas = {
        "contacts": [("point", pa.int32()), ("x", pa.float64()), ("y", pa.float64()),
                     ("z", pa.float64()), ("nx", pa.float64()), ("ny", pa.float64()),
                     ("nz", pa.float64())],
        "grasps": [("grasp", pa.int64()), ("points", pa.list_(pa.int32())),
                   ("component", pa.int32()), ("score", pa.float64())],
        "queries": [("query", pa.int32()), ("start", pa.list_(pa.int32())),
                    ("goal", pa.list_(pa.int32())), ("found", pa.bool_()),
                    ("switches", pa.int32()), ("reason", pa.string())],
        "plans": [("query", pa.int32()), ("step", pa.int32()), ("action", pa.string()),
                  ("release", pa.int32()), ("place", pa.int32()),
                  ("points", pa.list_(pa.int32())), ("score", pa.float64())],
        "stats": [("n_points", pa.int64()), ("n_grasps", pa.int64()), ("n_edges", pa.int64()),
                  ("n_components", pa.int64()), ("largest_component", pa.int64()),
                  ("fc_tests", pa.int64()), ("seconds", pa.float64())],
    }
    if name not in schemas:
        raise ValueError(f"unknown table {name!r}")
    return pa.schema(schemas[name])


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

    path = os.fspath(path)
    meta = dict(table.schema.metadata or {})
    meta[b"regrasp.versions"] = json.dumps(versions()).encode()
    if params is not None:
        meta[b"regrasp.params"] = json.dumps(params, sort_keys=True, default=_json_default).encode()
    table = table.replace_schema_metadata(meta)
    atomic_write(path, lambda tmp: pq.write_table(table, tmp))


def atomic_write(path, write):
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary name starts with ``.tmp-`` and ends with ``.tmp`` (never
    ``.parquet``: a job killed mid-write leaves it behind, and a glob such as
    ``results/<table>/*/*.parquet`` must not pick it up). On any failure it is
    removed and an existing ``path`` is left untouched. The result gets the
    usual mode for the umask (mkstemp makes 0600).
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".tmp-{os.path.basename(path)}-", suffix=".tmp",
                               dir=folder)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot record {type(value).__name__} in table metadata")


def read_params(path):
    """The ``regrasp.params`` metadata of a Parquet file (empty dict if none)."""
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    raw = meta.get(b"regrasp.params")
    return json.loads(raw) if raw else {}


def list_array(rows, dtype=np.int32):
    """A list<int32> Arrow array from a (k, d) integer array, without Python loops.

    Parameters
    ----------
    rows : (k, d) int

    Returns
    -------
    pyarrow.ListArray
    """
    pa = _pa()
    rows = np.ascontiguousarray(rows, dtype=dtype)
    k, d = rows.shape
    offsets = np.arange(0, (k + 1) * d, d, dtype=np.int32)
    return pa.ListArray.from_arrays(pa.array(offsets), pa.array(rows.ravel()))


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
    lengths = column.value_lengths().to_numpy(zero_copy_only=False)
    if len(lengths) and not (lengths == d).all():
        raise ValueError(f"every row must list {d} contacts")
    values = column.flatten().to_numpy(zero_copy_only=False)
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
    pa = _pa()
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    cols = {"point": pa.array(np.arange(len(points), dtype=np.int32))}
    names = ("x", "y", "z")[: points.shape[1]]
    for i, nme in enumerate(names):
        cols[nme] = pa.array(points[:, i])
    for i, nme in enumerate(names):
        cols["n" + nme] = pa.array(normals[:, i])
    for nme, val in (extra or {}).items():
        cols[nme] = pa.array(np.asarray(val))
    table = pa.table(cols)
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
    import pyarrow.parquet as pq

    path = os.fspath(path)
    try:
        table = pq.read_table(path)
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
        points = np.column_stack([table[c].to_numpy(zero_copy_only=False) for c in cols])
        normals = np.column_stack([table["n" + c].to_numpy(zero_copy_only=False) for c in cols])
        points = points.astype(np.float64)
        normals = normals.astype(np.float64)
    except (TypeError, ValueError, _pa().ArrowInvalid) as exc:
        raise ValueError(f"{path}: coordinates must be numbers ({exc})") from None
    if "point" in names:
        ids = table["point"].to_numpy(zero_copy_only=False)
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
    """The ``grasps`` table of a :class:`~regrasp.switching.SwitchingGraph`."""
    pa = _pa()
    k = len(graph.grasps)
    return pa.table({
        "grasp": pa.array(np.arange(k, dtype=np.int64)),
        "points": list_array(graph.grasps.reshape(k, graph.d)),
        "component": pa.array(graph.component.astype(np.int32)),
        "score": pa.array(graph.score.astype(np.float64)),
    }, schema=schema("grasps"))


def stats_table(row):
    """A one-row ``stats`` table from a dict (listed columns first)."""
    pa = _pa()
    base = schema("stats")
    cols = {}
    for f in base:
        cols[f.name] = pa.array([row[f.name]], type=f.type)
    for k, v in row.items():
        if k not in cols:
            cols[k] = pa.array([v])
    return pa.table(cols)
