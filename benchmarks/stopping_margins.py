"""How far the no-touch look-ahead's kinematic arm is from the simulated one: the data behind
``pipeline.sim.stopping.MARGIN``.

Question: ``NoTouch`` stops a rollout when the arm, played forward along its plan by a kinematic
model (``NoTouch.look_ahead``), keeps every link farther than a margin from the object. How
wrong is that model, and which margin would have stopped a rollout that went on to touch? For
each genome (uniform, and mutants of the committed grasp), the rollout runs to its end
(``stopping="never"``); every ``--every`` control steps before the touch, while the object is at
rest, the look-ahead's predicted robot–object distance for each later step is recorded next to
the simulated one. Output, per robot: ``benchmarks/results/stopping_margins/<robot>.json`` with
the error quantiles and, per margin, how many look-aheads would have stopped and how many of
those were followed by a touch (must be 0) or by the robot within 2 cm of the object.

Usage: python -m benchmarks.stopping_margins [--robot kuka_wsg50] [--object power_drill]
       [--uniform 30] [--mutants 15] [--every 5] [--seed 7]
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.qd.variation import mutate
from pipeline.sim import motors
from pipeline.sim.bullet import pb
from pipeline.sim.checks import PlausibilityLimits
from pipeline.sim.evaluation import Rollout, evaluate
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.sim.stopping import REST_SPEED, REST_SPIN
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT

OUT = REPO_ROOT / "benchmarks" / "results" / "stopping_margins"
CAP = 0.5  #: m: distances are measured up to this
MARGINS = (0.02, 0.04, 0.06, 0.08, 0.10, 0.12, 0.15)


def _clearance(world) -> float:
    points = pb.getClosestPoints(world.robot.body, world.object, CAP, physicsClientId=world.client)
    return min((p[8] for p in points), default=CAP)


def _at_rest(world) -> bool:
    lin, ang = pb.getBaseVelocity(world.object, physicsClientId=world.client)
    return bool(math.hypot(*lin) <= REST_SPEED and math.hypot(*ang) <= REST_SPIN)


def rollout_record(world, genome, schedule: str, every: int) -> dict:
    """One never-stopping rollout: the simulated clearance per control step, and the look-aheads."""
    world.reset()
    r = Rollout(world, genome, schedule, PlausibilityLimits(), stopping="never")
    actual, looks = [], []
    for step in range(r.total_steps):
        targets = r.arm_targets(step)
        motors.command_arm(world, targets)
        r.simulate(step, targets)
        r.judge(step)
        if step < r.n_ctrl:
            actual.append(_clearance(world))
            if r.touch is None and step % every == 0 and step < r.n_ctrl - 1 and _at_rest(world):
                predicted = [d for _, d in r.no_touch.look_ahead(r, step, cap=CAP)]
                looks.append((step, predicted))
        if not r.valid:
            break
    result = r.result()
    return {"actual": actual, "looks": looks, "touch": result.touch_step, "valid": result.valid,
            "result": result}


def analyse(records: list[dict]) -> dict:
    errors, rows = [], []
    for rec in records:
        actual, touch = np.array(rec["actual"]), rec["touch"]
        for k, predicted in rec["looks"]:
            predicted = np.array(predicted)
            later = actual[k + 1:k + 1 + len(predicted)]
            n = len(later)
            errors.extend((predicted[:n] - later)[(predicted[:n] < CAP) | (later < CAP)])
            rows.append((actual[k], predicted.min() if len(predicted) else CAP,
                         later.min() if n else CAP, touch is not None and touch > k))
    errors = np.array(errors)
    rows = np.array(rows, dtype=float)
    out = {"look_aheads": len(rows),
           "error_quantiles": {str(q): float(np.quantile(errors, q))
                               for q in (0.5, 0.9, 0.99, 0.999, 1.0)} if len(errors) else {},
           "margins": {}}
    for m in MARGINS:
        fires = (rows[:, 0] > m) & (rows[:, 1] > m)
        out["margins"][str(m)] = {
            "stops": int(fires.sum()), "followed_by_touch": int((fires & (rows[:, 3] > 0)).sum()),
            "robot_later_within_2cm": int((fires & (rows[:, 2] < 0.02)).sum()),
            "min_later_clearance": float(rows[fires, 2].min()) if fires.any() else None}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_wsg50")
    parser.add_argument("--object", default="power_drill")
    parser.add_argument("--uniform", type=int, default=30)
    parser.add_argument("--mutants", type=int, default=15)
    parser.add_argument("--every", type=int, default=5)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--raw", help="also pickle every record to this file (analysis)")
    args = parser.parse_args()
    from tests.sim.grasps import GRASPS

    cfg = load_robot_config(args.robot)
    asset = asset_from_manifest(ingest_object(args.object, robot=cfg, log=lambda *a: None))
    rng = np.random.default_rng(args.seed)
    genomes = np.vstack([rng.uniform(-1, 1, (args.uniform, cfg.genome_size)),
                         mutate(np.tile(GRASPS[(args.robot, args.object)], (args.mutants, 1)),
                                rng, sigma=0.3)])
    summary = {"command": " ".join(sys.argv), "robot": args.robot, "object": args.object}
    raw = {}
    with World(cfg, asset) as world:
        for schedule in ("interpolate", "piecewise"):
            records = []
            for g in genomes:
                rec = rollout_record(world, g, schedule, args.every)
                # The measuring itself must not change the rollout (it only reads the world).
                reference = evaluate(world, g, schedule=schedule, stopping="never")
                rec["perturbed"] = rec.pop("result").to_dict() != reference.to_dict()
                records.append(rec)
            raw[schedule] = records
            summary[schedule] = analyse(records)
            summary[schedule]["perturbed"] = sum(r["perturbed"] for r in records)
            summary[schedule]["touched"] = sum(r["touch"] is not None for r in records)
            print(json.dumps({schedule: summary[schedule]}), flush=True)
    OUT.mkdir(parents=True, exist_ok=True)
    write_json(OUT / f"{args.robot}.json", summary)
    if args.raw:
        import pickle

        with open(args.raw, "wb") as f:
            pickle.dump(raw, f)


if __name__ == "__main__":
    main()
