"""What a `make dataset` run cost and delivered, from its run directory's stage manifests.

Question: for one domain at the default budget, how many evaluations and how much wall time
does each stage take, how many grasps are validated, how many reproduce, how robust are they,
and what share of the total is export?

Usage: python -m benchmarks.dataset_cost runs/kuka_wsg50/power_drill [more run dirs] [--out DIR]
Output: ``<robot>__<object>.json`` per run directory and ``table.md`` (the Markdown table of
every run directory given) in DIR (default benchmarks/results/dataset_cost/); both are printed
too.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pipeline.core import compat
from pipeline.core.run_results import STAGES, run_results, stage_manifests
from pipeline.util.atomic import write_json, write_text
from pipeline.util.paths import REPO_ROOT

OUT = REPO_ROOT / "benchmarks" / "results" / "dataset_cost"


def cost(run_dir: Path) -> dict:
    manifests = stage_manifests(run_dir)
    unfinished = [s for s in STAGES if manifests[s] is None]
    if unfinished:
        raise SystemExit(f"{run_dir}: {', '.join(unfinished)} has not finished")
    results = run_results(run_dir)
    wall = {s: manifests[s]["wall_seconds"] for s in STAGES}
    replay = manifests["replay"]
    trials = replay["config"]["robustness"]["trials"]
    elites = replay["outputs"]["candidates"]
    reproduced = replay["outputs"]["reproduced"]
    evaluations = {
        # evaluated, not asked for: --ed-precision may stop the stage before --n-ed
        "difficulty": manifests["difficulty"]["outputs"].get(
            "n_ed", manifests["difficulty"]["config"]["n_ed"]),
        "generate": manifests["generate"]["outputs"]["summary"]["evaluations"],
        # one reproduction rollout per elite (none where the search's own rollout was reused),
        # then the robustness trials of each reproduced one
        "replay": elites - replay["outputs"].get("reused", 0) + reproduced * trials,
    }
    total = sum(wall.values())
    return {"run_dir": str(run_dir), "robot": manifests["generate"]["config"]["robot"],
            "object": manifests["generate"]["config"]["object"],
            "method": manifests["generate"]["config"]["method"],
            "evaluation_version": compat.evaluation_settings(
                manifests["generate"]["config"])["evaluation_version"],
            "evaluations": evaluations, "evaluations_total": sum(evaluations.values()),
            "wall_seconds": wall, "wall_seconds_total": total,
            "validated_grasps": results["validated_grasps"],
            "elites": elites, "reproduction_rate": results["reproduction_rate"],
            "mean_robustness": results["mean_robustness"],
            "robustness_trials": trials, "export_share": wall["export"] / total}


def table(rows: list[dict]) -> str:
    lines = ["| domain | evaluations (difficulty + generate + replay) | wall | validated grasps | "
             "reproduction | mean robustness | export share |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        e = r["evaluations"]
        lines.append(f"| {r['robot']} / {r['object']} | {r['evaluations_total']} "
                     f"({e['difficulty']} + {e['generate']} + {e['replay']}) | "
                     f"{r['wall_seconds_total'] / 60:.1f} min | {r['validated_grasps']} | "
                     f"{r['reproduction_rate']:.1%} | {r['mean_robustness']:.2f} "
                     f"({r['robustness_trials']} trials) | {r['export_share']:.2%} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", type=Path, nargs="+")
    parser.add_argument("--out", type=Path, default=OUT, help="results folder")
    args = parser.parse_args()
    rows = [cost(d) for d in args.run_dirs]
    for row in rows:
        write_json(args.out / f"{row['robot']}__{row['object']}.json", row)
        print(json.dumps(row))
    write_text(args.out / "table.md", table(rows))
    print("\n" + table(rows), end="")


if __name__ == "__main__":
    main()
