"""A self-contained scene in the dataset: object and robot files, every physics setting.

``scene/`` holds the object's URDF, visual mesh and collision hulls, the robot's model file as
loaded (with the meshes it uses, paths made relative), ``scene.json`` (simulation rates and
engine parameters, floor, table, object pose and friction, robot base, joints, initial state,
every ``changeDynamics`` call, disabled collision pairs, motor forces and velocity limits, hand
targets, action layout) and ``replay.py``, a plain-pybullet script that rebuilds the scene from
those files and plays a demo's actions open-loop (``python scene/replay.py --demo demo_0``).

The settings mirror how ``pipeline.sim`` builds a world (``scene.World``, ``robots.load_robot``);
``tests/formats/test_scene.py`` checks that the shipped script replays a demo exactly as
``pipeline.validation.validate.play_actions`` does.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np

SCENE_DIR = "scene"
FORMAT = "qd-grasp-scene-v1"
_MESH_REFS = (re.compile(r"<uri>([^<]+)</uri>"), re.compile(r'filename="([^"]+)"'))
#: folder of copied robot files → (distribution, its licence file): shipped with the copies
LICENCES = {"pybullet_data": ("pybullet", "LICENSE.txt"),
            "example-robot-data": ("example-robot-data", "LICENSE")}


def _copy_licences(robot_dir: Path) -> None:
    from importlib import metadata

    for folder, (distribution, name) in LICENCES.items():
        if not (robot_dir / folder).is_dir():
            continue
        files = [f for f in metadata.distribution(distribution).files or []
                 if f.name == name and "dist-info" in str(f)]
        if files:
            shutil.copyfile(files[0].locate(), robot_dir / folder / name)


def _copy_tree_file(source: Path, robot_dir: Path) -> str:
    """Copy a mesh (and its .mtl) under ``robot_dir``; its path there, relative."""
    text = str(source)
    for marker in ("pybullet_data/", "share/example-robot-data/"):
        if marker in text:
            relative = Path(marker.split("/")[-2]) / text.split(marker, 1)[1]
            break
    else:
        relative = Path("meshes") / source.name
    for path in (source, source.with_suffix(".mtl")):
        if path.exists():
            target = robot_dir / relative.with_suffix(path.suffix)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, target)
    return relative.as_posix()


def copy_robot_model(model: Path, robot_dir: Path) -> Path:
    """Copy the robot's model file and every mesh it references; returns the copy."""
    text = model.read_text()
    for pattern in _MESH_REFS:
        for reference in sorted(set(pattern.findall(text))):
            if Path(reference).is_absolute() and Path(reference).exists():
                text = text.replace(reference, _copy_tree_file(Path(reference), robot_dir))
    target = robot_dir / model.name
    robot_dir.mkdir(parents=True, exist_ok=True)
    target.write_text(text)
    _copy_licences(robot_dir)
    return target


def _dynamics_calls(world) -> list[dict]:
    """The ``changeDynamics`` calls the robot gets after loading, in order (as
    ``pipeline.sim.robots.load_robot`` makes them: the hand's, the arm's, the fingers')."""
    robot, cfg = world.robot, world.robot_config
    calls = [dict(call) for call in robot.hand_dynamics]
    for j, force in zip(robot.arm_joints, cfg.arm_forces, strict=True):
        calls.append({"link": j, "maxJointVelocity": cfg.arm_max_velocity,
                      "jointLimitForce": force})
    calls += [{"link": link, "lateralFriction": cfg.finger_lateral_friction}
              for link in sorted(robot.contact_links)]
    return calls


def _floats(values) -> list:
    return np.asarray(values, dtype=float).tolist()


