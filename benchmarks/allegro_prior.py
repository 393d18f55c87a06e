"""Do object-prior genomes grasp with the Allegro hand? Its own layout vs the default one.

Question: the default object-prior layout (waypoint 3 lifts) never succeeded on kuka_allegro; does
the Allegro's own layout (its YAML's ``prior:`` block, ``pipeline/seeding/priors.py``: waypoint 2
already lifted, rolls near the start orientation, hand points above the table) make its genomes
succeed? Per variant, ``n`` genomes of one seed evaluated as search does (``EvaluateTask``, fast
fidelity): successes, touched, invalid. Variants: uniform genomes, the object prior with the default
layout and the old grasp centre (the prior before), the object prior with the Allegro's layout
(after).

``--layout raise_to_clear=0.05,drop=0`` (repeatable) adds the Allegro's layout with those
``prior:`` settings changed as a variant; ``--only-layouts`` runs just those (and the layout as
it is), ``--fidelity outcome`` evaluates as the fast protocol searches this robot.

Usage: QDGRASP_ASSETS=../shared/assets python -m benchmarks.allegro_prior
       [--objects mug,power_drill] [--n 100] [--seed 21] [--fidelity fast]
       [--layout key=value,... ...] [--only-layouts]
Output: one JSON line per object and variant on stdout (kept in
        benchmarks/results/allegro_prior/results.jsonl).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from benchmarks.grasp_prior import overridden
from pipeline.core.executors import EvaluateTask
from pipeline.objects.assets import ingest_object
from pipeline.seeding.approach import approach_params
from pipeline.seeding.priors import object_prior
from pipeline.sim.fidelity import fidelity
from pipeline.sim.robot_config import load_robot_config
from pipeline.util.errors import UserError

OLD_GRASP_CENTRE = [0.011, 0.0, -0.03]  #: the palm's face, before the Allegro layout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", default="mug,power_drill")
    parser.add_argument("--n", type=int, default=100)
    parser.add_argument("--seed", type=int, default=21)
    parser.add_argument("--fidelity", default="fast", choices=("fast", "outcome", "full"))
    parser.add_argument("--layout", action="append", default=[],
                        help="a variant of the Allegro layout: prior: settings key=value,...")
    parser.add_argument("--only-layouts", action="store_true",
                        help="skip the default-layout and uniform baselines")
    args = parser.parse_args()
    cfg = load_robot_config("kuka_allegro")
    before = replace(cfg, prior={}, grasp_centre=tuple(OLD_GRASP_CENTRE))
    layouts = {text: layout_params(cfg, text) for text in args.layout}
    for obj in args.objects.split(","):
        manifest = ingest_object(obj, robot=cfg, log=lambda *a: None)
        task = EvaluateTask(cfg.name, manifest, fidelity=fidelity(args.fidelity))
        variants = {
            "object, allegro layout (after)": lambda r, m=manifest: object_prior(m, cfg)(r, args.n),
            **{f"object, allegro layout, {text}": lambda r, m=manifest, p=params: object_prior(
                m, cfg, p)(r, args.n) for text, params in layouts.items()}}
        if not args.only_layouts:
            variants["object, default layout (before)"] = lambda r, m=manifest: object_prior(
                m, before)(r, args.n)
            variants["uniform"] = lambda r: r.uniform(-1.0, 1.0, (args.n, cfg.genome_size))
        for name, make in variants.items():
            try:
                genomes = make(np.random.default_rng(args.seed))
            except UserError as error:  # no approach laid out on this object
                print(json.dumps({"object": obj, "variant": name, "n": args.n,
                                  "seed": args.seed, "refused": str(error)}), flush=True)
                continue
            start = time.time()
            results = task(genomes)
            print(json.dumps({
                "object": obj, "variant": name, "n": args.n, "seed": args.seed,
                "fidelity": args.fidelity,
                "success": sum(r.success for r in results),
                "touched": sum(r.touched for r in results),
                "invalid": sum(not r.valid for r in results),
                "success_primitives": [r.primitive for r in results if r.success],
                "s_per_eval": round((time.time() - start) / args.n, 2)}), flush=True)


def layout_params(cfg, text: str):
    """The robot's ``prior:`` layout with ``text``'s settings ("raise_to_clear=0.05,drop=0")."""
    return overridden(approach_params(cfg), text)


if __name__ == "__main__":
    main()
