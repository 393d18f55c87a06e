"""The robots added as data (the Franka Panda, the SO-101): a real replay of one of their grasps
exports to files that lerobot's own training entry point and robomimic's SequenceDataset take."""

from __future__ import annotations

import json

import pytest

from pipeline.formats.bundle import HDF5_NAME, LEROBOT_NAME, Source, write_formats
from tests.formats.training import lerobot_train
from tests.sim.grasps import WAYPOINT_GRASPS

pytestmark = pytest.mark.slow  # real replays and a lerobot-train run per robot

#: object, action size, cameras (LeRobot's SO-101 layout has no environment state, as
#: lerobot-record writes none: ACT needs an image there)
ROBOTS = {"franka_panda": ("mug", 8, ()), "so101": ("golf_ball", 6, ("front",))}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def exported(request, tmp_path_factory, make_run_dir, run_replay):
    """(robot, replay summary, export folder, export outputs) of the robot's grasp replayed
    twice (one train, one valid episode). The Panda is named by a copy of its YAML elsewhere,
    as a user's robot is (``--robot path/to/my_robot.yaml``)."""
    import shutil

    from pipeline.objects.assets import ingest_object
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.util.paths import CONFIG_DIR

    robot = request.param
    obj, _, cameras = ROBOTS[robot]
    genome = WAYPOINT_GRASPS[(robot, obj)]
    folder = tmp_path_factory.mktemp(robot)
    if robot == "franka_panda":
        robot = str(shutil.copy(CONFIG_DIR / "robots" / "franka_panda.yaml", folder / "my.yaml"))
    run_dir = make_run_dir(folder, [genome, genome], robot=robot, obj=obj, closing="waypoint")
    summary = run_replay(run_dir, robot=robot, obj=obj, trials=0, cameras=cameras,
                         image_size=32)
    manifest = ingest_object(obj, robot=load_robot_config(robot), log=lambda *a: None)
    out = write_formats(folder / "data", Source(run_dir / "replay" / "grasps.h5", robot,
                                                manifest, valid_fraction=0.5), {})
    return request.param, summary, folder / "data", out


def test_the_grasp_reproduces_at_full_fidelity(exported):
    robot, summary, _, _ = exported
    assert summary["candidates"] == summary["reproduced"] == 2, (robot, summary)


