"""Data for the tests of LeRobot's own robot layout: a robot loaded from a YAML, synthetic
episodes at the control rate in our recordings' shape, and a dataset made the way
``lerobot-record`` makes one for an SO-101 follower (lerobot's own code, no hardware)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

CONTROL_FPS = 24  #: 240 Hz physics, 10 steps per control step


def loaded_robot(name: str):
    """``pipeline.sim.robots.Robot`` of robot ``name`` (a name or a YAML path), loaded once in
    a pybullet client of its own."""
    from pipeline.sim.bullet import pb
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.robots import load_robot

    client = pb.connect(pb.DIRECT)
    try:
        return load_robot(load_robot_config(name), client)
    finally:
        pb.disconnect(client)


def episode(robot, joints, steps: int, *, name: str = "grasp_0", split: str = "train",
            cameras: tuple[str, ...] = (), size: int = 64, seed: int = 0):
    """A grasp-like episode of ``steps`` control steps: the arm joints ramp (rad), the gripper
    is open for the first half and closes over the second; actions are the next step's arm
    positions and the gripper command (0 open, 1 closed from half-way)."""
    from pipeline.formats.episodes import Episode

    rng = np.random.default_rng(seed)
    t = np.arange(steps + 1, dtype=float)[:, None]
    positions = np.zeros((steps + 1, len(robot.movable_joints)))
    arm = list(joints.arm)
    positions[:, arm] = 0.01 * t * (1 + np.arange(len(arm)))
    half = steps // 2
    closing = np.clip((t[:, 0] - half) / max(1, steps - half), 0.0, 1.0)
    positions[:, joints.gripper] = joints.gripper_open + closing * (joints.gripper_closed
                                                                      - joints.gripper_open)
    command = (np.arange(steps) >= half).astype(np.float32)[:, None]
    obs = {"joint_positions": positions[:-1],
           **{f"image_{c}": rng.integers(0, 255, (steps, size, size, 3), dtype=np.uint8)
              for c in cameras}}
    attrs = {"cell": 0, "fitness": 0.5, "robustness": 1.0, "clean": True, "primitive": 0,
             "genome": np.zeros(18), "descriptor": np.zeros(3), "pose": np.zeros(3),
             "retargeted_from": ""}
    return Episode(name=name, split=split,
                   actions=np.hstack([positions[1:, arm], command]).astype(np.float32),
                   rewards=np.zeros(steps, np.float32), dones=np.eye(1, steps, steps - 1)[0],
                   states=positions[:-1], obs=obs,
                   next_obs={"joint_positions": positions[1:]}, attrs=attrs)


def so101_follower(cameras: dict[str, int], calibration: Path):
    """lerobot's own ``SO101Follower`` with square cameras (name → size): its motor bus
    replaced by a stand-in (the Feetech SDK is hardware support, not installed), so that its
    ``observation_features``, ``action_features`` and ``name`` are lerobot's."""
    import lerobot.robots.so_follower.so_follower as so_follower
    from lerobot.cameras.opencv import OpenCVCameraConfig
    from lerobot.robots.so_follower import SO101Follower, SO101FollowerConfig

    class Bus:  # what SOFollower reads of its bus before connecting: the motors
        def __init__(self, port, motors, calibration=None):
            self.motors = motors

    real, so_follower.FeetechMotorsBus = so_follower.FeetechMotorsBus, Bus
    try:
        config = SO101FollowerConfig(
            port="/dev/null", id="sim", calibration_dir=calibration,
            cameras={name: OpenCVCameraConfig(index_or_path=0, width=s, height=s, fps=30)
                     for name, s in cameras.items()})
        return SO101Follower(config)
    finally:
        so_follower.FeetechMotorsBus = real


def recorded_features(robot) -> dict:
    """The features ``lerobot-record`` gives ``LeRobotDataset.create`` for ``robot`` (its
    ``record()``: the default processors' dataset features, videos on)."""
    from lerobot.datasets.pipeline_features import (
        aggregate_pipeline_dataset_features,
        create_initial_features,
    )
    from lerobot.datasets.utils import combine_feature_dicts
    from lerobot.processor import make_default_processors

    teleop_action, _, robot_observation = make_default_processors()
    return combine_feature_dicts(
        aggregate_pipeline_dataset_features(
            pipeline=teleop_action,
            initial_features=create_initial_features(action=robot.action_features),
            use_videos=True),
        aggregate_pipeline_dataset_features(
            pipeline=robot_observation,
            initial_features=create_initial_features(observation=robot.observation_features),
            use_videos=True))


def record_like(root: Path, repo_id: str, robot, episodes: int, frames: int, seed: int = 0):
    """A dataset as ``lerobot-record`` creates it for ``robot`` (same features, fps 30,
    ``robot_type`` its name, videos), of random motor values and images."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = recorded_features(robot)
    dataset = LeRobotDataset.create(repo_id, 30, root=root, robot_type=robot.name,
                                    features=features, use_videos=True)
    rng = np.random.default_rng(seed)
    for _ in range(episodes):
        for _ in range(frames):
            frame = {key: (rng.integers(0, 255, f["shape"], dtype=np.uint8)
                           if f["dtype"] == "video"
                           else rng.uniform(0, 100, f["shape"]).astype(np.float32))
                     for key, f in features.items()}
            dataset.add_frame({**frame, "task": "pick up the cube"})
        dataset.save_episode()
    dataset.finalize()
    return features
