"""LeRobot export through lerobot's API, reloaded with LeRobotDataset; PyTorch loaders."""

from __future__ import annotations

import json
from contextlib import contextmanager

import numpy as np
import pandas as pd
import pytest
import torch

from pipeline.formats.hdf5 import write_robomimic
from pipeline.formats.lerobot import EPISODES_META, SPLITS
from pipeline.formats.loaders import LeRobotFrames, RobomimicFrames
from tests.formats.conftest import JOINTS, REPO

pytestmark = pytest.mark.slow  # a real replay (session fixture) behind it

def test_reloads_with_lerobot_dataset(lerobot_root, episodes, lerobot_repo_id, manifest):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(lerobot_repo_id, root=lerobot_root)
    expected = list(episodes(valid_fraction=0.5))
    assert dataset.num_episodes == 2 and dataset.fps == 24
    assert dataset.num_frames == sum(len(e) for e in expected)
    assert dataset.meta.robot_type == "kuka_wsg50"
    frame = dataset[0]
    assert frame["observation.state"].shape == (11,) and frame["action"].shape == (8,)
    # The object's pose, then its size (the same in every frame: it tells objects apart).
    env_state = frame["observation.environment_state"].numpy()
    assert env_state.shape == (10,)
    assert np.allclose(env_state[:7], expected[0].obs["object_pose"][0])
    for t in (0, len(expected[0]) - 1):
        size = dataset[t]["observation.environment_state"][7:].numpy()
        assert np.allclose(size, manifest["extents"], atol=1e-6), t
    assert frame["observation.ee_pose"].dtype == torch.float32
    assert frame["task"] == "grasp the power drill and lift it"
    first = expected[0]
    assert np.allclose(frame["action"].numpy(), first.actions[0], atol=1e-6)
    assert np.allclose(frame["observation.state"].numpy(), first.obs["joint_positions"][0])
    last = dataset[len(first) - 1]
    assert bool(last["next.done"]) and float(last["next.reward"]) == first.rewards[-1] == 1.0
    assert not bool(frame["next.done"])
    meta = pd.read_parquet(lerobot_root / EPISODES_META)
    assert list(meta["episode_index"]) == [0, 1] and len(meta["genome"][0]) == 18
    assert list(meta["split"]) == ["train", "valid"]
    splits = json.loads((lerobot_root / SPLITS).read_text())
    assert splits == {"train": [0], "valid": [1]}
    info = json.loads((lerobot_root / "meta" / "info.json").read_text())
    assert info["splits"] == {"train": "0:1", "valid": "1:2"}  # as LeRobot writes ranges


def test_lerobot_frames_loader_honours_the_split(lerobot_root, lerobot_repo_id):
    train = LeRobotFrames(lerobot_root, lerobot_repo_id, split="train")
    item = train[0]
    assert item["observation"].shape == (1, 11 + 7 + 10) and item["action"].shape == (1, 8)
    assert item["observation"].dtype == torch.float32
    sequences = LeRobotFrames(lerobot_root, lerobot_repo_id, split="valid", seq_len=5)
    assert sequences[0]["action"].shape == (5, 8)


def test_robomimic_frames_loader(episodes, tmp_path):
    path = tmp_path / "demo.hdf5"
    write_robomimic(path, episodes(valid_fraction=0.5), {})
    train = RobomimicFrames(path, split="train")
    steps = len(next(episodes()))
    assert len(train) == steps
    assert train[0]["observation"].shape == (1, 11 + 7 + 10)
    assert train[0]["action"].abs().max() <= 1.0
    raw = RobomimicFrames(path, split="train", raw_actions=True)
    assert np.allclose(raw[0]["action"][0].numpy(), next(episodes()).actions[0], atol=1e-5)
    window = RobomimicFrames(path, split="valid", seq_len=8)
    assert len(window) == steps - 7 and window[3]["action"].shape == (8, 8)
    loader = torch.utils.data.DataLoader(train, batch_size=16, shuffle=False)
    batch = next(iter(loader))
    assert batch["observation"].shape == (16, 1, 28) and batch["action"].dtype == torch.float32


def test_stats_follow_the_features_order(lerobot_root):
    # lerobot merges episode stats over a set: without this the bytes of stats.json changed
    # with the process's string hashing, and two identical exports differed.
    stats = json.loads((lerobot_root / "meta" / "stats.json").read_text())
    features = json.loads((lerobot_root / "meta" / "info.json").read_text())["features"]
    assert list(stats) == [k for k in features if k in stats]


def test_skipping_the_image_embedding_without_images_writes_the_same_data(
        lerobot_root, grasps_h5, initial, tmp_path, monkeypatch):
    """The writer skips lerobot's row-by-row image embedding when there is no image feature
    (``pipeline.formats.lerobot._images_embedded_only_if_any``). With lerobot's embedding forced
    back, every file is byte for byte the same but the data parquet, whose table is equal: only
    the ``fingerprint`` that ``datasets.map`` leaves in its schema metadata is missing."""
    import hashlib

    import pyarrow.parquet as pq

    from pipeline.formats import lerobot
    from pipeline.formats.episodes import read_replay

    @contextmanager
    def untouched(features):
        yield

    monkeypatch.setattr(lerobot, "_images_embedded_only_if_any", untouched)
    root = tmp_path / "lerobot"
    lerobot.write_lerobot(root, read_replay(grasps_h5, initial, valid_fraction=0.5),
                          repo_id=REPO, fps=24, robot_type="kuka_wsg50",
                          task="grasp the power drill and lift it", joint_names=JOINTS,
                          arm_joints=7)

    def contents(folder):
        return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
                for p in sorted(folder.rglob("*")) if p.is_file() and "data/" not in str(p)}

    assert contents(root) == contents(lerobot_root)
    data = sorted(p.relative_to(root) for p in root.glob("data/**/*.parquet"))
    assert data == sorted(p.relative_to(lerobot_root)
                          for p in lerobot_root.glob("data/**/*.parquet"))
    for name in data:
        embedded, skipped = pq.ParquetFile(root / name), pq.ParquetFile(lerobot_root / name)
        assert embedded.read().equals(skipped.read())
        meta = json.loads(embedded.schema_arrow.metadata[b"huggingface"])
        assert meta.pop("fingerprint")
        assert meta == json.loads(skipped.schema_arrow.metadata[b"huggingface"])
