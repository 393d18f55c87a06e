"""Nightly generation: run the whole pipeline on every domain of configs/nightly.yaml and fail
when a domain falls below its thresholds (validated grasps, reproduction rate).

Each robot's objects are one sweep (``pipeline.cli.sweep.run_sweep``, ``python -m pipeline
sweep``'s library): its runs in OUT/<robot>/runs/<object>, its logs, sweep.json and README.md
index in OUT/<robot>/, the datasets in DATASETS/<robot>/<object>. Every object is regenerated
(``--force``: a code change alters no setting, so nothing would rerun otherwise); with
``--executor dask`` (the default) the objects run side by side on ``--workers`` Dask workers.

Usage: python scripts/nightly.py [--config configs/nightly.yaml] [--only ROBOT:OBJECT,...]
       [--budget N] [--n-ed N] [--workers W] [--executor dask|processes|serial]
       [--out runs/nightly] [--datasets datasets/nightly]
Output: a Markdown table and nightly_report.json in --out; exit code 1 on any regression.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import yaml

from pipeline.cli.sweep import run_sweep
from pipeline.core.executors import EXECUTORS
from pipeline.core.rundir import RunDir
from pipeline.core.stage import Execution
from pipeline.objects.object_list import object_list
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
    parser.add_argument("--executor", choices=EXECUTORS, default="dask",
                        help="dask: objects side by side on --workers Dask workers; processes "
                             "or serial: one object after another, its evaluations on that "
                             "executor (default %(default)s)")
    parser.add_argument("--out", type=Path, default=Path("runs/nightly"))
    parser.add_argument("--datasets", type=Path, default=Path("datasets/nightly"))
    args = parser.parse_args()
    config = yaml.safe_load(args.config.read_text())
    wanted = set(args.only.split(",")) if args.only else None
    by_robot: dict[str, list[dict]] = {}
    for domain in config["domains"]:
        spec = {**config["defaults"], **domain}
        if wanted is None or f"{spec['robot']}:{spec['object']}" in wanted:
            by_robot.setdefault(spec["robot"], []).append(spec)
    rows = []
    for robot, specs in by_robot.items():
        entries = [dataclasses.replace(object_list(spec["object"])[0], flags=_flags(spec, args))
                   for spec in specs]
        swept = run_sweep(robot, entries, ["--force"], args.out / robot,
                          Execution(args.executor, args.workers), args.datasets / robot)
        rows += [_verdict(spec, row, args) for spec, row in zip(specs, swept, strict=True)]
    failures = [f"{r['robot']}/{r['object']}: {'; '.join(r['problems'])}" for r in rows
                if r["problems"]]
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


def _flags(spec: dict, args: argparse.Namespace) -> tuple[str, ...]:
    """The domain's dataset flags (the command line's overrides first)."""
    return ("--method", spec["method"], "--budget", str(args.budget or spec["budget"]),
            "--n-ed", str(args.n_ed or spec["n_ed"]), "--seed", str(spec["seed"]),
            "--robustness-trials", str(spec["robustness_trials"]))


def _verdict(spec: dict, row: dict, args: argparse.Namespace) -> dict:
    """The domain's report row: what its sweep row says, checked against its thresholds."""
    finished = row["status"] == "finished"
    run = RunDir(Path(row["run_dir"]))
    replay = json.loads(run.replay.summary.read_text()) if finished else {}
    grasps = replay.get("reproduced", 0)
    rate = replay.get("reproduction_rate")
    minimum = (args.min_validated_grasps if args.min_validated_grasps is not None
               else spec["min_validated_grasps"])
    problems = []
    if not finished:
        problems.append(f"pipeline {row['status']}: {row['reason']}")
    if grasps < minimum:
        problems.append(f"{grasps} validated grasps < {minimum}")
    # At the paper's physics (full or outcome fidelity: a success runs its whole episode
    # either way) replay reproduces the search exactly (a determinism check); after a
    # reduced-iteration screen it measures how many of the screen's successes hold.
    generate = json.loads(run.generate.manifest.read_text()) if finished else {}
    screen = generate.get("config", {}).get("fidelity") or {}
    exact = screen.get("solver_iterations", FULL_SOLVER_ITERATIONS) == FULL_SOLVER_ITERATIONS
    floor = spec["min_reproduction_rate"] if exact else spec.get("min_screen_hold_rate", 0.5)
    if rate is not None and rate < floor:
        problems.append(f"reproduction {rate:.3f} < {floor}")
    return {"robot": spec["robot"], "object": spec["object"],
            "budget": args.budget or spec["budget"], "validated_grasps": grasps,
            "reproduction_rate": rate, "mean_robustness": replay.get("mean_robustness"),
            "problems": problems}


if __name__ == "__main__":
    sys.exit(main())
