"""Find genomes that grasp, for the regression tests (not part of the pipeline).

Question: which committed genomes grasp and lift each paper object? Uniform sampling succeeds
about once in 2,000 evaluations, so this samples waypoints around the object (approach from
above, descend, lift) with the gripper pointing down, then mutates the successes it finds.

Usage: python scripts/find_grasp_genomes.py ROBOT OBJECT [--evals N] [--seed S]
Output: one JSON line per success on stdout (genome, fitness, tilt), progress on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.sim.bullet import pb
from pipeline.sim.controller import EULER_BOUND
from pipeline.sim.evaluation import evaluate
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robot")
    parser.add_argument("object")
    parser.add_argument("--evals", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cfg = load_robot_config(args.robot)
    world = World(cfg, asset_from_manifest(ingest_object(args.object, log=lambda *a: None)))
    rng = np.random.default_rng(args.seed)
    ws = cfg.workspace
    obj = world.object_rest_position
    ee0 = pb.getLinkState(world.robot.body, world.robot.ik_link, physicsClientId=world.client)
    down = (np.array(pb.getEulerFromQuaternion(ee0[5])) if cfg.kind == "allegro"
            else np.array([np.pi, 0.0, 0.0]))
    # IK link height above the table at the grasp: the WSG50 fingers reach ~0.28 m below link 7;
    # the Allegro end effector sits in the palm, fingers pointing forward (+y) and down.
    grasp_height = (0.30, 0.04) if cfg.kind == "wsg50" else (obj[2] - cfg.table_top_z + 0.06, 0.05)
    offset_y = 0.0 if cfg.kind == "wsg50" else -0.06

    def to_genes(position: np.ndarray) -> np.ndarray:
        return 2.0 * (np.clip(position, ws.low, ws.high) - ws.low) / (ws.high - ws.low) - 1.0

    def sample() -> np.ndarray:
        yaw = rng.uniform(-np.pi, np.pi) if cfg.kind == "wsg50" else rng.uniform(-0.5, 0.5)
        top = cfg.table_top_z
        p2 = np.array([obj[0] + rng.normal(0, 0.03), obj[1] + offset_y + rng.normal(0, 0.03),
                       top + grasp_height[0] + rng.normal(0, grasp_height[1])])
        p1 = p2 + np.array([rng.normal(0, 0.03), rng.normal(0, 0.03), rng.uniform(0.05, 0.2)])
        p3 = p2 + np.array([rng.normal(0, 0.02), rng.normal(0, 0.02), rng.uniform(0.1, 0.3)])
        sequence = (p1, p2, p3)
        if cfg.kind == "allegro":
            # The arm holds still for a third of this short episode after the touch and the
            # schedule waits meanwhile: touch at the first waypoint, lift with the other two.
            sequence = (p2, p2 + [0, 0, rng.uniform(0.05, 0.15)], p3)
        genes = []
        for p in sequence:
            euler = down + np.array([rng.normal(0, 0.15), rng.normal(0, 0.15), yaw])
            genes += [*to_genes(p), *(euler / EULER_BOUND)]
        if cfg.kind == "allegro":
            genes.append(rng.uniform(-1, 1))
        return np.clip(np.array(genes), -1, 1)

    successes: list[np.ndarray] = []
    touched = 0
    for i in range(args.evals):
        if successes and rng.random() < 0.5:
            parent = successes[rng.integers(len(successes))]
            genome = np.clip(parent + rng.normal(0, 0.05, parent.shape), -1, 1)
        else:
            genome = sample()
        genome = np.round(genome, 4)
        result = evaluate(world, genome)
        touched += result.touched
        if result.success:
            successes.append(genome)
            print(json.dumps({"robot": args.robot, "object": args.object, "eval": i,
                              "fitness": result.fitness, "tilt": result.object_tilt_at_touch,
                              "genome": genome.tolist()}), flush=True)
        if i % 50 == 0:
            print(f"{i} evals, {touched} touched, {len(successes)} successes", file=sys.stderr,
                  flush=True)


if __name__ == "__main__":
    main()
