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

from pipeline.sim.bullet import pb
from pipeline.sim.controller import Plan, Waypoints
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL, RobotConfig
from pipeline.sim.twin import KinematicArm

IK_STRIDE = 4  #: control steps between two IK solutions (as the no-touch look-ahead)
TOLERANCE = 0.02  #: m between the IK link and waypoint 2 that counts as arrived
ANGLE = 0.2  #: rad, likewise


class ArmReach:
    """The robot of ``cfg`` alone (:class:`~pipeline.sim.twin.KinematicArm`), asked whether it
    arrives at a plan's waypoint 2."""

    def __init__(self, cfg: RobotConfig) -> None:
        self.robot_config, self.arm = cfg, KinematicArm(cfg)
        self.arm.set_arm(cfg.initial_arm_positions)
        state = pb.getLinkState(self.arm.robot.body, self.arm.robot.ik_link,
                                computeForwardKinematics=True, physicsClientId=self.arm.client)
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
                self.arm.set_arm(q)
                goal = self.arm.ik(*plan.target(s))
            q = q + np.clip(goal - q, -self.step, self.step)
        self.arm.set_arm(q)
        return self.arm.reaches(positions[1], quaternions[1], TOLERANCE, ANGLE)

    def close(self) -> None:
        self.arm.close()
