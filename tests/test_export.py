"""Export stage: which existing dataset folder it may replace without --force."""

from __future__ import annotations

import json

from stages.export import exported_from


def test_only_an_earlier_export_of_the_same_run_directory_is_replaced(tmp_path):
    destination = tmp_path / "datasets" / "mug"
    destination.mkdir(parents=True)
    assert not exported_from(destination, tmp_path / "run")  # someone else's folder
    (destination / "dataset_info.json").write_text(json.dumps({"run_dir": "elsewhere"}))
    assert not exported_from(destination, tmp_path / "run")
    (destination / "dataset_info.json").write_text(json.dumps({"run_dir": str(tmp_path / "run")}))
    assert exported_from(destination, tmp_path / "run")
    assert exported_from(destination, tmp_path / "x" / ".." / "run")
    (destination / "dataset_info.json").write_text("{ not json")
    assert not exported_from(destination, tmp_path / "run")
