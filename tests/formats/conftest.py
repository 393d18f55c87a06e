"""Shared fixtures of the format tests: one real replay of a known grasp (twice), its scene."""

from __future__ import annotations

import pytest

from tests.sim.grasps import GRASPS

GENOME = GRASPS[("kuka_wsg50", "power_drill")]
REPO = "qd-grasp/test_power_drill"
JOINTS = [f"j{i}" for i in range(11)]


@pytest.fixture(scope="session")
def replay_run(tmp_path_factory, make_run_dir, run_replay):
    """A run directory whose replay stage kept the same drill grasp twice."""
    run_dir = make_run_dir(tmp_path_factory.mktemp("replay"), [GENOME, GENOME])
    run_replay(run_dir, trials=0)
    return run_dir


@pytest.fixture(scope="session")
def grasps_h5(replay_run):
    return replay_run / "replay" / "grasps.h5"


@pytest.fixture(scope="session")
def manifest():
    from pipeline.objects.assets import ingest_object
    from pipeline.sim.robot_config import load_robot_config

    return ingest_object("power_drill", robot=load_robot_config("kuka_wsg50"),
                         log=lambda *a: None)


@pytest.fixture
def world(manifest):
    from pipeline.objects.assets import asset_from_manifest
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.scene import World

    with World(load_robot_config("kuka_wsg50"), asset_from_manifest(manifest)) as scene:
        yield scene


@pytest.fixture(scope="session")
def initial(manifest):
    """The observation before the first action (the freshly reset scene)."""
    from pipeline.formats.episodes import initial_observation
    from pipeline.objects.assets import asset_from_manifest
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.scene import World

    with World(load_robot_config("kuka_wsg50"), asset_from_manifest(manifest)) as scene:
        return initial_observation(scene)


@pytest.fixture
def episodes(grasps_h5, initial):
    """episodes(**options) → a fresh iterator of the replayed episodes, aligned."""
    from pipeline.formats.episodes import read_replay

    return lambda **options: read_replay(grasps_h5, initial, **options)


@pytest.fixture(scope="session")
def lerobot_root(grasps_h5, initial, tmp_path_factory):
    """The fixture's two episodes as a LeRobot dataset (one train, one valid)."""
    from pipeline.formats.episodes import read_replay
    from pipeline.formats.lerobot import write_lerobot

    root = tmp_path_factory.mktemp("lr") / "lerobot"
    n = write_lerobot(root, read_replay(grasps_h5, initial, valid_fraction=0.5), repo_id=REPO,
                      fps=24, robot_type="kuka_wsg50", task="grasp the power drill and lift it",
                      joint_names=JOINTS, arm_joints=7)
    assert n == 2
    return root


@pytest.fixture(scope="session")
def lerobot_repo_id() -> str:
    """The repo id ``lerobot_root`` was written under."""
    return REPO


@pytest.fixture(scope="session")
def act_training(lerobot_root, lerobot_repo_id, tmp_path_factory):
    """(output folder, log) of a tiny ACT trained for 2 steps by lerobot-train on
    ``lerobot_root``, checkpoint saved (the training test reads the log, policy-eval's rolls
    the policy out)."""
    from tests.formats.training import lerobot_train

    out = tmp_path_factory.mktemp("act") / "train"
    return out, lerobot_train("act", lerobot_root, lerobot_repo_id, out, save=True)
