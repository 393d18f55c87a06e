"""LeRobot v3.0 datasets through lerobot's own API (create → add_frame → save_episode → finalize).

One episode per grasp at the control rate, features named as LeRobot's policies read them:
``observation.state`` (joint positions), ``observation.environment_state`` (object pose, then
the object's size: a policy for several objects tells them apart by it),
``observation.ee_pose`` (the IK link's pose: the arm's flange, not the tool centre point),
``action``, ``next.reward``, ``next.done`` and optional ``observation.images.<camera>``. Frame
``t`` holds the observation before action ``t``. The train episodes come first, then the valid
ones; ``meta/info.json`` records them as LeRobot does (``"splits": {"train": "0:k", "valid":
"k:n"}``), ``splits.json`` lists the same episode indices. Per-episode metadata that LeRobot
has no field for (genome, fitness, archive cell, robustness, descriptor, clean flag, the object's
starting pose and the grasp a pose-diverse demo was re-targeted from) goes to
``episodes_qd.parquet`` beside the dataset, keyed by ``episode_index``. :func:`merge_lerobot`
joins such datasets into one through lerobot's own tools (``pipeline.formats.merge``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.formats.episodes import HELDOUT, PARTS, Episode, split_ranges
from pipeline.formats.quiet import quiet_third_party

os.environ.setdefault("HF_HUB_OFFLINE", "1")  # everything is local; never reach for the Hub

EPISODES_META = "episodes_qd.parquet"
SPLITS = "splits.json"
POSE = ["x", "y", "z", "qx", "qy", "qz", "qw"]
SIZE = ["size_x", "size_y", "size_z"]
#: LeRobot feature → the recorded quantities it holds, in order (and ``image_<camera>`` →
#: ``observation.images.<camera>``); the Gymnasium environment (``pipeline.env``) observes
#: through the same table.
OBSERVATIONS = {"observation.state": ("joint_positions",),
                "observation.environment_state": ("object_pose", "object_size"),
                "observation.ee_pose": ("ee_pose",)}


def observation(row: dict[str, np.ndarray], cameras: list[str] = ()) -> dict[str, np.ndarray]:
    """One frame's LeRobot observation from a recorded row (arrays by recorded name)."""
    return {**{feature: np.concatenate([np.asarray(row[key], dtype=np.float32).reshape(-1)
                                        for key in keys])
               for feature, keys in OBSERVATIONS.items()},
            **{f"observation.images.{name}": row[f"image_{name}"] for name in cameras}}


def features(joint_names: list[str], cameras: list[str] = (), image_size: int | None = None,
             *, arm_joints: int) -> dict:
    """LeRobot's feature dict of our episodes (``arm_joints``: how many arm joints the action
    targets before the gripper command)."""
    images = {f"observation.images.{name}": {"dtype": "image",
                                              "shape": (image_size, image_size, 3),
                                              "names": ["height", "width", "channels"]}
              for name in cameras}
    return {**images,
        "observation.state": {"dtype": "float32", "shape": (len(joint_names),),
                              "names": list(joint_names)},
        "observation.environment_state": {"dtype": "float32", "shape": (len(POSE + SIZE),),
                                          "names": [f"object_{k}" for k in POSE + SIZE]},
        "observation.ee_pose": {"dtype": "float32", "shape": (7,),
                                "names": [f"flange_{k}" for k in POSE]},
        "action": {"dtype": "float32", "shape": (arm_joints + 1,),
                   "names": [f"arm_joint_{i}_target" for i in range(arm_joints)]
                   + ["gripper_closed"]},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
    }


def _frame(episode: Episode, t: int, task: str, cameras: list[str]) -> dict:
    row = {key: values[t] for key, values in episode.obs.items()}
    return {**observation(row, cameras),
            "action": episode.actions[t].astype(np.float32),
            "next.reward": np.array([episode.rewards[t]], dtype=np.float32),
            "next.done": np.array([episode.dones[t] > 0.5]),
            "task": task}


def _row(index: int, episode: Episode) -> dict:
    attrs = episode.attrs
    return {"episode_index": index, "source_grasp": episode.name, "split": episode.split,
            "cell": attrs["cell"], "fitness": attrs["fitness"],
            "robustness": attrs["robustness"], "clean": attrs["clean"],
            "primitive": attrs["primitive"], "genome": [float(g) for g in attrs["genome"]],
            "descriptor": [float(d) for d in attrs["descriptor"]],
            "pose": [float(v) for v in attrs["pose"]],
            "retargeted_from": attrs["retargeted_from"]}


def write_splits(root: Path, parts: list[str]) -> None:
    """``meta/info.json``'s ranges and ``splits.json``'s indices of the episodes' splits
    (``parts[i]``: episode i's); ``heldout`` only where a merged dataset has one."""
    from lerobot.datasets.utils import load_info, write_info

    info = load_info(root)
    info["splits"] = split_ranges(parts)
    write_info(info, root)
    names = PARTS if HELDOUT in parts else PARTS[:2]
    (root / SPLITS).write_text(json.dumps(
        {part: [i for i, p in enumerate(parts) if p == part] for part in names}))


def order_stats(root: Path) -> None:
    """Rewrite ``meta/stats.json`` with its features in ``info.json``'s order. lerobot merges
    each episode's stats over a set of feature names, so with two episodes or more the file's
    key order (its bytes, not its numbers) changed with each process's string hashing: two
    identical exports differed (``tests/cli/test_kill_every_stage.py``)."""
    from lerobot.datasets.utils import STATS_PATH, load_info, write_json

    path = root / STATS_PATH
    if not path.exists():
        return
    stats = json.loads(path.read_text())
    rank = {name: i for i, name in enumerate(load_info(root)["features"])}
    write_json({k: stats[k] for k in sorted(stats, key=lambda k: (rank.get(k, len(rank)), k))},
               path)


