"""lerobot-train's command on the test export, shared by the training and policy-eval tests."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from pipeline.formats.lerobot import SPLITS

TINY = {  # a few thousand parameters: the point is that the data loads and a step runs
    "act": ["--policy.dim_model=32", "--policy.n_heads=2", "--policy.dim_feedforward=64",
            "--policy.n_encoder_layers=1", "--policy.n_decoder_layers=1",
            "--policy.chunk_size=8", "--policy.n_action_steps=8", "--policy.use_vae=false"],
    "diffusion": ["--policy.down_dims=[16,32]", "--policy.horizon=8",
                  "--policy.n_action_steps=4", "--policy.num_train_timesteps=10",
                  "--policy.diffusion_step_embed_dim=16"],
}


def lerobot_train(policy: str, root: Path, repo_id: str, out: Path, save: bool,
                  episodes: list[int] | None = None, extra: tuple[str, ...] = ()) -> str:
    """The card's and README's command on the train split (or ``episodes``), 2 steps of a tiny
    ``policy`` (and ``extra`` arguments), into ``out`` (with its checkpoint when ``save``);
    returns the log."""
    train = episodes if episodes is not None else json.loads((root / SPLITS).read_text())["train"]
    command = [sys.executable, "-m", "lerobot.scripts.lerobot_train",
               f"--dataset.repo_id={repo_id}", f"--dataset.root={root}",
               f"--dataset.episodes={train}", f"--policy.type={policy}", "--policy.device=cpu",
               "--policy.push_to_hub=false", "--steps=2", "--batch_size=4", "--num_workers=0",
               f"--save_checkpoint={str(save).lower()}", "--save_freq=2", "--eval_freq=0",
               "--log_freq=1", "--wandb.enable=false", f"--output_dir={out}", *TINY[policy], *extra]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"}
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    log = done.stdout + done.stderr
    assert done.returncode == 0, log[-3000:]
    return log
