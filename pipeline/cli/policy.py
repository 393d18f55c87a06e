"""``python -m pipeline policy-eval``: a trained LeRobot policy, closed loop, on held-out poses."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.util.errors import UserError

if TYPE_CHECKING:
    from pipeline.env.policy_eval import PolicyEvalOptions

MAX_EPISODES = 100_000


def add_policy_parser(sub: argparse._SubParsersAction, common: Callable[..., None]) -> None:
    """The ``policy-eval`` command's parser (``common`` adds --robot and --object)."""
    from pipeline.stages import BY_NAME
    from pipeline.validation.poses import DEFAULT_REGION

    parser = sub.add_parser(
        "policy-eval", help="roll a trained LeRobot policy out in the grasping environment",
        description="Load a LeRobot policy checkpoint (lerobot-train's output folder, a "
                    "checkpoint or its pretrained_model/), roll it out closed-loop in "
                    "qdgrasp/Grasp-v0 with the object at held-out poses, and report the "
                    "success rate with a 95 % Wilson interval (report.json) and a few "
                    "rollouts as MCAP. A policy trained in a robot's own LeRobot layout (the "
                    "SO-101's export: degrees, gripper 0-100, 30 fps) is driven in it.")
    common(parser, run_dir=False)
    BY_NAME["ingest"].add_arguments(parser)  # the same asset as the dataset's
    parser.add_argument("--policy", type=Path, required=True, help="checkpoint folder")
    parser.add_argument("--episodes", type=int, default=20,
                        help="rollouts, one pose each (default %(default)s)")
    parser.add_argument("--pose-region", default=DEFAULT_REGION,
                        help="where the object is placed, uniform offsets from its resting "
                             "pose (default %(default)s, replay's --pose-region default)")
    parser.add_argument("--seed", type=int, default=1000,
                        help="episode i resets with seed + i (default %(default)s)")
    parser.add_argument("--record", type=int, default=3,
                        help="rollouts written to rollouts.mcap (default %(default)s)")
    parser.add_argument("--dataset", type=Path, default=None,
                        help="the exported dataset the policy was trained on: the report "
                             "gives each pose's distance to the nearest training pose")
    parser.add_argument("--out", type=Path, default=None,
                        help="report folder (default runs/<robot>/<object>/policy_eval/"
                             "<checkpoint folder name>)")
    parser.add_argument("--device", default="cpu", help="torch device (default %(default)s)")


def _options(args: argparse.Namespace) -> PolicyEvalOptions:
    from pipeline.env.policy_eval import PolicyEvalOptions
    from pipeline.validation.poses import PoseRegion

    if not 1 <= args.episodes <= MAX_EPISODES:
        raise UserError(f"--episodes must be between 1 and {MAX_EPISODES}, got {args.episodes}")
    if args.seed < 0 or args.record < 0:
        raise UserError("--seed and --record must be ≥ 0")
    try:
        region = PoseRegion.parse(args.pose_region)
    except ValueError as exc:
        raise UserError(f"--pose-region: {exc}") from None
    _check_device(args.device)
    if args.dataset is not None and not (args.dataset / "lerobot" / "splits.json").is_file():
        raise UserError(f"--dataset {args.dataset} is not an exported qd-grasp dataset (no "
                        f"lerobot/splits.json)")
    return PolicyEvalOptions(args.episodes, region, args.seed, args.record, args.device)


def _check_device(device: str) -> None:
    """``device`` names a torch device this machine has (lerobot's own failure would come
    from deep inside the model's loading)."""
    import torch

    try:
        kind, index = torch.device(device).type, torch.device(device).index
    except (RuntimeError, ValueError):
        raise UserError(f"--device {device!r} is not a torch device (cpu, cuda, cuda:1, mps)"
                        ) from None
    available = {"cpu": True, "cuda": torch.cuda.is_available(),
                 "mps": torch.backends.mps.is_available()}
    if not available.get(kind, False):
        raise UserError(f"--device {device}: this machine has no {kind} device (use --device "
                        f"cpu)")
    if kind == "cuda" and index is not None and index >= torch.cuda.device_count():
        raise UserError(f"--device {device}: this machine has {torch.cuda.device_count()} CUDA "
                        f"device(s), numbered from 0")


def cmd_policy_eval(args: argparse.Namespace) -> None:
    """Evaluate the policy and print its success rate."""
    from pipeline.env.policy_checkpoint import load_policy
    from pipeline.env.policy_eval import evaluate_policy
    from pipeline.objects.ingestion import ingest
    from pipeline.sim.robot_config import load_robot_config, robot_name
    from pipeline.stages import BY_NAME

    load_robot_config(args.robot)
    options = _options(args)
    # Loaded (every file checked) before anything is ingested: a bad checkpoint is one line.
    policy = load_policy(args.policy, options.device)
    manifest = ingest(BY_NAME["ingest"].configure(args), log=lambda *a: None)
    name = args.policy.resolve().name
    out = args.out or (Path("runs") / robot_name(args.robot) / Path(args.object).stem
                       / "policy_eval" / name)
    report = evaluate_policy(policy, args.robot, manifest, options, Path(out),
                             args.dataset)
    low, high = report["success_ci95"]
    print(f"policy-eval: {report['successes']}/{report['episodes']} successes "
          f"({report['success_rate']:.1%}, 95 % Wilson [{low:.1%}, {high:.1%}]) on held-out "
          f"poses; report in {Path(out) / 'report.json'}, poses.png beside it")
