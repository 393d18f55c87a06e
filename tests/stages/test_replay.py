"""Replay stage: elites reproduce from their genome alone, trajectories and robustness kept."""

from __future__ import annotations

import argparse
import json

import h5py
import numpy as np
import pandas as pd
import pytest

from pipeline.core.rundir import RunDir
from pipeline.sim.robot_config import load_robot_config
from pipeline.stages.replay import Replay
from pipeline.validation.validate import RobustnessOptions, perturbations
from tests.sim.grasps import GRASPS, NEVER_TOUCHES

pytestmark = pytest.mark.slow  # real physics end to end


def test_replay_keeps_reproducing_grasps_drops_others_and_scores_robustness(tmp_path, make_run_dir,
                                                                            run_replay):
    grasp = GRASPS[("kuka_wsg50", "power_drill")]
    run_dir = make_run_dir(tmp_path, [grasp, NEVER_TOUCHES])  # the second one cannot reproduce
    folder = run_dir / "replay"
    folder.mkdir()
    out = run_replay(run_dir, trials=2)
    assert out["candidates"] == 2 and out["reproduced"] == 1 and out["cells"] == 1
    assert out["reproduction_rate"] == 0.5 and out["dropped"] == [1]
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


def _contents(path) -> dict:
    with h5py.File(path) as h5:
        return {name: ({k: str(v) for k, v in h5[name].attrs.items()},
                       {k: h5[name][k][()].tolist() for k in h5[name]}) for name in h5}


def test_an_interrupted_replay_resumes_and_writes_the_same_grasps(tmp_path, monkeypatch,
                                                                  make_run_dir, run_replay):
    import pipeline.core.chunks as chunked
    import pipeline.stages.replay as stage
    from pipeline.core.executors import Executor, make_executor

    grasp = GRASPS[("kuka_wsg50", "power_drill")]
    genomes = [grasp, NEVER_TOUCHES, grasp]
    monkeypatch.setattr(stage, "CHUNK", 1)
    reference = make_run_dir(tmp_path / "reference", genomes)
    (reference / "replay").mkdir()
    expected = run_replay(reference, trials=1)

    class InterruptedOnSecondChunk(Executor):
        def __init__(self, *a):
            self.inner, self.calls = make_executor(*a), 0

        def map(self, items):
            self.calls += 1
            if self.calls == 2:
                raise KeyboardInterrupt
            return self.inner.map(items)

        def close(self):
            self.inner.close()

    run_dir = make_run_dir(tmp_path, genomes)
    folder = run_dir / "replay"
    folder.mkdir()
    chunks = RunDir(run_dir).replay.chunks
    monkeypatch.setattr(chunked, "make_executor", InterruptedOnSecondChunk)
    with pytest.raises(KeyboardInterrupt):
        run_replay(run_dir, trials=1)
    assert not (folder / "grasps.h5").exists()  # nothing that looks finished
    assert sorted(p.name for p in chunks.iterdir()) == ["00000.h5"]
    # As if killed while writing chunk 2 (a temporary file), or after renaming it but before
    # its progress was saved: neither is resumed from.
    with h5py.File(chunks / "00001.h5", "w") as h5:
        h5.create_group("grasp_00001").create_dataset("joint_positions", data=[0.0])
    (chunks / ".00001.h5.x1y2.tmp").write_bytes(b"half an HDF5 file")
    monkeypatch.setattr(chunked, "make_executor", make_executor)
    lines = []
    out = run_replay(run_dir, log=lines.append, trials=1)
    assert "replay: resuming at 1/3 grasps" in lines
    assert out == {**expected, "grasps": str(folder / "grasps.h5")}
    assert out["reproduced"] == 2 and out["dropped"] == [1]
    assert _contents(folder / "grasps.h5") == _contents(reference / "replay" / "grasps.h5")
    # The same bytes, too: the file is made from the chunks at the end, however often stopped.
    assert ((folder / "grasps.h5").read_bytes()
            == (reference / "replay" / "grasps.h5").read_bytes())
    assert not chunks.exists() and not RunDir(run_dir).replay.progress.exists()


def test_perturbations_depend_only_on_the_cell():
    options = RobustnessOptions(trials=3)
    assert perturbations(options, 7) == perturbations(options, 7)
    assert perturbations(options, 7) != perturbations(options, 8)
    dx = [p.dx for p in perturbations(RobustnessOptions(trials=400), 1)]
    assert abs(np.std(dx) - 0.005) < 0.001


