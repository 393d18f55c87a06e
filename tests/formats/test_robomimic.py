"""robomimic's own code reads the HDF5 export: its dataset inspector, SequenceDataset and BC."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from pipeline.formats.episodes import OBS_KEYS
from pipeline.formats.hdf5 import action_limits, env_args, write_robomimic

pytest.importorskip("robomimic")


@pytest.fixture
def robomimic_file(episodes, world, tmp_path):
    path = tmp_path / "grasps_robomimic.hdf5"
    write_robomimic(path, episodes(valid_fraction=0.5),
                    env_args("kuka_wsg50", "power_drill", {"sim_hz": 240}), action_limits(world))
    return path


def test_robomimic_get_dataset_info_accepts_the_file(robomimic_file):
    out = subprocess.run([sys.executable, "-m", "robomimic.scripts.get_dataset_info",
                          "--dataset", str(robomimic_file)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "QDGrasp-kuka_wsg50-power_drill-v0" in out.stdout


def test_robomimic_sequence_dataset_and_bc_train_on_batch(robomimic_file):
    import torch
    from robomimic.algo import algo_factory
    from robomimic.config import config_factory
    from robomimic.envs.env_base import EnvType
    from robomimic.utils import file_utils, obs_utils, train_utils

    config = config_factory("bc")
    with config.values_unlocked():
        config.train.data = str(robomimic_file)
        config.train.hdf5_filter_key, config.train.hdf5_validation_filter_key = "train", "valid"
        config.experiment.validate = True
        config.experiment.rollout.enabled = False
        config.train.seq_length = 1
        config.observation.modalities.obs.low_dim = list(OBS_KEYS)
    obs_utils.initialize_obs_utils_with_config(config)
    env_meta = file_utils.get_env_metadata_from_dataset(str(robomimic_file))
    assert env_meta["type"] == EnvType.GYM_TYPE and env_meta["env_kwargs"] == {"sim_hz": 240}
    shape_meta = file_utils.get_shape_metadata_from_dataset(str(robomimic_file),
                                                            all_obs_keys=config.all_obs_keys)
    assert shape_meta["ac_dim"] == 8 and shape_meta["all_shapes"]["gripper_closed"] == [1]
    train, valid = train_utils.load_data_for_training(config, obs_keys=shape_meta["all_obs_keys"])
    assert len(train) == len(valid) > 0  # SequenceDataset with its defaults (next_obs loaded)
    model = algo_factory(config.algo_name, config, obs_key_shapes=shape_meta["all_shapes"],
                         ac_dim=shape_meta["ac_dim"], device=torch.device("cpu"))
    batch = next(iter(torch.utils.data.DataLoader(train, batch_size=16, shuffle=True)))
    batch = model.postprocess_batch_for_training(model.process_batch_for_training(batch),
                                                 obs_normalization_stats=None)
    info = model.train_on_batch(batch, epoch=0, validate=False)
    assert np.isfinite(info["losses"]["action_loss"].item())
