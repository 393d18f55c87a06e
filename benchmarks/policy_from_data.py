"""Do pose-diverse demonstrations train a policy, and how does success grow with their number?

Question (issue 20 D): from an exported dataset (best one made with ``replay --poses N``), train
ACT with lerobot's own ``lerobot-train`` on CPU on the first n train episodes (a seeded
subset, for each n of ``--demos``), for a bounded number of steps, then roll each policy out
closed-loop with ``python -m pipeline policy-eval`` on held-out object poses: success rate (95 %
Wilson) against n.

Resumable: each n trains into ``OUT/n<n>/train`` with checkpoints every ``--save-freq`` steps;
a rerun resumes lerobot-train from ``checkpoints/last`` (``--resume=true``) and skips what is
finished (a training that reached ``--steps``, an evaluation whose report exists).

Usage: python benchmarks/policy_from_data.py DATASET_DIR --demos 4,16,64 --steps 20000 \
           --episodes 50 [--out DIR] [--policy-args "--policy.chunk_size=24 ..."]
Output: OUT/results.json and a table (n, episodes, success rate, interval).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from pipeline.atomic import write_json


def _last_step(train: Path) -> int:
    """The step of ``train``'s last checkpoint (0: none)."""
    state = train / "checkpoints" / "last" / "training_state" / "training_step.json"
    return int(json.loads(state.read_text())["step"]) if state.is_file() else 0


def train(dataset: Path, info: dict, episodes: list[int], out: Path, args) -> float:
    """lerobot-train on ``episodes`` until ``args.steps``; returns the seconds spent now."""
    folder = out / "train"
    done = _last_step(folder)
    if done >= args.steps:
        return 0.0
    common = [f"--steps={args.steps}", f"--save_freq={args.save_freq}", "--eval_freq=0",
              f"--log_freq={args.log_freq}", "--wandb.enable=false", f"--seed={args.seed}"]
    if done:  # lerobot's own resume: model, optimiser, scheduler and step from the checkpoint
        config = folder / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
        command = ["--resume=true", f"--config_path={config}", *common]
    else:
        shutil.rmtree(folder, ignore_errors=True)  # killed before its first checkpoint
        command = [f"--dataset.repo_id={info['lerobot_repo_id']}",
                   f"--dataset.root={dataset / 'lerobot'}", f"--dataset.episodes={episodes}",
                   "--policy.type=act", f"--policy.device={args.device}",
                   "--policy.push_to_hub=false", f"--batch_size={args.batch_size}",
                   "--num_workers=0", f"--output_dir={folder}", *common,
                   *shlex.split(args.policy_args)]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"}
    started = time.time()
    subprocess.run([sys.executable, "-m", "lerobot.scripts.lerobot_train", *command], env=env,
                   check=True)
    return time.time() - started


def evaluate(dataset: Path, info: dict, out: Path, args) -> dict:
    """policy-eval of ``out``'s trained policy (skipped when its report is there)."""
    folder = out / f"eval_step{args.steps}"  # a longer training is evaluated again
    report = folder / "report.json"
    if not report.is_file():
        subprocess.run([sys.executable, "-m", "pipeline", "policy-eval", "--robot",
                        info["robot"], "--object", info["object"], "--policy",
                        str(out / "train"), "--episodes", str(args.episodes), "--seed",
                        str(args.eval_seed), "--pose-region", args.pose_region, "--dataset",
                        str(dataset), "--record", "2", "--device", args.device, "--out",
                        str(folder)], check=True)
    return json.loads(report.read_text())


def main() -> None:
    from pipeline.poses import DEFAULT_REGION

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--demos", default="4,16,64", help="numbers of train episodes")
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--save-freq", type=int, default=1000)
    parser.add_argument("--log-freq", type=int, default=100)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--episodes", type=int, default=50, help="evaluation rollouts per n")
    parser.add_argument("--pose-region", default=DEFAULT_REGION)
    parser.add_argument("--seed", type=int, default=0, help="episode subset and training seed")
    parser.add_argument("--eval-seed", type=int, default=1000)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--policy-args", default="", help="extra lerobot-train flags")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    dataset = args.dataset
    info = json.loads((dataset / "dataset_info.json").read_text())
    train_split = json.loads((dataset / "lerobot" / "splits.json").read_text())["train"]
    order = [int(i) for i in np.random.default_rng(args.seed).permutation(train_split)]
    out = args.out or Path("runs") / "policy_from_data" / f"{info['robot']}__{info['object']}"
    rows = []
    for n in sorted({min(int(k), len(order)) for k in args.demos.split(",") if k}):
        folder = out / f"n{n}"
        seconds = train(dataset, info, sorted(order[:n]), folder, args)
        report = evaluate(dataset, info, folder, args)
        rows.append({"demos": n, "steps": args.steps, "train_seconds_this_run": round(seconds),
                     **{k: report[k] for k in ("episodes", "successes", "success_rate",
                                               "success_ci95")}})
        write_json(out / "results.json", {"dataset": str(dataset), "settings": vars(args)
                                          | {"dataset": str(dataset), "out": str(out)},
                                          "rows": rows})
    print("\n| demos | steps | successes | rate | 95 % Wilson |\n|---|---|---|---|---|")
    for row in rows:
        low, high = row["success_ci95"]
        print(f"| {row['demos']} | {row['steps']} | {row['successes']}/{row['episodes']} | "
              f"{row['success_rate']:.0%} | [{low:.0%}, {high:.0%}] |")


if __name__ == "__main__":
    main()
