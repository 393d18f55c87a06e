"""``policy-eval``: a policy trained by ``lerobot-train`` (2 steps) on our export is loaded
through lerobot's API and rolled out closed-loop in the environment on held-out poses."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from pipeline.formats.lerobot import SPLITS
from tests.formats.test_lerobot_train import TINY

pytestmark = pytest.mark.slow  # a real replay (session fixture) and lerobot-train behind it


@pytest.fixture(scope="session")
def act_checkpoint(lerobot_root, lerobot_repo_id, tmp_path_factory):
    """lerobot-train's output folder of a tiny ACT trained for 2 steps, checkpoint saved."""
    out = tmp_path_factory.mktemp("act") / "train"
    train = json.loads((lerobot_root / SPLITS).read_text())["train"]
    command = [sys.executable, "-m", "lerobot.scripts.lerobot_train",
               f"--dataset.repo_id={lerobot_repo_id}", f"--dataset.root={lerobot_root}",
               f"--dataset.episodes={train}", "--policy.type=act", "--policy.device=cpu",
               "--policy.push_to_hub=false", "--steps=2", "--batch_size=4", "--num_workers=0",
               "--save_checkpoint=true", "--save_freq=2", "--eval_freq=0", "--log_freq=1",
               "--wandb.enable=false", f"--output_dir={out}", *TINY["act"]]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"}
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, (done.stdout + done.stderr)[-3000:]
    return out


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
    assert "successes" in capsys.readouterr().out


def test_policy_eval_names_a_folder_without_a_policy(tmp_path, capsys):
    from pipeline.cli import main

    status = main(["policy-eval", "--object", "power_drill", "--policy", str(tmp_path)])
    assert status == 2 and "no LeRobot policy" in capsys.readouterr().err
