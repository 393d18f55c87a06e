"""The robot description's schema: every key, its type, its range, nested blocks included.

A robot YAML is checked here before anything is built from it, so that a misspelt key, a string
among the forces, a swapped workspace box or a NaN is one clear line naming the key, not a
traceback an hour into a search. What only the model file can tell (joint and link indices,
joint names) is checked against the loaded model in ``pipeline.sim.robots.check_model``.

The checks are small composable functions ``check(value, path, errors)`` that append
``"path: what is wrong"`` to ``errors``; ``check_robot`` runs them and raises one
``UserError`` listing every problem.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml

from pipeline.util.errors import UserError

Check = Callable[[Any, str, list], None]
MAX_YAML_BYTES = 256 * 1024  #: a robot description is a page of text; more is not one
KINDS = ("wsg50", "allegro")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def number(*, gt: float | None = None, ge: float | None = None,
           integer: bool = False) -> Check:
    """A finite number (an integer if ``integer``), above ``gt`` / at least ``ge``."""
    def check(value, path, errors):
        if integer and not (isinstance(value, int) and not isinstance(value, bool)):
            errors.append(f"{path}: must be an integer, got {value!r}")
        elif not _is_number(value) or not math.isfinite(value):
            errors.append(f"{path}: must be a finite number, got {value!r}")
        elif gt is not None and not value > gt:
            errors.append(f"{path}: must be > {gt}, got {value}")
        elif ge is not None and not value >= ge:
            errors.append(f"{path}: must be ≥ {ge}, got {value}")
    return check


def vector(length: int | None = None, item: Check | None = None, min_length: int = 1) -> Check:
    """A list of ``length`` items (at least ``min_length``), each passing ``item`` (a number
    by default)."""
    item = item or number()

    def check(value, path, errors):
        if not isinstance(value, list):
            errors.append(f"{path}: must be a list, got {value!r}")
            return
        if length is not None and len(value) != length:
            errors.append(f"{path}: must have {length} entries, got {len(value)}")
        elif len(value) < min_length:
            errors.append(f"{path}: must have at least {min_length} entries, got {len(value)}")
        for i, entry in enumerate(value):
            item(entry, f"{path}[{i}]", errors)
    return check


def text(choices: tuple[str, ...] | None = None) -> Check:
    def check(value, path, errors):
        if not isinstance(value, str) or not value:
            errors.append(f"{path}: must be a non-empty string, got {value!r}")
        elif choices is not None and value not in choices:
            errors.append(f"{path}: must be one of {', '.join(choices)}, got {value!r}")
    return check


def boolean(value, path, errors) -> None:
    if not isinstance(value, bool):
        errors.append(f"{path}: must be true or false, got {value!r}")


def nullable(inner: Check) -> Check:
    def check(value, path, errors):
        if value is not None:
            inner(value, path, errors)
    return check


def either(*options: Check, what: str) -> Check:
    """The first of ``options`` that accepts the value; otherwise ``what`` it must be."""
    def check(value, path, errors):
        for option in options:
            trial: list = []
            option(value, path, trial)
            if not trial:
                return
        errors.append(f"{path}: must be {what}, got {value!r}")
    return check


def table(key: Check, value: Check, min_length: int = 1) -> Check:
    """A mapping of free keys (finger joints, joint names) to values."""
    def check(data, path, errors):
        if not isinstance(data, dict) or len(data) < min_length:
            errors.append(f"{path}: must be a mapping with at least {min_length} entries, got "
                          f"{data!r}")
            return
        for k, v in data.items():
            key(k, f"{path} key", errors)
            value(v, f"{path}.{k}", errors)
    return check


def mapping(required: Mapping[str, Check], optional: Mapping[str, Check] | None = None) -> Check:
    """A block with known keys: each required one present, unknown ones refused (with the
    nearest known name)."""
    optional = optional or {}
    known = {**required, **optional}

    def check(data, path, errors):
        where = f"{path}: " if path else ""
        if not isinstance(data, dict):
            errors.append(f"{where}must be a mapping, got {data!r}")
            return
        missing = [k for k in required if k not in data]
        if missing:
            errors.append(f"{where}missing {', '.join(missing)}")
        for k, v in data.items():
            sub = f"{path}.{k}" if path else str(k)
            if k not in known:
                close = difflib.get_close_matches(str(k), list(known), n=1)
                errors.append(f"{sub}: unknown key" + (f" (did you mean {close[0]}?)"
                                                       if close else ""))
            else:
                known[k](v, sub, errors)
    return check


_INDEX = number(integer=True, ge=0)
_LINK = number(integer=True, ge=-1)  #: -1 is the base
_VEC3 = vector(3)
_PRIOR = mapping({}, {
    "far": number(ge=0), "depth": number(ge=0), "lift": number(ge=0), "noise": number(ge=0),
    "max_down": number(), "early_lift": boolean, "drop": number(ge=0),
    "extra_lift": number(ge=0), "roll_spread": nullable(number(ge=0)),
    "table_clearance": nullable(number()), "clear_points": vector(item=_VEC3, min_length=0)})
_GRASP = mapping({"centre": _VEC3, "approach_axis": _VEC3, "closing_axis": _VEC3,
                  "max_opening": number(gt=0)},
                 {"min_opening": number(ge=0), "max_payload": number(gt=0)})
_SCALAR = either(number(), text(), boolean, what="a number, a string or true/false")

COMMON = {
    "name": text(), "kind": text(KINDS), "model": text(),
    "base_position": _VEC3, "base_orientation": vector(4),
    "arm_joints": vector(item=_INDEX), "initial_arm_positions": vector(),
    "arm_forces": vector(item=number(gt=0)), "arm_max_velocity": number(gt=0),
    "ik_rest_pose": vector(), "finger_force": number(gt=0),
    "finger_max_velocity": number(gt=0), "finger_lateral_friction": number(ge=0),
    "disabled_collision_pairs": vector(item=vector(2, _LINK), min_length=0),
    "episode_sim_steps": number(integer=True, gt=0),
    "hold_control_steps": number(integer=True, ge=0),
    "workspace": mapping({"low": _VEC3, "high": _VEC3}),
    "energy_bounds": vector(2), "object_position": vector(2), "table_top_z": number()}
OPTIONAL = {"approach_axis": _VEC3, "grasp_centre": _VEC3, "prior": _PRIOR, "grasp": _GRASP,
            "fast_protocol": table(text(), _SCALAR, min_length=0)}
#: What each hand family adds: its fingers, contacts and model parts.
BY_KIND = {
    "wsg50": ({"fingers": table(_INDEX, vector(2)), "contact_links": vector(item=_INDEX)},
              {"ik_link": _INDEX}),
    "allegro": ({"fingers": table(text(), vector(item=text())),
                 "contact_links": text(("hand",)), "hand_model": text(),
                 "hand_mount_offset": number(), "ee_offset": number(),
                 "hand_fixed": table(text(), number(), min_length=0),
                 "primitives": vector(item=vector(item=text()))},
                {"finger_limit_margin": number(ge=0)}),
}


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
    if raw["kind"] == "allegro":
        for i, primitive in enumerate(raw["primitives"]):
            for finger in primitive:
                if finger not in raw["fingers"]:
                    errors.append(f"primitives[{i}]: unknown finger {finger!r} (fingers: "
                                  f"{', '.join(raw['fingers'])})")
