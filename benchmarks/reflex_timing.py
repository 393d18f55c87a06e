"""When should the palmar reflex close the hand: at the touch's simulation step, or at the next
control-step boundary?

Question (issue 19): exported demonstrations carry one action per control step (24 Hz), so a
gripper that closes in the middle of a control step cannot be replayed from them. Closing on the
next boundary (≤ 9 simulation steps, 37 ms, later) makes every motor command fall on a control
step; does it cost grasps? For each domain of the committed grasps, the grasp and mutants of it
(the paper's operator, σ = 0.1) are evaluated under both rules; each success is then replayed
open-loop from its recorded actions (``pipeline.validation.validate.play_actions``) in a
fresh scene.

Usage: python -m benchmarks.reflex_timing [--mutants 40]
Output: benchmarks/results/reflex_timing/results.jsonl (one line per genome and rule) and
        summary.json, also printed.
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.qd.variation import mutate
from pipeline.sim.evaluation import REFLEX_TIMINGS, evaluate
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT
from pipeline.validation.validate import play_actions

OUT = REPO_ROOT / "benchmarks" / "results" / "reflex_timing"


def _grasps() -> dict:
    from tests.sim.grasps import GRASPS

    return GRASPS


def _replayed(world, result) -> bool:
    t = result.trajectory
    actions = np.column_stack([t["arm_targets"], t["gripper_closed"]])
    return bool(play_actions(world, actions, result.primitive)["held"])


def run(mutants: int) -> dict:
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    for (robot, obj), grasp in sorted(_grasps().items()):
        cfg = load_robot_config(robot)
        asset = asset_from_manifest(ingest_object(obj, robot=cfg, log=lambda *a: None))
        rng = np.random.default_rng(0)
        genomes = np.vstack([grasp, mutate(np.tile(grasp, (mutants, 1)), rng, sigma=0.1)])
        with World(cfg, asset) as world:
            for i, genome in enumerate(genomes):
                for reflex in REFLEX_TIMINGS:
                    result = evaluate(world, genome, record=True, reflex=reflex)
                    rows.append({"robot": robot, "object": obj, "genome": i, "reflex": reflex,
                                 "touched": result.touched, "success": result.success,
                                 "fitness": result.fitness,
                                 "replayed": _replayed(world, result) if result.success
                                 else None})
        print(f"{robot}/{obj}: {len(genomes)} genomes", flush=True)
    (OUT / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    summary = {}
    for reflex in REFLEX_TIMINGS:
        mine = [r for r in rows if r["reflex"] == reflex]
        wins = [r for r in mine if r["success"]]
        summary[reflex] = {"genomes": len(mine), "touched": sum(r["touched"] for r in mine),
                           "successes": len(wins),
                           "mean_fitness_of_successes": float(np.mean([r["fitness"] for r in wins]))
                           if wins else None,
                           "replayed_from_actions": sum(bool(r["replayed"]) for r in wins)}
    both = {(r["robot"], r["object"], r["genome"]): [] for r in rows}
    for r in rows:
        both[(r["robot"], r["object"], r["genome"])].append(r["success"])
    summary["same_verdict"] = sum(len(set(v)) == 1 for v in both.values())
    summary["pairs"] = len(both)
    summary["mutants_per_grasp"] = mutants
    write_json(OUT / "summary.json", summary)
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mutants", type=int, default=40)
    args = parser.parse_args()
    shared = REPO_ROOT.parent / "shared" / "assets"
    if "QDGRASP_ASSETS" not in os.environ and shared.is_dir():
        os.environ["QDGRASP_ASSETS"] = str(shared)
    print(json.dumps(run(args.mutants), indent=2))


if __name__ == "__main__":
    main()
