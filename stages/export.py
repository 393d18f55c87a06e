"""Stage 5, export: validated grasps → LeRobot v3.0, HDF5 (robomimic) and MCAP, card, plots.

The dataset is built in a temporary folder beside its destination and renamed at the end, so an
interrupted or failed export leaves nothing that looks complete.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from pathlib import Path

from pipeline.atomic import replace_dir, write_json, write_text
from pipeline.card import card_text, write_plots
from pipeline.catalogue import file_sha256
from pipeline.errors import UserError
from pipeline.formats.bundle import Source, write_formats
from pipeline.provenance import provenance
from pipeline.runner import config_hash, read_manifest, stage_config
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL, load_robot_config
from stages.common import ingested_object
from stages.generate import normalize as generate_config

NAME = "export"
HELP = "write the validated grasps as a dataset: LeRobot, HDF5 (robomimic layout), MCAP, a card"
REQUIRES = ("ingest", "generate", "replay")
CARD_STAGES = ("ingest", "difficulty", "generate", "replay")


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
    """The stage's settings; raises UserError for bad ones (checked before any stage runs)."""
    if not 0.0 <= args.valid_fraction < 1.0:
        raise UserError(f"--valid-fraction must be in [0, 1), got {args.valid_fraction}")
    grasps = _grasps(args)
    return {"robot": args.robot, "object": args.object, "clean_only": args.clean_only,
            "valid_fraction": args.valid_fraction, "dataset_dir": str(_destination(args)),
            "grasps_sha256": file_sha256(grasps) if grasps.exists() else None,
            # The card describes every earlier stage, so their configs are inputs too.
            "stages_sha256": config_hash([(read_manifest(args.run_dir, name) or {})
                                          .get("config_hash") for name in CARD_STAGES])}


def _destination(args) -> Path:
    if args.dataset_dir is not None:
        return Path(args.dataset_dir)
    return Path("datasets") / args.robot / Path(args.object).stem


def exported_from(destination: Path, run_dir: Path) -> bool:
    """Whether the dataset at ``destination`` is an earlier export of this run: same run
    directory, and a generate run of the same config that has only grown (``--extend``). Then it
    is stale output of this run and may be replaced without ``--force``."""
    try:
        info = json.loads((Path(destination) / "dataset_info.json").read_text())
        then = generate_config(stage_config(info["stages"]["generate"]["config"]))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False
    now = (read_manifest(run_dir, "generate") or {}).get("config")
    now = None if now is None else generate_config(stage_config(now))
    source = info.get("run_dir") or _legacy_run_dir(info)
    return (source == str(Path(run_dir).resolve()) and now is not None
            and {**then, "budget": now.get("budget")} == now
            and then.get("budget", 0) <= now.get("budget", 0))


def _legacy_run_dir(info: dict) -> str | None:
    # Datasets exported before run_dir was recorded: the run directory of their success archive
    # (<run-dir>/generate/success_archive.csv, relative to where the pipeline ran).
    archive = info["stages"]["generate"].get("outputs", {}).get("success_archive")
    return str(Path(archive).resolve().parent.parent) if archive else None


def outputs(args: argparse.Namespace, folder: Path) -> list[Path]:
    """The dataset folder lives outside the run directory; deleting it means export again."""
    return [_destination(args) / "dataset_info.json"]


def run(args: argparse.Namespace, folder: Path, log) -> dict:
    grasps = _grasps(args)
    if not grasps.exists():
        raise UserError(f"no replayed grasps at {grasps}; run the replay stage first")
    manifest = ingested_object(folder)
    cfg = load_robot_config(args.robot)
    run_dir = Path(args.run_dir)
    destination = _destination(args)
    if (destination.exists() and not getattr(args, "force", False)
            and not exported_from(destination, run_dir)):
        raise UserError(f"{destination} exists and is not an earlier export of {run_dir}; pass "
                        f"--force export to replace it")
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
        formats = write_formats(staging, Source(grasps, args.robot, manifest, args.clean_only,
                                                args.valid_fraction), env_args)
        demos, cameras, repo_id = (formats[k] for k in ("demos", "cameras", "lerobot_repo_id"))
        write_plots(run_dir, staging)
        stages = {name: read_manifest(run_dir, name) for name in CARD_STAGES}
        info = {"robot": args.robot, "object": manifest["name"], "demos": demos,
                "clean_only": args.clean_only, "cameras": cameras,
                "formats": ["lerobot-v3.0", "hdf5-robomimic", "mcap"], "lerobot_repo_id": repo_id,
                "mcap_messages": formats["mcap_messages"], "ee_link": formats["ee_link"],
                "valid_demos": formats["valid_demos"], "pictures": formats["pictures"],
                "run_dir": str(run_dir.resolve()),
                "stages": stages, **provenance()}
        write_json(staging / "dataset_info.json", info)
        write_text(staging / "README.md", card_text(info, manifest))
        replace_dir(staging, destination)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    log(f"export: {demos} grasps → {destination} (LeRobot, HDF5, MCAP, scene, card, plots"
        + (f", images from {', '.join(cameras)})" if cameras else ")"))
    return {"dataset": str(destination), "demos": demos}
