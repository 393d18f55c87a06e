"""What a longer search buys (issue 30): the default path at several budgets on one domain.

Question: per budget, how many validated grasps and distinct success cells does
``python -m pipeline dataset`` ship, how robust are they, and at how many validated grasps per
CPU-hour (the command's and its workers' CPU time)? One fresh run per budget, everything else
at ``make dataset``'s defaults (``--n-ed 1000`` with its precision stop, 2 workers, seed 0), so
the row at 5,000 is what ``make dataset`` costs. Each row is ``benchmarks.heldout.run_object``'s:
the real command in its own run folder (``runs/heldout/<robot>__scaling__budget<N>/``).

Usage: python -m benchmarks.budget_scaling [--robot kuka_wsg50] [--object power_drill]
           [--budgets 1000,5000,20000] [--n-ed 1000] [--workers 2] [--table]
Output: benchmarks/results/budget_scaling/<robot>__<object>.json (a row per budget; a rerun
        runs only the budgets not finished yet), then a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os

from benchmarks.heldout import run_object
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT

OUT = REPO_ROOT / "benchmarks" / "results" / "budget_scaling"


def table(rows: list[dict]) -> str:
    lines = ["| budget | validated grasps | cells | robustness | CPU-s | wall-s | grasps / CPU-h |",
             "|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: r["budget"]):
        if r["exit"] != 0:
            lines.append(f"| {r['budget']} | failed (exit {r['exit']}): {r['reason']} ||||||")
            continue
        lines.append(f"| {r['budget']} | {r['validated_grasps']} | {r['success_cells']} | "
                     f"{(r['mean_robustness'] or 0):.2f} | {r['cpu_seconds']:.0f} | "
                     f"{r['wall_seconds']:.0f} | {r['grasps_per_cpu_hour']:.0f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_wsg50")
    parser.add_argument("--object", default="power_drill")
    parser.add_argument("--budgets", default="1000,5000,20000")
    parser.add_argument("--n-ed", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--table", action="store_true", help="print the table and stop")
    args = parser.parse_args()
    args.config_name = "scaling"
    path = OUT / f"{args.robot}__{args.object}.json"
    rows = {r["budget"]: r for r in
            (json.loads(path.read_text())["rows"] if path.exists() else [])}
    for budget in [] if args.table else [int(b) for b in args.budgets.split(",")]:
        if budget in rows and rows[budget]["exit"] == 0:
            continue
        args.budget = budget
        rows[budget] = {"budget": budget, **run_object(args.object, [], args)}
        write_json(path, {"robot": args.robot, "object": args.object, "n_ed": args.n_ed,
                          "workers": args.workers, "machine_cores": os.cpu_count(),
                          "rows": sorted(rows.values(), key=lambda r: r["budget"])})
    print(table(list(rows.values())))


if __name__ == "__main__":
    main()
