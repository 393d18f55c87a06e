"""One grasp demonstration as arrays at the control rate, read from the replay artifact."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

OBS_KEYS = ("joint_positions", "joint_velocities", "ee_pose", "object_pose", "gripper_closed",
            "n_contacts")


@dataclass
class Episode:
    name: str
    actions: np.ndarray  #: (T, 8): 7 arm joint targets + gripper command (0 open, 1 closed)
    rewards: np.ndarray  #: (T,): 1 where the grasp conditions hold
    dones: np.ndarray  #: (T,): 1 on the last step
    states: np.ndarray  #: (T, J + 7): joint positions and object pose
    obs: dict[str, np.ndarray]
    attrs: dict = field(default_factory=dict)  #: genome, fitness, descriptor, robustness, …

    def __len__(self) -> int:
        return len(self.actions)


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


def read_replay(path: Path, clean_only: bool = False) -> Iterator[Episode]:
    """Episodes of ``replay/grasps.h5`` in archive order (optionally only clean grasps)."""
    with h5py.File(path, "r") as h5:
        for name in sorted(h5):
            group = h5[name]
            if clean_only and not bool(group.attrs["clean"]):
                continue
            data = {key: np.asarray(group[key]) for key in group}
            closed = data["gripper_closed"].reshape(-1, 1)
            steps = len(closed)
            dones = np.zeros(steps)
            dones[-1] = 1.0
            result = json.loads(group.attrs["result"])
            yield Episode(
                name=name,
                actions=np.hstack([data["arm_targets"], closed]).astype(np.float32),
                rewards=data["grasp_ok"].astype(np.float32), dones=dones.astype(np.float32),
                states=np.hstack([data["joint_positions"], data["object_pose"]]),
                obs={key: data[key] for key in data
                     if key in OBS_KEYS or key.startswith("image_")},
                attrs={"cell": int(group.attrs["cell"]),
                       "genome": np.asarray(group.attrs["genome"]),
                       "fitness": float(group.attrs["fitness"]),
                       "descriptor": np.asarray(group.attrs["descriptor"]),
                       "robustness": float(group.attrs["robustness"]),
                       "clean": bool(group.attrs["clean"]),
                       "primitive": int(result["primitive"]),
                       "object_shift_at_touch": result["object_shift_at_touch"],
                       "object_tilt_at_touch": result["object_tilt_at_touch"]})
