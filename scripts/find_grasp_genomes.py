"""Find genomes that grasp, for the regression tests (not part of the pipeline).

Question: which genomes grasp and lift an object, for any robot? Uniform sampling succeeds
about once in 2,000 evaluations, so this draws fresh genomes from the product's own prior (the
grasp prior for a robot with a ``grasp:`` block, the object prior otherwise) and mutates the
successes it finds. Genomes committed before robots were data came from an earlier sampler of
top-down waypoints; they replay the same either way.

Usage: python scripts/find_grasp_genomes.py ROBOT OBJECT [--evals N] [--seed S]
           [--closing touch|waypoint]
Output: one JSON line per success on stdout (genome, fitness, tilt), progress on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.seeding.antipodal import grasp_prior
from pipeline.seeding.priors import object_prior
from pipeline.sim.evaluation import CLOSINGS, evaluate
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robot")
    parser.add_argument("object")
    parser.add_argument("--evals", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--closing", choices=CLOSINGS, default="touch",
                        help="the rule the genomes must grasp under (default: the paper's)")
    args = parser.parse_args()
    cfg = load_robot_config(args.robot)
    manifest = ingest_object(args.object, robot=cfg, log=lambda *a: None)
    world = World(cfg, asset_from_manifest(manifest))
    rng = np.random.default_rng(args.seed)
    prior = grasp_prior(manifest, cfg) if cfg.grasp is not None else object_prior(manifest, cfg)

    def sample() -> np.ndarray:
        return prior(rng, 1)[0]

    successes: list[np.ndarray] = []
    touched = 0
    for i in range(args.evals):
        if successes and rng.random() < 0.5:
            parent = successes[rng.integers(len(successes))]
            genome = np.clip(parent + rng.normal(0, 0.05, parent.shape), -1, 1)
        else:
            genome = sample()
        genome = np.round(genome, 4)
        result = evaluate(world, genome, closing=args.closing)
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
