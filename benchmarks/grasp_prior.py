"""Which part of the new fast-protocol search finds the grasps: the grasp prior, the waypoint
closing rule, or the search's fidelity? (issue 31)

Question: per object, of N genomes drawn from a prior (seed 0) and evaluated once as search
would (``EvaluateTask``'s ``evaluate``, at the configuration's fidelity and closing rule), how
many succeed, and how many of those hold at full fidelity (replay's validation, same closing
rule)? Configurations cross the prior (``object``: approaches along the surface normal with a
random roll; ``grasp``: antipodal pinches, ``pipeline.seeding.antipodal``), the closing rule
(``touch``: the palmar reflex alone; ``waypoint``: also at waypoint 2 untouched) and the search
fidelity (``fast``: 20 solver iterations; ``outcome``: the paper's 50, both with outcome stops),
so each part's share shows on its own. The objects are the tuning set of
``benchmarks/heldout.py`` (these measurements chose the defaults).

Usage: QDGRASP_ASSETS=../shared/assets python -m benchmarks.grasp_prior [--n 100]
       [--objects banana,…] [--configs object_touch_fast,…] [--pinch clearance=0.005,…]
       [--table]
Output: benchmarks/results/grasp_prior/<object>__<config>.json (one per pair, resumable; ``--out``
        elsewhere), summary.json, and a Markdown table (successes that held / n, 95 % Wilson
        interval).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from benchmarks.heldout import TUNING
from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.seeding.antipodal import PinchParams, grasp_prior
from pipeline.seeding.priors import object_prior
from pipeline.sim.evaluation import evaluate
from pipeline.sim.fidelity import FULL, fidelity
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT
from pipeline.util.stats import wilson_interval

OUT = REPO_ROOT / "benchmarks" / "results" / "grasp_prior"
ROBOT = "kuka_wsg50"
#: name → (prior, closing, search fidelity); the first is the fast protocol before issue 31,
#: the second the fast protocol after it
CONFIGS = {
    "object_touch_fast": ("object", "touch", "fast"),
    "grasp_waypoint_outcome": ("grasp", "waypoint", "outcome"),
    "grasp_waypoint_fast": ("grasp", "waypoint", "fast"),
    "object_waypoint_outcome": ("object", "waypoint", "outcome"),
    "grasp_touch_outcome": ("grasp", "touch", "outcome"),
}
PRIORS = {"object": object_prior, "grasp": grasp_prior}


def overridden(base, text: str):
    """The settings dataclass ``base`` with ``text``'s ("clearance=0.005,noise=0") changed:
    booleans from 1/true/yes, integers as integers, anything else (a float or a None default)
    as a float."""
    pairs = [item.split("=", 1) for item in text.split(",") if item]
    def parsed(key: str, value: str):
        default = getattr(base, key)
        if isinstance(default, bool):
            return value.lower() in ("1", "true", "yes")
        return int(value) if isinstance(default, int) else float(value)

    return replace(base, **{key: parsed(key, value) for key, value in pairs})


def pinch_params(text: str) -> PinchParams:
    """``--pinch`` ("clearance=0.005,depth_spread=0.01") as the grasp prior's settings."""
    return overridden(PinchParams(), text)


def run_pair(obj: str, name: str, n: int, pinch: str = "") -> dict:
    """N genomes of one configuration on one object: searched, then validated."""
    prior_name, closing, search = CONFIGS[name]
    cfg = load_robot_config(ROBOT)
    manifest = ingest_object(obj, robot=cfg, log=lambda *a: None)
    start = time.process_time()
    prior = (grasp_prior(manifest, cfg, pinch_params(pinch)) if prior_name == "grasp" and pinch
             else PRIORS[prior_name](manifest, cfg))
    genomes = prior(np.random.default_rng(0), n)
    draw_cpu = time.process_time() - start
    screen = fidelity(search)
    asset = asset_from_manifest(manifest)
    touched = successes = held = 0
    cpu = 0.0
    with World(cfg, asset, fidelity=screen) as world, World(cfg, asset, fidelity=FULL) as full:
        for genome in genomes:
            start = time.process_time()
            result = evaluate(world, genome, stopping=screen.stopping, closing=closing)
            cpu += time.process_time() - start
            touched += result.touched
            successes += result.success
            if result.success:
                held += evaluate(full, genome, closing=closing).success
    return {"object": obj, "config": name, "prior": prior_name, "closing": closing,
            "fidelity": search, "pinch": pinch, "n": n, "seed": 0, "touched": touched,
            "successes": successes, "held": held, "held_ci95": wilson_interval(held, n),
            "search_cpu_s_per_eval": cpu / n, "draw_cpu_s": draw_cpu}


def table(rows: list[dict], configs: list[str], objects: list[str]) -> str:
    cell = {(r["object"], r["config"]): r for r in rows}
    lines = ["| config (prior / closing / search fidelity) | " + " | ".join(objects) + " |",
             "|---|" + "---|" * len(objects)]
    for name in configs:
        parts = []
        for obj in objects:
            r = cell.get((obj, name))
            if r is None:
                parts.append("—")
                continue
            low, high = r["held_ci95"]
            parts.append(f"{r['held']}/{r['n']} [{100 * low:.0f}, {100 * high:.0f} %] "
                         f"({r['successes']} in search)")
        lines.append(f"| {name} ({' / '.join(CONFIGS[name])}) | " + " | ".join(parts) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100)
    parser.add_argument("--objects", default=",".join(TUNING))
    parser.add_argument("--configs", default=",".join(CONFIGS))
    parser.add_argument("--pinch", default="",
                        help="grasp prior settings other than PinchParams' defaults, e.g. "
                             "clearance=0.005 (results go to <out>/<settings>/)")
    parser.add_argument("--table", action="store_true", help="print the table and stop")
    parser.add_argument("--out", type=Path, default=OUT,
                        help="results folder (default %(default)s)")
    args = parser.parse_args()
    objects, configs = args.objects.split(","), args.configs.split(",")
    if args.pinch:
        pinch_params(args.pinch)  # a misspelt setting fails before any simulation
        args.out = args.out / args.pinch.replace(",", "__")
    rows = []
    for obj in objects:
        for name in configs:
            path = args.out / f"{obj}__{name}.json"
            if not path.exists() and not args.table:
                write_json(path, run_pair(obj, name, args.n, args.pinch))
                print(path.read_text(), flush=True)
            if path.exists():
                rows.append(json.loads(path.read_text()))
    write_json(args.out / "summary.json", {"robot": ROBOT, "rows": rows})
    print(table(rows, configs, objects))


if __name__ == "__main__":
    main()
