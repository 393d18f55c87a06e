"""MCAP logs in Foxglove's protobuf encoding, one file per dataset.

Episodes follow each other in time (one second apart). Topics: ``/tf``
(``foxglove.FrameTransforms``: every robot link and the object, parent ``world``),
``/object/pose`` (``foxglove.PoseInFrame``), ``/scene`` (``foxglove.SceneUpdate``, once at the
start: table and the object mesh, frame-locked to the object), ``/joint_states``
(``foxglove.JointStates``; joints, like the ``robot/<link>`` frames, named as in the robot's
model) and ``/events`` (``qdgrasp.GraspEvent``: start, touch, close, lift, success). The
``foxglove.*`` messages are Foxglove's precompiled protobuf types
(``foxglove-schemas-protobuf``); each channel embeds its type's FileDescriptorSet as its schema,
so any protobuf reader decodes it. Foxglove has no grasp-event type: ``/events`` stays JSON,
with our JSON schema
(``schemas/qdgrasp.GraspEvent.json``); :func:`decoder_factories` decodes both. Each episode
shows its T + 1 states: the initial one, then the state after each action.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointState_pb2 import JointState
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.ModelPrimitive_pb2 import ModelPrimitive
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.duration_pb2 import Duration
from google.protobuf.message import Message
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.decoder import DecoderFactory
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory
from mcap_protobuf.schema import register_schema

from pipeline.formats.episodes import Episode
from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL
from pipeline.sim.scene import TABLE_CENTRE_XY, TABLE_HALF_EXTENTS, World
from pipeline.util.atomic import atomic_path

SCHEMA_DIR = Path(__file__).with_name("schemas")
PROTOBUF_TOPICS: dict[str, type[Message]] = {
    "/tf": FrameTransforms, "/object/pose": PoseInFrame, "/scene": SceneUpdate,
    "/joint_states": JointStates}
JSON_TOPICS = {"/events": "qdgrasp.GraspEvent"}  #: no Foxglove type: JSON + our JSON schema
TOPICS = {**{t: m.DESCRIPTOR.full_name for t, m in PROTOBUF_TOPICS.items()}, **JSON_TOPICS}
GAP_NS = 1_000_000_000
LIFT_HEIGHT = 0.02  #: m above the resting height that counts as "lift"


class _JsonDecoderFactory(DecoderFactory):
    """``/events``' JSON messages as dicts: mcap ships no JSON decoder."""

    def decoder_for(self, message_encoding: str, schema) -> Callable[[bytes], Any] | None:
        return json.loads if message_encoding == "json" else None


def decoder_factories() -> list[DecoderFactory]:
    """What ``mcap.reader.make_reader(f, decoder_factories=...)`` needs to decode every channel
    of our logs (``iter_decoded_messages``): protobuf messages, and JSON ones as dicts."""
    return [ProtobufDecoderFactory(), _JsonDecoderFactory()]


def _time(ns: int) -> Timestamp:
    return Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)


