"""How often does a validated grasp transfer to another object pose?

Question (issue 20 B): re-target a committed grasp's waypoints into the frame of a moved and
rotated object (``pipeline.poses.retarget``), simulate it at full fidelity with the object
there, and count the successes: the transfer rate per grasp and per pose, for a few pose
regions (shift only, yaw only, both).

Usage: python benchmarks/pose_transfer.py [--poses 12] [--seed 0] [--out DIR]
Output: one JSON per domain in DIR (default benchmarks/results/pose_transfer/) and a table.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from pipeline.atomic import write_json
from pipeline.objects import asset_from_manifest, ingest_object
from pipeline.poses import PoseRegion, sample_poses, transfer, transfer_table
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.stats import wilson_interval
from tests.sim.grasps import GRASPS

REGIONS = {  # name → region text (see PoseRegion.parse)
    "shift_2cm": "dx=-0.02:0.02,dy=-0.02:0.02,dyaw=0:0",
    "yaw_0.2": "dx=0:0,dy=0:0,dyaw=-0.2:0.2",
    "both_small": "dx=-0.02:0.02,dy=-0.02:0.02,dyaw=-0.2:0.2",
    "default": "dx=-0.05:0.05,dy=-0.05:0.05,dyaw=-0.4:0.4",  # replay --pose-region default
}


def domain(robot: str, obj: str, n: int, seed: int) -> dict:
    cfg = load_robot_config(robot)
    asset = asset_from_manifest(ingest_object(obj, robot=cfg, log=lambda *a: None))
    genome = np.array(GRASPS[(robot, obj)])
    out = {"robot": robot, "object": obj, "genome": genome.tolist(), "regions": {}}
    with World(cfg, asset) as world:
        for name, text in REGIONS.items():
            region = PoseRegion.parse(text)
            poses = sample_poses(region, n, seed)
            started = time.time()
            results = transfer(world, genome, poses)
            table = transfer_table([0], [[r.result.success for r in results]], poses)
            table["clipped"] = sum(r.clipped for r in results)
            table["touched"] = sum(r.result.touched for r in results)
            table["seconds"] = round(time.time() - started, 1)
            out["regions"][name] = {"region": text, **table}
            print(f"{robot}/{obj} {name}: {table['successes']}/{n}", flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/pose_transfer"))
    args = parser.parse_args()
    totals: dict[str, list[int]] = {name: [0, 0] for name in REGIONS}
    for robot, obj in GRASPS:
        result = domain(robot, obj, args.poses, args.seed)
        write_json(args.out / f"{robot}__{obj}.json", result)
        for name, table in result["regions"].items():
            totals[name][0] += table["successes"]
            totals[name][1] += table["attempts"]
    print("\n| region | transferred | rate | 95 % Wilson |\n|---|---|---|---|")
    for name, (k, n) in totals.items():
        low, high = wilson_interval(k, n)
        print(f"| {name} ({REGIONS[name]}) | {k}/{n} | {k / n:.0%} | [{low:.0%}, {high:.0%}] |")


if __name__ == "__main__":
    main()
