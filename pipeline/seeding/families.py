"""Approach families: where a genome's fingers come from at waypoint 2, the grasp.

A family is read off the genome itself (its waypoint-2 orientation and the robot's approach
axis), so any genome, drawn or mutated, has one, and what a search learns of the families needs
no record beyond the genomes it evaluated:

* ``top``: the fingers point within ``TOP_DEG`` of straight down;
* ``end``: otherwise, coming in along the object's long horizontal axis (within ``END_DEG``;
  only for an elongated footprint, ``long_axis``);
* ``oblique``: otherwise, more than ``SIDE_DEG`` below the horizontal;
* ``side``: the rest (nearly horizontal, or from below).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from pipeline.sim.controller import EULER_BOUND
from pipeline.sim.robot_config import RobotConfig

FAMILY_NAMES = ("top", "oblique", "side", "end")
TOP_DEG = 30.0  #: ° from straight down within which an approach is ``top``
SIDE_DEG = 30.0  #: ° below the horizontal under which an approach is ``side``
END_DEG = 30.0  #: ° from the long axis (horizontal part) within which it is ``end``
ELONGATED = 1.5  #: a footprint whose principal spreads differ by this factor has a long axis


def long_axis(points: np.ndarray) -> np.ndarray | None:
    """The unit horizontal long axis of the object's surface ``points`` (n, 3) (world frame),
    or None for a footprint that is not elongated (a ball, a can standing up)."""
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    spreads, axes = np.linalg.eigh(np.cov(xy.T))
    if spreads[1] < ELONGATED**2 * max(spreads[0], 1e-12):
        return None
    return np.array([*axes[:, 1], 0.0])


def approach_directions(genomes: np.ndarray, cfg: RobotConfig) -> np.ndarray:
    """(n, 3) world directions the fingers point at waypoint 2 of each genome (n, genome_size);
    the robot's approach axis is its ``grasp:`` block's, else the object prior's."""
    axis = cfg.grasp.approach_axis if cfg.grasp is not None else cfg.approach_axis
    if axis is None:
        raise ValueError(f"{cfg.name} declares no approach axis (grasp: or approach_axis:)")
    eulers = np.clip(np.asarray(genomes, float), -1.0, 1.0)[:, 9:12] * EULER_BOUND
    # pybullet's getQuaternionFromEuler (decode) is scipy's extrinsic "xyz".
    return Rotation.from_euler("xyz", eulers).apply(np.asarray(axis, float))


def _downward(direction: np.ndarray) -> np.ndarray:
    """(n,) cosine of the angle between each approach ``direction`` (n, 3) and straight down."""
    direction = np.asarray(direction, float)
    return -direction[:, 2] / np.linalg.norm(direction, axis=1)


def tilt_degrees(direction: np.ndarray) -> np.ndarray:
    """(n,) angle in degrees between each approach ``direction`` (n, 3) and straight down."""
    return np.degrees(np.arccos(np.clip(_downward(direction), -1.0, 1.0)))


def classify(direction: np.ndarray, axis: np.ndarray | None) -> np.ndarray:
    """(n,) index into ``FAMILY_NAMES`` of approach ``direction`` (n, 3), world frame, for an
    object of long horizontal ``axis`` (None: not elongated)."""
    direction = np.asarray(direction, float)
    down = _downward(direction)
    family = np.where(down >= np.cos(np.radians(TOP_DEG)), 0,
                      np.where(down >= np.sin(np.radians(SIDE_DEG)), 1, 2))
    if axis is not None:
        flat = direction[:, :2] / np.maximum(np.linalg.norm(direction[:, :2], axis=1),
                                             1e-9)[:, None]
        along = np.abs(flat @ np.asarray(axis, float)[:2]) >= np.cos(np.radians(END_DEG))
        family = np.where((family != 0) & along, 3, family)
    return family


def approach_families(genomes: np.ndarray, cfg: RobotConfig,
                      axis: np.ndarray | None) -> np.ndarray:
    """(n,) index into ``FAMILY_NAMES`` of each genome; ``axis`` the object's ``long_axis``."""
    return classify(approach_directions(genomes, cfg), axis)
