"""Where a robot's arm reaches with the hand pointing down, and what the hand touches there:
the reach and self-collision checks of ``python -m pipeline robot-check``
(``pipeline.sim.robot_probe``).

Why: a search's waypoints lie in the workspace box and its grasps mostly come from above; where
IK cannot put the hand there pointing down, or the rollout's self-collision check fires, every
genome that goes there is wasted, and a robot that cannot pinch at its own object position from
above finds nothing at all. Both are asked of the robot-only kinematic copy
(``pipeline.sim.twin.KinematicArm``, never stepped): targets on a grid of the workspace box and
the grasp centre over the object position, each solved by a few IK iterations from the initial
pose at several yaws about the vertical; at every pose reached, and at the initial pose, the
rollout's own test (``checks.self_collision``) and the gripper/upper-arm link pairs in contact.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from pipeline.sim import checks
from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import RobotConfig
from pipeline.sim.twin import KinematicArm

GRID = (5, 5, 4)  #: targets along x, y, z of the workspace box
TOLERANCE, ANGLE = 0.01, 0.2  #: m, rad: how close to a target counts as reached
IK_ITERATIONS = 10  #: IK solutions chained from the initial pose, each seeded by the last
GRID_YAWS, OBJECT_YAWS = 4, 8  #: yaws about the vertical tried per target (any one reaches)
OBJECT_HEIGHTS = (0.02, 0.05, 0.10, 0.15)  #: m of the grasp centre above the table top
DOWN = np.array([0.0, 0.0, -1.0])


def approach_axis(cfg: RobotConfig) -> np.ndarray:
    """The IK link's axis that points where the hand grasps: ``grasp.approach_axis``, else
    ``approach_axis``, else +z."""
    axis = (cfg.grasp.approach_axis if cfg.grasp is not None
            else cfg.approach_axis or (0.0, 0.0, 1.0))
    return np.asarray(axis, float) / np.linalg.norm(axis)


def grasp_centre(cfg: RobotConfig) -> np.ndarray:
    """Where the hand pinches, in the IK link's frame (its origin when the YAML says not)."""
    centre = cfg.grasp.centre if cfg.grasp is not None else cfg.grasp_centre
    return np.zeros(3) if centre is None else np.asarray(centre, float)


def pointing_down(cfg: RobotConfig, yaw: float) -> Rotation:
    """The IK link's orientation with its approach axis pointing down and its closing axis
    (another axis normal to the approach where there is none) horizontal at ``yaw``."""
    a = approach_axis(cfg)
    if cfg.grasp is not None:
        b = np.asarray(cfg.grasp.closing_axis, float)
    else:
        b = np.eye(3)[int(np.argmin(np.abs(a)))]
    b = b - (b @ a) * a
    b /= np.linalg.norm(b)
    side = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    world = np.stack([DOWN, side, np.cross(DOWN, side)], axis=1)
    link = np.stack([a, b, np.cross(a, b)], axis=1)
    return Rotation.from_matrix(world @ link.T)


