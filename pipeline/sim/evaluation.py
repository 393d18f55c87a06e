"""Evaluate one genome: roll out the controller, detect the first touch, judge the grasp.

One code path serves search (``evaluate``) and replay/export (``evaluate(..., record=True)``
returns the full per-control-step trajectory as well). A rollout is a loop over control steps:
aim the arm (``Rollout.arm_targets``), simulate with the palmar reflex (``Rollout.simulate``),
judge the step (``Rollout.judge``), record it, and stop as soon as the outcome is decided
(``Rollout.decided``, the one place where a rollout ends early; its rules, and the ``stopping``
modes that choose among them, are in ``pipeline.sim.stopping``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from pipeline.sim import checks, motors
from pipeline.sim.bullet import pb
from pipeline.sim.checks import PlausibilityLimits
from pipeline.sim.controller import Plan, decode
from pipeline.sim.fidelity import CLOSINGS
from pipeline.sim.fitness import GraspStability, energy_score, fitness
from pipeline.sim.recording import Recorder
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL
from pipeline.sim.scene import Perturbation, World
from pipeline.sim.stopping import STOPPING, NoTouch, success_impossible

__all__ = ["CLOSINGS", "EvalResult", "PlausibilityLimits", "Rollout", "evaluate"]

SUCCESS_WINDOW = 10  #: N_g: control steps at the end of the episode that must all hold the grasp
HOLD_CONTROL_STEPS = int(SIM_HZ / SIM_STEPS_PER_CONTROL)  #: 1 s extra hold, arm still (ref 24)
CLOSE_TOUCH_FACTOR = 2  #: (ref) contact must come back within 2× the hold after closing starts
#: When the palmar reflex closes the hand after the first touch: at the next control-step
#: boundary (the default: every motor command then falls on a control step, so a demonstration's
#: 24 Hz actions replay it exactly), or at the very simulation step of the touch (the rule before
#: 2026-12; ``benchmarks/reflex_timing.py`` compares the two).
REFLEX_TIMINGS = ("control_step", "sim_step")
#: Raised whenever a change gives some genome another result. Every stage that evaluates records
#: it, so a run folder (or a kept study run) made by an older evaluation is never mixed with new
#: results: 1 = the reflex at the touch's simulation step; 2 = on the next control step; 3 = the
#: stopping modes (pipeline.sim.stopping): a touched rollout simulates its whole 1 s hold in
#: the exact mode (a self-collision there makes it non-eligible), an untouched one ends once no
#: touch can happen (sim_steps, energy and the invalid count differ from version 2).
EVALUATION_VERSION = 3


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
        """The result as JSON-able values, without the trajectory."""
        out = asdict(self)
        out.pop("trajectory")
        if self.descriptor is not None:
            out["descriptor"] = [float(x) for x in self.descriptor]
        return out


@dataclass(frozen=True)
class Touch:
    """The first touch: when, where (the descriptor), and how the object stood then."""

    step: int  #: control step
    descriptor: np.ndarray  #: end-effector position
    object_shift: float  #: m the object had moved since the start
    object_tilt: float  #: degrees it had tilted
    object_on_table: bool


def _tilt_degrees(q0, q1) -> float:
    z0 = np.array(pb.getMatrixFromQuaternion(q0)).reshape(3, 3)[:, 2]
    z1 = np.array(pb.getMatrixFromQuaternion(q1)).reshape(3, 3)[:, 2]
    return float(np.degrees(np.arccos(np.clip(z0 @ z1, -1.0, 1.0))))


class Rollout:
    """One rollout of a genome in a freshly reset world, advanced one control step at a time."""

    def __init__(self, world: World, genome: np.ndarray, schedule: str,
                 limits: PlausibilityLimits, reflex: str = "control_step",
                 stopping: str = "exact", closing: str = "touch") -> None:
        if closing not in CLOSINGS:
            raise ValueError(f"closing must be one of {CLOSINGS}, got {closing!r}")
        if reflex not in REFLEX_TIMINGS:
            raise ValueError(f"reflex must be one of {REFLEX_TIMINGS}, got {reflex!r}")
        if stopping not in STOPPING:
            raise ValueError(f"stopping must be one of {STOPPING}, got {stopping!r}")
        self.world, self.limits, self.reflex, self.stopping = world, limits, reflex, stopping
        self.no_touch = NoTouch()
        cfg, robot, c = world.robot_config, world.robot, world.client
        self.waypoints = decode(genome, cfg)
        self.n_ctrl = cfg.control_steps
        self.total_steps = self.n_ctrl + HOLD_CONTROL_STEPS
        #: plan step at which an untouched hand closes (None: only a touch closes it)
        self.close_step = None if closing != "waypoint" else (
            cfg.waypoint_close_step or 2 * self.n_ctrl // 3)
        ee0 = pb.getLinkState(robot.body, robot.ik_link, computeForwardKinematics=True,
                              physicsClientId=c)
        self.plan = Plan(self.waypoints, np.array(ee0[4]), np.array(ee0[5]), self.n_ctrl, cfg,
                         schedule)
        self.object_pos0, self.object_quat0 = pb.getBasePositionAndOrientation(
            world.object, physicsClientId=c)
        self.energy = 0.0
        self.touch: Touch | None = None
        self.closed = False
        self.hold_until = -1  #: last control step of the arm's hold around the touch
        self.hold_targets: list[float] | None = None
        self.schedule_step = 0  #: steps of the plan consumed (the plan pauses during the hold)
        self.window_ok: list[bool] = []
        self.invalid_reason: str | None = None
        self.auto_collision = False
        self.sim_steps = 0
        self.stability = GraspStability()
        motors.command_hand(world, robot.open_targets)

    def arm_targets(self, step: int) -> list[float]:
        """The arm's targets for control step ``step``: the plan through IK, or a hold."""
        if self.touch is not None and not self.closed:  # the reflex, on this step's boundary
            self._palmar_reflex(self.touch.step)
        elif not self.closed and self.schedule_step == self.close_step and step < self.n_ctrl:
            self._palmar_reflex(step)  # untouched at waypoint 2: close there all the same
        if step >= self.n_ctrl:  # the final 1 s hold: the arm keeps its pose, the hand shut
            if step == self.n_ctrl:
                self.hold_targets = motors.arm_positions(self.world)
            return self.hold_targets
        if step <= self.hold_until:
            return self.hold_targets
        position, quaternion = self.plan.target(self.schedule_step)
        self.schedule_step += 1
        return motors.arm_ik(self.world, position, quaternion)

    def simulate(self, step: int, arm_targets: list[float]) -> list[float]:
        """One control step of physics with the palmar reflex; returns the arm targets in force
        at its end (the hold, if the reflex fired)."""
        for _ in range(SIM_STEPS_PER_CONTROL):
            pb.stepSimulation(physicsClientId=self.world.client)
            self.sim_steps += 1
            if self.touch is None and step < self.n_ctrl and checks.gripper_touches(self.world):
                self.touch = self._first_touch(step)
                if self.reflex == "sim_step":
                    arm_targets = self._palmar_reflex(step)
        return arm_targets

    def _first_touch(self, step: int) -> Touch:
        """Where and when the gripper first touched the object, and how the object stood."""
        world, c = self.world, self.world.client
        ee = pb.getLinkState(world.robot.body, world.robot.ik_link,
                             computeForwardKinematics=True, physicsClientId=c)
        pos, quat = pb.getBasePositionAndOrientation(world.object, physicsClientId=c)
        return Touch(step, np.array(ee[4]),
                     float(np.linalg.norm(np.subtract(pos, self.object_pos0))),
                     _tilt_degrees(self.object_quat0, quat), checks.object_on_table(world))

    def _palmar_reflex(self, step: int) -> list[float]:
        """Close the hand and hold the arm still around the touch of control step ``step``."""
        world = self.world
        motors.command_hand(world, world.robot.close_targets[self.waypoints.primitive])
        self.closed = True
        self.hold_until = step + world.robot_config.hold_control_steps
        self.hold_targets = motors.arm_positions(world)
        motors.command_arm(world, self.hold_targets)
        return self.hold_targets

    def judge(self, step: int) -> tuple[bool, list]:
        """Account for control step ``step``: energy, validity, grasp stability and the success
        window. Returns (grasp holds, gripper–object contacts)."""
        world = self.world
        in_episode = step < self.n_ctrl
        if in_episode:
            robot = world.robot
            torques = pb.getJointStates(robot.body, robot.arm_joints + robot.hand_joints,
                                        physicsClientId=world.client)
            self.energy += float(sum(abs(s[3]) for s in torques))
        touch = checks.gripper_touches(world)
        ok = checks.grasp_holds(world, touch, self.object_pos0[2])
        self.invalid_reason = checks.implausibility(world, self.limits)
        if self.invalid_reason is None and checks.self_collision(world):
            self.auto_collision, self.invalid_reason = True, "auto-collision"
        if self.invalid_reason is not None:
            return ok, touch
        if self.touch is not None and in_episode:
            self.stability.observe(world, step, self.touch.step, touch)
        # The success window: the episode's last N_g steps, then the end of the 1 s hold.
        if (in_episode and step >= self.n_ctrl - SUCCESS_WINDOW) or step == self.total_steps - 1:
            self.window_ok.append(ok)
        return ok, touch

    @property
    def valid(self) -> bool:
        return self.invalid_reason is None

    def decided(self, step: int) -> bool:
        """Whether the rollout may stop after control step ``step`` (``pipeline.sim.stopping``
        says which mode stops where, and why each stop is sound)."""
        if self.stopping == "never":
            return False
        if self.touch is None:  # a touch counts only within the episode
            return step == self.n_ctrl - 1 or self.no_touch.decided(self, step)
        if self.stopping == "outcome":
            close = CLOSE_TOUCH_FACTOR * self.world.robot_config.hold_control_steps
            return success_impossible(self, step, close)
        return False

    def result(self, trajectory: dict | None = None) -> EvalResult:
        """The rollout's verdict: success (SPEC §3), fitness, descriptor and diagnostics."""
        cfg, touch = self.world.robot_config, self.touch
        back = self.stability.back_in_contact_step
        success = (self.valid and touch is not None and touch.object_on_table
                   and len(self.window_ok) == SUCCESS_WINDOW + 1 and all(self.window_ok)
                   and back is not None
                   and back - touch.step < CLOSE_TOUCH_FACTOR * cfg.hold_control_steps)
        f_energy = energy_score(self.energy, cfg.energy_bounds)
        f_stability = self.stability.score(self.n_ctrl) if success else 0.0
        return EvalResult(
            descriptor=None if touch is None else touch.descriptor, success=bool(success),
            fitness=float(fitness(success, f_energy, f_stability)), energy=self.energy,
            fitness_energy=f_energy if success else 0.0, fitness_stability=f_stability,
            valid=self.valid, invalid_reason=self.invalid_reason,
            auto_collision=self.auto_collision, sim_steps=self.sim_steps,
            touch_step=None if touch is None else touch.step,
            primitive=self.waypoints.primitive,
            object_shift_at_touch=None if touch is None else touch.object_shift,
            object_tilt_at_touch=None if touch is None else touch.object_tilt,
            trajectory=trajectory)


