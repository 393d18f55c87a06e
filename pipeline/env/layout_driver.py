"""A policy trained on a robot's own LeRobot layout (``pipeline.formats.robot_layout``: the
SO-101's export, or a sim dataset merged with the user's real recordings), driven in
``qdgrasp/Grasp-v0``, which speaks ours.

Units: the policy reads ``observation.state`` as the layout writes it (the arm's joints in the
block's unit, the gripper 0-100) and its cameras, nothing else (lerobot-record writes no object
pose); its action goes back to ours by :func:`~pipeline.formats.robot_layout.our_action`.

Time: the policy acts at the block's fps, the environment at its control rate (24 Hz). Frame
``k`` of the layout is time ``k / fps``, and the export shows it the recording's step
``⌊k · control / fps⌋`` (images and commands held, ``pipeline.formats.resample``). So the policy
is asked once per frame of its own (an action chunk plays at the rate it was trained at), each
time with the observation of the step that frame falls in, and a step applies the last frame
asked, whose command is that step's in the export. Two frames that fall in one step see the
same observation; the export interpolates states between steps instead, so the state a frame
sees lags the export's by less than one control step (1/24 s).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from pipeline.env.grasp import feature_space
from pipeline.formats.robot_layout import (
    JointMap,
    joint_map,
    layout_features,
    layout_states,
    our_action,
)
from pipeline.sim.robot_config import LeRobotBlock

IMAGES = "observation.images."


@dataclass(frozen=True)
class LayoutDriver:
    """How one robot's own layout maps onto the environment's observations, actions and
    steps."""

    block: LeRobotBlock
    joints: JointMap
    control_fps: int  #: the environment's steps per second

    def observation(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The environment's observation as the layout's: its state and the cameras."""
        state = layout_states(obs["observation.state"], self.block, self.joints)[0]
        return {"observation.state": state.astype(np.float32),
                **{k: v for k, v in obs.items() if k.startswith(IMAGES)}}

    def action(self, action: np.ndarray) -> np.ndarray:
        """The policy's action in the layout, as the environment's."""
        return our_action(action, self.block, self.joints).astype(np.float32)

    def frames_by(self, step: int) -> int:
        """How many of the policy's frames fall before the end of control step ``step``
        (``⌈(step + 1) · fps / control⌉``, exact in integers)."""
        return -(-(step + 1) * self.block.fps // self.control_fps)

    def spaces(self, cameras: list[str], image_size: int | None
               ) -> tuple[gym.spaces.Dict, gym.spaces.Box]:
        """The observation and action spaces of the layout (what the policy was trained on)."""
        features = layout_features(self.block, cameras, image_size)
        return (gym.spaces.Dict({key: feature_space(f) for key, f in features.items()
                                 if key.startswith("observation.")}),
                feature_space(features["action"]))


def layout_driver(robot, block: LeRobotBlock, control_fps: int) -> LayoutDriver:
    """The driver of a loaded ``robot`` (``pipeline.sim.robots.Robot``) in ``block``'s layout.

    Raises:
        UserError: the block's gripper joint is not one of the hand's joints.
    """
    return LayoutDriver(block, joint_map(robot, block), int(control_fps))
