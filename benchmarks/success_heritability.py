"""How often is a mutant of a successful grasp itself a success? (explains ME-scs vs ME-rand)

Question: ME-scs spends its offspring on successful parents, ME-rand on uniformly drawn elites.
Its advantage is the gap between P(child succeeds | parent succeeds) and P(child succeeds |
parent is a touching elite). This mutates every success-archive elite of a finished generate
run, and as many failed touching elites of its outcome archive, ``--children`` times each with
the paper's operator (σ = 0.5 on each gene with probability 0.3), and evaluates the children.

Usage: python -m benchmarks.success_heritability --run-dir runs/kuka_wsg50/power_drill
       [--robot kuka_wsg50] [--children 10] [--max-parents 30] [--workers 2] [--seed 0]
Output: one JSON object: per parent kind the children, successes, rate and 95 % Wilson interval.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.core.executors import EvaluateTask, make_executor
from pipeline.core.rundir import RunDir
from pipeline.qd.variation import mutate
from pipeline.util.stats import wilson_interval


def genomes(archive_csv: Path) -> tuple[np.ndarray, np.ndarray]:
    frame = pd.read_csv(archive_csv)
    genes = frame[[c for c in frame.columns if c.startswith("gene_")]].to_numpy()
    return genes, frame["success"].to_numpy(dtype=bool)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run-dir", type=Path, required=True)
    parser.add_argument("--robot", default=None, help="default: the run's generate config")
    parser.add_argument("--children", type=int, default=10)
    parser.add_argument("--max-parents", type=int, default=30,
                        help="successful parents drawn at most (and as many failed ones)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    run = RunDir(args.run_dir)
    generate = json.loads(run.generate.manifest.read_text())
    robot = args.robot or generate["config"]["robot"]
    obj = json.loads(run.ingest.object.read_text())
    genes, success = genomes(run.generate.outcome_archive)
    rng = np.random.default_rng(args.seed)
    winners = genes[success][rng.permutation(int(success.sum()))[: args.max_parents]]
    losers = genes[~success][rng.permutation(int((~success).sum()))[: len(winners)]]
    report = {"run_dir": str(args.run_dir), "robot": robot, "object": obj["name"],
              "method": generate["config"]["method"], "children_per_parent": args.children}
    with make_executor("processes", EvaluateTask(robot, obj), args.workers) as executor:
        for kind, parents in (("successful_parents", winners), ("failed_touching_parents",
                                                                losers)):
            children = mutate(np.repeat(parents, args.children, axis=0), rng)
            results = executor.map(children)
            wins = sum(r.success for r in results)
            report[kind] = {"parents": len(parents), "children": len(results),
                            "successes": wins, "rate": wins / max(len(results), 1),
                            "rate_ci95": wilson_interval(wins, len(results)),
                            "touched": sum(r.touched for r in results) / max(len(results), 1)}
    print(json.dumps(report))


if __name__ == "__main__":
    main()
