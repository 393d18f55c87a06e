"""Evaluation speed per domain on one worker, against the bare physics of the same episodes.

Question: how much does our controller/evaluation code cost on top of pybullet's stepping, and
what does each reset strategy cost and guarantee? For each domain, N random genomes are
evaluated (timed); then the same episodes are replayed with only the recorded motor commands and
``stepSimulation`` (timed, the "bare physics" cost). Both are measured in the same run, so the
overhead ratio is meaningful on a noisy machine. Reset strategies: ``rebuild`` (default) and
``restoreState``, with their cost and whether re-evaluating the genomes gives identical results.

Usage: python -m benchmarks.bench_eval [--n 20] [--robots kuka_wsg50,kuka_allegro]
       [--objects power_drill,mug,...] [--seed 0] [--out DIR]
Output: ``<robot>__<object>.json`` per domain, written as each domain finishes, and
``summary.json`` (the command's options, the evaluation version, the medians) in DIR (default
benchmarks/results/bench_eval/); the same objects are printed as JSON lines.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.sim.evaluation import EVALUATION_VERSION, evaluate
from pipeline.sim.robot_config import SIM_STEPS_PER_CONTROL, load_robot_config
from pipeline.sim.scene import World
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT
from pipeline.validation.validate import play_actions

OUT = REPO_ROOT / "benchmarks" / "results" / "bench_eval"
PAPER_OBJECTS = ("power_drill", "chips_can", "cracker_box", "mug", "bowl")


def bare_replay(world: World, trajectory: dict, primitive: int) -> tuple[float, float, int]:
    """Reset, then replay the recorded motor commands with nothing but stepping.

    Returns (reset seconds, stepping seconds, sim steps).
    """
    actions = np.hstack([trajectory["arm_targets"], trajectory["gripper_closed"][:, None]])
    t0 = time.perf_counter()
    world.reset()
    t1 = time.perf_counter()
    play_actions(world, actions, primitive, reset=False)
    return t1 - t0, time.perf_counter() - t1, len(actions) * SIM_STEPS_PER_CONTROL


def key(result) -> tuple:
    descriptor = None if result.descriptor is None else tuple(result.descriptor)
    return (result.energy, descriptor, result.sim_steps, result.success, result.fitness)


def bench_domain(robot: str, obj: str, n: int, seed: int) -> dict:
    cfg = load_robot_config(robot)
    asset = asset_from_manifest(ingest_object(obj, robot=cfg, log=lambda *a: None))
    genomes = np.random.default_rng(seed).uniform(-1, 1, (n, cfg.genome_size))
    out: dict = {"robot": robot, "object": obj, "n": n, "seed": seed,
                 "evaluation_version": EVALUATION_VERSION}
    with World(cfg, asset) as world:
        started = time.perf_counter()
        results = [evaluate(world, g) for g in genomes]
        eval_seconds = time.perf_counter() - started
        recorded = [evaluate(world, g, record=True) for g in genomes]
        resets, stepping, steps = 0.0, 0.0, 0
        for r in recorded:
            a, b, s = bare_replay(world, r.trajectory, r.primitive)
            resets, stepping, steps = resets + a, stepping + b, steps + s
        rebuild_repeat = [key(evaluate(world, g)) for g in genomes[::-1]][::-1]
    with World(cfg, asset, reset_mode="restore") as world:
        started = time.perf_counter()
        for _ in range(n):
            world.reset()
        restore_reset = (time.perf_counter() - started) / n
        first = [key(evaluate(world, g)) for g in genomes]
        restore_repeat = [key(evaluate(world, g)) for g in genomes[::-1]][::-1]
    sim_steps = sum(r.sim_steps for r in results)
    out.update({
        "evals_per_second": n / eval_seconds,
        "seconds_per_eval": eval_seconds / n,
        "sim_steps_per_eval": sim_steps / n,
        "bare_stepping_seconds_per_eval": stepping / n,
        "reset_seconds_per_eval": resets / n,
        "overhead_vs_bare_stepping": eval_seconds / stepping - 1.0,
        "overhead_excluding_reset": (eval_seconds - resets) / stepping - 1.0,
        "replayed_sim_steps_match": steps == sim_steps,
        "touched": sum(r.touched for r in results),
        "rebuild_mismatches": sum(a != b for a, b in zip(map(key, results), rebuild_repeat,
                                                         strict=True)),
        "restore_reset_seconds": restore_reset,
        "restore_mismatches": sum(a != b for a, b in zip(first, restore_repeat, strict=True)),
    })
    return out


def summary(rows: list[dict], args: argparse.Namespace) -> dict:
    return {"summary": True, "n": args.n, "seed": args.seed, "robots": args.robots,
            "objects": args.objects, "evaluation_version": EVALUATION_VERSION,
            "median_overhead": float(np.median([r["overhead_vs_bare_stepping"] for r in rows])),
            "median_overhead_excluding_reset": float(np.median(
                [r["overhead_excluding_reset"] for r in rows])),
            "rebuild_mismatches": sum(r["rebuild_mismatches"] for r in rows),
            "restore_mismatches": sum(r["restore_mismatches"] for r in rows)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20)
    parser.add_argument("--robots", default="kuka_wsg50,kuka_allegro")
    parser.add_argument("--objects", default=",".join(PAPER_OBJECTS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=OUT, help="results folder (trial runs)")
    args = parser.parse_args()
    rows = []
    for robot in args.robots.split(","):
        for obj in args.objects.split(","):
            rows.append(bench_domain(robot, obj, args.n, args.seed))
            write_json(args.out / f"{robot}__{obj}.json", rows[-1])
            print(json.dumps(rows[-1]), flush=True)
    write_json(args.out / "summary.json", summary(rows, args))
    print(json.dumps(summary(rows, args)))


if __name__ == "__main__":
    main()
