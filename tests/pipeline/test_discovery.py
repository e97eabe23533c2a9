"""Discovery of the objects of a dataset folder (regrasp.pipeline.discovery)."""

import os

import pytest

from _helpers import touch
from regrasp.pipeline import discovery


# --------------------------------------------------------------------------- discover


def test_discover_finds_every_supported_extension(tmp_path):
    names = ["a.obj", "b.stl", "c.ply", "d.off", "e.glb", "f.pcd", "g.xyz", "h.gltf", "i.xyzn",
             "j.wkt", "k.svg"]
    touch(tmp_path, *names)
    objects, problems = discovery.discover(str(tmp_path))
    assert problems == {}
    assert objects == {n.split(".")[0]: str(tmp_path / n) for n in names}
    assert list(objects) == sorted(objects)


def test_discover_extensions_are_case_insensitive(tmp_path):
    touch(tmp_path, "Box.OBJ", "mug.Stl", "scan.XYZ", "part.PLY")
    objects, problems = discovery.discover(str(tmp_path))
    assert problems == {}
    assert objects == {"Box": str(tmp_path / "Box.OBJ"), "mug": str(tmp_path / "mug.Stl"),
                       "part": str(tmp_path / "part.PLY"), "scan": str(tmp_path / "scan.XYZ")}


def test_discover_ignores_other_files_hidden_files_and_folders(tmp_path):
    touch(tmp_path, "keep.obj", "notes.txt", "README.md", "keep.queries.csv", "photo.png",
           ".hidden.obj", "noext", "archive.obj.zip")
    (tmp_path / "folder.obj").mkdir()  # a folder named like an object is not one
    (tmp_path / "sub").mkdir()
    touch(tmp_path / "sub", "nested.obj")  # not recursive
    objects, problems = discovery.discover(str(tmp_path))
    assert objects == {"keep": str(tmp_path / "keep.obj")}
    assert problems == {}


def test_discover_duplicate_stems_are_a_problem_naming_both_files(tmp_path):
    touch(tmp_path, "dup.obj", "dup.stl", "solo.off")
    objects, problems = discovery.discover(str(tmp_path))
    assert objects == {"solo": str(tmp_path / "solo.off")}
    assert set(problems) == {"dup"}
    assert "dup.obj" in problems["dup"] and "dup.stl" in problems["dup"]
    assert "2 files" in problems["dup"]


def test_discover_duplicate_stems_differing_only_in_extension_case(tmp_path):
    touch(tmp_path, "cup.obj", "cup.OBJ", "cup.xyz")
    objects, problems = discovery.discover(str(tmp_path))
    assert objects == {}
    assert set(problems) == {"cup"}
    for name in ("cup.obj", "cup.OBJ", "cup.xyz"):
        assert name in problems["cup"]
    assert "3 files" in problems["cup"]


@pytest.mark.parametrize("name", ["bad name.obj", "_under.obj", "-dash.stl", "a=b.obj",
                                  "x%y.off", "café.obj", "semi;colon.ply"])
def test_discover_names_that_cannot_be_partition_values(tmp_path, name):
    touch(tmp_path, name, "ok-1.2_x+y.obj")
    objects, problems = discovery.discover(str(tmp_path))
    assert objects == {"ok-1.2_x+y": str(tmp_path / "ok-1.2_x+y.obj")}
    stem = os.path.splitext(name)[0]
    assert set(problems) == {stem}
    assert name in problems[stem] and "rename" in problems[stem]


def test_discover_missing_or_not_a_folder(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        discovery.discover(str(tmp_path / "nowhere"))
    touch(tmp_path, "file.obj")
    with pytest.raises(ValueError):
        discovery.discover(str(tmp_path / "file.obj"))


def test_discover_empty_folder(tmp_path):
    assert discovery.discover(str(tmp_path)) == ({}, {})


def _real_object(folder, ext, i):
    """A small real object in the format of ``ext``: a box mesh, a ball cloud, or a
    polygon. Returns its path."""
    import numpy as np

    from regrasp.geometry import shapes

    path = folder / f"x{i}.{ext}"
    if ext in ("obj", "stl", "ply", "off", "glb", "gltf"):
        shapes.mesh("box").export(str(path))
    elif ext in ("xyz", "xyzn", "pcd"):
        k = np.arange(400) + 0.5
        phi, theta = np.arccos(1 - 2 * k / 400), np.pi * (1 + 5**0.5) * k
        n = np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi),
                             np.cos(phi)])
        rows = np.hstack([0.5 * n, n]) if ext == "xyzn" else 0.5 * n
        if ext == "pcd":
            head = ("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                    f"COUNT 1 1 1\nWIDTH {len(rows)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
                    f"POINTS {len(rows)}\nDATA ascii\n")
            path.write_text(head + "".join(" ".join(map(repr, r)) + "\n"
                                           for r in rows.tolist()))
        else:
            np.savetxt(path, rows)
    elif ext == "wkt":
        path.write_text("POLYGON ((0 0, 2 0, 2 1, 1 1, 1 2, 0 2, 0 0))\n")
    elif ext == "svg":
        path.write_text('<svg xmlns="http://www.w3.org/2000/svg">'
                        '<polygon points="0,0 2,0 2,1 0,1"/></svg>')
    else:
        raise AssertionError(f"no sample object for .{ext}: add one here")
    return path


def test_discovery_and_the_loaders_share_one_list_of_formats(tmp_path):
    """Every extension discovery takes is read by a loader: a real file of each format is
    discovered, and loads as a mesh, a cloud or a polygon by the loader its extension
    names; a file of another extension is not an object."""
    from regrasp.geometry import formats, mesh, polygon

    paths = {formats.extension(p): p for p in
             (_real_object(tmp_path, ext, i) for i, ext in enumerate(formats.OBJECT))}
    touch(tmp_path, "notes.txt", "model.step", "scan.las")
    objects, problems = discovery.discover(str(tmp_path))
    assert problems == {}
    assert sorted(objects.values()) == sorted(str(p) for p in paths.values())
    for ext, path in paths.items():
        if formats.is_polygon(path):
            assert ext in formats.POLYGON
            assert len(polygon.read_polygon(path)) >= 3, ext
            continue
        obj = mesh.load_object(path)
        kinds = {k for k, exts in (("mesh", formats.MESH), ("cloud", formats.CLOUD))
                 if ext in exts}
        assert obj.kind in kinds, (ext, obj.kind)
        assert obj.mesh.volume > 0, ext