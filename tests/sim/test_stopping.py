"""Early stops change nothing search sees (``pipeline.sim.stopping``), on real physics.

The test-sized form of ``benchmarks/early_stopping.py``: a few fixed genomes under each schedule,
``stopping="exact"`` against the reference ``stopping="never"``.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.sim import motors
from pipeline.sim.controller import SCHEDULES
from pipeline.sim.evaluation import evaluate
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from tests.sim.grasps import GRASPS, KNOCKS_OVER_DRILL, NEVER_TOUCHES

pytestmark = pytest.mark.slow  # real physics end to end

GRASP = GRASPS[("kuka_wsg50", "power_drill")]


def _seen(result) -> tuple:
    """What search reads from a result (``pipeline.qd.results.Batch``), bit for bit."""
    descriptor = None if result.descriptor is None else result.descriptor.tobytes()
    return result.success, descriptor, result.fitness, result.touched and result.valid


@pytest.fixture(scope="module")
def world(ingested):
    with World(load_robot_config("kuka_wsg50"), ingested("power_drill")) as w:
        yield w


def test_exact_stopping_changes_nothing_search_sees_and_stops_misses_early(world):
    genomes = {"never_touches": NEVER_TOUCHES, "grasp": GRASP, "knocks_over": KNOCKS_OVER_DRILL,
               **{f"uniform_{k}": g.tolist() for k, g in
                  enumerate(np.random.default_rng(3).uniform(-1, 1, (2, 18)))}}
    episode = world.robot_config.episode_sim_steps
    stopped = []
    for schedule in SCHEDULES:
        for name, genome in genomes.items():
            never = evaluate(world, np.array(genome), schedule=schedule, stopping="never")
            exact = evaluate(world, np.array(genome), schedule=schedule)
            assert _seen(exact) == _seen(never), (schedule, name)
            assert exact.sim_steps <= never.sim_steps
            if exact.touched:  # a touched rollout always runs to its end
                assert exact.to_dict() == never.to_dict(), (schedule, name)
            if exact.sim_steps < episode:  # stopped by the no-touch rule, not only the hold
                stopped.append((schedule, name))
    # Far from the object all along: decided at once.
    assert ("interpolate", "never_touches") in stopped and ("piecewise", "never_touches") in stopped


def test_looking_ahead_leaves_the_rollout_untouched(world):
    # The grasp is looked ahead for during its approach; its trajectory must not notice.
    never = evaluate(world, np.array(GRASP), stopping="never", record=True)
    exact = evaluate(world, np.array(GRASP), record=True)
    assert never.success and exact.to_dict() == never.to_dict()
    assert all(np.array_equal(exact.trajectory[k], never.trajectory[k]) for k in never.trajectory)


def test_outcome_stopping_keeps_success_descriptor_and_fitness(world):
    knock = evaluate(world, np.array(KNOCKS_OVER_DRILL), stopping="never")
    fast = evaluate(world, np.array(KNOCKS_OVER_DRILL), stopping="outcome")
    assert knock.touched and not knock.success
    assert _seen(fast)[:3] == _seen(knock)[:3] and fast.sim_steps < knock.sim_steps
    grasp = evaluate(world, np.array(GRASP), stopping="outcome")
    assert grasp.success and grasp.to_dict() == evaluate(world, np.array(GRASP)).to_dict()


def test_the_twin_solves_the_same_ik_as_the_world(world):
    world.reset()
    for _ in range(30):
        motors.command_arm(world, [0.3, 0.5, -0.2, -1.0, 0.1, 0.4, 0.0])
        motors.step(world, 10)
    twin = world.twin()
    twin.sync(world)
    target = ([0.1, 0.2, 0.0], [1.0, 0.0, 0.0, 0.0])
    assert twin.ik(*target).tolist() == motors.arm_ik(world, *target)


def test_an_unknown_stopping_mode_is_refused(world):
    with pytest.raises(ValueError, match="stopping"):
        evaluate(world, np.array(GRASP), stopping="sometimes")


def test_where_a_rollout_stops_does_not_depend_on_what_ran_before(world, ingested):
    # The twin outlives evaluations; each look-ahead must start from the world alone.
    first = evaluate(world, np.array(NEVER_TOUCHES), schedule="piecewise")
    evaluate(world, np.array(KNOCKS_OVER_DRILL), schedule="piecewise")
    again = evaluate(world, np.array(NEVER_TOUCHES), schedule="piecewise")
    with World(load_robot_config("kuka_wsg50"), ingested("power_drill")) as fresh:
        new = evaluate(fresh, np.array(NEVER_TOUCHES), schedule="piecewise")
    assert first.sim_steps < world.robot_config.episode_sim_steps
    assert first.to_dict() == again.to_dict() == new.to_dict()
