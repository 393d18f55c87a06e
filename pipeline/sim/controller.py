"""Open-loop waypoint controller: genome → three end-effector waypoints → per-step targets.

Genome θ = (X1, α1, X2, α2, X3, α3[, l_gp]) in [-1, 1]: positions are denormalised into the
robot's workspace box, Euler angles into [-2π, 2π] (ref), and the waypoints are reached at T/3,
2T/3 and T control steps. Two schedules:

* ``interpolate`` (default, the paper): a clamped cubic spline through the start pose and the three
  waypoints for the position (clipped to the box), spherical-linear interpolation for orientation.
* ``piecewise`` (the authors' code): each waypoint is a constant target over its third of the
  episode; only the motors' velocity limit smooths the motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, Slerp

from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import WAYPOINT_GENES, RobotConfig

EULER_BOUND = 6.28  #: (ref) Euler genes span [-6.28, 6.28] rad
SCHEDULES = ("interpolate", "piecewise")


@dataclass(frozen=True)
class Waypoints:
    positions: np.ndarray  #: (3, 3) world positions
    quaternions: np.ndarray  #: (3, 4) xyzw
    primitive: int  #: grasp primitive index (0 for the parallel gripper)


def decode(genome: np.ndarray, cfg: RobotConfig) -> Waypoints:
    """Decode a genome (clipped to [-1, 1]) into waypoints."""
    genes = np.clip(np.asarray(genome, dtype=float), -1.0, 1.0)
    if genes.shape != (cfg.genome_size,):
        raise ValueError(f"genome must have shape ({cfg.genome_size},) for {cfg.name}, "
                         f"got {genes.shape}")
    blocks = genes[:WAYPOINT_GENES].reshape(3, 6)
    positions = cfg.workspace.denormalise(blocks[:, :3])
    eulers = blocks[:, 3:] * EULER_BOUND
    quats = np.array([pb.getQuaternionFromEuler(e.tolist()) for e in eulers])
    return Waypoints(positions, quats, cfg.family.primitive(cfg, genes[WAYPOINT_GENES:]))


def encode(positions: np.ndarray, quaternions: np.ndarray, cfg: RobotConfig,
           primitive_gene: np.ndarray | float = 0.0, clip: bool = True) -> np.ndarray:
    """Genomes whose ``decode`` gives these waypoints: the inverse of ``decode``, clipped to
    [-1, 1] (a position outside the workspace box comes back on its boundary) unless ``clip``
    is false (to see which genes fell outside).

    Args:
        positions: (..., 3, 3) world positions of the three waypoints.
        quaternions: (..., 3, 4) xyzw orientations of the IK link at each waypoint.
        cfg: the robot whose workspace box and genome size apply.
        primitive_gene: the grasp-primitive gene(s) in [-1, 1], for a hand family with one
            (ignored otherwise).

    Returns:
        (..., genome_size) genomes.
    """
    positions, quaternions = np.asarray(positions, float), np.asarray(quaternions, float)
    low, high = cfg.workspace.low, cfg.workspace.high
    unit = 2.0 * (positions - low) / (high - low) - 1.0
    # pybullet's getQuaternionFromEuler is scipy's extrinsic "xyz"; angles come back in
    # [-π, π] (pitch in [-π/2, π/2]), i.e. genes within ±0.5.
    shape = quaternions.shape[:-1]
    eulers = Rotation.from_quat(quaternions.reshape(-1, 4)).as_euler("xyz").reshape(*shape, 3)
    blocks = np.concatenate([unit, eulers / EULER_BOUND], axis=-1)
    genes = blocks.reshape(*blocks.shape[:-2], WAYPOINT_GENES)
    extra = cfg.family.extra_genes(cfg, primitive_gene, genes.shape[:-1])
    genes = np.concatenate([genes, extra], axis=-1)
    return np.clip(genes, -1.0, 1.0) if clip else genes


class Plan:
    """End-effector target as a function of the schedule step (0 … n_steps)."""

    def __init__(self, waypoints: Waypoints, start_position: np.ndarray,
                 start_quaternion: np.ndarray, n_steps: int, cfg: RobotConfig,
                 schedule: str = "interpolate") -> None:
        if schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {schedule!r}")
        self.schedule = schedule
        self.n_steps = n_steps
        self.waypoints = waypoints
        self.knots = np.array([0.0, n_steps / 3.0, 2.0 * n_steps / 3.0, float(n_steps)])
        self.switch = np.linspace(0, n_steps, 4)[1:].astype(int)  # (ref) piecewise switch steps
        self.low, self.high = cfg.workspace.low, cfg.workspace.high
        if schedule == "interpolate":
            # All targets at once: one vectorised spline and slerp call per evaluation.
            points = np.vstack([start_position, waypoints.positions])
            times = np.minimum(np.arange(n_steps + 1) + 1.0, n_steps)  # aim one step ahead
            spline = CubicSpline(self.knots, points, axis=0, bc_type="clamped")
            self._positions = np.clip(spline(times), self.low, self.high)
            rotations = Rotation.from_quat(np.vstack([start_quaternion, waypoints.quaternions]))
            self._quaternions = Slerp(self.knots, rotations)(times).as_quat()

    def target(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        """(position, xyzw quaternion) to aim at during schedule step ``step``."""
        if self.schedule == "piecewise":
            index = min(int(np.searchsorted(self.switch, step, side="right")), 2)
            return self.waypoints.positions[index], self.waypoints.quaternions[index]
        step = min(max(step, 0), self.n_steps)
        return self._positions[step], self._quaternions[step]
