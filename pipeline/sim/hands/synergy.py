"""The synergy hand (kuka_allegro): a hand model of its own mounted on the arm's flange, fingers
of named joints, grasp primitives that close some fingers and leave the others open, picked by
one extra gene.

Today example-robot-data's Allegro right hand on pybullet_data's iiwa: both URDFs are merged
into one in the cache with a fixed joint on the flange, so the hand cannot drift.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pybullet_data

from pipeline.sim.hands.family import (
    ERD_PACKAGE,
    HandFamily,
    HandParts,
    JointInfo,
    example_robot_data_share,
    model_digest,
)
from pipeline.sim.yaml_checks import Check, number, table, text, vector
from pipeline.util.atomic import write_text
from pipeline.util.paths import cache_dir

if TYPE_CHECKING:
    from pipeline.sim.robot_config import RobotConfig

MOUNT_JOINT = "flange_to_palm"  #: the generated joint that holds the hand on the flange
EE_LINK, EE_JOINT = "end_effector", "flange_to_end_effector"  #: the generated IK link


@dataclass(frozen=True)
class SynergyHandSpec:
    """The hand keys of a synergy-hand robot."""

    hand_model: str  #: in example-robot-data's robot files
    mount_offset: float  #: m: the hand's root link above the flange (``hand_mount_offset``)
    ee_offset: float  #: m: the IK link above the flange
    fixed_joints: dict[str, float]  #: joint name → position: not actuated (``hand_fixed``)
    fingers: dict[str, tuple[str, ...]]  #: finger → its actuated joint names
    primitives: tuple[tuple[str, ...], ...]  #: fingers each grasp primitive closes
    limit_margin: float  #: rad inside the joint limits for open/closed targets


class SynergyHand(HandFamily):
    """A hand URDF merged onto the arm URDF. ``root_link`` is the hand's link on the flange;
    ``root_com``, where given, replaces its inertial origin (a placeholder in the model)."""

    primitive_genes = 1

    def __init__(self, kind: str, root_link: str, root_com: str | None = None) -> None:
        self.kind, self.root_link, self.root_com = kind, root_link, root_com

    def schema(self) -> tuple[dict[str, Check], dict[str, Check]]:
        return ({"fingers": table(text(), vector(item=text())),
                 "contact_links": text(("hand",)), "hand_model": text(),
                 "hand_mount_offset": number(), "ee_offset": number(),
                 "hand_fixed": table(text(), number(), min_length=0),
                 "primitives": vector(item=vector(item=text()))},
                {"finger_limit_margin": number(ge=0)})

    def describe(self, raw: dict) -> SynergyHandSpec:
        return SynergyHandSpec(
            raw["hand_model"], float(raw["hand_mount_offset"]), float(raw["ee_offset"]),
            {name: float(q) for name, q in raw["hand_fixed"].items()},
            {f: tuple(names) for f, names in raw["fingers"].items()},
            tuple(tuple(p) for p in raw["primitives"]),
            float(raw.get("finger_limit_margin", 0.0)))

    def consistency(self, raw: dict, errors: list[str]) -> None:
        for i, primitive in enumerate(raw["primitives"]):
            for finger in primitive:
                if finger not in raw["fingers"]:
                    errors.append(f"primitives[{i}]: unknown finger {finger!r} (fingers: "
                                  f"{', '.join(raw['fingers'])})")

    def hand_files(self, cfg: RobotConfig) -> list[Path]:
        return [example_robot_data_share() / cfg.hand.hand_model]

    def model_file(self, cfg: RobotConfig) -> Path:
        """One URDF: the arm's, with the hand fixed on the flange and the IK link beside it."""
        spec: SynergyHandSpec = cfg.hand
        data, share = Path(pybullet_data.getDataPath()), example_robot_data_share()
        arm_path, hand_path = data / cfg.model, share / spec.hand_model
        arm_text, hand_text = arm_path.read_text(), hand_path.read_text()
        mount, ee = spec.mount_offset, spec.ee_offset
        target = cache_dir() / "robots" / (
            f"{cfg.name}-"
            f"{model_digest(arm_text, hand_text, str(mount), str(ee), str(data), str(share))}"
            ".urdf")
        if target.exists():
            return target
        arm = ET.fromstring(arm_text)
        for mesh in arm.iter("mesh"):
            mesh.set("filename", str(arm_path.parent / mesh.get("filename")))
        flange = _flange_link(arm, cfg)
        self._merge_hand(arm, ET.fromstring(hand_text), spec, share)
        arm.append(ET.fromstring(
            f'<joint name="{MOUNT_JOINT}" type="fixed"><parent link="{flange}"/>'
            f'<child link="{self.root_link}"/><origin xyz="0 0 {mount}" rpy="0 0 0"/></joint>'))
        arm.append(ET.fromstring(
            f'<link name="{EE_LINK}"><inertial><mass value="0"/>'
            '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'))
        arm.append(ET.fromstring(
            f'<joint name="{EE_JOINT}" type="fixed"><parent link="{flange}"/>'
            f'<child link="{EE_LINK}"/><origin xyz="0 0 {ee}" rpy="0 0 0"/></joint>'))
        write_text(target, ET.tostring(arm, encoding="unicode"))
        return target

    def _merge_hand(self, arm: ET.Element, hand: ET.Element, spec: SynergyHandSpec,
                    share: Path) -> None:
        """The hand's links and joints appended to the arm's, non-actuated joints frozen."""
        for mesh in hand.iter("mesh"):
            mesh.set("filename", mesh.get("filename").replace(ERD_PACKAGE, f"{share}/"))
        for link in hand.findall("link"):
            if link.get("name") == self.root_link and self.root_com is not None:
                # The wheel's palm inertial sits on the wrong side of the palm (placeholder
                # values): put it at the centre of the palm's collision box.
                link.find("inertial/origin").set("xyz", self.root_com)
            arm.append(link)
        for joint in hand.findall("joint"):
            if joint.get("name") in spec.fixed_joints:
                _freeze(joint, spec.fixed_joints[joint.get("name")])
            arm.append(joint)

    def load_body(self, cfg: RobotConfig, client: int) -> int:
        from pipeline.sim.bullet import pb

        return pb.loadURDF(str(self.model_file(cfg)), cfg.base_position, cfg.base_orientation,
                           useFixedBase=True, physicsClientId=client)

    def parts(self, cfg: RobotConfig, joints: list[JointInfo]) -> HandParts:
        spec: SynergyHandSpec = cfg.hand
        index = {info.name: j for j, info in enumerate(joints)}
        fingers = {f: [index[n] for n in names] for f, names in spec.fingers.items()}
        hand = sorted(j for js in fingers.values() for j in js)
        # Open = lower limit, closed = upper limit (ref), each pulled in by a small margin: a
        # joint held against its limit keeps a limit constraint active at every step (≈ 30 %
        # of the stepping cost of the arm + hand) for no change in behaviour.
        lower = {j: joints[j].lower + spec.limit_margin for j in hand}
        upper = {j: joints[j].upper - spec.limit_margin for j in hand}
        open_t = np.array([lower[j] for j in hand], float)
        closes = []
        for primitive in spec.primitives:
            active = {j for f in primitive for j in fingers[f]}
            closes.append(np.array([upper[j] if j in active else lower[j] for j in hand], float))
        # Every link from the mount on is the hand's (the model file appends them).
        contact = frozenset(range(index[MOUNT_JOINT], len(joints)))
        return HandParts(hand, open_t, closes, contact, sorted(contact), index[EE_JOINT])

    def model_errors(self, cfg: RobotConfig, joints: list[JointInfo]) -> list[str]:
        from pipeline.sim.bullet import pb

        spec: SynergyHandSpec = cfg.hand
        types = {info.name: info.type for info in joints}
        named = [n for names in spec.fingers.values() for n in names]
        return ([f"joint {name!r} is not in the hand model" for name in
                 (*named, *spec.fixed_joints) if name not in types]
                + [f"fingers: joint {name!r} is fixed in the model" for name in named
                   if name in types and types[name] == pb.JOINT_FIXED])

    def primitive(self, cfg: RobotConfig, extra_genes: np.ndarray) -> int:
        n = len(cfg.hand.primitives)
        return min(int((extra_genes[0] + 1.0) / 2.0 * n), n - 1)  # [-1, 1] cut in n parts

    def extra_genes(self, cfg: RobotConfig, primitive_gene: np.ndarray | float,
                    batch_shape: tuple[int, ...]) -> np.ndarray:
        return np.broadcast_to(np.asarray(primitive_gene, float), batch_shape)[..., None]


def _flange_link(arm: ET.Element, cfg: RobotConfig) -> str:
    """The arm's flange: the child link of its last arm joint (joints in the URDF's order)."""
    return arm.findall("joint")[max(cfg.arm_joints)].find("child").get("link")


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
