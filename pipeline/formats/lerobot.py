"""LeRobot v3.0 datasets through lerobot's own API (create → add_frame → save_episode → finalize).

One episode per grasp at the control rate. Per-episode metadata that LeRobot has no field for
(genome, fitness, archive cell, robustness, descriptor, clean flag) goes to
``episodes_qd.parquet`` beside the dataset, keyed by ``episode_index``; the train/valid split to
``splits.json``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.formats.episodes import Episode
from pipeline.formats.hdf5 import split

os.environ.setdefault("HF_HUB_OFFLINE", "1")  # everything is local; never reach for the Hub

EPISODES_META = "episodes_qd.parquet"
SPLITS = "splits.json"


def features(joint_names: list[str], cameras: list[str] = (), image_size: int | None = None
             ) -> dict:
    images = {f"observation.images.{name}": {"dtype": "image",
                                              "shape": (image_size, image_size, 3),
                                              "names": ["height", "width", "channels"]}
              for name in cameras}
    return {**images,
        "observation.state": {"dtype": "float32", "shape": (len(joint_names),),
                              "names": joint_names},
        "observation.ee_pose": {"dtype": "float32", "shape": (7,),
                                "names": ["x", "y", "z", "qx", "qy", "qz", "qw"]},
        "observation.object_pose": {"dtype": "float32", "shape": (7,),
                                    "names": ["x", "y", "z", "qx", "qy", "qz", "qw"]},
        "action": {"dtype": "float32", "shape": (8,),
                   "names": [f"arm_joint_{i}_target" for i in range(7)] + ["gripper_closed"]},
    }


def write_lerobot(root: Path, episodes: Iterable[Episode], *, repo_id: str, fps: int,
                  robot_type: str, task: str, joint_names: list[str],
                  cameras: list[str] = (), image_size: int | None = None,
                  valid_fraction: float = 0.1, seed: int = 0) -> int:
    """Write the episodes as a LeRobot dataset at ``root`` (which must not exist)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset.create(repo_id=repo_id, fps=fps,
                                    features=features(joint_names, cameras, image_size),
                                    root=root, robot_type=robot_type, use_videos=False)
    rows = []
    try:
        for index, episode in enumerate(episodes):
            for t in range(len(episode)):
                dataset.add_frame({
                    "observation.state": episode.obs["joint_positions"][t].astype(np.float32),
                    "observation.ee_pose": episode.obs["ee_pose"][t].astype(np.float32),
                    "observation.object_pose": episode.obs["object_pose"][t].astype(np.float32),
                    "action": episode.actions[t].astype(np.float32),
                    "task": task,
                    **{f"observation.images.{name}": episode.obs[f"image_{name}"][t]
                       for name in cameras},
                })
            dataset.save_episode()
            attrs = episode.attrs
            rows.append({"episode_index": index, "source_grasp": episode.name,
                         "cell": attrs["cell"], "fitness": attrs["fitness"],
                         "robustness": attrs["robustness"], "clean": attrs["clean"],
                         "primitive": attrs["primitive"],
                         "genome": [float(g) for g in attrs["genome"]],
                         "descriptor": [float(d) for d in attrs["descriptor"]]})
    finally:
        dataset.finalize()  # writes the parquet footers; required even after an error
    pd.DataFrame(rows).to_parquet(Path(root) / EPISODES_META, index=False)
    train, valid = split([str(r["episode_index"]) for r in rows], valid_fraction, seed)
    (Path(root) / SPLITS).write_text(json.dumps({"train": sorted(map(int, train)),
                                                 "valid": sorted(map(int, valid))}))
    return len(rows)
