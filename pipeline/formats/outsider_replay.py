"""Rebuild the grasping scene from this dataset's files and replay demos open-loop.

Shipped as ``scene/replay.py`` in every qd-grasp dataset; needs only pybullet (for its
``plane.urdf``), numpy and h5py. It reads ``scene/scene.json`` and the robomimic file
``grasps_robomimic.hdf5`` next to ``scene/`` and, for each demo, rebuilds the world, plays the
demo's actions (un-normalised) and prints whether the object ends up held off the table.

Usage: ``python scene/replay.py [--demo demo_0 ...] [--gui]``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import h5py
import numpy as np
import pybullet as pb
import pybullet_data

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


def demo_actions(path: Path, demo: str) -> tuple[np.ndarray, int, list[float]]:
    """A demo's raw actions (the file stores them scaled into [-1, 1]), grasp primitive and
    object pose (dx, dy, dyaw from the resting pose; zeros for most demos)."""
    with h5py.File(path, "r") as h5:
        data = h5["data"]
        actions = data[demo]["actions"][:] * data.attrs["action_scale"]
        pose = [float(v) for v in data[demo].attrs.get("pose", [0.0, 0.0, 0.0])]
        return (actions + data.attrs["action_offset"], int(data[demo].attrs["primitive"]),
                pose)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demo", nargs="*", help="demo names (default: all)")
    parser.add_argument("--hdf5", type=Path, default=HERE.parent / "grasps_robomimic.hdf5")
    parser.add_argument("--gui", action="store_true", help="show the pybullet GUI")
    args = parser.parse_args(argv)
    scene = json.loads((HERE / "scene.json").read_text())
    with h5py.File(args.hdf5, "r") as h5:
        demos = args.demo or sorted(h5["data"], key=lambda n: int(n.split("_")[-1]))
    client = pb.connect(pb.GUI if args.gui else pb.DIRECT)
    lifted = 0
    for demo in demos:
        actions, primitive, pose = demo_actions(args.hdf5, demo)
        outcome = play(scene, build(scene, client, pose), actions, primitive, client)
        ok = outcome["held"] and outcome["lifted_by"] > 0.02
        lifted += ok
        print(json.dumps({"demo": demo, "lifted": ok, **outcome}))
    print(f"{lifted} of {len(demos)} demos lift the object again")
    pb.disconnect(client)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
