"""The robot description's schema: every key, its type, its range, nested blocks included.

A robot YAML is checked here before anything is built from it, so that a misspelt key, a string
among the forces, a swapped workspace box or a NaN is one clear line naming the key, not a
traceback an hour into a search. What only the model file can tell (joint and link indices,
joint names) is checked against the loaded model in ``pipeline.sim.robot_check.check_model``.

The checks are small composable functions (``pipeline.sim.yaml_checks``) that append
``"path: what is wrong"`` to ``errors``; each hand family (``pipeline.sim.hands``) adds its own
keys; ``check_robot`` runs them and raises one ``UserError`` listing every problem.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from pipeline.sim.hands import FAMILIES
from pipeline.sim.yaml_checks import (
    INDEX,
    LINK,
    VEC3,
    boolean,
    either,
    mapping,
    nullable,
    number,
    table,
    text,
    vector,
)
from pipeline.util.errors import UserError

MAX_YAML_BYTES = 256 * 1024  #: a robot description is a page of text; more is not one
KINDS = tuple(FAMILIES)

_PRIOR = mapping({}, {
    "far": number(ge=0), "depth": number(ge=0), "lift": number(ge=0), "noise": number(ge=0),
    "max_down": number(), "early_lift": boolean, "drop": number(ge=0),
    "extra_lift": number(ge=0), "roll_spread": nullable(number(ge=0)),
    "table_clearance": nullable(number()), "raise_to_clear": number(ge=0),
    "raise_below": number(ge=0), "low_table_clearance": nullable(number()),
    "clear_points": vector(item=VEC3, min_length=0), "pinch_centre": nullable(VEC3),
    "pinch_primitive": number(integer=True, ge=0), "pinch_share": number(ge=0)})
_GRASP = mapping({"centre": VEC3, "approach_axis": VEC3, "closing_axis": VEC3,
                  "max_opening": number(gt=0)},
                 {"min_opening": number(ge=0), "max_payload": number(gt=0),
                  "fixed_jaw": boolean,
                  "closed_gaps": vector(item=vector(2, number()), min_length=2)})
#: The ``lerobot:`` block: the dataset layout LeRobot records for this robot (what its
#: ``lerobot-record`` writes), so simulated demonstrations merge with real recordings.
LEROBOT_UNITS, GRIPPER_SCALES = ("degrees", "radians"), ("percent", "raw")
_LEROBOT = mapping({"robot_type": text(), "fps": number(integer=True, gt=0),
                    "arm_features": vector(item=text()), "gripper_feature": text()},
                   {"arm_unit": text(LEROBOT_UNITS), "gripper_scale": text(GRIPPER_SCALES),
                    "gripper_joint": INDEX})
#: The ``cameras:`` block: where the demonstration cameras sit (``pipeline.sim.cameras``),
#: scaled to the robot (an SO-101's workspace is a fifth of a Kuka's).
_CAMERAS = mapping({}, {"front_distance": number(gt=0), "front_yaw": number(),
                        "front_pitch": number(), "wrist_back": number(), "wrist_side": number(),
                        "wrist_ahead": number(gt=0)})
_SCALAR = either(number(), text(), boolean, what="a number, a string or true/false")

COMMON = {
    "name": text(), "kind": text(KINDS), "model": text(),
    "base_position": VEC3, "base_orientation": vector(4),
    "arm_joints": vector(item=INDEX), "initial_arm_positions": vector(),
    "arm_forces": vector(item=number(gt=0)), "arm_max_velocity": number(gt=0),
    "ik_rest_pose": vector(), "finger_force": number(gt=0),
    "finger_max_velocity": number(gt=0), "finger_lateral_friction": number(ge=0),
    "disabled_collision_pairs": vector(item=vector(2, LINK), min_length=0),
    "episode_sim_steps": number(integer=True, gt=0),
    "hold_control_steps": number(integer=True, ge=0),
    "workspace": mapping({"low": VEC3, "high": VEC3}),
    "energy_bounds": vector(2), "object_position": vector(2), "table_top_z": number()}
OPTIONAL = {"approach_axis": VEC3, "grasp_centre": VEC3, "prior": _PRIOR, "grasp": _GRASP,
            "lerobot": _LEROBOT, "cameras": _CAMERAS,
            "default_budget": number(integer=True, gt=0),
            "waypoint_close_step": number(integer=True, gt=0),
            "fast_protocol": table(text(), _SCALAR, min_length=0),
            "upper_arm_links": vector(item=LINK, min_length=0)}
#: What each hand family adds (its fingers, contacts and model parts): the family's schema.
BY_KIND = {kind: family.schema() for kind, family in FAMILIES.items()}


def _refuse_aliases(data: bytes) -> None:
    """A few lines of ``*alias`` can expand into gigabytes (a "YAML bomb"), and a robot
    description has no use for anchors: refused from the event stream, before anything is
    built.

    Raises:
        yaml.YAMLError: the document uses an alias (or does not parse).
    """
    for event in yaml.parse(data, Loader=yaml.SafeLoader):
        if isinstance(event, yaml.AliasEvent):
            raise yaml.YAMLError(f"YAML aliases (*name) are not allowed in a robot description "
                                 f"(line {event.start_mark.line + 1})")


def read_robot_yaml(path: Path) -> Any:
    """Parse a robot YAML (size-capped, no aliases).

    Raises:
        UserError: too large, unreadable or not valid YAML.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise UserError(f"cannot read robot file {path} ({exc.strerror})") from None
    if len(data) > MAX_YAML_BYTES:
        raise UserError(f"{path} is {len(data):,} bytes; a robot description is at most "
                        f"{MAX_YAML_BYTES:,}")
    try:
        _refuse_aliases(data)
        return yaml.safe_load(data)
    except yaml.YAMLError as exc:
        raise UserError(f"{path} is not valid YAML ({str(exc).splitlines()[0]})") from None