def _discard(dataset) -> None:
    """Forget what a failed dataset still holds. A full disk fails ``finalize`` with episode
    metadata unwritten, and lerobot's ``__del__`` writes it later, when the object is collected:
    into a folder the failed export has removed by then, which it would create again."""
    buffer = getattr(dataset.meta, "metadata_buffer", None)
    if buffer is not None:
        buffer.clear()


@contextmanager
def _images_embedded_only_if_any(features: dict) -> Iterator[None]:
    """lerobot 0.4.4's ``save_episode`` embeds image bytes into each episode's table row by row
    (``datasets.map``), image features or not: 70 % of the writer's CPU for 60 drill episodes
    without cameras (cProfile). Without an image feature that embedding returns its table
    unchanged, so it is skipped there: the same tables, and only the ``fingerprint`` of that
    ``map`` is missing from the data files' schema metadata (tested)."""
    import lerobot.datasets.lerobot_dataset as module

    if any(spec["dtype"] == "image" for spec in features.values()):
        yield
        return
    embed, module.embed_images = module.embed_images, lambda dataset: dataset
    try:
        yield
    finally:
        module.embed_images = embed


def write_lerobot(root: Path, episodes: Iterable[Episode], *, repo_id: str, fps: int,
                  robot_type: str, task: str, joint_names: list[str], arm_joints: int,
                  cameras: list[str] = (), image_size: int | None = None) -> int:
    """Write the episodes as a LeRobot dataset at ``root`` (which must not exist).

    Episodes must come train first, then valid (as :func:`read_replay` yields them).
    """
    return write_episodes(root, episodes,
                          lambda e: (_frame(e, t, task, cameras) for t in range(len(e))),
                          repo_id=repo_id, fps=fps, robot_type=robot_type,
                          features=features(joint_names, cameras, image_size,
                                            arm_joints=arm_joints))


def write_episodes(root: Path, episodes: Iterable[Episode],
                   frames: Callable[[Episode], Iterable[dict]], *, repo_id: str, fps: int,
                   robot_type: str, features: dict, use_videos: bool = False) -> int:
    """Write the episodes at ``root`` (which must not exist) through lerobot's API, each as
    the LeRobot ``frames`` it gives, with our per-episode metadata and splits beside them
    (train episodes first, then valid); ``use_videos``: image features of dtype ``video`` are
    encoded by ``save_episode``. Returns the number of episodes."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root)
    rows = []
    with quiet_third_party(), _images_embedded_only_if_any(features):
        dataset = LeRobotDataset.create(repo_id=repo_id, fps=fps, features=features, root=root,
                                        robot_type=robot_type, use_videos=use_videos)
        try:
            try:
                for index, episode in enumerate(episodes):
                    for frame in frames(episode):
                        dataset.add_frame(frame)
                    dataset.save_episode()
                    rows.append(_row(index, episode))
            finally:
                dataset.finalize()  # writes the parquet footers; required even after an error
        except BaseException:
            _discard(dataset)
            raise
    order_stats(root)
    pd.DataFrame(rows).to_parquet(root / EPISODES_META, index=False)
    write_splits(root, [r["split"] for r in rows])
    return len(rows)


def merge_lerobot(root: Path, segments: list[tuple[Path, str, list[int], str]], *,
                  repo_id: str, scratch: Path) -> list[str]:
    """Merge LeRobot datasets into ``root`` (which must not exist) with lerobot's own
    ``split_dataset`` and ``aggregate_datasets``; returns each merged episode's split.

    ``segments``: (source dataset root, its object, the source's episode indices, their split
    in the merged dataset), in merged order. lerobot aggregates whole datasets, so a segment
    that is not a whole source is cut out of it first (into ``scratch``): that keeps every
    split one range of episodes, as ``meta/info.json``'s ``"start:end"`` splits must be.
    Our ``episodes_qd.parquet`` follows, re-indexed, with the object named in each row.
    """
    from lerobot.datasets.aggregate import aggregate_datasets
    from lerobot.datasets.dataset_tools import split_dataset
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

    roots, rows, parts = [], [], []
    with quiet_third_party():
        for k, (source, obj, episodes, part) in enumerate(segments):
            label = f"qd-grasp/merge-source-{k}"  # a name only: every dataset is local
            if episodes == list(range(LeRobotDatasetMetadata(label, root=source).total_episodes)):
                roots.append(Path(source))
            else:
                split_dataset(LeRobotDataset(label, root=source), {part: episodes},
                              output_dir=Path(scratch) / str(k))
                roots.append(Path(scratch) / str(k) / part)
            table = pd.read_parquet(Path(source) / EPISODES_META).set_index("episode_index")
            rows.append(table.loc[episodes].reset_index().rename(
                columns={"episode_index": "source_episode_index", "split": "source_split"})
                .assign(object=obj, split=part))
            parts += [part] * len(episodes)
        aggregate_datasets([f"qd-grasp/merge-part-{k}" for k in range(len(roots))], repo_id,
                           roots=roots, aggr_root=Path(root))
    order_stats(root)
    merged = pd.concat(rows, ignore_index=True)
    merged.insert(0, "episode_index", range(len(merged)))
    merged.insert(1, "object", merged.pop("object"))
    merged.to_parquet(Path(root) / EPISODES_META, index=False)
    write_splits(root, parts)
    return parts
