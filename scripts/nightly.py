"""Nightly generation: run the whole pipeline on every domain of configs/nightly.yaml and fail
when a domain falls below its thresholds (validated grasps, reproduction rate).

Usage: python scripts/nightly.py [--config configs/nightly.yaml] [--only ROBOT:OBJECT,...]
       [--budget N] [--n-ed N] [--workers W] [--out runs/nightly] [--datasets datasets/nightly]
Output: a Markdown table and nightly_report.json in --out; exit code 1 on any regression.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import yaml

from pipeline.cli import main as cli
from pipeline.core.rundir import RunDir
from pipeline.sim.fidelity import FULL_SOLVER_ITERATIONS
from pipeline.util.atomic import write_json


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=Path("configs/nightly.yaml"))
    parser.add_argument("--only", default=None, help="comma-separated ROBOT:OBJECT domains")
    parser.add_argument("--budget", type=int, default=None, help="override the budget")
    parser.add_argument("--n-ed", type=int, default=None, help="override n_ed")
    parser.add_argument("--min-validated-grasps", type=int, default=None,
                        help="override the threshold for every domain")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("runs/nightly"))
    parser.add_argument("--datasets", type=Path, default=Path("datasets/nightly"))
    args = parser.parse_args()
    config = yaml.safe_load(args.config.read_text())
    wanted = set(args.only.split(",")) if args.only else None
    rows, failures = [], []
    for domain in config["domains"]:
        spec = {**config["defaults"], **domain}
        if wanted is not None and f"{spec['robot']}:{spec['object']}" not in wanted:
            continue
        budget = args.budget or spec["budget"]
        n_ed = args.n_ed or spec["n_ed"]
        run_dir = args.out / spec["robot"] / spec["object"]
        dataset_dir = args.datasets / spec["robot"] / spec["object"]
        code = cli(["dataset", "--robot", spec["robot"], "--object", spec["object"],
                    "--method", spec["method"], "--budget", str(budget), "--n-ed", str(n_ed),
                    "--seed", str(spec["seed"]), "--workers", str(args.workers),
                    "--robustness-trials", str(spec["robustness_trials"]),
                    "--run-dir", str(run_dir), "--dataset-dir", str(dataset_dir), "--force"])
        replay = json.loads(RunDir(run_dir).replay.summary.read_text()) if code == 0 \
            else {}
        grasps = replay.get("reproduced", 0)
        rate = replay.get("reproduction_rate")
        minimum = (args.min_validated_grasps if args.min_validated_grasps is not None
                   else spec["min_validated_grasps"])
        problems = []
        if code != 0:
            problems.append(f"pipeline failed (exit {code})")
        if grasps < minimum:
            problems.append(f"{grasps} validated grasps < {minimum}")
        # At the paper's physics (full or outcome fidelity: a success runs its whole episode
        # either way) replay reproduces the search exactly (a determinism check); after a
        # reduced-iteration screen it measures how many of the screen's successes hold.
        generate = (json.loads(RunDir(run_dir).generate.manifest.read_text())
                    if code == 0 else {})
        screen = generate.get("config", {}).get("fidelity") or {}
        exact = screen.get("solver_iterations", FULL_SOLVER_ITERATIONS) == FULL_SOLVER_ITERATIONS
        floor = spec["min_reproduction_rate"] if exact else spec.get("min_screen_hold_rate", 0.5)
        if rate is not None and rate < floor:
            problems.append(f"reproduction {rate:.3f} < {floor}")
        rows.append({"robot": spec["robot"], "object": spec["object"], "budget": budget,
                     "validated_grasps": grasps, "reproduction_rate": rate,
                     "mean_robustness": replay.get("mean_robustness"), "problems": problems})
        if problems:
            failures.append(f"{spec['robot']}/{spec['object']}: {'; '.join(problems)}")
    write_json(args.out / "nightly_report.json", {"domains": rows, "failures": failures})
    print("| robot | object | budget | validated grasps | reproduction | robustness | status |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        status = "FAIL: " + "; ".join(r["problems"]) if r["problems"] else "ok"
        print(f"| {r['robot']} | {r['object']} | {r['budget']} | {r['validated_grasps']} | "
              f"{r['reproduction_rate']} | {r['mean_robustness']} | {status} |")
    for failure in failures:
        print(f"nightly regression: {failure}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
