"""MCAP export: Foxglove's own protobuf messages (and JSON grasp events) that decode back to
the episodes' joints and poses, every link and the object on /tf, joints named as in the
robot's model, for every robot."""

from __future__ import annotations

import importlib
import json
import pkgutil
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from pipeline.formats.mcap import (
    JSON_TOPICS,
    PROTOBUF_TOPICS,
    SCHEMA_DIR,
    TOPICS,
    decoder_factories,
    write_mcap,
)
from pipeline.sim.bullet import pb

pytestmark = pytest.mark.slow  # a real replay (session fixture) behind it


def _read(path: Path) -> tuple[list, list]:
    """(schemas, [(schema, channel, decoded message, raw data, log time)]) of an MCAP file."""
    with open(path, "rb") as handle:
        reader = make_reader(handle, decoder_factories=decoder_factories())
        schemas = list(reader.get_summary().schemas.values())
        messages = [(s, c, decoded, m.data, m.log_time)
                    for s, c, m, decoded in reader.iter_decoded_messages()]
    return schemas, messages


def _by_topic(messages) -> dict[str, list]:
    by_topic: dict[str, list] = {}
    for _, channel, message, _, _ in messages:
        by_topic.setdefault(channel.topic, []).append(message)
    return by_topic


def _ns(stamp) -> int:
    return stamp.seconds * 1_000_000_000 + stamp.nanos


def _foxglove_message_names() -> set[str]:
    """Every message type foxglove-schemas-protobuf ships (foxglove.FrameTransforms, …)."""
    import foxglove_schemas_protobuf

    names = set()
    for module in pkgutil.iter_modules(foxglove_schemas_protobuf.__path__):
        if module.name.endswith("_pb2"):
            descriptor = importlib.import_module(f"foxglove_schemas_protobuf.{module.name}")
            names |= {m.full_name for m in descriptor.DESCRIPTOR.message_types_by_name.values()}
    return names


def _model_joint_names(world) -> list[str]:
    robot, c = world.robot, world.client
    return [pb.getJointInfo(robot.body, j, physicsClientId=c)[1].decode()
            for j in robot.movable_joints]


def _model_frames(world) -> set[str]:
    robot, c = world.robot, world.client
    links = range(pb.getNumJoints(robot.body, physicsClientId=c))
    return ({"robot/base", "object"}
            | {f"robot/{pb.getJointInfo(robot.body, j, physicsClientId=c)[12].decode()}"
               for j in links})


@pytest.fixture
def mcap_log(episodes, world, manifest, tmp_path):
    path = tmp_path / "grasps.mcap"
    count = write_mcap(path, episodes(), world, Path(manifest["urdf"]).with_name("visual.obj"))
    return (count, *_read(path))


def test_mcap_roundtrip(mcap_log, episodes, world, manifest):
    count, schemas, messages = mcap_log
    assert {s.name for s in schemas} == set(TOPICS.values())
    assert len(messages) == count
    last_time = 0
    for schema, channel, _, _, log_time in messages:
        assert schema.name == TOPICS[channel.topic]
        assert log_time >= last_time
        last_time = log_time
    by_topic = _by_topic(messages)
    demos = list(episodes())
    states = sum(len(e) + 1 for e in demos)  # the initial state, then one per action
    assert len(by_topic["/tf"]) == states == len(by_topic["/joint_states"])
    assert len(by_topic["/object/pose"]) == states
    # Each episode's T + 1 states, in order: what the messages must decode back to.
    positions, velocities, objects = (
        np.concatenate([np.concatenate([e.obs[k], e.next_obs[k][-1:]]) for e in demos])
        .astype(np.float64) for k in ("joint_positions", "joint_velocities", "object_pose"))
    names = _model_joint_names(world)
    # The Kuka's SDF names its arm joints J0…J6 itself; the WSG50's follow.
    assert names[:8] == [*(f"J{i}" for i in range(7)), "base_left_finger_joint"]
    for t, joint_states in enumerate(by_topic["/joint_states"]):
        assert [j.name for j in joint_states.joints] == names
        assert np.array_equal([j.position for j in joint_states.joints], positions[t])
        assert np.array_equal([j.velocity for j in joint_states.joints], velocities[t])
    frames = _model_frames(world)
    for t, (tf, pose) in enumerate(zip(by_topic["/tf"], by_topic["/object/pose"], strict=True)):
        assert {f.child_frame_id for f in tf.transforms} == frames
        assert len(tf.transforms) == len(frames) and {f.parent_frame_id
                                                      for f in tf.transforms} == {"world"}
        assert _ns(pose.timestamp) == _ns(tf.transforms[0].timestamp)
        obj = next(f for f in tf.transforms if f.child_frame_id == "object")
        got = [obj.translation.x, obj.translation.y, obj.translation.z, obj.rotation.x,
               obj.rotation.y, obj.rotation.z, obj.rotation.w]
        assert np.array_equal(got, objects[t])
        p, q = pose.pose.position, pose.pose.orientation
        assert pose.frame_id == "world"
        assert np.array_equal([p.x, p.y, p.z, q.x, q.y, q.z, q.w], objects[t])
    events = [e["event"] for e in by_topic["/events"]]
    assert events.count("start") == 2 and events.count("success") == 2
    assert events.count("touch") == 2 and events.count("lift") == 2
    assert len(by_topic["/scene"]) == 1  # the mesh once, not once per episode
    table, model = by_topic["/scene"][0].entities
    assert table.id == "table" and len(table.cubes) == 1 and not table.frame_locked
    assert model.frame_id == "object" and model.frame_locked
    mesh = Path(manifest["urdf"]).with_name("visual.obj").read_bytes()
    assert model.models[0].data == mesh and model.models[0].media_type == "model/obj"


