"""The arm-reach check: the same top-down pinch of an object is reached at one yaw and missed
at another, and the check says which, as the simulated arm does."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.sim.controller import decode
from pipeline.sim.evaluation import evaluate
from pipeline.sim.reach import TOLERANCE, ArmReach
from tests.sim.test_closing import WSG50, top_down, world  # noqa: F401 - the fixture


@pytest.fixture(scope="module")
def reach():
    checker = ArmReach(WSG50)
    yield checker
    checker.close()


@pytest.mark.parametrize("yaw, reached", [(np.pi, True), (0.0, False)])
def test_the_check_agrees_with_the_simulated_arm(world, reach, yaw, reached):  # noqa: F811
    genome = top_down(world, 0.02, yaw)
    w = decode(genome, WSG50)
    assert reach.arrives(w.positions, w.quaternions) is reached
    arm = evaluate(world, genome, record=True, closing="waypoint").trajectory["ee_pose"]
    error = np.linalg.norm(arm[2 * WSG50.control_steps // 3][:3] - w.positions[1])
    assert bool(error < TOLERANCE) is reached
