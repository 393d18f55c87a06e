"""pybullet clients end with what owns them: a process that runs search after search (the tests,
a notebook, a sweep on the serial executor) must not keep a scene per search."""

from __future__ import annotations

import gc

import numpy as np

from pipeline.core.executors import EvaluateTask, SerialExecutor
from pipeline.objects.assets import ingest_object
from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.sim.twin import KinematicArm


def test_a_world_dropped_without_close_releases_its_client(ingested):
    world = World(load_robot_config("kuka_wsg50"), ingested("power_drill"))
    client = world.client
    twin = world.twin().client
    assert pb.isConnected(client) and pb.isConnected(twin)
    del world
    gc.collect()
    assert not pb.isConnected(client) and not pb.isConnected(twin)


def test_a_closed_serial_executor_releases_the_scene_it_built():
    cfg = load_robot_config("kuka_wsg50")
    task = EvaluateTask("kuka_wsg50", ingest_object("power_drill", robot=cfg, log=lambda *a: None))
    with SerialExecutor(task) as executor:
        executor.map([np.zeros(cfg.genome_size)])
        client = task._world.client
        assert pb.isConnected(client)
    assert task._world is None and not pb.isConnected(client)


def test_a_second_close_leaves_the_client_that_reused_the_number_alone():
    cfg = load_robot_config("kuka_wsg50")
    first = KinematicArm(cfg)
    number = first.client
    first.close()
    second = KinematicArm(cfg)  # pybullet hands out the freed number again
    first.close()
    del first
    gc.collect()
    assert second.client == number and pb.isConnected(second.client)
    second.close()
