"""Robot models from wheels: pybullet_data's Kuka iiwa with WSG50, and the iiwa with
example-robot-data's Allegro right hand. Generated model files go to the cache."""

from __future__ import annotations

import hashlib
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet_data

from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import RobotConfig
from pipeline.util.atomic import write_text
from pipeline.util.paths import cache_dir

_FORMAT = "robots-v2"  # bump when generated model files change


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
    upper_arm_links: frozenset[int]  #: arm links the gripper must never touch
    ik_lower: list[float]
    ik_upper: list[float]
    ik_ranges: list[float]
    ik_link: int

    def __post_init__(self) -> None:
        #: Where each arm joint sits in ``movable_joints`` (and so in IK's inputs and solution),
        #: kept rather than looked up at every control step.
        self.arm_ik_index = [self.movable_joints.index(j) for j in self.arm_joints]


def _digest(*parts: str) -> str:
    return hashlib.sha256("\0".join((_FORMAT, *parts)).encode()).hexdigest()[:12]


def wsg50_model_file(cfg: RobotConfig) -> Path:
    """pybullet_data's iiwa+WSG50 SDF with the gripper joint fixed, as in the authors' SDF.

    In pybullet_data, ``gripper_to_arm`` is a free continuous joint: the gripper would spin
    under contact and IK would use it. Mesh paths become absolute so the copy can live in the cache.
    """
    data = Path(pybullet_data.getDataPath())
    source = (data / cfg.model).read_text()
    # The copy names the meshes by absolute path: a new pybullet install (another venv) needs
    # its own copy, not one pointing into a deleted environment.
    target = cache_dir() / "robots" / f"{cfg.name}-{_digest(source, str(data))}.sdf"
    if not target.exists():
        mesh_dir = (data / cfg.model).parent
        text = source.replace("<joint name='gripper_to_arm' type='continuous'>",
                              "<joint name='gripper_to_arm' type='fixed'>")
        text = re.sub(r"<uri>/?meshes/", f"<uri>{mesh_dir}/meshes/", text)
        write_text(target, text)
    return target


def allegro_model_file(cfg: RobotConfig) -> Path:
    """One URDF: pybullet_data's iiwa, example-robot-data's Allegro hand fixed on the flange."""
    data = Path(pybullet_data.getDataPath())
    share = _example_robot_data_share()
    arm_path, hand_path = data / cfg.model, share / cfg.raw["hand_model"]
    arm_text, hand_text = arm_path.read_text(), hand_path.read_text()
    mount, ee = float(cfg.raw["hand_mount_offset"]), float(cfg.raw["ee_offset"])
    target = cache_dir() / "robots" / (
        f"{cfg.name}-{_digest(arm_text, hand_text, str(mount), str(ee), str(data), str(share))}"
        ".urdf")
    if target.exists():
        return target
    arm = ET.fromstring(arm_text)
    for mesh in arm.iter("mesh"):
        mesh.set("filename", str(arm_path.parent / mesh.get("filename")))
    hand = ET.fromstring(hand_text)
    for mesh in hand.iter("mesh"):
        mesh.set("filename", mesh.get("filename").replace("package://example-robot-data/",
                                                          f"{share}/"))
    for link in hand.findall("link"):
        if link.get("name") == "palm_link":
            # The wheel's palm inertial sits on the wrong side of the palm (placeholder values):
            # put it at the centre of the palm's collision box.
            link.find("inertial/origin").set("xyz", "-0.0093 0 -0.0475")
        arm.append(link)
    held = {name: float(value) for name, value in cfg.raw["hand_fixed"].items()}
    for joint in hand.findall("joint"):
        if joint.get("name") in held:
            _freeze(joint, held[joint.get("name")])
        arm.append(joint)
    arm.append(ET.fromstring(
        f'<joint name="flange_to_palm" type="fixed"><parent link="lbr_iiwa_link_7"/>'
        f'<child link="palm_link"/><origin xyz="0 0 {mount}" rpy="0 0 0"/></joint>'))
    arm.append(ET.fromstring(
        '<link name="end_effector"><inertial><mass value="0"/>'
        '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'))
    arm.append(ET.fromstring(
        f'<joint name="flange_to_end_effector" type="fixed"><parent link="lbr_iiwa_link_7"/>'
        f'<child link="end_effector"/><origin xyz="0 0 {ee}" rpy="0 0 0"/></joint>'))
    write_text(target, ET.tostring(arm, encoding="unicode"))
    return target


