"""A mesh of several separate bodies is ingested as one rigid body, with one warning line that
says so; a scan's stray fragments and overlapping shells are not bodies, and no paper object
warns."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from pipeline.objects.assets import bodies_warning, ingest_object
from pipeline.objects.geometry import separate_bodies
from pipeline.objects.mesh import load_mesh

PAPER_OBJECTS = ("power_drill", "chips_can", "cracker_box", "mug", "bowl")


def _cube(size: float, at=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    cube = trimesh.creation.box(extents=(size, size, size))
    cube.apply_translation(at)
    return cube


def _write(folder: Path, name: str, *parts: trimesh.Trimesh) -> Path:
    path = Path(folder) / name
    trimesh.util.concatenate(list(parts)).export(path)
    return path


@pytest.mark.parametrize("suffix", ["stl", "obj"])
def test_two_separate_cubes_are_two_bodies_of_half_the_volume(tmp_path, suffix):
    path = _write(tmp_path, f"two_cubes.{suffix}", _cube(0.05), _cube(0.05, (0.1, 0, 0)))
    bodies = separate_bodies(load_mesh(path)[0])
    assert len(bodies) == 2
    for body in bodies:
        np.testing.assert_allclose(body.extents, 0.05, atol=1e-9)
        assert body.share == pytest.approx(0.5)


def test_overlapping_shells_and_stray_fragments_are_one_body(tmp_path):
    handle = trimesh.creation.box(extents=(0.02, 0.02, 0.08))  # through the cube's wall
    handle.apply_translation((0.03, 0, 0))
    sliver = trimesh.Trimesh([[0.2, 0, 0], [0.2005, 0, 0], [0.2, 0.0004, 0.0001]], [[0, 1, 2]])
    speck = _cube(0.001, (0, 0.15, 0))  # 1 mm³ beside a 125 cm³ cube: noise
    mesh = load_mesh(_write(tmp_path, "mug_like.stl", _cube(0.05), handle, sliver, speck))[0]
    bodies = separate_bodies(mesh)
    assert len(bodies) == 1 and bodies_warning("mug_like", bodies) == []


def test_the_warning_names_the_count_and_the_sizes_of_the_bodies(tmp_path):
    parts = [_cube(0.04, (0.06 * i, 0, 0)) for i in range(5)] + [_cube(0.06, (0, 0.1, 0))]
    bodies = separate_bodies(load_mesh(_write(tmp_path, "six.stl", *parts))[0])
    (warning,) = bodies_warning("six", bodies)
    assert warning.startswith("six: the mesh holds 6 separate bodies (6.0 × 6.0 × 6.0 cm (")
    assert "4.0 × 4.0 × 4.0 cm" in warning and "and 2 more" in warning
    assert "simulated as one rigid body" in warning and "\n" not in warning


@pytest.mark.parametrize("name", PAPER_OBJECTS)
def test_no_paper_object_is_several_bodies(name):
    from pipeline.objects.catalogue import resolve

    bodies = separate_bodies(load_mesh(resolve(name).path)[0])
    assert len(bodies) == 1 and bodies[0].share == 1.0
    assert bodies_warning(name, bodies) == []


def test_ingest_warns_once_on_stderr_and_on_each_later_use_of_the_cache(tmp_path, capsys):
    path = _write(tmp_path, "two_cubes.stl", _cube(0.05), _cube(0.04, (0.09, 0, 0)))
    manifest = ingest_object(str(path), mass=0.2, log=lambda *a: None)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("warning: two_cubes: the mesh holds 2 separate bodies (5.0 × 5.0 × "
                             "5.0 cm (66%); 4.0 × 4.0 × 4.0 cm (34%) of the volume); it is "
                             "simulated as one rigid body"), err[0]
    assert manifest["warnings"] == [err[0][len("warning: "):]]
    assert manifest["decomposition"]["hulls"] >= 2  # still one object, both cubes collide
    again = ingest_object(str(path), mass=0.2, log=lambda *a: None)
    assert capsys.readouterr().err.strip().splitlines() == err and again == manifest


def test_a_one_body_mesh_ingests_without_a_warning(tmp_path, capsys):
    manifest = ingest_object(str(_write(tmp_path, "cube.stl", _cube(0.05))), mass=0.2,
                             log=lambda *a: None)
    assert "warning" not in capsys.readouterr().err and "warnings" not in manifest