def test_every_message_has_its_timestamp_as_log_time(mcap_log):
    _, _, messages = mcap_log
    for _, channel, message, _, log_time in messages:
        if channel.topic == "/tf":
            assert {_ns(f.timestamp) for f in message.transforms} == {log_time}
        elif channel.topic == "/scene":
            assert {_ns(e.timestamp) for e in message.entities} == {log_time}
        elif channel.topic in JSON_TOPICS:
            stamp = message["timestamp"]
            assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == log_time
        else:
            assert _ns(message.timestamp) == log_time


def test_every_schema_is_foxglove_s_own_and_every_message_decodes_by_it(mcap_log):
    """Protobuf channels embed the FileDescriptorSet of foxglove-schemas-protobuf's type, which
    is what Foxglove decodes them with; /events (no Foxglove type) is JSON valid against ours."""
    from jsonschema import Draft202012Validator
    from mcap_protobuf.schema import build_file_descriptor_set

    _, schemas, messages = mcap_log
    foxglove = _foxglove_message_names()
    assert {"foxglove.FrameTransforms", "foxglove.SceneUpdate"} <= foxglove
    for schema in schemas:
        if schema.name in JSON_TOPICS.values():
            shipped = json.loads((SCHEMA_DIR / f"{schema.name}.json").read_text())
            assert schema.encoding == "jsonschema" and json.loads(schema.data) == shipped
            Draft202012Validator.check_schema(shipped)
        else:
            assert schema.encoding == "protobuf" and schema.name in foxglove
    descriptors = {t: build_file_descriptor_set(m).SerializeToString()
                   for t, m in PROTOBUF_TOPICS.items()}
    validators = {s.name: Draft202012Validator(json.loads(s.data)) for s in schemas
                  if s.encoding == "jsonschema"}
    seen = set()
    for schema, channel, message, data, _ in messages:
        if channel.topic in PROTOBUF_TOPICS:
            assert channel.message_encoding == "protobuf"
            assert schema.data == descriptors[channel.topic]
            assert message.DESCRIPTOR.full_name == schema.name
            assert message.SerializeToString() == data  # nothing the type does not know
        else:
            assert channel.message_encoding == "json"
            errors = [e.message for e in validators[schema.name].iter_errors(message)]
            assert not errors, (channel.topic, errors[:3])
        seen.add(channel.topic)
    assert seen == set(TOPICS)


@pytest.mark.parametrize("robot", ["kuka_allegro", "franka_panda", "so101"])
def test_joints_and_frames_are_named_as_in_each_robots_model(robot, manifest, tmp_path):
    """Arms of 5 or 7 joints, 6 to 18 movable in all: whatever the model names, in its order."""
    from pipeline.formats.episodes import Episode
    from pipeline.objects.assets import asset_from_manifest
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.scene import World

    with World(load_robot_config(robot), asset_from_manifest(manifest)) as world:
        n, steps = len(world.robot.movable_joints), 3
        rest = [*world.object_rest_position, 0.0, 0.0, 0.0, 1.0]
        state = {"joint_positions": 0.01 * np.arange(steps * n).reshape(steps, n),
                 "joint_velocities": np.zeros((steps, n)),
                 "object_pose": np.tile(rest, (steps, 1)),
                 "gripper_closed": np.zeros((steps, 1))}
        demo = Episode(name="grasp_0", actions=np.zeros((steps, 1)), rewards=np.zeros(steps),
                       dones=np.eye(1, steps, steps - 1)[0], states=np.zeros((steps, 1)),
                       obs=state, next_obs=state, attrs={"cell": 0, "fitness": 0.0})
        path = tmp_path / f"{robot}.mcap"
        write_mcap(path, [demo], world, Path(manifest["urdf"]).with_name("visual.obj"))
        names, frames = _model_joint_names(world), _model_frames(world)
    by_topic = _by_topic(_read(path)[1])
    assert len(by_topic["/joint_states"]) == steps + 1
    for message, q in zip(by_topic["/joint_states"],
                          [*state["joint_positions"], state["joint_positions"][-1]],
                          strict=True):
        assert [j.name for j in message.joints] == names
        assert np.array_equal([j.position for j in message.joints], q)
    assert {f.child_frame_id for f in by_topic["/tf"][0].transforms} == frames
