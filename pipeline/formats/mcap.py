"""MCAP logs with JSON schemas named as Foxglove expects, one file per dataset.

Episodes follow each other in time (one second apart). Topics: ``/tf``
(``foxglove.FrameTransforms``: every robot link and the object, parent ``world``),
``/object/pose`` (``foxglove.PoseInFrame``), ``/scene`` (``foxglove.SceneUpdate``, once at the
start: table and the object mesh, frame-locked to the object), ``/joint_states``
(``foxglove.JointStates``) and ``/events`` (``qdgrasp.GraspEvent``: start, touch, close, lift,
success). The ``foxglove.*`` schemas are Foxglove's own (``schemas/README.md``); every message
validates against its channel's schema. Each episode shows its T + 1 states: the initial one,
then the state after each action.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.writer import Writer

from pipeline.formats.episodes import Episode
from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL
from pipeline.sim.scene import TABLE_CENTRE_XY, TABLE_HALF_EXTENTS, World
from pipeline.util.atomic import atomic_path

SCHEMA_DIR = Path(__file__).with_name("schemas")
TOPICS = {"/tf": "foxglove.FrameTransforms", "/object/pose": "foxglove.PoseInFrame",
          "/scene": "foxglove.SceneUpdate", "/joint_states": "foxglove.JointStates",
          "/events": "qdgrasp.GraspEvent"}
GAP_NS = 1_000_000_000
PRIMITIVES = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")
LIFT_HEIGHT = 0.02  #: m above the resting height that counts as "lift"


def _time(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _pose(position, quaternion) -> dict:
    return {"position": dict(zip("xyz", map(float, position), strict=True)),
            "orientation": dict(zip("xyzw", map(float, quaternion), strict=True))}


def _transform(ns: int, child: str, position, quaternion) -> dict:
    return {"timestamp": _time(ns), "parent_frame_id": "world", "child_frame_id": child,
            "translation": dict(zip("xyz", map(float, position), strict=True)),
            "rotation": dict(zip("xyzw", map(float, quaternion), strict=True))}


class _Log:
    def __init__(self, handle) -> None:
        self.writer = Writer(handle)
        self.writer.start(profile="", library="qd-grasp")
        self.channels = {}
        for topic, schema in TOPICS.items():
            schema_id = self.writer.register_schema(
                name=schema, encoding="jsonschema",
                data=(SCHEMA_DIR / f"{schema}.json").read_bytes())
            self.channels[topic] = self.writer.register_channel(topic=topic,
                                                                message_encoding="json",
                                                                schema_id=schema_id)
        self.count = 0

    def add(self, topic: str, ns: int, message: dict) -> None:
        self.writer.add_message(self.channels[topic], log_time=ns, publish_time=ns,
                                data=json.dumps(message).encode(), sequence=self.count)
        self.count += 1


@dataclass
class _Robot:
    """What every /tf message needs: the body, its links' frame names, its joints' names."""

    world: World
    links: list[int]
    link_names: list[str]
    joint_names: list[str]
    base: tuple
    rest_z: float

    @classmethod
    def of(cls, world: World) -> _Robot:
        robot, c = world.robot, world.client
        links = list(range(pb.getNumJoints(robot.body, physicsClientId=c)))
        info = [pb.getJointInfo(robot.body, j, physicsClientId=c) for j in links]
        return cls(world, links, [i[12].decode() for i in info],
                   [info[j][1].decode() for j in robot.movable_joints],
                   pb.getBasePositionAndOrientation(robot.body, physicsClientId=c),
                   float(world.object_rest_position[2]))

    def transforms(self, ns: int, q, obj) -> list[dict]:
        robot, c = self.world.robot, self.world.client
        for j, value in zip(robot.movable_joints, q, strict=True):
            pb.resetJointState(robot.body, j, float(value), physicsClientId=c)
        states = pb.getLinkStates(robot.body, self.links, computeForwardKinematics=True,
                                  physicsClientId=c)
        return ([_transform(ns, "robot/base", *self.base)]
                + [_transform(ns, f"robot/{n}", s[4], s[5])
                   for n, s in zip(self.link_names, states, strict=True)]
                + [_transform(ns, "object", obj[:3], obj[3:])])


def write_mcap(path: Path, episodes: Iterable[Episode], world: World, mesh_path: Path) -> int:
    """Write the episodes to ``path`` atomically; returns the number of messages."""
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path} exists; refusing to overwrite a dataset")
    robot = _Robot.of(world)
    mesh = base64.b64encode(Path(mesh_path).read_bytes()).decode()
    step_ns = int(1e9 * SIM_STEPS_PER_CONTROL / SIM_HZ)
    start = 0
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        log = _Log(handle)
        # Once: its entities never expire (lifetime 0), and Foxglove backfills the latest
        # message of a topic on seek. Per episode, the mesh was half of the file.
        log.add("/scene", start, _scene(start, mesh, world.robot_config.table_top_z))
        for index, episode in enumerate(episodes):
            _episode(log, robot, index, episode, start, step_ns)
            start += (len(episode) + 1) * step_ns + GAP_NS
        log.writer.finish()
    return log.count


def _states(episode: Episode, key: str) -> np.ndarray:
    """The T + 1 states of an episode: before each action, then after the last one."""
    return np.concatenate([episode.obs[key], episode.next_obs[key][-1:]])


def _episode(log: _Log, robot: _Robot, index: int, episode: Episode, start: int,
             step_ns: int) -> None:
    attrs = {"episode": index, "cell": int(episode.attrs["cell"]),
             "fitness": float(episode.attrs["fitness"])}
    log.add("/events", start, {"timestamp": _time(start), "event": "start", **attrs})
    positions, velocities, objects, gripper = (_states(episode, key) for key in (
        "joint_positions", "joint_velocities", "object_pose", "gripper_closed"))
    closed_before, lifted = False, False
    for t in range(len(positions)):
        ns = start + t * step_ns
        obj = objects[t]
        log.add("/tf", ns, {"transforms": robot.transforms(ns, positions[t], obj)})
        log.add("/object/pose", ns, {"timestamp": _time(ns), "frame_id": "world",
                                     "pose": _pose(obj[:3], obj[3:])})
        log.add("/joint_states", ns, {"timestamp": _time(ns), "joints": [
            {"name": n, "position": float(q), "velocity": float(v)}
            for n, q, v in zip(robot.joint_names, positions[t], velocities[t], strict=True)]})
        closed = bool(gripper[t, 0] > 0.5)
        events = ["touch", "close"] if closed and not closed_before else []  # palmar reflex
        if closed and not lifted and obj[2] > robot.rest_z + LIFT_HEIGHT:
            lifted = True
            events.append("lift")
        if t == len(positions) - 1 and episode.rewards[-1] > 0:
            events.append("success")
        for event in events:
            log.add("/events", ns, {"timestamp": _time(ns), "event": event, **attrs})
        closed_before = closed


def _scene(ns: int, mesh_b64: str, table_top_z: float) -> dict:
    half = TABLE_HALF_EXTENTS
    table = {"pose": _pose([*TABLE_CENTRE_XY, table_top_z - half[2]], [0, 0, 0, 1]),
             "size": {"x": 2 * half[0], "y": 2 * half[1], "z": 2 * half[2]},
             "color": {"r": 0.6, "g": 0.45, "b": 0.3, "a": 1.0}}
    model = {"pose": _pose([0, 0, 0], [0, 0, 0, 1]), "scale": {"x": 1, "y": 1, "z": 1},
             "color": {"r": 0.8, "g": 0.5, "b": 0.2, "a": 1.0}, "override_color": True,
             "url": "", "media_type": "model/obj", "data": mesh_b64}
    return {"deletions": [], "entities": [
        {"timestamp": _time(ns), "frame_id": "world", "id": "table", "lifetime": _time(0),
         "frame_locked": False, "metadata": [], **_primitives(cubes=[table])},
        {"timestamp": _time(ns), "frame_id": "object", "id": "object", "lifetime": _time(0),
         "frame_locked": True, "metadata": [], **_primitives(models=[model])}]}


def _primitives(**given: list) -> dict:
    """Every primitive array of a ``foxglove.SceneEntity`` (all are required), empty but ours."""
    return {name: given.get(name, []) for name in PRIMITIVES}
