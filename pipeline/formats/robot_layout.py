"""The LeRobot dataset of a robot whose YAML has a ``lerobot:`` block: LeRobot's own layout for
that robot, so simulated demonstrations merge with the user's real recordings
(``lerobot.datasets.dataset_tools.merge_datasets`` wants the same fps, ``robot_type`` and
features, byte for byte).

What ``lerobot-record`` writes for a follower arm (lerobot 0.4: ``hw_to_dataset_features`` of
the robot's ``observation_features`` and ``action_features``): ``observation.state`` and
``action`` float32, one value per motor, named by the block (``shoulder_pan.pos`` …
``gripper.pos`` for the SO-101), the arm in the block's unit (lerobot's default ``use_degrees``:
degrees), the gripper 0 (closed) … 100 (open); and each camera as ``observation.images.<name>``
of dtype ``video``, encoded by ``save_episode``. Nothing else: no reward, done flag, object or
flange pose (ours are in the default layout, ``pipeline.formats.lerobot``), since a feature the
real recording lacks makes the two datasets unmergeable. Frames are at the block's fps,
resampled from the control rate over the same seconds (``pipeline.formats.resample``): joint
positions interpolated in time, joint targets and the gripper command held. The per-episode
metadata (``episodes_qd.parquet``) and the splits are the default layout's.

The arm's angles are the model's (URDF) joint angles; lerobot's degrees are measured from the
middle of each motor's calibrated range, so a real arm whose calibration puts that middle
elsewhere differs from these by a constant offset per joint.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.formats.episodes import Episode
from pipeline.formats.lerobot import write_episodes
from pipeline.formats.resample import frame_count, held, held_indices, interpolated
from pipeline.sim.robot_config import LeRobotBlock
from pipeline.util.errors import UserError

os.environ.setdefault("SVT_LOG", "1")  # the AV1 encoder's banner per video: errors only
IMAGE_NAMES = ["height", "width", "channels"]  #: what lerobot-record names a camera's axes


@dataclass(frozen=True)
class JointMap:
    """Where the block's joints sit in our recordings, and the gripper's targets."""

    arm: tuple[int, ...]  #: each arm joint's column in ``joint_positions``
    gripper: int  #: the gripper joint's column in ``joint_positions``
    gripper_open: float  #: its open target (rad or m): 100 %
    gripper_closed: float  #: its closed target: 0 %


def joint_map(robot, block: LeRobotBlock) -> JointMap:
    """The columns of a loaded ``robot`` (``pipeline.sim.robots.Robot``) that the block names.

    Raises:
        UserError: the block's gripper joint is not one of the hand's joints.
    """
    joint = robot.hand_joints[0] if block.gripper_joint is None else block.gripper_joint
    if joint not in robot.hand_joints:
        raise UserError(f"robot {robot.config.name}: lerobot.gripper_joint {joint} is not one "
                        f"of the hand's joints ({', '.join(map(str, robot.hand_joints))})")
    k = robot.hand_joints.index(joint)
    return JointMap(tuple(robot.arm_ik_index), robot.movable_joints.index(joint),
                    float(robot.open_targets[k]), float(robot.close_targets[0][k]))


def layout_features(block: LeRobotBlock, cameras: list[str] = (),
                    image_size: int | None = None) -> dict:
    """The features ``lerobot-record`` writes for the block's robot with these cameras."""
    names = [*block.arm_features, block.gripper_feature]
    motors = {"dtype": "float32", "shape": (len(names),), "names": names}
    return {"action": motors, "observation.state": dict(motors),
            **{f"observation.images.{name}": {"dtype": "video",
                                               "shape": (image_size, image_size, 3),
                                               "names": list(IMAGE_NAMES)}
               for name in cameras}}


def _gripper(values: np.ndarray, block: LeRobotBlock, joints: JointMap) -> np.ndarray:
    if block.gripper_scale == "raw":
        return values
    span = joints.gripper_open - joints.gripper_closed
    # lerobot's motor bus clips its 0-100 range the same way.
    return np.clip(100.0 * (values - joints.gripper_closed) / span, 0.0, 100.0)


