"""What a `make dataset` run cost and delivered, from its run directory's stage manifests.

Question: for one domain at the default budget, how many evaluations and how much wall time
does each stage take, how many grasps are validated, how many reproduce, how robust are they,
and what share of the total is export?

Usage: python -m benchmarks.dataset_cost runs/kuka_wsg50/power_drill [more run dirs]
Output: one JSON object per run directory, then a Markdown table.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pipeline.core.rundir import RunDir

STAGES = ("ingest", "difficulty", "generate", "replay", "export")


def cost(run_dir: Path) -> dict:
    run = RunDir(run_dir)
    manifests = {s: json.loads(run.stage(s).manifest.read_text()) for s in STAGES}
    wall = {s: manifests[s]["wall_seconds"] for s in STAGES}
    replay = manifests["replay"]
    trials = replay["config"]["robustness"]["trials"]
    elites = replay["outputs"]["candidates"]
    reproduced = replay["outputs"]["reproduced"]
    evaluations = {
        "difficulty": manifests["difficulty"]["config"]["n_ed"],
        "generate": manifests["generate"]["outputs"]["summary"]["evaluations"],
        # one reproduction rollout per elite, then the robustness trials of each reproduced one
        "replay": elites + reproduced * trials,
    }
    total = sum(wall.values())
    return {"run_dir": str(run_dir), "robot": manifests["generate"]["config"]["robot"],
            "object": manifests["generate"]["config"]["object"],
            "method": manifests["generate"]["config"]["method"],
            "evaluations": evaluations, "evaluations_total": sum(evaluations.values()),
            "wall_seconds": wall, "wall_seconds_total": total,
            "validated_grasps": manifests["export"]["outputs"]["demos"],
            "elites": elites, "reproduction_rate": replay["outputs"]["reproduction_rate"],
            "mean_robustness": replay["outputs"]["mean_robustness"],
            "robustness_trials": trials, "export_share": wall["export"] / total}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", type=Path, nargs="+")
    rows = [cost(d) for d in parser.parse_args().run_dirs]
    for row in rows:
        print(json.dumps(row))
    print("\n| domain | evaluations (difficulty + generate + replay) | wall | validated grasps | "
          "reproduction | mean robustness | export share |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        e = r["evaluations"]
        print(f"| {r['robot']} / {r['object']} | {r['evaluations_total']} ({e['difficulty']} + "
              f"{e['generate']} + {e['replay']}) | {r['wall_seconds_total'] / 60:.1f} min | "
              f"{r['validated_grasps']} | {r['reproduction_rate']:.1%} | "
              f"{r['mean_robustness']:.2f} ({r['robustness_trials']} trials) | "
              f"{r['export_share']:.2%} |")


if __name__ == "__main__":
    main()
