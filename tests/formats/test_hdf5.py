"""HDF5 export in the robomimic layout, from a real replay artifact."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from pipeline.formats.episodes import read_replay
from pipeline.formats.hdf5 import split, write_robomimic
from tests.sim.grasps import GRASPS
from tests.test_replay import _replay, _run_dir


@pytest.fixture(scope="module")
def grasps_h5(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("replay")
    genome = GRASPS[("kuka_wsg50", "power_drill")]
    run_dir = _run_dir(tmp, [genome, genome])
    (run_dir / "replay").mkdir()
    _replay(run_dir, trials=0)
    return run_dir / "replay" / "grasps.h5"


def test_robomimic_layout(grasps_h5, tmp_path):
    path = tmp_path / "demo.hdf5"
    n = write_robomimic(path, read_replay(grasps_h5), {"robot": "kuka_wsg50"},
                        valid_fraction=0.5, seed=0)
    assert n == 2
    with h5py.File(path) as h5:
        data = h5["data"]
        assert json.loads(data.attrs["env_args"]) == {"robot": "kuka_wsg50"}
        lengths = [data[d].attrs["num_samples"] for d in data]
        assert data.attrs["total"] == sum(lengths)
        demo = data["demo_0"]
        steps = demo.attrs["num_samples"]
        assert demo["actions"].shape == (steps, 8) and demo["actions"].dtype == np.float32
        assert demo["rewards"].shape == (steps,) and demo["dones"][-1] == 1.0
        assert demo["states"].shape[0] == steps
        assert demo["obs/ee_pose"].shape == (steps, 7)
        assert np.allclose(demo.attrs["genome"], GRASPS[("kuka_wsg50", "power_drill")])
        for key in ("fitness", "descriptor", "robustness", "cell"):
            assert key in demo.attrs
        train = [x.decode() for x in h5["mask/train"]]
        valid = [x.decode() for x in h5["mask/valid"]]
        assert sorted(train + valid) == ["demo_0", "demo_1"] and len(valid) == 1


def test_existing_dataset_is_not_overwritten(grasps_h5, tmp_path):
    path = tmp_path / "demo.hdf5"
    path.write_text("keep me")
    with pytest.raises(FileExistsError):
        write_robomimic(path, read_replay(grasps_h5), {})
    assert path.read_text() == "keep me"


def test_split_is_deterministic_and_complete():
    names = [f"demo_{i}" for i in range(20)]
    a, b = split(names, 0.1, seed=3), split(names, 0.1, seed=3)
    assert a == b and len(a[1]) == 2 and sorted(a[0] + a[1]) == sorted(names)


def test_exported_actions_replay_the_grasp_in_a_fresh_simulator(grasps_h5, tmp_path):
    from pipeline.objects import asset_from_manifest, ingest_object
    from pipeline.replay import play_actions
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.scene import World

    path = tmp_path / "demo.hdf5"
    write_robomimic(path, read_replay(grasps_h5), {})
    with h5py.File(path) as h5:
        actions = h5["data/demo_0/actions"][:]
        primitive = int(h5["data/demo_0"].attrs["primitive"])
    cfg = load_robot_config("kuka_wsg50")
    manifest = ingest_object("power_drill", robot=cfg, log=lambda *a: None)
    with World(cfg, asset_from_manifest(manifest)) as world:
        outcome = play_actions(world, actions, primitive)
    assert outcome["held"] and outcome["lifted_by"] > 0.02, outcome
