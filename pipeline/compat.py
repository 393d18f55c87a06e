"""Reading what older versions wrote: every compatibility rule for old run folders and datasets
lives here, applied when a file is read, so the rest of the code sees only today's layout."""

from __future__ import annotations

from pathlib import Path

from pipeline.errors import UserError


def generate_settings(settings: dict) -> dict:
    """A generate manifest's settings as this code writes them: older code kept the method as
    typed ("CMA-MAE"), today's the registry key ("cma_mae")."""
    from pipeline.qd.methods import method_key

    try:
        return {**settings, "method": method_key(settings["method"])}
    except (KeyError, UserError):
        return settings


def dataset_run_dir(info: dict) -> str | None:
    """The run directory a dataset was exported from (``dataset_info.json``). Datasets exported
    before ``run_dir`` was recorded name it through their success archive's path
    (<run-dir>/generate/success_archive.csv, relative to where the pipeline ran)."""
    if info.get("run_dir"):
        return info["run_dir"]
    archive = info["stages"]["generate"].get("outputs", {}).get("success_archive")
    return str(Path(archive).resolve().parent.parent) if archive else None
