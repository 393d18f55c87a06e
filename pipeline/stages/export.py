"""Stage 5, export: validated grasps → LeRobot v3.0, HDF5 (robomimic) and MCAP, card, plots.

Built in a staging folder, then moved into place replacing only the files an earlier export
wrote (``pipeline.formats.destination``, ``dataset_folder``); a finished dataset whose files were
deleted or changed is exported again.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from pipeline.card.text import card_text, write_plots
from pipeline.core import compat
from pipeline.core.rundir import RunDir
from pipeline.core.runner import config_hash, read_manifest
from pipeline.core.stage import Stage, StageContext
from pipeline.formats import dataset_folder, destination
from pipeline.formats.bundle import Source, layout_sha256, write_formats
from pipeline.objects.catalogue import file_sha256
from pipeline.objects.ingestion import ingested_object
from pipeline.sim.robot_check import robot_identity
from pipeline.sim.robot_config import (
    SIM_HZ,
    SIM_STEPS_PER_CONTROL,
    load_robot_config,
    robot_name,
)
from pipeline.util.atomic import write_json, write_text
from pipeline.util.errors import UserError
from pipeline.util.provenance import provenance

CARD_STAGES = ("ingest", "difficulty", "generate", "replay")


@dataclass(frozen=True)
class ExportConfig:
    robot: str
    object: str
    dataset_dir: Path  #: where the dataset goes (outside the run directory)
    clean_only: bool = False
    valid_fraction: float = 0.1


def default_dataset_dir(robot: str, object_spec: str) -> Path:
    return Path("datasets") / robot_name(robot) / Path(object_spec).stem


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
        group.add_argument("--valid-fraction", type=float, default=ExportConfig.valid_fraction,
                           help="share of demos in mask/valid (default %(default)s)")

    def configure(self, args: argparse.Namespace) -> ExportConfig:
        if not 0.0 <= args.valid_fraction < 1.0:
            raise UserError(f"--valid-fraction must be in [0, 1), got {args.valid_fraction}")
        folder = Path(args.dataset_dir or default_dataset_dir(args.robot, args.object))
        dataset_folder.check_replaceable(folder.resolve())  # before any search
        return ExportConfig(args.robot, args.object, folder, args.clean_only,
                            args.valid_fraction)

    def preflight(self, config: ExportConfig, context: StageContext) -> None:
        """A dataset of another run is refused before the search, not after it."""
        destination.check_before_search(config.dataset_dir.resolve(), context.run,
                                        context.forced(self.name), config.dataset_dir)

    def settings(self, config: ExportConfig, run: RunDir) -> dict:
        grasps, stages = run.replay.grasps, [read_manifest(run, name) for name in CARD_STAGES]
        return {"robot": config.robot, "object": config.object, "clean_only": config.clean_only,
                "valid_fraction": config.valid_fraction, "dataset_dir": str(config.dataset_dir),
                **robot_identity(config.robot, layout=True),  # the lerobot: block counts
                "layout_sha256": layout_sha256(),  # a dataset in an older layout is redone
                "grasps_sha256": file_sha256(grasps) if grasps.exists() else None,
                # The card describes every earlier stage, so their configs are inputs too.
                "stages_sha256": config_hash([(m or {}).get("config_hash") for m in stages])}

    def normalize(self, settings: dict) -> dict:
        return compat.export_settings(settings)  # an unrecorded layout: stale, export again

    def outputs(self, config: ExportConfig, run: RunDir) -> list[Path]:
        """The dataset folder lives outside the run directory: its file list is written last."""
        return [config.dataset_dir / dataset_folder.LIST_NAME]

    def stale(self, config: ExportConfig, run: RunDir) -> list[str]:
        """A dataset is reused only when every file export listed is there, unchanged."""
        return dataset_folder.damage(config.dataset_dir)

    def run(self, config: ExportConfig, context: StageContext) -> dict:
        return export(config, context)


def _env_args(cfg, manifest: dict) -> dict:
    return {"simulator": "pybullet", "sim_hz": SIM_HZ, "sim_steps_per_control":
            SIM_STEPS_PER_CONTROL, "control_hz": SIM_HZ / SIM_STEPS_PER_CONTROL, "robot": cfg.raw,
            "object": {k: manifest[k] for k in ("name", "mass", "extents", "source",
                                                  "resting_pose", "decomposition")},
            "reset": "rebuild", "schedule": "interpolate"}


def export(config: ExportConfig, context: StageContext) -> dict:
    """Write the dataset in a staging folder, then move its files into place (its outputs).

    Raises:
        UserError: no replayed grasps, or the destination holds something export may not
            replace (someone else's files, another run's dataset without --force).
    """
    run, grasps = context.run, context.run.replay.grasps
    if not grasps.exists():
        raise UserError(f"no replayed grasps at {grasps}; run the replay stage first")
    # A symbolic link to a dataset folder: the files move inside the folder it points to.
    with destination.replacing(config.dataset_dir.resolve(), run, context.forced(Export.name),
                               config.dataset_dir) as staging:
        demos, cameras = _write_dataset(staging, config, run)
    context.log(f"export: {demos} grasps → {config.dataset_dir} (LeRobot, HDF5, MCAP, scene, "
                "card, plots" + (f", images from {', '.join(cameras)})" if cameras else ")"))
    return {"dataset": str(config.dataset_dir), "demos": demos}


def _write_dataset(staging: Path, config: ExportConfig, run: RunDir) -> tuple[int, list]:
    """Every format, the scene, the card and its plots into ``staging``: (demos, cameras)."""
    manifest = ingested_object(run.ingest.object)
    cfg = load_robot_config(config.robot)
    formats = write_formats(staging, Source(run.replay.grasps, config.robot, manifest,
                                            config.clean_only, config.valid_fraction),
                            _env_args(cfg, manifest))
    demos, cameras, repo_id = (formats[k] for k in ("demos", "cameras", "lerobot_repo_id"))
    write_plots(run, staging)
    info = {"robot": config.robot, "object": manifest["name"], "demos": demos,
            "clean_only": config.clean_only, "cameras": cameras,
            "formats": ["lerobot-v3.0", "hdf5-robomimic", "mcap"], "lerobot_repo_id": repo_id,
            "mcap_messages": formats["mcap_messages"], "ee_link": formats["ee_link"],
            "arm_joints": formats["arm_joints"], **formats.get("layout_info", {}),
            "valid_demos": formats["valid_demos"], "pictures": formats["pictures"],
            "run_dir": str(run.root.resolve()),
            "stages": {name: read_manifest(run, name) for name in CARD_STAGES},
            "producer": compat.PRODUCER, **provenance()}
    write_json(staging / "dataset_info.json", info)
    write_text(staging / "README.md", card_text(info, manifest))
    return demos, cameras
