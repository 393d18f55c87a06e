"""``policy-eval``: a policy trained by ``lerobot-train`` (2 steps) on our export is loaded
through lerobot's API and rolled out closed-loop in the environment on held-out poses."""

from __future__ import annotations

import json

import pytest

pytestmark = pytest.mark.slow  # a real replay (session fixture) and lerobot-train behind it


@pytest.fixture(scope="session")
def act_checkpoint(act_training):
    """lerobot-train's output folder of a tiny ACT trained for 2 steps, checkpoint saved."""
    return act_training[0]


def test_policy_eval_rolls_a_trained_policy_out_and_reports_a_rate(act_checkpoint, tmp_path,
                                                                   capsys):
    from mcap.reader import make_reader

    from pipeline.cli import main

    out = tmp_path / "eval"
    status = main(["policy-eval", "--robot", "kuka_wsg50", "--object", "power_drill",
                   "--policy", str(act_checkpoint), "--episodes", "2", "--record", "1",
                   "--pose-region", "dx=-0.03:0.03,dy=-0.03:0.03,dyaw=-0.3:0.3",
                   "--out", str(out)])
    assert status == 0
    report = json.loads((out / "report.json").read_text())
    assert report["policy_type"] == "act" and report["episodes"] == 2
    assert 0.0 <= report["success_rate"] <= 1.0
    low, high = report["success_ci95"]
    assert 0.0 <= low <= report["success_rate"] <= high <= 1.0
    poses = [e["pose"] for e in report["per_episode"]]
    assert poses[0] != poses[1] and all(abs(p[0]) <= 0.03 and abs(p[2]) <= 0.3 for p in poses)
    assert all(1 <= e["steps"] <= 224 for e in report["per_episode"])
    with open(out / "rollouts.mcap", "rb") as handle:
        topics = {channel.topic for _, channel, _ in make_reader(handle).iter_messages()}
    assert {"/tf", "/joint_states", "/events"} <= topics
    assert (out / "poses.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "successes" in capsys.readouterr().out


def test_policy_eval_names_a_folder_without_a_policy(tmp_path, capsys):
    from pipeline.cli import main

    status = main(["policy-eval", "--object", "power_drill", "--policy", str(tmp_path)])
    assert status == 2 and "no LeRobot policy" in capsys.readouterr().err


def test_a_merged_datasets_training_poses_are_those_of_the_evaluated_object(tmp_path):
    # In a dataset of several objects, another object's poses say nothing about how far an
    # evaluation pose is from this object's training.
    import pandas as pd

    from pipeline.env.policy_eval import training_poses

    root = tmp_path / "lerobot"
    root.mkdir()
    pd.DataFrame({"episode_index": [0, 1, 2, 3], "object": ["mug", "banana", "mug", "mug"],
                  "pose": [[0.01, 0.0, 0.1], [0.02, 0.0, 0.2], [0.03, 0.0, 0.3],
                           [0.04, 0.0, 0.4]]}).to_parquet(root / "episodes_qd.parquet")
    (root / "splits.json").write_text(json.dumps({"train": [0, 1, 2], "valid": [3]}))
    assert training_poses(tmp_path, "mug").tolist() == [[0.01, 0.0, 0.1], [0.03, 0.0, 0.3]]
    assert len(training_poses(tmp_path)) == 3  # no object named: every train episode
