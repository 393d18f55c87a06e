"""A robot loaded into a pybullet client: its model (made and loaded by its hand family,
``pipeline.sim.hands``), dynamics and initial state, and the per-joint tables the controller
needs. Generated model files go to the cache."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.sim.bullet import pb
from pipeline.sim.hands.family import JointInfo
from pipeline.sim.robot_config import RobotConfig


@dataclass
class Robot:
    """A loaded robot: ids and the per-joint tables the controller needs."""

    body: int
    config: RobotConfig
    arm_joints: list[int]
    movable_joints: list[int]  #: every non-fixed joint, in index order (pybullet's IK order)
    hand_joints: list[int]  #: actuated gripper/hand joints
    open_targets: np.ndarray  #: hand joint targets, gripper open
    close_targets: list[np.ndarray]  #: hand joint targets, closed, one row per grasp primitive
    contact_links: frozenset[int]  #: links whose contact with the object is a touch
    gripper_links: list[int]  #: links of the gripper/hand
    upper_arm_links: frozenset[int]  #: arm links the hand must never touch
    ik_lower: list[float]
    ik_upper: list[float]
    ik_ranges: list[float]
    ik_link: int
    hand_dynamics: tuple[dict, ...] = ()  #: the hand's ``changeDynamics`` calls after loading

    def __post_init__(self) -> None:
        #: Where each arm joint sits in ``movable_joints`` (and so in IK's inputs and solution),
        #: kept rather than looked up at every control step.
        self.arm_ik_index = [self.movable_joints.index(j) for j in self.arm_joints]


def model_file(cfg: RobotConfig) -> Path:
    """The model file pybullet loads for the robot, made by its hand family (in the cache)."""
    return cfg.family.model_file(cfg)


#: The names of ``model_file`` before hands were families (older callers and tests use them).
wsg50_model_file = allegro_model_file = model_file


def joint_table(body: int, client: int) -> list[JointInfo]:
    """Every joint of ``body``, by index: name, type and limits."""
    table = []
    for j in range(pb.getNumJoints(body, physicsClientId=client)):
        info = pb.getJointInfo(body, j, physicsClientId=client)
        table.append(JointInfo(info[1].decode(), info[2], info[8], info[9]))
    return table


def _ik_limits(movable: list[int], joints: list[JointInfo]) -> tuple[list, list, list]:
    lower, upper, ranges = [], [], []
    for j in movable:
        lo, hi = joints[j].lower, joints[j].upper
        if hi <= lo:  # unlimited in the model file
            lo, hi = -np.pi, np.pi
        lower.append(lo)
        upper.append(hi)
        ranges.append(hi - lo)
    return lower, upper, ranges


def load_robot(cfg: RobotConfig, client: int) -> Robot:
    """Load the robot into ``client``, set its dynamics and put it in its initial state."""
    body = cfg.family.load_body(cfg, client)
    joints = joint_table(body, client)  # the model's own limits, before the hand's are set
    movable = [j for j, info in enumerate(joints) if info.type != pb.JOINT_FIXED]
    arm = list(cfg.arm_joints)
    hand = cfg.family.parts(cfg, joints)
    for call in hand.dynamics:
        settings = {k: v for k, v in call.items() if k != "link"}
        pb.changeDynamics(body, call["link"], **settings, physicsClientId=client)
    for j, force in zip(arm, cfg.arm_forces, strict=True):
        pb.changeDynamics(body, j, maxJointVelocity=cfg.arm_max_velocity, jointLimitForce=force,
                          physicsClientId=client)
    for link in sorted(hand.contact_links):
        pb.changeDynamics(body, link, lateralFriction=cfg.finger_lateral_friction,
                          physicsClientId=client)
    for a, b in cfg.disabled_collision_pairs:
        pb.setCollisionFilterPair(body, body, a, b, 0, physicsClientId=client)
    robot = Robot(body, cfg, arm, movable, hand.joints, hand.open_targets, hand.close_targets,
                  hand.contact_links, hand.gripper_links, frozenset(cfg.upper_arm_links),
                  *_ik_limits(movable, joints), hand.ik_link, hand.dynamics)
    reset_robot_state(robot, client)
    return robot


def reset_robot_state(robot: Robot, client: int) -> None:
    """Initial joint positions (arm pose, gripper open) with zero velocity."""
    cfg = robot.config
    for j, q in zip(robot.arm_joints, cfg.initial_arm_positions, strict=True):
        pb.resetJointState(robot.body, j, q, 0.0, physicsClientId=client)
    for j, q in zip(robot.hand_joints, robot.open_targets, strict=True):
        pb.resetJointState(robot.body, j, float(q), 0.0, physicsClientId=client)
