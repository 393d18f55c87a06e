"""Pose-diverse demonstrations: a grasp's waypoints move rigidly with the object, the re-targeted
genomes are simulated at their pose, and replay keeps, labels and counts what transfers."""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pipeline.sim.controller import decode
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import Perturbation
from pipeline.validation.poses import (
    PoseOptions,
    PoseRegion,
    move_waypoints,
    retarget,
    sample_poses,
)
from tests.sim.grasps import GRASPS, WAYPOINT_GRASPS

PIVOT = np.array([0.0, 0.1, 0.05])


@pytest.mark.parametrize("robot, obj", [("kuka_wsg50", "power_drill"), ("kuka_allegro", "mug"),
                                        ("franka_panda", "mug"), ("so101", "golf_ball")])
def test_retargeting_to_the_resting_pose_gives_back_the_same_waypoints(robot, obj):
    cfg = load_robot_config(robot)
    genome = np.array({**GRASPS, **WAYPOINT_GRASPS}[(robot, obj)])
    again, clipped = retarget(genome, cfg, PIVOT, Perturbation())
    before, after = decode(genome, cfg), decode(again, cfg)
    assert not clipped and after.primitive == before.primitive
    assert np.allclose(after.positions, before.positions, atol=1e-12)
    turn = Rotation.from_quat(before.quaternions).inv() * Rotation.from_quat(after.quaternions)
    assert np.allclose(turn.magnitude(), 0.0, atol=1e-9)


def test_waypoints_move_rigidly_with_the_object():
    cfg = load_robot_config("kuka_wsg50")
    waypoints = decode(np.array(GRASPS[("kuka_wsg50", "power_drill")]), cfg)
    pose = Perturbation(dx=0.02, dy=-0.03, dyaw=0.5)
    moved = move_waypoints(waypoints, PIVOT, pose)
    # Seen from the object, nothing changed: same offsets once the object's motion is undone.
    turn = Rotation.from_euler("z", pose.dyaw)
    back = turn.inv().apply(moved.positions - PIVOT - [pose.dx, pose.dy, 0]) + PIVOT
    assert np.allclose(back, waypoints.positions)
    relative = (turn.inv() * Rotation.from_quat(moved.quaternions)).as_quat()
    assert np.allclose(np.abs(np.sum(relative * waypoints.quaternions, axis=1)), 1.0)
    genome, clipped = retarget(np.array(GRASPS[("kuka_wsg50", "power_drill")]), cfg, PIVOT, pose)
    assert not clipped and np.allclose(decode(genome, cfg).positions, moved.positions)


def test_waypoints_carried_out_of_the_workspace_are_clipped_and_flagged():
    cfg = load_robot_config("kuka_wsg50")
    genome = np.array(GRASPS[("kuka_wsg50", "power_drill")])
    far, clipped = retarget(genome, cfg, PIVOT, Perturbation(dx=2.0))
    assert clipped and np.abs(far).max() <= 1.0


def test_pose_regions_parse_and_sample_within_their_bounds():
    region = PoseRegion.parse("dx=-0.02:0.04, dyaw=-1:1")
    assert region.dx == (-0.02, 0.04) and region.dy == PoseRegion().dy
    poses = sample_poses(region, 50, seed=3)
    assert all(region.contains(p) for p in poses) and poses == sample_poses(region, 50, seed=3)
    assert poses != sample_poses(region, 50, seed=4)
    for bad in ("dz=0:1", "dx=1:0", "dx=a:b", "dyaw=0:inf"):
        with pytest.raises(ValueError):
            PoseRegion.parse(bad)
    assert PoseRegion.parse("dyaw=0.3").dyaw == (0.3, 0.3) and math.isfinite(region.dyaw[1])


