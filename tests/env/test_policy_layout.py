"""policy-eval refuses a policy trained on a robot's own LeRobot layout instead of running it
in units it was not trained in (the shapes agree, so nothing else would stop it)."""

from __future__ import annotations

import json

import pytest

from pipeline.env.policy_checkpoint import TRAIN_CONFIG, LoadedPolicy, check_layout
from pipeline.sim.robot_config import load_robot_config
from pipeline.util.errors import UserError


def _policy(tmp_path, robot_type: str, fps: int) -> LoadedPolicy:
    data = tmp_path / "data" / "lerobot"
    (data / "meta").mkdir(parents=True)
    (data / "meta" / "info.json").write_text(json.dumps({"robot_type": robot_type, "fps": fps}))
    weights = tmp_path / "pretrained_model"
    weights.mkdir()
    (weights / TRAIN_CONFIG).write_text(json.dumps({"dataset": {"root": str(data)}}))
    return LoadedPolicy(weights, None, None, None, None)


def test_a_policy_trained_on_the_so101_layout_is_refused_with_why(tmp_path):
    so101 = load_robot_config("so101")
    with pytest.raises(UserError, match="LeRobot's own so_follower layout"):
        check_layout(_policy(tmp_path, so101.lerobot.robot_type, so101.lerobot.fps), so101)


def test_a_policy_trained_on_our_layout_or_of_unknown_origin_passes(tmp_path):
    so101 = load_robot_config("so101")
    check_layout(_policy(tmp_path / "a", "so101", 24), so101)  # qd-grasp's layout
    check_layout(LoadedPolicy(tmp_path, None, None, None, None), so101)  # no train_config
    check_layout(_policy(tmp_path / "b", "so_follower", 30), load_robot_config("kuka_wsg50"))
