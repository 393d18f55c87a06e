"""The parallel gripper: one model file holds arm and gripper, each finger joint moves between
an open and a closed target, one grasp primitive.

Two loaders: ``ParallelGripper``, the WSG50 of pybullet_data's
``kuka_iiwa/kuka_with_gripper2.sdf`` (``loadSDF``; the copy in the cache fixes the free joint
between arm and gripper), and ``UrdfParallelGripper``, any URDF that holds an arm and its
gripper (the Franka Panda's two prismatic fingers, the SO-101's one revolute jaw, a user's).
Coupled fingers (a ``<mimic>`` tag, which pybullet ignores) are each commanded to their own
target: no gear constraint to tune, and the fingers cannot drift apart.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pybullet_data

from pipeline.sim.hands.family import (
    HandFamily,
    HandParts,
    JointInfo,
    file_digest,
    link_errors,
    mesh_path,
    model_digest,
    model_source,
    movable_joint_errors,
    share_or_none,
)
from pipeline.sim.yaml_checks import INDEX, Check, number, table, vector
from pipeline.util.atomic import write_text
from pipeline.util.paths import cache_dir

if TYPE_CHECKING:
    from pipeline.sim.robot_config import RobotConfig

FINGER_DAMPING = 0.5  #: (ref) tuned SDF: the finger joints' damping


@dataclass(frozen=True)
class FingerJoint:
    """One finger joint and its targets (rad or m, as the joint moves)."""

    joint: int
    open: float
    closed: float


@dataclass(frozen=True)
class ParallelGripperSpec:
    """The hand keys of a parallel-gripper robot (``fingers``, ``contact_links``, ``ik_link``)."""

    fingers: tuple[FingerJoint, ...]  #: in the YAML's order, the order of the targets
    contact_links: tuple[int, ...]
    ik_link: int | None  #: None: the link of the last arm joint (the flange)
    damping: float = FINGER_DAMPING  #: the finger joints' damping (``finger_damping``)


class ParallelGripper(HandFamily):
    """Arm and gripper in one SDF; ``frozen_joint``, free in the model, is fixed in the copy
    (a free joint would let the gripper spin under contact, and IK would use it)."""

    loader, fixed_base = "loadSDF", False

    def __init__(self, kind: str, frozen_joint: str) -> None:
        self.kind, self.frozen_joint = kind, frozen_joint

    def schema(self) -> tuple[dict[str, Check], dict[str, Check]]:
        return ({"fingers": table(INDEX, vector(2)), "contact_links": vector(item=INDEX)},
                {"ik_link": INDEX, "finger_damping": number(ge=0)})

    def describe(self, raw: dict) -> ParallelGripperSpec:
        fingers = tuple(FingerJoint(int(j), float(a), float(b))
                        for j, (a, b) in raw["fingers"].items())
        ik_link = raw.get("ik_link")
        return ParallelGripperSpec(fingers, tuple(int(x) for x in raw["contact_links"]),
                                   None if ik_link is None else int(ik_link),
                                   float(raw.get("finger_damping", FINGER_DAMPING)))

    def model_file(self, cfg: RobotConfig) -> Path:
        """pybullet_data's SDF with ``frozen_joint`` fixed. Mesh paths become absolute, so
        the copy can live in the cache."""
        data = Path(pybullet_data.getDataPath())
        source = (data / cfg.model).read_text()
        # The copy names the meshes by absolute path: a new pybullet install (another venv)
        # needs its own copy, not one pointing into a deleted environment.
        target = cache_dir() / "robots" / f"{cfg.name}-{model_digest(source, str(data))}.sdf"
        if not target.exists():
            mesh_dir = (data / cfg.model).parent
            text = source.replace(f"<joint name='{self.frozen_joint}' type='continuous'>",
                                  f"<joint name='{self.frozen_joint}' type='fixed'>")
            text = re.sub(r"<uri>/?meshes/", f"<uri>{mesh_dir}/meshes/", text)
            write_text(target, text)
        return target

    def load_body(self, cfg: RobotConfig, client: int) -> int:
        from pipeline.sim.bullet import pb

        body = pb.loadSDF(str(self.model_file(cfg)), physicsClientId=client)[0]
        pb.resetBasePositionAndOrientation(body, cfg.base_position, cfg.base_orientation,
                                           physicsClientId=client)
        return body

    def parts(self, cfg: RobotConfig, joints: list[JointInfo]) -> HandParts:
        spec: ParallelGripperSpec = cfg.hand
        hand = [f.joint for f in spec.fingers]
        open_t = np.array([f.open for f in spec.fingers], float)
        closed = np.array([f.closed for f in spec.fingers], float)
        # (ref) tuned SDF: finger joint limits between the open and closed targets.
        dynamics = tuple({"link": j, "jointLowerLimit": min(a, b), "jointUpperLimit": max(a, b),
                          "jointDamping": spec.damping}
                         for j, a, b in zip(hand, open_t, closed, strict=True))
        # The gripper is what the model holds beyond the arm's last joint.
        gripper_links = list(range(max(cfg.arm_joints) + 1, len(joints)))
        return HandParts(hand, open_t, [closed], frozenset(spec.contact_links), gripper_links,
                         self._ik_link(cfg), dynamics)

    @staticmethod
    def _ik_link(cfg: RobotConfig) -> int:
        return max(cfg.arm_joints) if cfg.hand.ik_link is None else cfg.hand.ik_link

    def model_errors(self, cfg: RobotConfig, joints: list[JointInfo]) -> list[str]:
        spec: ParallelGripperSpec = cfg.hand
        return (movable_joint_errors("fingers", [f.joint for f in spec.fingers], joints)
                + link_errors("contact_links", spec.contact_links, joints)
                + link_errors("ik_link", [self._ik_link(cfg)], joints))


class UrdfParallelGripper(ParallelGripper):
    """Arm and gripper in one URDF (``model``: see ``hands.family.model_source``), loaded with
    a fixed base. The copy in the cache names every mesh by absolute path (relative paths and
    ``package://example-robot-data/`` ones), so that it loads from anywhere and the dataset's
    ``scene/`` can ship it."""

    loader, fixed_base = "loadURDF", True

    def __init__(self, kind: str) -> None:
        self.kind = kind

    def model_file(self, cfg: RobotConfig) -> Path:
        source, share = model_source(cfg), share_or_none()

        def absolute(match: re.Match) -> str:
            found = mesh_path(match.group(2), source, share)
            return f"{match.group(1)}{found or match.group(2)}{match.group(3)}"

        text = _FILENAME.sub(absolute, source.read_text())
        # Named after the meshes' bytes too: an edited mesh is a new copy (and new hulls),
        # never the cached one of the old mesh.
        meshes = [file_digest(Path(m.group(2))) for m in _FILENAME.finditer(text)]
        target = cache_dir() / "robots" / f"{cfg.name}-{model_digest(text, *meshes)}.urdf"
        if not target.exists():
            write_text(target, _with_stl_hulls(text))
        return target

    def load_body(self, cfg: RobotConfig, client: int) -> int:
        from pipeline.sim.bullet import pb

        return pb.loadURDF(str(self.model_file(cfg)), cfg.base_position, cfg.base_orientation,
                           useFixedBase=True, physicsClientId=client)


def _with_stl_hulls(urdf: str) -> str:
    """``urdf`` with each STL mesh of a ``<collision>`` replaced by its convex hull, written
    once to the cache as OBJ (visual meshes are kept).

    pybullet gives a moving link's STL mesh the convex hull of all its vertices anyway, but it
    computes that hull again at every world rebuild: the SO-101's detailed STLs made a reset
    cost 1.9 s (against 0.07 s for kuka_wsg50). The hull is the same shape, computed once.
    """
    import trimesh

    def hull_of(match: re.Match) -> str:
        path = Path(match.group(2))
        if not path.is_file():
            return match.group(0)  # left for pybullet, and robot-check, to report
        digest = file_digest(path)[:12]
        hull_path = cache_dir() / "robots" / "hulls" / f"{path.stem}-{digest}.obj"
        if not hull_path.exists():
            hull = trimesh.load(path, force="mesh").convex_hull
            write_text(hull_path, trimesh.exchange.obj.export_obj(hull))
        return f"{match.group(1)}{hull_path}{match.group(3)}"

    return _COLLISION.sub(lambda block: _STL.sub(hull_of, block.group(0)), urdf)


_COLLISION = re.compile(r"<collision\b.*?</collision>", re.DOTALL)
_STL = re.compile(r"""(filename\s*=\s*["'])([^"']+\.[sS][tT][lL])(["'])""")
_FILENAME = re.compile(r"""(filename\s*=\s*["'])([^"']+)(["'])""")
