"""One grasp demonstration as arrays at the control rate, read from the replay artifact.

Alignment (what LeRobot and robomimic expect): frame ``t`` holds the observation *before*
action ``t`` (``obs``), the action, the reward and done flag that action earned, and the
observation after it (``next_obs``). Frame 0 is the initial state of the freshly reset scene.

The replay artifact records one row per control step *after* its action. When it holds no
row for the initial state (``control_step[0] >= 0``), the initial observation is read from a
freshly reset world (:func:`initial_observation`): every replay starts from the same
deterministic reset. When it does hold one (a first row with ``control_step == -1``), that row
is used.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

OBS_KEYS = ("joint_positions", "joint_velocities", "ee_pose", "object_pose", "object_size",
            "gripper_closed", "n_contacts")
SPLITS = ("train", "valid")
#: every split a dataset may hold, in episode order: ``heldout`` is a merged dataset's objects
#: kept out of training (``pipeline.formats.merge``)
HELDOUT = "heldout"
PARTS = (*SPLITS, HELDOUT)


@dataclass
class Episode:
    name: str
    actions: np.ndarray  #: (T, A + 1): A arm joint targets + gripper command (0 open, 1 closed)
    rewards: np.ndarray  #: (T,): 1 where the grasp conditions hold after action t
    dones: np.ndarray  #: (T,): 1 on the last step
    states: np.ndarray  #: (T, J + 7): joint positions and object pose before action t
    obs: dict[str, np.ndarray]  #: key → (T, D ≥ 1) (images (T, H, W, 3)) before action t
    next_obs: dict[str, np.ndarray]  #: the same keys after action t
    attrs: dict = field(default_factory=dict)  #: genome, fitness, descriptor, robustness, …
    split: str = "train"  #: "train" or "valid"

    def __len__(self) -> int:
        return len(self.actions)


def split(names: list[str], valid_fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """Deterministic train/valid split of names (seeded permutation), each part sorted."""
    if not 0.0 <= valid_fraction < 1.0:
        raise ValueError(f"valid_fraction must be in [0, 1), got {valid_fraction}")
    order = np.random.default_rng(seed).permutation(len(names))
    n_valid = math.ceil(valid_fraction * len(names)) if len(names) > 1 else 0
    valid = sorted(names[i] for i in order[:n_valid])
    train = sorted(names[i] for i in order[n_valid:])
    return train, valid


def replay_cameras(path: Path) -> tuple[list[str], int | None]:
    """Cameras recorded in ``replay/grasps.h5`` and their image size."""
    with h5py.File(path, "r") as h5:
        names = [n for n in str(h5.attrs.get("cameras", "")).split(",") if n]
        size = None
        for group in h5.values():
            if names:
                size = int(group[f"image_{names[0]}"].shape[1])
            break
    return names, size


def initial_observation(world, cameras: list[str] = (), image_size: int | None = None
                        ) -> dict[str, np.ndarray]:
    """The observation of a freshly reset ``world``: the state every replay starts from.

    Same keys and conventions as the replay's recorded rows (``ee_pose`` is the IK link's
    world pose, the object pose is its base, i.e. centre-of-mass, frame).
    """
    from pipeline.sim.bullet import pb
    from pipeline.sim.cameras import render

    world.reset()
    c, robot = world.client, world.robot
    states = pb.getJointStates(robot.body, robot.movable_joints, physicsClientId=c)
    ee = pb.getLinkState(robot.body, robot.ik_link, computeForwardKinematics=True,
                         physicsClientId=c)
    opos, oquat = pb.getBasePositionAndOrientation(world.object, physicsClientId=c)
    row = {"joint_positions": [s[0] for s in states], "joint_velocities": [s[1] for s in states],
           "ee_pose": [*ee[4], *ee[5]], "object_pose": [*opos, *oquat],
           "object_size": world.asset.extents, "gripper_closed": 0.0, "n_contacts": 0.0}
    row = {key: np.asarray(value, dtype=float) for key, value in row.items()}
    for name in cameras:
        row[f"image_{name}"] = render(world, name, image_size)
    return row


def _columns(values: np.ndarray) -> np.ndarray:
    return values.reshape(len(values), -1) if values.ndim == 1 else values


def _aligned(data: dict[str, np.ndarray], initial: dict | None) -> tuple[dict, dict, dict]:
    """(rows of the T actions, obs before each action, obs after each action)."""
    if "object_size" not in data and initial is not None:  # recorded before it was; constant
        steps = len(data["control_step"])
        data = {**data, "object_size": np.tile(initial["object_size"], (steps, 1))}
    keys = [k for k in data if k in OBS_KEYS or k.startswith("image_")]
    if data["control_step"][0] < 0:  # the artifact recorded the initial state itself
        rows = {key: values[1:] for key, values in data.items()}
        first = {key: data[key][0] for key in keys}
    else:
        if initial is None:
            raise ValueError("the replay artifact has no initial-state row: pass initial="
                             "initial_observation(world, cameras, image_size)")
        rows, first = data, initial
    after = {key: _columns(rows[key]) for key in keys}
    before = {key: np.concatenate([_columns(np.asarray(first[key])[None]), after[key][:-1]])
              .astype(after[key].dtype) for key in keys}
    return rows, before, after


def _built(name: str, data: dict[str, np.ndarray], initial: dict | None, part: str,
           attrs: dict) -> Episode:
    rows, obs, next_obs = _aligned(data, initial)
    closed = rows["gripper_closed"].reshape(-1, 1)
    dones = np.zeros(len(closed), dtype=np.float32)
    dones[-1] = 1.0
    return Episode(
        name=name, split=part,
        actions=np.hstack([rows["arm_targets"], closed]).astype(np.float32),
        rewards=rows["grasp_ok"].astype(np.float32), dones=dones,
        states=np.hstack([obs["joint_positions"], obs["object_pose"]]),
        obs=obs, next_obs=next_obs, attrs=attrs)


def trajectory_episode(name: str, data: dict[str, np.ndarray], attrs: dict) -> Episode:
    """An episode from a recording that starts with its initial state (``control_step`` −1),
    such as ``GraspEnv.trajectory()`` of a policy's rollout."""
    return _built(name, data, None, "valid", attrs)


