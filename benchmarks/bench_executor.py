"""Process-executor throughput against its batch size (genomes per message to a worker).

Question: generations are 100 genomes; with batches of 10 the last batch of a generation can
leave the other worker idle for a whole batch. Do smaller batches recover that time, and what
do they cost in messaging? Same genomes, same workers, generation by generation, in one run,
so the ratios are comparable even on a noisy machine; results must be identical.

Usage: python -m benchmarks.bench_executor [--robot kuka_allegro] [--object mug] [--n 300]
       [--workers 2] [--batch-sizes 10,5,2] [--generation 100]
Output: one JSON object per batch size (evals/s and ratio to the first), then a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from pipeline.core.executors import EvaluateTask, ProcessExecutor
from pipeline.objects.assets import ingest_object
from pipeline.sim.robot_config import load_robot_config


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_allegro")
    parser.add_argument("--object", default="mug")
    parser.add_argument("--n", type=int, default=300)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--batch-sizes", default="10,5,2")
    parser.add_argument("--generation", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cfg = load_robot_config(args.robot)
    task = EvaluateTask(args.robot, ingest_object(args.object, robot=cfg, log=lambda *a: None))
    genomes = np.random.default_rng(args.seed).uniform(-1, 1, (args.n, cfg.genome_size))
    rows, reference = [], None
    for size in [int(s) for s in args.batch_sizes.split(",")]:
        with ProcessExecutor(task, workers=args.workers, batch_size=size) as executor:
            executor.map(genomes[: args.workers])  # build every worker's scene first
            started = time.perf_counter()
            results = []
            for i in range(0, args.n, args.generation):
                results += executor.map(genomes[i:i + args.generation])
            seconds = time.perf_counter() - started
        outcome = [(r.success, r.fitness, r.touched) for r in results]
        reference = reference or outcome
        rows.append({"robot": args.robot, "object": args.object, "batch_size": size,
                     "workers": args.workers, "n": args.n, "seconds": seconds,
                     "evals_per_second": args.n / seconds, "identical": outcome == reference})
    for row in rows:
        row["ratio_to_first"] = row["evals_per_second"] / rows[0]["evals_per_second"]
        print(json.dumps(row))
    print("\n| batch size | evals/s | ratio | identical results |\n|---|---|---|---|")
    for row in rows:
        print(f"| {row['batch_size']} | {row['evals_per_second']:.2f} | "
              f"{row['ratio_to_first']:.3f} | {row['identical']} |")


if __name__ == "__main__":
    main()
