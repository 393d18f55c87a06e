"""The per-step checks on crafted scenes: each invalid reason, auto-collision, touch, grasp."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.sim import checks
from pipeline.sim.bullet import pb
from pipeline.sim.evaluation import Rollout
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World

# Arm poses (found by sampling joint space) that drive the gripper into the upper arm.
SELF_COLLIDING = {
    "kuka_wsg50": [-0.193, -1.887, -2.88, -1.692, 0.305, 2.067, 2.02],
    "kuka_allegro": [2.088, 0.629, -1.34, 1.072, -0.383, 2.022, -0.435],
}
DOMAIN = {"kuka_wsg50": "power_drill", "kuka_allegro": "mug"}


@pytest.fixture(scope="module", params=sorted(DOMAIN))
def world(request, ingested):
    robot = request.param
    with World(load_robot_config(robot), ingested(DOMAIN[robot], robot)) as w:
        yield w


def _settle_contacts(world) -> None:
    pb.performCollisionDetection(physicsClientId=world.client)


def _set_arm(world, q) -> None:
    for j, v in zip(world.robot.arm_joints, q, strict=True):
        pb.resetJointState(world.robot.body, j, v, physicsClientId=world.client)
    _settle_contacts(world)


def _move_object(world, position, linear=(0, 0, 0), angular=(0, 0, 0)) -> None:
    c = world.client
    _, quat = pb.getBasePositionAndOrientation(world.object, physicsClientId=c)
    pb.resetBasePositionAndOrientation(world.object, position, quat, physicsClientId=c)
    pb.resetBaseVelocity(world.object, linear, angular, physicsClientId=c)
    _settle_contacts(world)


def _gripper_point(world) -> list[float]:
    """A point inside the gripper's first contact link (so the object overlaps it)."""
    link = min(world.robot.contact_links)
    return list(pb.getLinkState(world.robot.body, link, physicsClientId=world.client)[0])


def test_a_reset_scene_is_plausible_untouched_and_not_a_grasp(world):
    world.reset()
    _settle_contacts(world)
    assert checks.implausibility(world, checks.PlausibilityLimits()) is None
    assert not checks.self_collision(world)
    assert checks.gripper_touches(world) == []
    assert checks.object_on_table(world) and not checks.object_on_floor(world)
    assert not checks.grasp_holds(world, [], world.object_rest_position[2])


@pytest.mark.parametrize("velocity, reason", [
    (((0, 0, 3.0), (0, 0, 0)), "object flung upwards at 3.00 m/s"),
    (((0, 0, 0), (0, 0, 100.0)), "object spinning at 100.0 rad/s"),
    (((0, 0, float("nan")), (0, 0, 0)), "non-finite object state"),
])
def test_implausible_object_motion_is_named(world, velocity, reason):
    world.reset()
    _move_object(world, world.object_rest_position, *velocity)
    assert checks.implausibility(world, checks.PlausibilityLimits()) == reason


def test_an_object_pushed_fast_by_the_robot_is_implausible(world):
    world.reset()
    _move_object(world, _gripper_point(world), linear=(2.5, 0, 0))
    assert pb.getContactPoints(world.robot.body, world.object, physicsClientId=world.client)
    assert checks.implausibility(world, checks.PlausibilityLimits()) == (
        "object pushed at 2.50 m/s")
    # The same speed away from the robot is a fall, which stays plausible.
    _move_object(world, world.object_rest_position, linear=(2.5, 0, 0))
    assert checks.implausibility(world, checks.PlausibilityLimits()) is None


def test_an_object_outside_the_scene_is_implausible(world):
    world.reset()
    _move_object(world, (10.0, 0.0, 0.5))
    assert checks.implausibility(world, checks.PlausibilityLimits()) == "object left the scene"


def test_a_joint_faster_than_the_motors_allow_is_implausible(world):
    world.reset()
    robot, limit = world.robot, world.robot_config.arm_max_velocity
    pb.resetJointState(robot.body, robot.arm_joints[2], 0.0, targetVelocity=5 * limit,
                       physicsClientId=world.client)
    assert checks.implausibility(world, checks.PlausibilityLimits()) == (
        f"arm joint at {5 * limit:.2f} rad/s (limit {limit})")


def test_the_gripper_driven_into_the_arm_is_a_self_collision(world):
    world.reset()
    _set_arm(world, SELF_COLLIDING[world.robot_config.name])
    assert checks.self_collision(world)


def test_a_self_collision_invalidates_the_rollout(world):
    world.reset()
    genome = np.zeros(world.robot_config.genome_size)
    rollout = Rollout(world, genome, "interpolate", checks.PlausibilityLimits())
    _set_arm(world, SELF_COLLIDING[world.robot_config.name])
    pb.resetBasePositionAndOrientation(world.object, world.object_rest_position,
                                       world.asset.rest_orientation,
                                       physicsClientId=world.client)
    rollout.judge(0)
    result = rollout.result()
    assert not rollout.valid and result.auto_collision
    assert result.invalid_reason == "auto-collision" and not result.success


def test_an_object_in_the_gripper_is_touched_and_judged_by_every_grasp_rule(world, monkeypatch):
    world.reset()
    point = np.array(_gripper_point(world))
    _move_object(world, point)  # in the air, overlapping a contact link by centimetres
    touch = checks.gripper_touches(world)
    assert touch and all(p[3] in world.robot.contact_links for p in touch)
    assert min(p[8] for p in touch) < -checks.PENETRATION_TOLERANCE
    below, above = point[2] - 0.1, point[2] + 0.1
    assert not checks.grasp_holds(world, touch, below)  # a penetration is never a grasp
    monkeypatch.setattr(checks, "PENETRATION_TOLERANCE", 1.0)
    assert checks.grasp_holds(world, touch, below)  # every other condition holds
    assert not checks.grasp_holds(world, touch, above)  # not above its resting height
    assert not checks.grasp_holds(world, [], below)  # no touch, no grasp
