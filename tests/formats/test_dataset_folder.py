"""Export owns only the files it wrote: a replacement swaps exactly those, keeps every other
file, refuses to overwrite a user's, and a swap killed halfway is finished by the next one."""

from __future__ import annotations

import json
import os

import pytest

from pipeline.formats import dataset_folder as df
from pipeline.util.errors import UserError

RUN = "/runs/kuka_wsg50/mug"


def _staging(tmp_path, name: str, files: dict[str, str], run_dir: str = RUN):
    """A finished export's staging folder: ``files`` (path → text) and its dataset_info.json."""
    staging = tmp_path / name
    for rel, text in files.items():
        (staging / rel).parent.mkdir(parents=True, exist_ok=True)
        (staging / rel).write_text(text)
    info = {"producer": "qd-grasp", "run_dir": run_dir, "stages": {}}
    (staging / "dataset_info.json").write_text(json.dumps(info))
    df.seal(staging)
    return staging


OLD = {"README.md": "card v1", "grasps.mcap": "mcap v1", "lerobot/meta/info.json": "{}",
       "lerobot/data/chunk-000/file-000.parquet": "rows v1", "gallery_old.png": "old picture"}
NEW = {"README.md": "card v2", "grasps.mcap": "mcap v2", "lerobot/meta/info.json": "{}",
       "lerobot/data/chunk-000/file-000.parquet": "rows v2"}


def _tree(folder) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): p.read_text() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def _user_files(dest) -> None:
    """What the README's training recipe and a user leave in a dataset folder."""
    (dest / "outputs" / "act").mkdir(parents=True)
    (dest / "outputs" / "act" / "model.safetensors").write_text("a trained policy")
    (dest / "notes.txt").write_text("my notes")
    (dest / "lerobot" / "my_split.json").write_text("[1, 2]")


def test_a_new_dataset_appears_whole_with_its_file_list(tmp_path):
    dest = tmp_path / "datasets" / "mug"
    df.install(_staging(tmp_path, "s1", OLD), dest)
    table = json.loads((dest / df.LIST_NAME).read_text())["files"]
    assert set(table) == {*OLD, "dataset_info.json"}
    assert df.damage(dest) == [] and df.is_dataset(dest)


def test_replacing_a_dataset_swaps_only_our_files_and_keeps_the_users(tmp_path):
    dest = tmp_path / "mug"
    df.install(_staging(tmp_path, "s1", OLD), dest)
    _user_files(dest)
    df.check_replaceable(dest)
    df.install(_staging(tmp_path, "s2", NEW), dest)
    tree = _tree(dest)
    assert tree["outputs/act/model.safetensors"] == "a trained policy"
    assert tree["notes.txt"] == "my notes" and tree["lerobot/my_split.json"] == "[1, 2]"
    assert tree["README.md"] == "card v2" and tree["grasps.mcap"] == "mcap v2"
    assert "gallery_old.png" not in tree  # ours, and the new export does not write it
    assert not (dest / df.JOURNAL).exists() and df.damage(dest) == []
    listed = json.loads((dest / df.LIST_NAME).read_text())["files"]
    assert "notes.txt" not in listed and "outputs/act/model.safetensors" not in listed


def test_a_copied_dataset_info_does_not_make_a_folder_ours(tmp_path):
    dest = tmp_path / "mug"
    df.install(_staging(tmp_path, "s1", OLD), dest)
    mine = tmp_path / "my_thesis"
    mine.mkdir()
    (mine / "chapter1.tex").write_text("years of work")
    for name in ("dataset_info.json", df.LIST_NAME):
        (mine / name).write_text((dest / name).read_text())
    # The copied list owns only files whose content it records, and none of those is here.
    assert df.owned(mine) is not None and not df.changed_files(mine)
    df.install(_staging(tmp_path, "s2", NEW), mine)
    assert (mine / "chapter1.tex").read_text() == "years of work"
    only_info = tmp_path / "theirs"
    only_info.mkdir()
    (only_info / "dataset_info.json").write_text((dest / "dataset_info.json").read_text())
    (only_info / "data.csv").write_text("1,2")
    assert not df.is_dataset(only_info)
    with pytest.raises(UserError, match="is not a qd-grasp dataset"):
        df.check_replaceable(only_info)


def test_a_file_the_user_changed_is_never_overwritten(tmp_path):
    dest = tmp_path / "mug"
    df.install(_staging(tmp_path, "s1", OLD), dest)
    (dest / "README.md").write_text("my edited card")
    assert df.damage(dest) == [f"{dest / 'README.md'} changed since export wrote it"]
    with pytest.raises(UserError, match="README.md changed since export wrote it"):
        df.check_replaceable(dest)
    with pytest.raises(UserError, match="export would overwrite .*README.md"):
        df.install(_staging(tmp_path, "s2", NEW), dest)
    assert (dest / "README.md").read_text() == "my edited card"
    assert (dest / df.LIST_NAME).exists()  # refused before anything moved