def _freeze(joint: ET.Element, value: float) -> None:
    """Turn a revolute joint into a fixed one at ``value``.

    The non-actuated Allegro joints (finger abduction, thumb opposition) are held still anyway;
    as fixed joints they cost no degree of freedom and no motor row in the solver (≈ 40 % of the
    arm+hand stepping cost).
    """
    from scipy.spatial.transform import Rotation

    origin = joint.find("origin")
    rpy = [float(x) for x in origin.get("rpy", "0 0 0").split()]
    axis = np.array([float(x) for x in joint.find("axis").get("xyz").split()])
    rotation = Rotation.from_euler("xyz", rpy) * Rotation.from_rotvec(axis * value)
    origin.set("rpy", " ".join(f"{x:.12g}" for x in rotation.as_euler("xyz")))
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "dynamics"):
        element = joint.find(tag)
        if element is not None:
            joint.remove(element)


def _example_robot_data_share() -> Path:
    """The robot files of the example-robot-data wheel (installed under ``cmeel.prefix``)."""
    from importlib import metadata

    share = Path(metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data"))
    if not share.is_dir():
        raise FileNotFoundError(f"example-robot-data's robot files not found at {share}")
    return share


def _joint_table(body: int, client: int) -> dict[str, tuple[int, int, float, float]]:
    table = {}
    for j in range(pb.getNumJoints(body, physicsClientId=client)):
        info = pb.getJointInfo(body, j, physicsClientId=client)
        table[info[1].decode()] = (j, info[2], info[8], info[9])
    return table


def _load_body(cfg: RobotConfig, client: int) -> int:
    if cfg.kind == "wsg50":
        body = pb.loadSDF(str(wsg50_model_file(cfg)), physicsClientId=client)[0]
        pb.resetBasePositionAndOrientation(body, cfg.base_position, cfg.base_orientation,
                                           physicsClientId=client)
        return body
    if cfg.kind == "allegro":
        return pb.loadURDF(str(allegro_model_file(cfg)), cfg.base_position, cfg.base_orientation,
                           useFixedBase=True, physicsClientId=client)
    raise ValueError(f"unknown robot kind {cfg.kind!r}")


def _wsg50_hand(cfg: RobotConfig, body: int, client: int):
    """(hand joints, open targets, closed targets per primitive, contact links, gripper links)
    of the parallel gripper; sets its finger limits."""
    hand = [int(j) for j in cfg.fingers]
    open_t = np.array([cfg.fingers[j][0] for j in cfg.fingers], float)
    closes = [np.array([cfg.fingers[j][1] for j in cfg.fingers], float)]
    for j, (a, b) in zip(hand, zip(open_t, closes[0], strict=True), strict=True):
        # (ref) tuned SDF: finger joint limits between the open and closed targets.
        pb.changeDynamics(body, j, jointLowerLimit=min(a, b), jointUpperLimit=max(a, b),
                          jointDamping=0.5, physicsClientId=client)
    contact = frozenset(int(x) for x in cfg.contact_links)
    gripper_links = sorted(set(range(7, pb.getNumJoints(body, physicsClientId=client))))
    return hand, open_t, closes, contact, gripper_links


def _allegro_hand(cfg: RobotConfig, joints: dict, by_index: dict):
    """The same for the Allegro hand, one closed target per grasp primitive (synergy)."""
    fingers = {f: [joints[n][0] for n in names] for f, names in cfg.fingers.items()}
    hand = sorted(j for js in fingers.values() for j in js)
    # Open = lower limit, closed = upper limit (ref), each pulled in by a small margin: a joint
    # held against its limit keeps a limit constraint active at every step (≈ 30 % of the
    # stepping cost of the arm + hand) for no change in behaviour.
    margin = float(cfg.raw.get("finger_limit_margin", 0.0))
    lower = {j: by_index[j][2] + margin for j in hand}
    upper = {j: by_index[j][3] - margin for j in hand}
    open_t = np.array([lower[j] for j in hand], float)
    closes = []
    for primitive in cfg.primitives:
        active = {j for f in primitive for j in fingers[f]}
        closes.append(np.array([upper[j] if j in active else lower[j] for j in hand], float))
    # The non-actuated joints are frozen in the model file (allegro_model_file).
    palm = joints["flange_to_palm"][0]
    contact = frozenset(j for j in by_index if j >= palm)
    return hand, open_t, closes, contact, sorted(contact)


def _ik_limits(movable: list[int], by_index: dict) -> tuple[list, list, list]:
    lower, upper, ranges = [], [], []
    for j in movable:
        lo, hi = by_index[j][2], by_index[j][3]
        if hi <= lo:  # unlimited in the model file
            lo, hi = -np.pi, np.pi
        lower.append(lo)
        upper.append(hi)
        ranges.append(hi - lo)
    return lower, upper, ranges


def load_robot(cfg: RobotConfig, client: int) -> Robot:
    """Load the robot into ``client``, set its dynamics and put it in its initial state.

    Raises:
        ValueError: an unknown robot kind.
    """
    body = _load_body(cfg, client)
    joints = _joint_table(body, client)
    by_index = {j: (name, jtype, lo, hi) for name, (j, jtype, lo, hi) in joints.items()}
    movable = sorted(j for j, (_, jtype, _, _) in by_index.items() if jtype != pb.JOINT_FIXED)
    arm = list(cfg.arm_joints)
    if cfg.kind == "wsg50":
        hand, open_t, closes, contact, gripper_links = _wsg50_hand(cfg, body, client)
    else:
        hand, open_t, closes, contact, gripper_links = _allegro_hand(cfg, joints, by_index)
    for j, force in zip(arm, cfg.arm_forces, strict=True):
        pb.changeDynamics(body, j, maxJointVelocity=cfg.arm_max_velocity, jointLimitForce=force,
                          physicsClientId=client)
    for link in sorted(contact):
        pb.changeDynamics(body, link, lateralFriction=cfg.finger_lateral_friction,
                          physicsClientId=client)
    for a, b in cfg.disabled_collision_pairs:
        pb.setCollisionFilterPair(body, body, a, b, 0, physicsClientId=client)
    # Self-collision: the hand/gripper must not hit the upper arm (links -1..4); the wrist links
    # next to it touch by construction and are not checked.
    ik_link = (joints["flange_to_end_effector"][0] if cfg.kind == "allegro"
               else int(cfg.raw.get("ik_link", -1)))
    robot = Robot(body, cfg, arm, movable, hand, open_t, closes, contact, gripper_links,
                  frozenset((-1, 0, 1, 2, 3, 4)), *_ik_limits(movable, by_index), ik_link)
    reset_robot_state(robot, client)
    return robot


def reset_robot_state(robot: Robot, client: int) -> None:
    """Initial joint positions (arm pose, gripper open) with zero velocity."""
    cfg = robot.config
    for j, q in zip(robot.arm_joints, cfg.initial_arm_positions, strict=True):
        pb.resetJointState(robot.body, j, q, 0.0, physicsClientId=client)
    for j, q in zip(robot.hand_joints, robot.open_targets, strict=True):
        pb.resetJointState(robot.body, j, float(q), 0.0, physicsClientId=client)
