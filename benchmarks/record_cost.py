"""Could the search record its successes' trajectories, so that replay need not simulate them
again? (issue 30, item 1)

Question: what does recording a rollout (``evaluate(..., record=True)``, what replay's
validation does) cost on top of the search's own evaluation, and is the recorded success the
same, bit for bit, as a full-fidelity replay of its genome? N genomes of the grasp prior (seed 0)
are evaluated as the fast protocol's search does (``outcome`` fidelity, waypoint closing) with
and without recording, alternately twice (CPU time, same process, so the ratio holds on a noisy
machine); each success is then evaluated at full fidelity with recording, and its trajectory
compared with the search's.

Usage: QDGRASP_ASSETS=../shared/assets python -m benchmarks.record_cost [--robot kuka_wsg50]
       [--object power_drill] [--n 60]
Output: benchmarks/results/record_cost/<robot>__<object>.json, printed too.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.seeding.antipodal import grasp_prior
from pipeline.sim.evaluation import evaluate
from pipeline.sim.fidelity import FULL, fidelity
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT

OUT = REPO_ROOT / "benchmarks" / "results" / "record_cost"


def measure(robot: str, obj: str, n: int) -> dict:
    cfg = load_robot_config(robot)
    manifest = ingest_object(obj, robot=cfg, log=lambda *a: None)
    genomes = grasp_prior(manifest, cfg)(np.random.default_rng(0), n)
    screen, asset = fidelity("outcome"), asset_from_manifest(manifest)
    cpu: dict[bool, list[float]] = {False: [], True: []}
    recorded = {}
    with World(cfg, asset, fidelity=screen) as world:
        for record in (False, True, False, True):
            start = time.process_time()
            for k, genome in enumerate(genomes):
                result = evaluate(world, genome, stopping=screen.stopping, closing="waypoint",
                                  record=record)
                if record and result.success:
                    recorded[k] = result.trajectory
            cpu[record].append(time.process_time() - start)
    identical = 0
    with World(cfg, asset, fidelity=FULL) as world:
        for k, trajectory in recorded.items():
            again = evaluate(world, genomes[k], closing="waypoint", record=True)
            identical += bool(again.success and trajectory.keys() == again.trajectory.keys()
                              and all(np.array_equal(trajectory[key], again.trajectory[key])
                                      for key in trajectory))
    plain, record = float(np.median(cpu[False])), float(np.median(cpu[True]))
    return {"robot": robot, "object": obj, "n": n, "seed": 0, "successes": len(recorded),
            "cpu_s": {"search": cpu[False], "search_recording": cpu[True]},
            "recording_overhead": record / plain - 1.0,
            "successes_identical_at_full_fidelity": identical,
            # what skipping replay's validation simulation would save, per search evaluation
            "validation_sims_per_search_eval": len(recorded) / n}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_wsg50")
    parser.add_argument("--object", default="power_drill")
    parser.add_argument("--n", type=int, default=60)
    args = parser.parse_args()
    row = measure(args.robot, args.object, args.n)
    write_json(OUT / f"{args.robot}__{args.object}.json", row)
    print(json.dumps(row))


if __name__ == "__main__":
    main()
