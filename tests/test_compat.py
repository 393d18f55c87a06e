"""Reading what older versions wrote: each rule of pipeline.core.compat on its own."""

from __future__ import annotations

import json

from pipeline.core import compat


def test_settings_from_before_the_evaluation_version_read_as_version_1():
    assert compat.evaluation_settings({"n_ed": 10})["evaluation_version"] == 1
    assert compat.evaluation_settings({"evaluation_version": 3})["evaluation_version"] == 3


def test_old_generate_settings_read_with_the_defaults_they_searched_with():
    old = {"method": "CMA-MAE", "budget": 100, "params": {"batch_size": 10}}
    now = compat.generate_settings(old)
    assert now["method"] == "cma_mae" and now["prior"] == "uniform" and now["init_from"] is None
    assert now["params"] == {"batch_size": 10, "success_sigma": None, "fill": "elites",
                             "approach_shares": "prior"}
    assert now["evaluation_version"] == 1
    assert compat.generate_settings({"method": "nope"})["method"] == "nope"  # left as it was


def test_checkpoint_keys_drop_settings_that_hold_their_old_defaults():
    settings = {"budget": 5, "prior": "uniform", "init_from": None,
                "params": {"batch_size": 4, "fill": "elites", "success_sigma": None,
                           "approach_shares": "prior"}}
    assert compat.generate_checkpoint_key(settings) == {"budget": 5,
                                                        "params": {"batch_size": 4}}
    changed = {**settings, "prior": "object"}
    assert compat.generate_checkpoint_key(changed)["prior"] == "object"


def test_an_input_hash_an_old_manifest_lacks_is_not_a_change():
    assert compat.unrecorded_input("robot_sha256", {"budget": 5}, "_sha256")
    assert not compat.unrecorded_input("robot_sha256", {"robot_sha256": "x"}, "_sha256")
    assert not compat.unrecorded_input("budget", {}, "_sha256")


def test_checkpoints_from_before_the_robot_hash_carry_the_stages_hash_alone():
    assert compat.checkpoint_upstreams("abc") == ("abc",)
    assert compat.checkpoint_upstreams(None) == ()


def test_an_old_dataset_names_its_run_through_its_archive(tmp_path):
    assert compat.dataset_run_dir({"run_dir": "/runs/x"}) == "/runs/x"
    archive = tmp_path / "run" / "generate" / "success_archive.csv"
    info = {"stages": {"generate": {"outputs": {"success_archive": str(archive)}}}}
    assert compat.dataset_run_dir(info) == str((tmp_path / "run").resolve())


def test_a_legacy_dataset_is_ours_only_beside_its_lerobot_dataset(tmp_path):
    (tmp_path / "dataset_info.json").write_text(json.dumps(
        {"producer": "qd-grasp", "pictures": ["gallery.png", "../x.png", 3]}))
    assert compat.legacy_dataset_entries(tmp_path) is None  # a copied info file alone
    (tmp_path / "lerobot" / "meta").mkdir(parents=True)
    (tmp_path / "lerobot" / "meta" / "info.json").write_text("{}")
    entries = compat.legacy_dataset_entries(tmp_path)
    assert "gallery.png" in entries and "lerobot" in entries and "../x.png" not in entries
    (tmp_path / "dataset_info.json").write_text(json.dumps({"someone": "else"}))
    assert compat.legacy_dataset_entries(tmp_path) is None