def check_robot(raw: Any, path: Path) -> dict:
    """``raw`` if it is a complete, consistent robot description.

    Raises:
        UserError: one line listing every problem, each as ``key: what is wrong``.
    """
    if not isinstance(raw, dict):
        raise UserError(f"{path} is not a robot description (a YAML mapping)")
    errors: list[str] = []
    kind = raw.get("kind")
    required, optional = BY_KIND.get(kind, ({}, {})) if isinstance(kind, str) else ({}, {})
    mapping({**COMMON, **required}, {**OPTIONAL, **optional})(raw, "", errors)
    if not errors:
        _consistency(raw, errors)
    if errors:
        shown = "; ".join(errors[:6]) + (f"; and {len(errors) - 6} more" if len(errors) > 6
                                         else "")
        raise UserError(f"{path} is not a robot description: {shown}")
    return raw


def _consistency(raw: dict, errors: list[str]) -> None:
    """What no single key can say: lengths that must agree, boxes that must not be empty."""
    n = len(raw["arm_joints"])
    if len(set(raw["arm_joints"])) != n:
        errors.append("arm_joints: a joint is listed twice")
    for key in ("initial_arm_positions", "arm_forces", "ik_rest_pose"):
        if len(raw[key]) != n:
            errors.append(f"{key}: must have one entry per arm joint ({n}), got "
                          f"{len(raw[key])}")
    low, high = raw["workspace"]["low"], raw["workspace"]["high"]
    for axis, lo, hi in zip("xyz", low, high, strict=True):
        if not lo < hi:
            errors.append(f"workspace: low.{axis} ({lo}) must be below high.{axis} ({hi})")
    if "lerobot" in raw:
        _lerobot_consistency(raw["lerobot"], n, errors)
    if not raw["energy_bounds"][0] < raw["energy_bounds"][1]:
        errors.append("energy_bounds: the first must be below the second")
    if not any(raw["base_orientation"]):
        errors.append("base_orientation: a quaternion cannot be all zeros")
    from pipeline.sim.robot_config import SIM_STEPS_PER_CONTROL

    control_steps = raw["episode_sim_steps"] // SIM_STEPS_PER_CONTROL
    if control_steps < 3:  # three waypoints, each reached at its own control step
        errors.append(f"episode_sim_steps: must be at least {3 * SIM_STEPS_PER_CONTROL} (three "
                      f"waypoints of {SIM_STEPS_PER_CONTROL}-step control steps), got "
                      f"{raw['episode_sim_steps']}")
    elif raw["hold_control_steps"] >= control_steps:
        errors.append(f"hold_control_steps: must be below the episode's {control_steps} control "
                      f"steps, got {raw['hold_control_steps']}")
    elif raw.get("waypoint_close_step", 0) >= control_steps:
        errors.append(f"waypoint_close_step: must be below the episode's {control_steps} control "
                      f"steps, got {raw['waypoint_close_step']}")
    FAMILIES[raw["kind"]].consistency(raw, errors)


def _lerobot_consistency(block: dict, arm_joints: int, errors: list[str]) -> None:
    """One feature name per arm joint, every name once (the gripper's included)."""
    names = [*block["arm_features"], block["gripper_feature"]]
    if len(block["arm_features"]) != arm_joints:
        errors.append(f"lerobot.arm_features: must have one name per arm joint ({arm_joints}), "
                      f"got {len(block['arm_features'])}")
    if len(set(names)) != len(names):
        errors.append("lerobot: a feature name is used twice (arm_features, gripper_feature)")
