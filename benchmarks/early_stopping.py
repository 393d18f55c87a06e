"""Do the early-stop rules change what search sees, and what do they save?

Question (issue 16): ``stopping="exact"`` (the default) stops a rollout once no touch can happen
any more; ``stopping="outcome"`` also stops a touched one once success is impossible. Against
``stopping="never"`` (every rollout to its end or its first invalid step), the exact rule must
give every genome the same success, descriptor and fitness (bit for bit) and the same
eligibility (touched and valid); the outcome rule the same success, descriptor and fitness, its
eligibility judged only up to the stop. For each robot, a fixed seeded set of genomes, split
over both schedules: half uniform, half mutants of the committed grasps (``tests/sim/grasps.py``)
so that touched and successful rollouts are well represented. Each genome is evaluated under
every mode in turn (interleaved, so a busy machine slows all modes alike) and timed.

Usage: python -m benchmarks.early_stopping [--n 2000] [--robots kuka_wsg50,kuka_allegro]
       [--seed 0]
Resumable: each genome's line is appended to benchmarks/results/early_stopping/<robot>.jsonl as
it finishes; a rerun skips what is there (a larger --n extends the same seeded set), then writes
summary.json (also printed): per robot × schedule (or all) × genome kind, for each mode against
``never``, the mismatches of each field, how many rollouts stopped earlier (``stopped_early``;
``stopped_in_episode``: before the end of the episode, not only the hold of a miss), the ratio
of simulation steps (against ``never``; against stopping an untouched rollout only at the end of
its episode, i.e. what the no-touch look-ahead adds; against an estimate of the rule before the
stopping modes) and of evaluations per second.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.qd.variation import mutate
from pipeline.sim.controller import SCHEDULES
from pipeline.sim.evaluation import evaluate
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT

OUT = REPO_ROOT / "benchmarks" / "results" / "early_stopping"
OBJECTS = {"kuka_wsg50": "power_drill", "kuka_allegro": "mug"}
MODES = ("never", "exact", "outcome")
SIGMAS = (0.05, 0.15, 0.3)  #: mutation strengths, in turn: near grasps to far misses


def genome_set(robot: str, genome_size: int, n: int, seed: int) -> list[tuple[str, str, list]]:
    """(schedule, kind, genome) × n: per schedule, uniform genomes alternating with mutants of
    the committed grasp of the robot's object, seeded."""
    from tests.sim.grasps import GRASPS

    grasp = np.array(GRASPS[(robot, OBJECTS[robot])])
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        schedule = SCHEDULES[i % 2]
        if (i // 2) % 2 == 0:
            rows.append((schedule, "uniform", rng.uniform(-1, 1, genome_size).tolist()))
        else:
            sigma = SIGMAS[(i // 4) % len(SIGMAS)]
            rows.append((schedule, f"mutant_{sigma}",
                         mutate(grasp[None], rng, sigma=sigma)[0].tolist()))
    return rows


def _row(result, seconds: float) -> dict:
    return {"success": result.success, "fitness": result.fitness,
            "descriptor": None if result.descriptor is None else result.descriptor.tolist(),
            "eligible": result.touched and result.valid, "valid": result.valid,
            "sim_steps": result.sim_steps, "seconds": seconds}


def run_robot(robot: str, n: int, seed: int, out_dir=OUT) -> list[dict]:
    """Evaluate what is missing of the robot's genome set; returns all its lines."""
    path = out_dir / f"{robot}.jsonl"
    done = [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
    cfg = load_robot_config(robot)
    genomes = genome_set(robot, cfg.genome_size, max(n, len(done)), seed)
    for line in done:  # a folder written from another genome set must not be extended
        if line["genome"] != genomes[line["index"]][2]:
            raise SystemExit(f"{path}: line {line['index']} is not genome {line['index']} of "
                             f"seed {seed}; move the file away to start again")
    if len(done) >= n:
        return done[:n]
    asset = asset_from_manifest(ingest_object(OBJECTS[robot], robot=cfg, log=lambda *a: None))
    out_dir.mkdir(parents=True, exist_ok=True)
    with World(cfg, asset) as world, path.open("a") as out:
        for i in range(len(done), n):
            schedule, kind, genome = genomes[i]
            line = {"index": i, "schedule": schedule, "kind": kind, "genome": genome}
            for mode in MODES:
                started = time.perf_counter()
                result = evaluate(world, np.array(genome), schedule=schedule, stopping=mode)
                line[mode] = _row(result, time.perf_counter() - started)
            out.write(json.dumps(line) + "\n")
            out.flush()
            done.append(line)
            if (i + 1) % 50 == 0:
                print(f"{robot}: {i + 1}/{n}", flush=True)
    return done


def compare(lines: list[dict], mode: str, episode: int) -> dict:
    """``mode`` against ``never`` over ``lines`` (``episode``: sim steps before the hold)."""
    ref = [line["never"] for line in lines]
    got = [line[mode] for line in lines]
    never_steps = sum(r["sim_steps"] for r in ref)
    out = {"n": len(lines), "touched": sum(r["descriptor"] is not None for r in ref),
           "successes": sum(r["success"] for r in ref)}
    for field in ("success", "descriptor", "fitness", "eligible"):
        out[f"{field}_mismatches"] = sum(a[field] != b[field] for a, b in zip(ref, got,
                                                                             strict=True))
    out["stopped_early"] = sum(b["sim_steps"] < a["sim_steps"] for a, b in zip(ref, got,
                                                                               strict=True))
    out["stopped_fraction"] = out["stopped_early"] / max(len(lines), 1)
    # Stopped within the episode (not only the hold skipped after a miss).
    out["stopped_in_episode"] = sum(b["sim_steps"] < min(a["sim_steps"], episode)
                                    for a, b in zip(ref, got, strict=True))
    # Touched rollouts that became invalid during the final hold (so non-eligible): where the
    # rule before the stopping modes, which skipped the hold after a failed episode, may have
    # called them eligible.
    out["never_invalid_in_hold"] = sum(r["descriptor"] is not None and not r["valid"]
                                       and r["sim_steps"] > episode for r in ref)
    out["sim_steps_ratio"] = sum(r["sim_steps"] for r in got) / max(never_steps, 1)
    # Against stopping only at the end of an untouched episode (what the look-ahead adds).
    at_end = sum(r["sim_steps"] if r["descriptor"] is not None else min(r["sim_steps"], episode)
                 for r in ref)
    out["sim_steps_ratio_vs_stop_at_episode_end"] = (sum(r["sim_steps"] for r in got)
                                                     / max(at_end, 1))
    # Against the rule before the stopping modes (evaluation version 2), estimated: every
    # rollout but a success ended with the episode (it skipped the hold after a failed window).
    before = sum(r["sim_steps"] if r["success"] else min(r["sim_steps"], episode) for r in ref)
    out["sim_steps_ratio_vs_before_estimate"] = sum(r["sim_steps"] for r in got) / max(before, 1)
    out["evals_per_second_ratio"] = (sum(r["seconds"] for r in ref)
                                     / max(sum(r["seconds"] for r in got), 1e-12))
    return out


def summarise(by_robot: dict[str, list[dict]]) -> dict:
    summary = {}
    for robot, lines in by_robot.items():
        episode = load_robot_config(robot).episode_sim_steps
        groups = {"all": lines, **{s: [x for x in lines if x["schedule"] == s]
                                   for s in SCHEDULES}}
        for name, group in groups.items():
            for kind in ("all", "uniform", "mutant"):
                rows = [x for x in group if kind == "all" or x["kind"].startswith(kind)]
                if rows:
                    summary[f"{robot}/{name}/{kind}"] = {m: compare(rows, m, episode)
                                                         for m in MODES[1:]}
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="genomes per robot")
    parser.add_argument("--robots", default="kuka_wsg50,kuka_allegro")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=OUT, help="results folder (trial runs)")
    parser.add_argument("--summarise-only", action="store_true",
                        help="evaluate nothing: summarise the lines already there")
    args = parser.parse_args()
    shared = REPO_ROOT.parent / "shared" / "assets"
    if "QDGRASP_ASSETS" not in os.environ and shared.is_dir():
        os.environ["QDGRASP_ASSETS"] = str(shared)
    if args.summarise_only:
        by_robot = {robot: [json.loads(line) for line in
                            (args.out / f"{robot}.jsonl").read_text().splitlines()]
                    for robot in args.robots.split(",")}
    else:
        by_robot = {robot: run_robot(robot, args.n, args.seed, args.out)
                    for robot in args.robots.split(",")}
    summary = {"command": "python -m benchmarks.early_stopping " + " ".join(sys.argv[1:]),
               "objects": OBJECTS, "genomes": {r: len(v) for r, v in by_robot.items()},
               **summarise(by_robot)}
    write_json(args.out / "summary.json", summary)
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
