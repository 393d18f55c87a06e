"""Replay stage: elites reproduce from their genome alone, trajectories and robustness kept."""

from __future__ import annotations

import argparse
import json

import h5py
import numpy as np
import pandas as pd

from pipeline.objects import ingest_object
from pipeline.replay import RobustnessOptions, perturbations
from pipeline.sim.robot_config import load_robot_config
from stages import replay
from tests.sim.grasps import GRASPS, NEVER_TOUCHES


def _run_dir(tmp_path, genomes):
    run_dir = tmp_path / "run"
    (run_dir / "ingest").mkdir(parents=True)
    (run_dir / "generate").mkdir()
    manifest = ingest_object("power_drill", robot=load_robot_config("kuka_wsg50"),
                             log=lambda *a: None)
    (run_dir / "ingest" / "object.json").write_text(json.dumps(manifest))
    frame = pd.DataFrame({"cell": list(range(len(genomes))), "success": True, "fitness": 0.5})
    for k in range(18):
        frame[f"gene_{k}"] = [g[k] for g in genomes]
    frame.to_csv(run_dir / "generate" / "success_archive.csv", index=False)
    return run_dir


def test_replay_keeps_reproducing_grasps_drops_others_and_scores_robustness(tmp_path):
    grasp = GRASPS[("kuka_wsg50", "power_drill")]
    run_dir = _run_dir(tmp_path, [grasp, NEVER_TOUCHES])  # the second one cannot reproduce
    args = argparse.Namespace(robot="kuka_wsg50", object="power_drill", run_dir=run_dir,
                              robustness_trials=2, executor="serial", workers=None,
                              scheduler=None)
    folder = run_dir / "replay"
    folder.mkdir()
    out = replay.run(args, folder, log=lambda *a: None)
    assert out["elites"] == 2 and out["reproduced"] == 1
    assert out["reproduction_rate"] == 0.5 and out["dropped_cells"] == [1]
    with h5py.File(folder / "grasps.h5") as h5:
        assert list(h5) == ["grasp_00000"]
        g = h5["grasp_00000"]
        assert np.allclose(g.attrs["genome"], grasp)
        assert 0.0 <= g.attrs["robustness"] <= 1.0
        n = g["joint_positions"].shape[0]
        for key in ("joint_velocities", "arm_targets", "gripper_closed", "ee_pose",
                    "object_pose", "n_contacts", "grasp_ok"):
            assert g[key].shape[0] == n
        assert g["grasp_ok"][-1] == 1.0 and g["ee_pose"].shape == (n, 7)


def test_perturbations_depend_only_on_the_cell():
    options = RobustnessOptions(trials=3)
    assert perturbations(options, 7) == perturbations(options, 7)
    assert perturbations(options, 7) != perturbations(options, 8)
    dx = [p.dx for p in perturbations(RobustnessOptions(trials=400), 1)]
    assert abs(np.std(dx) - 0.005) < 0.001


def test_replay_records_camera_images_and_export_keeps_them(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from pipeline.formats.episodes import read_replay, replay_cameras
    from pipeline.formats.lerobot import write_lerobot

    run_dir = _run_dir(tmp_path, [GRASPS[("kuka_wsg50", "power_drill")]])
    args = argparse.Namespace(robot="kuka_wsg50", object="power_drill", run_dir=run_dir,
                              robustness_trials=0, cameras="front,wrist", image_size=32,
                              executor="serial", workers=None, scheduler=None)
    folder = run_dir / "replay"
    folder.mkdir()
    replay.run(args, folder, log=lambda *a: None)
    grasps = folder / "grasps.h5"
    assert replay_cameras(grasps) == (["front", "wrist"], 32)
    episode = next(read_replay(grasps))
    images = episode.obs["image_front"]
    assert images.shape == (len(episode), 32, 32, 3) and images.dtype == np.uint8
    assert images.std() > 0  # a real picture, not a blank frame
    root = tmp_path / "lerobot"
    write_lerobot(root, read_replay(grasps), repo_id="t/cam", fps=24, robot_type="kuka_wsg50",
                  task="grasp", joint_names=[f"j{i}" for i in range(11)],
                  cameras=["front", "wrist"], image_size=32)
    frame = LeRobotDataset("t/cam", root=root)[0]
    assert frame["observation.images.wrist"].shape == (3, 32, 32)  # LeRobot returns CHW


def test_unknown_camera_is_a_user_error(tmp_path):
    import pytest

    from pipeline.errors import UserError

    args = argparse.Namespace(robustness_trials=1, cameras="top", image_size=64)
    with pytest.raises(UserError, match="unknown camera"):
        replay._options(args)
