"""Where a multi-finger hand's fingertips meet, read off its model: each grasp primitive's
fingers swept from open to closed, the point where their tips come closest, in the IK link's
frame. That point is the hand's pinch (``prior: pinch_centre``, ``pipeline.seeding.pinch_prior``):
an object there is what the primitive's tips close on, while the palm layout's ``grasp_centre``
is where the whole hand wraps.

Measured on the Allegro by hand first (``benchmarks/results/README.md``, "Pinch centres"): its
index and thumb tips come within 3.4 cm of each other around (0.08-0.09, 0.04, 0.02-0.04) m,
5 cm beyond the palm layout's centre; no other primitive's tips meet outside the fist. The
sweep is kinematic (every joint the same share of its travel, set with ``resetJointState``), so
a hand whose joints close at different speeds meets a little elsewhere in a rollout.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from pipeline.sim.bullet import pb
from pipeline.sim.robots import Robot

SHARES = np.linspace(0.0, 1.0, 51)  #: of each joint's travel from open to closed
#: m: tips that stay further apart than this never pinch anything a search would find
MEET = 0.05


def _children(body: int, client: int) -> dict[int, list[int]]:
    out: dict[int, list[int]] = {}
    for j in range(pb.getNumJoints(body, physicsClientId=client)):
        out.setdefault(pb.getJointInfo(body, j, physicsClientId=client)[16], []).append(j)
    return out


def tip_link(body: int, client: int, joint: int) -> int:
    """The finger's tip: the link of its last actuated ``joint``, or the link fixed beyond it
    (a ``*_tip`` link), followed through fixed joints only."""
    children, link = _children(body, client), joint
    while True:
        fixed = [c for c in children.get(link, [])
                 if pb.getJointInfo(body, c, physicsClientId=client)[2] == pb.JOINT_FIXED]
        if len(fixed) != 1:
            return link
        link = fixed[0]


def _tip_point(body: int, client: int, link: int) -> np.ndarray:
    """World position of the tip link's collision shapes' centre (its origin if it has none)."""
    state = pb.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)
    shapes = pb.getCollisionShapeData(body, link, physicsClientId=client)
    if not shapes:
        return np.array(state[4])
    inertial = Rotation.from_quat(state[1])
    return np.array(state[0]) + inertial.apply(np.mean([s[5] for s in shapes], axis=0))


def pinch_points(robot: Robot, client: int, fingers: dict[str, tuple[str, ...]],
                 primitives: tuple[tuple[str, ...], ...]) -> list[dict]:
    """Per grasp primitive: its fingers, the share of the closing at which their tips are
    closest together (the largest distance between two of them), that distance (m), and the
    tips' centre there (m, IK link frame), rounded to the millimetre."""
    body = robot.body
    index = {pb.getJointInfo(body, j, physicsClientId=client)[1].decode(): j
             for j in range(pb.getNumJoints(body, physicsClientId=client))}
    out = []
    for k, used in enumerate(primitives):
        tips = [tip_link(body, client, index[fingers[f][-1]]) for f in used]
        best = (np.inf, 0.0, np.zeros(3))
        for share in SHARES:
            for joint, a, b in zip(robot.hand_joints, robot.open_targets,
                                   robot.close_targets[k], strict=True):
                pb.resetJointState(body, joint, float(a + share * (b - a)),
                                   physicsClientId=client)
            state = pb.getLinkState(body, robot.ik_link, computeForwardKinematics=True,
                                    physicsClientId=client)
            frame = Rotation.from_quat(state[5]).inv()
            points = frame.apply(np.array([_tip_point(body, client, t) for t in tips])
                                 - state[4])
            spread = max(np.linalg.norm(p - q) for i, p in enumerate(points)
                         for q in points[i + 1:])
            if spread < best[0]:
                best = (spread, share, points.mean(axis=0))
        out.append({"primitive": k, "fingers": list(used),
                    "closing_share": round(float(best[1]), 2), "spread_m": round(float(best[0]), 3),
                    "centre_ik": [round(float(x), 3) for x in best[2]]})
    for joint, a in zip(robot.hand_joints, robot.open_targets, strict=True):
        pb.resetJointState(body, joint, float(a), physicsClientId=client)
    return out


def best_pinch(pinches: list[dict], axis: np.ndarray, grasp_centre: np.ndarray) -> dict | None:
    """The two-finger primitive whose tips come closest (within ``MEET``) in front of the palm
    layout's ``grasp_centre`` along the approach ``axis`` (tips that meet nearer the palm meet
    in the fist, where the palm layout already closes), or None."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    front = float(np.dot(grasp_centre, axis))
    pairs = [p for p in pinches if len(p["fingers"]) == 2 and p["spread_m"] <= MEET
             and float(np.dot(p["centre_ik"], axis)) > front]
    return min(pairs, key=lambda p: p["spread_m"]) if pairs else None