class ArmProbe:
    """The robot alone (``KinematicArm``), hand open: IK chained from the initial pose, and
    the link pairs in contact where it got."""

    def __init__(self, cfg: RobotConfig) -> None:
        self.cfg, self.arm = cfg, KinematicArm(cfg)
        robot = self.arm.robot
        self.lower = np.array(robot.ik_lower)[robot.arm_ik_index]
        self.upper = np.array(robot.ik_upper)[robot.arm_ik_index]

    def solve(self, position: np.ndarray, rotation: Rotation) -> tuple[bool, float]:
        """Whether IK puts the IK link at the pose (within ``TOLERANCE``/``ANGLE``), joints
        kept inside their limits as the simulated arm is; and the distance left."""
        quaternion = rotation.as_quat()
        self.arm.set_arm(self.cfg.initial_arm_positions)
        for _ in range(IK_ITERATIONS):
            self.arm.set_arm(np.clip(self.arm.ik(position, quaternion), self.lower, self.upper))
            if self.arm.reaches(position, quaternion, TOLERANCE, ANGLE):
                return True, self.miss(position)
        return False, self.miss(position)

    def miss(self, position: np.ndarray) -> float:
        state = pb.getLinkState(self.arm.robot.body, self.arm.robot.ik_link,
                                computeForwardKinematics=True, physicsClientId=self.arm.client)
        return round(float(np.linalg.norm(np.subtract(state[4], position))), 4)

    def set_hand(self, targets: np.ndarray) -> None:
        robot = self.arm.robot
        pb.resetJointStatesMultiDof(robot.body, robot.hand_joints, [[float(q)] for q in targets],
                                    [[0.0]] * len(targets), physicsClientId=self.arm.client)

    def rollout_check(self) -> bool:
        """``checks.self_collision`` here (its broadphase brought up to date first: the copy
        is never stepped)."""
        pb.performCollisionDetection(physicsClientId=self.arm.client)
        return checks.self_collision(self.arm)

    def contacts(self, pairs: list[tuple[int, int]], below: float) -> list[tuple[int, int, float]]:
        """The ``pairs`` of links closer than ``below`` (m; negative: penetrating)."""
        c, body = self.arm.client, self.arm.robot.body
        boxes = {link: pb.getAABB(body, link, physicsClientId=c)
                 for link in {link for pair in pairs for link in pair}}
        out = []
        for a, b in pairs:
            (alo, ahi), (blo, bhi) = boxes[a], boxes[b]
            if not all(alo[k] <= bhi[k] and blo[k] <= ahi[k] for k in range(3)):
                continue
            points = pb.getClosestPoints(body, body, 0.0, linkIndexA=a, linkIndexB=b,
                                         physicsClientId=c)
            depth = min((p[8] for p in points), default=np.inf)
            if depth < below:
                out.append((a, b, round(float(depth), 4)))
        return out

    def close(self) -> None:
        self.arm.close()


