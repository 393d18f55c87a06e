"""What a sweep writes about its objects: one row per object, ``sweep.json``, the ``README.md``
index and the table printed at the end (the same Markdown in both).

A row holds what the object's run folder delivered (``pipeline.core.run_results``: validated
grasps, success cells, mean robustness, η_o), what it cost, and, for an object that shipped
fewer than ``FEW_GRASPS`` validated grasps, why in measured numbers (``why_few``). CPU and wall
seconds are summed over the attempts that made the current dataset: an object resumed after a
failure or an interrupt adds its attempts, an object found up to date keeps what its earlier
attempts cost, and one whose dataset was made again (``--force``, other flags) counts from that
attempt. Those costs come from the run folder's own journal (``pipeline.core.attempts``), which
each attempt's command writes on its way out, so an attempt cut off by ``kill -9`` of the sweep
counts too; a run folder without a journal (older versions) falls back to what the sweep saw.
"""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

from pipeline.cli.sweep_object import FAILED, FINISHED, REFUSED, Job
from pipeline.core.attempts import busy_seconds, cost_since
from pipeline.core.run_results import run_results
from pipeline.util.atomic import write_json, write_text
from pipeline.util.errors import UserError

SWEEP_JSON, INDEX = "sweep.json", "README.md"
RESULT_KEYS = ("validated_grasps", "success_cells", "mean_robustness", "eta_o",
               "search_successes", "evaluations", "reproduction_rate")


def previous_rows(out: Path) -> dict[str, dict]:
    """The rows of an earlier sweep in ``out``, by object name (none if it has no readable
    ``sweep.json``: the rows are rebuilt from the run folders, only earlier costs are lost)."""
    try:
        return {row["name"]: row for row in json.loads((out / SWEEP_JSON).read_text())["objects"]}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def object_row(job: Job, spec: str, attempt: dict | None, previous: dict | None) -> dict:
    """The object's row: ``attempt`` is ``run_object``'s result, None when the object was found
    up to date and not run."""
    row = {"name": job.name, "object": spec, "run_dir": job.run_dir,
           "dataset_dir": job.dataset_dir, "log": job.log}
    try:
        results = run_results(Path(job.run_dir))
    except UserError as exc:  # a damaged manifest: the attempt's own reason says more
        results = {"nothing": str(exc)}
    row.update({key: results.get(key) for key in RESULT_KEYS})
    if attempt is None:
        status, reason, exit_code, reused = FINISHED, results.get("few"), 0, True
    else:
        status, reason, exit_code = attempt["status"], attempt["reason"], attempt["exit"]
        reused = status == FINISHED and all(
            started < attempt["started"] for started in results["stage_started"].values())
        if status == FINISHED:
            reason = results.get("few")
    costs = cost_since(Path(job.run_dir), min(results.get("stage_started", {}).values(),
                                              default=0.0))
    if costs is None:  # no journal: a run folder of an older version
        costs = _costs(attempt, previous, reused)
    elif attempt is not None and attempt["exit"] == -signal.SIGKILL:
        # SIGKILLed itself (the OOM killer): it wrote no line, but the sweep saw what it used
        costs = {"cpu_seconds": round(costs["cpu_seconds"] + attempt["cpu_seconds"], 2),
                 "wall_seconds": round(costs["wall_seconds"] + attempt["wall_seconds"], 2),
                 "attempts": costs["attempts"] + 1,
                 "spans": [*costs["spans"], [attempt["started"],
                                             attempt["started"] + attempt["wall_seconds"]]]}
    row.update({"status": status, "reason": reason, "exit": exit_code, "reused": reused,
                **costs})
    return row


def _costs(attempt: dict | None, previous: dict | None, reused: bool) -> dict:
    earlier = {k: (previous or {}).get(k) for k in ("cpu_seconds", "wall_seconds")}
    if reused and earlier["cpu_seconds"] is not None:
        return earlier  # nothing ran now: the dataset cost what it cost then
    if attempt is None:
        return earlier
    carried = previous is not None and previous.get("status") != FINISHED
    return {k: round(attempt[k] + ((earlier[k] or 0) if carried else 0), 2) for k in earlier}


def write_index(out: Path, header: dict, rows: list[dict]) -> None:
    """``sweep.json`` and ``README.md`` in ``out``, both written atomically."""
    counts = {s: sum(r["status"] == s for r in rows) for s in (FINISHED, REFUSED, FAILED)}
    summary = {**counts, "objects": len(rows),
               "validated_grasps": sum(r.get("validated_grasps") or 0 for r in rows),
               "cpu_seconds": round(sum(r.get("cpu_seconds") or 0 for r in rows), 2),
               # objects ran side by side: the sweep's wall time is the union of their attempts
               "wall_seconds": busy_seconds([span for r in rows for span in r.get("spans", [])])}
    write_json(out / SWEEP_JSON, {**header, "summary": summary, "objects": rows})
    lines = [f"# Sweep: {header['robot']}, {len(rows)} objects", "",
             f"{counts[FINISHED]} finished, {counts[REFUSED]} refused, {counts[FAILED]} failed; "
             f"{summary['validated_grasps']} validated grasps in all, "
             f"{summary['cpu_seconds']:.0f} CPU-s, {summary['wall_seconds']:.0f} s of wall time "
             f"while objects ran. Dataset flags: "
             f"`{' '.join(header['dataset_flags']) or '(defaults)'}`; code "
             f"{header['code_version']}. Each object's run folder is `runs/<object>/`, its log "
             f"`logs/<object>.log`; `sweep.json` holds these rows and the settings.", "",
             table(rows, out), ""]
    write_text(out / INDEX, "\n".join(lines))


def table(rows: list[dict], out: Path | None = None) -> str:
    """The Markdown table of ``rows``: with ``out``, each dataset linked relative to it."""
    lines = ["| object | status | grasps | cells | robustness | η_o | CPU-s | wall-s | dataset "
             "| why few (< 50) or none |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        where = r["dataset_dir"]
        if out is not None:
            where = os.path.relpath(where, out)
        dataset = f"[{where}]({where})" if r.get("validated_grasps") else "—"
        lines.append(f"| {r['name']} | {r['status']}{' (reused)' if r.get('reused') else ''} "
                     f"| {_n(r.get('validated_grasps'))} | {_n(r.get('success_cells'))} "
                     f"| {_f(r.get('mean_robustness'), 2)} | {_f(r.get('eta_o'), 3)} "
                     f"| {_f(r.get('cpu_seconds'), 0)} | {_f(r.get('wall_seconds'), 0)} "
                     f"| {dataset} | {(r.get('reason') or '').replace('|', '/')} |")
    return "\n".join(lines)


def _n(value) -> str:
    return "—" if value is None else str(value)


def _f(value, digits: int) -> str:
    return "—" if value is None else f"{value:.{digits}f}"
