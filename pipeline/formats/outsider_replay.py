"""Rebuild the grasping scene from this dataset's files and replay demos open-loop.

Shipped as ``scene/replay.py`` in every qd-grasp dataset; needs only pybullet (for its
``plane.urdf``), numpy and h5py. It reads ``scene/scene.json`` and the robomimic file
``grasps_robomimic.hdf5`` next to ``scene/`` and, for each demo, rebuilds the world, plays the
demo's actions (un-normalised) and prints whether the object ends up held off the table.

Usage: ``python scene/replay.py [--demo demo_0 ...] [--gui]``

A missing or damaged file, or a demo the file does not hold, is one ``error:`` line on stderr
and exit status 2, before anything is replayed.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import h5py
import numpy as np
import pybullet_data


def _quiet_pybullet():
    """pybullet without the 'build time' banner it prints on stderr at import (an error must
    be the one line there)."""
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return pybullet


pb = _quiet_pybullet()
HERE = Path(__file__).resolve().parent


def build(scene: dict, client: int, pose=None) -> dict:
    """Build floor, table, object and robot (in that order); returns their body ids.

    ``pose`` (dx, dy, dyaw) moves the object from its resting pose, for a pose-diverse demo:
    shifted, and turned about the vertical through its resting position (as qd-grasp does).
    """
    sim, table, obj, robot = scene["simulation"], scene["table"], scene["object"], scene["robot"]
    pb.resetSimulation(physicsClientId=client)
    pb.setPhysicsEngineParameter(**sim["engine"], physicsClientId=client)
    pb.setGravity(*sim["gravity"], physicsClientId=client)
    pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
    plane = pb.loadURDF("plane.urdf", scene["floor"]["position"], useFixedBase=True,
                        physicsClientId=client)
    shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=table["half_extents"],
                                    physicsClientId=client)
    visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=table["half_extents"],
                                  physicsClientId=client)
    table_id = pb.createMultiBody(table["mass"], shape, visual, table["position"],
                                  physicsClientId=client)
    pb.changeDynamics(table_id, -1, lateralFriction=table["lateralFriction"],
                      physicsClientId=client)
    position, orientation = obj["position"], obj["orientation"]
    if pose is not None and any(pose):
        position = [position[0] + pose[0], position[1] + pose[1], position[2]]
        turn = pb.getQuaternionFromEuler([0.0, 0.0, pose[2]])
        orientation = pb.multiplyTransforms([0, 0, 0], turn, [0, 0, 0], orientation)[1]
    obj_id = pb.loadURDF(str(HERE / obj["urdf"]), position, orientation,
                         useMaximalCoordinates=obj["useMaximalCoordinates"],
                         physicsClientId=client)
    pb.changeDynamics(obj_id, -1, **obj["dynamics"], physicsClientId=client)
    return {"plane": plane, "table": table_id, "object": obj_id,
            "robot": load_robot(robot, client)}


def load_robot(robot: dict, client: int) -> int:
    model = str(HERE / robot["model"])
    if robot["loader"] == "loadSDF":
        body = pb.loadSDF(model, physicsClientId=client)[0]
        pb.resetBasePositionAndOrientation(body, robot["base_position"],
                                           robot["base_orientation"], physicsClientId=client)
    else:
        body = pb.loadURDF(model, robot["base_position"], robot["base_orientation"],
                           useFixedBase=robot["useFixedBase"], physicsClientId=client)
    for call in robot["dynamics"]:
        settings = {k: v for k, v in call.items() if k != "link"}
        pb.changeDynamics(body, call["link"], **settings, physicsClientId=client)
    for a, b in robot["disabled_collision_pairs"]:
        pb.setCollisionFilterPair(body, body, a, b, 0, physicsClientId=client)
    for j, q in zip(robot["arm_joints"], robot["initial_arm_positions"], strict=True):
        pb.resetJointState(body, j, q, 0.0, physicsClientId=client)
    for j, q in zip(robot["hand_joints"], robot["hand_open"], strict=True):
        pb.resetJointState(body, j, q, 0.0, physicsClientId=client)
    return body


def play(scene: dict, bodies: dict, actions: np.ndarray, primitive: int, client: int) -> dict:
    """Play ``actions`` (arm targets in rad + gripper 0/1) open-loop; the final grasp state."""
    robot, motors = scene["robot"], scene["robot"]["motors"]
    body, obj = bodies["robot"], bodies["object"]
    for action in actions:
        for j, q, force in zip(robot["arm_joints"], action[:-1], motors["arm_forces"],
                               strict=True):
            pb.setJointMotorControl2(body, j, pb.POSITION_CONTROL, targetPosition=float(q),
                                     force=force, maxVelocity=motors["arm_max_velocity"],
                                     physicsClientId=client)
        hand = robot["hand_closed"][primitive] if action[-1] > 0.5 else robot["hand_open"]
        for j, q in zip(robot["hand_joints"], hand, strict=True):
            pb.setJointMotorControl2(body, j, pb.POSITION_CONTROL, targetPosition=float(q),
                                     force=motors["finger_force"],
                                     maxVelocity=motors["finger_max_velocity"],
                                     physicsClientId=client)
        for _ in range(scene["simulation"]["sim_steps_per_control"]):
            pb.stepSimulation(physicsClientId=client)
    position, orientation = pb.getBasePositionAndOrientation(obj, physicsClientId=client)
    held = (bool(pb.getContactPoints(body, obj, physicsClientId=client))
            and not pb.getContactPoints(obj, bodies["table"], physicsClientId=client)
            and not pb.getContactPoints(obj, bodies["plane"], physicsClientId=client))
    return {"held": held, "lifted_by": position[2] - scene["object"]["position"][2],
            "object_position": list(position), "object_orientation": list(orientation)}


class ReplayError(Exception):
    """A missing or damaged input: printed as one ``error:`` line, exit status 2."""


def _gist(exc: BaseException) -> str:
    text = str(exc).strip().strip("'\"")
    return (text.splitlines()[0] if text else type(exc).__name__)[:160]


def read_scene(path: Path) -> dict:
    """``scene.json``, with the object and robot files it names present."""
    try:
        scene = json.loads(path.read_text())
    except FileNotFoundError:
        raise ReplayError(f"{path} is missing: this script replays from its dataset's scene/ "
                          f"folder") from None
    except (OSError, ValueError) as exc:
        raise ReplayError(f"{path} is damaged or not JSON ({_gist(exc)})") from None
    needed = ("simulation", "floor", "table", "object", "robot")
    if not isinstance(scene, dict) or not all(isinstance(scene.get(k), dict) for k in needed):
        raise ReplayError(f"{path} is not a qd-grasp scene (it needs {', '.join(needed)})")
    for part, key in (("object", "urdf"), ("robot", "model")):
        if not (path.parent / str(scene[part].get(key))).is_file():
            raise ReplayError(f"{path.parent / str(scene[part].get(key))} is missing: "
                              f"scene.json's {part} needs it")
    return scene


def _demo_order(name: str) -> tuple[int, str]:
    tail = name.split("_")[-1]
    return (int(tail), name) if tail.isdigit() else (1 << 62, name)


def demo_names(path: Path, wanted: list[str] | None) -> list[str]:
    """``wanted`` (default: every demo, by number), each one a demo of HDF5 file ``path``."""
    if not path.is_file():
        raise ReplayError(f"{path}: no such file (the script replays its dataset's "
                          f"grasps_robomimic.hdf5, or the file --hdf5 names)")
    try:
        with h5py.File(path, "r") as h5:
            if not isinstance(h5.get("data"), h5py.Group):
                raise ReplayError(f"{path} is not a robomimic file (no data group)")
            names = sorted(h5["data"], key=_demo_order)
    except (OSError, KeyError) as exc:
        raise ReplayError(f"{path} is damaged or not an HDF5 file ({_gist(exc)})") from None
    if not names:
        raise ReplayError(f"{path} holds no demo")
    unknown = [name for name in wanted or () if name not in names]
    if unknown:
        raise ReplayError(f"no demo {unknown[0]} in {path} (it holds {len(names)}: "
                          f"{names[0]} … {names[-1]})")
    return list(wanted or names)


def demo_actions(path: Path, demo: str) -> tuple[np.ndarray, int, list[float]]:
    """A demo's raw actions (the file stores them scaled into [-1, 1]), grasp primitive and
    object pose (dx, dy, dyaw from the resting pose; zeros for most demos)."""
    with h5py.File(path, "r") as h5:
        data = h5["data"]
        actions = data[demo]["actions"][:] * data.attrs["action_scale"]
        pose = [float(v) for v in data[demo].attrs.get("pose", [0.0, 0.0, 0.0])]
        return (actions + data.attrs["action_offset"], int(data[demo].attrs["primitive"]),
                pose)


def read_demos(path: Path, demos: list[str]) -> list[tuple[str, np.ndarray, int, list]]:
    """Every demo's actions, primitive and pose, read before the first one is replayed: a
    damaged file stops the script before it prints a result."""
    plays = []
    for demo in demos:
        try:
            actions, primitive, pose = demo_actions(path, demo)
        except (OSError, KeyError, ValueError, TypeError) as exc:
            raise ReplayError(f"{path}: {demo} cannot be read, the file is damaged "
                              f"({_gist(exc)})") from None
        if not np.all(np.isfinite(actions)):
            raise ReplayError(f"{path}: {demo}'s actions are not all finite numbers, the file "
                              f"is damaged")
        plays.append((demo, actions, primitive, pose))
    return plays


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demo", nargs="*", help="demo names (default: all)")
    parser.add_argument("--hdf5", type=Path, default=HERE.parent / "grasps_robomimic.hdf5")
    parser.add_argument("--gui", action="store_true", help="show the pybullet GUI")
    args = parser.parse_args(argv)
    try:
        scene = read_scene(HERE / "scene.json")
        plays = read_demos(args.hdf5, demo_names(args.hdf5, args.demo))
    except ReplayError as exc:
        parser.exit(2, f"error: {exc}\n")  # one line on stderr, no traceback
    client = pb.connect(pb.GUI if args.gui else pb.DIRECT)
    lifted = 0
    for demo, actions, primitive, pose in plays:
        try:
            bodies = build(scene, client, pose)
        except pb.error as exc:  # a damaged URDF or SDF: found at the first demo, before output
            pb.disconnect(client)
            parser.exit(2, f"error: pybullet cannot build the scene of {HERE / 'scene.json'} "
                           f"({_gist(exc)}); its object/ or robot/ files are damaged\n")
        outcome = play(scene, bodies, actions, primitive, client)
        ok = outcome["held"] and outcome["lifted_by"] > 0.02
        lifted += ok
        print(json.dumps({"demo": demo, "lifted": ok, **outcome}))
    print(f"{lifted} of {len(plays)} demos lift the object again")
    pb.disconnect(client)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
