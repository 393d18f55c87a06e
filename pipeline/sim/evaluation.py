"""Evaluate one genome: roll out the controller, detect the first touch, judge the grasp.

One code path serves search (``evaluate``) and replay/export (``evaluate(..., record=True)``
returns the full per-control-step trajectory as well).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from pipeline.sim.bullet import pb
from pipeline.sim.cameras import render
from pipeline.sim.controller import Plan, decode
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL
from pipeline.sim.scene import TABLE_CENTRE_XY, Perturbation, World

SUCCESS_WINDOW = 10  #: N_g: control steps at the end of the episode that must all hold the grasp
HOLD_CONTROL_STEPS = int(SIM_HZ / SIM_STEPS_PER_CONTROL)  #: 1 s extra hold, arm still (ref 24)
PENETRATION_TOLERANCE = 0.005  #: m (ref)
#: m. The collision shapes are convex hulls of the link meshes, a little fatter than the links:
#: at the wrist's joint limits the gripper's hull grazes the forearm's by a fraction of a
#: millimetre, which flagged 38 % of random kuka_wsg50 rollouts. A real self-collision (the
#: gripper driven into the arm, which pybullet does not resolve) goes deeper within steps.
SELF_COLLISION_TOLERANCE = 0.005
CLOSE_TOUCH_FACTOR = 2  #: (ref) contact must come back within 2× the hold after closing starts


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


@dataclass
class EvalResult:
    """Outcome of one evaluation. ``descriptor`` is None when the object was never touched."""

    descriptor: np.ndarray | None
    success: bool
    fitness: float
    energy: float  #: Σ over control steps of Σ |joint torque| (N·m)
    fitness_energy: float  #: normalised energy term in [0, 1]
    fitness_stability: float  #: normalised grasp-stability term in [0, 1]
    valid: bool
    invalid_reason: str | None
    auto_collision: bool
    sim_steps: int
    touch_step: int | None  #: control step of the first touch
    primitive: int
    object_shift_at_touch: float | None  #: m the object moved before the gripper closed
    object_tilt_at_touch: float | None  #: degrees it tilted before the gripper closed
    trajectory: dict | None = field(default=None, repr=False)

    @property
    def touched(self) -> bool:
        return self.descriptor is not None

    def to_dict(self) -> dict:
        out = asdict(self)
        out.pop("trajectory")
        if self.descriptor is not None:
            out["descriptor"] = [float(x) for x in self.descriptor]
        return out


class _Recorder:
    """Collects per-control-step arrays for replay and export."""

    def __init__(self) -> None:
        self.rows: dict[str, list] = {}

    def add(self, **values) -> None:
        for key, value in values.items():
            self.rows.setdefault(key, []).append(np.asarray(value, dtype=float))

    def arrays(self) -> dict:
        return {key: np.stack(value) for key, value in self.rows.items()}



def _tilt_degrees(q0, q1) -> float:
    z0 = np.array(pb.getMatrixFromQuaternion(q0)).reshape(3, 3)[:, 2]
    z1 = np.array(pb.getMatrixFromQuaternion(q1)).reshape(3, 3)[:, 2]
    return float(np.degrees(np.arccos(np.clip(z0 @ z1, -1.0, 1.0))))


def _world_to_local(point, frame_pos, frame_quat) -> np.ndarray:
    inv_pos, inv_quat = pb.invertTransform(frame_pos, frame_quat)
    return np.array(pb.multiplyTransforms(inv_pos, inv_quat, point, [0, 0, 0, 1])[0])


def evaluate(world: World, genome: np.ndarray, *, schedule: str = "interpolate",
             record: bool = False, limits: PlausibilityLimits = PlausibilityLimits(),
             perturbation: Perturbation | None = None, cameras: tuple[str, ...] = (),
             image_size: int = 128) -> EvalResult:
    """Reset the world, roll out ``genome`` and return the result.

    With ``record``, the result carries the trajectory at the control rate, plus one RGB image
    per step for each of ``cameras`` (rendering does not touch the physics).
    """
    world.reset(perturbation)
    c, robot, cfg = world.client, world.robot, world.robot_config
    body, obj, table, plane = robot.body, world.object, world.table, world.plane
    waypoints = decode(genome, cfg)
    close_targets = robot.close_targets[waypoints.primitive]
    n_ctrl = cfg.control_steps
    ee0 = pb.getLinkState(body, robot.ik_link, computeForwardKinematics=True, physicsClientId=c)
    plan = Plan(waypoints, np.array(ee0[4]), np.array(ee0[5]), n_ctrl, cfg, schedule)
    obj_pos0, obj_quat0 = pb.getBasePositionAndOrientation(obj, physicsClientId=c)
    rest_z = obj_pos0[2]
    controlled = robot.arm_joints + robot.hand_joints
    arm_idx = [robot.movable_joints.index(j) for j in robot.arm_joints]
    ik_rest = list(cfg.ik_rest_pose)
    max_joint_speed = limits.joint_speed_factor * cfg.arm_max_velocity
    table_centre = TABLE_CENTRE_XY
    rec = _Recorder() if record else None

    def command_hand(targets) -> None:
        for j, q in zip(robot.hand_joints, targets, strict=True):
            pb.setJointMotorControl2(body, j, pb.POSITION_CONTROL, targetPosition=float(q),
                                     force=cfg.finger_force, maxVelocity=cfg.finger_max_velocity,
                                     physicsClientId=c)

    def command_arm(targets) -> None:
        for j, q, f in zip(robot.arm_joints, targets, cfg.arm_forces, strict=True):
            pb.setJointMotorControl2(body, j, pb.POSITION_CONTROL, targetPosition=float(q),
                                     force=f, maxVelocity=cfg.arm_max_velocity,
                                     physicsClientId=c)

    command_hand(robot.open_targets)

    energy = 0.0
    touch_step: int | None = None
    descriptor = None
    shift = tilt = None
    closed = False
    hold_until = -1
    hold_targets = None
    schedule_step = 0
    object_on_table_at_touch = False
    back_in_contact_step: int | None = None
    # grasp-stability bookkeeping (paper appendix B)
    contact_steps = 0
    continuous = True
    n_continuous = 0
    disc_steps = 0
    robot_pts: list[np.ndarray] = []
    object_pts: list[np.ndarray] = []
    window_ok: list[bool] = []
    invalid_reason: str | None = None
    auto_collision = False
    sim_steps = 0

    def grasp_state() -> tuple[bool, list]:
        """The per-step success conditions (ref ``_get_reward``) and the robot–object contacts."""
        touch = [p for p in pb.getContactPoints(body, obj, physicsClientId=c)
                 if p[3] in robot.contact_links]
        ok = (bool(touch)
              and not pb.getContactPoints(obj, table, physicsClientId=c)
              and not pb.getContactPoints(obj, plane, physicsClientId=c)
              and not pb.getContactPoints(body, table, physicsClientId=c)
              and min(p[8] for p in touch) > -PENETRATION_TOLERANCE
              and pb.getBasePositionAndOrientation(obj, physicsClientId=c)[0][2] > rest_z)
        return ok, touch

    def self_collision() -> bool:
        # One broadphase query around the gripper, then exact checks only for the upper-arm links
        # it returns (most control steps stop at the query).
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

    def implausible() -> str | None:
        lin, ang = pb.getBaseVelocity(obj, physicsClientId=c)
        pos = pb.getBasePositionAndOrientation(obj, physicsClientId=c)[0]
        if not all(math.isfinite(v) for v in (*pos, *lin)):
            return "non-finite object state"
        if lin[2] > limits.object_up_speed:
            return f"object flung upwards at {lin[2]:.2f} m/s"
        spin, speed = math.hypot(*ang), math.hypot(*lin)
        if spin > limits.object_spin:
            return f"object spinning at {spin:.1f} rad/s"
        if speed > limits.object_speed_in_contact and pb.getContactPoints(body, obj,
                                                                          physicsClientId=c):
            return f"object pushed at {speed:.2f} m/s"
        if math.hypot(pos[0] - table_centre[0], pos[1] - table_centre[1]) > limits.scene_radius:
            return "object left the scene"
        fastest = max(abs(s[1]) for s in pb.getJointStates(body, robot.arm_joints,
                                                           physicsClientId=c))
        if fastest > max_joint_speed:
            return f"arm joint at {fastest:.2f} rad/s (limit {cfg.arm_max_velocity})"
        return None

    total_ctrl = n_ctrl + HOLD_CONTROL_STEPS
    for step in range(total_ctrl):
        in_final_hold = step >= n_ctrl
        if in_final_hold:
            if step == n_ctrl:  # the 1 s hold: the arm keeps its pose, the gripper stays shut
                hold_targets = [s[0] for s in pb.getJointStates(body, robot.arm_joints,
                                                                physicsClientId=c)]
            arm_targets = hold_targets
        elif step <= hold_until:
            arm_targets = hold_targets
        else:
            target_pos, target_quat = plan.target(schedule_step)
            schedule_step += 1
            # Rest pose for the arm (ref), current positions for the fingers; IK ignores the
            # lists unless they cover every movable joint (SPEC §10).
            rest_full = [s[0] for s in pb.getJointStates(body, robot.movable_joints,
                                                         physicsClientId=c)]
            for k, i in enumerate(arm_idx):
                rest_full[i] = ik_rest[k]
            solution = pb.calculateInverseKinematics(
                body, robot.ik_link, target_pos.tolist(), target_quat.tolist(),
                lowerLimits=robot.ik_lower, upperLimits=robot.ik_upper,
                jointRanges=robot.ik_ranges, restPoses=rest_full, physicsClientId=c)
            arm_targets = [solution[i] for i in arm_idx]
        command_arm(arm_targets)

        for _ in range(SIM_STEPS_PER_CONTROL):
            pb.stepSimulation(physicsClientId=c)
            sim_steps += 1
            if touch_step is None and not in_final_hold:
                touching = [p for p in pb.getContactPoints(body, obj, physicsClientId=c)
                            if p[3] in robot.contact_links]
                if touching:
                    # Palmar reflex: close now, hold the arm still around the touch.
                    touch_step = step
                    ee = pb.getLinkState(body, robot.ik_link, computeForwardKinematics=True,
                                         physicsClientId=c)
                    descriptor = np.array(ee[4])
                    pos, quat = pb.getBasePositionAndOrientation(obj, physicsClientId=c)
                    shift = float(np.linalg.norm(np.subtract(pos, obj_pos0)))
                    tilt = _tilt_degrees(obj_quat0, quat)
                    object_on_table_at_touch = bool(
                        pb.getContactPoints(obj, table, physicsClientId=c))
                    command_hand(close_targets)
                    closed = True
                    hold_until = step + cfg.hold_control_steps
                    hold_targets = [s[0] for s in pb.getJointStates(
                        body, robot.arm_joints, physicsClientId=c)]
                    arm_targets = hold_targets
                    command_arm(hold_targets)

        torques = pb.getJointStates(body, controlled, physicsClientId=c)
        if not in_final_hold:
            energy += float(sum(abs(s[3]) for s in torques))
        ok, touch = grasp_state()
        reason = implausible()
        if reason is not None:
            invalid_reason = reason
            break
        if self_collision():
            auto_collision = True
            invalid_reason = "auto-collision"
            break
        if touch_step is not None and not in_final_hold:
            if touch:
                contact_steps += 1
                if step > touch_step and back_in_contact_step is None:
                    back_in_contact_step = step
            if continuous and touch:
                n_continuous += 1
                ee = pb.getLinkState(body, robot.ik_link, physicsClientId=c)
                opos, oquat = pb.getBasePositionAndOrientation(obj, physicsClientId=c)
                robot_pts.append(np.mean([_world_to_local(p[5], ee[4], ee[5]) for p in touch], 0))
                object_pts.append(np.mean([_world_to_local(p[6], opos, oquat) for p in touch], 0))
            elif touch_step is not None and not touch:
                continuous = False
            if not continuous:
                disc_steps += 1
        if not in_final_hold and step >= n_ctrl - SUCCESS_WINDOW:
            window_ok.append(ok)
        if rec is not None:
            _record_step(rec, world, arm_targets, closed, ok, touch, step)
            for name in cameras:
                rec.rows.setdefault(f"image_{name}", []).append(render(world, name, image_size))
        if pb.getContactPoints(obj, plane, physicsClientId=c) and touch_step is not None:
            break  # the object is on the floor: the grasp is lost, stop simulating
        if step == n_ctrl - 1 and not (len(window_ok) == SUCCESS_WINDOW and all(window_ok)):
            break  # no grasp at the end of the episode: the 1 s hold cannot change that
        if in_final_hold and step == total_ctrl - 1:
            window_ok.append(ok)

    valid = invalid_reason is None
    success = (valid and touch_step is not None and object_on_table_at_touch
               and len(window_ok) == SUCCESS_WINDOW + 1 and all(window_ok)
               and back_in_contact_step is not None
               and back_in_contact_step - touch_step
               < CLOSE_TOUCH_FACTOR * cfg.hold_control_steps)
    lo, hi = cfg.energy_bounds
    f_energy = (float(np.clip(-energy, lo, hi)) - lo) / (hi - lo)
    f_stability = 0.0
    if success and n_continuous > 0:
        spread = float(np.var(np.array(robot_pts), axis=0).sum()
                       + np.var(np.array(object_pts), axis=0).sum())
        stability = -(spread / (contact_steps * n_continuous) + disc_steps)
        f_stability = (float(np.clip(stability, -n_ctrl, 0.0)) + n_ctrl) / n_ctrl
    fitness = 0.5 * f_energy + 0.5 * f_stability if success else 0.0
    return EvalResult(
        descriptor=descriptor, success=bool(success), fitness=float(fitness),
        energy=energy, fitness_energy=f_energy if success else 0.0,
        fitness_stability=f_stability, valid=valid, invalid_reason=invalid_reason,
        auto_collision=auto_collision, sim_steps=sim_steps, touch_step=touch_step,
        primitive=waypoints.primitive, object_shift_at_touch=shift, object_tilt_at_touch=tilt,
        trajectory=rec.arrays() if rec is not None else None)


def _record_step(rec: _Recorder, world: World, arm_targets, closed: bool, ok: bool, touch,
                 step: int) -> None:
    c, robot = world.client, world.robot
    states = pb.getJointStates(robot.body, robot.movable_joints, physicsClientId=c)
    ee = pb.getLinkState(robot.body, robot.ik_link, computeForwardKinematics=True,
                         physicsClientId=c)
    opos, oquat = pb.getBasePositionAndOrientation(world.object, physicsClientId=c)
    rec.add(control_step=step, joint_positions=[s[0] for s in states],
            joint_velocities=[s[1] for s in states], arm_targets=arm_targets,
            gripper_closed=float(closed), ee_pose=[*ee[4], *ee[5]], object_pose=[*opos, *oquat],
            n_contacts=len(touch), grasp_ok=float(ok))