@pytest.mark.slow
def test_replay_keeps_the_poses_a_grasp_transfers_to_and_reports_the_rate(tmp_path, make_run_dir,
                                                                          run_replay, ingested):
    from pipeline.formats.episodes import initial_observation, read_replay
    from pipeline.sim.scene import World
    from pipeline.validation.validate import play_actions

    grasp = GRASPS[("kuka_wsg50", "power_drill")]
    options = PoseOptions(3, PoseRegion.parse("dx=-0.02:0.02,dy=-0.02:0.02,dyaw=-0.1:0.1"))
    run_dir = make_run_dir(tmp_path, [grasp])
    out = run_replay(run_dir, trials=0, poses=options)
    transfer = out["pose_transfer"]
    assert out["reproduced"] == 1 and transfer["attempts"] == 3
    assert len(transfer["per_pose"]) == 3 and list(transfer["per_grasp"]) == ["0"]
    assert out["posed_demos"] == transfer["successes"] == round(3 * transfer["transfer_rate"])
    assert out["posed_demos"] >= 1  # small offsets of the committed drill grasp transfer
    with h5py.File(run_dir / "replay" / "grasps.h5") as h5:
        names = list(h5)
        posed = [n for n in names if n != "grasp_00000"]
        assert all(h5[n].attrs["retargeted_from"] == "grasp_00000" for n in posed)
        name = posed[0]
        pose = Perturbation(*h5[name].attrs["pose"])
        assert h5[name]["control_step"][0] == -1  # its own initial state, at its pose
        actions = np.column_stack([h5[name]["arm_targets"][1:], h5[name]["gripper_closed"][1:]])
        final = h5[name]["object_pose"][-1]
        primitive = json.loads(h5[name].attrs["result"])["primitive"]
    with World(load_robot_config("kuka_wsg50"), ingested("power_drill")) as world:
        played = play_actions(world, actions, primitive, pose=pose)
        initial = initial_observation(world)
    # Exports start each episode where its object started: the pose's own first row.
    episodes = {e.name: e for e in read_replay(run_dir / "replay" / "grasps.h5", initial)}
    shift = episodes[name].obs["object_pose"][0, :2] - initial["object_pose"][:2]
    assert np.linalg.norm(shift - [pose.dx, pose.dy]) < 0.01  # the COM turns with the yaw too
    assert np.array_equal(episodes[name].attrs["pose"], [pose.dx, pose.dy, pose.dyaw])
    assert episodes[name].attrs["retargeted_from"] == "grasp_00000"
    assert np.array_equal(episodes["grasp_00000"].attrs["pose"], [0, 0, 0])
    assert played["held"] and np.array_equal(played["object_position"], final[:3])


def test_the_card_describes_and_plots_the_pose_distribution(tmp_path):
    from pipeline.card.plots import pose_distribution
    from pipeline.card.text import POSE_PLOT, _poses
    from pipeline.validation.poses import transfer_table

    poses = sample_poses(PoseRegion(), 4, seed=0)
    table = {"count": 4, "seed": 0, "region": vars(PoseRegion()),
             **transfer_table([7, 9], [[True, False, True, True], [False, False, True, False]],
                              poses)}
    assert table["transfer_rate"] == 0.5 and table["per_grasp"] == {"7": 0.75, "9": 0.25}
    assert [p["rate"] for p in table["per_pose"]] == [0.5, 0.0, 1.0, 0.5]
    pose_distribution(table, tmp_path / POSE_PLOT)
    assert (tmp_path / POSE_PLOT).read_bytes().startswith(b"\x89PNG")
    text = "\n".join(_poses({"pose_transfer": table, "posed_demos": 4}))
    assert "Transfer rate 50.0% of 8 attempts" in text and POSE_PLOT in text
    assert _poses({}) == []


def test_replay_settings_name_the_poses_only_when_asked_for(tmp_path):
    # Runs made before pose-diverse demos (or without them) keep their settings: no rerun.
    from pipeline.core.rundir import RunDir
    from pipeline.stages.replay import Replay, ReplayConfig

    run = RunDir(tmp_path)
    plain = Replay().settings(ReplayConfig("kuka_wsg50", "power_drill"), run)
    posed = Replay().settings(ReplayConfig("kuka_wsg50", "power_drill",
                                           poses=PoseOptions(5, PoseRegion(), seed=2)), run)
    assert "poses" not in plain
    assert posed == {**plain, "poses": {"count": 5, "seed": 2, "region": vars(PoseRegion())}}
