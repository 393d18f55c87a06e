"""Results are bit-identical to the committed golden fixture (``tests/golden/record.py``).

A restructuring must pass this unchanged; a change meant to alter results re-records the
fixture and says so in its commit.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from tests.golden import record

pytestmark = pytest.mark.slow
FIXTURE = json.loads(record.FIXTURE.read_text())


def _mismatches(expected: dict, got: dict) -> list[str]:
    return sorted(k for k in expected.keys() | got.keys() if expected.get(k) != got.get(k))


def test_toy_runs_of_every_method_are_unchanged():
    got = record.record_toy()
    assert _mismatches(FIXTURE["toy"], got) == []


@pytest.mark.parametrize("robot", sorted(record.DOMAINS))
def test_evaluations_and_method_runs_on_real_physics_are_unchanged(robot, ingested):
    cfg = load_robot_config(robot)
    with World(cfg, ingested(record.DOMAINS[robot], robot)) as world:
        evaluations = record.record_evaluations(world, robot)
        methods = record.record_methods(world, cfg)
    expected = FIXTURE["evaluations"][robot]
    for schedule in record.SCHEDULES:
        for name, row in expected[schedule].items():
            assert evaluations[schedule][name] == row, f"{schedule}/{name}"
    assert _mismatches(FIXTURE["methods"][robot], methods) == []


def test_the_fixture_covers_grasps_and_successful_searches():
    # A fixture of nothing but misses would pass whatever the success rule did.
    results = [row["result"] for schedules in FIXTURE["evaluations"].values()
               for rows in schedules.values() for row in rows.values()]
    for robot, schedules in FIXTURE["evaluations"].items():
        assert schedules["interpolate"]["grasp"]["result"]["success"], robot
        for rows in schedules.values():
            assert rows["never_touches"]["result"]["descriptor"] is None
            assert any(row["result"]["touch_step"] is not None for row in rows.values())
    assert any(r["auto_collision"] for r in results)
    assert sum(run["success_cells"] for run in FIXTURE["toy"].values()) > 0
    assert sum(run["success_cells"] for runs in FIXTURE["methods"].values()
               for run in runs.values()) > 0
    assert np.isfinite([row["last_row"]["cvg_outcome"]
                        for runs in FIXTURE["methods"].values() for row in runs.values()]).all()
