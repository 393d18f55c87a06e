"""Progress files of chunked stages: resumed only under the same config, never from damage."""

from __future__ import annotations

import json

from pipeline.core.resume import FORMAT, Progress


def test_progress_is_resumed_under_its_own_config_only(tmp_path):
    path = tmp_path / "stage.partial.json"
    Progress(path, "config-a").save({"done": 3, "counts": [1, 2]})
    logged = []
    assert Progress(path, "config-a").load(logged.append) == {"done": 3, "counts": [1, 2]}
    assert Progress(path, "config-b").load(logged.append) is None
    assert logged == [f"{path} is progress of another config or object; starting over"]


def test_damaged_or_foreign_progress_is_not_resumed(tmp_path):
    path = tmp_path / "stage.partial.json"
    Progress(path, "a").save({"done": 1})
    path.write_text(path.read_text()[:20])  # cut off, as by a full disk
    logged = []
    assert Progress(path, "a").load(logged.append) is None
    assert "unreadable" in logged[0]
    for foreign in ([1, 2], {"format": FORMAT + 1, "config_hash": "a", "state": {}}):
        path.write_text(json.dumps(foreign))
        assert Progress(path, "a").load(logged.append) is None


def test_nothing_saved_is_no_progress_and_clear_removes_it(tmp_path):
    progress = Progress(tmp_path / "p.json", "a")
    assert progress.load() is None
    progress.save({"done": 2})
    progress.clear()
    assert not (tmp_path / "p.json").exists()
    progress.clear()  # twice is fine