def evaluate(world: World, genome: np.ndarray, *, schedule: str = "interpolate",
             record: bool = False, limits: PlausibilityLimits = PlausibilityLimits(),
             perturbation: Perturbation | None = None, cameras: tuple[str, ...] = (),
             image_size: int = 128, reflex: str = "control_step",
             stopping: str = "exact", closing: str = "touch") -> EvalResult:
    """Reset the world, roll out ``genome`` and return the result.

    With ``record``, the result carries the trajectory at the control rate, plus one RGB image
    per step for each of ``cameras`` (rendering does not touch the physics); with a
    ``perturbation`` too, its first row is the initial state (``control_step`` −1). It ends
    where the rollout stopped (``stopping``, see ``pipeline.sim.stopping``).

    Raises:
        ValueError: the genome has the wrong shape for the robot, or an unknown ``schedule``,
            ``reflex``, ``stopping`` or ``closing``.
    """
    world.reset(perturbation)
    rollout = Rollout(world, genome, schedule, limits, reflex, stopping, closing)
    recorder = Recorder(cameras, image_size) if record else None
    if recorder is not None and perturbation is not None:
        # A perturbed scene is not the reset scene exports read frame 0 from: record its own
        # initial state (control step -1, before any action).
        recorder.record_step(world, -1, motors.arm_positions(world), False, False, [])
    for step in range(rollout.total_steps):
        arm_targets = rollout.arm_targets(step)
        motors.command_arm(world, arm_targets)
        arm_targets = rollout.simulate(step, arm_targets)
        ok, touch = rollout.judge(step)
        if not rollout.valid:
            break
        if recorder is not None:
            recorder.record_step(world, step, arm_targets, rollout.closed, ok, touch)
        if rollout.decided(step):
            break
    return rollout.result(None if recorder is None else recorder.arrays())
