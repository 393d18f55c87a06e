"""Stage 5, export: validated grasps → LeRobot v3.0, HDF5 (robomimic) and MCAP, card, plots.

The dataset is built in a temporary folder beside its destination and renamed at the end, so an
interrupted or failed export leaves nothing that looks complete.
"""

from __future__ import annotations

import argparse
import os
import shutil
from pathlib import Path

from pipeline.atomic import write_json, write_text
from pipeline.catalogue import file_sha256
from pipeline.errors import UserError
from pipeline.formats.episodes import read_replay
from pipeline.formats.hdf5 import write_robomimic
from pipeline.formats.lerobot import write_lerobot
from pipeline.formats.mcap import write_mcap
from pipeline.objects import asset_from_manifest
from pipeline.provenance import provenance
from pipeline.runner import read_manifest
from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL, load_robot_config
from pipeline.sim.scene import World
from stages.common import ingested_object

NAME = "export"
HELP = "write the validated grasps as a dataset (HDF5 robomimic layout) with a dataset card"
REQUIRES = ("ingest", "generate", "replay")
NOT_YET = ("camera images",)  # named in the card until they are built
PLOTS = ("coverage.png", "success_heatmap.png", "touch_points.png", "trajectories.png")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("export")
    group.add_argument("--dataset-dir", type=Path, default=None,
                       help="output folder (default datasets/<robot>/<object>)")
    group.add_argument("--clean-only", action="store_true",
                       help="keep only grasps where the object barely moved before closing")
    group.add_argument("--valid-fraction", type=float, default=0.1,
                       help="share of demos in mask/valid (default %(default)s)")


def _grasps(args) -> Path:
    return Path(args.run_dir) / "replay" / "grasps.h5"


def config(args: argparse.Namespace) -> dict:
    grasps = _grasps(args)
    return {"robot": args.robot, "object": args.object, "clean_only": args.clean_only,
            "valid_fraction": args.valid_fraction, "dataset_dir": str(_destination(args)),
            "grasps_sha256": file_sha256(grasps) if grasps.exists() else None}


def _destination(args) -> Path:
    if args.dataset_dir is not None:
        return Path(args.dataset_dir)
    return Path("datasets") / args.robot / Path(args.object).stem


def run(args: argparse.Namespace, folder: Path, log) -> dict:
    if not 0.0 <= args.valid_fraction < 1.0:
        raise UserError(f"--valid-fraction must be in [0, 1), got {args.valid_fraction}")
    grasps = _grasps(args)
    if not grasps.exists():
        raise UserError(f"no replayed grasps at {grasps}; run the replay stage first")
    manifest = ingested_object(folder)
    cfg = load_robot_config(args.robot)
    run_dir = Path(args.run_dir)
    destination = _destination(args)
    if destination.exists() and not getattr(args, "force", False):
        raise UserError(f"{destination} exists; pass --force to replace it")
    staging = destination.with_name(f".{destination.name}.partial-{os.getpid()}")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    try:
        env_args = {"simulator": "pybullet", "sim_hz": SIM_HZ,
                    "sim_steps_per_control": SIM_STEPS_PER_CONTROL,
                    "control_hz": SIM_HZ / SIM_STEPS_PER_CONTROL, "robot": cfg.raw,
                    "object": {k: manifest[k] for k in ("name", "mass", "extents", "source",
                                                          "resting_pose", "decomposition")},
                    "reset": "rebuild", "schedule": "interpolate"}
        demos = write_robomimic(staging / "grasps_robomimic.hdf5",
                                read_replay(grasps, clean_only=args.clean_only), env_args,
                                valid_fraction=args.valid_fraction)
        fps = round(SIM_HZ / SIM_STEPS_PER_CONTROL)
        with World(cfg, asset_from_manifest(manifest)) as world:
            joint_names = [pb.getJointInfo(world.robot.body, j, physicsClientId=world.client)[1]
                           .decode() for j in world.robot.movable_joints]
            messages = write_mcap(staging / "grasps.mcap",
                                  read_replay(grasps, clean_only=args.clean_only), world,
                                  Path(manifest["urdf"]).with_name("visual.obj"))
        repo_id = f"qd-grasp/{args.robot}_{manifest['name']}"
        write_lerobot(staging / "lerobot", read_replay(grasps, clean_only=args.clean_only),
                      repo_id=repo_id, fps=fps, robot_type=args.robot,
                      task=f"grasp the {manifest['name'].replace('_', ' ')} and lift it",
                      joint_names=joint_names, valid_fraction=args.valid_fraction)
        _plots(run_dir, staging)
        stages = {name: read_manifest(run_dir, name) for name in
                  ("ingest", "difficulty", "generate", "replay")}
        info = {"robot": args.robot, "object": manifest["name"], "demos": demos,
                "clean_only": args.clean_only,
                "formats": ["lerobot-v3.0", "hdf5-robomimic", "mcap"], "lerobot_repo_id": repo_id,
                "mcap_messages": messages,
                "not_built_yet": list(NOT_YET), "stages": stages, **provenance()}
        write_json(staging / "dataset_info.json", info)
        write_text(staging / "README.md", _card(info, manifest))
        if destination.exists():
            shutil.rmtree(destination)
        destination.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging, destination)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    log(f"export: {demos} grasps → {destination} (LeRobot, HDF5, MCAP, card, plots)")
    return {"dataset": str(destination), "demos": demos}


