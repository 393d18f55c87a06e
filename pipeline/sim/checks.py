"""The per-step checks of a rollout: touch, grasp, plausibility and self-collision.

Each is a function of the world's current state only (it reads, never changes, the physics), so
a crafted scene tests it directly and the rollout loop reads as a sequence of named checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pipeline.sim.bullet import pb
from pipeline.sim.scene import TABLE_CENTRE_XY

PENETRATION_TOLERANCE = 0.005  #: m (ref)
#: m. The collision shapes are convex hulls of the link meshes, a little fatter than the links:
#: at the wrist's joint limits the gripper's hull grazes the forearm's by a fraction of a
#: millimetre, which flagged 38 % of random kuka_wsg50 rollouts. A real self-collision (the
#: gripper driven into the arm, which pybullet does not resolve) goes deeper within steps.
SELF_COLLISION_TOLERANCE = 0.005


@dataclass(frozen=True)
class PlausibilityLimits:
    """Speeds no real rollout reaches with 0.5 rad/s joints; beyond them physics has blown up.

    SPEC §10: a prototype counted a 'success' where the mug jumped 0.5 m; such rollouts are
    invalid, never successes. Falling off the table (≈ 4 m/s at the floor) stays plausible, so
    the object's speed limit applies upwards and while it touches the robot.
    """

    object_up_speed: float = 1.5  #: m/s
    object_speed_in_contact: float = 2.0  #: m/s
    object_spin: float = 60.0  #: rad/s
    joint_speed_factor: float = 4.0  #: × the arm's velocity limit
    scene_radius: float = 3.0  #: m from the table centre


def _contacts(world, a: int, b: int) -> tuple:
    return pb.getContactPoints(a, b, physicsClientId=world.client)


def gripper_touches(world) -> list:
    """Contact points between the object and the links whose contact counts as a touch."""
    robot = world.robot
    return [p for p in _contacts(world, robot.body, world.object) if p[3] in robot.contact_links]


def object_on_table(world) -> bool:
    """Whether the object touches the table."""
    return bool(_contacts(world, world.object, world.table))


def object_on_floor(world) -> bool:
    """Whether the object touches the floor (it fell off the table)."""
    return bool(_contacts(world, world.object, world.plane))


def grasp_holds(world, touch: list, rest_z: float) -> bool:
    """The per-step success conditions (ref ``_get_reward``), given this step's ``touch``:
    the gripper touches the object without penetrating it, the object touches neither table nor
    floor and is above its resting height, the robot does not touch the table."""
    c, body, obj = world.client, world.robot.body, world.object
    return (bool(touch)
            and not object_on_table(world)
            and not object_on_floor(world)
            and not _contacts(world, body, world.table)
            and min(p[8] for p in touch) > -PENETRATION_TOLERANCE
            and pb.getBasePositionAndOrientation(obj, physicsClientId=c)[0][2] > rest_z)


def self_collision(world) -> bool:
    """Whether a gripper link penetrates an upper-arm link deeper than the tolerance.

    One broadphase query around the gripper, then exact checks only for the upper-arm links it
    returns (most control steps stop at the query).
    """
    c, robot = world.client, world.robot
    body = robot.body
    boxes = [pb.getAABB(body, link, physicsClientId=c) for link in robot.gripper_links]
    low = [min(b[0][k] for b in boxes) for k in range(3)]
    high = [max(b[1][k] for b in boxes) for k in range(3)]
    near = pb.getOverlappingObjects(low, high, physicsClientId=c) or ()
    for a in {link for b, link in near if b == body and link in robot.upper_arm_links}:
        amin, amax = pb.getAABB(body, a, physicsClientId=c)
        for g, (gmin, gmax) in zip(robot.gripper_links, boxes, strict=True):
            if not all(amin[k] <= gmax[k] and gmin[k] <= amax[k] for k in range(3)):
                continue
            if any(p[8] < -SELF_COLLISION_TOLERANCE for p in pb.getClosestPoints(
                    body, body, 0.0, linkIndexA=g, linkIndexB=a, physicsClientId=c)):
                return True
    return False


def implausibility(world, limits: PlausibilityLimits) -> str | None:
    """Why the current state is physically implausible (see :class:`PlausibilityLimits`), or
    None when it is plausible."""
    c, robot, cfg = world.client, world.robot, world.robot_config
    lin, ang = pb.getBaseVelocity(world.object, physicsClientId=c)
    pos = pb.getBasePositionAndOrientation(world.object, physicsClientId=c)[0]
    if not all(math.isfinite(v) for v in (*pos, *lin)):
        return "non-finite object state"
    if lin[2] > limits.object_up_speed:
        return f"object flung upwards at {lin[2]:.2f} m/s"
    spin, speed = math.hypot(*ang), math.hypot(*lin)
    if spin > limits.object_spin:
        return f"object spinning at {spin:.1f} rad/s"
    if speed > limits.object_speed_in_contact and _contacts(world, robot.body, world.object):
        return f"object pushed at {speed:.2f} m/s"
    if math.hypot(pos[0] - TABLE_CENTRE_XY[0], pos[1] - TABLE_CENTRE_XY[1]) > limits.scene_radius:
        return "object left the scene"
    fastest = max(abs(s[1]) for s in pb.getJointStates(robot.body, robot.arm_joints,
                                                       physicsClientId=c))
    if fastest > limits.joint_speed_factor * cfg.arm_max_velocity:
        return f"arm joint at {fastest:.2f} rad/s (limit {cfg.arm_max_velocity})"
    return None
