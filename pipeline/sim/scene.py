"""The grasping scene: plane, table, the settled object and the robot, in one pybullet client.

Reset strategy (SPEC §10, measured again in ``tests/sim/test_determinism.py`` and
``benchmarks/bench_eval.py``): ``restoreState`` is cheap but not bit-deterministic — contact and
solver warm-start state survive it — so the default rebuilds the world from scratch before every
evaluation, with the object placed at the resting pose recorded at ingestion (no settling).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet_data

from pipeline.sim.bullet import pb
from pipeline.sim.fidelity import FULL, FULL_SOLVER_ITERATIONS, Fidelity
from pipeline.sim.robot_config import SIM_HZ, RobotConfig
from pipeline.sim.robots import Robot, load_robot

PLANE_Z = -1.0  #: (ref) floor height
TABLE_HALF_EXTENTS = (0.9, 0.4, 0.00625)  #: (ref) table top 1.8 × 0.8 m
TABLE_CENTRE_XY = (0.0, 0.2)  #: (ref)
TABLE_FRICTION = 1.0  #: (ref)
OBJECT_FRICTION = {"lateralFriction": 0.5, "spinningFriction": 0.01, "rollingFriction": 0.001}
RESET_MODES = ("rebuild", "restore")


@dataclass(frozen=True)
class ObjectAsset:
    """A simulation-ready object, as written by the ingest stage."""

    name: str
    urdf: Path
    rest_orientation: tuple[float, float, float, float]  #: xyzw quaternion on the table
    rest_height: float  #: COM height above the table top when resting, metres
    mass: float
    extents: tuple[float, float, float]


def object_rest_position(cfg: RobotConfig, rest_height: float) -> np.ndarray:
    """Where the object's base (its COM frame) sits at the start of every evaluation: at the
    robot's object position on the table, ``rest_height`` above the table top."""
    x, y = cfg.object_position
    return np.array([x, y, cfg.table_top_z + rest_height])


def connect(owner: object) -> int:
    """A headless pybullet client for ``owner``, disconnected by :func:`disconnect` or, at the
    latest, once ``owner`` is garbage-collected: a dropped scene must not keep its memory (a
    process that runs search after search would grow by a few hundred MB each)."""
    client = pb.connect(pb.DIRECT)
    owner._release_client = weakref.finalize(owner, _disconnect, client)
    return client


def disconnect(owner: object) -> None:
    """Disconnect ``owner``'s client now; later calls, and the collection, do nothing (pybullet
    reuses client numbers, so a late second disconnect would close somebody else's)."""
    owner._release_client()


def _disconnect(client: int) -> None:
    if pb.isConnected(client):
        pb.disconnect(client)


def configure_physics(client: int, solver_iterations: int = FULL_SOLVER_ITERATIONS) -> None:
    """Reset the simulation and apply the reference settings (240 Hz, deterministic overlapping
    pairs, gravity); fewer solver iterations only for a reduced-fidelity screen."""
    pb.resetSimulation(physicsClientId=client)
    # (ref) settings; pybullet's defaults for the rest (240 Hz, 50 solver iterations).
    pb.setPhysicsEngineParameter(fixedTimeStep=1.0 / SIM_HZ, deterministicOverlappingPairs=1,
                                 numSolverIterations=solver_iterations, physicsClientId=client)
    pb.setGravity(0, 0, -9.81, physicsClientId=client)
    pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)


def add_floor_and_table(client: int, table_top_z: float) -> tuple[int, int]:
    """Add the floor plane and the table; returns (plane, table) body ids."""
    plane = pb.loadURDF("plane.urdf", [0, 0, PLANE_Z], useFixedBase=True, physicsClientId=client)
    shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=TABLE_HALF_EXTENTS,
                                    physicsClientId=client)
    visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=TABLE_HALF_EXTENTS,
                                  rgbaColor=[0.6, 0.45, 0.3, 1], physicsClientId=client)
    table = pb.createMultiBody(0, shape, visual,
                               [*TABLE_CENTRE_XY, table_top_z - TABLE_HALF_EXTENTS[2]],
                               physicsClientId=client)
    pb.changeDynamics(table, -1, lateralFriction=TABLE_FRICTION, physicsClientId=client)
    return plane, table


def add_object(client: int, asset: ObjectAsset, position, orientation) -> int:
    """Load the object at ``position`` / ``orientation`` with its friction; returns its id."""
    body = pb.loadURDF(str(asset.urdf), position, orientation, useMaximalCoordinates=True,
                       physicsClientId=client)
    pb.changeDynamics(body, -1, **OBJECT_FRICTION, physicsClientId=client)
    return body


@dataclass(frozen=True)
class Perturbation:
    """A changed initial scene, for robustness trials: object pose offsets and friction scale."""

    dx: float = 0.0  #: m
    dy: float = 0.0  #: m
    dyaw: float = 0.0  #: rad about the vertical
    friction_scale: float = 1.0  #: multiplies the object's lateral friction


class World:
    """One pybullet client holding the grasping scene for one robot and one object."""

    def __init__(self, robot_config: RobotConfig, asset: ObjectAsset,
                 reset_mode: str = "rebuild", fidelity: Fidelity = FULL) -> None:
        if reset_mode not in RESET_MODES:
            raise ValueError(f"reset_mode must be one of {RESET_MODES}, got {reset_mode!r}")
        self.robot_config = robot_config
        self.asset = asset
        self.reset_mode = reset_mode
        self.fidelity = fidelity
        self.client = connect(self)
        self._saved_state: int | None = None
        self._twin = None
        self.plane = self.table = self.object = -1
        self.robot: Robot | None = None
        self._build()
        if reset_mode == "restore":
            self._saved_state = pb.saveState(physicsClientId=self.client)

    @property
    def object_rest_position(self) -> np.ndarray:
        return object_rest_position(self.robot_config, self.asset.rest_height)

    def _build(self, perturbation: Perturbation | None = None) -> None:
        cfg, c = self.robot_config, self.client
        configure_physics(c, self.fidelity.solver_iterations)
        self.plane, self.table = add_floor_and_table(c, cfg.table_top_z)
        position, orientation = self.object_rest_position, self.asset.rest_orientation
        if perturbation is not None:
            position = position + [perturbation.dx, perturbation.dy, 0.0]
            yaw = pb.getQuaternionFromEuler([0.0, 0.0, perturbation.dyaw])
            orientation = pb.multiplyTransforms([0, 0, 0], yaw, [0, 0, 0], orientation)[1]
        self.object = add_object(c, self.asset, position, orientation)
        if perturbation is not None:
            pb.changeDynamics(self.object, -1, lateralFriction=OBJECT_FRICTION["lateralFriction"]
                              * perturbation.friction_scale, physicsClientId=c)
        self.robot = load_robot(cfg, c)

    def reset(self, perturbation: Perturbation | None = None) -> None:
        """Put the scene back in its initial state (optionally perturbed) before an evaluation."""
        if self.reset_mode == "restore":
            if perturbation is not None:
                raise ValueError("perturbed resets need reset_mode='rebuild'")
            pb.restoreState(self._saved_state, physicsClientId=self.client)
        else:
            self._build(perturbation)

    def twin(self):
        """The kinematic twin of this world's robot and object (``pipeline.sim.twin``), built
        on first use: look-ahead queries that leave this world's physics untouched."""
        if self._twin is None:
            from pipeline.sim.twin import Twin

            self._twin = Twin(self)
        return self._twin

    def close(self) -> None:
        if self._twin is not None:
            self._twin.close()
            self._twin = None
        disconnect(self)
        self.client = -1

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
