"""A robot YAML's ``lerobot:`` block: the dataset in LeRobot's own layout for that robot (what
``lerobot-record`` writes), resampled to its fps, cameras as videos, and mergeable with a real
recording by lerobot's own ``merge_datasets``."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from pipeline.formats.resample import frame_count, held, interpolated
from pipeline.formats.robot_layout import joint_map, write_robot_layout
from pipeline.util.paths import CONFIG_DIR
from tests.formats.layout_data import (
    CONTROL_FPS,
    episode,
    loaded_robot,
    record_like,
    recorded_features,
    so101_follower,
)

PANDA_NAMES = [f"panda_joint{i}.pos" for i in range(1, 8)]
BLOCK = {"robot_type": "panda_follower", "fps": 30, "arm_features": PANDA_NAMES,
         "gripper_feature": "gripper.pos", "arm_unit": "degrees", "gripper_scale": "percent"}


def _panda(tmp_path, block=BLOCK) -> str:
    """A copy of franka_panda.yaml with a ``lerobot:`` block."""
    raw = yaml.safe_load((CONFIG_DIR / "robots" / "franka_panda.yaml").read_text())
    path = tmp_path / "panda_lerobot.yaml"
    path.write_text(yaml.safe_dump({**raw, "lerobot": block}))
    return str(path)


def _load(root, repo_id):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    # torchcodec, lerobot's default decoder, needs a system FFmpeg; PyAV brings its own.
    return LeRobotDataset(repo_id, root=root, video_backend="pyav")


def test_resampling_keeps_the_seconds_interpolates_states_and_holds_commands():
    assert frame_count(224, 24, 30) == 280 and frame_count(24, 24, 30) == 30
    states = np.arange(5.0)[:, None] * [1.0, 10.0]  # samples at 0, 1/24, … 4/24 s
    got = interpolated(states, 24, 30, 5)  # frames at 0, 1/30, … 4/30 s
    assert np.allclose(got[:, 0], [0.0, 0.8, 1.6, 2.4, 3.2]) and np.allclose(got[:, 1],
                                                                           10 * got[:, 0])
    commands = np.array([0, 0, 1, 1])  # each in force for 1/24 s
    assert list(held(commands, 24, 30, 5)) == [0, 0, 0, 1, 1]  # 3/30 s is past 2/24 s
    assert list(held(commands, 24, 24, 4)) == list(commands)  # same rate: untouched


def test_a_block_gives_lerobots_features_units_and_rate(tmp_path):
    robot = loaded_robot(_panda(tmp_path))
    block = robot.config.lerobot
    joints = joint_map(robot, block)
    demos = [episode(robot, joints, 48, name="grasp_0", cameras=("front",)),
             episode(robot, joints, 24, name="grasp_1", split="valid", cameras=("front",))]
    root = tmp_path / "lerobot"
    assert write_robot_layout(root, iter(demos), repo_id="qd-grasp/panda_mug", task="grasp",
                              block=block, joints=joints, source_fps=CONTROL_FPS,
                              cameras=["front"], image_size=64) == 2
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["fps"] == 30 and info["robot_type"] == "panda_follower"
    features = info["features"]
    names = [*PANDA_NAMES, "gripper.pos"]
    for key in ("observation.state", "action"):
        assert features[key] == {"dtype": "float32", "shape": [8], "names": names}
    assert features["observation.images.front"]["dtype"] == "video"
    assert features["observation.images.front"]["shape"] == [64, 64, 3]
    assert not {"next.reward", "next.done", "observation.ee_pose"} & set(features)
    assert info["total_frames"] == 60 + 30  # 2 s and 1 s at 30 fps
    assert info["splits"] == {"train": "0:1", "valid": "1:2"}

    dataset = _load(root, "qd-grasp/panda_mug")
    first = demos[0]
    state = np.stack([dataset[k]["observation.state"].numpy() for k in range(60)])
    action = np.stack([dataset[k]["action"].numpy() for k in range(60)])
    rad = first.obs["joint_positions"][:, list(joints.arm)]
    assert np.allclose(state[0, :7], np.degrees(rad[0]), atol=1e-4)
    assert np.allclose(state[5, :7], np.degrees(rad[4]), atol=1e-4)  # 5/30 s = 4/24 s
    assert np.allclose(state[1, :7], np.degrees(0.2 * rad[0] + 0.8 * rad[1]), atol=1e-4)
    assert np.allclose(action[1, :7], np.degrees(first.actions[0, :7]), atol=1e-4)  # held
    gripper = state[:, 7]
    assert gripper.min() >= 0.0 and gripper.max() <= 100.0
    assert gripper[0] == pytest.approx(100.0) and gripper[-1] < 5.0  # open, then closing
    assert set(np.round(action[:, 7], 4)) == {0.0, 100.0}  # open/close targets, none between
    image = dataset[0]["observation.images.front"]
    assert tuple(image.shape) == (3, 64, 64)


def test_raw_radians_and_the_control_rate_keep_the_recorded_values(tmp_path):
    robot = loaded_robot(_panda(tmp_path, {**BLOCK, "fps": 24, "arm_unit": "radians",
                                           "gripper_scale": "raw"}))
    joints = joint_map(robot, robot.config.lerobot)
    demo = episode(robot, joints, 24)
    root = tmp_path / "lerobot"
    write_robot_layout(root, iter([demo]), repo_id="qd-grasp/panda_mug", task="grasp",
                       block=robot.config.lerobot, joints=joints, source_fps=CONTROL_FPS)
    dataset = _load(root, "qd-grasp/panda_mug")
    assert dataset.fps == 24 and dataset.num_frames == 24
    for t in (0, 7, 23):
        frame = dataset[t]
        assert np.allclose(frame["action"].numpy(), demo.actions[t, :7].tolist()
                           + [joints.gripper_closed if demo.actions[t, 7] else
                              joints.gripper_open], atol=1e-6)
        expected = demo.obs["joint_positions"][t, [*joints.arm, joints.gripper]]
        assert np.allclose(frame["observation.state"].numpy(), expected, atol=1e-6)


def _so101_dataset(tmp_path, cameras=("front",)):
    robot = loaded_robot("so101")
    block = robot.config.lerobot
    joints = joint_map(robot, block)
    assert joints.gripper_open == 1.5 and joints.gripper_closed == pytest.approx(-0.1745)
    root = tmp_path / "sim"
    write_robot_layout(root, iter([episode(robot, joints, 24, cameras=cameras)]),
                       repo_id="qd-grasp/so101_cube", task="grasp the cube and lift it",
                       block=block, joints=joints, source_fps=CONTROL_FPS,
                       cameras=list(cameras), image_size=64)
    return root, block


@pytest.fixture
def merged(tmp_path):
    """Our so101 export merged with a recording made as lerobot-record makes one."""
    from lerobot.datasets.dataset_tools import merge_datasets

    sim, block = _so101_dataset(tmp_path)
    follower = so101_follower({"front": 64}, tmp_path / "calibration")
    assert follower.name == block.robot_type  # what lerobot-record writes as robot_type
    real = tmp_path / "real"
    record_like(real, "user/so101_real", follower, episodes=2, frames=20)
    ours, theirs = (json.loads((root / "meta" / "info.json").read_text())["features"]
                    for root in (sim, real))
    assert ours == theirs  # names, dtypes, shapes and the encoded videos' info
    merge_datasets([_load(sim, "qd-grasp/so101_cube"), _load(real, "user/so101_real")],
                   output_repo_id="user/so101_merged", output_dir=tmp_path / "merged")
    return tmp_path / "merged"


def test_the_so101_export_merges_with_a_real_recording(merged, tmp_path):
    dataset = _load(merged, "user/so101_merged")
    assert dataset.num_episodes == 3 and dataset.num_frames == 30 + 2 * 20
    assert dataset.meta.robot_type == "so_follower" and dataset.fps == 30
    assert set(recorded_features(so101_follower({"front": 64}, tmp_path / "c"))) <= set(
        dataset.features)
    ours = _load(tmp_path / "sim", "qd-grasp/so101_cube")
    assert np.allclose(dataset[5]["observation.state"].numpy(),
                       ours[5]["observation.state"].numpy())
    assert dataset[45]["task"] == "pick up the cube"  # a frame of the real recording
    assert tuple(dataset[45]["observation.images.front"].shape) == (3, 64, 64)


@pytest.mark.slow
def test_lerobot_train_runs_act_on_the_merged_dataset(merged, tmp_path):
    from tests.formats.training import lerobot_train

    log = lerobot_train("act", merged, "user/so101_merged", tmp_path / "train", save=False,
                        episodes=[0, 1, 2],
                        extra=("--dataset.video_backend=pyav",
                               "--policy.pretrained_backbone_weights=null"))
    assert "dataset.num_episodes=3" in log and "step:2 " in log and "End of training" in log


@pytest.mark.slow  # a real replay (session fixture) behind it
def test_export_of_a_robot_with_the_block_writes_its_layout(grasps_h5, manifest, episodes,
                                                            tmp_path):
    from pipeline.formats.bundle import LEROBOT_NAME, Source, write_formats

    raw = yaml.safe_load((CONFIG_DIR / "robots" / "kuka_wsg50.yaml").read_text())
    names = [f"lbr_iiwa_joint_{i}.pos" for i in range(1, 8)]
    robot = tmp_path / "kuka_lerobot.yaml"
    robot.write_text(yaml.safe_dump({**raw, "lerobot": {
        "robot_type": "iiwa_follower", "fps": 30, "arm_features": names,
        "gripper_feature": "gripper.pos"}}))
    out = write_formats(tmp_path / "data", Source(grasps_h5, str(robot), manifest,
                                                  valid_fraction=0.5), {})
    assert out["layout_info"]["lerobot_layout"]["robot_type"] == "iiwa_follower"
    root = tmp_path / "data" / LEROBOT_NAME
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["fps"] == 30 and info["robot_type"] == "iiwa_follower"
    assert info["features"]["action"]["names"] == [*names, "gripper.pos"]
    assert not {"next.reward", "observation.environment_state"} & set(info["features"])
    lengths = [len(e) for e in episodes(valid_fraction=0.5)]
    assert info["total_frames"] == sum(frame_count(n, CONTROL_FPS, 30) for n in lengths)
    assert info["splits"] == {"train": "0:1", "valid": "1:2"}
    dataset = _load(root, out["lerobot_repo_id"])
    state = np.stack([dataset[k]["observation.state"].numpy() for k in range(0, 200, 7)])
    assert state[:, 7].min() >= 0.0 and state[:, 7].max() <= 100.0
    assert state[0, 7] == pytest.approx(100.0)  # the gripper starts open


def test_the_card_says_a_layout_without_camera_or_object_pose_shows_no_object():
    from pipeline.card.text import _layout

    layout = {"robot_type": "so_follower", "fps": 30, "control_fps": 24, "arm_unit": "degrees",
              "gripper_scale": "percent", "names": ["shoulder_pan.pos", "gripper.pos"]}
    info = {"lerobot_repo_id": "qd-grasp/so101_golf_ball", "lerobot_layout": layout}
    assert "cannot see where the object is" in _layout({**info, "cameras": []})
    assert "cannot see" not in _layout({**info, "cameras": ["front"]})