def _json_time(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _vector(xyz: Sequence[float]) -> Vector3:
    return Vector3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def _quaternion(xyzw: Sequence[float]) -> Quaternion:
    return Quaternion(x=float(xyzw[0]), y=float(xyzw[1]), z=float(xyzw[2]), w=float(xyzw[3]))


def _pose(position, quaternion) -> Pose:
    return Pose(position=_vector(position), orientation=_quaternion(quaternion))


def _transform(timestamp: Timestamp, child: str, position, quaternion) -> FrameTransform:
    return FrameTransform(timestamp=timestamp, parent_frame_id="world", child_frame_id=child,
                          translation=_vector(position), rotation=_quaternion(quaternion))


class _Log:
    """mcap's Writer with our channels. Not mcap_protobuf's Writer: that one registers
    protobuf channels only (``/events`` is JSON) and numbers each topic's messages from 0."""

    def __init__(self, handle) -> None:
        self.writer = Writer(handle)
        self.writer.start(profile="", library="qd-grasp")
        self.channels = {}
        for topic, message_type in PROTOBUF_TOPICS.items():
            self.channels[topic] = self.writer.register_channel(
                topic=topic, message_encoding="protobuf",
                schema_id=register_schema(self.writer, message_type))
        for topic, name in JSON_TOPICS.items():
            schema_id = self.writer.register_schema(
                name=name, encoding="jsonschema", data=(SCHEMA_DIR / f"{name}.json").read_bytes())
            self.channels[topic] = self.writer.register_channel(
                topic=topic, message_encoding="json", schema_id=schema_id)
        self.count = 0

    def add(self, topic: str, ns: int, message: Message | dict) -> None:
        data = (json.dumps(message).encode() if topic in JSON_TOPICS
                else message.SerializeToString())
        self.writer.add_message(self.channels[topic], log_time=ns, publish_time=ns, data=data,
                                sequence=self.count)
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

    def transforms(self, ns: int, q, obj) -> FrameTransforms:
        robot, c = self.world.robot, self.world.client
        for j, value in zip(robot.movable_joints, q, strict=True):
            pb.resetJointState(robot.body, j, float(value), physicsClientId=c)
        states = pb.getLinkStates(robot.body, self.links, computeForwardKinematics=True,
                                  physicsClientId=c)
        stamp = _time(ns)
        return FrameTransforms(transforms=[_transform(stamp, "robot/base", *self.base)]
                               + [_transform(stamp, f"robot/{n}", s[4], s[5])
                                  for n, s in zip(self.link_names, states, strict=True)]
                               + [_transform(stamp, "object", obj[:3], obj[3:])])


def write_mcap(path: Path, episodes: Iterable[Episode], world: World, mesh_path: Path) -> int:
    """Write the episodes to ``path`` atomically; returns the number of messages."""
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path} exists; refusing to overwrite a dataset")
    robot = _Robot.of(world)
    mesh = Path(mesh_path).read_bytes()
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
    log.add("/events", start, {"timestamp": _json_time(start), "event": "start", **attrs})
    positions, velocities, objects, gripper = (_states(episode, key) for key in (
        "joint_positions", "joint_velocities", "object_pose", "gripper_closed"))
    closed_before, lifted = False, False
    for t in range(len(positions)):
        ns = start + t * step_ns
        obj = objects[t]
        log.add("/tf", ns, robot.transforms(ns, positions[t], obj))
        log.add("/object/pose", ns, PoseInFrame(timestamp=_time(ns), frame_id="world",
                                                pose=_pose(obj[:3], obj[3:])))
        log.add("/joint_states", ns, JointStates(timestamp=_time(ns), joints=[
            JointState(name=n, position=float(q), velocity=float(v))
            for n, q, v in zip(robot.joint_names, positions[t], velocities[t], strict=True)]))
        closed = bool(gripper[t, 0] > 0.5)
        events = ["touch", "close"] if closed and not closed_before else []  # palmar reflex
        if closed and not lifted and obj[2] > robot.rest_z + LIFT_HEIGHT:
            lifted = True
            events.append("lift")
        if t == len(positions) - 1 and episode.rewards[-1] > 0:
            events.append("success")
        for event in events:
            log.add("/events", ns, {"timestamp": _json_time(ns), "event": event, **attrs})
        closed_before = closed


def _scene(ns: int, mesh: bytes, table_top_z: float) -> SceneUpdate:
    half = TABLE_HALF_EXTENTS
    table = CubePrimitive(pose=_pose([*TABLE_CENTRE_XY, table_top_z - half[2]], [0, 0, 0, 1]),
                          size=_vector([2 * h for h in half]),
                          color=Color(r=0.6, g=0.45, b=0.3, a=1.0))
    # Protobuf carries the mesh as bytes: no base64 (JSON needed it, a third more).
    model = ModelPrimitive(pose=_pose([0, 0, 0], [0, 0, 0, 1]), scale=_vector([1, 1, 1]),
                           color=Color(r=0.8, g=0.5, b=0.2, a=1.0), override_color=True,
                           url="", media_type="model/obj", data=mesh)
    return SceneUpdate(entities=[
        SceneEntity(timestamp=_time(ns), frame_id="world", id="table", lifetime=Duration(),
                    frame_locked=False, cubes=[table]),
        SceneEntity(timestamp=_time(ns), frame_id="object", id="object", lifetime=Duration(),
                    frame_locked=True, models=[model])])
