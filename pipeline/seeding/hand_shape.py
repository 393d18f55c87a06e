"""The hand as the object prior sees it, read off the robot's model: its orientation at the start
of an episode, and the points of its open collision shapes.

A hand's ``prior: clear_points`` (IK link frame) are what must stay above the table when an
approach is laid out (``pipeline.seeding.priors``). A robot YAML may list them (the Allegro's
six: thumb tip, fingertips, palm corners); one that does not gets them from its model here: the
corners of every collision box, cylinder and sphere of the open hand and the vertices of its
collision meshes, reduced to their convex hull (the lowest point under any orientation is one of
its vertices).
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import RobotConfig
from pipeline.sim.robots import Robot, load_robot
from pipeline.util.errors import UserError

_CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


def _loaded(cfg: RobotConfig, use) -> object:
    """``use(robot, client)`` on the robot loaded alone in a DIRECT client."""
    client = pb.connect(pb.DIRECT)
    try:
        return use(load_robot(cfg, client), client)
    finally:
        pb.disconnect(client)


def _ik_frame(robot: Robot, client: int) -> tuple[np.ndarray, Rotation]:
    state = pb.getLinkState(robot.body, robot.ik_link, computeForwardKinematics=True,
                            physicsClientId=client)
    return np.array(state[4]), Rotation.from_quat(state[5])


def start_orientation(cfg: RobotConfig) -> Rotation:
    """The IK link's orientation at the start of every episode (the robot's initial pose)."""
    return _loaded(cfg, lambda robot, client: _ik_frame(robot, client)[1])


def _shape_points(shape: tuple) -> np.ndarray:
    """(k, 3) points of one ``getCollisionShapeData`` entry, in its own frame."""
    kind, dims = shape[2], np.asarray(shape[3], float)
    if kind == pb.GEOM_BOX:
        return _CUBE * dims / 2.0
    if kind == pb.GEOM_SPHERE:
        return _CUBE * dims[0]
    if kind in (pb.GEOM_CYLINDER, pb.GEOM_CAPSULE):  # dims: length, radius; axis z
        half = dims[0] / 2.0 + (dims[1] if kind == pb.GEOM_CAPSULE else 0.0)
        return _CUBE * np.array([dims[1], dims[1], half])
    if kind == pb.GEOM_MESH:
        mesh = trimesh.load(shape[4].decode(), force="mesh")
        return np.asarray(mesh.convex_hull.vertices) * dims
    return np.zeros((0, 3))


def open_hand_points(cfg: RobotConfig) -> np.ndarray:
    """(k, 3) convex-hull vertices of the open hand's collision shapes in the IK link's frame.

    Raises:
        UserError: the robot's hand has no collision shape pybullet can describe.
    """
    def measure(robot: Robot, client: int) -> np.ndarray:
        for joint, target in zip(robot.hand_joints, robot.open_targets, strict=True):
            pb.resetJointState(robot.body, joint, float(target), physicsClientId=client)
        origin, frame = _ik_frame(robot, client)
        points = []
        for link in robot.gripper_links:
            # Collision frames are given from the link's inertial frame (state 0-1).
            state = pb.getLinkState(robot.body, link, computeForwardKinematics=True,
                                    physicsClientId=client)
            inertial = Rotation.from_quat(state[1])
            for shape in pb.getCollisionShapeData(robot.body, link, physicsClientId=client):
                local = Rotation.from_quat(shape[6]).apply(_shape_points(shape)) + shape[5]
                points.append(inertial.apply(local) + state[0])
        if not points or not sum(len(p) for p in points):
            raise UserError(f"robot {cfg.name}: its hand has no collision shape to keep above "
                            f"the table; give prior: clear_points in its YAML")
        local = frame.inv().apply(np.concatenate(points) - origin)
        return local[ConvexHull(local).vertices]

    return _loaded(cfg, measure)
