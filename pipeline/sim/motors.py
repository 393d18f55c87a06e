"""Joint-space control of the robot: the one place that sets motor commands and solves IK.

Search (``evaluation``), replay (``pipeline.validation.validate.play_actions``) and anything that
drives the robot go through these functions, so a demonstration's actions are played with exactly
the motor settings (forces, velocity limits) it was recorded with.
"""

from __future__ import annotations

from collections.abc import Sequence

from pipeline.sim.bullet import pb


def command_arm(world, targets: Sequence[float]) -> None:
    """Position-control the arm joints towards ``targets`` (one per arm joint)."""
    robot, cfg, c = world.robot, world.robot_config, world.client
    for j, q, force in zip(robot.arm_joints, targets, cfg.arm_forces, strict=True):
        pb.setJointMotorControl2(robot.body, j, pb.POSITION_CONTROL, targetPosition=float(q),
                                 force=force, maxVelocity=cfg.arm_max_velocity,
                                 physicsClientId=c)


def command_hand(world, targets: Sequence[float]) -> None:
    """Position-control the gripper/hand joints towards ``targets`` (one per hand joint)."""
    robot, cfg, c = world.robot, world.robot_config, world.client
    for j, q in zip(robot.hand_joints, targets, strict=True):
        pb.setJointMotorControl2(robot.body, j, pb.POSITION_CONTROL, targetPosition=float(q),
                                 force=cfg.finger_force, maxVelocity=cfg.finger_max_velocity,
                                 physicsClientId=c)


def arm_positions(world) -> list[float]:
    """The arm joints' current positions (the targets that hold the arm where it is)."""
    robot = world.robot
    return [s[0] for s in pb.getJointStates(robot.body, robot.arm_joints,
                                            physicsClientId=world.client)]


def arm_ik(world, position, quaternion) -> list[float]:
    """Arm joint targets that put the IK link at ``position`` / ``quaternion`` (xyzw).

    The arm's rest pose (ref) and the fingers' current positions seed the solver; pybullet
    ignores the limit and rest lists unless they cover every movable joint (SPEC §10).
    """
    robot, c = world.robot, world.client
    rest = [s[0] for s in pb.getJointStates(robot.body, robot.movable_joints, physicsClientId=c)]
    for i, q in zip(robot.arm_ik_index, world.robot_config.ik_rest_pose, strict=True):
        rest[i] = q
    solution = pb.calculateInverseKinematics(
        robot.body, robot.ik_link, list(position), list(quaternion),
        lowerLimits=robot.ik_lower, upperLimits=robot.ik_upper, jointRanges=robot.ik_ranges,
        restPoses=rest, physicsClientId=c)
    return [solution[i] for i in robot.arm_ik_index]


def step(world, n: int) -> None:
    """Advance the simulation ``n`` steps."""
    for _ in range(n):
        pb.stepSimulation(physicsClientId=world.client)
