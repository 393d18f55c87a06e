"""What a run folder delivered, read from its stage manifests: the numbers a sweep's index and
the benchmarks report per object (validated grasps, success cells, robustness, η_o, …).

Only manifests are read (the runner writes each one last), so a half-finished stage never counts;
a stage without a manifest leaves its numbers None.
"""

from __future__ import annotations

from pathlib import Path

from pipeline.core.rundir import RunDir
from pipeline.core.runner import read_manifest

STAGES = ("ingest", "difficulty", "generate", "replay", "export")  #: the ``dataset`` chain


def stage_manifests(run_dir: Path) -> dict[str, dict | None]:
    """Every stage's manifest by name; None where the stage has not finished.

    Raises:
        UserError: a manifest is damaged.
    """
    run = RunDir(run_dir)
    return {name: read_manifest(run, name) for name in STAGES}


def _outputs(manifests: dict[str, dict | None], name: str) -> dict:
    return (manifests.get(name) or {}).get("outputs") or {}


def run_results(run_dir: Path) -> dict:
    """What the run folder's finished stages report.

    Keys: ``eta_o``, ``eta_s`` (difficulty), ``evaluations``, ``search_successes`` (generate),
    ``candidates``, ``reproduced``, ``reproduction_rate``, ``success_cells``,
    ``mean_robustness`` (replay), ``validated_grasps``, ``dataset`` (export),
    ``stage_wall_seconds`` and ``stage_started`` (per finished stage), ``nothing`` (why a
    finished run holds no grasp, else None).

    Raises:
        UserError: a manifest is damaged.
    """
    manifests = stage_manifests(run_dir)
    difficulty, replay, export = (_outputs(manifests, n) for n in ("difficulty", "replay",
                                                                   "export"))
    summary = _outputs(manifests, "generate").get("summary") or {}
    results = {
        "eta_o": difficulty.get("eta_o"), "eta_s": difficulty.get("eta_s"),
        "evaluations": summary.get("evaluations"), "search_successes": summary.get("successes"),
        "candidates": replay.get("candidates"), "reproduced": replay.get("reproduced"),
        "reproduction_rate": replay.get("reproduction_rate"),
        "success_cells": replay.get("cells"), "mean_robustness": replay.get("mean_robustness"),
        "validated_grasps": export.get("demos"), "dataset": export.get("dataset"),
        "stage_wall_seconds": {n: m["wall_seconds"] for n, m in manifests.items() if m},
        "stage_started": {n: m["started"] for n, m in manifests.items() if m},
    }
    results["nothing"] = why_nothing(results)
    return results


def why_nothing(results: dict) -> str | None:
    """Why a finished run shipped no grasp, in one line (None when it shipped some or has not
    finished)."""
    if results["validated_grasps"] is None or results["validated_grasps"] > 0:
        return None
    if not results["search_successes"]:
        return (f"the search found no grasp in {results['evaluations']} evaluations (a larger "
                f"--budget finds more)")
    if not results["reproduced"]:
        return (f"none of the search's {results['candidates']} successes held when replayed at "
                f"full fidelity")
    return "every validated grasp was filtered out by export (--clean-only)"