def _episode(name: str, group: h5py.Group, initial: dict | None, part: str) -> Episode:
    data = {key: np.asarray(group[key]) for key in group}
    result = json.loads(group.attrs["result"])
    return _built(
        name, data, initial, part,
        attrs={"cell": int(group.attrs["cell"]), "genome": np.asarray(group.attrs["genome"]),
               "fitness": float(group.attrs["fitness"]),
               "descriptor": np.asarray(group.attrs["descriptor"]),
               "robustness": float(group.attrs["robustness"]),
               "clean": bool(group.attrs["clean"]), "primitive": int(result["primitive"]),
               "object_shift_at_touch": result["object_shift_at_touch"],
               "object_tilt_at_touch": result["object_tilt_at_touch"],
               # Where the object started (dx, dy, dyaw from its resting pose) and the grasp a
               # pose-diverse demo was re-targeted from ("" for the search's own grasps).
               "pose": np.asarray(group.attrs.get("pose", np.zeros(3)), dtype=float),
               "retargeted_from": str(group.attrs.get("retargeted_from", ""))})


def grasp_order(path: Path, clean_only: bool = False, valid_fraction: float = 0.0,
                seed: int = 0) -> list[tuple[str, str]]:
    """(grasp name, split) in export order: the train grasps, then the valid ones."""
    with h5py.File(path, "r") as h5:
        names = [n for n in sorted(h5) if not clean_only or bool(h5[n].attrs["clean"])]
    train, valid = split(names, valid_fraction, seed)
    return [(n, "train") for n in train] + [(n, "valid") for n in valid]


def read_replay(path: Path, initial: dict | None = None, *, clean_only: bool = False,
                valid_fraction: float = 0.0, seed: int = 0) -> Iterator[Episode]:
    """Episodes of ``replay/grasps.h5``, train grasps first, then the valid ones (seeded split
    of ``valid_fraction``), each part in archive order; optionally only clean grasps.

    ``initial`` is :func:`initial_observation` of the scene, needed unless the artifact
    recorded the initial state.
    """
    order = grasp_order(path, clean_only, valid_fraction, seed)
    with h5py.File(path, "r") as h5:
        for name, part in order:
            yield _episode(name, h5[name], initial, part)


def split_ranges(parts: list[str]) -> dict[str, str]:
    """LeRobot's ``info.json`` splits (``"start:end"`` episode ranges) of contiguous parts."""
    ranges, start = {}, 0
    for part in PARTS:
        count = parts.count(part)
        if parts[start:start + count] != [part] * count:
            raise ValueError(f"the {part} episodes are not contiguous: {parts}")
        if count:
            ranges[part] = f"{start}:{start + count}"
        start += count
    return ranges
