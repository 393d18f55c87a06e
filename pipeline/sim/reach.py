"""Whether the arm arrives at waypoint 2 of a plan, asked of a kinematic copy of the robot.

The simulated arm aims at each control step's target with one IK call seeded where it is, and
each joint moves at most its velocity limit per step, so where it ends depends on the path, not
only on the pose: on kuka_wsg50 the same top-down pinch of an object is reached within 3 mm at
one yaw and missed by 40 cm at another, though IK alone finds both (``tests/sim/test_reach.py``).
A robot-only pybullet client (never stepped) plays the plan as ``pipeline.sim.stopping``'s
look-ahead does: the same IK every ``IK_STRIDE`` control steps, joints moving at most their
velocity limit, to the plan's waypoint-2 step; then the IK link's distance to waypoint 2.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim import motors
from pipeline.sim.bullet import pb
from pipeline.sim.controller import Plan, Waypoints
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL, RobotConfig
from pipeline.sim.robots import load_robot

IK_STRIDE = 4  #: control steps between two IK solutions (as the no-touch look-ahead)
TOLERANCE = 0.02  #: m between the IK link and waypoint 2 that counts as arrived
ANGLE = 0.2  #: rad, likewise


class ArmReach:
    """The robot of ``cfg`` alone in its own client; quacks like a ``World`` for
    :func:`motors.arm_ik` (``robot``, ``client``, ``robot_config``)."""

    def __init__(self, cfg: RobotConfig) -> None:
        self.robot_config = cfg
        self.client = pb.connect(pb.DIRECT)
        self.robot = load_robot(cfg, self.client)
        self._set_arm(cfg.initial_arm_positions)
        state = pb.getLinkState(self.robot.body, self.robot.ik_link,
                                computeForwardKinematics=True, physicsClientId=self.client)
        self.start = np.array(state[4]), np.array(state[5])
        self.step = cfg.arm_max_velocity * SIM_STEPS_PER_CONTROL / SIM_HZ  #: rad per step

    def arrives(self, positions: np.ndarray, quaternions: np.ndarray) -> bool:
        """Whether the arm, following the plan through waypoints ``positions`` (3, 3) /
        ``quaternions`` (3, 4) from its initial pose, is within ``TOLERANCE``/``ANGLE`` of
        waypoint 2 when the plan reaches it."""
        cfg = self.robot_config
        plan = Plan(Waypoints(positions, quaternions, 0), *self.start, cfg.control_steps, cfg)
        q = np.array(cfg.initial_arm_positions, float)
        goal = q
        for s in range(2 * cfg.control_steps // 3):
            if s % IK_STRIDE == 0:
                self._set_arm(q)
                goal = np.array(motors.arm_ik(self, *plan.target(s)))
            q = q + np.clip(goal - q, -self.step, self.step)
        self._set_arm(q)
        state = pb.getLinkState(self.robot.body, self.robot.ik_link,
                                computeForwardKinematics=True, physicsClientId=self.client)
        if np.linalg.norm(np.subtract(state[4], positions[1])) > TOLERANCE:
            return False
        _, turn = pb.getAxisAngleFromQuaternion(pb.getDifferenceQuaternion(
            state[5], list(quaternions[1])))
        return abs(turn) <= ANGLE

    def _set_arm(self, q) -> None:
        pb.resetJointStatesMultiDof(self.robot.body, self.robot.arm_joints,
                                    [[float(v)] for v in q], [[0.0]] * len(q),
                                    physicsClientId=self.client)

    def close(self) -> None:
        if self.client >= 0 and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = -1