def test_lerobot_train_runs_act_on_the_export_and_policy_eval_drives_it(exported, tmp_path):
    from pipeline.cli import main

    robot, _, data, out = exported
    assert out["lerobot_repo_id"] == f"qd-grasp/{robot}_{ROBOTS[robot][0]}"  # not the path
    root = data / LEROBOT_NAME
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["features"]["action"]["shape"] == [ROBOTS[robot][1]]
    videos = ("--dataset.video_backend=pyav", "--policy.pretrained_backbone_weights=null")
    log = lerobot_train("act", root, out["lerobot_repo_id"], tmp_path / "train", save=True,
                        extra=videos if ROBOTS[robot][2] else ())
    assert "dataset.num_episodes=1" in log and "step:2 " in log and "End of training" in log
    # The SO-101's export is in its own LeRobot layout (degrees, gripper 0-100, 30 fps): the
    # policy is driven in it, asked once per frame of its 30 (ours: once per 24 Hz step).
    assert main(["policy-eval", "--robot", robot, "--object", ROBOTS[robot][0], "--policy",
                 str(tmp_path / "train"), "--episodes", "1", "--record", "1",
                 "--out", str(tmp_path / "eval")]) == 0
    report = json.loads((tmp_path / "eval" / "report.json").read_text())
    own = robot == "so101"
    assert report["layout"] == ({"robot_type": "so_follower", "fps": 30} if own else "qd-grasp")
    (episode,) = report["per_episode"]
    assert episode["policy_frames"] == (-(-episode["steps"] * 30 // 24) if own
                                        else episode["steps"])
    assert (tmp_path / "eval" / "rollouts.mcap").stat().st_size > 0


def test_robomimic_sequence_dataset_loads_the_export(exported):
    pytest.importorskip("robomimic")
    from robomimic.config import config_factory
    from robomimic.utils import file_utils, obs_utils, train_utils

    from pipeline.formats.episodes import OBS_KEYS

    robot, _, data, _ = exported
    path = str(data / HDF5_NAME)
    config = config_factory("bc")
    with config.values_unlocked():
        config.train.data = path
        config.train.hdf5_filter_key, config.train.hdf5_validation_filter_key = "train", "valid"
        config.experiment.validate = True
        config.train.seq_length = 1
        config.observation.modalities.obs.low_dim = list(OBS_KEYS)
    obs_utils.initialize_obs_utils_with_config(config)
    shape_meta = file_utils.get_shape_metadata_from_dataset(path,
                                                            all_obs_keys=config.all_obs_keys)
    assert shape_meta["ac_dim"] == ROBOTS[robot][1]
    train, valid = train_utils.load_data_for_training(config, obs_keys=shape_meta["all_obs_keys"])
    assert len(train) > 0 and len(valid) > 0


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_pose_diverse_demos_retarget_the_grasp(robot, tmp_path, make_run_dir, run_replay,
                                               capsys):
    from pipeline.validation.poses import PoseOptions, PoseRegion

    obj = ROBOTS[robot][0]
    run_dir = make_run_dir(tmp_path, [WAYPOINT_GRASPS[(robot, obj)]], robot=robot, obj=obj,
                           closing="waypoint")
    options = PoseOptions(3, PoseRegion.parse("dx=-0.01:0.01,dy=-0.01:0.01,dyaw=-0.1:0.1"))
    out = run_replay(run_dir, robot=robot, obj=obj, trials=0, poses=options)
    assert out["reproduced"] == 1 and out["pose_transfer"]["attempts"] == 3
    assert out["posed_demos"] >= 1  # a 1 cm, 0.1 rad move of a robustness-1.0 grasp transfers
    # No camera, and the SO-101's own layout has no object pose: said before the replay runs.
    warned = "cannot see where the object is" in capsys.readouterr().err
    assert warned == (robot == "so101")


def test_the_export_and_a_copy_as_another_object_merge_videos_too(exported, tmp_path):
    """Merged with a copy of itself as a second object (``pipeline.formats.merge``): lerobot
    re-encodes the cut-out valid episode and joins the SO-101's videos (its own layout)."""
    import shutil

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from pipeline.core import compat
    from pipeline.formats import dataset_folder
    from pipeline.formats.merge import merge

    robot, summary, data, out = exported
    obj, _, cameras = ROBOTS[robot]
    first = shutil.copytree(data, tmp_path / obj)
    info = {"robot": robot, "object": obj, "demos": out["demos"], "cameras": out["cameras"],
            "lerobot_layout": out.get("layout_info", {}).get("lerobot_layout"),
            "stages": {"replay": {"outputs": summary}}, "producer": compat.PRODUCER}
    for folder, name in ((first, obj), (tmp_path / "other", f"other_{obj}")):
        if folder != first:
            shutil.copytree(first, folder)
        (folder / dataset_folder.INFO_NAME).write_text(json.dumps({**info, "object": name}))
        dataset_folder.seal(folder)
    merged = merge([first, tmp_path / "other"], tmp_path / "all")
    ds = LeRobotDataset(merged["lerobot_repo_id"], root=tmp_path / "all" / LEROBOT_NAME,
                        video_backend="pyav")
    assert ds.meta.total_episodes == 4
    assert ds.meta.video_keys == [f"observation.images.{c}" for c in cameras]
    if cameras:
        assert ds[len(ds) - 1]["observation.images.front"].shape[-2:] == (32, 32)
        assert "LeRobot's own `so_follower` layout" in (tmp_path / "all" / "README.md").read_text()
