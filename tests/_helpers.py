"""Small helpers shared by the stage tests."""

import json
import os

import pyarrow.parquet as pq


def touch(folder, *names, data=b"x"):
    for name in names:
        with open(os.path.join(folder, name), "wb") as f:
            f.write(data)


def read_status(path):
    with open(path) as f:
        return json.load(f)


def column_types(path):
    return {f.name: f.type for f in pq.read_schema(path)}


def no_temp_files(folder):
    left = [os.path.join(r, f) for r, _, fs in os.walk(folder) for f in fs if f.startswith(".tmp-")]
    assert not left, f"temporary files left: {left}"


def write_queries(path, rows, header="query,role,x,y,z"):
    with open(path, "w") as f:
        f.write(header + "\n")
        for row in rows:
            f.write(",".join(str(v) for v in row) + "\n")
    return str(path)
