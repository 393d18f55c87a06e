"""A kinematic twin of a world's robot and object, for "what if the arm were there" queries.

The twin is a second pybullet client holding the same robot model and a copy of the object; it is
never stepped. Setting its joints, solving IK on it or asking its closest points leaves the
simulated world untouched, so a rollout can look ahead (``pipeline.sim.stopping``) without
changing its own result: same genome, same result, whether or not anyone looked.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pipeline.sim import motors
from pipeline.sim.bullet import pb
from pipeline.sim.robots import load_robot


class KinematicArm:
    """A robot alone in its own pybullet client, never stepped: set its arm, solve IK, ask
    where the IK link is. Quacks like a ``World`` for :func:`motors.arm_ik` (``robot``,
    ``client``, ``robot_config``)."""

    def __init__(self, robot_config) -> None:
        from pipeline.sim.scene import connect

        self.robot_config = robot_config
        self.client = connect(self)
        self.robot = load_robot(robot_config, self.client)

    def set_arm(self, q: Sequence[float]) -> None:
        """Put the arm joints at ``q``."""
        # One call for the whole arm: the kinematics are updated once, not per joint.
        pb.resetJointStatesMultiDof(self.robot.body, self.robot.arm_joints,
                                    [[float(v)] for v in q], [[0.0]] * len(q),
                                    physicsClientId=self.client)

    def ik(self, position, quaternion) -> np.ndarray:
        """The arm targets the world's IK would give from the current joints."""
        return np.array(motors.arm_ik(self, position, quaternion))

    def reaches(self, position, quaternion, tolerance: float, angle: float) -> bool:
        """Whether the IK link is within ``tolerance`` (m) and ``angle`` (rad) of the pose."""
        state = pb.getLinkState(self.robot.body, self.robot.ik_link,
                                computeForwardKinematics=True, physicsClientId=self.client)
        if np.linalg.norm(np.subtract(state[4], position)) > tolerance:
            return False
        _, turn = pb.getAxisAngleFromQuaternion(pb.getDifferenceQuaternion(
            state[5], list(quaternion)))
        return abs(turn) <= angle

    def close(self) -> None:
        from pipeline.sim.scene import disconnect

        disconnect(self)
        self.client = -1


class Twin(KinematicArm):
    """The robot and object of a world, without dynamics."""

    def __init__(self, world) -> None:
        from pipeline.sim.scene import add_object

        super().__init__(world.robot_config)
        position, orientation = pb.getBasePositionAndOrientation(
            world.object, physicsClientId=world.client)
        self.object = add_object(self.client, world.asset, position, orientation)

    def sync(self, world) -> None:
        """Put the twin's joints and object where the world's are now."""
        robot, c = world.robot, world.client
        states = pb.getJointStates(robot.body, robot.movable_joints, physicsClientId=c)
        pb.resetJointStatesMultiDof(self.robot.body, self.robot.movable_joints,
                                    [[s[0]] for s in states], [[0.0]] * len(states),
                                    physicsClientId=self.client)
        position, orientation = pb.getBasePositionAndOrientation(world.object,
                                                                 physicsClientId=c)
        pb.resetBasePositionAndOrientation(self.object, position, orientation,
                                           physicsClientId=self.client)

    def within(self, distance: float) -> bool:
        """Whether any robot link is closer than ``distance`` to the object."""
        return bool(pb.getClosestPoints(self.robot.body, self.object, distance,
                                        physicsClientId=self.client))

    def clearance(self, cap: float) -> float:
        """The robot–object distance, or ``cap`` when it is at least that (measurement)."""
        points = pb.getClosestPoints(self.robot.body, self.object, cap,
                                     physicsClientId=self.client)
        return min((p[8] for p in points), default=cap)