def scene_description(world, manifest: dict, model_name: str) -> dict:
    """Everything ``replay.py`` needs besides the files (JSON-ready)."""
    from pipeline.sim.bullet import pb
    from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL
    from pipeline.sim.scene import (
        OBJECT_FRICTION,
        PLANE_Z,
        TABLE_CENTRE_XY,
        TABLE_FRICTION,
        TABLE_HALF_EXTENTS,
    )
    from pipeline.util.provenance import package_versions

    cfg, robot = world.robot_config, world.robot
    engine = pb.getPhysicsEngineParameters(physicsClientId=world.client)
    versions = package_versions()
    return {
        "format": FORMAT,
        "simulation": {"sim_hz": SIM_HZ, "sim_steps_per_control": SIM_STEPS_PER_CONTROL,
                       "control_hz": SIM_HZ / SIM_STEPS_PER_CONTROL,
                       "engine": {"fixedTimeStep": 1.0 / SIM_HZ,
                                  "deterministicOverlappingPairs": 1,
                                  "numSolverIterations": engine["numSolverIterations"],
                                  "numSubSteps": engine["numSubSteps"]},
                       "gravity": [0.0, 0.0, engine["gravityAccelerationZ"]],
                       "reset": "rebuild the world before every episode, in this order: "
                                "floor, table, object, robot"},
        "floor": {"urdf": "plane.urdf (pybullet_data)", "position": [0.0, 0.0, PLANE_Z]},
        "table": {"half_extents": list(TABLE_HALF_EXTENTS),
                  "position": [*TABLE_CENTRE_XY, cfg.table_top_z - TABLE_HALF_EXTENTS[2]],
                  "mass": 0.0, "lateralFriction": TABLE_FRICTION},
        "object": {"urdf": "object/object.urdf", "position": _floats(world.object_rest_position),
                   "orientation": _floats(world.asset.rest_orientation),
                   "useMaximalCoordinates": True, "dynamics": dict(OBJECT_FRICTION),
                   "mass": manifest["mass"], "inertia": manifest.get("inertia")},
        "robot": {"model": f"robot/{model_name}", "loader": cfg.family.loader,
                  "useFixedBase": cfg.family.fixed_base,
                  "base_position": _floats(cfg.base_position),
                  "base_orientation": _floats(cfg.base_orientation),
                  "arm_joints": list(robot.arm_joints), "hand_joints": list(robot.hand_joints),
                  "initial_arm_positions": _floats(cfg.initial_arm_positions),
                  "hand_open": _floats(robot.open_targets),
                  "hand_closed": [_floats(t) for t in robot.close_targets],
                  "dynamics": _dynamics_calls(world),
                  "disabled_collision_pairs": [list(p) for p in cfg.disabled_collision_pairs],
                  "motors": {"control": "POSITION_CONTROL",
                             "arm_forces": _floats(cfg.arm_forces),
                             "arm_max_velocity": cfg.arm_max_velocity,
                             "finger_force": cfg.finger_force,
                             "finger_max_velocity": cfg.finger_max_velocity}},
        "action": {"layout": "arm joint position targets (rad) for arm_joints, then gripper "
                             "command: > 0.5 → hand_closed[primitive], else hand_open",
                   "per_control_step": "set the motors, then step sim_steps_per_control times"},
        "sources": {"pybullet": versions.get("pybullet"),
                    "example-robot-data": versions.get("example-robot-data"),
                    "robot_model": cfg.model, "object": manifest.get("source")},
    }


def write_scene(folder: Path, world, manifest: dict) -> Path:
    """Write ``folder/scene/`` (files, ``scene.json``, ``replay.py``); returns that folder."""
    scene = Path(folder) / SCENE_DIR
    urdf = Path(manifest["urdf"])
    (scene / "object").mkdir(parents=True)
    for name in ("object.urdf", "visual.obj", "collision.obj"):
        shutil.copyfile(urdf.with_name(name), scene / "object" / name)
    cfg = world.robot_config
    model = copy_robot_model(cfg.family.model_file(cfg), scene / "robot")
    description = scene_description(world, manifest, model.name)
    (scene / "scene.json").write_text(json.dumps(description, indent=2) + "\n")
    shutil.copyfile(Path(__file__).with_name("outsider_replay.py"), scene / "replay.py")
    return scene
