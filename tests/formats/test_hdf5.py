"""HDF5 export in the robomimic layout, from a real replay artifact."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from pipeline.formats.episodes import OBS_KEYS
from pipeline.formats.hdf5 import action_limits, env_args, raw_actions, write_robomimic
from tests.sim.grasps import GRASPS

pytestmark = pytest.mark.slow  # a real replay (session fixture) behind it


def test_robomimic_layout(episodes, world, tmp_path):
    path = tmp_path / "demo.hdf5"
    meta = env_args("kuka_wsg50", "power_drill", {"robot": "kuka_wsg50"})
    n = write_robomimic(path, episodes(valid_fraction=0.5), meta, action_limits(world))
    assert n == 2
    raw = next(episodes()).actions
    with h5py.File(path) as h5:
        data = h5["data"]
        env = json.loads(data.attrs["env_args"])
        assert env["type"] == 2 and env["env_name"] == "QDGrasp-kuka_wsg50-power_drill-v0"
        assert env["env_kwargs"] == {"robot": "kuka_wsg50"}
        lengths = [data[d].attrs["num_samples"] for d in data]
        assert data.attrs["total"] == sum(lengths)
        demo = data["demo_0"]
        steps = demo.attrs["num_samples"]
        actions = demo["actions"][:]
        assert actions.shape == (steps, 8) and actions.dtype == np.float32
        assert actions.min() >= -1.0 and actions.max() <= 1.0
        assert set(np.unique(actions[:, 7])) <= {-1.0, 1.0}  # gripper open/closed
        assert np.allclose(raw_actions(path, "demo_0"), raw, atol=1e-5)
        assert demo["rewards"].shape == (steps,) and demo["dones"][-1] == 1.0
        assert demo["states"].shape[0] == steps
        for key in OBS_KEYS:  # robomimic's BC indexes [:, 0, :]: every key (T, D ≥ 1)
            for group in ("obs", "next_obs"):
                shape = demo[f"{group}/{key}"].shape
                assert len(shape) == 2 and shape[0] == steps and shape[1] >= 1, (key, shape)
        assert np.array_equal(demo["obs/ee_pose"][1:], demo["next_obs/ee_pose"][:-1])
        assert np.allclose(demo.attrs["genome"], GRASPS[("kuka_wsg50", "power_drill")])
        for key in ("fitness", "descriptor", "robustness", "cell"):
            assert key in demo.attrs
        train = [x.decode() for x in h5["mask/train"]]
        valid = [x.decode() for x in h5["mask/valid"]]
        assert train == ["demo_0"] and valid == ["demo_1"]  # valid demos last, as in LeRobot


def test_existing_dataset_is_not_overwritten(episodes, tmp_path):
    path = tmp_path / "demo.hdf5"
    path.write_text("keep me")
    with pytest.raises(FileExistsError):
        write_robomimic(path, episodes(), {})
    assert path.read_text() == "keep me"


def test_exported_actions_replay_the_grasp_in_a_fresh_simulator(episodes, world, tmp_path):
    from pipeline.validation.validate import play_actions

    path = tmp_path / "demo.hdf5"
    write_robomimic(path, episodes(), {}, action_limits(world))
    with h5py.File(path) as h5:
        primitive = int(h5["data/demo_0"].attrs["primitive"])
    outcome = play_actions(world, raw_actions(path, "demo_0"), primitive)
    assert outcome["held"] and outcome["lifted_by"] > 0.02, outcome
