"""What a run folder delivered, read from its stage manifests: the numbers a sweep's index and
the benchmarks report per object (validated grasps, success cells, robustness, η_o, …).

Only manifests are read (the runner writes each one last), so a half-finished stage never counts;
a stage without a manifest leaves its numbers None.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from pipeline.core.rundir import RunDir
from pipeline.core.runner import read_manifest
from pipeline.objects.assets import resting_height

STAGES = ("ingest", "difficulty", "generate", "replay", "export")  #: the ``dataset`` chain
#: issue 29: a sweep's object the hand can hold ships at least this many validated grasps, or
#: its row says why (``why_few``)
FEW_GRASPS = 50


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
    finished run holds no grasp, else None), ``few`` (why it holds fewer than ``FEW_GRASPS``,
    in measured numbers; None when it holds more or has not finished).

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
        "touched_ratio": summary.get("outcome_ratio"),
        "first_success_at": summary.get("first_success_at"),
        "search_cells": _outputs(manifests, "generate").get("success_cells"),
        "resting_height": _resting_height(_outputs(manifests, "ingest")),
        "few_pinches": _outputs(manifests, "ingest").get("few_pinches"),
        "candidates": replay.get("candidates"), "reproduced": replay.get("reproduced"),
        "reproduction_rate": replay.get("reproduction_rate"),
        "success_cells": replay.get("cells"), "mean_robustness": replay.get("mean_robustness"),
        "validated_grasps": export.get("demos"), "dataset": export.get("dataset"),
        "stage_wall_seconds": {n: m["wall_seconds"] for n, m in manifests.items() if m},
        "stage_started": {n: m["started"] for n, m in manifests.items() if m},
    }
    results["nothing"] = why_nothing(results)
    results["few"] = why_few(results)
    return results


def _resting_height(ingest: dict) -> float | None:
    """How high the object stands on the table (m), from the ingest stage's ``object.json``
    and its mesh."""
    try:
        described = json.loads(Path(ingest["object"]).read_text())
    except (KeyError, TypeError, ValueError, OSError):
        return None
    return resting_height(described) if isinstance(described, dict) else None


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


def why_few(results: dict) -> str | None:
    """Why a finished run shipped fewer than ``FEW_GRASPS`` validated grasps, in one line of
    measured numbers: how often the search touched and lifted the object, how late it first
    succeeded, how many successes held on replay, ingest's warning that few of its pinches fit
    the fingers (``pipeline.seeding.graspability``), the object's height on the table (low objects
    are the class the search finds hardest: benchmarks/results/heldout), and the budget that
    this run's rate would need (None when it shipped more, or has not finished)."""
    shipped = results["validated_grasps"]
    if shipped is None or shipped >= FEW_GRASPS:
        return None
    if shipped == 0:
        return why_nothing(results)
    evaluations, successes = results["evaluations"], results["search_successes"]
    shipped_said = f"{shipped} validated grasp{'s' * (shipped != 1)} (fewer than {FEW_GRASPS})"
    if not evaluations or not successes:  # an older manifest without the search's numbers
        return shipped_said
    said = [f"{shipped_said}:"]
    if results["touched_ratio"] is not None:
        said.append(f"the search touched the object in {results['touched_ratio']:.0%} of its "
                    f"{evaluations} evaluations and lifted it in {successes / evaluations:.2%}")
    else:
        said.append(f"the search lifted the object in {successes} of {evaluations} evaluations")
    said[-1] += (f" ({successes} success{'es' * (successes != 1)} in "
                 f"{results['search_cells'] or '?'} cell{'s' * (results['search_cells'] != 1)}")
    if results["first_success_at"] is not None:
        said[-1] += f", the first at evaluation {results['first_success_at']}"
    said[-1] += ")"
    if results["candidates"] and results["reproduced"] is not None:
        said[-1] += (f"; {results['reproduced']} of {results['candidates']} held when replayed "
                     f"at full fidelity")
    if results["resting_height"] is not None:
        said[-1] += f"; the object stands {results['resting_height'] * 100:.1f} cm high"
    if results.get("few_pinches"):  # ingest's warning: few of its pinches fit the fingers
        said[-1] += f"; {results['few_pinches']}"
    need = math.ceil(evaluations * FEW_GRASPS / shipped / 100) * 100
    said[-1] += f"; at this run's rate {FEW_GRASPS} would need a --budget of about {need}"
    return " ".join(said)
