"""Stage 5, export: validated grasps → LeRobot v3.0, HDF5 (robomimic) and MCAP, card, plots.

The dataset is built in a temporary folder beside its destination, listed with its hashes
(``export_files.json``) and moved into place file by file: only files an earlier export wrote are
replaced, everything else in the folder stays (``pipeline.formats.dataset_folder``). An interrupted
or failed export leaves nothing that looks complete, and a finished dataset whose files were deleted
or changed is exported again.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from pipeline.card.text import card_text, write_plots
from pipeline.core import compat
from pipeline.core.rundir import RunDir
from pipeline.core.runner import INPUT_SUFFIX, config_hash, read_manifest, stage_config
from pipeline.core.stage import Stage, StageContext
from pipeline.formats import dataset_folder
from pipeline.formats.bundle import Source, write_formats
from pipeline.objects.catalogue import file_sha256
from pipeline.sim.robot_check import robot_identity
from pipeline.sim.robot_config import (
    SIM_HZ,
    SIM_STEPS_PER_CONTROL,
    load_robot_config,
    robot_name,
)
from pipeline.stages.arguments import ingested_object
from pipeline.util.atomic import write_json, write_text
from pipeline.util.errors import UserError
from pipeline.util.lock import exclusive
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


def _run_root(run_dir: Path | RunDir) -> str:
    return str((run_dir if isinstance(run_dir, RunDir) else RunDir(run_dir)).root.resolve())


def exported_from(destination: Path, run_dir: Path | RunDir) -> bool:
    """Whether the dataset at ``destination`` is an earlier export of this run: same run
    directory, and a generate run of the same config that has only grown (``--extend``); or an
    export of this run that was killed while it replaced the dataset. Then it is stale output of
    this run and may be replaced without ``--force``."""
    run = run_dir if isinstance(run_dir, RunDir) else RunDir(run_dir)
    if dataset_folder.interrupted_run(destination) == _run_root(run):
        return True
    try:
        info = json.loads((Path(destination) / "dataset_info.json").read_text())
        then = compat.generate_settings(stage_config(info["stages"]["generate"]["config"]))
        source = compat.dataset_run_dir(info)
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False
    now = (read_manifest(run, "generate") or {}).get("config")
    now = None if now is None else {
        k: v for k, v in compat.generate_settings(stage_config(now)).items()
        if not compat.unrecorded_input(k, then, INPUT_SUFFIX)}
    return (source == _run_root(run) and now is not None
            and {**then, "budget": now.get("budget")} == now
            and then.get("budget", 0) <= now.get("budget", 0))


def _source_run(destination: Path) -> str | None:
    """The run directory the dataset at ``destination`` came from, as far as it says."""
    interrupted = dataset_folder.interrupted_run(destination)
    if interrupted is not None:
        return interrupted
    try:
        return compat.dataset_run_dir(json.loads((destination / "dataset_info.json")
                                                 .read_text()))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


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
        destination = Path(args.dataset_dir or default_dataset_dir(args.robot, args.object))
        dataset_folder.check_replaceable(destination.resolve())  # before any search
        return ExportConfig(args.robot, args.object, Path(destination), args.clean_only,
                            args.valid_fraction)

    def preflight(self, config: ExportConfig, context: StageContext) -> None:
        """A dataset of another run is refused before the search, not after it."""
        destination = config.dataset_dir.resolve()
        dataset_folder.check_replaceable(destination)
        if context.forced(self.name) or not dataset_folder.is_dataset(destination):
            return
        source = _source_run(destination)
        if source != _run_root(context.run):
            raise _other_dataset(config.dataset_dir, context.run)

    def settings(self, config: ExportConfig, run: RunDir) -> dict:
        grasps = run.replay.grasps
        return {"robot": config.robot, "object": config.object,
                "clean_only": config.clean_only, "valid_fraction": config.valid_fraction,
                "dataset_dir": str(config.dataset_dir), **robot_identity(config.robot),
                "grasps_sha256": file_sha256(grasps) if grasps.exists() else None,
                # The card describes every earlier stage, so their configs are inputs too.
                "stages_sha256": config_hash([(read_manifest(run, name) or {})
                                              .get("config_hash") for name in CARD_STAGES])}

    def outputs(self, config: ExportConfig, run: RunDir) -> list[Path]:
        """The dataset folder lives outside the run directory: its file list is written last."""
        return [config.dataset_dir / dataset_folder.LIST_NAME]

    def stale(self, config: ExportConfig, run: RunDir) -> list[str]:
        """A dataset is reused only when every file export listed is there, unchanged."""
        return dataset_folder.damage(config.dataset_dir)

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
    """Write the dataset into a staging folder, then move its files into place; returns the
    manifest's outputs.

    Raises:
        UserError: no replayed grasps, or the destination holds something export may not
            replace (someone else's files, another run's dataset without --force).
    """
    run, grasps = context.run, context.run.replay.grasps
    if not grasps.exists():
        raise UserError(f"no replayed grasps at {grasps}; run the replay stage first")
    # A symbolic link to a dataset folder: the files move inside the folder it points to.
    destination = config.dataset_dir.resolve()
    with exclusive(destination.parent, "dataset destination",
                   lock_name=f".{destination.name}.lock", shown=config.dataset_dir):
        _check_destination(destination, run, context.forced(Export.name), config.dataset_dir)
        remove_stale_staging(destination)
        staging = destination.with_name(f".{destination.name}.partial-{os.getpid()}")
        staging.mkdir(parents=True)
        try:
            demos, cameras = _write_dataset(staging, config, run)
            dataset_folder.seal(staging)
            dataset_folder.install(staging, destination)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    context.log(f"export: {demos} grasps → {config.dataset_dir} (LeRobot, HDF5, MCAP, scene, "
                "card, plots" + (f", images from {', '.join(cameras)})" if cameras else ")"))
    return {"dataset": str(config.dataset_dir), "demos": demos}


def _check_destination(destination: Path, run: RunDir, forced: bool, shown: Path) -> None:
    """Refuse to write anywhere but an empty or new folder or a dataset this tool wrote;
    without --force, anywhere but an earlier export of this run.

    Raises:
        UserError: the destination holds something else.
    """
    dataset_folder.check_replaceable(destination)
    if (dataset_folder.is_dataset(destination) and not forced
            and not exported_from(destination, run)):
        raise _other_dataset(shown, run)


def _other_dataset(destination: Path, run: RunDir) -> UserError:
    return UserError(f"{destination} holds another qd-grasp dataset, not an earlier export of "
                     f"{run}; pass --force export to replace it")


def remove_stale_staging(destination: Path) -> None:
    """Delete staging folders of this destination left by exports that were killed."""
    for staging in destination.parent.glob(f".{destination.name}.partial-*"):
        pid = staging.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(staging, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)  # signal 0: only asks whether the process exists
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, as another user's
        return True
    return True


def _write_dataset(staging: Path, config: ExportConfig, run: RunDir) -> tuple[int, list]:
    """Every format, the scene, the card and its plots into ``staging``; returns (demos,
    cameras)."""
    manifest = ingested_object(run)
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
            "valid_demos": formats["valid_demos"], "pictures": formats["pictures"],
            "run_dir": str(run.root.resolve()),
            "stages": {name: read_manifest(run, name) for name in CARD_STAGES},
            "producer": compat.PRODUCER, **provenance()}
    write_json(staging / "dataset_info.json", info)
    write_text(staging / "README.md", card_text(info, manifest))
    return demos, cameras
