"""The Gymnasium environment observes and acts exactly as the exported LeRobot dataset says."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pipeline.env  # noqa: F401 - registers qdgrasp/Grasp-v0
from pipeline.env import ENV_ID

pytestmark = pytest.mark.slow  # a real replay (session fixture) behind it


def test_env_spaces_and_first_observation_are_the_lerobot_datasets(lerobot_root,
                                                                   lerobot_repo_id, manifest):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(lerobot_repo_id, root=lerobot_root)
    env = gym.make(ENV_ID, robot="kuka_wsg50", manifest=manifest)
    spec = dataset.meta.features
    observed = {k for k in spec if k.startswith("observation.")}
    assert set(env.observation_space.spaces) == observed
    for key in observed:
        assert env.observation_space[key].shape == tuple(spec[key]["shape"])
    assert env.action_space.shape == tuple(spec["action"]["shape"])
    assert env.metadata["render_fps"] == dataset.meta.fps
    obs, _ = env.reset()
    frame = dataset[0]  # episode 0, frame 0: the freshly reset scene
    for key in observed:
        assert np.array_equal(obs[key], frame[key].numpy()), key
    env.close()
