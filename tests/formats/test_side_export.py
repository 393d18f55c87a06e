"""A large export writes its LeRobot copy in a second process (``bundle.SIDE_FROM``): the
dataset is the one a single process writes, file for file."""

from __future__ import annotations

import hashlib

import pytest

from pipeline.formats.bundle import Source, write_formats

pytestmark = pytest.mark.slow  # two real exports


def _files(folder):
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_the_side_process_writes_the_same_dataset(grasps_h5, manifest, tmp_path):
    source = Source(grasps_h5, "kuka_wsg50", manifest, valid_fraction=0.5)
    here = write_formats(tmp_path / "here", source, {}, side=False)
    beside = write_formats(tmp_path / "beside", source, {}, side=True)
    assert beside == here
    assert _files(tmp_path / "beside") == _files(tmp_path / "here")
    assert any(name.startswith("lerobot/data/") for name in _files(tmp_path / "here"))
