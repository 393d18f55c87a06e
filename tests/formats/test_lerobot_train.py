"""lerobot's own training entry point (``lerobot-train``) trains ACT and diffusion on our export."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from pipeline.formats.lerobot import SPLITS

pytestmark = pytest.mark.slow  # a real replay (session fixture) behind it

TINY = {  # a few thousand parameters: the point is that the data loads and a step runs
    "act": ["--policy.dim_model=32", "--policy.n_heads=2", "--policy.dim_feedforward=64",
            "--policy.n_encoder_layers=1", "--policy.n_decoder_layers=1",
            "--policy.chunk_size=8", "--policy.n_action_steps=8", "--policy.use_vae=false"],
    "diffusion": ["--policy.down_dims=[16,32]", "--policy.horizon=8",
                  "--policy.n_action_steps=4", "--policy.num_train_timesteps=10",
                  "--policy.diffusion_step_embed_dim=16"],
}


@pytest.mark.slow
@pytest.mark.parametrize("policy", sorted(TINY))
def test_lerobot_train_runs_on_the_export(policy, lerobot_root, tmp_path, lerobot_repo_id):
    # The card's and README's command: the train split only (episode 0 of the fixture's two).
    train = json.loads((lerobot_root / SPLITS).read_text())["train"]
    command = [sys.executable, "-m", "lerobot.scripts.lerobot_train",
               f"--dataset.repo_id={lerobot_repo_id}",
               f"--dataset.root={lerobot_root}", f"--dataset.episodes={train}",
               f"--policy.type={policy}", "--policy.device=cpu", "--policy.push_to_hub=false",
               "--steps=2", "--batch_size=4", "--num_workers=0", "--save_checkpoint=false",
               "--eval_freq=0", "--log_freq=1", "--wandb.enable=false",
               f"--output_dir={tmp_path / 'train'}", *TINY[policy]]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"}
    out = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    log = out.stdout + out.stderr
    assert out.returncode == 0, log[-3000:]
    assert "dataset.num_episodes=1" in log and "step:2 " in log and "End of training" in log
