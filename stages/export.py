"""Stage 5, export: validated grasps → LeRobot v3.0, HDF5 (robomimic) and MCAP, card, plots.

The dataset is built in a temporary folder beside its destination and renamed at the end, so an
interrupted or failed export leaves nothing that looks complete.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from pipeline import compat
from pipeline.atomic import replace_dir, write_json, write_text
from pipeline.card import card_text, write_plots
from pipeline.catalogue import file_sha256
from pipeline.errors import UserError
from pipeline.formats.episodes import read_replay, replay_cameras
from pipeline.formats.hdf5 import write_robomimic
from pipeline.formats.lerobot import write_lerobot
from pipeline.formats.mcap import write_mcap
from pipeline.objects import asset_from_manifest
from pipeline.provenance import provenance
from pipeline.rundir import RunDir
from pipeline.runner import config_hash, read_manifest, stage_config
from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL, load_robot_config
from pipeline.sim.scene import World
from pipeline.stage import Stage, StageContext
from stages.common import ingested_object

CARD_STAGES = ("ingest", "difficulty", "generate", "replay")


@dataclass(frozen=True)
class ExportConfig:
    robot: str
    object: str
    dataset_dir: Path  #: where the dataset goes (outside the run directory)
    clean_only: bool = False
    valid_fraction: float = 0.1


def default_dataset_dir(robot: str, object_spec: str) -> Path:
    return Path("datasets") / robot / Path(object_spec).stem


def exported_from(destination: Path, run_dir: Path | RunDir) -> bool:
    """Whether the dataset at ``destination`` is an earlier export of this run: same run
    directory, and a generate run of the same config that has only grown (``--extend``). Then it
    is stale output of this run and may be replaced without ``--force``."""
    run = run_dir if isinstance(run_dir, RunDir) else RunDir(run_dir)
    try:
        info = json.loads((Path(destination) / "dataset_info.json").read_text())
        then = compat.generate_settings(stage_config(info["stages"]["generate"]["config"]))
        source = compat.dataset_run_dir(info)
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False
    now = (read_manifest(run, "generate") or {}).get("config")
    now = None if now is None else compat.generate_settings(stage_config(now))
    return (source == str(run.root.resolve()) and now is not None
            and {**then, "budget": now.get("budget")} == now
            and then.get("budget", 0) <= now.get("budget", 0))


class Export(Stage):
    name = "export"
    help = ("write the validated grasps as a dataset: LeRobot, HDF5 (robomimic layout), MCAP, "
            "a card")
    requires = ("ingest", "generate", "replay")

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        group = parser.add_argument_group("export")
        group.add_argument("--dataset-dir", type=Path, default=None,
                           help="output folder (default datasets/<robot>/<object>)")
        group.add_argument("--clean-only", action="store_true",
                           help="keep only grasps where the object barely moved before closing")
        group.add_argument("--valid-fraction", type=float, default=0.1,
                           help="share of demos in mask/valid (default %(default)s)")

    def configure(self, args: argparse.Namespace) -> ExportConfig:
        if not 0.0 <= args.valid_fraction < 1.0:
            raise UserError(f"--valid-fraction must be in [0, 1), got {args.valid_fraction}")
        destination = args.dataset_dir or default_dataset_dir(args.robot, args.object)
        return ExportConfig(args.robot, args.object, Path(destination), args.clean_only,
                            args.valid_fraction)

    def settings(self, config: ExportConfig, run: RunDir) -> dict:
        grasps = run.replay.grasps
        return {"robot": config.robot, "object": config.object,
                "clean_only": config.clean_only, "valid_fraction": config.valid_fraction,
                "dataset_dir": str(config.dataset_dir),
                "grasps_sha256": file_sha256(grasps) if grasps.exists() else None,
                # The card describes every earlier stage, so their configs are inputs too.
                "stages_sha256": config_hash([(read_manifest(run, name) or {})
                                              .get("config_hash") for name in CARD_STAGES])}

    def outputs(self, config: ExportConfig, run: RunDir) -> list[Path]:
        """The dataset folder lives outside the run directory; deleting it means export
        again."""
        return [config.dataset_dir / "dataset_info.json"]

    def run(self, config: ExportConfig, context: StageContext) -> dict:
        return export(config, context)


def _env_args(cfg, manifest: dict) -> dict:
    return {"simulator": "pybullet", "sim_hz": SIM_HZ,
            "sim_steps_per_control": SIM_STEPS_PER_CONTROL,
            "control_hz": SIM_HZ / SIM_STEPS_PER_CONTROL, "robot": cfg.raw,
            "object": {k: manifest[k] for k in ("name", "mass", "extents", "source",
                                                  "resting_pose", "decomposition")},
            "reset": "rebuild", "schedule": "interpolate"}


def export(config: ExportConfig, context: StageContext) -> dict:
    """Write the dataset into a staging folder, then rename it into place; returns the
    manifest's outputs.

    Raises:
        UserError: no replayed grasps, or the destination holds something else.
    """
    run, grasps = context.run, context.run.replay.grasps
    if not grasps.exists():
        raise UserError(f"no replayed grasps at {grasps}; run the replay stage first")
    manifest = ingested_object(run)
    cfg = load_robot_config(config.robot)
    destination = config.dataset_dir
    if (destination.exists() and not context.forced(Export.name)
            and not exported_from(destination, run)):
        raise UserError(f"{destination} exists and is not an earlier export of {run}; pass "
                        f"--force export to replace it")
    staging = destination.with_name(f".{destination.name}.partial-{os.getpid()}")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)

    def episodes():
        return read_replay(grasps, clean_only=config.clean_only)

    try:
        demos = write_robomimic(staging / "grasps_robomimic.hdf5", episodes(),
                                _env_args(cfg, manifest), valid_fraction=config.valid_fraction)
        fps = round(SIM_HZ / SIM_STEPS_PER_CONTROL)
        with World(cfg, asset_from_manifest(manifest)) as world:
            joint_names = [pb.getJointInfo(world.robot.body, j, physicsClientId=world.client)[1]
                           .decode() for j in world.robot.movable_joints]
            messages = write_mcap(staging / "grasps.mcap", episodes(), world,
                                  Path(manifest["urdf"]).with_name("visual.obj"))
        repo_id = f"qd-grasp/{config.robot}_{manifest['name']}"
        cameras, image_size = replay_cameras(grasps)
        write_lerobot(staging / "lerobot", episodes(), repo_id=repo_id, fps=fps,
                      robot_type=config.robot,
                      task=f"grasp the {manifest['name'].replace('_', ' ')} and lift it",
                      joint_names=joint_names, cameras=cameras, image_size=image_size,
                      valid_fraction=config.valid_fraction)
        write_plots(run, staging)
        info = {"robot": config.robot, "object": manifest["name"], "demos": demos,
                "clean_only": config.clean_only, "cameras": cameras,
                "formats": ["lerobot-v3.0", "hdf5-robomimic", "mcap"], "lerobot_repo_id": repo_id,
                "mcap_messages": messages, "run_dir": str(run.root.resolve()),
                "stages": {name: read_manifest(run, name) for name in CARD_STAGES},
                **provenance()}
        write_json(staging / "dataset_info.json", info)
        write_text(staging / "README.md", card_text(info, manifest))
        replace_dir(staging, destination)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    context.log(f"export: {demos} grasps → {destination} (LeRobot, HDF5, MCAP, card, plots"
                + (f", images from {', '.join(cameras)})" if cameras else ")"))
    return {"dataset": str(destination), "demos": demos}
