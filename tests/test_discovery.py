"""Discovery of the objects of a dataset folder (regrasp.discovery)."""

import os

import pytest

from _helpers import touch
from regrasp import discovery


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


def test_discovery_and_the_loaders_share_one_list_of_formats(tmp_path):
    from regrasp import formats

    assert set(formats.OBJECT) == set(formats.MESH) | set(formats.CLOUD) | set(formats.POLYGON)
    touch(tmp_path, *[f"x{i}.{ext}" for i, ext in enumerate(formats.OBJECT)])
    objects, problems = discovery.discover(str(tmp_path))
    assert problems == {} and len(objects) == len(formats.OBJECT)
