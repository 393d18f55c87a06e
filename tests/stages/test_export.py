"""Export stage: which existing dataset folder it may replace without --force."""

from __future__ import annotations

import json

import pytest

from pipeline.formats.destination import exported_from

pytestmark = pytest.mark.slow  # real physics end to end


def _generate_manifest(run_dir, **config):
    (run_dir / "generate").mkdir(parents=True, exist_ok=True)
    (run_dir / "generate" / "manifest.json").write_text(json.dumps({"config": config}))


def _dataset(destination, run_dir, **config):
    destination.mkdir(parents=True, exist_ok=True)
    (destination / "dataset_info.json").write_text(json.dumps(
        {"run_dir": str(run_dir.resolve()), "stages": {"generate": {"config": config}}}))


def test_only_an_earlier_export_of_the_same_growing_run_is_replaced(tmp_path):
    run_dir, destination = tmp_path / "run", tmp_path / "datasets" / "mug"
    _generate_manifest(run_dir, seed=0, budget=10000)
    destination.mkdir(parents=True)
    assert not exported_from(destination, run_dir)  # someone else's folder
    _dataset(destination, tmp_path / "elsewhere", seed=0, budget=5000)
    assert not exported_from(destination, run_dir)
    _dataset(destination, run_dir, seed=0, budget=5000)
    assert exported_from(destination, run_dir)  # the run grew (generate --extend)
    (tmp_path / "x").mkdir()
    assert exported_from(destination, tmp_path / "x" / ".." / "run")
    _dataset(destination, run_dir, seed=1, budget=5000)
    assert not exported_from(destination, run_dir)  # the run directory was reused for another
    _dataset(destination, run_dir, seed=0, budget=20000)
    assert not exported_from(destination, run_dir)  # a bigger dataset is never replaced quietly
    legacy = {"stages": {"generate": {"config": {"seed": 0, "budget": 5000}, "outputs": {
        "success_archive": str(run_dir / "generate" / "success_archive.csv")}}}}
    (destination / "dataset_info.json").write_text(json.dumps(legacy))
    assert exported_from(destination, run_dir)  # exported before run_dir was recorded
    (destination / "dataset_info.json").write_text("{ not json")
    assert not exported_from(destination, run_dir)


def test_a_dataset_from_before_the_robot_hash_is_still_this_runs(tmp_path):
    run_dir, destination = tmp_path / "run", tmp_path / "datasets" / "mug"
    _generate_manifest(run_dir, seed=0, budget=10000, robot_sha256="abc")
    _dataset(destination, run_dir, seed=0, budget=5000)  # recorded no robot_sha256
    assert exported_from(destination, run_dir)
    _dataset(destination, run_dir, seed=0, budget=5000, robot_sha256="another robot")
    assert not exported_from(destination, run_dir)


def test_make_dataset_with_extend_grows_the_dataset_in_place(tmp_path, capsys):
    from pipeline.cli import main

    def dataset(budget: int, *extra: str) -> int:
        return main(["dataset", "--robot", "kuka_wsg50", "--object", "power_drill",
                     "--budget", str(budget), "--batch-size", "10", "--initial-population", "10",
                     "--n-ed", "4", "--robustness-trials", "0", "--executor", "serial",
                     "--run-dir", str(tmp_path / "run"), "--dataset-dir",
                     str(tmp_path / "dataset"), *extra])

    assert dataset(10) == 0
    capsys.readouterr()
    assert dataset(20, "--extend") == 0
    out = capsys.readouterr().out
    assert "difficulty: up to date" in out  # nothing upstream of generate reruns
    # replay reruns only if the success archive changed; the card describes generate, so export
    # always does
    assert "export: its inputs changed" in out
    info = json.loads((tmp_path / "dataset" / "dataset_info.json").read_text())
    assert info["stages"]["generate"]["config"]["budget"] == 20
    assert info["stages"]["generate"]["outputs"]["summary"]["extended_from"] == [10]