def workspace_grid(cfg: RobotConfig) -> np.ndarray:
    """(n, 3) IK-link targets on a ``GRID`` lattice of the workspace box, corners included."""
    low, high = cfg.workspace.low, cfg.workspace.high
    axes = [np.linspace(low[k], high[k], n) for k, n in enumerate(GRID)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _first_yaw(probe: ArmProbe, point: np.ndarray, yaws: int,
               offset: np.ndarray) -> tuple[float | None, float, np.ndarray]:
    """(the first yaw at which the IK link, ``offset`` short of ``point``, is reached, or None;
    the distance left at the best yaw; the IK-link target at the yaw returned or the best)."""
    best = (np.inf, point)
    for yaw in np.arange(yaws) * 2.0 * np.pi / yaws:
        rotation = pointing_down(probe.cfg, yaw)
        target = point - rotation.apply(offset)
        reached, miss = probe.solve(target, rotation)
        if reached:
            return round(float(yaw), 4), miss, target
        best = min(best, (miss, target), key=lambda b: b[0])
    return None, best[0], best[1]


def _object_reach(probe: ArmProbe) -> list[dict]:
    """The grasp centre over the object position, at each of ``OBJECT_HEIGHTS``."""
    cfg = probe.cfg
    out = []
    for height in OBJECT_HEIGHTS:
        point = np.array([*cfg.object_position, cfg.table_top_z + height])
        yaw, miss, target = _first_yaw(probe, point, OBJECT_YAWS, grasp_centre(cfg))
        inside = bool(np.all((target >= cfg.workspace.low) & (target <= cfg.workspace.high)))
        out.append({"height": height, "pinch_point": point.round(5), "reached": yaw is not None,
                    "yaw": yaw, "miss_m": miss, "ik_link_target": target.round(4),
                    "in_workspace": inside})
    return out


def _pairs(probe: ArmProbe) -> tuple[list, list]:
    """(gripper × upper-arm pairs, the rollout's; every pair of links not parent and child)."""
    robot, c = probe.arm.robot, probe.arm.client
    n = pb.getNumJoints(robot.body, physicsClientId=c)
    parent = {j: pb.getJointInfo(robot.body, j, physicsClientId=c)[16] for j in range(n)}
    rollout = [(g, a) for g in robot.gripper_links for a in sorted(robot.upper_arm_links)]
    every = [(a, b) for a in range(-1, n) for b in range(a + 1, n) if parent[b] != a]
    return rollout, every


def _named(contacts, names: dict[int, str]) -> list[dict]:
    return [{"links": [a, b], "names": [names[a], names[b]], "distance": d}
            for a, b, d in contacts]


def _at_rest(probe: ArmProbe, rollout_pairs: list, every_pair: list,
             names: dict[int, str]) -> tuple[list[dict], dict]:
    """At the initial pose, hand open and closed on each primitive: the rollout's verdict and
    the gripper/upper-arm pairs deeper in contact than its tolerance; and every pair of links
    touching at all, by pair (its deepest distance, and with which hand)."""
    robot, depth = probe.arm.robot, -checks.SELF_COLLISION_TOLERANCE
    initial, touching = [], {}
    hands = [("open", robot.open_targets)] + [
        (f"closed {k}", row) for k, row in enumerate(robot.close_targets)]
    for label, targets in hands:
        probe.arm.set_arm(probe.cfg.initial_arm_positions)
        probe.set_hand(targets)
        initial.append({"hand": label, "rollout_check": probe.rollout_check(),
                        "contacts": _named(probe.contacts(rollout_pairs, depth), names)})
        for a, b, d in probe.contacts(every_pair, 0.0):
            if (a, b) not in touching or d < touching[a, b][0]:
                touching[a, b] = (d, label)
    probe.set_hand(robot.open_targets)
    return initial, touching


def _grid_reach(probe: ArmProbe, rollout_pairs: list) -> tuple[list[dict], dict]:
    """Each grid target, reached or not; at those reached, how many the rollout's check flags
    and which gripper/upper-arm pairs are in contact (poses, deepest distance)."""
    depth = -checks.SELF_COLLISION_TOLERANCE
    points, poses, colliding, pairs = [], 0, 0, {}
    for point in workspace_grid(probe.cfg):
        yaw, miss, _ = _first_yaw(probe, point, GRID_YAWS, np.zeros(3))
        points.append({"target": point.round(4), "reached": yaw is not None, "yaw": yaw,
                       "miss_m": miss})
        if yaw is None:
            continue
        poses += 1
        colliding += probe.rollout_check()
        for a, b, d in probe.contacts(rollout_pairs, depth):
            seen = pairs.setdefault((a, b), {"poses": 0, "deepest": 0.0})
            seen["poses"] += 1
            seen["deepest"] = min(seen["deepest"], d)
    return points, {"poses": poses, "colliding": colliding, "pairs": pairs}


def probe_reach(cfg: RobotConfig, names: dict[int, str]) -> tuple[dict, dict]:
    """(reach, self-collision) of robot ``cfg``; ``names``: link index → name."""
    probe = ArmProbe(cfg)
    try:
        rollout_pairs, every_pair = _pairs(probe)
        initial, touching = _at_rest(probe, rollout_pairs, every_pair, names)
        points, grid = _grid_reach(probe, rollout_pairs)
        objects = _object_reach(probe)
    finally:
        probe.close()
    reached = sum(p["reached"] for p in points)
    reach = {"grid": {"shape": list(GRID), "tolerance_m": TOLERANCE, "angle_rad": ANGLE,
                      "yaws": GRID_YAWS, "reached": reached, "total": len(points),
                      "share": round(reached / len(points), 4), "points": points},
             "object": {"position": list(cfg.object_position), "yaws": OBJECT_YAWS,
                        "heights": objects,
                        "reachable": any(h["reached"] for h in objects)}}
    disabled = {tuple(sorted(p)) for p in cfg.disabled_collision_pairs}
    grid["pairs"] = [{"links": [a, b], "names": [names[a], names[b]], **seen}
                     for (a, b), seen in sorted(grid["pairs"].items())]
    collisions = {
        "tolerance_m": checks.SELF_COLLISION_TOLERANCE, "initial": initial, "grid": grid,
        "touching_at_rest": [{"links": [a, b], "names": [names[a], names[b]], "distance": d,
                              "hand": label} for (a, b), (d, label) in sorted(touching.items())],
        "suggested_disabled_collision_pairs": [[a, b] for a, b in sorted(touching)
                                               if (a, b) not in disabled]}
    return reach, collisions