def layout_states(positions: np.ndarray, block: LeRobotBlock, joints: JointMap) -> np.ndarray:
    """Rows of our ``joint_positions`` (every movable joint, rad or m) as the block's
    ``observation.state``: the arm's joints in its unit, then the gripper."""
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    arm = positions[:, list(joints.arm)]
    if block.arm_unit == "degrees":
        arm = np.degrees(arm)
    return np.hstack([arm, _gripper(positions[:, joints.gripper], block, joints)[:, None]])


def motor_values(episode: Episode, block: LeRobotBlock, joints: JointMap
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(states, actions) in the block's units at the control rate: the ``T + 1`` joint states
    (before each action, then after the last) and the ``T`` commands, each row the arm's
    joints then the gripper."""
    positions = np.vstack([episode.obs["joint_positions"],
                           episode.next_obs["joint_positions"][-1:]])
    arm_targets = episode.actions[:, :-1].astype(float)
    if block.arm_unit == "degrees":
        arm_targets = np.degrees(arm_targets)
    closing = episode.actions[:, -1].astype(float)  # 0 open … 1 closed
    target = joints.gripper_open + closing * (joints.gripper_closed - joints.gripper_open)
    actions = np.hstack([arm_targets, _gripper(target, block, joints)[:, None]])
    return layout_states(positions, block, joints), actions


def our_action(action: np.ndarray, block: LeRobotBlock, joints: JointMap) -> np.ndarray:
    """One action in the block's layout (:func:`motor_values`' rows) as ours: the arm's targets
    in rad, then the gripper command, 0 open … 1 closed (the gripper's scale inverted: the
    environment closes the hand below 50 %)."""
    action = np.asarray(action, dtype=float)
    arm, value = action[:-1], float(action[-1])
    if block.arm_unit == "degrees":
        arm = np.radians(arm)
    opened, closed = joints.gripper_open, joints.gripper_closed
    if block.gripper_scale != "raw":
        value = closed + value / 100.0 * (opened - closed)
    closing = (value - opened) / (closed - opened)
    return np.append(arm, closing)


def frames(episode: Episode, block: LeRobotBlock, joints: JointMap, source_fps: int,
           task: str, cameras: list[str] = ()) -> Iterator[dict]:
    """The episode's LeRobot frames at ``block.fps``: states interpolated, commands and
    images held (``pipeline.formats.resample``), as many seconds as at ``source_fps``."""
    states, actions = motor_values(episode, block, joints)
    n = frame_count(len(episode), source_fps, block.fps)
    states = interpolated(states, source_fps, block.fps, n).astype(np.float32)
    actions = held(actions, source_fps, block.fps, n).astype(np.float32)
    shown = held_indices(len(episode), source_fps, block.fps, n)
    for k in range(n):
        yield {"observation.state": states[k], "action": actions[k],
               **{f"observation.images.{name}": episode.obs[f"image_{name}"][shown[k]]
                  for name in cameras},
               "task": task}


def write_robot_layout(root: Path, episodes: Iterable[Episode], *, repo_id: str, task: str,
                       block: LeRobotBlock, joints: JointMap, source_fps: int,
                       cameras: list[str] = (), image_size: int | None = None) -> int:
    """Write the episodes at ``root`` (which must not exist) in the block's layout, cameras as
    videos; returns the number of episodes."""
    import av

    # FFmpeg's own notes (one per episode appended to a video file) off; its errors stay.
    av.logging.set_libav_level(av.logging.ERROR)
    try:
        return write_episodes(root, episodes,
                              lambda e: frames(e, block, joints, source_fps, task, cameras),
                              repo_id=repo_id, fps=block.fps, robot_type=block.robot_type,
                              features=layout_features(block, cameras, image_size),
                              use_videos=True)
    finally:
        av.logging.set_libav_level(av.logging.INFO)  # FFmpeg's default


def warn_without_view(cfg, cameras) -> None:
    """Say on stderr when robot ``cfg``'s own layout is to be recorded without a camera: it has
    no object pose (lerobot-record writes none), so a policy trained on it cannot see where
    the object is (and ACT refuses it)."""
    if cfg.lerobot is not None and not cameras:
        print(f"warning: {cfg.name}'s LeRobot layout ({cfg.lerobot.robot_type}) has no object "
              "pose, and no camera is recorded: a policy trained on the dataset's LeRobot copy "
              "cannot see where the object is (ACT refuses it); --cameras front records one",
              file=sys.stderr)
