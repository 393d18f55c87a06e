"""Pose-diverse demonstrations: a validated grasp re-targeted to other object poses.

MimicGen's idea (Mandlekar et al., 2023): a demonstration's object-centric part moves with the
object. A genome is three end-effector waypoints in the world frame; for an object placed at
``pose`` (a :class:`~pipeline.sim.scene.Perturbation`: shift ``dx``, ``dy`` and rotation
``dyaw`` about the vertical, applied to the resting pose exactly as ``World.reset`` applies it),
each waypoint is moved by the same rigid motion, re-encoded as genes (the inverse of
``controller.decode``, clipped to [-1, 1]) and the new genome is simulated at full fidelity
with the object at that pose. Only what grasps there is kept. The start pose of the arm does not
move, and IK finds other joint paths, so transfer is not guaranteed: it is measured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from pipeline.sim.controller import Waypoints, decode
from pipeline.sim.controller import encode as controller_encode
from pipeline.sim.evaluation import EvalResult, evaluate
from pipeline.sim.robot_config import WAYPOINT_GENES, RobotConfig
from pipeline.sim.scene import Perturbation, World
from pipeline.util.errors import UserError
from pipeline.util.stats import wilson_interval

CLIP_TOLERANCE = 1e-9  #: genes beyond ±(1 + this) count as clipped
POSE_STREAM = 0x9053  #: seeds the pose draws apart from the robustness trials' streams


@dataclass(frozen=True)
class PoseRegion:
    """Where re-targeted objects may lie: offsets from the resting pose, uniform in each range."""

    dx: tuple[float, float] = (-0.05, 0.05)  #: m along x
    dy: tuple[float, float] = (-0.05, 0.05)  #: m along y
    dyaw: tuple[float, float] = (-math.pi / 4, math.pi / 4)  #: rad about the vertical

    def __post_init__(self) -> None:
        for name in ("dx", "dy", "dyaw"):
            low, high = getattr(self, name)
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise ValueError(f"pose region {name} must be a finite range low ≤ high, got "
                                 f"{low}:{high}")

    @classmethod
    def parse(cls, text: str) -> PoseRegion:
        """``"dx=-0.05:0.05,dy=-0.05:0.05,dyaw=-0.8:0.8"`` (any subset; the rest default).

        Raises:
            ValueError: an unknown key or a malformed range.
        """
        ranges = {}
        for part in (p for p in text.replace(" ", "").split(",") if p):
            key, _, value = part.partition("=")
            if key not in ("dx", "dy", "dyaw"):
                raise ValueError(f"pose region keys are dx, dy, dyaw; got {key!r}")
            low, sep, high = value.partition(":")
            try:
                ranges[key] = (float(low), float(high)) if sep else (float(low), float(low))
            except ValueError:
                raise ValueError(f"pose region {key} must read low:high, got {value!r}") from None
        return cls(**ranges)

    def sample(self, rng: np.random.Generator, n: int) -> list[Perturbation]:
        """``n`` poses drawn uniformly in the region from ``rng``."""
        return [Perturbation(dx=float(rng.uniform(*self.dx)), dy=float(rng.uniform(*self.dy)),
                             dyaw=float(rng.uniform(*self.dyaw))) for _ in range(n)]

    def contains(self, pose: Perturbation) -> bool:
        return all(lo <= v <= hi for v, (lo, hi) in zip((pose.dx, pose.dy, pose.dyaw),
                                                        (self.dx, self.dy, self.dyaw),
                                                        strict=True))


DEFAULT_REGION = "dx=-0.05:0.05,dy=-0.05:0.05,dyaw=-0.4:0.4"  #: replay --pose-region default


@dataclass(frozen=True)
class PoseOptions:
    """Pose-diverse demonstrations of replay: ``count`` poses (0: none) drawn in ``region``
    with ``seed``, the same set for every validated grasp."""

    count: int = 0
    region: PoseRegion = PoseRegion.parse(DEFAULT_REGION)
    seed: int = 0

    def poses(self) -> list[Perturbation]:
        return sample_poses(self.region, self.count, self.seed)


MAX_POSES = 1000  #: --poses: each pose is one more full evaluation of every kept grasp


def pose_options(count: int, region: str, seed: int) -> PoseOptions:
    """Replay's pose options as its flags give them (``region``: ``PoseRegion.parse``'s text),
    checked.

    Raises:
        UserError: a count outside 0–``MAX_POSES``, a negative seed, a malformed region.
    """
    if not 0 <= count <= MAX_POSES:
        raise UserError(f"--poses must be between 0 and {MAX_POSES}, got {count}")
    if seed < 0:
        raise UserError(f"--pose-seed must be ≥ 0, got {seed}")
    try:
        parsed = PoseRegion.parse(region)
    except ValueError as exc:
        raise UserError(f"--pose-region: {exc}") from None
    return PoseOptions(count, parsed, seed)


def sample_poses(region: PoseRegion, n: int, seed: int) -> list[Perturbation]:
    """The ``n`` poses of seed ``seed``: the same set for every grasp, whichever worker runs it,
    so transfer can be read per grasp and per pose."""
    return region.sample(np.random.default_rng([seed, POSE_STREAM]), n)


def move_waypoints(waypoints: Waypoints, pivot: np.ndarray, pose: Perturbation) -> Waypoints:
    """The waypoints carried along with an object that ``pose`` moves away from its resting
    pose (position ``pivot``): rotated by ``dyaw`` about the vertical through ``pivot``, then
    shifted by (``dx``, ``dy``) — the motion ``World.reset(pose)`` gives the object."""
    turn = Rotation.from_euler("z", pose.dyaw)
    positions = (pivot + turn.apply(waypoints.positions - pivot)
                 + np.array([pose.dx, pose.dy, 0.0]))
    quaternions = (turn * Rotation.from_quat(waypoints.quaternions)).as_quat()
    return Waypoints(positions, quaternions, waypoints.primitive)


def encode(waypoints: Waypoints, cfg: RobotConfig, primitive_gene: float | None = None
           ) -> tuple[np.ndarray, bool]:
    """Genes that ``decode`` turns into ``waypoints`` (``controller.encode``), and whether any
    had to be clipped to [-1, 1] (a waypoint outside the workspace box)."""
    genes = controller_encode(waypoints.positions, waypoints.quaternions, cfg,
                              0.0 if primitive_gene is None else primitive_gene, clip=False)
    # A waypoint on the box's face (a gene of exactly ±1) comes back a rounding error outside.
    clipped = bool(np.any(np.abs(genes) > 1.0 + CLIP_TOLERANCE))
    return np.clip(genes, -1.0, 1.0), clipped


def retarget(genome: np.ndarray, cfg: RobotConfig, pivot: np.ndarray, pose: Perturbation
             ) -> tuple[np.ndarray, bool]:
    """The genome of the same grasp for the object at ``pose`` (its resting position is
    ``pivot``), and whether re-encoding clipped a gene. The grasp primitive is kept."""
    genome = np.asarray(genome, dtype=float)
    moved = move_waypoints(decode(genome, cfg), np.asarray(pivot, dtype=float), pose)
    extra = genome[WAYPOINT_GENES:]  # the hand family's genes (a grasp primitive), kept
    return encode(moved, cfg, float(extra[0]) if extra.size else None)


def transfer_table(keys: list[int], outcomes: list[list[bool]],
                   poses: list[Perturbation]) -> dict:
    """Transfer rates from a grasps × poses matrix of successes: overall (with a 95 % Wilson
    interval), per grasp (by key) and per pose (by index, with the pose)."""
    matrix = np.asarray(outcomes, dtype=bool).reshape(len(keys), len(poses))
    n, k = matrix.size, int(matrix.sum())
    return {"attempts": n, "successes": k, "transfer_rate": k / n if n else None,
            "transfer_ci95": list(wilson_interval(k, n)),
            "per_grasp": {str(key): float(row.mean()) for key, row in zip(keys, matrix,
                                                                          strict=True)},
            "per_pose": [{"index": i, "dx": p.dx, "dy": p.dy, "dyaw": p.dyaw,
                          "rate": float(matrix[:, i].mean()) if len(keys) else None}
                         for i, p in enumerate(poses)]}


@dataclass
class Transferred:
    """One re-targeted grasp at one pose: its genome, whether re-encoding clipped a gene, and
    the full-fidelity evaluation (with the trajectory when recorded)."""

    pose_index: int
    pose: Perturbation
    genome: np.ndarray
    clipped: bool
    result: EvalResult


def transfer(world: World, genome: np.ndarray, poses: list[Perturbation], *,
             record: bool = False, cameras: tuple[str, ...] = (), image_size: int = 128,
             closing: str = "touch") -> list[Transferred]:
    """Re-target ``genome`` to each of ``poses`` and evaluate it there, in ``world``.

    A recorded trajectory starts with the initial state at that pose (``control_step`` −1),
    so exports see each demo's own first observation.
    """
    out = []
    for i, pose in enumerate(poses):
        moved, clipped = retarget(genome, world.robot_config, world.object_rest_position, pose)
        result = evaluate(world, moved, record=record, perturbation=pose, cameras=cameras,
                          image_size=image_size, closing=closing)
        out.append(Transferred(i, pose, moved, clipped, result))
    return out