def test_a_users_file_where_export_writes_is_refused(tmp_path):
    dest = tmp_path / "mug"
    df.install(_staging(tmp_path, "s1", OLD), dest)
    (dest / "pose_distribution.png").write_text("the user's own picture")
    with pytest.raises(UserError, match="pose_distribution.png"):
        df.install(_staging(tmp_path, "s2", {**NEW, "pose_distribution.png": "ours"}), dest)
    assert (dest / "pose_distribution.png").read_text() == "the user's own picture"


def test_a_swap_killed_halfway_is_not_complete_and_the_next_finishes_it(tmp_path, monkeypatch):
    dest = tmp_path / "mug"
    df.install(_staging(tmp_path, "s1", OLD), dest)
    _user_files(dest)
    staging = _staging(tmp_path, "s2", NEW)
    real, moved = os.replace, []

    def dies_on_the_third_move(src, dst):
        if str(src).startswith(str(staging)):
            moved.append(src)
            if len(moved) == 3:
                raise KeyboardInterrupt  # as a kill between two moves
        real(src, dst)

    monkeypatch.setattr(df.os, "replace", dies_on_the_third_move)
    with pytest.raises(KeyboardInterrupt):
        df.install(staging, dest)
    monkeypatch.setattr(df.os, "replace", real)
    assert not (dest / df.LIST_NAME).exists()  # does not look complete
    assert df.damage(dest) and df.is_dataset(dest) and df.interrupted_run(dest) == RUN
    df.check_replaceable(dest)  # the half-moved files are still known to be ours
    df.install(_staging(tmp_path, "s3", NEW), dest)
    tree = _tree(dest)
    assert {k: v for k, v in tree.items() if k in NEW} == NEW
    assert tree["outputs/act/model.safetensors"] == "a trained policy"
    assert tree["notes.txt"] == "my notes" and df.damage(dest) == []


def test_a_legacy_dataset_owns_only_the_names_export_wrote(tmp_path):
    dest = tmp_path / "mug"
    for rel, text in {**OLD, "grasps_robomimic.hdf5": "h5"}.items():
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        (dest / rel).write_text(text)
    (dest / "dataset_info.json").write_text(json.dumps(
        {"formats": [], "lerobot_repo_id": "x", "stages": {}, "pictures": ["gallery_old.png"]}))
    exported = (dest / "dataset_info.json").stat().st_mtime
    for path in dest.rglob("*"):  # as an export a day ago left them
        os.utime(path, (exported - 86400, exported - 86400))
    _user_files(dest)  # added since
    assert df.is_dataset(dest) and df.damage(dest) == [f"{dest / df.LIST_NAME} is missing"]
    df.install(_staging(tmp_path, "s2", NEW), dest)
    tree = _tree(dest)
    assert "grasps_robomimic.hdf5" not in tree and "gallery_old.png" not in tree
    assert tree["outputs/act/model.safetensors"] == "a trained policy"
    assert tree["notes.txt"] == "my notes" and tree["lerobot/my_split.json"] == "[1, 2]"


def test_a_damaged_or_hostile_list_owns_nothing(tmp_path):
    dest = tmp_path / "mug"
    dest.mkdir()
    (tmp_path / "precious.txt").write_text("outside the dataset")
    for files in ({"../precious.txt": "x"}, {"/etc/passwd": "x"}, "not a table"):
        (dest / df.LIST_NAME).write_text(json.dumps({"producer": "qd-grasp", "files": files}))
        assert df.owned(dest) is None
    (dest / df.LIST_NAME).write_text("{ cut")
    assert df.owned(dest) is None
    assert (tmp_path / "precious.txt").exists()


def test_symbolic_links_are_nobodys_files_and_never_followed(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_text("keep")
    dest = tmp_path / "mug"
    df.install(_staging(tmp_path, "s1", OLD), dest)
    (dest / "link").symlink_to(elsewhere)
    assert "link/keep.txt" not in df.file_table(dest)
    df.install(_staging(tmp_path, "s2", NEW), dest)
    assert (elsewhere / "keep.txt").read_text() == "keep" and (dest / "link").is_symlink()


def test_an_empty_folder_may_receive_a_dataset_and_a_file_is_refused(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    df.check_replaceable(empty)
    df.install(_staging(tmp_path, "s1", OLD), empty)
    assert df.damage(empty) == []
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(UserError, match="is a file"):
        df.check_replaceable(tmp_path / "a_file")
