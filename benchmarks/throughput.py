"""Validated grasps per CPU-hour of the whole `dataset` path, per protocol, side by side.

Question: under one fixed evaluation budget on one domain, what does each configuration (at
least the paper's protocol and the fast default) ship, and at what cost? Each configuration runs
the real command, ``python -m pipeline dataset``, in its own run folder, one after the other in
this process's run, so their ratios are comparable on a noisy machine. Reported per
configuration: validated grasps, distinct success cells, grasps per CPU-hour (CPU time of the
command and its workers), evaluations per second per worker, mean robustness, reproduction rate
(of the search's successes, replayed at full fidelity) and the share of wall time per stage.
With ``--false-negatives N``, up to N successes of the paper-protocol run are evaluated again at
each other configuration's fidelity: the share that fails there is the reduced-fidelity screen's
false-negative rate.

Usage: python -m benchmarks.throughput --robot kuka_wsg50 --object power_drill --budget 2000
           [--configs paper,fast] [--workers 2] [--n-ed 1000] [--false-negatives 100]
           [--config NAME="--flag value ..."] [--out benchmarks/results/throughput]
Output: one JSON object per configuration on stdout (and in OUT/<robot>__<object>__budget<N>.json,
which a rerun resumes: finished configurations are not run again), then a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks.dataset_cost import STAGES, cost  # noqa: E402
from pipeline.util.atomic import write_json  # noqa: E402

CONFIGS = {"paper": ["--protocol", "paper"], "fast": ["--protocol", "fast"]}
WORK = Path("runs/throughput")  #: run folders and datasets (not committed; large)


def _cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_config(name: str, flags: list[str], args: argparse.Namespace) -> dict:
    """Run ``dataset`` for one configuration; its costs and what it shipped."""
    domain = f"{args.robot}__{Path(args.object).stem}__budget{args.budget}"
    run_dir, dataset_dir = WORK / domain / name / "run", WORK / domain / name / "dataset"
    command = [sys.executable, "-m", "pipeline", "dataset", "--robot", args.robot,
               "--object", args.object, "--budget", str(args.budget), "--n-ed", str(args.n_ed),
               "--workers", str(args.workers), "--run-dir", str(run_dir),
               "--dataset-dir", str(dataset_dir), *flags]
    print("+ " + shlex.join(command), file=sys.stderr, flush=True)
    cpu0, wall0 = _cpu_seconds(), time.perf_counter()
    subprocess.run(command, check=True)
    cpu, wall = _cpu_seconds() - cpu0, time.perf_counter() - wall0
    row = cost(run_dir)
    generate = json.loads((run_dir / "generate" / "manifest.json").read_text())
    replay = json.loads((run_dir / "replay" / "manifest.json").read_text())["outputs"]
    summary = generate["outputs"]["summary"]
    stage_wall = row["wall_seconds"]
    grasps = row["validated_grasps"]
    return {
        "config": name, "flags": flags, "command": shlex.join(command),
        "settings": generate["config"], "validated_grasps": grasps,
        "success_cells": replay.get("cells"), "search_successes": summary["successes"],
        "replay_candidates": replay.get("candidates"),
        "reproduction_rate": replay.get("reproduction_rate"),
        "mean_robustness": replay.get("mean_robustness"),
        "cpu_seconds": cpu, "wall_seconds": wall,
        "grasps_per_cpu_hour": grasps / (cpu / 3600.0) if cpu > 0 else None,
        "grasps_per_wall_hour": grasps / (wall / 3600.0),
        "evals_per_second_per_worker": summary["evaluations"] / stage_wall["generate"]
        / summary["workers"],
        "stage_wall_seconds": stage_wall,
        "stage_share": {s: stage_wall[s] / row["wall_seconds_total"] for s in STAGES},
        "evaluations": row["evaluations"], "run_dir": str(run_dir),
    }


def false_negatives(paper_run: Path, fidelity_name: str, limit: int, robot: str) -> dict:
    """Evaluate up to ``limit`` of the paper run's successes at ``fidelity_name``: how many the
    reduced-fidelity screen would have missed."""
    from pipeline.objects.assets import asset_from_manifest
    from pipeline.sim.evaluation import evaluate
    from pipeline.sim.fidelity import fidelity
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.scene import World

    frame = pd.read_csv(paper_run / "generate" / "successes.csv")
    genes = frame[[c for c in frame.columns if c.startswith("gene_")]].to_numpy(float)
    genes = np.unique(genes, axis=0)[:limit]
    manifest = json.loads((paper_run / "ingest" / "object.json").read_text())
    with World(load_robot_config(robot), asset_from_manifest(manifest),
               fidelity=fidelity(fidelity_name)) as world:
        kept = sum(evaluate(world, g).success for g in genes)
    return {"paper_successes": len(genes), "still_successes": int(kept),
            "false_negative_rate": 1.0 - kept / len(genes) if len(genes) else None}


def _table(rows: list[dict]) -> str:
    lines = ["| config | validated grasps | success cells | grasps / CPU-h | evals/s/worker | "
             "reproduction | mean robustness | wall (min) | difficulty / generate / replay / "
             "export share |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        share = " / ".join(f"{r['stage_share'][s]:.0%}" for s in STAGES[1:])
        lines.append(f"| {r['config']} | {r['validated_grasps']} | {r['success_cells']} | "
                     f"{r['grasps_per_cpu_hour']:.1f} | {r['evals_per_second_per_worker']:.2f} | "
                     f"{(r['reproduction_rate'] or 0):.1%} | {(r['mean_robustness'] or 0):.2f} | "
                     f"{r['wall_seconds'] / 60:.1f} | {share} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_wsg50")
    parser.add_argument("--object", default="power_drill")
    parser.add_argument("--budget", type=int, default=2000)
    parser.add_argument("--n-ed", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--configs", default="paper,fast")
    parser.add_argument("--config", action="append", default=[], metavar='NAME="FLAGS"',
                        help="another configuration: a name and its dataset flags")
    parser.add_argument("--false-negatives", type=int, default=0, metavar="N")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/throughput"))
    args = parser.parse_args()
    extras = dict(extra.partition("=")[::2] for extra in args.config)
    unknown = [n for n in args.configs.split(",") if n and n not in CONFIGS and n not in extras]
    if unknown:
        parser.error(f"unknown --configs {', '.join(unknown)}: the built-in ones are "
                     f"{', '.join(CONFIGS)}; define others with --config NAME=\"FLAGS\"")
    configs = {name: CONFIGS[name] for name in args.configs.split(",") if name in CONFIGS}
    for name, flags in extras.items():
        configs[name] = shlex.split(flags)
    path = args.out / f"{args.robot}__{Path(args.object).stem}__budget{args.budget}.json"
    done = json.loads(path.read_text()) if path.exists() else {"rows": []}
    rows = {r["config"]: r for r in done["rows"] if r["config"] in configs}
    for name, flags in configs.items():
        if name not in rows:
            rows[name] = run_config(name, flags, args)
            write_json(path, {"machine_cores": os.cpu_count(), "rows": list(rows.values())})
    if args.false_negatives and "paper" in rows:
        for row in rows.values():
            fidelity_name = (row["settings"].get("fidelity") or {}).get("name", "full")
            if fidelity_name != "full" and "false_negatives" not in row:
                row["false_negatives"] = false_negatives(Path(rows["paper"]["run_dir"]),
                                                         fidelity_name, args.false_negatives,
                                                         args.robot)
        write_json(path, {"machine_cores": os.cpu_count(), "rows": list(rows.values())})
    for row in rows.values():
        print(json.dumps(row))
    print(_table(list(rows.values())))


if __name__ == "__main__":
    main()
