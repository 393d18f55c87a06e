"""Reading what older versions wrote: every compatibility rule for old run folders and datasets
lives here, applied when a file is read, so the rest of the code sees only today's layout."""

from __future__ import annotations

import json
from pathlib import Path

from pipeline.util.errors import UserError

PRODUCER = "qd-grasp"  #: ``dataset_info.json``'s marker of a dataset this tool wrote


def evaluation_settings(settings: dict) -> dict:
    """A manifest's settings with the evaluation version it was made with: manifests from before
    the version was recorded were made by version 1 (the reflex at the touch's simulation
    step), so they differ from today's and are not mixed with its results."""
    return {"evaluation_version": 1, **settings}


#: Generate settings added after runs were made, with the value every older run had: the
#: paper's uniform genomes, no seeding run, the paper's σ for every child, mutants of random
#: elites to fill ME-scs batches, fresh genomes in the prior's own approach shares.
GENERATE_DEFAULTS = {"prior": "uniform", "init_from": None}
GENERATE_PARAM_DEFAULTS = {"success_sigma": None, "fill": "elites", "approach_shares": "prior"}


def export_settings(settings: dict) -> dict:
    """An export manifest's settings as this code writes them: one from before the layout was
    recorded has an unknown one (None), which never matches today's, so its dataset is written
    again once rather than reused with, say, the 7-value environment state."""
    return {"layout_sha256": None, **settings}


def generate_settings(settings: dict) -> dict:
    """A generate manifest's settings as this code writes them: older code kept the method as
    typed ("CMA-MAE"), today's the registry key ("cma_mae"); settings added since (``prior``,
    ``init_from``, ``params.success_sigma``, ``params.fill``) read as the defaults older runs
    searched with; see also ``evaluation_settings``."""
    from pipeline.qd.methods import method_key

    settings = {**GENERATE_DEFAULTS, **evaluation_settings(settings)}
    if isinstance(settings.get("params"), dict):
        settings["params"] = {**GENERATE_PARAM_DEFAULTS, **settings["params"]}
    try:
        return {**settings, "method": method_key(settings["method"])}
    except (KeyError, UserError):
        return settings


def generate_checkpoint_key(settings: dict) -> dict:
    """Generate settings as checkpoints are keyed: without the settings added since, when they
    hold their defaults, so a checkpoint written before they existed still resumes (and one of
    a non-default search never matches an older one)."""
    key = {k: v for k, v in settings.items()
           if not (k in GENERATE_DEFAULTS and v == GENERATE_DEFAULTS[k])}
    if isinstance(key.get("params"), dict):
        key["params"] = {k: v for k, v in key["params"].items()
                         if not (k in GENERATE_PARAM_DEFAULTS and v == GENERATE_PARAM_DEFAULTS[k])}
    return key


def checkpoint_upstreams(stages_hash: str | None) -> tuple[str, ...]:
    """Upstream hashes an older checkpoint may carry for today's: before the robot's content
    was recorded, a checkpoint's upstream was the upstream stages' hash alone."""
    return () if stages_hash is None else (stages_hash,)


def dataset_run_dir(info: dict) -> str | None:
    """The run directory a dataset was exported from (``dataset_info.json``). Datasets exported
    before ``run_dir`` was recorded name it through their success archive's path
    (<run-dir>/generate/success_archive.csv, relative to where the pipeline ran)."""
    if info.get("run_dir"):
        return info["run_dir"]
    archive = info["stages"]["generate"].get("outputs", {}).get("success_archive")
    return str(Path(archive).resolve().parent.parent) if archive else None


#: What exports from before ``export_files.json`` wrote, by name: the formats, the scene, the
#: card, its plots (the pictures a dataset_info.json names come on top).
LEGACY_DATASET_FILES = ("dataset_info.json", "README.md", "grasps_robomimic.hdf5", "grasps.mcap",
                        "coverage.png", "success_heatmap.png", "touch_points.png",
                        "trajectories.png", "pose_distribution.png")
LEGACY_DATASET_FOLDERS = ("lerobot", "scene")


def _dataset_info(folder: Path) -> dict | None:
    try:
        info = json.loads((Path(folder) / "dataset_info.json").read_text())
    except (OSError, ValueError):
        return None
    return info if isinstance(info, dict) else None


def legacy_dataset_entries(folder: Path) -> list[str] | None:
    """The top-level files and folders an export from before ``export_files.json`` wrote in
    ``folder``, or None when it is not such a dataset.

    Such a dataset is one whose ``dataset_info.json`` names us as producer (or has the keys only
    our exports wrote) next to the LeRobot dataset export always wrote: a ``dataset_info.json``
    copied into a folder of one's own does not make it ours. Only the names export used are
    ours; everything else in the folder (a trained policy, notes) is the user's.
    """
    folder = Path(folder)
    info = _dataset_info(folder)
    if info is None or not (info.get("producer") == PRODUCER
                            or {"formats", "lerobot_repo_id", "stages"} <= set(info)):
        return None
    if not (folder / "lerobot" / "meta" / "info.json").is_file():
        return None
    pictures = [p for p in info.get("pictures") or [] if isinstance(p, str)
                and Path(p).name == p and p not in ("..", ".")]
    return [*LEGACY_DATASET_FILES, *pictures, *LEGACY_DATASET_FOLDERS]


def unrecorded_input(key: str, previous: dict, suffix: str) -> bool:
    """Whether ``key`` is an input hash (``suffix``) that an older manifest did not record yet:
    not a change, or upgrading would rerun every finished search."""
    return key.endswith(suffix) and key not in previous


def recorded_archive_hash(generate_outputs: dict) -> str | None:
    """The success archive's hash generate recorded; None for runs from before it did."""
    return generate_outputs.get("success_archive_sha256")
