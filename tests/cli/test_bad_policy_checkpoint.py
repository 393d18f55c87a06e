"""``policy-eval`` on a bad checkpoint: one ``error:`` line naming the file, exit 2, before the
object is ingested, and nothing written.

The checkpoint is a tiny ACT saved the way ``lerobot-train`` saves one (``save_pretrained`` of
the policy and of its processors, with normalisation statistics), on the features of our
datasets; each case damages one of its files.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main

JOINTS = [f"j{i}" for i in range(11)]  # kuka_wsg50's movable joints, as the export names them
PRE_STATS = "policy_preprocessor_step_3_normalizer_processor.safetensors"


def save_tiny_act(folder: Path, state_size: int = len(JOINTS),
                  environment_state_size: int | None = None) -> Path:
    """A few-hundred-parameter ACT checkpoint on our dataset's features (``observation.state``
    of ``state_size``; ``observation.environment_state`` of its own size, or
    ``environment_state_size``), with its pre- and postprocessor."""
    from lerobot.datasets.utils import dataset_to_policy_features
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    from pipeline.formats.lerobot import features

    specs = features([f"j{i}" for i in range(state_size)], arm_joints=7)
    if environment_state_size is not None:
        specs["observation.environment_state"] = {
            "dtype": "float32", "shape": (environment_state_size,),
            "names": [f"e{i}" for i in range(environment_state_size)]}
    policy_features = dataset_to_policy_features(specs)
    inputs = {k: v for k, v in policy_features.items() if k.startswith("observation.")}
    config = ACTConfig(dim_model=8, n_heads=2, dim_feedforward=8, n_encoder_layers=1,
                       n_decoder_layers=1, chunk_size=2, n_action_steps=2, use_vae=False,
                       device="cpu", push_to_hub=False, input_features=inputs,
                       output_features={"action": policy_features["action"]})
    ACTPolicy(config).save_pretrained(folder)
    stats = {key: {"mean": np.zeros(specs[key]["shape"]), "std": np.ones(specs[key]["shape"]),
                   "min": -np.ones(specs[key]["shape"]), "max": np.ones(specs[key]["shape"])}
             for key in (*inputs, "action")}
    pre, post = make_pre_post_processors(config, dataset_stats=stats)
    pre.save_pretrained(folder)
    post.save_pretrained(folder)
    return folder


@pytest.fixture(scope="module")
def tiny_act(tmp_path_factory) -> Path:
    return save_tiny_act(tmp_path_factory.mktemp("tiny_act") / "pretrained_model")


def _edit_config(**changes):
    def edit(folder: Path) -> None:
        config = json.loads((folder / "config.json").read_text())
        (folder / "config.json").write_text(json.dumps({**config, **changes}))
    return edit


def _add_camera(folder: Path) -> None:
    config = json.loads((folder / "config.json").read_text())
    config["input_features"]["observation.images.top"] = {"type": "VISUAL", "shape": [3, 32, 32]}
    (folder / "config.json").write_text(json.dumps(config))


def _cut(name: str, keep: int):
    def cut(folder: Path) -> None:
        (folder / name).write_bytes((folder / name).read_bytes()[:keep])
    return cut


def _remove(name: str):
    return lambda folder: (folder / name).unlink()


# (damage done to a copy of the checkpoint, a fragment of the error line)
CASES = {
    "config cut off": (_cut("config.json", 200), "config.json is cut off or not JSON"),
    "config empty": (_cut("config.json", 0), "config.json is cut off or not JSON"),
    "config not a policy": (lambda f: (f / "config.json").write_text("[1, 2]"),
                            "config.json is not a LeRobot policy config"),
    "unknown type": (_edit_config(type="transformer9000"),
                     "config.json: unknown policy type 'transformer9000'; this lerobot knows"),
    "field of another type": (_edit_config(type="diffusion"),
                              "does not fit a LeRobot 'diffusion' policy config"),
    "bad field value": (_edit_config(dim_model="big"), "`dim_model`: Couldn't parse 'big'"),
    "unknown camera": (_add_camera, "looks through camera(s) top, which the environment does "
                                    "not have"),
    "weights cut off": (_cut("model.safetensors", 4000),
                        "model.safetensors is damaged: not a complete safetensors file"),
    "weights garbage": (lambda f: (f / "model.safetensors").write_bytes(b"\x00garbage" * 9),
                        "model.safetensors is damaged"),
    "weights missing": (_remove("model.safetensors"), "model.safetensors is missing"),
    "weights of another size": (_edit_config(dim_model=16),
                                "model.safetensors does not match"),
    "preprocessor missing": (_remove("policy_preprocessor.json"),
                             "policy_preprocessor.json is missing"),
    "postprocessor cut off": (_cut("policy_postprocessor.json", 40),
                              "policy_postprocessor.json is cut off or not JSON"),
    "statistics cut off": (_cut(PRE_STATS, 30), f"{PRE_STATS} is damaged"),
    "statistics missing": (_remove(PRE_STATS), f"{PRE_STATS} is missing"),
}


def _fail_if_ingested(*_args, **_kwargs):
    raise AssertionError("the object was ingested before the checkpoint was checked")


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


@pytest.mark.parametrize("case", CASES)
def test_a_damaged_checkpoint_is_one_line_naming_the_file(case, tiny_act, tmp_path, capsys,
                                                          monkeypatch):
    import pipeline.objects.ingestion

    damage, message = CASES[case]
    folder = tmp_path / "checkpoint"
    shutil.copytree(tiny_act, folder)
    damage(folder)
    before = sorted(p.name for p in folder.iterdir())
    monkeypatch.setattr(pipeline.objects.ingestion, "ingest", _fail_if_ingested)
    capsys.readouterr()
    status = main(["policy-eval", "--object", "power_drill", "--policy", str(folder),
                   "--out", str(tmp_path / "eval")])
    assert status == 2
    line = _one_error_line(capsys)
    assert message in line and str(folder) in line
    assert not (tmp_path / "eval").exists()
    assert sorted(p.name for p in folder.iterdir()) == before  # nothing deleted or added


@pytest.mark.parametrize("where", ["missing", "file"])
def test_a_policy_path_that_is_no_folder_is_one_line(where, tmp_path, capsys):
    path = tmp_path / "model.safetensors"
    if where == "file":
        path.write_bytes(b"weights")
    status = main(["policy-eval", "--object", "power_drill", "--policy", str(path)])
    assert status == 2
    expected = "no such folder" if where == "missing" else "it is a file"
    assert expected in _one_error_line(capsys)


def test_the_undamaged_checkpoint_loads_and_fits_the_environment(tiny_act):
    import gymnasium as gym

    from pipeline.env.grasp import feature_space
    from pipeline.env.policy_checkpoint import check_features, load_policy
    from pipeline.formats.lerobot import features

    loaded = load_policy(tiny_act.parent)  # the checkpoint folder above pretrained_model/
    assert loaded.path == tiny_act and loaded.config.type == "act"
    specs = features(JOINTS, arm_joints=7)
    spaces = gym.spaces.Dict({k: feature_space(v) for k, v in specs.items()
                              if k.startswith("observation.")})
    check_features(loaded, spaces, feature_space(specs["action"]), "kuka_wsg50")


def test_a_policy_of_another_robot_is_refused_before_its_first_step(tmp_path, capsys):
    folder = save_tiny_act(tmp_path / "other_robot", state_size=16)
    status = main(["policy-eval", "--object", "power_drill", "--policy", str(folder),
                   "--out", str(tmp_path / "eval")])
    assert status == 2
    line = _one_error_line(capsys)
    assert "expects observation.state of shape (16,), the kuka_wsg50 environment gives " \
           "(11,)" in line
    assert not (tmp_path / "eval").exists()


def test_a_policy_of_an_export_without_the_objects_size_says_to_export_again(tmp_path,
                                                                             capsys):
    folder = save_tiny_act(tmp_path / "older_export", environment_state_size=7)
    status = main(["policy-eval", "--object", "power_drill", "--policy", str(folder),
                   "--out", str(tmp_path / "eval")])
    assert status == 2
    line = _one_error_line(capsys)
    assert "expects observation.environment_state of shape (7,)" in line
    assert "before the environment state held the object's size" in line
    assert "Export the dataset again and retrain" in line


@pytest.mark.parametrize("device, message", [
    ("gpu", "--device 'gpu' is not a torch device"),
    ("", "is not a torch device"),
    ("cuda:99", "--device cuda:99: this machine has"),
])
def test_a_device_the_machine_lacks_is_one_line_before_loading(device, message, tiny_act,
                                                               capsys, monkeypatch):
    import pipeline.env.policy_checkpoint

    monkeypatch.setattr(pipeline.env.policy_checkpoint, "load_policy", _fail_if_ingested)
    status = main(["policy-eval", "--object", "power_drill", "--policy", str(tiny_act),
                   "--device", device])
    assert status == 2 and message in _one_error_line(capsys)
