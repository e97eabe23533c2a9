"""Arrow columns and tables from numpy and Python values, and back, for the Parquet tables
(:mod:`regrasp.pipeline.io.tables`).

:func:`read_parquet` spares a job an import it does not need (each job is a new process):
``pyarrow.parquet.read_table`` imports ``pyarrow.dataset``, about 0.4 s.
"""

import numpy as np


def read_parquet(path, columns=None):
    """One Parquet file as an Arrow table, with its schema's metadata."""
    import pyarrow.parquet as pq

    f = pq.ParquetFile(path)
    try:
        return f.read(columns=columns)
    finally:
        f.close()


def numpy_column(column):
    """A numpy array of a numeric Arrow column (read-only when it is a view).

    Without nulls it is a view of the column's buffer: ``to_numpy`` would import pandas
    (Arrow's converter does, 0.45 s for a job that has no other use for it).
    """
    import pyarrow as pa

    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks()
    t = column.type
    if column.null_count == 0 and (pa.types.is_integer(t) or pa.types.is_floating(t)):
        dtype = np.dtype(t.to_pandas_dtype())
        return np.frombuffer(column.buffers()[1], dtype=dtype, count=len(column),
                             offset=column.offset * dtype.itemsize)
    return column.to_numpy(zero_copy_only=False)


def arrow_array(values, type=None):
    """An Arrow array of ``values`` (a numpy array or a list; ``type`` an Arrow type, or
    None for a numpy array's own), the same as ``pa.array(values, type=type)``.

    ``pa.array`` imports pandas to ask whether the values are pandas objects, even for
    numpy arrays and lists: 0.4 s of every job that writes a table. So the columns the
    tables hold (numbers and booleans, from numpy or lists with None for nulls, strings,
    lists of those) are built from their buffers, and anything else goes to ``pa.array``.
    """
    import pyarrow as pa

    if isinstance(values, (pa.Array, pa.ChunkedArray)):
        return values if type is None or values.type == type else pa.array(values, type=type)
    if type is None:
        type = _inferred(pa, values)
        if type is None:
            return pa.array(values)
    built = _from_buffers(pa, values, type)
    return pa.array(values, type=type) if built is None else built


def _inferred(pa, values):
    """The type ``pa.array`` infers for a 1-D numeric numpy array or a list of Python
    scalars of one kind (None for nulls), else None."""
    if isinstance(values, np.ndarray):
        ok = values.ndim == 1 and values.dtype.kind in "iufb"
        return pa.from_numpy_dtype(values.dtype) if ok else None
    # Python scalars only (numpy scalars keep their own width in pa.array)
    kinds = {bool if isinstance(v, bool) else
             int if isinstance(v, int) and not isinstance(v, np.generic) else
             float if type(v) is float else
             str if isinstance(v, str) else object for v in values if v is not None}
    if kinds == {bool}:
        return pa.bool_()
    if kinds == {int}:
        return pa.int64()
    if kinds and kinds <= {int, float}:
        return pa.float64()
    if kinds == {str}:
        return pa.string()
    return None


def _validity(pa, missing):
    """The validity bitmap of a null mask (None without nulls)."""
    if not missing.any():
        return None
    return pa.py_buffer(np.packbits(~missing, bitorder="little"))


def _from_buffers(pa, values, type):
    """:func:`arrow_array` where it can be built from buffers, else None."""
    n = len(values)
    if pa.types.is_integer(type) or pa.types.is_floating(type) or pa.types.is_boolean(type):
        want = np.dtype(np.bool_) if pa.types.is_boolean(type) else np.dtype(
            type.to_pandas_dtype())
        if isinstance(values, np.ndarray):
            if values.ndim != 1 or values.dtype.kind not in "iufb":
                return None
            missing = np.zeros(n, dtype=bool)
            arr = values
        else:
            missing = np.fromiter((v is None for v in values), dtype=bool, count=n)
            if any(isinstance(v, (str, bytes)) for v in values):
                return None
            fill = False if want == np.bool_ else 0
            arr = np.asarray([fill if m else v for v, m in zip(values, missing)])
            if n and (arr.dtype.kind not in "iufb" or arr.ndim != 1):
                return None
            if not n:
                arr = np.zeros(0, dtype=want)
        if arr.dtype != want:
            # the casts that cannot lose a value (pa.array checks the others): safe
            # ones, and integers within the narrower type's range
            fits = arr.dtype.kind in "iu" and want.kind in "iu" and (
                not len(arr) or (arr.min() >= np.iinfo(want).min
                                 and arr.max() <= np.iinfo(want).max))
            if (arr.dtype.kind == "b") != (want.kind == "b") or not (
                    fits or np.can_cast(arr.dtype, want, casting="safe")):
                return None
            arr = arr.astype(want)
        if want == np.bool_:
            data = pa.py_buffer(np.packbits(arr, bitorder="little"))
        else:
            data = pa.py_buffer(np.ascontiguousarray(arr))
        return pa.Array.from_buffers(type, n, [_validity(pa, missing), data])
    if isinstance(values, np.ndarray):
        return None
    if pa.types.is_string(type):
        if not all(v is None or isinstance(v, str) for v in values):
            return None
        missing = np.fromiter((v is None for v in values), dtype=bool, count=n)
        encoded = [b"" if v is None else v.encode("utf-8") for v in values]
        offsets = np.zeros(n + 1, dtype=np.int64)
        np.cumsum([len(b) for b in encoded], out=offsets[1:])
        if offsets[-1] >= 2 ** 31:
            return None
        return pa.Array.from_buffers(type, n, [_validity(pa, missing),
                                               pa.py_buffer(offsets.astype(np.int32)),
                                               pa.py_buffer(b"".join(encoded))])
    if pa.types.is_list(type):
        missing = np.fromiter((v is None for v in values), dtype=bool, count=n)
        items = [() if v is None else v for v in values]
        if any(isinstance(v, (str, bytes, dict)) or not hasattr(v, "__len__") for v in items):
            return None
        lengths = np.fromiter((len(v) for v in items), dtype=np.int64, count=n)
        offsets = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(lengths, out=offsets[1:])
        if offsets[-1] >= 2 ** 31:
            return None
        arrays = [v for v in items if isinstance(v, np.ndarray)]
        if len(arrays) == n and all(a.ndim == 1 for a in arrays) and n:
            flat = np.concatenate(arrays)
        else:
            flat = [x for v in items for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
        child = _from_buffers(pa, flat, type.value_type)
        if child is None:
            return None
        return pa.Array.from_buffers(type, n, [_validity(pa, missing),
                                               pa.py_buffer(offsets.astype(np.int32))],
                                     children=[child])
    return None


def arrow_table(columns, schema=None):
    """``pa.table(columns, schema=schema)`` for a dict of columns, its arrays made by
    :func:`arrow_array` (no pandas)."""
    import pyarrow as pa

    if schema is None:
        return pa.Table.from_arrays([arrow_array(v) for v in columns.values()],
                                    names=list(columns))
    if list(columns) != schema.names and set(columns) != set(schema.names):
        return pa.table(columns, schema=schema)  # its own error
    return pa.Table.from_arrays([arrow_array(columns[f.name], f.type) for f in schema],
                                schema=schema)
