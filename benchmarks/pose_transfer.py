"""How often does a validated grasp transfer to another object pose?

Question (issue 20 B): re-target a committed grasp's waypoints into the frame of a moved and
rotated object (``pipeline.validation.poses.retarget``), simulate it at full fidelity with
the object there, and count the successes: the transfer rate per grasp and per pose, for a few pose
regions (shift only, yaw only, both).

With ``--from-run RUN_DIR``, the grasps are a finished run's validated grasps instead (its
``replay/grasps.h5``: up to ``--grasps`` of them, evenly spaced), in the default region only:
transfer per (grasp, pose) pair over many grasps, and by the grasp's robustness score, which says
whether a robust grasp transfers better.

Usage: python -m benchmarks.pose_transfer [--poses 12] [--seed 0] [--out DIR]
       python -m benchmarks.pose_transfer --from-run runs/ROBOT/OBJECT [--grasps 40] [--poses 8]
Output: one JSON per domain in DIR (default benchmarks/results/pose_transfer/) and a table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import h5py
import numpy as np

from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.util.atomic import write_json
from pipeline.util.stats import wilson_interval
from pipeline.validation.poses import (
    DEFAULT_REGION,
    PoseRegion,
    sample_poses,
    transfer,
    transfer_table,
)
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


def from_run(run_dir: Path, n_grasps: int, n_poses: int, seed: int) -> dict:
    """Transfer of up to ``n_grasps`` validated grasps of ``run_dir`` to ``n_poses`` poses of
    the default region, with each grasp's robustness."""
    generate = json.loads((run_dir / "generate" / "manifest.json").read_text())["config"]
    ingest = json.loads((run_dir / "ingest" / "object.json").read_text())
    cfg = load_robot_config(generate["robot"])
    with h5py.File(run_dir / "replay" / "grasps.h5", "r") as h5:
        names = [n for n in h5 if "pose_index" not in h5[n].attrs]
        picked = [names[i] for i in np.unique(np.linspace(0, len(names) - 1, n_grasps)
                                               .astype(int))] if names else []
        grasps = [(int(h5[n].attrs["key"]), np.array(h5[n].attrs["genome"]),
                   float(h5[n].attrs["robustness"])) for n in picked]
    region = PoseRegion.parse(DEFAULT_REGION)
    poses = sample_poses(region, n_poses, seed)
    outcomes, robustness = [], []
    started = time.time()
    with World(cfg, asset_from_manifest(ingest)) as world:
        for i, (key, genome, score) in enumerate(grasps):
            outcomes.append([r.result.success for r in transfer(world, genome, poses)])
            robustness.append(score)
            print(f"grasp {i + 1}/{len(grasps)} (key {key}, robustness {score:.2f}): "
                  f"{sum(outcomes[-1])}/{n_poses}", file=sys.stderr, flush=True)
    table = transfer_table([k for k, _, _ in grasps], outcomes, poses)
    rates = np.array([np.mean(o) for o in outcomes])
    scores = np.array(robustness)
    bins = {}
    for low, high in ((0.0, 0.5), (0.5, 0.99), (0.99, 1.01)):
        chosen = (scores >= low) & (scores < high)
        k, n = int(np.sum(np.array(outcomes)[chosen])), int(chosen.sum()) * n_poses
        bins[f"robustness [{low}, {min(high, 1.0)}]"] = {
            "grasps": int(chosen.sum()), "successes": k, "attempts": n,
            "rate": k / n if n else None, "ci95": list(wilson_interval(k, n))}
    return {"run_dir": str(run_dir), "robot": generate["robot"], "object": ingest["name"],
            "region": DEFAULT_REGION, "seed": seed, "grasps_in_run": len(names),
            **table, "grasps_with_any_transfer": int(np.sum(rates > 0)),
            "by_robustness": bins, "seconds": round(time.time() - started, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/pose_transfer"))
    parser.add_argument("--from-run", type=Path, default=None,
                        help="measure on this run folder's validated grasps (replay done)")
    parser.add_argument("--grasps", type=int, default=40,
                        help="with --from-run: how many of its grasps, evenly spaced")
    args = parser.parse_args()
    if args.from_run is not None:
        result = from_run(args.from_run, args.grasps, args.poses, args.seed)
        write_json(args.out / f"{result['robot']}__{result['object']}__from_run.json", result)
        print(json.dumps({k: v for k, v in result.items() if k not in ("per_grasp",
                                                                        "per_pose")}, indent=1))
        return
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
