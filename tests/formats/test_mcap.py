"""MCAP export: Foxglove schema names, JSON messages, every link and the object on /tf."""

from __future__ import annotations

import json

from mcap.reader import make_reader

from pipeline.formats.episodes import read_replay
from pipeline.formats.mcap import TOPICS, write_mcap
from pipeline.objects import asset_from_manifest, ingest_object
from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from tests.formats.test_hdf5 import grasps_h5  # noqa: F401  (fixture)


def test_mcap_roundtrip(grasps_h5, tmp_path):  # noqa: F811
    cfg = load_robot_config("kuka_wsg50")
    manifest = ingest_object("power_drill", robot=cfg, log=lambda *a: None)
    path = tmp_path / "grasps.mcap"
    with World(cfg, asset_from_manifest(manifest)) as world:
        n_links = pb.getNumJoints(world.robot.body, physicsClientId=world.client)
        count = write_mcap(path, read_replay(grasps_h5), world,
                           manifest["urdf"].replace("object.urdf", "visual.obj"))
    episodes = list(read_replay(grasps_h5))
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        schemas = {s.name for s in summary.schemas.values()}
        assert schemas == set(TOPICS.values())
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        messages = list(reader.iter_messages())
    assert len(messages) == count
    by_topic: dict[str, list] = {}
    last_time = 0
    for schema, channel, message in messages:
        assert channel.message_encoding == "json" and schema.name == TOPICS[channel.topic]
        assert message.log_time >= last_time
        last_time = message.log_time
        by_topic.setdefault(channel.topic, []).append(json.loads(message.data))
    steps = sum(len(e) for e in episodes)
    assert len(by_topic["/tf"]) == steps == len(by_topic["/joint_states"])
    frames = {t["child_frame_id"] for t in by_topic["/tf"][0]["transforms"]}
    assert "object" in frames and len(frames) == n_links + 2  # links, base, object
    events = [e["event"] for e in by_topic["/events"]]
    assert events.count("start") == 2 and events.count("success") == 2
    assert events.count("touch") == 2 and events.count("lift") == 2
    assert len(by_topic["/scene"]) == 1  # the mesh once, not once per episode
    assert by_topic["/scene"][0]["entities"][1]["models"][0]["data"]
