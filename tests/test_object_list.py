"""``sweep --objects LIST``: names, all, folders, globs and YAML lists become objects, each once,
and a bad item is one error before anything runs."""

from __future__ import annotations

import pytest

from pipeline.objects.catalogue import catalogue_names
from pipeline.objects.object_list import ObjectEntry, object_list
from pipeline.util.errors import UserError
from tests.meshes import box, cylinder


def test_names_are_the_catalogues_short_names_each_once():
    assert object_list("mug, 025_mug,banana") == [ObjectEntry("mug", "mug"),
                                                   ObjectEntry("banana", "banana")]


def test_all_is_every_catalogue_object_once():
    entries = object_list("all")
    assert len(entries) == len(set(catalogue_names().values()))
    assert {"power_drill", "mug", "banana"} <= {e.name for e in entries}
    assert all(e.name == e.spec for e in entries)


def test_a_folder_and_a_glob_are_their_mesh_files(tmp_path):
    b, c = box(tmp_path), cylinder(tmp_path)
    (tmp_path / "notes.txt").write_text("not a mesh")
    expected = [ObjectEntry("box", str(b)), ObjectEntry("cylinder", str(c))]
    assert object_list(str(tmp_path)) == expected
    assert object_list(f"{tmp_path}/*.stl") == expected
    with pytest.raises(UserError, match="no mesh files match"):
        object_list(f"{tmp_path}/*.obj")


def test_a_yaml_list_gives_paths_relative_to_it_and_per_object_flags(tmp_path):
    b = box(tmp_path)
    listing = tmp_path / "objects.yaml"
    listing.write_text("- mug\n- {object: box.stl, scale: 0.5, force_search: true}\n")
    assert object_list(str(listing)) == [
        ObjectEntry("mug", "mug"),
        ObjectEntry("box", str(b), ("--scale", "0.5", "--force-search"))]
    listing.write_text("objects: [banana]\n")
    assert object_list(str(listing)) == [ObjectEntry("banana", "banana")]
    listing.write_text("- {scale: 2}\n")
    with pytest.raises(UserError, match="item 1 has no object"):
        object_list(str(listing))


def test_unknown_names_and_clashing_folders_are_refused(tmp_path):
    with pytest.raises(UserError, match="unknown object 'powerdrill'; did you mean power_drill"):
        object_list("mug,powerdrill")
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    box(tmp_path / "a")
    box(tmp_path / "b")
    with pytest.raises(UserError, match="would share the folder name 'box'"):
        object_list(f"{tmp_path}/a/box.stl,{tmp_path}/b/box.stl")
