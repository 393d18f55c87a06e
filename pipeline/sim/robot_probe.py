"""What a robot description does in simulation, measured before a search relies on it.

``check_model`` (``pipeline.sim.robot_check``) refuses indices a model does not have; it cannot
see a description that loads but does not work: fingers too weak to move or too slow to close
while the arm holds, a ``grasp:`` block whose opening is not the fingers', an object position
the arm cannot reach from above, a hand that touches the upper arm at rest. Each of these shows
up an hour into a search as an empty archive. ``probe_robot`` builds the robot over the table as
a rollout does (no object) and measures each: the hand and its opening with real pybullet
stepping (here), reach and self-collision on the robot-only kinematic copy the rollout's
look-ahead uses (``pipeline.sim.reach_grid``); it renders the robot
(``pipeline.sim.robot_picture``) and gives one verdict per check with its usual fix
(``pipeline.sim.robot_verdicts``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from pipeline.sim import motors
from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL, RobotConfig
from pipeline.sim.robots import load_robot, reset_robot_state

CLOSE_SECONDS = 2.0  #: simulated time the hand gets to close (and again to reopen)
REACHED = 0.05  #: a joint within this share of its travel of the target has reached it
MOVED = 0.05  #: a finger that moved less than this share of its travel did not move
FACE_OFFSET = 0.002  #: m in front of a fixed jaw's face where its rays start
#: m along the approach axis from the grasp centre where the opening is measured
DEPTHS = tuple(round(0.01 * k, 3) for k in range(-5, 6))


class Bench:
    """The robot over the table, without an object, built in the order of ``World._build``;
    it quacks like a ``World`` for ``motors`` (``robot``, ``robot_config``, ``client``)."""

    def __init__(self, cfg: RobotConfig) -> None:
        from pipeline.sim.scene import add_floor_and_table, configure_physics, connect

        self.robot_config = cfg
        self.client = connect(self)
        configure_physics(self.client)
        self.plane, self.table = add_floor_and_table(self.client, cfg.table_top_z)
        self.robot = load_robot(cfg, self.client)

    def hand_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities) of the hand joints."""
        states = pb.getJointStates(self.robot.body, self.robot.hand_joints,
                                   physicsClientId=self.client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def names(self, field: int) -> dict[int, str]:
        """Joint index → ``getJointInfo`` text ``field`` (1: the joint's name, 12: its child
        link's; -1: the base link), for reports a person reads."""
        c, body = self.client, self.robot.body
        names = {-1: pb.getBodyInfo(body, physicsClientId=c)[0].decode()}
        for j in range(pb.getNumJoints(body, physicsClientId=c)):
            names[j] = pb.getJointInfo(body, j, physicsClientId=c)[field].decode()
        return names

    def close(self) -> None:
        from pipeline.sim.scene import disconnect

        disconnect(self)
        self.client = -1

    def __enter__(self) -> Bench:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def drive_hand(bench: Bench, target: np.ndarray, travel: np.ndarray) -> dict:
    """Command the hand towards ``target`` while the arm holds its initial pose, for up to
    ``CLOSE_SECONDS``: where each joint got, whether it is within ``REACHED`` of its
    ``travel`` (a joint without travel: of the largest one), when it first got there, and its
    peak speed. Ends early once every joint is there."""
    cfg = bench.robot_config
    tolerance = REACHED * np.where(travel > 0, travel, travel.max(initial=0.0))
    tolerance = np.maximum(tolerance, 1e-6)
    seconds = np.full(len(target), np.nan)
    peak = np.zeros(len(target))
    motors.command_arm(bench, cfg.initial_arm_positions)
    motors.command_hand(bench, target)
    q = bench.hand_state()[0]
    for step in range(0, round(CLOSE_SECONDS * SIM_HZ), SIM_STEPS_PER_CONTROL):
        motors.step(bench, SIM_STEPS_PER_CONTROL)
        q, dq = bench.hand_state()
        peak = np.maximum(peak, np.abs(dq))
        there = np.abs(q - target) <= tolerance
        seconds[there & np.isnan(seconds)] = (step + SIM_STEPS_PER_CONTROL) / SIM_HZ
        if there.all():
            break
    return {"position": q, "reached": np.abs(q - target) <= tolerance, "seconds": seconds,
            "peak_speed": peak}


def probe_hand(bench: Bench, on_closed: Callable[[int], None] | None = None) -> dict:
    """Close the hand in free air from its open targets, one grasp primitive (row of
    ``close_targets``) at a time, then reopen it: per hand joint its targets, where it got,
    whether it got there and how long it took. ``on_closed(k)`` is called with the hand
    closed on primitive ``k`` (the opening is measured there).

    Why: a finger too weak, too slow or blocked by its limits closes on nothing in a rollout,
    whatever the search tries."""
    robot, names = bench.robot, bench.names(1)
    primitives = []
    for k, closed in enumerate(robot.close_targets):
        reset_robot_state(robot, bench.client)
        travel = np.abs(closed - robot.open_targets)
        shut = drive_hand(bench, closed, travel)
        on_table = bool(pb.getContactPoints(robot.body, bench.table,
                                            physicsClientId=bench.client))
        if on_closed is not None:
            on_closed(k)
        reopen = drive_hand(bench, robot.open_targets, travel)
        joints = []
        for i, j in enumerate(robot.hand_joints):
            moved = (None if travel[i] == 0 else
                     round(float((shut["position"][i] - robot.open_targets[i])
                                 / (closed[i] - robot.open_targets[i])), 4))
            joints.append({
                "joint": j, "name": names[j], "open": float(robot.open_targets[i]),
                "closed": float(closed[i]), "closed_at": _round(shut["position"][i]),
                "travel_done": moved, "moved": moved is None or moved >= MOVED,
                "reached": bool(shut["reached"][i]), "seconds": _time(shut["seconds"][i]),
                "peak_speed": _round(shut["peak_speed"][i]),
                "reopened_at": _round(reopen["position"][i]),
                "reopened": bool(reopen["reached"][i]),
                "reopen_seconds": _time(reopen["seconds"][i])})
        primitives.append({"primitive": k, "joints": joints, "touches_table": on_table,
                           "seconds": _slowest(shut), "reopen_seconds": _slowest(reopen)})
    reset_robot_state(robot, bench.client)
    return {"seconds_limit": CLOSE_SECONDS, "reached_tolerance": REACHED,
            "finger_force": bench.robot_config.finger_force,
            "finger_max_velocity": bench.robot_config.finger_max_velocity,
            "arm_max_velocity": bench.robot_config.arm_max_velocity, "primitives": primitives}


def _round(value: float) -> float:
    return round(float(value), 5)


def _time(seconds: float) -> float | None:
    return None if np.isnan(seconds) else round(float(seconds), 4)


def _slowest(drive: dict) -> float | None:
    """When the last joint got there; None when one never did."""
    return None if not drive["reached"].all() else _time(np.nanmax(drive["seconds"]))


def finger_gaps(bench: Bench) -> list[dict]:
    """The gap between the finger surfaces along the ``grasp:`` block's closing axis at each
    of ``DEPTHS`` along its approach axis from its centre, the hand as it is now: two rays
    from the point, one each way along the closing axis, to the first hand link each meets
    (``gap`` None where one meets none). This is how a YAML's ``max_opening`` (open hand,
    depth 0) and ``min_opening`` (closed) are measured."""
    robot, c, grasp = bench.robot, bench.client, bench.robot_config.grasp
    state = pb.getLinkState(robot.body, robot.ik_link, computeForwardKinematics=True,
                            physicsClientId=c)
    position = np.array(state[4])
    rotation = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
    centre, approach, closing = (np.asarray(v, float) for v in
                                 (grasp.centre, grasp.approach_axis, grasp.closing_axis))
    approach, closing = approach / np.linalg.norm(approach), closing / np.linalg.norm(closing)
    length = max(0.3, 2.0 * grasp.max_opening)
    # A fixed jaw's centre is on its face: start just in front of it, outside its hull (a ray
    # that starts inside a shape does not meet it).
    front = -FACE_OFFSET * closing if grasp.fixed_jaw else np.zeros(3)
    starts, ends = [], []
    for depth in DEPTHS:
        start = position + rotation @ (centre + front + depth * approach)
        for sign in (1.0, -1.0):
            starts.append(start.tolist())
            ends.append((start + sign * length * (rotation @ closing)).tolist())
    hits = pb.rayTestBatch(starts, ends, physicsClientId=c)
    hand = set(robot.gripper_links) | set(robot.contact_links)  # a fixed jaw is an arm link
    out = []
    for i, depth in enumerate(DEPTHS):
        sides = [h[2] * length if h[0] == robot.body and h[1] in hand else None
                 for h in hits[2 * i:2 * i + 2]]
        gap = None if None in sides else round(float(sum(sides)), 4)
        out.append({"depth": depth, "gap": gap, "links": [h[1] for h in hits[2 * i:2 * i + 2]]})
    return out


def opening_report(cfg: RobotConfig, open_gaps: list[dict],
                   closed_gaps: list[dict] | None) -> dict:
    """The gap profiles (``finger_gaps``: of the open hand, and of the closed one where its
    fingers got in ``CLOSE_SECONDS``) and, at the grasp centre (depth 0), the measured
    openings beside the YAML's ``max_opening`` / ``min_opening``."""
    def at_centre(gaps: list[dict] | None) -> float | None:
        return None if gaps is None else next(g["gap"] for g in gaps if g["depth"] == 0)

    grasp = cfg.grasp
    return {"depths": list(DEPTHS), "open": open_gaps, "closed": closed_gaps,
            "max_opening": {"declared": grasp.max_opening, "measured": at_centre(open_gaps)},
            "min_opening": {"declared": grasp.min_opening,
                            "measured": at_centre(closed_gaps)},
            "closed_gaps_declared": grasp.closed_gaps is not None}


def probe_robot(name: str, out: Path) -> dict:
    """Every check of robot ``name`` (a name in ``configs/robots/`` or a YAML path); writes
    ``robot_check.png`` and ``robot_check.json`` into ``out`` and returns the report (the
    JSON's content: every number, the verdicts, the robot's content hash).

    Raises:
        UserError: the description fails its schema or model check (``check_model``).
    """
    from pipeline.sim.reach_grid import probe_reach
    from pipeline.sim.robot_check import check_model, robot_sha256
    from pipeline.sim.robot_picture import render_views, write_png
    from pipeline.sim.robot_verdicts import verdicts, worst
    from pipeline.util.atomic import write_json

    cfg = check_model(name)
    sha = robot_sha256(name)
    with Bench(cfg) as bench:
        gaps: dict[str, list[dict] | None] = {"open": None, "closed": None}
        if cfg.grasp is not None:
            gaps["open"] = finger_gaps(bench)

        def on_closed(k: int) -> None:
            if k == 0 and cfg.grasp is not None:
                gaps["closed"] = finger_gaps(bench)

        hand = probe_hand(bench, on_closed)
        names = bench.names(12)
        image = render_views(bench)
        pinch = pinch_report(cfg, bench)
    opening = (None if cfg.grasp is None
               else opening_report(cfg, gaps["open"], gaps["closed"]))
    reach, collisions = probe_reach(cfg, names)
    report = {"robot": cfg.name, "robot_sha256": sha, "hand": hand, "opening": opening,
              "reach": reach, "self_collision": collisions, "pinch": pinch}
    checks = verdicts(cfg, report)
    report["checks"] = [v.to_dict() for v in checks]
    report["verdict"] = worst(checks)
    out = Path(out)
    report["files"] = {"png": str(out / "robot_check.png"), "json": str(out / "robot_check.json")}
    write_png(out / "robot_check.png", image)
    write_json(out / "robot_check.json", report)
    return report


def pinch_report(cfg: RobotConfig, bench: Bench) -> dict | None:
    """Each grasp primitive's closest tips and the hand's pinch (``pipeline.sim.pinch_probe``);
    None for a hand without grasp primitives or an object-prior layout (a parallel gripper)."""
    from pipeline.sim.pinch_probe import best_pinch, pinch_points

    if not getattr(cfg.hand, "primitives", None) or cfg.grasp is not None or (
            cfg.approach_axis is None or cfg.grasp_centre is None):
        return None
    primitives = pinch_points(bench.robot, bench.client, cfg.hand.fingers, cfg.hand.primitives)
    return {"primitives": primitives,
            "best": best_pinch(primitives, cfg.approach_axis, cfg.grasp_centre)}
