"""Camera images for demonstrations: pybullet's TinyRenderer (CPU, no display needed).

``front`` looks at the object from in front of the table; ``wrist`` rides with the end effector,
a little behind and beside it, and looks along the gripper's approach axis. Where they sit is
sized for the Kuka robots; a robot YAML's ``cameras:`` block changes any of it (an SO-101's
workspace is a fifth of a Kuka's, and 0.8 m away its object is a few pixels).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pipeline.sim.bullet import pb

CAMERAS = ("front", "wrist")
DEFAULT_SIZE = 128


@dataclass(frozen=True)
class CameraPlacement:
    """Where the cameras sit (m, degrees); the robot YAML's ``cameras:`` keys."""

    front_distance: float = 0.8  #: from the object's resting position
    front_yaw: float = 180.0
    front_pitch: float = -30.0
    wrist_back: float = 0.0  #: behind the IK link, along the approach axis
    wrist_side: float = 0.15  #: beside it, along the link's x axis
    wrist_ahead: float = 0.3  #: the point it looks at, ahead of the link


def placement(overrides: dict[str, float]) -> CameraPlacement:
    """The default placement with a robot's ``cameras:`` overrides."""
    return replace(CameraPlacement(), **overrides)


def check_cameras(names: tuple[str, ...]) -> tuple[str, ...]:
    """``names`` if every one is a known camera.

    Raises:
        ValueError: an unknown camera (lists the known ones).
    """
    unknown = [n for n in names if n not in CAMERAS]
    if unknown:
        raise ValueError(f"unknown camera(s) {', '.join(unknown)}; available: "
                         f"{', '.join(CAMERAS)}")
    return tuple(names)


def render(world, name: str, size: int = DEFAULT_SIZE) -> np.ndarray:
    """An RGB image (size × size × 3, uint8) from camera ``name``."""
    c, robot = world.client, world.robot
    at = placement(robot.config.cameras)
    if name == "front":
        target = world.object_rest_position
        view = pb.computeViewMatrixFromYawPitchRoll(target.tolist(), at.front_distance,
                                                    at.front_yaw, at.front_pitch, 0, 2,
                                                    physicsClientId=c)
    else:
        state = pb.getLinkState(robot.body, robot.ik_link, computeForwardKinematics=True,
                                physicsClientId=c)
        rotation = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        forward, side = rotation[:, 2], rotation[:, 0]  # approach axis, palm normal
        # Behind and beside the end effector, looking past it: TinyRenderer crashes or hangs
        # with the eye inside or right next to the robot's own meshes.
        eye = np.array(state[4]) - at.wrist_back * forward + at.wrist_side * side
        target = np.array(state[4]) + at.wrist_ahead * forward
        view = pb.computeViewMatrix(eye.tolist(), target.tolist(), side.tolist(),
                                    physicsClientId=c)
    projection = pb.computeProjectionMatrixFOV(60, 1.0, 0.05, 3.0, physicsClientId=c)
    rgba = pb.getCameraImage(size, size, view, projection, renderer=pb.ER_TINY_RENDERER,
                             physicsClientId=c)[2]
    return np.reshape(np.asarray(rgba, dtype=np.uint8), (size, size, 4))[:, :, :3]