def _plots(run_dir: Path, staging: Path) -> None:
    import pandas as pd

    from pipeline import plots
    from pipeline.qd.archives import GRID_DIMS

    generate = run_dir / "generate"
    plots.coverage_curves(pd.read_csv(generate / "metrics.csv"), staging / PLOTS[0])
    plots.success_heatmap(pd.read_csv(generate / "success_archive.csv"), GRID_DIMS,
                          staging / PLOTS[1])
    plots.touch_points(pd.read_csv(generate / "outcome_archive.csv"), staging / PLOTS[2])
    plots.trajectories(run_dir / "replay" / "grasps.h5", staging / PLOTS[3])


def _card(info: dict, manifest: dict) -> str:
    stages = info["stages"]
    gen = (stages.get("generate") or {}).get("outputs", {}).get("summary", {})
    rep = (stages.get("replay") or {}).get("outputs", {})
    diff = (stages.get("difficulty") or {}).get("outputs", {})
    lines = [
        f"# Grasp demonstrations: {info['robot']} × {info['object']}",
        "",
        "Diverse successful grasps found by Quality-Diversity search (qd-grasp) in pybullet, "
        "each re-simulated from its genome and kept only if it grasps again.",
        "",
        "## Contents",
        f"- `lerobot/`: LeRobot v3.0 dataset `{info['lerobot_repo_id']}`, one episode per grasp "
        "at 24 fps: `observation.state` (joint positions), `observation.ee_pose`, "
        "`observation.object_pose`, `action` (7 arm joint targets + gripper command). "
        "Per-episode genome, fitness, cell, robustness and descriptor in "
        "`lerobot/episodes_qd.parquet`; the train/valid split in `lerobot/splits.json`.",
        f"- `grasps_robomimic.hdf5`: {info['demos']} demos in the robomimic layout "
        "(`data/demo_<i>`, `mask/train`, `mask/valid`); per demo the genome, fitness, "
        "behaviour descriptor, archive cell and robustness are attributes.",
        f"- `grasps.mcap`: the same episodes one after another ({info['mcap_messages']} "
        "messages, JSON with Foxglove schemas: `/tf` foxglove.FrameTransforms for every link "
        "and the object, `/object/pose` foxglove.PoseInFrame, `/scene` foxglove.SceneUpdate "
        "(table, object mesh), `/joint_states`, `/events`). Open it in Foxglove.",
        f"- Not built yet: {', '.join(info['not_built_yet'])}.",
        f"- Clean grasps only: {info['clean_only']}.",
        "",
        "## Plots",
        *[f"![{name[:-4]}]({name})" for name in PLOTS],
        "",
        "## How it was made",
        f"- Method {gen.get('method', '?')}, {gen.get('evaluations', '?')} evaluations, seed "
        f"{gen.get('seed', '?')}: {gen.get('successes', '?')} successes, cvg(A_s) = "
        f"{gen.get('cvg_success', float('nan')):.4f}, cvg(A_o) = "
        f"{gen.get('cvg_outcome', float('nan')):.4f}.",
        f"- Replay: {rep.get('reproduced', '?')} of {rep.get('elites', '?')} elites reproduced; "
        f"mean robustness {rep.get('mean_robustness')}.",
        f"- Difficulty: η_o = {diff.get('eta_o')}, η_s = {diff.get('eta_s')}.",
        f"- Code {info['code_version']}; packages: "
        + ", ".join(f"{k} {v}" for k, v in sorted(info["packages"].items())) + ".",
        "",
        "## Loading",
        "```python",
        "from lerobot.datasets.lerobot_dataset import LeRobotDataset",
        f"ds = LeRobotDataset('{info['lerobot_repo_id']}', root='lerobot')",
        "# or, as PyTorch (observation, action) frames with the split:",
        "from pipeline.formats.loaders import LeRobotFrames, RobomimicFrames",
        f"train = LeRobotFrames('lerobot', '{info['lerobot_repo_id']}', split='train')",
        "valid = RobomimicFrames('grasps_robomimic.hdf5', split='valid', seq_len=10)",
        "import h5py",
        "with h5py.File('grasps_robomimic.hdf5') as f:",
        "    train = [n.decode() for n in f['mask/train']]",
        "    actions = f[f'data/{train[0]}/actions'][:]",
        "```",
        "",
        "## Licences and credits",
        f"- Object: {manifest['source']['licence']} — YCB Object and Model Set "
        "(Calli et al., 2015) where it comes from YCB.",
        "- Robot models: Bullet pybullet_data (zlib), example-robot-data (BSD).",
        "",
    ]
    return "\n".join(lines)
