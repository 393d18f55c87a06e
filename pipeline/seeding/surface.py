"""What both priors need of the resting object: its surface sampled with outward normals, the
collision hulls as half-spaces, and the rejection loop that keeps the first laid-out grasps that
fit (``pipeline.seeding.priors``, ``pipeline.seeding.antipodal``), and a per-candidate cache."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from pipeline.objects.mesh import read_obj_groups
from pipeline.sim.robot_config import RobotConfig
from pipeline.sim.scene import object_rest_position
from pipeline.util.errors import UserError

CANDIDATES = 4000  #: surface points sampled once per object (area-weighted, seed 0)


def outside(points: np.ndarray, planes: list[np.ndarray]) -> np.ndarray:
    """Which points lie outside every convex hull (``ConvexHull.equations`` rows)."""
    inside = np.zeros(len(points), dtype=bool)
    for eq in planes:
        inside |= np.all(points @ eq[:, :3].T + eq[:, 3] <= 0.0, axis=1)
    return ~inside


def oriented_surface(manifest: dict, cfg: RobotConfig) -> tuple[np.ndarray, np.ndarray,
                                                                  list[np.ndarray]]:
    """(points, outward normals, hull planes), world frame, of the resting object: ``CANDIDATES``
    points sampled on the visual mesh (seed 0), normals oriented by the collision hulls (each
    hull's ``ConvexHull.equations``).

    Raises:
        UserError: the asset's meshes are missing.
    """
    folder = Path(manifest["urdf"]).parent
    try:
        mesh = trimesh.load(folder / "visual.obj", force="mesh")
        hulls = read_obj_groups(folder / "collision.obj")
    except (OSError, ValueError) as exc:
        raise UserError(f"the ingested object's meshes in {folder} cannot be read ({exc}); "
                        f"pass --force ingest") from None
    rotation = Rotation.from_quat(manifest["resting_pose"]["orientation"])
    origin = object_rest_position(cfg, float(manifest["resting_pose"]["com_height_above_table"]))
    local, faces = trimesh.sample.sample_surface(mesh, CANDIDATES, seed=0)
    points = rotation.apply(local) + origin
    normals = rotation.apply(mesh.face_normals[faces])
    planes = [ConvexHull(rotation.apply(h.vertices) + origin).equations for h in hulls]
    # Face winding of scanned meshes is not reliable: an outward normal leaves the hulls.
    flip = ~outside(points + 0.005 * normals, planes) & outside(points - 0.005 * normals,
                                                                  planes)
    normals[flip] *= -1.0
    return points, normals, planes


def first_fitting(n: int, rounds: int, draw: Callable[[], tuple],
                  refusal: str | Callable[[], str]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(IK-link positions (n, 3, 3), quaternions (n, 3, 4), candidate index (n,)) of the first
    ``n`` laid-out grasps that fit, by rejection: each ``draw()`` gives (positions, rotations,
    which fit, candidate indices) of a batch.

    Raises:
        UserError: ``refusal`` (or what it returns, for a callable: the reason measured only
            then), when ``rounds`` draws do not give ``n``.
    """
    positions, quaternions, chosen = [], [], []
    for _ in range(rounds):
        links, rot, fits, k = draw()
        positions.append(links[fits])
        quaternions.append(np.repeat(rot.as_quat()[fits, None, :], 3, axis=1))
        chosen.append(k[fits])
        if sum(len(c) for c in chosen) >= n:
            return (np.concatenate(positions)[:n], np.concatenate(quaternions)[:n],
                    np.concatenate(chosen)[:n])
    raise UserError(refusal if isinstance(refusal, str) else refusal())


def cached_rows(cache: np.ndarray, k: np.ndarray, compute: Callable[[int], np.ndarray]
                ) -> np.ndarray:
    """``cache[k]``, computing each row not yet filled (its first value NaN) once, by
    ``compute(i)``: what depends on the candidate alone costs one computation per candidate
    and search, not one per draw, and the values are the ones a draw would compute."""
    for i in np.unique(k[np.isnan(cache[k].reshape(len(k), -1)[:, 0])]):
        cache[i] = compute(int(i))
    return cache[k]
