"""Camera images for demonstrations: pybullet's TinyRenderer (CPU, no display needed).

``front`` looks at the object from in front of the table; ``wrist`` rides with the end effector,
a little behind and beside it, and looks along the gripper's approach axis.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.bullet import pb

CAMERAS = ("front", "wrist")
DEFAULT_SIZE = 128
WRIST_BACK, WRIST_SIDE, WRIST_AHEAD = 0.0, 0.15, 0.3  #: m, wrist camera placement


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
    if name == "front":
        target = world.object_rest_position
        view = pb.computeViewMatrixFromYawPitchRoll(target.tolist(), 0.8, 180, -30, 0, 2,
                                                    physicsClientId=c)
    else:
        state = pb.getLinkState(robot.body, robot.ik_link, computeForwardKinematics=True,
                                physicsClientId=c)
        rotation = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        forward, side = rotation[:, 2], rotation[:, 0]  # approach axis, palm normal
        # Behind and beside the end effector, looking past it: TinyRenderer crashes or hangs
        # with the eye inside or right next to the robot's own meshes.
        eye = np.array(state[4]) - WRIST_BACK * forward + WRIST_SIDE * side
        target = np.array(state[4]) + WRIST_AHEAD * forward
        view = pb.computeViewMatrix(eye.tolist(), target.tolist(), side.tolist(),
                                    physicsClientId=c)
    projection = pb.computeProjectionMatrixFOV(60, 1.0, 0.05, 3.0, physicsClientId=c)
    rgba = pb.getCameraImage(size, size, view, projection, renderer=pb.ER_TINY_RENDERER,
                             physicsClientId=c)[2]
    return np.reshape(np.asarray(rgba, dtype=np.uint8), (size, size, 4))[:, :, :3]
