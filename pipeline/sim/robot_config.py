"""Robot configurations (``configs/robots/<name>.yaml``) as typed, validated objects."""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.sim.hands import FAMILIES, HandFamily
from pipeline.sim.robot_schema import check_robot, read_robot_yaml
from pipeline.util.errors import UserError
from pipeline.util.paths import CONFIG_DIR

SIM_STEPS_PER_CONTROL = 10  #: (ref) one control step = 10 pybullet steps at 240 Hz
SIM_HZ = 240.0
WAYPOINT_GENES = 18  #: three waypoints × (position, Euler angles); a family may add genes


@dataclass(frozen=True)
class Workspace:
    low: np.ndarray
    high: np.ndarray

    def denormalise(self, unit: np.ndarray) -> np.ndarray:
        """Map genes in [-1, 1] to positions in the box."""
        return self.low + (np.asarray(unit) + 1.0) * 0.5 * (self.high - self.low)


@dataclass(frozen=True)
class GraspBlock:
    """The ``grasp:`` block: a parallel gripper's pinch, in the IK link's frame."""

    centre: tuple[float, float, float]
    approach_axis: tuple[float, float, float]
    closing_axis: tuple[float, float, float]
    max_opening: float  #: m between the open fingers at the centre
    min_opening: float = 0.0  #: m: the closed fingers' gap
    max_payload: float | None = None  #: kg the grip holds (measured); None: unknown
    fixed_jaw: bool = False  #: one jaw closes onto a fixed one (``centre`` on its face)
    #: (depth along the approach axis from ``centre``, m; the closed fingers' gap there, m),
    #: as robot-check measures it, for fingers that do not close parallel; None: parallel
    closed_gaps: tuple[tuple[float, float], ...] | None = None


@dataclass(frozen=True)
class LeRobotBlock:
    """The ``lerobot:`` block: the dataset layout LeRobot's own recorder writes for this robot
    (``pipeline.formats.robot_layout``): ``observation.state`` and ``action`` named per joint,
    in the real robot's units, at its frame rate."""

    robot_type: str  #: ``meta/info.json``'s ``robot_type`` (lerobot's robot name)
    fps: int  #: frames per second; episodes are resampled from the control rate
    arm_features: tuple[str, ...]  #: one name per arm joint, in ``arm_joints``' order
    gripper_feature: str
    arm_unit: str = "degrees"  #: ``degrees`` or ``radians``
    #: ``percent``: the gripper joint's open target is 100, its closed target 0 (clipped, as
    #: lerobot's motor bus does); ``raw``: the joint's own value (rad or m)
    gripper_scale: str = "percent"
    gripper_joint: int | None = None  #: the hand joint read; None: the hand's first


@dataclass(frozen=True)
class RobotConfig:
    """Everything that makes a robot domain; see ``configs/robots/*.yaml`` for each value."""

    name: str
    kind: str  #: the hand family (``pipeline.sim.hands.FAMILIES``)
    model: str
    base_position: tuple[float, float, float]
    base_orientation: tuple[float, float, float, float]
    arm_joints: tuple[int, ...]
    initial_arm_positions: tuple[float, ...]
    arm_forces: tuple[float, ...]
    arm_max_velocity: float
    ik_rest_pose: tuple[float, ...]
    #: The arm links the hand must never touch (self-collision): the base and every arm link
    #: but the last two, which touch the hand by construction, unless the YAML says.
    upper_arm_links: tuple[int, ...]
    #: The hand keys, typed by the family (``describe``): ``ParallelGripperSpec``,
    #: ``SynergyHandSpec``; read only by the family's own code.
    hand: Any
    finger_force: float
    finger_max_velocity: float
    finger_lateral_friction: float
    disabled_collision_pairs: tuple
    episode_sim_steps: int
    hold_control_steps: int
    workspace: Workspace
    energy_bounds: tuple[float, float]
    object_position: tuple[float, float]
    table_top_z: float
    approach_axis: tuple[float, float, float] | None = None  #: the object prior's, IK link frame
    grasp_centre: tuple[float, float, float] | None = None
    prior: dict[str, Any] = field(default_factory=dict)  #: the object prior's layout overrides
    grasp: GraspBlock | None = None
    fast_protocol: dict[str, Any] = field(default_factory=dict)  #: the fast protocol's overrides
    lerobot: LeRobotBlock | None = None  #: LeRobot's own dataset layout for this robot
    #: plan step at which ``--closing waypoint`` closes an untouched hand; None: waypoint 2's
    waypoint_close_step: int | None = None
    #: Camera placement overrides (``pipeline.sim.cameras.CameraPlacement`` field names)
    cameras: dict[str, float] = field(default_factory=dict)
    #: Evaluations a search runs when --budget is not given; None: ``GenerateConfig.budget``.
    #: Sized per robot because an evaluation's cost is the robot's (its model, its episode).
    default_budget: int | None = None
    #: The robot YAML's folder: a relative ``model`` path may name a file beside it.
    folder: Path | None = None
    #: The YAML as read, recorded with exported datasets (``env_args``); the library reads the
    #: typed fields above, never this.
    raw: dict = field(repr=False, default_factory=dict)

    @property
    def control_steps(self) -> int:
        return self.episode_sim_steps // SIM_STEPS_PER_CONTROL

    @property
    def family(self) -> HandFamily:
        """The hand family: how the model is loaded and the hand driven."""
        return FAMILIES[self.kind]

    @property
    def genome_size(self) -> int:
        return WAYPOINT_GENES + self.family.primitive_genes


