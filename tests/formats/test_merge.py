"""One dataset of many objects (``pipeline.formats.merge``): two real per-object exports (the
drill and the mug, kuka_wsg50) merged; lerobot loads and trains on it, robomimic reads it."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pandas as pd
import pytest

from pipeline.core import compat
from pipeline.formats import dataset_folder
from pipeline.formats.bundle import HDF5_NAME, LEROBOT_NAME, Source, write_formats
from pipeline.formats.hdf5 import raw_actions
from pipeline.formats.lerobot import EPISODES_META, SPLITS
from pipeline.formats.merge import merge
from pipeline.util.errors import UserError
from tests.formats.training import lerobot_train
from tests.sim.grasps import GRASPS

pytestmark = pytest.mark.slow  # real replays, exports and a lerobot-train run behind it


def _export(folder, grasps, obj: str, summary: dict):
    """A finished per-object dataset folder as export leaves it (formats, info, file list)."""
    from pipeline.objects.assets import ingest_object
    from pipeline.sim.robot_config import load_robot_config

    manifest = ingest_object(obj, robot=load_robot_config("kuka_wsg50"), log=lambda *a: None)
    out = write_formats(folder, Source(grasps, "kuka_wsg50", manifest, valid_fraction=0.5), {})
    info = {"robot": "kuka_wsg50", "object": obj, "demos": out["demos"],
            "valid_demos": out["valid_demos"], "cameras": out["cameras"],
            "lerobot_repo_id": out["lerobot_repo_id"], "stages": {"replay": {"outputs": summary}},
            "producer": compat.PRODUCER}
    (folder / dataset_folder.INFO_NAME).write_text(json.dumps(info))
    dataset_folder.seal(folder)
    return folder


@pytest.fixture(scope="module")
def sources(tmp_path_factory, replay_run, make_run_dir, run_replay):
    """(drill dataset, mug dataset): each one grasp replayed twice, one train, one valid."""
    folder = tmp_path_factory.mktemp("sources")
    drill = _export(folder / "power_drill", replay_run / "replay" / "grasps.h5", "power_drill",
                    {})
    genome = GRASPS[("kuka_wsg50", "mug")]
    run_dir = make_run_dir(folder / "mug_run", [genome, genome], obj="mug")
    summary = run_replay(run_dir, obj="mug", trials=0)
    mug = _export(folder / "mug", run_dir / "replay" / "grasps.h5", "mug", summary)
    return drill, mug


@pytest.fixture(scope="module")
def merged(sources, tmp_path_factory):
    out = tmp_path_factory.mktemp("merged") / "all"
    return out, merge(list(sources), out)


@pytest.fixture(scope="module")
def heldout(sources, tmp_path_factory):
    out = tmp_path_factory.mktemp("heldout") / "all"
    return out, merge(list(sources), out, heldout=["mug"])


def _table(out) -> pd.DataFrame:
    return pd.read_parquet(out / LEROBOT_NAME / EPISODES_META)


def test_the_merged_lerobot_dataset_loads_with_each_episodes_object(merged):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out, info = merged
    ds = LeRobotDataset(info["lerobot_repo_id"], root=out / LEROBOT_NAME)
    assert ds.meta.total_episodes == info["demos"] == 4
    table = _table(out)
    assert list(table["episode_index"]) == [0, 1, 2, 3]
    assert list(table["object"]) == ["power_drill", "mug", "power_drill", "mug"]
    assert list(table["split"]) == ["train", "train", "valid", "valid"]
    starts = ds.meta.episodes["dataset_from_index"]
    tasks = [ds[int(start)]["task"] for start in starts]
    assert tasks == [f"grasp the {o.replace('_', ' ')} and lift it" for o in table["object"]]
    assert json.loads((out / LEROBOT_NAME / SPLITS).read_text()) == {"train": [0, 1],
                                                                     "valid": [2, 3]}
    assert dataset_folder.damage(out) == []  # sealed: every file listed with its hash
    card = (out / "README.md").read_text()
    assert "| mug | 2 | 1 | 1 | 0 | 2 |" in card and "MCAP" in card


def test_held_out_objects_are_a_split_of_their_own(heldout):
    out, info = heldout
    table = _table(out)
    mugs = list(table.index[table["object"] == "mug"])
    assert mugs == [2, 3] and list(table["split"][mugs]) == ["heldout"] * 2
    assert list(table["source_split"][mugs]) == ["train", "valid"]
    splits = json.loads((out / LEROBOT_NAME / SPLITS).read_text())
    assert splits == {"train": [0], "valid": [1], "heldout": mugs}
    info_json = json.loads((out / LEROBOT_NAME / "meta" / "info.json").read_text())
    assert info_json["splits"] == {"train": "0:1", "valid": "1:2", "heldout": "2:4"}
    with h5py.File(out / HDF5_NAME, "r") as h5:
        assert [n.decode() for n in h5["mask/heldout"]] == ["demo_2", "demo_3"]
        assert {h5[f"data/demo_{i}"].attrs["object"] for i in mugs} == {"mug"}
    assert info["heldout_objects"] == ["mug"] and "`mug`: objects never seen" in (
        out / "README.md").read_text()


def test_raw_actions_are_the_sources_after_the_merge(heldout, sources):
    out, _ = heldout
    folders = {f.name: f for f in sources}
    with h5py.File(out / HDF5_NAME, "r") as h5:
        demos = {name: (g.attrs["object"], g.attrs["source_demo"])
                 for name, g in h5["data"].items()}
    for name, (obj, source_demo) in demos.items():
        np.testing.assert_allclose(raw_actions(out / HDF5_NAME, name),
                                   raw_actions(folders[obj] / HDF5_NAME, source_demo), atol=1e-5)


def test_lerobot_train_runs_act_on_the_merged_train_split(merged, tmp_path):
    out, info = merged
    log = lerobot_train("act", out / LEROBOT_NAME, info["lerobot_repo_id"], tmp_path / "train",
                        save=False)
    assert "dataset.num_episodes=2" in log and "step:2 " in log and "End of training" in log


def test_robomimic_sequence_dataset_loads_the_merged_file(heldout):
    pytest.importorskip("robomimic")
    from robomimic.config import config_factory
    from robomimic.utils import file_utils, obs_utils, train_utils

    from pipeline.formats.episodes import OBS_KEYS

    path = str(heldout[0] / HDF5_NAME)
    config = config_factory("bc")
    with config.values_unlocked():
        config.train.data = path
        config.train.hdf5_filter_key, config.train.hdf5_validation_filter_key = "train", "heldout"
        config.experiment.validate = True  # else robomimic ignores the validation filter key
        config.train.seq_length = 1
        config.observation.modalities.obs.low_dim = list(OBS_KEYS)
    obs_utils.initialize_obs_utils_with_config(config)
    shape_meta = file_utils.get_shape_metadata_from_dataset(path,
                                                            all_obs_keys=config.all_obs_keys)
    assert shape_meta["ac_dim"] == 8
    assert file_utils.get_env_metadata_from_dataset(path)["env_name"] == \
        "QDGrasp-kuka_wsg50-multi-object-v0"
    train, valid = train_utils.load_data_for_training(config, obs_keys=shape_meta["all_obs_keys"])
    assert len(train) > 0 and len(valid) > 0


def _edited(source, folder, **changes):
    """A copy of the dataset ``source`` whose dataset_info.json says otherwise."""
    shutil.copytree(source, folder)
    info = json.loads((folder / dataset_folder.INFO_NAME).read_text())
    (folder / dataset_folder.INFO_NAME).write_text(json.dumps({**info, **changes}))
    dataset_folder.seal(folder)
    return folder


def test_mixed_robots_or_layouts_are_one_error_line_naming_both(sources, tmp_path):
    drill, mug = sources
    panda = _edited(mug, tmp_path / "panda", robot="franka_panda", object="panda_mug")
    with pytest.raises(UserError) as error:
        merge([drill, panda], tmp_path / "out")
    message = str(error.value)
    assert "\n" not in message and str(drill) in message and str(panda) in message
    assert "(kuka_wsg50)" in message and "(franka_panda)" in message
    layout = _edited(mug, tmp_path / "layout", object="layout_mug",
                     lerobot_layout={"robot_type": "wsg50_follower"})
    with pytest.raises(UserError, match="LeRobot's wsg50_follower layout"):
        merge([drill, layout], tmp_path / "out")
    with pytest.raises(UserError, match="two datasets of mug"):
        merge([mug, _edited(mug, tmp_path / "again")], tmp_path / "out")
    with pytest.raises(UserError, match="--heldout-objects banana: no dataset"):
        merge([drill, mug], tmp_path / "out", heldout=["banana"])
    assert not (tmp_path / "out").exists()  # refused before anything was written
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(UserError, match="--out .*a_file is a file"):
        merge([drill, mug], tmp_path / "a_file")


def test_a_merge_replaces_only_its_own_files_and_others_with_force(sources, merged, tmp_path):
    drill, mug = sources
    out = tmp_path / "all"
    shutil.copytree(merged[0], out)
    (out / "notes.txt").write_text("mine")
    merge([drill, mug], out)  # an earlier merge of the same sources: replaced as is
    with pytest.raises(UserError, match="pass --force"):
        merge([drill], out)  # another dataset there now
    info = merge([drill], out, forced=True)
    assert info["demos"] == 2 and (out / "notes.txt").read_text() == "mine"
    assert dataset_folder.damage(out) == []
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "x.txt").write_text("someone's")
    with pytest.raises(UserError, match="not a qd-grasp dataset"):
        merge([drill], elsewhere, forced=True)  # whatever the flags


def test_the_command_takes_a_sweep_folder(sources, tmp_path, capsys):
    from pipeline.cli import main
    from pipeline.cli.multi_object import dataset_folders

    drill, mug = sources
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    rows = [{"name": "power_drill", "status": "finished", "validated_grasps": 2,
             "dataset_dir": str(drill)},
            {"name": "mug", "status": "finished", "validated_grasps": 2, "dataset_dir": str(mug)},
            {"name": "banana", "status": "failed", "validated_grasps": None,
             "dataset_dir": str(tmp_path / "none")}]
    (sweep / "sweep.json").write_text(json.dumps({"objects": rows}))
    assert dataset_folders(str(sweep)) == [drill, mug]
    assert main(["merge", "--datasets", str(sweep), "--out", str(tmp_path / "m"),
                 "--heldout-objects", "apple"]) == 2
    assert "error: --heldout-objects apple: no dataset" in capsys.readouterr().err


def test_sweep_merge_merges_the_finished_objects_or_says_why_not(sources, tmp_path, capsys):
    import argparse

    from pipeline.cli.sweep import _merged

    drill, mug = sources
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    rows = [{"name": n, "status": "finished", "validated_grasps": 2, "dataset_dir": str(d)}
            for n, d in (("power_drill", drill), ("mug", mug))]
    (sweep / "sweep.json").write_text(json.dumps({"objects": rows}))
    assert _merged(argparse.Namespace(out=sweep, merge=tmp_path / "all")) == 0
    assert json.loads((tmp_path / "all" / dataset_folder.INFO_NAME).read_text())["demos"] == 4
    (sweep / "sweep.json").write_text(json.dumps({"objects": [{**rows[0], "status": "failed"}]}))
    assert _merged(argparse.Namespace(out=sweep, merge=tmp_path / "none")) == 1
    assert "error: merge: --datasets" in capsys.readouterr().err
