"""Stage ``continuous`` on facets of the surface (continuous.elements: surface): plans that
hold on the real object, and what the narrowed cones buy (docs/design.md §7)."""

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh

from regrasp.geometry import mesh as gmesh
from regrasp.pipeline.io import artifacts, tables
from regrasp.pipeline.stages import continuous


def rounded_box():
    """A box with rounded edges and corners (a superellipsoid from an icosphere)."""
    s = trimesh.creation.icosphere(subdivisions=3)
    v = np.sign(s.vertices) * np.abs(s.vertices) ** 0.5
    return trimesh.Trimesh(v * [1.0, 0.8, 0.6], s.faces, process=True)


def _run(tmp, m, narrowed):
    """The stage on ``m``'s surface facets (their bounds zeroed when not ``narrowed``: the
    same facets and landing, the cones not narrowed): its facet_stats row."""
    import yaml

    cfg = yaml.safe_load((Path(__file__).parents[3] / "config.yaml").read_text())
    mesh_path = str(tmp / "decimated.ply")
    artifacts.write_mesh(mesh_path, m)
    fac = gmesh.surface_facets(m, cfg["continuous"]["max_deviation_deg"])
    angle, dist, under = gmesh.facet_bounds(m, fac)
    if not narrowed:
        angle = np.zeros_like(angle)
    facets = str(tmp / "facets.parquet")
    tables.write_table(tables.facets_table(fac.normals, fac.areas, fac.polygons,
                                           (angle, dist, under)), facets)
    status = str(tmp / "segment.json")
    with open(status, "w") as f:
        json.dump({"status": "ok", "facet_method": "surface",
                   "centroid": m.vertices.mean(axis=0).tolist(),
                   "diagonal": float(np.linalg.norm(m.extents))}, f)
    outs = {n: str(tmp / f"{n}.parquet") for n in continuous.OUTPUTS}
    params = dict(cfg["continuous"], queries=20, max_facets=16)
    continuous.run(mesh_path, facets, status, params, cfg["friction"], cfg["seed"], outs,
                   str(tmp / "continuous.json"), in_mesh=mesh_path, hand_cfg=cfg["hand"])
    return pq.read_table(outs["facet_stats"]).to_pylist()[0]


@pytest.mark.slow
def test_on_a_rounded_box_every_plan_transfers_and_without_narrowing_some_do_not(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    m = rounded_box()
    got = _run(tmp_path / "a", m, narrowed=True)
    assert got["facet_method"] == "surface" and got["facet_narrowing_deg"] > 5
    assert got["facet_found"] >= 10 and got["facet_transfers"] == got["facet_found"]
    plain = _run(tmp_path / "b", m, narrowed=False)  # 18 of 20 transfer
    assert plain["facet_narrowing_deg"] == 0 and plain["facet_found"] >= 10
    assert plain["facet_transfers"] < plain["facet_found"], plain