def test_the_export_stage_ships_a_real_grasp_in_every_format(tmp_path, capsys, plant_archive):
    import h5py
    import pandas as pd
    import torch
    from mcap.reader import make_reader

    from pipeline.cli import main
    from pipeline.formats.loaders import LeRobotFrames, RobomimicFrames
    from pipeline.formats.mcap import decoder_factories
    from tests.sim.grasps import GRASPS

    run_dir, dataset = tmp_path / "run", tmp_path / "dataset"
    common = ["--robot", "kuka_wsg50", "--object", "power_drill", "--executor", "serial",
              "--run-dir", str(run_dir)]
    search = ["--budget", "4", "--batch-size", "4", "--initial-population", "4"]
    assert main(["generate", *common, *search]) == 0
    # A search this short finds nothing: put a known grasp in its success archive instead.
    row = {"cell": 7, "success": True, "fitness": 0.5, "descriptor_x": 0.0,
           "descriptor_y": 0.0, "descriptor_z": 0.0}
    row.update({f"gene_{k}": g for k, g in enumerate(GRASPS[("kuka_wsg50", "power_drill")])})
    plant_archive(run_dir, pd.DataFrame([row]))
    export = ["export", *common, "--robustness-trials", "0", "--valid-fraction", "0",
              "--dataset-dir", str(dataset)]
    capsys.readouterr()
    assert main(export) == 2  # the search's flags must be repeated, and the error says which
    assert ("(budget: 4 → 5000; params.batch_size: 4 → 100; params.initial_population: 4 → 100)"
            in capsys.readouterr().err)
    assert main([*export, *search]) == 0
    out, err = capsys.readouterr()
    assert "export: 1 grasps" in out
    assert "Map:" not in err and "Warning" not in err  # third-party chatter is silenced
    assert "export: 100%" in err  # our one progress bar (3 formats × 1 episode)
    info = json.loads((dataset / "dataset_info.json").read_text())
    assert info["demos"] == 1 and info["mcap_messages"] > 0
    assert info["ee_link"] == "lbr_iiwa_link_7" and info["valid_demos"] == 0
    card = (dataset / "README.md").read_text()
    assert "`grasps_robomimic.hdf5`: 1 demos" in card and "lerobot-train" in card
    assert "`observation.environment_state`" in card and "lbr_iiwa_link_7" in card
    lerobot_info = json.loads((dataset / "lerobot" / "meta" / "info.json").read_text())
    assert lerobot_info["splits"] == {"train": "0:1"}
    assert json.loads((dataset / "lerobot" / "splits.json").read_text()) == {"train": [0],
                                                                            "valid": []}
    frames = LeRobotFrames(dataset / "lerobot", info["lerobot_repo_id"])
    robomimic = RobomimicFrames(dataset / "grasps_robomimic.hdf5")
    assert len(frames) == len(robomimic) > 0  # the same episode in both
    assert frames[0]["action"].shape == robomimic[0]["action"].shape
    raw = RobomimicFrames(dataset / "grasps_robomimic.hdf5", raw_actions=True)
    assert torch.allclose(frames[0]["action"], raw[0]["action"], atol=1e-5)
    assert torch.allclose(frames[0]["observation"][:, :11], raw[0]["observation"][:, :11])
    with h5py.File(dataset / "grasps_robomimic.hdf5") as h5:
        demo = h5["data/demo_0"]
        assert json.loads(h5["data"].attrs["env_args"])["type"] == 2
        assert "next_obs/gripper_closed" in demo and demo["obs/gripper_closed"].ndim == 2
        assert abs(demo["actions"][:]).max() <= 1.0
    with open(dataset / "grasps.mcap", "rb") as handle:
        messages = list(make_reader(handle, decoder_factories=decoder_factories())
                        .iter_decoded_messages())
    assert len(messages) == info["mcap_messages"]
    assert {m.schema.name for m in messages if m.schema.encoding == "protobuf"} == {
        "foxglove.FrameTransforms", "foxglove.PoseInFrame", "foxglove.SceneUpdate",
        "foxglove.JointStates"}
    joint_states = next(m.decoded_message for m in messages if m.channel.topic == "/joint_states")
    assert [j.name for j in joint_states.joints][:7] == [f"J{i}" for i in range(7)]  # the SDF's
    for name in ("coverage.png", "trajectories.png", "gallery.png", "gallery.gif",
                 "decomposition.png"):
        assert (dataset / name).stat().st_size > 0
    assert "![gallery](gallery.png)" in card and "![gallery](gallery.gif)" in card