def test_replay_records_camera_images_and_export_keeps_them(tmp_path, make_run_dir, run_replay):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from pipeline.formats.episodes import initial_observation, read_replay, replay_cameras
    from pipeline.formats.lerobot import write_lerobot
    from pipeline.objects.assets import asset_from_manifest
    from pipeline.sim.scene import World

    run_dir = make_run_dir(tmp_path, [GRASPS[("kuka_wsg50", "power_drill")]])
    folder = run_dir / "replay"
    folder.mkdir()
    run_replay(run_dir, trials=0, cameras=("front", "wrist"), image_size=32)
    grasps = folder / "grasps.h5"
    assert replay_cameras(grasps) == (["front", "wrist"], 32)
    manifest = json.loads((run_dir / "ingest" / "object.json").read_text())
    with World(load_robot_config("kuka_wsg50"), asset_from_manifest(manifest)) as world:
        initial = initial_observation(world, ["front", "wrist"], 32)  # frame 0's images too
    episode = next(read_replay(grasps, initial))
    images = episode.obs["image_front"]
    assert images.shape == (len(episode), 32, 32, 3) and images.dtype == np.uint8
    assert images.std() > 0  # a real picture, not a blank frame
    root = tmp_path / "lerobot"
    write_lerobot(root, read_replay(grasps, initial), repo_id="t/cam", fps=24,
                  robot_type="kuka_wsg50", task="grasp", joint_names=[f"j{i}" for i in range(11)],
                  arm_joints=7, cameras=["front", "wrist"], image_size=32)
    frame = LeRobotDataset("t/cam", root=root)[0]
    assert frame["observation.images.wrist"].shape == (3, 32, 32)  # LeRobot returns CHW


def test_unknown_camera_is_a_user_error(tmp_path):
    import pytest

    from pipeline.util.errors import UserError

    args = argparse.Namespace(robot="kuka_wsg50", object="mug", robustness_trials=1,
                              cameras="top", image_size=64, executor="serial", workers=None,
                              scheduler=None, protocol="paper")
    with pytest.raises(UserError, match="unknown camera"):
        Replay().configure(args)


@pytest.mark.parametrize("robot, obj", [("kuka_wsg50", "power_drill"), ("kuka_allegro", "mug")])
def test_recorded_actions_replay_the_rollout_exactly(robot, obj, ingested):
    # Every motor command falls on a control step (the reflex closes on the next one), so the
    # 24 Hz actions of a demonstration reproduce it bit for bit from the reset scene.
    from pipeline.sim.evaluation import evaluate
    from pipeline.sim.scene import World
    from pipeline.validation.validate import play_actions

    with World(load_robot_config(robot), ingested(obj, robot)) as world:
        result = evaluate(world, np.array(GRASPS[(robot, obj)]), record=True)
        t = result.trajectory
        actions = np.column_stack([t["arm_targets"], t["gripper_closed"]])
        played = play_actions(world, actions, result.primitive)
    assert result.success and played["held"]
    assert np.array_equal(played["object_position"], t["object_pose"][-1, :3])
    assert np.array_equal(played["object_orientation"], t["object_pose"][-1, 3:])


def test_every_distinct_success_is_replayed_not_only_each_cells_elite(tmp_path, make_run_dir,
                                                                       run_replay):
    from pipeline.objects.catalogue import file_sha256

    grasp = np.array(GRASPS[("kuka_wsg50", "power_drill")])
    twin = grasp.copy()
    twin[5] += 1e-9  # another genome of the same grasp, in the same cell
    run_dir = make_run_dir(tmp_path, [grasp])
    files = RunDir(run_dir).generate
    # The search found the grasp, the same genome again, and its twin: three successes, one cell.
    rows = pd.DataFrame({"evaluation": [3, 40, 77], "cell": 5, "success": True,
                         "fitness": 0.5, "descriptor_x": 0.0, "descriptor_y": 0.0,
                         "descriptor_z": 0.0})
    for k in range(18):
        rows[f"gene_{k}"] = [grasp[k], grasp[k], twin[k]]
    rows.to_csv(files.successes, index=False, float_format="%.17g")
    manifest = json.loads(files.manifest.read_text())
    manifest["outputs"].update(successes_sha256=file_sha256(files.successes), successes=3)
    files.manifest.write_text(json.dumps(manifest))
    out = run_replay(run_dir, grasps="all", trials=1)
    assert out["grasp_set"] == "all" and out["candidates"] == 2  # the repeated genome once
    assert out["reproduced"] == 2 and out["cells"] == 1
    with h5py.File(RunDir(run_dir).replay.grasps) as h5:
        assert [int(h5[g].attrs["key"]) for g in h5] == [3, 77]  # labelled by evaluation
        assert {int(h5[g].attrs["cell"]) for g in h5} == {5}
    elites = run_replay(make_run_dir(tmp_path / "elites", [grasp]), trials=1)
    assert elites["grasp_set"] == "elites" and elites["candidates"] == 1
