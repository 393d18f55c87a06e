"""Object ingestion: a catalogue name or mesh file becomes a cached, simulation-ready asset.

Asset folder (``<cache>/objects/<name>-<key>/``): ``visual.obj``, ``collision.obj`` (one convex
hull per ``o`` group), ``object.urdf`` (COM at the origin, explicit inertia), ``vhacd.log`` and
``manifest.json``, written last: a folder without it is incomplete and is rebuilt.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from pipeline.objects.catalogue import MeshSource, default_density, file_sha256, resolve
from pipeline.objects.geometry import Body, separate_bodies, simplified
from pipeline.objects.mesh import (
    DecompositionParams,
    decompose,
    load_mesh,
    mass_properties,
    params_dict,
    urdf_text,
    write_obj_groups,
)
from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import SIM_HZ, RobotConfig
from pipeline.sim.scene import ObjectAsset, add_floor_and_table, add_object, configure_physics
from pipeline.util.atomic import replace_dir, write_json, write_text
from pipeline.util.errors import UserError
from pipeline.util.paths import cache_dir
from pipeline.util.progress import progress

FORMAT = "object-v1"  #: bump when the asset layout or its computation changes
BUILD = 2  #: the cache key's version of how assets are computed (see ``ingest_object``)
SETTLE_MIN_STEPS = 700  #: (ref) 700 settle steps before the robot is loaded
SETTLE_MAX_SECONDS = 5.0
REST_LINEAR_SPEED = 2e-3  #: m/s
REST_ANGULAR_SPEED = 2e-2  #: rad/s
REST_STEPS = 60  #: consecutive quiet steps (0.25 s) that count as resting
#: A flat, light object (a sponge) can rock on its contacts at 0.03-0.2 rad/s for ever without
#: moving: over its last REST_STEPS steps it moved less than this (m, degrees) counts as at rest.
JITTER_POSITION, JITTER_DEGREES = 1e-3, 1.0
#: Triangles V-HACD and the visual mesh get at most (YCB meshes have 16-30k); a finer mesh is
#: simplified (``pipeline.objects.geometry.simplified``); mass properties use the full mesh.
MAX_FACES = 200_000


def ingest_object(spec: str, *, scale: float = 1.0, mass: float | None = None,
                  density: float | None = None,
                  decomposition: DecompositionParams = DecompositionParams(),
                  robot: RobotConfig | None = None, force: bool = False,
                  log=print) -> dict:
    """Ingest ``spec`` (catalogue name, YCB id or mesh path) and return the asset manifest.

    Raises:
        UserError: any problem with the input, in one line.
    """
    source = resolve(spec)
    checksum = file_sha256(source.path)
    if mass is not None and not (np.isfinite(mass) and mass > 0):
        raise UserError(f"--mass must be a positive number of kg, got {mass}")
    if density is not None and not (np.isfinite(density) and density > 0):
        raise UserError(f"--density must be a positive number of kg/m^3, got {density}")
    chosen_mass = mass if mass is not None else (source.mass if density is None else None)
    chosen_density = density if density is not None else default_density()
    # build 2: convexity from the geometry, hulls capped, huge meshes simplified. Objects built
    # the same either way (every catalogue object) keep their identity; only the cache
    # folder is new, so that a mesh the old rules got wrong is rebuilt.
    key_fields = {"format": FORMAT, "build": BUILD, "sha256": checksum, "scale": scale,
                  "mass": chosen_mass, "density": chosen_density,
                  "decomposition": asdict(decomposition)}
    key = hashlib.sha256(json.dumps(key_fields, sort_keys=True).encode()).hexdigest()[:12]
    folder = cache_dir() / "objects" / f"{source.name}-{key}"
    manifest_path = folder / "manifest.json"
    if manifest_path.exists() and not force:
        manifest = json.loads(manifest_path.read_text())
        log(f"ingest: {source.name} cached at {folder}")
        _warn(manifest.get("warnings", []))
    else:
        manifest = _build(source, folder, checksum, scale, chosen_mass, chosen_density,
                          decomposition, log, replace=force)
    if robot is not None:
        check_fits_workspace(manifest, robot)
    return manifest


def _build(source: MeshSource, folder: Path, checksum: str, scale: float, mass: float | None,
           density: float, decomposition: DecompositionParams, log, replace: bool) -> dict:
    started = time.perf_counter()
    # A progress bar on a terminal: a huge mesh takes a while at each step.
    with progress(total=4, desc=f"ingest {source.name}", unit="step", disable=None,
              leave=False) as bar:
        mesh, notes = load_mesh(source.path, scale)
        warnings = bodies_warning(source.name, separate_bodies(mesh))
        _warn(warnings)
        bar.update()
        # Each process builds in its own staging folder; concurrent ingestions of one object
        # (two workers, two runs) must not delete each other's files.
        staging = folder.with_name(f"{folder.name}.partial-{os.getpid()}")
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
        log(f"ingest: {source.name}: {len(mesh.faces)} triangles, extents "
            f"{np.round(mesh.extents, 3).tolist()} m; convex decomposition (V-HACD)…")
        light = simplified(mesh, MAX_FACES)  # what V-HACD and the visual mesh get
        if light is not mesh:
            notes.append(f"simplified from {len(mesh.faces)} to {len(light.faces)} triangles "
                         f"for the convex decomposition and the visual mesh")
            log(f"ingest: {source.name}: {notes[-1]}")
        hulls = decompose(mesh, decomposition, staging / "vhacd.log", light=light)
        bar.update()
        props = mass_properties(mesh, hulls, mass, density)  # the full mesh: exact
        _write_asset(staging, source.name, mesh, light, hulls, props)
        bar.update()
        manifest = _manifest(source, folder, checksum, scale, mass, mesh, hulls, props, notes,
                             decomposition)
        if warnings:  # only then: the manifests of one-body objects stay as they were
            manifest["warnings"] = warnings
        asset = ObjectAsset(source.name, staging / "object.urdf", (0.0, 0.0, 0.0, 1.0),
                            0.0, props.mass, tuple(manifest["extents"]))
        manifest["resting_pose"] = settle(asset, source.name)
        bar.update()
    manifest["ingest_seconds"] = round(time.perf_counter() - started, 2)
    write_json(staging / "manifest.json", manifest)
    if replace:
        replace_dir(staging, folder)
    else:
        try:
            staging.rename(folder)  # fails if another process put its build there first
        except OSError:
            # Keep that one (identical: same key), whose searches may be loading its files.
            shutil.rmtree(staging, ignore_errors=True)
            manifest = json.loads((folder / "manifest.json").read_text())
    log(f"ingest: {source.name}: {len(hulls)} hulls, mass {props.mass:.3f} kg, rests "
        f"{manifest['resting_pose']['com_height_above_table'] * 100:.1f} cm above the table "
        f"(tilt {manifest['resting_pose']['tilt_degrees']:.1f}°)")
    return manifest


def bodies_warning(name: str, bodies: list[Body]) -> list[str]:
    """The warning for a mesh of several separate bodies (none for one): the simulation
    glues them into one rigid body, which a user who put two parts in one file may not expect.
    """
    if len(bodies) < 2:
        return []
    sizes = [" × ".join(f"{x * 100:.1f}" for x in body.extents) + f" cm ({body.share:.0%})"
             for body in bodies[:4]]
    more = f" and {len(bodies) - 4} more" if len(bodies) > 4 else ""
    return [f"{name}: the mesh holds {len(bodies)} separate bodies ({'; '.join(sizes)}{more} "
            f"of the volume); it is simulated as one rigid body, as if they were glued "
            f"together (give each body its own mesh file to simulate it apart)"]


def _warn(warnings: list[str]) -> None:
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)


def _write_asset(staging: Path, name: str, mesh, light, hulls: list, props) -> None:
    """visual.obj, collision.obj and object.urdf, all centred on the COM (SPEC §10: with the
    COM at the mesh origin, pybullet reports positions 4-12 cm off on these meshes)."""
    for part in (mesh, *hulls) if light is mesh else (mesh, light, *hulls):
        part.apply_translation(-props.com)
    light.export(staging / "visual.obj")
    write_obj_groups(staging / "collision.obj", hulls)
    write_text(staging / "object.urdf", urdf_text(name, props, "visual.obj", "collision.obj"))


def _manifest(source: MeshSource, folder: Path, checksum: str, scale: float,
              mass: float | None, mesh, hulls: list, props, notes: list[str],
              decomposition: DecompositionParams) -> dict:
    return {
        "format": FORMAT, "name": source.name,
        "source": {"spec": str(source.path), "origin": source.origin, "ycb_id": source.ycb_id,
                   "licence": source.licence, "sha256": checksum},
        "scale": scale, "mass": props.mass, "density": props.mass / props.volume,
        "mass_from": "given" if mass is not None else "density",
        "com_in_source_frame": props.com.tolist(), "inertia": props.inertia.tolist(),
        "volume": props.volume, "extents": [float(x) for x in mesh.extents],
        "watertight": bool(mesh.is_watertight), "notes": notes,
        "decomposition": {**params_dict(decomposition), "hulls": len(hulls)},
        "urdf": str(folder / "object.urdf"),
    }


def settle(asset: ObjectAsset, name: str) -> dict:
    """Drop the object on a table (top at z = 0) and record where it comes to rest.

    Raises:
        UserError: it does not come to rest within a few seconds, or falls off the table.
    """
    client = pb.connect(pb.DIRECT)
    try:
        configure_physics(client)
        _, table = add_floor_and_table(client, 0.0)
        body = add_object(client, asset, [0, 0, 0], [0, 0, 0, 1])
        low = pb.getAABB(body, -1, physicsClientId=client)[0][2]
        start = np.array([0.0, 0.2, -low + 0.005])
        pb.resetBasePositionAndOrientation(body, start.tolist(), [0, 0, 0, 1],
                                           physicsClientId=client)
        quiet = 0
        max_steps = int(SETTLE_MAX_SECONDS * SIM_HZ)
        recent: deque = deque(maxlen=REST_STEPS)  #: the last poses
        for step in range(1, max_steps + 1):
            pb.stepSimulation(physicsClientId=client)
            lin, ang = pb.getBaseVelocity(body, physicsClientId=client)
            resting = (np.linalg.norm(lin) < REST_LINEAR_SPEED
                       and np.linalg.norm(ang) < REST_ANGULAR_SPEED)
            quiet = quiet + 1 if resting else 0
            if step >= SETTLE_MIN_STEPS and quiet >= REST_STEPS:
                break
            recent.append(pb.getBasePositionAndOrientation(body, physicsClientId=client))
        else:
            # Only after the speed test failed for the whole time: every object that passes it
            # keeps the resting pose it always had.
            if not _jitters_in_place(recent):
                raise UserError(f"{name} does not come to rest on the table within "
                                f"{SETTLE_MAX_SECONDS:g} s (check its mass, scale and shape)")
        pos, quat = pb.getBasePositionAndOrientation(body, physicsClientId=client)
        if not pb.getContactPoints(body, table, physicsClientId=client) or pos[2] < 0:
            raise UserError(f"{name} rolls off the table instead of coming to rest")
        z_axis = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)[:, 2]
        aabb = pb.getAABB(body, -1, physicsClientId=client)
        return {"orientation": [float(q) for q in quat], "com_height_above_table": float(pos[2]),
                "settle_steps": step, "drift_xy": float(np.linalg.norm(np.subtract(pos[:2],
                                                                                  start[:2]))),
                "tilt_degrees": float(np.degrees(np.arccos(np.clip(z_axis[2], -1, 1)))),
                "resting_extents": [float(b - a) for a, b in zip(*aabb, strict=True)]}
    finally:
        pb.disconnect(client)


def _jitters_in_place(poses: Sequence[tuple]) -> bool:
    """Whether these (position, quaternion) poses all lie within JITTER_POSITION and
    JITTER_DEGREES of the last."""
    if len(poses) < REST_STEPS:
        return False
    positions = np.array([p for p, _ in poses])
    quats = np.array([q for _, q in poses])
    moved = np.linalg.norm(positions - positions[-1], axis=1).max()
    turned = np.degrees(2 * np.arccos(np.clip(np.abs(quats @ quats[-1]), 0.0, 1.0))).max()
    return bool(moved < JITTER_POSITION and turned < JITTER_DEGREES)


def check_fits_workspace(manifest: dict, robot: RobotConfig) -> None:
    """Reject objects larger than the robot's waypoint box."""
    size = np.array(manifest["resting_pose"]["resting_extents"])
    box = robot.workspace.high - robot.workspace.low
    if np.any(size > box):
        raise UserError(
            f"{manifest['name']} is {np.round(size, 3).tolist()} m at rest, larger than the "
            f"{robot.name} workspace {np.round(box, 3).tolist()} m; pass --scale to shrink it")


def asset_from_manifest(manifest: dict) -> ObjectAsset:
    rest = manifest["resting_pose"]
    return ObjectAsset(manifest["name"], Path(manifest["urdf"]), tuple(rest["orientation"]),
                       float(rest["com_height_above_table"]), float(manifest["mass"]),
                       tuple(manifest["extents"]))


def resting_height(manifest: dict) -> float | None:
    """m: how high the ingested object stands on the table, from its visual mesh in the resting
    orientation (``resting_extents`` is pybullet's AABB, which adds the collision margin: about
    1 cm more); None when the mesh cannot be read."""
    import trimesh
    from scipy.spatial.transform import Rotation

    try:
        mesh = trimesh.load(Path(manifest["urdf"]).with_name("visual.obj"), force="mesh")
        rotation = Rotation.from_quat(manifest["resting_pose"]["orientation"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return float(np.ptp(rotation.apply(mesh.vertices)[:, 2]))
