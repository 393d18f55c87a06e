"""Why do two workers give less than twice one worker's evaluations? The machine or our executor?
(issue 30, item 3)

Question: search on 2 workers gave 1.69× one worker on kuka_allegro. Is the rest lost in the
process executor (messages, batches, a worker idle at the end of a generation) or does the
machine itself give two simulations less than twice one (shared L3 cache and memory bandwidth,
the hypervisor)? The same ``--n`` genomes (uniform, seed 0), evaluated as search evaluates them
(``EvaluateTask`` at ``--fidelity``), three ways, each timed after its scenes are built:

1. **one**: one process, serially;
2. **two apart**: two independent processes at once, each evaluating all ``--n`` serially
   (no messages at all: what the machine gives two simulations);
3. **executor**: the ``ProcessExecutor`` with 2 workers, generations of ``--generation``
   genomes over both copies (what search gets).

Scaling is throughput against **one**: machine = 2·T1 / T(two apart, the slower process),
executor = 2·T1 / T(executor). The three alternate ``--repeats`` times (medians), so the ratios
come from the same minutes of a noisy machine. Run it alone on the machine: another process on
the cores is what it measures. Every way must give the same results (determinism).

Usage: QDGRASP_ASSETS=../shared/assets python -m benchmarks.core_scaling
       [--robot kuka_allegro] [--object mug] [--n 40] [--fidelity outcome] [--repeats 2]
Output: benchmarks/results/core_scaling/<robot>__<object>.json (the runs and the medians).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import time
from pathlib import Path

import numpy as np

from pipeline.core.executors import EvaluateTask, ProcessExecutor
from pipeline.objects.assets import ingest_object
from pipeline.sim.fidelity import fidelity
from pipeline.sim.robot_config import load_robot_config
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT
from pipeline.util.provenance import provenance

OUT = REPO_ROOT / "benchmarks" / "results" / "core_scaling"


def _outcomes(results) -> list[tuple]:
    return [(r.success, r.fitness, r.touched, r.sim_steps) for r in results]


def _timed(task: EvaluateTask, genomes: np.ndarray) -> tuple[float, list[tuple]]:
    task(genomes[:1])  # the scene is built (and warmed) before the clock starts
    started = time.perf_counter()
    results = task(genomes)
    return time.perf_counter() - started, _outcomes(results)


def _apart(task: EvaluateTask, genomes: np.ndarray, barrier, queue) -> None:
    task(genomes[:1])
    barrier.wait()  # both processes start evaluating together
    started = time.perf_counter()
    results = task(genomes)
    queue.put((time.perf_counter() - started, _outcomes(results)))


def two_apart(task: EvaluateTask, genomes: np.ndarray) -> tuple[float, list[tuple]]:
    """(seconds of the slower of two independent processes, the first one's outcomes)."""
    spawn = multiprocessing.get_context("spawn")
    barrier, queue = spawn.Barrier(2), spawn.Queue()
    workers = [spawn.Process(target=_apart, args=(task, genomes, barrier, queue))
               for _ in range(2)]
    for worker in workers:
        worker.start()
    ends = [queue.get() for _ in workers]
    for worker in workers:
        worker.join()
    return max(seconds for seconds, _ in ends), ends[0][1]


def on_executor(task: EvaluateTask, genomes: np.ndarray, generation: int) -> tuple[float, list]:
    """(seconds for both copies of ``genomes`` on 2 workers, generation by generation, the
    first copy's outcomes)."""
    both = np.concatenate([genomes, genomes])
    with ProcessExecutor(task, workers=2) as executor:
        executor.map(both[:2])  # every worker's scene first
        started = time.perf_counter()
        results = []
        for i in range(0, len(both), generation):
            results += executor.map(both[i:i + generation])
        seconds = time.perf_counter() - started
    return seconds, _outcomes(results[:len(genomes)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_allegro")
    parser.add_argument("--object", default="mug")
    parser.add_argument("--n", type=int, default=40, help="genomes per copy")
    parser.add_argument("--fidelity", default="outcome", help="the search's (fast protocol)")
    parser.add_argument("--generation", type=int, default=100, help="genomes per map call")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    cfg = load_robot_config(args.robot)
    task = EvaluateTask(args.robot, ingest_object(args.object, robot=cfg, log=lambda *a: None),
                        fidelity(args.fidelity))
    genomes = np.random.default_rng(args.seed).uniform(-1, 1, (args.n, cfg.genome_size))
    runs, reference = [], None
    for repeat in range(args.repeats):
        one, outcomes = _timed(task, genomes)
        task.close()
        apart, outcomes_apart = two_apart(task, genomes)
        executor, outcomes_executor = on_executor(task, genomes, args.generation)
        reference = reference or outcomes
        run = {"repeat": repeat, "one_seconds": one, "two_apart_seconds": apart,
               "executor_seconds": executor, "machine_scaling": 2 * one / apart,
               "executor_scaling": 2 * one / executor,
               "identical": outcomes == outcomes_apart == outcomes_executor == reference}
        runs.append(run)
        print(json.dumps(run), flush=True)
    medians = {key: float(np.median([r[key] for r in runs]))
               for key in ("machine_scaling", "executor_scaling")}
    row = {"robot": args.robot, "object": args.object, "n": args.n, "fidelity": args.fidelity,
           "generation": args.generation, "seed": args.seed, "cores": os.cpu_count(),
           "touched": sum(o[2] for o in reference), "successes": sum(o[0] for o in reference),
           "identical": all(r["identical"] for r in runs), **medians, "runs": runs,
           "provenance": provenance()}
    write_json(args.out / f"{args.robot}__{args.object}.json", row)
    print(json.dumps({k: v for k, v in row.items() if k not in ("runs", "provenance")}))


if __name__ == "__main__":
    main()