def available_robots() -> list[str]:
    """The robot names of ``configs/robots/``."""
    return sorted(p.stem for p in (CONFIG_DIR / "robots").glob("*.yaml"))


def robot_config_path(name: str) -> Path:
    """``configs/robots/<name>.yaml`` for a known robot name, or an explicit ``.yaml`` path.

    Raises:
        UserError: an unknown name (with close matches), or a YAML path that is not a file.
    """
    if name.endswith((".yaml", ".yml")):
        path = Path(name)
        if not path.is_file():
            raise UserError(f"robot file {name} does not exist")
        return path
    names = available_robots()
    if name not in names:
        close = difflib.get_close_matches(name, names, n=2)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise UserError(f"unknown robot '{name}' (known: {', '.join(names)}, or a path to a "
                        f"robot .yaml){hint}")
    return CONFIG_DIR / "robots" / f"{name}.yaml"


def robot_name(name: str) -> str:
    """The robot's short name for folder names: ``kuka_wsg50``, or a YAML file's stem."""
    return Path(name).stem if name.endswith((".yaml", ".yml")) else name


def load_robot_config(name: str) -> RobotConfig:
    """Load ``configs/robots/<name>.yaml`` (or the robot YAML file ``name``).

    Raises:
        UserError: unknown robot (with close matches), or a file that fails the schema check
            (``pipeline.sim.robot_schema``; what needs the model file is checked by
            ``pipeline.sim.robots.check_model``).
    """
    path = robot_config_path(name)
    raw = check_robot(read_robot_yaml(path), path)
    ws = raw["workspace"]
    return RobotConfig(
        name=raw["name"], kind=raw["kind"], model=raw["model"],
        base_position=tuple(raw["base_position"]), base_orientation=tuple(raw["base_orientation"]),
        arm_joints=tuple(raw["arm_joints"]),
        initial_arm_positions=tuple(raw["initial_arm_positions"]),
        arm_forces=tuple(float(f) for f in raw["arm_forces"]),
        arm_max_velocity=float(raw["arm_max_velocity"]), ik_rest_pose=tuple(raw["ik_rest_pose"]),
        upper_arm_links=_upper_arm_links(raw), hand=FAMILIES[raw["kind"]].describe(raw),
        finger_force=float(raw["finger_force"]),
        finger_max_velocity=float(raw["finger_max_velocity"]),
        finger_lateral_friction=float(raw["finger_lateral_friction"]),
        disabled_collision_pairs=tuple(tuple(p) for p in raw["disabled_collision_pairs"]),
        episode_sim_steps=int(raw["episode_sim_steps"]),
        hold_control_steps=int(raw["hold_control_steps"]),
        workspace=Workspace(np.array(ws["low"], float), np.array(ws["high"], float)),
        energy_bounds=tuple(raw["energy_bounds"]), object_position=tuple(raw["object_position"]),
        table_top_z=float(raw["table_top_z"]), **_optional_blocks(raw),
        folder=path.resolve().parent, raw=raw,
    )


def _upper_arm_links(raw: dict) -> tuple[int, ...]:
    if "upper_arm_links" in raw:
        return tuple(int(link) for link in raw["upper_arm_links"])
    return (-1, *(int(j) for j in raw["arm_joints"][:-2]))  # a joint's child link has its index


def _optional_blocks(raw: dict) -> dict:
    """The typed fields of the optional keys (priors, fast protocol) of a checked YAML."""
    def vec3(values) -> tuple[float, float, float] | None:
        return None if values is None else tuple(float(x) for x in values)

    block = raw.get("grasp")
    grasp = None if not block else GraspBlock(
        vec3(block["centre"]), vec3(block["approach_axis"]), vec3(block["closing_axis"]),
        float(block["max_opening"]), float(block.get("min_opening", 0.0)),
        block.get("max_payload"), bool(block.get("fixed_jaw", False)),
        None if "closed_gaps" not in block else
        tuple((float(d), float(g)) for d, g in block["closed_gaps"]))
    return {"lerobot": _lerobot_block(raw.get("lerobot")),
            "approach_axis": vec3(raw.get("approach_axis")),
            "grasp_centre": vec3(raw.get("grasp_centre")), "prior": dict(raw.get("prior") or {}),
            "grasp": grasp, "fast_protocol": dict(raw.get("fast_protocol") or {}),
            "cameras": {k: float(v) for k, v in (raw.get("cameras") or {}).items()},
            "default_budget": None if "default_budget" not in raw else int(raw["default_budget"]),
            "waypoint_close_step": raw.get("waypoint_close_step")}


def _lerobot_block(block: dict | None) -> LeRobotBlock | None:
    if not block:
        return None
    joint = block.get("gripper_joint")
    return LeRobotBlock(str(block["robot_type"]), int(block["fps"]),
                        tuple(str(n) for n in block["arm_features"]),
                        str(block["gripper_feature"]), str(block.get("arm_unit", "degrees")),
                        str(block.get("gripper_scale", "percent")),
                        None if joint is None else int(joint))
