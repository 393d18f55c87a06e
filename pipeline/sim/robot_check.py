"""What a robot description says, checked against its model file, and what it is made of.

``check_model`` loads the model once, before any stage runs, and refuses joint or link indices
and joint names the model does not have (otherwise a worker would fail an hour into a search).
``robot_sha256`` hashes the description's content and every file it names (model files and
their meshes), so that an edited YAML or model is a change to every stage that used it, not a
file path that stayed the same. The ``lerobot:`` block says how export lays out the dataset and
nothing else: the stages that simulate hash the description without it (``robot_identity``), so
adding or editing it re-exports a dataset without running its search again.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import yaml

from pipeline.sim.bullet import pb
from pipeline.sim.hands.family import (
    JointInfo,
    file_digest,
    link_errors,
    mesh_path,
    model_source,
    movable_joint_errors,
    share_or_none,
)
from pipeline.sim.robot_config import RobotConfig, load_robot_config, robot_config_path
from pipeline.util.errors import UserError

MODEL_SUFFIXES = (".sdf", ".urdf")  #: what pybullet loads a robot from
_REFERENCE = re.compile(r"<uri>\s*([^<\s]+)\s*</uri>|filename\s*=\s*[\"']([^\"']+)[\"']")


def model_files(cfg: RobotConfig) -> list[Path]:
    """The model files the description names: the arm's (``model``, found as
    ``hands.family.model_source`` says), and a hand's kept apart (``hand_model``, in
    example-robot-data) where there is one.

    Raises:
        UserError: one is missing, or the model is not a file pybullet loads (SDF, URDF).
    """
    model = model_source(cfg)
    files = [model, *cfg.family.hand_files(cfg)]
    for path in files:
        if not path.is_file():
            raise UserError(f"robot {cfg.name}: model file {path} does not exist")
    if model.suffix.lower() not in MODEL_SUFFIXES:
        raise UserError(f"robot {cfg.name}: model must be a {' or '.join(MODEL_SUFFIXES)} "
                        f"file, got {cfg.model}")
    return files


def _referenced(model: Path) -> list[Path]:
    """Files a URDF/SDF names (meshes), resolved as the hand families resolve them."""
    out = []
    for groups in _REFERENCE.findall(model.read_text(errors="replace")):
        name = next(g for g in groups if g)
        found = mesh_path(name, model, share_or_none())
        out.append(Path(found) if found else model.parent / name.lstrip("/"))
    return sorted(set(out))


def robot_sha256(name: str, *, layout: bool = True) -> str:
    """sha256 of the robot description ``name``: its YAML's bytes, and those of every model
    file and mesh it names (by their names inside the description, not where they sit);
    without ``layout``, the YAML's bytes without its ``lerobot:`` block (``_without_layout``).

    Raises:
        UserError: the robot is unknown, invalid, or names a model file that is missing.
    """
    cfg = load_robot_config(name)
    data = robot_config_path(name).read_bytes()
    h = hashlib.sha256(data if layout or cfg.lerobot is None else _without_layout(data))
    for model in model_files(cfg):
        h.update(f"\0{model.name}:{file_digest(model)}".encode())
        for path in _referenced(model):
            shown = (path.relative_to(model.parent) if path.is_relative_to(model.parent)
                     else path.name)
            h.update(f"\0{shown}:{file_digest(path)}".encode())
    return h.hexdigest()


def _without_layout(data: bytes) -> bytes:
    """The YAML without its top-level ``lerobot:`` block (the key's line, the comment lines
    right above it, the indented and blank lines below it): the bytes of the description
    before the block was added, so its hash is unchanged. ``data`` itself where the cut text
    does not read back as the same description less the block."""
    lines = data.decode("utf-8", errors="surrogateescape").splitlines(keepends=True)
    start = next((i for i, line in enumerate(lines) if re.match(r"lerobot\s*:", line)), None)
    if start is None:
        return data
    end = start + 1
    while end < len(lines) and (lines[end][:1] in (" ", "\t") or not lines[end].strip()):
        end += 1
    while start > 0 and lines[start - 1].startswith("#"):
        start -= 1
    cut = "".join(lines[:start] + lines[end:]).encode("utf-8", errors="surrogateescape")
    full = yaml.safe_load(data)
    try:
        same = yaml.safe_load(cut) == {k: v for k, v in full.items() if k != "lerobot"}
    except yaml.YAMLError:
        same = False
    return cut if same else data


def robot_identity(name: str, *, layout: bool = False) -> dict:
    """What a stage's settings record of its robot: the content hash (an input, so a changed
    robot reruns the stage rather than being refused as another config); with ``layout``
    (export) the ``lerobot:`` block counts, otherwise not."""
    return {"robot_sha256": robot_sha256(name, layout=layout)}


def check_model(name: str) -> RobotConfig:
    """Load robot ``name`` once and check what its description says against the model.

    Raises:
        UserError: the model cannot be loaded, or an index or name is not in it (every problem
            in one line).
    """
    from pipeline.sim.robots import joint_table

    cfg = load_robot_config(name)
    model_files(cfg)
    client = pb.connect(pb.DIRECT)
    try:
        try:
            body = cfg.family.load_body(cfg, client)
        except pb.error as exc:
            raise UserError(f"robot {cfg.name}: pybullet cannot load its model "
                            f"{cfg.model} ({exc})") from None
        joints = joint_table(body, client)
    finally:
        pb.disconnect(client)
    errors = _index_errors(cfg, joints)
    errors = errors or _layout_errors(cfg, joints)
    if errors:
        raise UserError(f"robot {cfg.name} does not match its model {cfg.model}: "
                        + "; ".join(errors))
    return cfg


def _index_errors(cfg: RobotConfig, joints: list[JointInfo]) -> list[str]:
    """Indices and names of the description that the model's ``joints`` do not have: the
    arm's here, the hand's by its family."""
    pairs = [link for pair in cfg.disabled_collision_pairs for link in pair]
    return (movable_joint_errors("arm_joints", cfg.arm_joints, joints)
            + link_errors("disabled_collision_pairs", pairs, joints, lowest=-1)
            + link_errors("upper_arm_links", cfg.upper_arm_links, joints, lowest=-1)
            + cfg.family.model_errors(cfg, joints))


def _layout_errors(cfg: RobotConfig, joints: list[JointInfo]) -> list[str]:
    """The ``lerobot:`` block's gripper joint must be one of the hand's."""
    joint = None if cfg.lerobot is None else cfg.lerobot.gripper_joint
    hand = cfg.family.parts(cfg, joints).joints if joint is not None else []
    if joint is None or joint in hand:
        return []
    return [f"lerobot.gripper_joint: joint {joint} is not one of the hand's "
            f"({', '.join(str(j) for j in hand)})"]
