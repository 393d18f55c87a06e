"""Atomic writes: readable like any other file, folders replaced without a deletion window."""

from __future__ import annotations

import os

import pytest

from pipeline.util.atomic import replace_dir, write_text


def test_written_files_follow_the_umask_not_owner_only(tmp_path):
    path = tmp_path / "card.md"
    write_text(path, "hello")
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask
    assert path.read_text() == "hello"
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_replace_dir_swaps_in_the_new_folder_and_leaves_nothing_else(tmp_path):
    destination, staging = tmp_path / "dataset", tmp_path / ".dataset.partial"
    for folder, text in ((destination, "old"), (staging, "new")):
        folder.mkdir()
        (folder / "info.json").write_text(text)
    replace_dir(staging, destination)
    assert (destination / "info.json").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dataset"]


def test_replace_dir_into_a_new_place(tmp_path):
    staging = tmp_path / "staging"
    staging.mkdir()
    (staging / "a").write_text("x")
    replace_dir(staging, tmp_path / "nested" / "dataset")
    assert (tmp_path / "nested" / "dataset" / "a").read_text() == "x"


def test_replace_dir_puts_the_old_folder_back_when_the_move_fails(tmp_path, monkeypatch):
    from pathlib import Path

    destination, staging = tmp_path / "dataset", tmp_path / ".dataset.partial"
    for folder, text in ((destination, "old"), (staging, "new")):
        folder.mkdir()
        (folder / "info.json").write_text(text)
    real = Path.rename

    def interrupted(self, target):
        if self == staging:
            raise KeyboardInterrupt  # e.g. SIGTERM between the two renames
        return real(self, target)

    monkeypatch.setattr(Path, "rename", interrupted)
    with pytest.raises(KeyboardInterrupt):
        replace_dir(staging, destination)
    assert (destination / "info.json").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".dataset.partial", "dataset"]


def test_atomic_path_renames_on_success_and_leaves_nothing_on_failure(tmp_path):
    import pytest

    from pipeline.util.atomic import atomic_path

    target = tmp_path / "out.bin"
    with atomic_path(target) as tmp:
        tmp.write_bytes(b"done")
        assert not target.exists()  # only complete files appear
    assert target.read_bytes() == b"done"
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "failed.bin") as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("killed mid-write")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]
