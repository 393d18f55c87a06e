"""PyTorch datasets of (observation, action) frames or sequences from an exported dataset.

``LeRobotFrames`` reads the LeRobot dataset through ``LeRobotDataset``; ``RobomimicFrames``
reads the HDF5 file. Both honour the train/valid split written at export.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from pipeline.formats.lerobot import SPLITS

OBSERVATION_KEYS = ("observation.state", "observation.ee_pose",
                    "observation.environment_state")
HDF5_OBS_KEYS = ("joint_positions", "ee_pose", "object_pose", "object_size")


def _windows(lengths: list[int], seq_len: int) -> list[tuple[int, int]]:
    """(episode, start) of every full window of ``seq_len`` frames."""
    return [(e, s) for e, n in enumerate(lengths) for s in range(0, n - seq_len + 1)]


class RobomimicFrames(Dataset):
    """Frames (``seq_len=1``) or sequences of one split of a robomimic-layout HDF5 file.

    Items are ``{"observation": (seq_len, D) float32, "action": (seq_len, A + 1) float32}``
    (A arm joint targets, then the gripper command); the observation concatenates joint
    positions, end-effector pose, object pose and object size. Actions are the file's,
    normalised to [-1, 1]; ``raw_actions=True`` undoes the scaling (joint targets in rad,
    gripper 0/1), as in the LeRobot dataset.
    """

    def __init__(self, path: Path, split: str = "train", seq_len: int = 1,
                 raw_actions: bool = False) -> None:
        with h5py.File(path, "r") as h5:
            names = [n.decode() for n in h5[f"mask/{split}"]]
            self.observations = [np.hstack([h5[f"data/{n}/obs/{k}"][:] for k in HDF5_OBS_KEYS])
                                 .astype(np.float32) for n in names]
            scale, offset = ((h5["data"].attrs["action_scale"], h5["data"].attrs["action_offset"])
                             if raw_actions else (1.0, 0.0))
            self.actions = [(h5[f"data/{n}/actions"][:] * scale + offset).astype(np.float32)
                            for n in names]
        self.names, self.seq_len = names, seq_len
        self.index = _windows([len(a) for a in self.actions], seq_len)

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        episode, start = self.index[i]
        window = slice(start, start + self.seq_len)
        return {"observation": torch.from_numpy(self.observations[episode][window]),
                "action": torch.from_numpy(self.actions[episode][window])}


class LeRobotFrames(Dataset):
    """Frames or sequences of one split of an exported LeRobot dataset, via ``LeRobotDataset``."""

    def __init__(self, root: Path, repo_id: str, split: str = "train", seq_len: int = 1) -> None:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        episodes = json.loads((Path(root) / SPLITS).read_text())[split]
        self.dataset = LeRobotDataset(repo_id, root=root, episodes=episodes)
        frame_episode = np.asarray(self.dataset.hf_dataset["episode_index"])
        self.rows = [np.flatnonzero(frame_episode == e) for e in episodes]
        self.seq_len = seq_len
        self.index = _windows([len(r) for r in self.rows], seq_len)

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        episode, start = self.index[i]
        frames = [self.dataset[int(r)] for r in self.rows[episode][start:start + self.seq_len]]
        observation = torch.stack([torch.cat([f[k] for k in OBSERVATION_KEYS]) for f in frames])
        action = torch.stack([f["action"] for f in frames])
        return {"observation": observation.float(), "action": action.float()}
