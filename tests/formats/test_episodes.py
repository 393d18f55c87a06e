"""Episodes read from the replay artifact: frame t is the observation before action t."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from pipeline.formats.episodes import OBS_KEYS, read_replay, split, split_ranges

pytestmark = pytest.mark.slow  # a real replay (session fixture) behind it


def test_observation_precedes_its_action_and_starts_at_the_initial_state(episodes, initial):
    episode = next(episodes())
    steps = len(episode)
    assert episode.actions.shape == (steps, 8) and episode.rewards.shape == (steps,)
    for key in OBS_KEYS:
        obs, after = episode.obs[key], episode.next_obs[key]
        assert obs.ndim == 2 and obs.shape == after.shape and obs.shape[0] == steps
        assert np.array_equal(obs[0], np.atleast_1d(initial[key]))
        assert np.array_equal(obs[1:], after[:-1])
    assert episode.obs["gripper_closed"][0, 0] == 0.0 and episode.next_obs["gripper_closed"][-1]
    assert np.array_equal(episode.states[:, :11], episode.obs["joint_positions"])


def test_the_first_action_from_the_initial_state_gives_the_next_observation(episodes, world):
    from pipeline.sim.bullet import pb
    from pipeline.sim.robot_config import SIM_STEPS_PER_CONTROL

    episode = next(episodes())
    world.reset()
    robot, cfg, c = world.robot, world.robot_config, world.client
    for j, q in zip(robot.hand_joints, robot.open_targets, strict=True):
        pb.setJointMotorControl2(robot.body, j, pb.POSITION_CONTROL, targetPosition=float(q),
                                 force=cfg.finger_force, maxVelocity=cfg.finger_max_velocity,
                                 physicsClientId=c)
    for j, q, force in zip(robot.arm_joints, episode.actions[0, :7], cfg.arm_forces, strict=True):
        pb.setJointMotorControl2(robot.body, j, pb.POSITION_CONTROL, targetPosition=float(q),
                                 force=force, maxVelocity=cfg.arm_max_velocity, physicsClientId=c)
    for _ in range(SIM_STEPS_PER_CONTROL):
        pb.stepSimulation(physicsClientId=c)
    reached = [s[0] for s in pb.getJointStates(robot.body, robot.movable_joints,
                                               physicsClientId=c)]
    assert np.allclose(reached, episode.next_obs["joint_positions"][0], atol=1e-9)
    assert not np.allclose(reached, episode.obs["joint_positions"][0], atol=1e-4)  # it moved


def test_an_artifact_that_recorded_the_initial_state_is_read_the_same(episodes, initial,
                                                                      grasps_h5, tmp_path):
    # What evaluation will record once it adds a row before the first action (control_step -1).
    path = tmp_path / "with_initial.h5"
    with h5py.File(grasps_h5) as source, h5py.File(path, "w") as target:
        for name in source:
            group = target.create_group(name)
            group.attrs.update(source[name].attrs)
            for key, values in source[name].items():
                first = initial.get(key, np.zeros_like(values[0]))
                if key == "control_step":
                    first = -1.0
                group.create_dataset(key, data=np.concatenate([np.asarray(first)[None], values]))
    expected, got = next(episodes()), next(read_replay(path))
    for key in OBS_KEYS:
        assert np.array_equal(expected.obs[key], got.obs[key])
        assert np.array_equal(expected.next_obs[key], got.next_obs[key])
    assert np.array_equal(expected.actions, got.actions)
    with pytest.raises(ValueError, match="initial-state row"):
        next(read_replay(grasps_h5))


def test_an_artifact_recorded_before_the_objects_size_gets_it_from_the_initial_state(
        episodes, initial, grasps_h5, tmp_path):
    path = tmp_path / "without_size.h5"
    with h5py.File(grasps_h5) as source, h5py.File(path, "w") as target:
        for name in source:
            source.copy(source[name], target, name)
            del target[name]["object_size"]
    expected, got = next(episodes()), next(read_replay(path, initial))
    assert np.array_equal(expected.obs["object_size"], got.obs["object_size"])
    assert np.array_equal(expected.next_obs["object_size"], got.next_obs["object_size"])
    assert np.allclose(got.obs["object_size"], initial["object_size"])


def test_valid_episodes_come_last_and_form_lerobot_ranges(episodes):
    parts = [e.split for e in episodes(valid_fraction=0.5)]
    assert parts == ["train", "valid"]
    assert split_ranges(parts) == {"train": "0:1", "valid": "1:2"}
    assert split_ranges(["train"] * 3) == {"train": "0:3"}
    with pytest.raises(ValueError, match="not contiguous"):
        split_ranges(["valid", "train"])


def test_split_is_deterministic_and_complete():
    names = [f"demo_{i}" for i in range(20)]
    a, b = split(names, 0.1, seed=3), split(names, 0.1, seed=3)
    assert a == b and len(a[1]) == 2 and sorted(a[0] + a[1]) == sorted(names)
