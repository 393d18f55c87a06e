"""Do some approaches of the grasp prior succeed more often than others? (issue 31, item 2)

Question: per object, of N genomes drawn from the grasp prior (seed 0) and evaluated once as
the fast protocol's search does (``outcome`` fidelity, ``waypoint`` closing), how often does
each approach family succeed? A family is where the fingers come from at waypoint 2
(``pipeline.seeding.families``): from above, obliquely, from the side, or along the object's
long axis. Fresh genomes are most of a search while it holds fewer than λ successes (the fast
protocol's ``fill: fresh``), so where one family succeeds far more often than another, drawing
more of it finds grasps sooner; where they are alike, a bandit over families cannot pay.

Usage: QDGRASP_ASSETS=../shared/assets python -m benchmarks.approach_families [--n 300]
       [--objects mug,…] [--robot kuka_wsg50] [--out DIR]
Output: <out>/<robot>__<object>.json (per family: drawn, successes, rate, 95 % Wilson interval;
        resumable), and a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from benchmarks.heldout import TUNING
from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.seeding.antipodal import grasp_prior
from pipeline.seeding.families import FAMILY_NAMES, approach_families
from pipeline.sim.evaluation import evaluate
from pipeline.sim.fidelity import fidelity
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT
from pipeline.util.stats import wilson_interval

OUT = REPO_ROOT / "benchmarks" / "results" / "approach_families"


def run_object(robot: str, obj: str, n: int) -> dict:
    """N grasp-prior genomes of ``obj`` evaluated at the fast protocol's search fidelity."""
    cfg = load_robot_config(robot)
    manifest = ingest_object(obj, robot=cfg, log=lambda *a: None)
    prior = grasp_prior(manifest, cfg)
    genomes = prior(np.random.default_rng(0), n)
    family = approach_families(genomes, cfg, prior.long_axis)
    screen = fidelity("outcome")
    success = np.zeros(n, dtype=bool)
    start = time.process_time()
    with World(cfg, asset_from_manifest(manifest), fidelity=screen) as world:
        for i, genome in enumerate(genomes):
            success[i] = evaluate(world, genome, stopping=screen.stopping,
                                  closing="waypoint").success
    rows = {}
    for f, name in enumerate(FAMILY_NAMES):
        drawn, hits = int((family == f).sum()), int(success[family == f].sum())
        rows[name] = {"drawn": drawn, "successes": hits,
                      "rate": hits / drawn if drawn else None,
                      "ci95": wilson_interval(hits, drawn) if drawn else None}
    return {"robot": robot, "object": obj, "n": n, "seed": 0, "fidelity": "outcome",
            "closing": "waypoint", "successes": int(success.sum()), "families": rows,
            "cpu_s": time.process_time() - start}


def table(rows: list[dict]) -> str:
    lines = ["| object | all | " + " | ".join(FAMILY_NAMES) + " |",
             "|---|---|" + "---|" * len(FAMILY_NAMES)]
    for r in rows:
        parts = []
        for name in FAMILY_NAMES:
            f = r["families"][name]
            parts.append("—" if not f["drawn"] else
                         f"{f['successes']}/{f['drawn']} ({100 * f['rate']:.0f} %, "
                         f"[{100 * f['ci95'][0]:.0f}, {100 * f['ci95'][1]:.0f}])")
        lines.append(f"| {r['object']} | {r['successes']}/{r['n']} | " + " | ".join(parts) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=300)
    parser.add_argument("--robot", default="kuka_wsg50")
    parser.add_argument("--objects", default=",".join(TUNING))
    parser.add_argument("--out", type=Path, default=OUT,
                        help="results folder (default %(default)s)")
    args = parser.parse_args()
    rows = []
    for obj in args.objects.split(","):
        path = args.out / f"{args.robot}__{obj}.json"
        if not path.exists():
            write_json(path, run_object(args.robot, obj, args.n))
        rows.append(json.loads(path.read_text()))
        print(table(rows[-1:]), flush=True)
    print(table(rows))


if __name__ == "__main__":
    main()
