"""Do object-prior genomes grasp with the Allegro hand? Its own layout vs the default one.

Question: the default object-prior layout (waypoint 3 lifts) never succeeded on kuka_allegro; does
the Allegro's own layout (its YAML's ``prior:`` block, ``pipeline/seeding/priors.py``: waypoint 2
already lifted, rolls near the start orientation, hand points above the table) make its genomes
succeed? Per variant, ``n`` genomes of one seed evaluated as search does (``EvaluateTask``, fast
fidelity): successes, touched, invalid. Variants: uniform genomes, the object prior with the default
layout and the old grasp centre (the prior before), the object prior with the Allegro's layout
(after).

Usage: QDGRASP_ASSETS=../shared/assets python -m benchmarks.allegro_prior
       [--objects mug,power_drill] [--n 100] [--seed 21]
Output: one JSON line per object and variant on stdout (kept in
        benchmarks/results/allegro_prior/results.jsonl).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from pipeline.core.executors import EvaluateTask
from pipeline.objects.assets import ingest_object
from pipeline.seeding.priors import object_prior
from pipeline.sim.fidelity import fidelity
from pipeline.sim.robot_config import load_robot_config

OLD_GRASP_CENTRE = [0.011, 0.0, -0.03]  #: the palm's face, before the Allegro layout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", default="mug,power_drill")
    parser.add_argument("--n", type=int, default=100)
    parser.add_argument("--seed", type=int, default=21)
    args = parser.parse_args()
    cfg = load_robot_config("kuka_allegro")
    before = replace(cfg, prior={}, grasp_centre=tuple(OLD_GRASP_CENTRE))
    for obj in args.objects.split(","):
        manifest = ingest_object(obj, robot=cfg, log=lambda *a: None)
        task = EvaluateTask(cfg.name, manifest, fidelity=fidelity("fast"))
        variants = {
            "object, allegro layout (after)": lambda r, m=manifest: object_prior(m, cfg)(r, args.n),
            "object, default layout (before)": lambda r, m=manifest: object_prior(m, before)(
                r, args.n),
            "uniform": lambda r: r.uniform(-1.0, 1.0, (args.n, cfg.genome_size))}
        for name, make in variants.items():
            genomes = make(np.random.default_rng(args.seed))
            start = time.time()
            results = task(genomes)
            print(json.dumps({
                "object": obj, "variant": name, "n": args.n, "seed": args.seed,
                "success": sum(r.success for r in results),
                "touched": sum(r.touched for r in results),
                "invalid": sum(not r.valid for r in results),
                "success_primitives": [r.primitive for r in results if r.success],
                "s_per_eval": round((time.time() - start) / args.n, 2)}), flush=True)


if __name__ == "__main__":
    main()