def _tiny_dataset(tmp_path, dataset_dir, *extra: str, run: str = "run") -> int:
    from pipeline.cli import main

    return main(["dataset", "--robot", "kuka_wsg50", "--object", "power_drill", "--budget", "8",
                 "--batch-size", "4", "--initial-population", "4", "--n-ed", "4",
                 "--robustness-trials", "0", "--executor", "serial", "--run-dir",
                 str(tmp_path / run), "--dataset-dir", str(dataset_dir), *extra])


def test_a_rerun_keeps_what_the_user_put_in_the_dataset_and_redoes_what_was_deleted(tmp_path,
                                                                                   capsys):
    from pipeline.formats.dataset_folder import LIST_NAME, file_table

    dest = tmp_path / "dataset"
    assert _tiny_dataset(tmp_path, dest) == 0
    # What the README's lerobot-train recipe once wrote inside the folder, and a user's notes.
    (dest / "outputs" / "act").mkdir(parents=True)
    (dest / "outputs" / "act" / "model.safetensors").write_bytes(b"weights")
    (dest / "lerobot" / "notes.md").write_text("my notes")
    written = json.loads((dest / LIST_NAME).read_text())["files"]
    assert set(written) == set(file_table(dest)) - {"outputs/act/model.safetensors",
                                                    "lerobot/notes.md"}
    for extra in (["--force", "export"], ["--extend", "--budget", "12"]):
        assert _tiny_dataset(tmp_path, dest, *extra) == 0
        assert (dest / "outputs" / "act" / "model.safetensors").read_bytes() == b"weights"
        assert (dest / "lerobot" / "notes.md").read_text() == "my notes"
    capsys.readouterr()
    (dest / "grasps_robomimic.hdf5").unlink()
    assert _tiny_dataset(tmp_path, dest, "--budget", "12") == 0
    out = capsys.readouterr().out
    assert f"export: {dest / 'grasps_robomimic.hdf5'} is missing, rerunning" in out
    assert (dest / "grasps_robomimic.hdf5").exists()
    assert (dest / "outputs" / "act" / "model.safetensors").read_bytes() == b"weights"
    # Through a symbolic link: the files move inside the folder it points to, nothing is left.
    link = tmp_path / "link"
    link.symlink_to(dest)
    assert _tiny_dataset(tmp_path, link, "--budget", "12", "--force", "export") == 0
    assert link.is_symlink() and (dest / LIST_NAME).exists()
    assert not [p for p in tmp_path.iterdir() if ".old-" in p.name or ".partial-" in p.name]


def test_a_dataset_in_an_older_layout_is_written_again_not_reused(tmp_path, capsys):
    """A dataset exported by a version that wrote another layout (the 7-value environment
    state) is stale: the rerun exports it again once, then finds it up to date."""
    dest = tmp_path / "dataset"
    assert _tiny_dataset(tmp_path, dest) == 0
    manifest_path = tmp_path / "run" / "export" / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    today = manifest["config"].pop("layout_sha256")  # as exports before the layout was recorded
    manifest_path.write_text(json.dumps(manifest))
    capsys.readouterr()
    assert _tiny_dataset(tmp_path, dest) == 0
    out = capsys.readouterr().out
    assert "export: its inputs changed (layout_sha256), rerunning" in out
    assert json.loads(manifest_path.read_text())["config"]["layout_sha256"] == today
    assert _tiny_dataset(tmp_path, dest) == 0
    assert "export: up to date" in capsys.readouterr().out


def test_a_dataset_of_another_run_is_refused_before_the_search(tmp_path, capsys):
    dest = tmp_path / "dataset"
    assert _tiny_dataset(tmp_path, dest) == 0
    capsys.readouterr()
    assert _tiny_dataset(tmp_path, dest, run="other") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds another qd-grasp dataset" in err[0]
    assert not (tmp_path / "other" / "ingest" / "manifest.json").exists()  # nothing ran
