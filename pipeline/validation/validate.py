"""Replay and validation of success-archive elites: reproduce, record, perturb, label.

Every elite is re-simulated from its genome alone in fresh workers; a grasp that does not
succeed again is dropped and counted. Each kept grasp is re-run ``trials`` times under small
perturbations of the scene (object position and yaw, object friction) and scored by the
fraction that still succeeds.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import h5py
import numpy as np

from pipeline.core.executors import WorldTask
from pipeline.sim import checks, motors
from pipeline.sim.bullet import pb
from pipeline.sim.cameras import check_cameras
from pipeline.sim.evaluation import evaluate
from pipeline.sim.robot_config import SIM_STEPS_PER_CONTROL
from pipeline.sim.scene import Perturbation
from pipeline.util.errors import UserError
from pipeline.validation.poses import PoseOptions, Transferred, transfer

# Thresholds of a "clean" grasp: the object barely moved before the gripper closed (SPEC §10:
# many drill grasps pick up a drill the arm first knocked over).
CLEAN_MAX_SHIFT = 0.01  #: m
CLEAN_MAX_TILT = 10.0  #: degrees


@dataclass(frozen=True)
class RobustnessOptions:
    """Perturbations of the robustness trials (issue defaults)."""

    trials: int = 10
    position_sigma: float = 0.005  #: m, Gaussian on x and y
    yaw_sigma: float = 0.1  #: rad, Gaussian
    friction_range: float = 0.2  #: lateral friction × U(1 - r, 1 + r)
    seed: int = 0
    cameras: tuple[str, ...] = ()  #: images recorded with each kept trajectory
    image_size: int = 128


def robustness_options(trials: int, cameras: str, image_size: int) -> RobustnessOptions:
    """Replay's options as its flags give them (``cameras``: comma-separated names), checked.

    Raises:
        UserError: negative trials, an unknown camera, an image size outside 16–1024.
    """
    if trials < 0:
        raise UserError(f"--robustness-trials must be ≥ 0, got {trials}")
    try:
        names = check_cameras(tuple(n for n in cameras.split(",") if n))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if not 16 <= image_size <= 1024:
        raise UserError(f"--image-size must be between 16 and 1024, got {image_size}")
    return RobustnessOptions(trials=trials, cameras=names, image_size=image_size)


def perturbations(options: RobustnessOptions, key: int) -> list[Perturbation]:
    """The trials of the grasp ``key`` (its cell, or its evaluation number): the same whichever
    worker runs them."""
    rng = np.random.default_rng([options.seed, key])
    return [Perturbation(dx=rng.normal(0, options.position_sigma),
                         dy=rng.normal(0, options.position_sigma),
                         dyaw=rng.normal(0, options.yaw_sigma),
                         friction_scale=rng.uniform(1 - options.friction_range,
                                                    1 + options.friction_range))
            for _ in range(options.trials)]


@dataclass
class ReplayRecord:
    cell: int
    genome: np.ndarray
    reproduced: bool
    result: dict
    trajectory: dict
    robustness: float | None  #: fraction of perturbed trials that succeed (None if dropped)
    key: int = -1  #: the cell of an elite, or the evaluation number of any success
    #: the grasp re-targeted to each pose of ``PoseOptions`` (trajectories of successes only)
    variants: list[Transferred] = field(default_factory=list)
    reused: bool = False  #: validated by the search's own rollout, not simulated again

    @property
    def clean(self) -> bool:
        return is_clean(self.result)


def is_clean(result: dict) -> bool:
    """Whether the object barely moved before the gripper closed (see ``CLEAN_MAX_*``)."""
    shift, tilt = result["object_shift_at_touch"], result["object_tilt_at_touch"]
    return (shift is not None and shift <= CLEAN_MAX_SHIFT
            and tilt is not None and tilt <= CLEAN_MAX_TILT)


def write_grasp(h5: h5py.File, name: str, record: ReplayRecord) -> list[str]:
    """Write a reproduced grasp as group ``name`` of the replay artifact, then each successful
    pose variant as ``<name>_pose<k>`` (sorting right after it); returns the groups written."""
    groups = [name]
    _group(h5, name, record.cell, record.key, record.genome, record.result, record.trajectory,
           record.robustness)
    for variant in record.variants:
        if not variant.result.success:
            continue
        vname = f"{name}_pose{variant.pose_index:03d}"
        pose = variant.pose
        group = _group(h5, vname, record.cell, record.key, variant.genome,
                       variant.result.to_dict(), variant.result.trajectory, None)
        group.attrs["retargeted_from"] = name
        group.attrs["pose"] = np.array([pose.dx, pose.dy, pose.dyaw])
        group.attrs["pose_index"], group.attrs["clipped"] = variant.pose_index, variant.clipped
        groups.append(vname)
    return groups


def _group(h5: h5py.File, name: str, cell: int, key: int, genome, result: dict,
           trajectory: dict, robustness: float | None) -> h5py.Group:
    group = h5.create_group(name)
    group.attrs["cell"], group.attrs["key"], group.attrs["genome"] = cell, key, genome
    group.attrs["fitness"] = result["fitness"]
    group.attrs["descriptor"] = np.asarray(result["descriptor"], float)
    group.attrs["robustness"] = np.nan if robustness is None else robustness
    group.attrs["clean"] = is_clean(result)
    group.attrs["result"] = json.dumps(result)
    for key_, values in trajectory.items():
        group.create_dataset(key_, data=values, compression="gzip")
    return group


class ReplayTask(WorldTask):
    """Items ``(key, cell, genome, recorded)`` → :class:`ReplayRecord`; ``key`` seeds the
    grasp's perturbations (its cell when only elites are replayed, its evaluation number
    otherwise). ``recorded``: the search's own (result dict, trajectory) of this success at
    the paper's physics (``pipeline.core.search_records``), which is the validation; None:
    simulate it."""

    def __init__(self, robot: str, manifest: dict, options: RobustnessOptions,
                 poses: PoseOptions | None = None, closing: str = "touch") -> None:
        super().__init__(robot, manifest, closing=closing)
        self.options, self.poses = options, poses or PoseOptions()

    def run(self, world, items) -> list[ReplayRecord]:
        records = []
        for key, cell, genome, recorded in items:
            if recorded is None:
                result = evaluate(world, genome, record=True, cameras=self.options.cameras,
                                  image_size=self.options.image_size, closing=self.closing)
                success, result_dict, trajectory = (result.success, result.to_dict(),
                                                    result.trajectory)
            else:
                (result_dict, trajectory), success = recorded, True
            robustness, variants = None, []
            if success:
                # A trial only asks "success?": outcome stops give exactly that answer (they
                # stop once success is impossible), at a fraction of the failed trials' cost.
                trials = [evaluate(world, genome, perturbation=p, stopping="outcome",
                                   closing=self.closing).success
                          for p in perturbations(self.options, int(key))]
                robustness = float(np.mean(trials)) if trials else None
                variants = self._variants(world, genome)
            records.append(ReplayRecord(int(cell), np.asarray(genome), success, result_dict,
                                        trajectory, robustness, int(key), variants,
                                        reused=recorded is not None))
        return records

    def _variants(self, world, genome) -> list[Transferred]:
        """The grasp re-targeted to every pose, recorded; failures keep no trajectory."""
        variants = transfer(world, genome, self.poses.poses(), record=True,
                            cameras=self.options.cameras, image_size=self.options.image_size,
                            closing=self.closing)
        for variant in variants:
            if not variant.result.success:
                variant.result.trajectory = None
        return variants


def play_actions(world, actions: np.ndarray, primitive: int, *, reset: bool = True,
                 pose: Perturbation | None = None) -> dict:
    """Open-loop playback of exported actions (arm targets + gripper command) in ``world``.

    Returns the object's final pose and whether the robot still holds it off the table: the
    check a downstream user runs to see that a demonstration's actions reproduce its grasp.
    Only motor commands (the same ``pipeline.sim.motors`` calls as the search) and stepping
    happen per step (the speed benchmark's "bare physics"). A pose-diverse demo plays from its
    ``pose`` (the ``pose`` attribute of its group, as a ``Perturbation``).
    """
    if reset:
        world.reset(pose)
    robot = world.robot
    for arm, closed in zip(actions[:, :-1], actions[:, -1], strict=True):  # gripper last
        motors.command_arm(world, arm)
        motors.command_hand(world, robot.close_targets[primitive] if closed > 0.5
                            else robot.open_targets)
        motors.step(world, SIM_STEPS_PER_CONTROL)
    c = world.client
    position, orientation = pb.getBasePositionAndOrientation(world.object, physicsClientId=c)
    held = (bool(pb.getContactPoints(robot.body, world.object, physicsClientId=c))
            and not checks.object_on_table(world) and not checks.object_on_floor(world))
    return {"held": held, "object_position": position, "object_orientation": orientation,
            "lifted_by": float(position[2] - world.object_rest_position[2])}
