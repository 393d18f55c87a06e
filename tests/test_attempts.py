"""The run folder's journal of attempts (``pipeline.core.attempts``): what each command cost,
however it ended, and which attempts made what is there now."""

from __future__ import annotations

import json

import pytest

from pipeline.core.attempts import (
    ATTEMPTS,
    attempts,
    busy_seconds,
    cost_since,
    recorded_attempt,
)


def _burn() -> None:
    total = 0
    for i in range(200_000):
        total += i * i


def test_every_attempt_writes_its_line_however_it_ends(tmp_path):
    with recorded_attempt(tmp_path, ("ingest",)):
        _burn()
    with pytest.raises(KeyboardInterrupt), recorded_attempt(tmp_path, ("generate",)):
        raise KeyboardInterrupt
    with pytest.raises(ValueError), recorded_attempt(tmp_path, ("replay",)):
        raise ValueError("a bug")
    journal = attempts(tmp_path)
    assert [a["outcome"] for a in journal] == ["finished", "interrupted", "failed"]
    assert journal[0]["cpu_seconds"] > 0 and journal[0]["ended"] >= journal[0]["started"]
    stages = [json.loads(line)["stages"] for line in (tmp_path / ATTEMPTS).read_text()
              .splitlines()]
    assert stages == [["ingest"], ["generate"], ["replay"]]


def test_a_torn_line_is_skipped_and_only_attempts_that_made_the_outputs_count(tmp_path):
    lines = [{"started": 10.0, "ended": 20.0, "wall_seconds": 10.0, "cpu_seconds": 9.0,
              "outcome": "finished"},  # before a --force: its outputs were replaced
             {"started": 30.0, "ended": 40.0, "wall_seconds": 10.0, "cpu_seconds": 8.0,
              "outcome": "interrupted"},
             {"started": 50.0, "ended": 70.0, "wall_seconds": 20.0, "cpu_seconds": 15.5,
              "outcome": "finished"}]
    text = "".join(json.dumps(line) + "\n" for line in lines) + '{"started": 80.0, "ended'
    (tmp_path / ATTEMPTS).write_text(text)
    assert len(attempts(tmp_path)) == 3
    assert cost_since(tmp_path, since=31.0) == {"cpu_seconds": 23.5, "wall_seconds": 30.0,
                                                "attempts": 2,
                                                "spans": [[30.0, 40.0], [50.0, 70.0]]}
    assert cost_since(tmp_path / "elsewhere", since=0.0) is None  # no journal: nothing known


def test_a_sweeps_wall_time_is_the_union_of_its_objects_attempts():
    # two objects side by side (0-10 and 5-12), then one alone after a pause (20-25)
    assert busy_seconds([[20.0, 25.0], [0.0, 10.0], [5.0, 12.0]]) == 17.0
    assert busy_seconds([[0.0, 10.0], [2.0, 3.0]]) == 10.0  # one inside another
    assert busy_seconds([]) == 0.0
